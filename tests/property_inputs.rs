//! Property test of every scene key and a set of flags: scene files generated from the key table
//! (`scene::keys`) with random values — typical, at the range's edges, just outside it, NaN, ±inf,
//! huge, of the wrong type — and random flags. Each case must either render a non-uniform image
//! (uniform only with the warning that nothing is in view) or exit 2 with exactly one `error:`
//! line, within a time bound; never a panic, never a hang.
//!
//! `HERITAGE_LOD_PROPERTY_CASES` (default 150, about 25 s here) sets how many cases run, and
//! `HERITAGE_LOD_PROPERTY_SEED` (default 1) which ones; run many more by hand with `--nocapture`
//! to see the tally.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use heritage_lod::rng::Rng;
use heritage_lod::scene::keys::{Key, Kind, Range, Rule, Shape, PATH_KEYS, REQUIRED, SCENE_KEYS};

/// Keys whose legal use depends on the heightmap file's own format (raw, RGB-encoded, imagery):
/// given only as a bad value, so legal cases stay renderable.
const FILE_BOUND: &[&str] = &[
    "terrain.raw_format",
    "terrain.raw_size",
    "terrain.encoding",
    "terrain.imagery",
    "terrain.imagery_bounds_m",
];

/// A case that takes longer than this has hung (a refusal takes well under a second).
const CASE_LIMIT: Duration = Duration::from_secs(30);

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets")
}

/// Whether this value is to be a bad one: each case has a rate (0 for the all-legal cases).
fn bad(rng: &mut Rng) -> bool {
    let rate = BAD_RATE.with(|r| r.get());
    rng.unit() < rate
}

thread_local! {
    static BAD_RATE: std::cell::Cell<f32> = const { std::cell::Cell::new(0.0) };
}

/// One generated number for a range: legal (an edge, or a typical value), or when `bad` says so
/// out of range, NaN, ±inf, huge or of the wrong type.
fn number(rng: &mut Rng, range: Range) -> String {
    let (lo, hi) = (range.lo, range.hi);
    if bad(rng) {
        return match rng.next_u64() % 7 {
            0 if range.lo_open => format!("{lo:?}"),
            0 => format!("{:?}", lo - 1.0),
            1 => format!("{:?}", hi * 10.0 + 1.0),
            2 => "nan".into(),
            3 => "inf".into(),
            4 => "-inf".into(),
            5 => "1e300".into(),
            _ => "\"text\"".into(),
        };
    }
    match rng.next_u64() % 6 {
        0 if !range.lo_open => format!("{lo:?}"),
        1 => format!("{hi:?}"),
        _ => {
            // World positions land on the test terrain (30 × 32 km from the origin) when typical.
            let (a, b) = if hi >= 1e9 {
                (0.0, 20_000.0)
            } else {
                (lo.max(-100.0), hi.min(100.0))
            };
            let v = rng.range_f64(a, b.max(a));
            if range.contains(v) {
                format!("{v:?}")
            } else {
                format!("{hi:?}")
            }
        }
    }
}

fn integer(rng: &mut Rng, lo: i64, hi: i64) -> String {
    if bad(rng) {
        return match rng.next_u64() % 4 {
            0 => (lo - 1).to_string(),
            1 if hi < i64::MAX => (hi + 1).to_string(),
            2 => "1.5".into(),
            _ => "\"many\"".into(),
        };
    }
    match rng.next_u64() % 6 {
        0 => lo.to_string(),
        1 => hi.to_string(),
        _ => {
            let top = hi.min(lo + 40);
            (lo + (rng.next_u64() % ((top - lo + 1) as u64)) as i64).to_string()
        }
    }
}

fn numbers(rng: &mut Rng, len: usize, each: Range, shape: Shape) -> String {
    let len = match bad(rng).then(|| rng.next_u64() % 2) {
        Some(0) => len + 1,
        Some(_) => len - 1,
        None => len,
    };
    let mut values: Vec<String> = (0..len).map(|_| number(rng, each)).collect();
    // Shapes' legal orders, most of the time, so their own rules get exercised past the ranges.
    if !bad(rng) {
        let legal: Option<Vec<f64>> = values.iter().map(|v| v.parse::<f64>().ok()).collect();
        if let Some(mut v) = legal.filter(|v| v.iter().all(|x| each.contains(*x))) {
            match shape {
                Shape::Ascending if v.len() == 2 && v[0] > v[1] => v.swap(0, 1),
                Shape::Bounds if v.len() == 4 => {
                    if v[0] > v[2] {
                        v.swap(0, 2);
                    }
                    if v[1] > v[3] {
                        v.swap(1, 3);
                    }
                }
                _ => {}
            }
            values = v.iter().map(|x| format!("{x:?}")).collect();
        }
    }
    format!("[{}]", values.join(", "))
}

