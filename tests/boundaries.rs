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
