//! Every key a scene file or camera path file may hold: its type, unit, default and allowed range,
//! and the rules between keys of one table. `key_check` validates a file against this table before
//! serde reads it, and the README's key list is generated from it (`markdown`), so the two cannot
//! drift.

mod path_table;
mod scene_table;

pub use path_table::PATH_KEYS;
pub use scene_table::SCENE_KEYS;

use crate::terrain::heightmap::{padded_side, DEFAULT_MAX_SAMPLES};

/// One key: `path` is dotted from the file's top (`forest.procedural.kind`; an array of tables
/// such as `[[forest]]` is one name for every element).
#[derive(Clone, Copy, Debug)]
pub struct Key {
    pub path: &'static str,
    pub kind: Kind,
    pub unit: &'static str,
    /// `REQUIRED`, or what applies when the key is absent.
    pub default: &'static str,
    pub about: &'static str,
}

/// What `default` says of a key that must be given.
pub const REQUIRED: &str = "required";

/// A closed or half-open interval of numbers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// The value must be above `lo`, not equal to it.
    pub lo_open: bool,
}

impl Range {
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_open: false,
        }
    }

    /// Above `lo`, at most `hi`.
    pub const fn above(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_open: true,
        }
    }

    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v <= self.hi && (v > self.lo || (!self.lo_open && v == self.lo))
    }

    pub fn describe(&self) -> String {
        if self.lo_open {
            format!("above {}, at most {}", number(self.lo), number(self.hi))
        } else {
            format!("{} to {}", number(self.lo), number(self.hi))
        }
    }
}

/// A number as a reader writes it: 100000 as 100,000.
fn number(v: f64) -> String {
    if v.abs() >= 1e15 || (v.fract() != 0.0 && v.abs() >= 1e7) {
        format!("{v:e}")
    } else if v.fract() == 0.0 && v.abs() >= 10_000.0 {
        let digits = format!("{}", v.abs() as u64);
        let mut grouped = String::new();
        for (i, c) in digits.chars().enumerate() {
            if i > 0 && (digits.len() - i) % 3 == 0 {
                grouped.push(',');
            }
            grouped.push(c);
        }
        format!("{}{grouped}", if v < 0.0 { "-" } else { "" })
    } else {
        format!("{v}")
    }
}

/// A fixed-length list of numbers and what must hold between them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Free,
    /// Not the zero vector (a direction, normalised on use).
    NonZero,
    /// `[min, max]` with min ≤ max.
    Ascending,
    /// `[west x, north z, east x, south z]` with west < east and north < south (z grows south).
    Bounds,
}

