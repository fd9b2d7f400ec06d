//! The command line as a user runs it: exit codes, the JSON of `agglo validate`, and clear errors.

use std::process::Command;

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

#[test]
fn validate_json_lists_objects_with_the_required_fields() {
    let out = agglo()
        .args([
            "validate",
            "--json",
            "--only",
            "free_fall",
            "--only",
            "collision",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let list = v.as_array().unwrap();
    assert_eq!(list.len(), 3 + 10);
    for obj in list {
        for key in ["name", "measured", "expected", "tolerance", "passed"] {
            assert!(obj.get(key).is_some(), "{key} missing in {obj}");
        }
        assert_eq!(obj["passed"], serde_json::Value::Bool(true), "{obj}");
    }
    assert!(
        list.iter()
            .any(|o| o["name"] == "restitution_sphere_plane_0.6mm")
    );
}

#[test]
fn validate_table_ends_with_the_counts() {
    let out = agglo()
        .args(["validate", "--only", "free_fall"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("PASS  free_fall_displacement"), "{text}");
    assert!(
        text.lines()
            .last()
            .unwrap()
            .starts_with("3 passed, 0 failed"),
        "{text}"
    );
}

#[test]
fn unknown_group_is_a_usage_error_naming_the_groups() {
    let out = agglo()
        .args(["validate", "--only", "nope"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("--only nope") && err.contains("collision"),
        "{err}"
    );
}

#[test]
fn csv_info_reads_the_agglomerate_format() {
    let out = agglo()
        .args(["csv-info", "tests/data/two_spheres.csv"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("particles          2"), "{text}");
}

#[test]
fn csv_with_a_missing_column_fails_with_exit_code_two() {
    let out = agglo()
        .args(["csv-info", "tests/data/missing_column.csv"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("missing `z`"), "{err}");
}

#[test]
fn zero_threads_is_refused() {
    let out = agglo()
        .args(["--threads", "0", "validate", "--list"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
