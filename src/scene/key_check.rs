//! Checks a TOML file against a key table (`keys/`) before serde reads it: every key known, every
//! value of its type and within its range, every table's rules kept. The first failure is one
//! message with the line, column, source line, key, value and what is allowed.

use std::ops::Range as Span;

use toml::de::{DeTable, DeValue};
use toml::Spanned;

use super::file::toml_error;
use super::keys::{grid_side, Key, Kind, Range, Rule, Shape, REQUIRED};

/// Checks `text` against `keys`; the error names the line and key.
pub fn check(text: &str, keys: &[Key]) -> Result<(), String> {
    let root = DeTable::parse(text).map_err(|e| toml_error(text, &e))?;
    let checker = Checker { text, keys };
    checker
        .table("", root.get_ref(), root.span())
        .map_err(|(span, message)| checker.at(span, &message))
}

type Failure = (Span<usize>, String);

struct Checker<'a> {
    text: &'a str,
    keys: &'a [Key],
}

impl Checker<'_> {
    /// "line L, column C (`source`): message".
    fn at(&self, span: Span<usize>, message: &str) -> String {
        let before = &self.text[..span.start.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        let source = self.text.lines().nth(line - 1).unwrap_or("").trim();
        format!("line {line}, column {column} (`{source}`): {message}")
    }

    fn key(&self, path: &str) -> Option<&Key> {
        self.keys.iter().find(|k| k.path == path)
    }

    /// The keys of the table at `prefix` ("" for the file's top).
    fn table(&self, prefix: &str, table: &DeTable, span: Span<usize>) -> Result<(), Failure> {
        for (name, value) in table {
            let path = join(prefix, name.get_ref());
            let Some(key) = self.key(&path) else {
                let known: Vec<&str> = self
                    .keys
                    .iter()
                    .filter(|k| parent(k.path) == prefix)
                    .map(|k| leaf(k.path))
                    .collect();
                return Err((
                    name.span(),
                    format!(
                        "unknown key `{path}`; {} takes {}",
                        if prefix.is_empty() {
                            "the file"
                        } else {
                            prefix
                        },
                        known.join(", ")
                    ),
                ));
            };
            self.value(key, value)?;
        }
        for key in self.keys.iter().filter(|k| parent(k.path) == prefix) {
            if key.default == REQUIRED && !table.contains_key(leaf(key.path)) {
                return Err((
                    span.clone(),
                    format!("`{}` is missing ({})", key.path, describe_kind(key)),
                ));
            }
        }
        Ok(())
    }

    fn value(&self, key: &Key, value: &Spanned<DeValue>) -> Result<(), Failure> {
        let span = value.span();
        let checked = match (key.kind, value.get_ref()) {
            (Kind::Table(rules), DeValue::Table(t)) => {
                self.table(key.path, t, span.clone())?;
                rules_hold(rules, t).map_err(|why| format!("(this table): {why}"))
            }
            (Kind::Tables(rules), DeValue::Array(items)) => return self.tables(key, rules, items),
            (Kind::Points { min_len, each }, DeValue::Array(points)) => {
                return points_hold(key, (min_len, each), points, span)
            }
            (kind, v) => scalar(key, kind, v),
        };
        checked.map_err(|what| (span, format!("`{}` {what}", key.path)))
    }

    /// Each table of an array of tables (`[[forest]]`), with its rules.
    fn tables(&self, key: &Key, rules: &[Rule], items: &[Spanned<DeValue>]) -> Result<(), Failure> {
        for (i, item) in items.iter().enumerate() {
            let DeValue::Table(t) = item.get_ref() else {
                return Err((item.span(), wrong_type(key, item.get_ref())));
            };
            self.table(key.path, t, item.span())?;
            rules_hold(rules, t)
                .map_err(|why| (item.span(), format!("[[{}]] {}: {why}", key.path, i + 1)))?;
        }
        Ok(())
    }
}

/// "`key` is the integer 3, not string": the value's type against the key's.
fn wrong_type(key: &Key, v: &DeValue) -> String {
    format!("`{}` is {}, not {}", key.path, shown(v), describe_kind(key))
}

