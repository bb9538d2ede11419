//! `heritage-lod inspect`: what a scene, a model or a heightmap contains: triangles at full detail,
//! LOD chains with their errors, load time per stage, bounds and named parts; a heightmap's format,
//! georeference, spacing, extent, heights, nulls and the memory it will need.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;

use crate::mesh::gltf_load::load_gltf;
use crate::mesh::lod::LodChain;
use crate::scene::{default_scene_path, load_scene, sidecar};
use crate::terrain::heightmap::{HeightSource, Heightmap};
use crate::terrain::tiles::read::TileSet;

/// What `inspect` reports on.
#[derive(Clone, Debug, Default)]
pub struct InspectConfig {
    /// Scene file or bundled scene name (`None`: the default scene), a `.glb` model, or a heightmap
    /// (`.tif`, `.hgt`, `.asc`, `.png`), or a tile set's folder.
    pub file: Option<PathBuf>,
    /// List a model's named parts with their boxes.
    pub parts: bool,
}

/// Prints the report.
pub fn run_inspect(args: &InspectConfig) -> Result<()> {
    let path = args
        .file
        .as_deref()
        .map_or_else(default_scene_path, crate::scene::resolve_scene_path);
    let is_model = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"));
    let is_heightmap = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        ["tif", "tiff", "hgt", "asc", "png"]
            .iter()
            .any(|h| e.eq_ignore_ascii_case(h))
    });
    if is_heightmap {
        return inspect_heightmap(&path);
    }
    let location = path.to_string_lossy();
    if path.is_dir() || crate::terrain::tiles::fetch::is_url(&location) {
        return inspect_tileset(&location);
    }
    if is_model {
        return inspect_model(&path, args.parts);
    }
    let start = Instant::now();
    let scene = load_scene(&path)?;
    let load_s = start.elapsed().as_secs_f64();
    println!("{}: {}", path.display(), scene.label);
    for warning in &scene.warnings {
        println!("  warning: {warning}");
    }
    println!("  terrain: {}", scene.terrain.label);
    let hm = &scene.terrain.heightmap;
    let extent = hm.data_extent_m();
    println!(
        "    grid {}², spacing {:.2} × {:.2} m, extent {:.0} × {:.0} m, heights {:.0}..{:.0} m, {} full-resolution triangles",
        hm.side(),
        hm.spacing_m().x,
        hm.spacing_m().y,
        extent.x,
        extent.y,
        hm.height_range_m().0,
        hm.height_range_m().1,
        scene.terrain.full_resolution_triangles()
    );
    let o = &scene.objects;
    for (i, m) in o.models.iter().enumerate() {
        let count = o.trees.iter().filter(|t| t.model == i as u32).count()
            + o.buildings
                .iter()
                .filter(|b| b.instance.model == i as u32)
                .count()
            + o.movers.iter().filter(|v| v.model == i as u32).count();
        println!(
            "  model {i} {:?} \"{}\": {} instance(s), impostor below {:?} px",
            m.role, m.name, count, m.impostor_below_px
        );
        print_chain(&m.chain);
        if let Some(cards) = m.impostor_cards() {
            use crate::mesh::impostor_views::{max_view_angle, VIEWS_PER_SIDE, VIEW_TEXELS};
            println!(
                "    impostor: {VIEWS_PER_SIDE}² views of {VIEW_TEXELS}² texels, crown radius {:.2} m, \
                 worst view angle {:.1}°, error bound at 100 m {:.2} m, 300 m {:.2} m",
                cards.radius,
                max_view_angle().to_degrees(),
                cards.error_m(glam::Vec3::X, 100.0, 1.0),
                cards.error_m(glam::Vec3::X, 300.0, 1.0),
            );
        }
    }
    println!(
        "  triangles at full detail: {} (terrain {}, objects {})",
        scene.full_detail_triangles(),
        scene.terrain.full_resolution_triangles(),
        o.full_detail_triangles()
    );
    let stages: Vec<String> = scene
        .load_times_ms
        .iter()
        .map(|(n, ms)| format!("{n} {ms:.0} ms"))
        .collect();
    println!("  load: {load_s:.2} s ({})", stages.join(", "));
    if let Some(p) = &scene.camera_path {
        println!(
            "  camera path: {} keys, {:.1} s",
            p.keys.len(),
            p.duration_s()
        );
    }
    Ok(())
}

fn print_chain(chain: &LodChain) {
    for (l, level) in chain.levels.iter().enumerate() {
        println!(
            "    level {l}: {:>7} triangles, error {:.3} m ({:?})",
            level.mesh.triangle_count(),
            level.error_m,
            level.origin
        );
    }
}