/// A real file for a path key, or now and then one that does not exist.
/// The bundled DEM as a tile set, for `terrain.tiles`.
fn write_tile_set(out: &Path) {
    use heritage_lod::terrain::heightmap::{HeightSource, Heightmap};
    let dem = assets().join("terrain/jacksboro_fault_dem_403x344.png");
    let options = heritage_lod::scene::sidecar::options_for(&dem).expect("the DEM's sidecar");
    let map = Heightmap::load(&HeightSource::Image(dem), &options).expect("the bundled DEM");
    let tiles = heritage_lod::terrain::tiles::write::TileOptions {
        tile_cells: 64,
        ..Default::default()
    };
    heritage_lod::terrain::tiles::write::write_tileset(&map, out, &tiles).expect("tiles the DEM");
}

fn path_value(rng: &mut Rng, key: &str, dir: &Path) -> String {
    if bad(rng) {
        return "\"no-such-file.glb\"".into();
    }
    let a = assets();
    let file = match key {
        "terrain.heightmap" => a.join("terrain/jacksboro_fault_dem_403x344.png"),
        "terrain.imagery" => a.join("terrain/jacksboro_fault_dem_403x344.png"),
        "camera_path" => dir.join("path.toml"),
        "terrain.tiles" => dir.join("tiles"),
        "forest.model" => a.join("models/stk_pinetree_a_lod0.glb"),
        "building.model" => a.join("models/FZK-Haus.glb"),
        "building.portals" => a.join("models/FZK-Haus.portals.json"),
        "building.cells" => a.join("models/pybullet_samurai_monastry.cells.toml"),
        _ => dir.join("missing"),
    };
    format!("{:?}", file.display().to_string())
}

fn value(rng: &mut Rng, key: &Key, dir: &Path) -> String {
    match key.kind {
        Kind::Number(r) => number(rng, r),
        Kind::Integer { lo, hi } => integer(rng, lo, hi),
        Kind::GridSide if bad(rng) => ["65537", "16385", "1"][(rng.next_u64() % 3) as usize].into(),
        Kind::GridSide => (2 + rng.next_u64() % 600).to_string(),
        Kind::Numbers { len, each, shape } => numbers(rng, len, each, shape),
        Kind::NumberOrPair(r) => {
            if rng.next_u64().is_multiple_of(2) {
                number(rng, r)
            } else {
                numbers(rng, 2, r, Shape::Free)
            }
        }
        Kind::Points { min_len, each } => {
            let n = (rng.next_u64() % 5) as usize + min_len.saturating_sub(1);
            let points: Vec<String> = (0..n).map(|_| numbers(rng, 2, each, Shape::Free)).collect();
            format!("[{}]", points.join(", "))
        }
        Kind::Text => "\"generated\"".into(),
        Kind::Texts => "[\"IfcSpace\"]".into(),
        Kind::Path => path_value(rng, key.path, dir),
        Kind::Paths => format!("[{}]", path_value(rng, "forest.model", dir)),
        Kind::Choice(names) => {
            if bad(rng) {
                "\"bogus\"".into()
            } else {
                format!(
                    "\"{}\"",
                    names[(rng.next_u64() % names.len() as u64) as usize]
                )
            }
        }
        Kind::Bool if bad(rng) => "3".into(),
        Kind::Bool => ["true", "false"][(rng.next_u64() % 2) as usize].into(),
        Kind::Table(_) | Kind::Tables(_) => unreachable!("tables are written by `table`"),
    }
}

