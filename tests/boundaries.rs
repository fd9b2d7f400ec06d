//! The architecture's boundary: the physics, the engine, the measurements and
//! the scene builders do no I/O. Their
//! sources must not open files, print, or import an output crate; stage drivers and sinks do that.

use std::path::Path;

const FORBIDDEN: &[&str] = &[
    "std::fs",
    "std::io",
    "println!",
    "eprintln!",
    "print!",
    "dbg!",
    "use polars",
    "use mcap",
    "use rerun",
    "use indicatif",
    "std::time::Instant",
];

fn scan(dir: &Path, hits: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            scan(&path, hits);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).unwrap();
            for (n, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for f in FORBIDDEN {
                    if code.contains(f) {
                        hits.push(format!("{}:{}: {}", path.display(), n + 1, line.trim()));
                    }
                }
            }
        }
    }
}

#[test]
fn physics_and_engine_do_no_io() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut hits = Vec::new();
    for module in ["physics", "engine", "validate", "measure", "scene"] {
        scan(&root.join(module), &mut hits);
    }
    assert!(
        hits.is_empty(),
        "I/O in the pure modules:\n{}",
        hits.join("\n")
    );
}

/// The layers of ARCHITECTURE.md, lowest first: a module may import only from the layers below its own.
const LAYERS: &[&[&str]] = &[
    &["physics"],
    &["engine"],
    &["measure"],
    &["scene", "validate", "analysis"],
    &["record", "io", "stage", "bench"],
    &["export", "store", "tables"],
    &["pipeline"],
    &["drivers", "cluster"],
    &["runner"],
];

/// The top-level modules that a source text names by a `crate::` path (`crate::a::…` and each name
/// of `crate::{a, b::…}`), comments left out.
fn crate_paths(text: &str) -> Vec<String> {
    let mut names = Vec::new();
    let code: Vec<&str> = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect();
    let code = code.join("\n");
    let mut code = code.as_str();
    while let Some(at) = code.find("crate::") {
        code = &code[at + "crate::".len()..];
        if let Some(group) = code.strip_prefix('{') {
            // The group's items at its own depth (an item may hold a group of its own).
            let (mut depth, mut item) = (0, String::new());
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        names.push(first_name(&item));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(c);
            }
            names.push(first_name(&item));
        } else {
            let end = code
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(code.len());
            names.push(code[..end].to_owned());
        }
    }
    names.retain(|n| !n.is_empty());
    names
}

/// The first name of a path (`io` of `io::csv::{A, B}`).
fn first_name(path: &str) -> String {
    path.trim().split("::").next().unwrap_or("").to_owned()
}

fn sources(path: &Path, out: &mut Vec<std::path::PathBuf>) {
    if path.is_dir() {
        for entry in std::fs::read_dir(path).unwrap() {
            sources(&entry.unwrap().path(), out);
        }
    } else if path.is_file() && path.extension().is_some_and(|e| e == "rs") {
        out.push(path.to_owned());
    }
}

#[test]
fn every_import_runs_down_the_layers() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let layer_of = |m: &str| LAYERS.iter().position(|l| l.contains(&m));
    // Every top-level module is in a layer.
    let mut modules = Vec::new();
    for entry in std::fs::read_dir(&root).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let m = name.trim_end_matches(".rs").to_owned();
        if !["lib", "main"].contains(&m.as_str()) {
            modules.push(m);
        }
    }
    let unplaced: Vec<&String> = modules.iter().filter(|m| layer_of(m).is_none()).collect();
    assert!(unplaced.is_empty(), "modules in no layer: {unplaced:?}");
    let mut up = Vec::new();
    for m in &modules {
        let own = layer_of(m).unwrap();
        let mut files = Vec::new();
        sources(&root.join(m), &mut files);
        sources(&root.join(format!("{m}.rs")), &mut files);
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap();
            for name in crate_paths(&text) {
                match layer_of(&name) {
                    Some(l) if name != *m && l >= own => {
                        up.push(format!(
                            "{}: {m} (layer {}) imports {name} (layer {})",
                            file.display(),
                            own + 1,
                            l + 1
                        ));
                    }
                    _ => {}
                }
            }
        }
    }
    assert!(
        up.is_empty(),
        "imports that do not run down:\n{}",
        up.join("\n")
    );
}

#[test]
fn the_path_reader_finds_single_and_grouped_imports() {
    let text = "use crate::engine::World;\nuse crate::{io::{csv, lammps}, \n    stage::Stage,\n};\n// crate::runner\nlet x = crate::measure::sample(w);";
    assert_eq!(crate_paths(text), ["engine", "io", "stage", "measure"]);
}
