//! The module graph: every `crate::…` path points up the layer list at the top of `src/lib.rs`,
//! clap lives only in the CLI, and no folder's files name each other in a cycle. A plain scan of the
//! source (comments and `#[cfg(test)]` modules left out).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The modules of the layer list in order.
fn layer_order() -> Vec<String> {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let start = lib
        .find("<!-- layers -->")
        .expect("lib.rs has a layer list");
    let end = lib
        .find("<!-- /layers -->")
        .expect("lib.rs's layer list ends");
    let mut order = Vec::new();
    for line in lib[start..end].lines() {
        let names = line.split(':').next().unwrap_or("");
        for part in names.split('`').skip(1).step_by(2) {
            order.push(part.to_string());
        }
    }
    order
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The file's code lines: comments dropped, and everything from a `#[cfg(test)]` on.
fn code_lines(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("#[cfg(test)]") {
            break;
        }
        if trimmed.starts_with("//") {
            continue;
        }
        let code = line.split("//").next().unwrap_or("");
        lines.push((i + 1, code.to_string()));
    }
    lines
}

/// Module path of a file under `src`, e.g. `["render", "mesh_pass"]` (`mod.rs`: its folder).
fn module_path(path: &Path) -> Vec<String> {
    let rel = path.strip_prefix(src()).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The identifiers following each `crate::` on a line.
fn crate_paths(line: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    for (at, _) in line.match_indices("crate::") {
        let before = line[..at].chars().last();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `heritage_lod_crate::`, not ours
        }
        let rest = &line[at + "crate::".len()..];
        let path: Vec<String> = rest
            .split("::")
            .map(|seg| {
                seg.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|seg| !seg.is_empty())
            .collect();
        if !path.is_empty() {
            found.push(path);
        }
    }
    found
}

#[test]
fn every_module_is_in_the_layer_list_once() {
    let order = layer_order();
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let declared: Vec<String> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';').to_string())
        .collect();
    assert!(declared.len() > 10, "{declared:?}");
    let listed: BTreeSet<&String> = order.iter().collect();
    assert_eq!(
        listed.len(),
        order.len(),
        "a module is listed twice: {order:?}"
    );
    let declared: BTreeSet<&String> = declared.iter().collect();
    assert_eq!(
        declared, listed,
        "lib.rs's modules and its layer list name the same modules"
    );
}

#[test]
fn every_crate_path_points_up_the_layers() {
    let order = layer_order();
    let rank = |m: &str| order.iter().position(|o| o == m);
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut down = Vec::new();
    for file in &files {
        let module = module_path(file);
        let Some(top) = module.first() else { continue };
        if top == "main" || top == "lib" {
            continue;
        }
        let own = rank(top)
            .unwrap_or_else(|| panic!("{}: {top} is not in the layer list", file.display()));
        for (n, line) in code_lines(file) {
            for path in crate_paths(&line) {
                let Some(target) = rank(&path[0]) else {
                    continue;
                };
                if target > own {
                    down.push(format!(
                        "{}:{n}: {top} (layer list {}) names crate::{} (later, {})",
                        file.display(),
                        own + 1,
                        path.join("::"),
                        target + 1
                    ));
                }
            }
        }
    }
    assert!(
        down.is_empty(),
        "paths that point down the layers:\n{}",
        down.join("\n")
    );
}

#[test]
fn clap_is_named_only_in_the_cli() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let cli = src().join("cli");
    let mut found = Vec::new();
    for file in files
        .iter()
        .filter(|f| !f.starts_with(&cli) && !f.ends_with("main.rs"))
    {
        for (n, line) in code_lines(file) {
            if line.contains("clap::") || line.contains("#[arg(") || line.contains("#[command(") {
                found.push(format!("{}:{n}: {}", file.display(), line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "clap outside src/cli:\n{}",
        found.join("\n")
    );
}

/// Sibling files of one folder (not its `mod.rs`) that name each other, directly or round a loop.
#[test]
fn no_folder_has_a_cycle_among_its_files() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    // folder -> file -> siblings it names
    let mut graphs: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for file in &files {
        if file
            .file_name()
            .is_some_and(|n| n == "mod.rs" || n == "lib.rs" || n == "main.rs")
        {
            continue;
        }
        let module = module_path(file);
        let (name, folder) = module.split_last().unwrap();
        let siblings: BTreeSet<String> = std::fs::read_dir(file.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| p.file_stem().unwrap().to_string_lossy().to_string())
            .filter(|s| s != name && s != "mod")
            .collect();
        let mut named = BTreeSet::new();
        for (_, line) in code_lines(file) {
            let mut paths: Vec<Vec<String>> = crate_paths(&line)
                .into_iter()
                .filter(|p| p.len() > folder.len() && p[..folder.len()] == folder[..])
                .map(|p| p[folder.len()..].to_vec())
                .collect();
            for (at, _) in line.match_indices("super::") {
                let seg: String = line[at + 7..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                paths.push(vec![seg]);
            }
            for p in paths {
                if siblings.contains(&p[0]) {
                    named.insert(p[0].clone());
                }
            }
        }
        graphs
            .entry(folder.to_vec())
            .or_default()
            .insert(name.clone(), named);
    }
    let mut cycles = Vec::new();
    for (folder, graph) in &graphs {
        for start in graph.keys() {
            // Depth-first search for a path back to `start`.
            let mut stack = vec![(start.clone(), vec![start.clone()])];
            let mut seen = BTreeSet::new();
            while let Some((at, route)) = stack.pop() {
                for next in graph.get(&at).into_iter().flatten() {
                    if next == start {
                        let mut r = route.clone();
                        r.push(start.clone());
                        cycles.push(format!("{}: {}", folder.join("/"), r.join(" -> ")));
                    } else if seen.insert(next.clone()) {
                        let mut r = route.clone();
                        r.push(next.clone());
                        stack.push((next.clone(), r));
                    }
                }
            }
        }
    }
    assert!(
        cycles.is_empty(),
        "cycles among a folder's files:\n{}",
        cycles.join("\n")
    );
}

/// Longest a function may be, lines from its `fn` to its closing brace.
const MAX_FUNCTION_LINES: usize = 100;

#[test]
fn no_function_is_over_100_lines() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut long = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let trimmed = line.trim_start();
            let is_fn = [
                "fn ",
                "pub fn ",
                "pub(crate) fn ",
                "pub(super) fn ",
                "async fn ",
            ]
            .iter()
            .any(|p| trimmed.starts_with(p));
            if !is_fn || trimmed.ends_with(';') {
                continue;
            }
            let indent = &line[..line.len() - trimmed.len()];
            let close = format!("{indent}}}");
            if trimmed.ends_with('}') {
                continue; // a one-line function
            }
            let Some(end) = lines[i..].iter().position(|l| *l == close) else {
                continue;
            };
            let count = end + 1;
            if count > MAX_FUNCTION_LINES {
                let name: String = trimmed
                    .split("fn ")
                    .nth(1)
                    .unwrap_or("")
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                long.push(format!(
                    "{}:{}: {name} ({count} lines)",
                    file.display(),
                    i + 1
                ));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FUNCTION_LINES} lines:\n{}",
        long.join("\n")
    );
}