/// The keys directly in the table at `prefix`: the required ones, a random subset of the optional
/// ones, kept to the table's rules (unless this draw is a bad one), then its sub-tables.
fn table(rng: &mut Rng, keys: &[Key], prefix: &str, header: &str, dir: &Path, out: &mut String) {
    let parent = |k: &Key| k.path.rsplit_once('.').map_or("", |(p, _)| p).to_string();
    let leaf = |k: &Key| {
        k.path
            .rsplit_once('.')
            .map_or(k.path, |(_, n)| n)
            .to_string()
    };
    let children: Vec<&Key> = keys.iter().filter(|k| parent(k) == prefix).collect();
    let mut chosen: Vec<String> = children
        .iter()
        .filter(|k| {
            let keep = if k.default == REQUIRED {
                !bad(rng)
            } else if FILE_BOUND.contains(&k.path) {
                bad(rng)
            } else {
                rng.next_u64().is_multiple_of(3)
            };
            // The heightmap stays: a missing terrain file is one case, not most of them.
            keep || k.path == "terrain.heightmap"
        })
        .map(|k| leaf(k))
        .collect();
    let own = keys.iter().find(|k| k.path == prefix);
    if let Some(Kind::Table(rules) | Kind::Tables(rules)) = own.map(|k| k.kind) {
        if !bad(rng) {
            keep_rules(rng, rules, &mut chosen);
        }
    }
    if !header.is_empty() {
        out.push_str(&format!("\n{header}\n"));
    }
    for k in children
        .iter()
        .filter(|k| !is_table(k) && chosen.contains(&leaf(k)))
    {
        out.push_str(&format!("{} = {}\n", leaf(k), value(rng, k, dir)));
    }
    for k in children
        .iter()
        .filter(|k| is_table(k) && chosen.contains(&leaf(k)))
    {
        let count = match k.kind {
            Kind::Tables(_) => 1 + (rng.next_u64() % 2) as usize,
            _ => 1,
        };
        for _ in 0..count {
            let header = match k.kind {
                Kind::Tables(_) => format!("[[{}]]", k.path),
                _ => format!("[{}]", k.path),
            };
            table(rng, keys, k.path, &header, dir, out);
        }
    }
}

/// Adds or drops keys of `chosen` until every rule holds.
fn keep_rules(rng: &mut Rng, rules: &[Rule], chosen: &mut Vec<String>) {
    let drop = |chosen: &mut Vec<String>, k: &str| chosen.retain(|c| c != k);
    let add = |chosen: &mut Vec<String>, k: &str| {
        if !chosen.iter().any(|c| c == k) {
            chosen.push(k.to_string());
        }
    };
    for rule in rules {
        match *rule {
            Rule::OneOf(groups) => {
                let pick = (rng.next_u64() % groups.len() as u64) as usize;
                for (i, g) in groups.iter().enumerate() {
                    for k in g.iter() {
                        if i == pick {
                            add(chosen, k);
                        } else {
                            drop(chosen, k);
                        }
                    }
                }
            }
            Rule::AtMostOne(keys) => {
                for k in keys.iter().skip(1) {
                    drop(chosen, k);
                }
            }
            Rule::Excludes(a, others) => {
                if chosen.iter().any(|c| c == a) {
                    for k in others {
                        drop(chosen, k);
                    }
                }
            }
            Rule::Together(a, b) | Rule::Needs(a, b) => {
                if chosen.iter().any(|c| c == a) {
                    add(chosen, b);
                } else if matches!(rule, Rule::Together(..)) {
                    drop(chosen, b);
                }
            }
        }
    }
}

fn is_table(k: &Key) -> bool {
    matches!(k.kind, Kind::Table(_) | Kind::Tables(_))
}

/// Random flags for `render`: (flag, legal values, bad values).
fn flags(rng: &mut Rng) -> Vec<String> {
    let choices: [(&str, &[&str], &[&str]); 10] = [
        ("--tau", &["0", "1", "16", "1e30"], &["-1", "nan"]),
        ("--fade-band", &["0", "0.1", "1"], &["2", "nan"]),
        ("--fov", &["1", "60", "179"], &["0", "180", "inf"]),
        (
            "--sun",
            &["135,20", "0,90", "-720,0"],
            &["0,-5", "nan,10", "1,2,3"],
        ),
        ("--ao", &["off", "low", "ultra"], &["max"]),
        ("--ao-radius", &["0.5", "8", "1000"], &["0", "-3", "inf"]),
        ("--render-scale", &["0.1", "0.5", "1"], &["0", "2"]),
        (
            "--upscale",
            &["auto", "bilinear", "catmull-rom"],
            &["cubic"],
        ),
        ("--time", &["0", "12.5", "-3"], &["nan", "inf"]),
        (
            "--camera",
            &["0,500,0,45,-20", "0,0,0,0,0", "1e6,1e6,1e6,0,90"],
            &["nan,0,0,0,0", "1,2,3"],
        ),
    ];
    let mut out = Vec::new();
    for (flag, legal, wrong) in choices {
        if rng.next_u64().is_multiple_of(4) {
            let values = if bad(rng) { wrong } else { legal };
            out.push(flag.to_string());
            out.push(values[(rng.next_u64() % values.len() as u64) as usize].to_string());
        }
    }
    out
}