/// A rule between the keys of one table.
#[derive(Clone, Copy, Debug)]
pub enum Rule {
    /// Exactly one of these groups, each given whole.
    OneOf(&'static [&'static [&'static str]]),
    /// At most one of these keys.
    AtMostOne(&'static [&'static str]),
    /// Both or neither.
    Together(&'static str, &'static str),
    /// The first only with the second.
    Needs(&'static str, &'static str),
    /// The first never with any of the others.
    Excludes(&'static str, &'static [&'static str]),
}

impl Rule {
    pub fn describe(&self) -> String {
        let quoted = |keys: &[&str]| {
            keys.iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(" with ")
        };
        match self {
            Rule::OneOf(groups) => format!(
                "give exactly one of {}",
                groups
                    .iter()
                    .map(|g| quoted(g))
                    .collect::<Vec<_>>()
                    .join(" or ")
            ),
            Rule::AtMostOne(keys) => format!(
                "give at most one of {}",
                keys.iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Rule::Together(a, b) => format!("give `{a}` and `{b}` together"),
            Rule::Needs(a, b) => format!("`{a}` needs `{b}`"),
            Rule::Excludes(a, others) => format!(
                "`{a}` cannot be given with {}",
                others
                    .iter()
                    .map(|k| format!("`{k}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// A float or an integer in the range.
    Number(Range),
    Integer {
        lo: i64,
        hi: i64,
    },
    /// A terrain side in samples: from 2, with its padded (2^n + 1)² grid within the sample budget.
    GridSide,
    Numbers {
        len: usize,
        each: Range,
        shape: Shape,
    },
    /// One number for both axes, or `[x, z]`.
    NumberOrPair(Range),
    /// A list of `[x, z]` points, at least `min_len` of them.
    Points {
        min_len: usize,
        each: Range,
    },
    Text,
    Texts,
    Path,
    Paths,
    Choice(&'static [&'static str]),
    Bool,
    Table(&'static [Rule]),
    /// An array of tables (`[[forest]]`).
    Tables(&'static [Rule]),
}

impl Kind {
    /// The type as the README's table names it.
    pub fn type_name(&self) -> String {
        match self {
            Kind::Number(_) => "number".into(),
            Kind::Integer { .. } | Kind::GridSide => "integer".into(),
            Kind::Numbers { len, .. } => format!("{len} numbers"),
            Kind::NumberOrPair(_) => "number or [x, z]".into(),
            Kind::Points { .. } => "list of [x, z]".into(),
            Kind::Text => "string".into(),
            Kind::Texts => "list of strings".into(),
            Kind::Path => "path".into(),
            Kind::Paths => "list of paths".into(),
            Kind::Choice(names) => names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(" \\| "),
            Kind::Bool => "true \\| false".into(),
            Kind::Table(_) => "table".into(),
            Kind::Tables(_) => "array of tables".into(),
        }
    }

    /// What values are allowed, as the README and the errors say it.
    pub fn allowed(&self) -> String {
        match self {
            Kind::Number(r) => r.describe(),
            Kind::Integer { lo, hi: i64::MAX } => format!("any integer from {lo}"),
            Kind::Integer { lo, hi } => format!("{} to {}", number(*lo as f64), number(*hi as f64)),
            Kind::GridSide => format!(
                "2 to {} (its padded grid within {} samples)",
                largest_grid_side(),
                number(DEFAULT_MAX_SAMPLES as f64)
            ),
            Kind::Numbers { each, shape, .. } => {
                let rule = match shape {
                    Shape::Free => "",
                    Shape::NonZero => ", not all 0",
                    Shape::Ascending => ", min ≤ max",
                    Shape::Bounds => ", west < east, north < south",
                };
                format!("each {}{rule}", each.describe())
            }
            Kind::NumberOrPair(r) => format!("each {}", r.describe()),
            Kind::Points { min_len, each } => {
                format!(
                    "at least {min_len} points, each coordinate {}",
                    each.describe()
                )
            }
            Kind::Table(rules) | Kind::Tables(rules) => rules
                .iter()
                .map(Rule::describe)
                .collect::<Vec<_>>()
                .join("; "),
            Kind::Text | Kind::Texts | Kind::Path | Kind::Paths | Kind::Choice(_) | Kind::Bool => {
                String::new()
            }
        }
    }
}

/// The largest terrain side whose padded grid fits the sample budget.
pub fn largest_grid_side() -> u64 {
    let mut side = 2u64;
    while padded_side((side * 2 - 1) as u32, 1).pow(2) <= DEFAULT_MAX_SAMPLES {
        side = side * 2 - 1;
    }
    side
}

/// A terrain side from 2 whose padded grid fits the budget; the refusal gives the size it needs.
pub fn grid_side(side: i64) -> Result<(), String> {
    if side < 2 {
        return Err("a terrain side must be at least 2 samples".into());
    }
    let padded = padded_side(side.min(i64::from(u32::MAX)) as u32, 1);
    let samples = padded.saturating_mul(padded);
    if samples <= DEFAULT_MAX_SAMPLES {
        return Ok(());
    }
    Err(format!(
        "pads to a {padded}² grid: {samples} samples, {:.1} GB as f32, over the budget of {DEFAULT_MAX_SAMPLES} samples ({} is the largest side that fits)",
        samples as f64 * 4.0 / 1e9,
        largest_grid_side()
    ))
}

/// The scene key at `path` (a programming error if it is not in the table).
pub fn scene_key(path: &str) -> &'static Key {
    SCENE_KEYS
        .iter()
        .find(|k| k.path == path)
        .unwrap_or_else(|| panic!("no scene key {path}"))
}

impl Key {
    /// Checks a number given for this key elsewhere (a command-line flag), with the same range.
    pub fn check_number(&self, v: f64) -> Result<(), String> {
        let integer = || v.fract() == 0.0 && v.is_finite();
        let ok = match self.kind {
            Kind::Number(range) => range.contains(v),
            Kind::Integer { lo, hi } => integer() && v >= lo as f64 && v <= hi as f64,
            Kind::GridSide if integer() => return grid_side(v as i64),
            Kind::Numbers { each, .. } | Kind::NumberOrPair(each) => each.contains(v),
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            let unit = if self.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", self.unit)
            };
            let allowed = match self.kind {
                Kind::Numbers { each, .. } | Kind::NumberOrPair(each) => each.describe(),
                _ => self.kind.allowed(),
            };
            Err(format!("must be {allowed}{unit}"))
        }
    }
}

/// Positions and lengths anywhere on Earth and well past it, metres.
const WORLD_M: Range = Range::closed(-1e9, 1e9);
const ANY_DEGREES: Range = Range::closed(-1e6, 1e6);
const PITCH_DEGREES: Range = Range::closed(-90.0, 90.0);
const HEIGHT_ABOVE_GROUND_M: Range = Range::closed(-1000.0, 10_000.0);
/// A camera may look from far above (a whole region in view).
const EYE_ABOVE_GROUND_M: Range = Range::closed(-1000.0, 1e6);
const SEED: Kind = Kind::Integer {
    lo: 0,
    hi: i64::MAX,
};
const COORDINATES: Kind = Kind::Choice(&["local", "crs"]);
/// A world point `[x, y, z]`, metres.
const WORLD_POINT: Kind = Kind::Numbers {
    len: 3,
    each: WORLD_M,
    shape: Shape::Free,
};
/// A ground point `[x, z]`, metres.
const GROUND_POINT: Kind = Kind::Numbers {
    len: 2,
    each: WORLD_M,
    shape: Shape::Free,
};

/// The table as Markdown: one row per key, with its type, unit, default and allowed values.
pub fn markdown(keys: &[Key]) -> String {
    let mut out = String::from(
        "| key | type | unit | default | allowed | meaning |\n|---|---|---|---|---|---|\n",
    );
    for k in keys {
        let name = match k.kind {
            Kind::Tables(_) => format!("`[[{}]]`", k.path),
            Kind::Table(_) => format!("`[{}]`", k.path),
            _ => format!("`{}`", k.path),
        };
        out.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {} |\n",
            k.kind.type_name(),
            k.unit,
            k.default,
            k.kind.allowed(),
            k.about
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_grid_side_fits_and_the_next_does_not() {
        let side = largest_grid_side();
        assert_eq!(side, 8193);
        assert!(padded_side(side as u32, side as u32).pow(2) <= DEFAULT_MAX_SAMPLES);
        assert!(padded_side(side as u32 + 1, 1).pow(2) > DEFAULT_MAX_SAMPLES);
    }

    #[test]
    fn ranges_keep_their_ends() {
        assert!(Range::closed(0.0, 1.0).contains(0.0));
        assert!(!Range::above(0.0, 1.0).contains(0.0));
        assert!(Range::above(0.0, 1.0).contains(1.0));
        assert!(!Range::closed(0.0, 1.0).contains(f64::NAN));
        assert!(!Range::closed(-1e9, 1e9).contains(f64::INFINITY));
    }

    #[test]
    fn every_table_key_is_listed_before_its_keys() {
        for keys in [SCENE_KEYS, PATH_KEYS] {
            for (i, k) in keys.iter().enumerate() {
                if let Some((parent, _)) = k.path.rsplit_once('.') {
                    let at = keys.iter().position(|p| p.path == parent);
                    assert!(
                        at.is_some_and(|at| at < i),
                        "{} has no table before it",
                        k.path
                    );
                }
            }
        }
    }

    /// The README's key lists are this table; `HERITAGE_LOD_BLESS=1` rewrites them.
    #[test]
    fn the_readme_lists_the_keys_the_validator_checks() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
        let readme = std::fs::read_to_string(&path).expect("README.md");
        let mut updated = readme.clone();
        for (name, keys) in [("scene-keys", SCENE_KEYS), ("path-keys", PATH_KEYS)] {
            let begin = format!("<!-- {name}: generated from src/scene/keys/ -->\n");
            let end = format!("<!-- end {name} -->");
            let start = updated
                .find(&begin)
                .unwrap_or_else(|| panic!("README has no {begin}"))
                + begin.len();
            let stop = start
                + updated[start..]
                    .find(&end)
                    .unwrap_or_else(|| panic!("README has no {end}"));
            updated.replace_range(start..stop, &markdown(keys));
        }
        if std::env::var_os("HERITAGE_LOD_BLESS").is_some() {
            std::fs::write(&path, &updated).expect("write README.md");
        } else {
            assert!(
                updated == readme,
                "README.md's key tables differ from src/scene/keys/: run HERITAGE_LOD_BLESS=1 cargo test --lib keys"
            );
        }
    }
}