/// A heightmap's format, georeference, metres, heights, nulls and memory.
/// A tile set written by `heritage-lod tile` (a folder or a base URL): what it holds, per level,
/// and, in a folder, whether every tile holding data has its file.
fn inspect_tileset(location: &str) -> Result<()> {
    let set = TileSet::open_location(location)?;
    let dir =
        (!crate::terrain::tiles::fetch::is_url(location)).then(|| std::path::Path::new(location));
    let p = &set.index.params;
    println!("{location}: tile set of {}", p.source);
    println!(
        "  {}² grid ({}×{} samples of data) at {:.2} × {:.2} m, heights {:.1} .. {:.1} m; {}-cell tiles, {} nodes of {} cells",
        p.side,
        p.data_size[0],
        p.data_size[1],
        p.spacing_m[0],
        p.spacing_m[1],
        set.index.height_range_m[0],
        set.index.height_range_m[1],
        p.tile_cells,
        set.index.nodes,
        p.patch_cells
    );
    let mut missing = 0u64;
    for level in &set.index.levels {
        let files = set
            .layout
            .tiles(level.level)
            .filter(|id| set.has_data(*id))
            .filter(|id| {
                let there =
                    dir.is_none_or(|d| crate::terrain::tiles::index::tile_path(d, *id).exists());
                missing += u64::from(!there);
                there
            })
            .count();
        println!(
            "  level {}: stride {}, {} of {}² tiles hold data ({files} files), geometric error ≤ {:.3} m",
            level.level, level.stride, level.tiles_written, level.tiles_per_side, level.max_error_m
        );
    }
    if missing > 0 {
        anyhow::bail!("{location}: {missing} tiles holding data have no file");
    }
    Ok(())
}

fn inspect_heightmap(path: &std::path::Path) -> Result<()> {
    let options = sidecar::options_for(path)?;
    let start = Instant::now();
    let map = Heightmap::load(&HeightSource::Image(path.to_path_buf()), &options)?;
    let load_s = start.elapsed().as_secs_f64();
    let p = map.provenance();
    let info = &p.info;
    let layout = if info.layout.is_empty() {
        String::new()
    } else {
        format!(", {}", info.layout)
    };
    println!(
        "{}: {}, {}{layout}",
        path.display(),
        info.format,
        info.sample_type
    );
    let (fw, fh) = p.file_size;
    let nodata = info.nodata.map_or("no nodata value".to_string(), |v| {
        if v.abs() >= 1e7 {
            format!("nodata {v:e}")
        } else {
            format!("nodata {v}")
        }
    });
    println!(
        "  file: {fw}×{fh} samples, {nodata}, {} null samples",
        info.null_samples
    );
    match &p.georef {
        Some(g) => {
            let (nw, se) = g.bounds(fw, fh);
            println!(
                "  georeference: {}, {}, cell {} × {}, bounds x {} .. {}, y {} .. {}",
                g.crs_summary(),
                if g.pixel_is_point {
                    "PixelIsPoint"
                } else {
                    "PixelIsArea"
                },
                g.step.x.abs(),
                g.step.y.abs(),
                nw.x,
                se.x,
                se.y,
                nw.y
            );
        }
        None => println!("  georeference: none"),
    }
    println!("  {}", map.summary());
    for note in &p.notes {
        println!("  note: {note}");
    }
    let side = u64::from(map.side());
    let mib = |bytes: u64| bytes as f64 / (1024.0 * 1024.0);
    println!(
        "  padded to {side}×{side} = {} samples: {:.1} MiB of heights in memory, {:.1} MiB on the GPU (heights and normals); {} null in all",
        side * side,
        mib(side * side * 4),
        mib(side * side * 8),
        map.null_count()
    );
    println!("  read in {:.2} s", load_s);
    Ok(())
}

/// A glTF model's triangles, vertices, textures, bounds and (with `parts`) its named parts.
fn inspect_model(path: &std::path::Path, parts: bool) -> Result<()> {
    let mesh = load_gltf(path)?;
    let b = mesh.bounds();
    println!(
        "{}: {} triangles, {} vertices, {} textures, bounds {:.2?} .. {:.2?}",
        path.display(),
        mesh.triangle_count(),
        mesh.vertices.len(),
        mesh.textures.len(),
        b.min.to_array(),
        b.max.to_array()
    );
    if parts {
        for p in &mesh.parts {
            let part = crate::mesh::Mesh {
                vertices: mesh.vertices.clone(),
                indices: mesh.indices
                    [p.first_index as usize..(p.first_index + p.index_count) as usize]
                    .to_vec(),
                ..Default::default()
            };
            let mut part = part;
            part.compact();
            let pb = part.bounds();
            println!(
                "  {:<60} {:>7} tris  {:.2?} .. {:.2?}",
                p.name,
                p.index_count / 3,
                pb.min.to_array(),
                pb.max.to_array()
            );
        }
    }
    Ok(())
}