/// A value that is not a table: its type and range. The message follows the key's name.
fn scalar(key: &Key, kind: Kind, v: &DeValue) -> Result<(), String> {
    let wrong = || Err(format!("is {}, not {}", shown(v), describe_kind(key)));
    let unit = key.unit;
    match (kind, v) {
        (Kind::Number(range), v) => match number(v) {
            Some(n) if range.contains(n) => Ok(()),
            Some(n) => Err(format!(
                "= {} must be {} {unit}",
                show_number(n),
                range.describe()
            )),
            None => wrong(),
        },
        (Kind::Integer { lo, hi }, DeValue::Integer(i)) => {
            match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(n) if (lo..=hi).contains(&n) => Ok(()),
                _ => Err(format!("= {i} must be {} {unit}", kind.allowed())),
            }
        }
        (Kind::GridSide, DeValue::Integer(i)) => {
            let n = i64::from_str_radix(i.as_str(), i.radix()).unwrap_or(i64::MAX);
            grid_side(n).map_err(|why| format!("= {i}: {why}"))
        }
        (Kind::Numbers { len, each, shape }, DeValue::Array(items)) => {
            let Some(v) = numbers(items) else {
                return wrong();
            };
            if v.len() != len {
                return Err(format!("needs {len} numbers, not {}", v.len()));
            }
            all_within(&v, each, unit)?;
            shape_holds(shape, &v).map_err(|why| format!("= {v:?}: {why}"))
        }
        (Kind::NumberOrPair(range), v) => {
            let values = match v {
                DeValue::Array(items) => numbers(items).filter(|n| n.len() == 2),
                other => number(other).map(|n| vec![n]),
            };
            match values {
                Some(values) => all_within(&values, range, unit),
                None => wrong(),
            }
        }
        (Kind::Path, DeValue::String(s)) if s.is_empty() => Err("is an empty path".into()),
        (Kind::Text | Kind::Path, DeValue::String(_)) | (Kind::Bool, DeValue::Boolean(_)) => Ok(()),
        (Kind::Texts | Kind::Paths, DeValue::Array(items)) => {
            if items.iter().all(|i| i.get_ref().is_str()) {
                Ok(())
            } else {
                wrong()
            }
        }
        (Kind::Choice(names), DeValue::String(s)) => {
            if names.contains(&s.as_ref()) {
                Ok(())
            } else {
                Err(format!(
                    "= \"{s}\" must be one of {}",
                    kind.type_name().replace("\\|", "|")
                ))
            }
        }
        _ => wrong(),
    }
}

/// Every value within `range`, or which one is not.
fn all_within(values: &[f64], range: Range, unit: &str) -> Result<(), String> {
    match values.iter().find(|n| !range.contains(**n)) {
        Some(bad) => Err(format!(
            "has {}: each must be {} {unit}",
            show_number(*bad),
            range.describe()
        )),
        None => Ok(()),
    }
}

/// A list of `[x, z]` points: how many, and each point's coordinates.
fn points_hold(
    key: &Key,
    (min_len, each): (usize, Range),
    points: &[Spanned<DeValue>],
    span: Span<usize>,
) -> Result<(), Failure> {
    if points.len() < min_len {
        return Err((
            span,
            format!(
                "`{}` needs at least {min_len} points, not {}",
                key.path,
                points.len()
            ),
        ));
    }
    for p in points {
        let xz = match p.get_ref() {
            DeValue::Array(xz) => numbers(xz),
            _ => None,
        };
        if !xz.is_some_and(|v| v.len() == 2 && v.iter().all(|n| each.contains(*n))) {
            return Err((
                p.span(),
                format!(
                    "`{}`: each point must be [x, z], {} {}",
                    key.path,
                    each.describe(),
                    key.unit
                ),
            ));
        }
    }
    Ok(())
}