/// What one case did.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord, Clone, Copy)]
enum Outcome {
    Rendered,
    Refused,
}

/// Runs `render` on a generated scene; `Err` says how the case broke the property.
fn run_case(seed: u64, dir: &Path) -> Result<(Outcome, String), String> {
    let mut rng = Rng::new(seed);
    // A third of the cases all legal, the rest with a few or many bad values.
    let rate = [0.0, 0.0, 0.01, 0.03, 0.1, 0.3][(rng.next_u64() % 6) as usize];
    BAD_RATE.with(|r| r.set(rate));
    let mut path_file = String::new();
    table(&mut rng, PATH_KEYS, "", "", dir, &mut path_file);
    std::fs::write(dir.join("path.toml"), &path_file).map_err(|e| e.to_string())?;
    let mut scene = String::new();
    table(&mut rng, SCENE_KEYS, "", "", dir, &mut scene);
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, &scene).map_err(|e| e.to_string())?;
    let out = dir.join("frame.png");
    let _ = std::fs::remove_file(&out);
    let flags = flags(&mut rng);
    let describe = || format!("seed {seed}, flags {flags:?}, scene:\n{scene}\npath:\n{path_file}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_heritage-lod"))
        .arg("render")
        .arg(&scene_path)
        .args(["--size", "96x64", "--out"])
        .arg(&out)
        .args(&flags)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if start.elapsed() > CASE_LIMIT {
            let _ = child.kill();
            return Err(format!("ran past {CASE_LIMIT:?}: {}", describe()));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    if let Some(mut pipe) = child.stderr.take() {
        use std::io::Read;
        let _ = pipe.read_to_string(&mut stderr);
    }
    let errors = stderr.lines().filter(|l| l.starts_with("error:")).count();
    if stderr.contains("panicked") {
        return Err(format!("panicked: {stderr}\n{}", describe()));
    }
    match status.code() {
        Some(0) => {
            let image = image::open(&out)
                .map_err(|e| format!("exit 0 but {}: {e}\n{}", out.display(), describe()))?
                .to_rgba8();
            let first = image.get_pixel(0, 0);
            // Uniform only where nothing is in view, and then the render must have said so.
            let said = stderr.contains("warning: nothing of the scene is in view");
            if image.pixels().all(|p| p == first) && !said {
                return Err(format!("a uniform image: {}", describe()));
            }
            Ok((Outcome::Rendered, String::new()))
        }
        Some(2) if errors == 1 => {
            if out.exists() {
                return Err(format!(
                    "refused but wrote {}: {}",
                    out.display(),
                    describe()
                ));
            }
            let line = stderr
                .lines()
                .find(|l| l.starts_with("error:"))
                .unwrap_or("");
            Ok((Outcome::Refused, line.to_string()))
        }
        code => Err(format!(
            "exit {code:?} with {errors} error lines: {stderr}\n{}",
            describe()
        )),
    }
}

#[test]
fn generated_scenes_and_flags_render_or_exit_2_with_one_error_line() {
    let cases: u64 = std::env::var("HERITAGE_LOD_PROPERTY_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(150);
    let first: u64 = std::env::var("HERITAGE_LOD_PROPERTY_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let dir = tempfile::tempdir().unwrap();
    write_tile_set(&dir.path().join("tiles"));
    let (mut rendered, mut refused) = (0, 0);
    let mut failures = Vec::new();
    let start = Instant::now();
    for seed in first..first + cases {
        match run_case(seed, dir.path()) {
            Ok((Outcome::Rendered, _)) => rendered += 1,
            Ok((Outcome::Refused, why)) => {
                refused += 1;
                println!("seed {seed}: {why}");
            }
            Err(e) => failures.push(e),
        }
    }
    println!(
        "{cases} cases from seed {first}: {rendered} rendered, {refused} refused, {} broke the property, in {:.1} s",
        failures.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    // The generator must reach both sides, or the property says little.
    assert!(
        rendered > 0 && refused > 0,
        "{rendered} rendered, {refused} refused"
    );
}
