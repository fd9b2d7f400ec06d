//! Impact recordings read back by real clients: the Rust `mcap` reader and the official Python `mcap`
//! package (installed by the test into a virtual environment under the cargo target folder, pinned),
//! checked against what was simulated (the impact's manifest and the frames' own records).
#![cfg(feature = "mcap")]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::succeeded;

/// The version of the Python reader the test installs.
const PY_MCAP: &str = "mcap==1.6.0";

const TOPICS: [(&str, &str); 5] = [
    ("/agglo/particles", "foxglove.PointCloud"),
    ("/agglo/tensile_bridges", "foxglove.SceneUpdate"),
    ("/agglo/plane", "foxglove.SceneUpdate"),
    ("/agglo/stress", "agglo.Sample"),
    ("/agglo/frame", "agglo.FrameV1"),
];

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
    let raw = raw_frames(&bytes);
    let first = raw[0].step;
    assert_eq!(raw.len() as u64, (steps - 1 - first) / every + 1);
    assert_eq!(raw[0].t_s, 0.0);
    for (k, f) in raw.iter().enumerate() {
        assert_eq!(f.step, first + k as u64 * every);
        assert_eq!(f.t_s, f.sample["t_s"].as_f64().unwrap());
        assert_eq!(f.n, 40);
        assert_eq!(
            u64::from(f.bridges),
            f.sample["n_bridges"].as_u64().unwrap()
        );
    }
}

/// One raw frame of an MCAP recording (`/agglo/frame`, layout AGF1) with the `/agglo/stress` sample
/// logged with it.
struct RawFrame {
    step: u64,
    t_s: f64,
    d_p: f64,
    n: u32,
    bridges: u32,
    tensile: u32,
    /// Sum of the tensile bridges' forces, in file order, as f64 [N].
    tension_sum_n: f64,
    compressive: u32,
    sample: serde_json::Value,
}

/// The raw frames of an MCAP file, read with the Rust `mcap` reader; checks each frame's length.
fn raw_frames(bytes: &[u8]) -> Vec<RawFrame> {
    let mut raw = Vec::new();
    let mut samples = Vec::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        match msg.channel.topic.as_str() {
            "/agglo/frame" => raw.push(msg.data.into_owned()),
            "/agglo/stress" => {
                samples.push(serde_json::from_slice::<serde_json::Value>(&msg.data).unwrap())
            }
            _ => {}
        }
    }
    assert_eq!(raw.len(), samples.len());
    let u64_at = |b: &[u8], at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let f64_at = |b: &[u8], at: usize| f64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    let u32_at = |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let f32_at = |b: &[u8], at: usize| f32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    raw.iter()
        .zip(samples)
        .map(|(b, sample)| {
            assert_eq!(&b[..4], b"AGF1");
            let (n, nb, nc, np) = (u32_at(b, 28), u32_at(b, 32), u32_at(b, 36), u32_at(b, 40));
            assert_eq!(
                b.len(),
                44 + 28 * n as usize + 12 * (nb + nc) as usize + 16 * np as usize
            );
            let bridges_at = 44 + 28 * n as usize;
            let pulling: Vec<f32> = (0..nb as usize)
                .map(|k| f32_at(b, bridges_at + 12 * k + 8))
                .filter(|&f| f > 0.0)
                .collect();
            RawFrame {
                step: u64_at(b, 4),
                t_s: f64_at(b, 12),
                d_p: f64_at(b, 20),
                n,
                bridges: nb,
                tensile: pulling.len() as u32,
                tension_sum_n: pulling.iter().fold(0.0, |sum, &f| sum + f64::from(f)),
                compressive: nc,
                sample,
            }
        })
        .collect()
}

/// A Python with the pinned `mcap` package.
fn python_with_mcap() -> PathBuf {
    // The frames are decoded by the repository's own package (python/), installed editable.
    common::python_with(
        "mcap-agglo",
        &[PY_MCAP, "numpy==2.4.6", "polars==1.44.2", "-e", "./python"],
        &[],
    )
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
    assert_eq!(
        v["layout_is_the_package_s"], true,
        "python/agglo's FRAME_LAYOUT is the channel's"
    );
}

/// A Python with the pinned Python wheel `rerun-sdk` (the Rust SDK's version; it brings pyarrow and the
/// `rerun` command), its analytics off.
#[cfg(feature = "rerun")]
fn python_with_rerun() -> PathBuf {
    common::python_with(
        "rerun-sdk==0.36.3",
        &["rerun-sdk==0.36.3"],
        &["rerun", "analytics", "disable"],
    )
}

