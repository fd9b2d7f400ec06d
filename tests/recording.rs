//! Impact recordings read back by real clients: the Rust `mcap` reader and the official Python `mcap`
//! package (installed by the test into a virtual environment under the cargo target folder, pinned),
//! checked against what was simulated (the impact's manifest and the frames' own records).
#![cfg(feature = "mcap")]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The version of the Python reader the test installs.
const PY_MCAP: &str = "mcap==1.6.0";

const TOPICS: [(&str, &str); 5] = [
    ("/agglo/particles", "foxglove.PointCloud"),
    ("/agglo/tensile_bridges", "foxglove.SceneUpdate"),
    ("/agglo/plane", "foxglove.SceneUpdate"),
    ("/agglo/stress", "agglo.Sample"),
    ("/agglo/frame", "agglo.FrameV1"),
];

/// The output of a command that must succeed (its standard error in the message if not).
fn succeeded(out: std::process::Output) -> std::process::Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs tests/data/micro.toml into a scratch store and returns it with the first impact's folder.
fn recorded_impact() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    succeeded(
        Command::new(env!("CARGO_BIN_EXE_agglo"))
            .args(["--threads", "2", "run", "tests/data/micro.toml", "--store"])
            .arg(dir.path().join("store"))
            .arg("--runs")
            .arg(dir.path().join("runs"))
            .output()
            .unwrap(),
    );
    let impact = std::fs::canonicalize(dir.path().join("runs/micro/case-000/impact")).unwrap();
    (dir, impact)
}