/// "a number above 0, at most 1e6 (m per raw unit)": the type and range, for a wrong-type error.
fn describe_kind(key: &Key) -> String {
    if let Kind::Table(_) | Kind::Tables(_) = key.kind {
        return format!("{}: {}", key.kind.type_name(), key.about);
    }
    let allowed = key.kind.allowed();
    let unit = if key.unit.is_empty() {
        String::new()
    } else {
        format!(" ({})", key.unit)
    };
    let type_name = key.kind.type_name().replace("\\|", "|");
    if allowed.is_empty() {
        format!("{type_name}{unit}")
    } else {
        format!("{type_name}, {allowed}{unit}")
    }
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

fn parent(path: &str) -> &str {
    path.rsplit_once('.').map_or("", |(p, _)| p)
}

fn leaf(path: &str) -> &str {
    path.rsplit_once('.').map_or(path, |(_, l)| l)
}

/// A TOML integer or float as f64 (±inf and nan included, so the range check names them).
fn number(v: &DeValue) -> Option<f64> {
    match v {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
            .ok()
            .map(|n| n as f64),
        DeValue::Float(f) => f.as_str().parse::<f64>().ok(),
        _ => None,
    }
}

fn numbers(items: &[Spanned<DeValue>]) -> Option<Vec<f64>> {
    items.iter().map(|i| number(i.get_ref())).collect()
}

fn show_number(n: f64) -> String {
    if n.is_nan() {
        "nan".into()
    } else {
        format!("{n}")
    }
}

/// A value's type as the error names it.
fn shown(v: &DeValue) -> String {
    match v {
        DeValue::String(s) => format!("the string \"{s}\""),
        DeValue::Integer(i) => format!("the integer {i}"),
        DeValue::Float(f) => format!("the number {f}"),
        DeValue::Boolean(b) => format!("{b}"),
        DeValue::Datetime(d) => format!("the date {d}"),
        DeValue::Array(a) => format!("a list of {}", a.len()),
        DeValue::Table(_) => "a table".into(),
    }
}

fn shape_holds(shape: Shape, v: &[f64]) -> Result<(), String> {
    match shape {
        Shape::Free => Ok(()),
        Shape::NonZero if v.iter().map(|c| c * c).sum::<f64>().sqrt() > 1e-6 => Ok(()),
        Shape::NonZero => Err("must not be the zero vector (it is a direction)".into()),
        Shape::Ascending if v[0] <= v[1] => Ok(()),
        Shape::Ascending => Err("must be [min, max] with min ≤ max".into()),
        Shape::Bounds if v[0] < v[2] && v[1] < v[3] => Ok(()),
        Shape::Bounds => {
            Err("west must be less than east and north less than south (z grows south)".into())
        }
    }
}

fn rules_hold(rules: &[Rule], table: &DeTable) -> Result<(), String> {
    let has = |k: &str| table.contains_key(k);
    for rule in rules {
        let holds = match rule {
            Rule::OneOf(groups) => {
                let whole = groups.iter().filter(|g| g.iter().all(|k| has(k))).count();
                let touched = groups.iter().filter(|g| g.iter().any(|k| has(k))).count();
                whole == 1 && touched == 1
            }
            Rule::AtMostOne(keys) => keys.iter().filter(|k| has(k)).count() <= 1,
            Rule::Together(a, b) => has(a) == has(b),
            Rule::Needs(a, b) => !has(a) || has(b),
            Rule::Excludes(a, others) => !has(a) || !others.iter().any(|k| has(k)),
        };
        if !holds {
            return Err(rule.describe());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::keys::{PATH_KEYS, SCENE_KEYS};
    use super::*;

    const MINIMAL: &str = "[terrain]\nheightmap = \"a.png\"\n";

    /// `extra` after the terrain table (so top-level keys must be written before it: `top`).
    fn scene(extra: &str) -> Result<(), String> {
        check(&format!("{MINIMAL}{extra}"), SCENE_KEYS)
    }

    fn top(extra: &str) -> Result<(), String> {
        check(&format!("{extra}{MINIMAL}"), SCENE_KEYS)
    }

    #[test]
    fn a_minimal_scene_passes() {
        assert_eq!(scene(""), Ok(()));
    }

    #[test]
    fn refusals_name_the_line_key_value_and_range() {
        let e = scene("[terrain.upsample]\nside = 65537\n").unwrap_err();
        assert!(e.starts_with("line 4,"), "{e}");
        assert!(
            e.contains("terrain.upsample.side") && e.contains("8193"),
            "{e}"
        );
        let e = check(
            "sun_direction = [0.0, 0.0, 0.0]\n[terrain]\nheightmap = \"a\"\n",
            SCENE_KEYS,
        )
        .unwrap_err();
        assert!(e.starts_with("line 1,") && e.contains("zero vector"), "{e}");
        let e = scene("[[mover]]\nkind = \"bird\"\ncount = 3\nspeed_mps = 1\nabove_ground_m = inf\ncentre_m = [0, 0]\nradius_m = 5\n").unwrap_err();
        assert!(
            e.contains("mover.above_ground_m")
                && e.contains("inf")
                && e.contains("-1000 to 10,000"),
            "{e}"
        );
        let e = scene("[[forest]]\nprocedural = { kind = \"broadleaf\", triangles = 0 }\ncount = 1\ncentre_m = [0, 0]\nradius_m = 1\n").unwrap_err();
        assert!(
            e.contains("forest.procedural.triangles") && e.contains("100 to 1,000,000"),
            "{e}"
        );
        let e = scene("[shading]\nao_radius_m = nan\n").unwrap_err();
        assert!(e.contains("nan"), "{e}");
    }

    #[test]
    fn types_unknown_keys_missing_keys_and_rules_are_refused() {
        assert!(top("label = 3\n")
            .unwrap_err()
            .contains("is the integer 3, not string"));
        let e = top("colour = \"red\"\n").unwrap_err();
        assert!(
            e.contains("unknown key `colour`") && e.contains("sun_direction"),
            "{e}"
        );
        let e = check("[terrain]\nvertical_scale = 2\n", SCENE_KEYS).unwrap_err();
        assert!(e.contains("exactly one of `heightmap` or `tiles`"), "{e}");
        let e = check(
            "[terrain]\ntiles = \"set\"\nheightmap = \"a\"\n",
            SCENE_KEYS,
        )
        .unwrap_err();
        assert!(e.contains("exactly one of `heightmap` or `tiles`"), "{e}");
        let e = check(
            "[terrain]\ntiles = \"set\"\n[terrain.upsample]\nside = 4097\n",
            SCENE_KEYS,
        )
        .unwrap_err();
        assert!(
            e.contains("`tiles` cannot be given with") && e.contains("`upsample`"),
            "{e}"
        );
        assert_eq!(check("[terrain]\ntiles = \"set\"\n", SCENE_KEYS), Ok(()));
        let e = scene("[[forest]]\ncount = 1\ncentre_m = [0, 0]\nradius_m = 1\n").unwrap_err();
        assert!(
            e.contains("[[forest]] 1") && e.contains("`model` or `procedural`"),
            "{e}"
        );
        let e = scene("[[mover]]\nkind = \"cart\"\ncount = 1\nspeed_mps = 1\ncentre_m = [0, 0]\nwaypoints = [[0, 0], [1, 1]]\n").unwrap_err();
        assert!(e.contains("exactly one of"), "{e}");
        let e = scene("imagery_bounds_m = [0, 0, 1, 1]\n").unwrap_err();
        assert!(e.contains("`imagery_bounds_m` needs `imagery`"), "{e}");
        let e = scene("[terrain.oops]\n").unwrap_err();
        assert!(e.contains("unknown key `terrain.oops`"), "{e}");
        let e = check(
            "[terrain]\nheightmap = \"a\"\nimagery_bounds_m = [1, 0, 0, 1]\nimagery = \"i.png\"\n",
            SCENE_KEYS,
        )
        .unwrap_err();
        assert!(e.contains("west must be less than east"), "{e}");
    }

    #[test]
    fn every_bundled_scene_and_path_passes() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
        for (dir, keys) in [(root.clone(), SCENE_KEYS), (root.join("paths"), PATH_KEYS)] {
            let mut checked = 0;
            for entry in std::fs::read_dir(&dir).expect("assets/scenes") {
                let path = entry.expect("entry").path();
                if path.extension().is_some_and(|e| e == "toml") {
                    let text = std::fs::read_to_string(&path).expect("read");
                    assert_eq!(check(&text, keys), Ok(()), "{}", path.display());
                    checked += 1;
                }
            }
            assert!(checked >= 7, "{}: {checked} files", dir.display());
        }
    }

    #[test]
    fn path_files_are_checked_by_their_own_table() {
        let ok = "[[key]]\nt_s = 0\nposition_m = [0, 10, 0]\nyaw_deg = 0\npitch_deg = -10\n";
        assert_eq!(check(ok, PATH_KEYS), Ok(()));
        let e = check(&ok.replace("-10", "-95"), PATH_KEYS).unwrap_err();
        assert!(
            e.contains("key.pitch_deg") && e.contains("-90 to 90"),
            "{e}"
        );
        let e = check(&ok.replace("position_m = [0, 10, 0]\n", ""), PATH_KEYS).unwrap_err();
        assert!(e.contains("[[key]] 1"), "{e}");
    }
}