/// What tests/readers/read_rrd.py found in `path`.
#[cfg(feature = "rerun")]
fn read_rrd(path: &Path) -> serde_json::Value {
    let out = succeeded(
        Command::new(python_with_rerun())
            .arg("tests/readers/read_rrd.py")
            .arg(path)
            .output()
            .unwrap(),
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[cfg(feature = "rerun")]
#[test]
fn the_python_rerun_reader_finds_every_entity_and_the_frames_of_the_mcap_file() {
    let (_dir, impact) = recorded_impact();
    let summary = &manifest(&impact)["summary"];
    let raw = raw_frames(&std::fs::read(impact.join("impact.mcap")).unwrap());
    let v = read_rrd(&impact.join("impact.rrd"));
    assert_eq!(v["kind"], "recording");
    assert_eq!(v["application_id"], "agglo");

    // Every entity, with the rows the writer counted: one per frame, or one static row.
    let entities = v["entities"].as_object().unwrap();
    let logged = summary["recording_rrd"]["messages"].as_object().unwrap();
    assert_eq!(
        summary["recording_rrd"]["frames"].as_u64(),
        Some(raw.len() as u64)
    );
    for entity in [
        "world/particles",
        "world/bridges/tensile",
        "world/contacts/compressive",
        "stress/sigma_xx_pa",
        "stress/sigma_yy_pa",
        "stress/sigma_t_pa",
        "energy/kinetic_j",
        "bridges/count",
        "bridges/tensile",
    ] {
        let e = &entities[&format!("/{entity}")];
        assert_eq!(e["rows"].as_u64(), Some(raw.len() as u64), "{entity}");
        assert_eq!(logged[entity].as_u64(), Some(raw.len() as u64), "{entity}");
        for timeline in ["t", "D_p×1e4", "frame"] {
            assert!(
                e["timelines"]
                    .as_array()
                    .unwrap()
                    .contains(&timeline.into()),
                "{entity}: {e}"
            );
        }
    }
    for entity in ["world", "world/plane"] {
        assert_eq!(entities[&format!("/{entity}")]["static"], true, "{entity}");
        assert_eq!(logged[entity].as_u64(), Some(1), "{entity}");
    }

    // Frame by frame, the same frames as the MCAP file: times, particles, tensile bridges (one strip
    // each), compressive contacts, and the stress sample to the bit.
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), raw.len());
    for (k, (f, r)) in frames.iter().zip(&raw).enumerate() {
        assert_eq!(f["frame"].as_u64(), Some(k as u64), "{f}");
        assert_eq!(
            f["t_ns"].as_i64(),
            Some((r.t_s * 1e9).round() as i64),
            "{f}"
        );
        assert_eq!(
            f["d_p_e4"].as_i64(),
            Some((r.d_p * 1e4).round() as i64),
            "{f}"
        );
        assert_eq!(f["particles"].as_u64(), Some(u64::from(r.n)), "{f}");
        assert_eq!(f["tensile"].as_u64(), Some(u64::from(r.tensile)), "{f}");
        assert_eq!(
            f["tension_count"].as_u64(),
            Some(u64::from(r.tensile)),
            "{f}"
        );
        assert_eq!(f["tension_sum_n"].as_f64(), Some(r.tension_sum_n), "{f}");
        assert_eq!(
            f["compressive"].as_u64(),
            Some(u64::from(r.compressive)),
            "{f}"
        );
        assert_eq!(f["sigma_t_pa"], r.sample["sigma_t_pa"], "{f}");
        assert_eq!(f["bridges"].as_f64(), Some(f64::from(r.bridges)), "{f}");
        let tensile = r.sample["n_tensile_bridges"].as_u64().unwrap();
        assert_eq!(f["tensile_scalar"].as_f64(), Some(tensile as f64), "{f}");
    }
    assert!(raw.iter().any(|r| r.tensile > 0));
    assert!(raw.iter().any(|r| r.compressive > 0));
}

#[cfg(feature = "rerun")]
#[test]
fn the_blueprints_in_viz_are_rerun_blueprints_for_agglo_and_their_script_makes_them() {
    let dir = tempfile::tempdir().unwrap();
    let made = dir.path().join("network.rbl");
    succeeded(
        Command::new(python_with_rerun())
            .arg("viz/blueprint.py")
            .arg(&made)
            .arg("--network")
            .output()
            .unwrap(),
    );
    for path in [
        Path::new("viz/agglo.rbl"),
        Path::new("viz/agglo_network.rbl"),
        &made,
    ] {
        let v = read_rrd(path);
        assert_eq!(v["kind"], "blueprint", "{}: {v}", path.display());
        assert_eq!(v["application_id"], "agglo", "{}: {v}", path.display());
        let entities = v["entities"].as_object().unwrap();
        // The layout's views (`/view/<id>`): the 3-D scene and three time-series plots.
        let views = entities
            .keys()
            .filter(|e| e.starts_with("/view/") && e.matches('/').count() == 2)
            .count();
        assert_eq!(views, 4, "{}: {v}", path.display());
    }
}