fn manifest(impact: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(impact.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn the_rust_reader_finds_every_channel_and_one_frame_every_interval() {
    let (_dir, impact) = recorded_impact();
    let m = manifest(&impact);
    let summary = &m["summary"];
    let frames = summary["recording_mcap"]["frames"].as_u64().unwrap();
    let every = m["key_inputs"]["params"]["frame_every_steps"]
        .as_u64()
        .unwrap();
    let steps = summary["steps"].as_u64().unwrap();
    let bytes = std::fs::read(impact.join("impact.mcap")).unwrap();

    let s = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = s.stats.as_ref().expect("statistics");
    for (topic, schema) in TOPICS {
        let (id, ch) = s
            .channels
            .iter()
            .find(|(_, c)| c.topic == topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(ch.schema.as_ref().unwrap().name, schema, "{topic}");
        let count = stats.channel_message_counts[id];
        let expected = if topic == "/agglo/plane" { 1 } else { frames };
        assert_eq!(count, expected, "{topic}");
    }

    // The raw frames: one at first contact (t = 0), then one every `frame_every_steps` until the end,
    // each with the agglomerate's 40 particles and as many bridges as the sample taken with it.
    let mut raw = Vec::new();
    let mut samples = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        match msg.channel.topic.as_str() {
            "/agglo/frame" => raw.push(msg.data.into_owned()),
            "/agglo/stress" => {
                samples.push(serde_json::from_slice::<serde_json::Value>(&msg.data).unwrap())
            }
            _ => {}
        }
    }
    let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let f64_at = |b: &[u8], at: usize| f64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let u32_at = |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let first = u64_at(&raw[0], 4);
    assert_eq!(raw.len() as u64, (steps - 1 - first) / every + 1);
    assert_eq!(f64_at(&raw[0], 12), 0.0);
    for (k, (b, sample)) in raw.iter().zip(&samples).enumerate() {
        assert_eq!(&b[..4], b"AGF1");
        assert_eq!(u64_at(b, 4), first + k as u64 * every);
        assert_eq!(f64_at(b, 12), sample["t_s"].as_f64().unwrap());
        assert_eq!(u32_at(b, 28), 40);
        assert_eq!(
            u64::from(u32_at(b, 32)),
            sample["n_bridges"].as_u64().unwrap()
        );
        let (n, nb, nc, np) = (40, u32_at(b, 32), u32_at(b, 36), u32_at(b, 40));
        assert_eq!(
            b.len(),
            44 + 28 * n + 12 * (nb + nc) as usize + 16 * np as usize
        );
    }
}

/// A Python with the pinned `mcap` package, in a virtual environment the test creates once.
fn python_with_mcap() -> PathBuf {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("py-{PY_MCAP}"));
    let python = venv.join("bin/python");
    if !python.exists() {
        let ok = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .expect("python3 (3.8 or newer) must be installed")
            .success();
        assert!(
            ok,
            "could not create a virtual environment in {}",
            venv.display()
        );
        let ok = Command::new(&python)
            .args(["-m", "pip", "install", "--quiet", PY_MCAP])
            .status()
            .unwrap()
            .success();
        assert!(ok, "pip install {PY_MCAP} failed (is PyPI reachable?)");
    }
    python
}

#[test]
fn the_python_reader_parses_every_message_and_they_agree_with_each_other() {
    let (_dir, impact) = recorded_impact();
    let frames = manifest(&impact)["summary"]["recording_mcap"]["frames"]
        .as_u64()
        .unwrap();
    let out = succeeded(
        Command::new(python_with_mcap())
            .arg("tests/readers/read_mcap.py")
            .arg(impact.join("impact.mcap"))
            .output()
            .unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (topic, schema) in TOPICS {
        let ch = &v["channels"][topic];
        assert_eq!(ch["schema"], schema, "{topic}");
        let expected = if topic == "/agglo/plane" { 1 } else { frames };
        assert_eq!(ch["count"].as_u64(), Some(expected), "{topic}");
    }
    assert!(
        v["channels"]["/agglo/frame"]["metadata"]["layout"]
            .as_str()
            .unwrap()
            .starts_with("magic b'AGF1'")
    );
    let list = v["frames"].as_array().unwrap();
    assert_eq!(list.len() as u64, frames);
    for f in list {
        assert_eq!(f["n"], 40);
        // Every tensile bridge is drawn once, in some force class.
        assert_eq!(f["drawn"], f["tensile"], "{f}");
        assert_eq!(f["stress_bridges"], f["bridges"], "{f}");
        assert_eq!(f["stress_t_s"], f["t_s"], "{f}");
    }
    assert!(list.iter().any(|f| f["tensile"].as_u64() > Some(0)));
}

/// The `rerun` command of the pinned Python wheel `rerun-sdk` (the SDK's version), installed once into
/// a virtual environment under the cargo target folder, with its analytics off.
#[cfg(feature = "rerun")]
fn rerun_cli() -> PathBuf {
    const PY_RERUN: &str = "rerun-sdk==0.36.3";
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("py-{PY_RERUN}"));
    let cli = venv.join("bin/rerun");
    if !cli.exists() {
        assert!(
            Command::new("python3")
                .args(["-m", "venv"])
                .arg(&venv)
                .status()
                .unwrap()
                .success()
        );
        assert!(
            Command::new(venv.join("bin/python"))
                .args(["-m", "pip", "install", "--quiet", PY_RERUN])
                .status()
                .unwrap()
                .success(),
            "pip install {PY_RERUN} failed (is PyPI reachable?)"
        );
        let _ = Command::new(&cli).args(["analytics", "disable"]).output();
    }
    cli
}

#[cfg(feature = "rerun")]
#[test]
fn the_rerun_cli_reads_every_entity_with_one_row_per_frame() {
    let (_dir, impact) = recorded_impact();
    let frames = manifest(&impact)["summary"]["recording_mcap"]["frames"]
        .as_u64()
        .unwrap();
    let out = succeeded(
        Command::new(rerun_cli())
            .args(["rrd", "print"])
            .arg(impact.join("impact.rrd"))
            .output()
            .unwrap(),
    );
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    // "Chunk(...) with 27 rows (1.6 KiB) - /world/particles - data columns: [...]": rows per entity.
    let mut rows = std::collections::BTreeMap::<String, u64>::new();
    for line in text.lines().filter(|l| l.starts_with("Chunk(")) {
        let n: u64 = line
            .split(" with ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let entity = line.split(" - ").nth(1).unwrap().to_owned();
        *rows.entry(entity).or_default() += n;
    }
    for entity in [
        "/world/particles",
        "/world/bridges/tensile",
        "/world/contacts/compressive",
        "/stress/sigma_t_pa",
        "/energy/kinetic_j",
        "/bridges/count",
    ] {
        assert_eq!(rows.get(entity), Some(&frames), "{entity}: {text}");
    }
    assert!(rows.contains_key("/world/plane"), "{text}");
}
