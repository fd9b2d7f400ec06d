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
/// Its protobuf decoder (messages built from the descriptors in the file) and the protobuf runtime.
const PY_MCAP_PROTOBUF: [&str; 2] = ["mcap-protobuf-support==0.6.0", "protobuf==7.37.1"];

const TOPICS: [(&str, &str); 5] = [
    ("/agglo/particles", "foxglove.PointCloud"),
    ("/agglo/tensile_bridges", "foxglove.SceneUpdate"),
    ("/agglo/plane", "foxglove.SceneUpdate"),
    ("/agglo/stress", "agglo.Sample"),
    ("/agglo/frame", "agglo.Frame"),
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

/// One raw frame of an MCAP recording (`/agglo/frame`, protobuf `agglo.Frame`) with the
/// `/agglo/stress` sample logged with it.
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

/// The raw frames of an MCAP file, read with the Rust `mcap` reader and decoded as protobuf.
fn raw_frames(bytes: &[u8]) -> Vec<RawFrame> {
    let mut raw = Vec::new();
    let mut samples = Vec::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        match msg.channel.topic.as_str() {
            "/agglo/frame" => {
                assert_eq!(msg.channel.message_encoding, "protobuf");
                raw.push(msg.data.into_owned())
            }
            "/agglo/stress" => {
                samples.push(serde_json::from_slice::<serde_json::Value>(&msg.data).unwrap())
            }
            _ => {}
        }
    }
    assert_eq!(raw.len(), samples.len());
    raw.iter()
        .zip(samples)
        .map(|(b, sample)| {
            let f = agglo::record::mcap::decode_frame(b).expect("an agglo.Frame message");
            let pulling: Vec<f32> = (f.bridges.iter().map(|b| b.tension_n))
                .filter(|&t| t > 0.0)
                .collect();
            RawFrame {
                step: f.step,
                t_s: f.t_s,
                d_p: f.d_p,
                n: f.pos_m.len() as u32,
                bridges: f.bridges.len() as u32,
                tensile: pulling.len() as u32,
                tension_sum_n: pulling.iter().fold(0.0, |sum, &t| sum + f64::from(t)),
                compressive: f.compressive_contacts.len() as u32,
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
        &[
            PY_MCAP,
            PY_MCAP_PROTOBUF[0],
            PY_MCAP_PROTOBUF[1],
            "numpy==2.4.6",
            "polars==1.44.2",
            "-e",
            "./python",
        ],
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
    // Every channel but the samples' (JSON with a JSON schema) is protobuf with its descriptor.
    for (topic, _) in TOPICS {
        let ch = &v["channels"][topic];
        let (schema, message) = match topic {
            "/agglo/stress" => ("jsonschema", "json"),
            _ => ("protobuf", "protobuf"),
        };
        assert_eq!(ch["schema_encoding"], schema, "{topic}");
        assert_eq!(ch["message_encoding"], message, "{topic}");
    }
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
    let (dir, impact) = recorded_impact();
    let m = manifest(&impact);
    let summary = &m["summary"];
    let raw = raw_frames(&std::fs::read(impact.join("impact.mcap")).unwrap());
    let v = read_rrd(&impact.join("impact.rrd"));
    assert_eq!(v["kind"], "recording");
    assert_eq!(v["application_id"], "agglo");
    // Named by its case's label, identified by its impact's key, with the default blueprint inside.
    let mut cases = csv::Reader::from_path(dir.path().join("runs/micro/cases.csv")).unwrap();
    let header = cases.headers().unwrap().clone();
    let first = cases.records().next().unwrap().unwrap();
    let column = |name: &str| &first[header.iter().position(|h| h == name).unwrap()];
    assert_eq!(v["recording_name"], column("label"), "{v}");
    assert_eq!(v["recording_id"], column("impact_key"), "{v}");
    assert_eq!(v["recording_id"], m["key"], "{v}");
    let blueprints = v["blueprints"].as_array().unwrap();
    assert_eq!(blueprints.len(), 1, "{v}");
    assert_eq!(blueprints[0]["application_id"], "agglo");
    assert_eq!(
        blueprints[0]["views"], 5,
        "the layout of viz/agglo_network.rbl: {v}"
    );
    assert_shows_the_network(&blueprints[0], true, "the recording's blueprint");

    // Every entity, with the rows the writer counted: one per frame, or one static row.
    let entities = v["entities"].as_object().unwrap();
    let logged = summary["recording_rrd"]["messages"].as_object().unwrap();
    assert_eq!(
        summary["recording_rrd"]["frames"].as_u64(),
        Some(raw.len() as u64)
    );
    // The time series have one static row more: their name and colour (`SeriesLines`).
    let frames_of = |static_rows: u64| raw.len() as u64 + static_rows;
    for (entity, static_rows) in [
        ("world/particles", 0),
        ("world/bridges/tensile", 0),
        ("world/contacts/compressive", 0),
        ("stress/sigma_xx_pa", 1),
        ("stress/sigma_yy_pa", 1),
        ("stress/sigma_t_pa", 1),
        ("energy/kinetic_j", 1),
        ("bridges/count", 1),
        ("bridges/tensile", 1),
    ] {
        let e = &entities[&format!("/{entity}")];
        assert_eq!(e["rows"].as_u64(), Some(raw.len() as u64), "{entity}");
        assert_eq!(e["static_rows"].as_u64(), Some(static_rows), "{entity}");
        assert_eq!(
            logged[entity].as_u64(),
            Some(frames_of(static_rows)),
            "{entity}"
        );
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
    assert!(
        !entities.keys().any(|e| e.starts_with("/budget/")),
        "no budget without impact.budget: {v}"
    );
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

/// The micro pipeline with `impact.budget = true` and the particles coloured by fragment: the Rerun
/// recording holds, at every frame, each stored energy, each mechanism's work and their sum, which
/// stays the impact's initial energy (`budget.csv`) within the budget's tolerance; the particles take
/// the fragment palette, the heaviest fragment's grey in every frame. Without the budget (the test
/// above) no `budget/` entity is logged.
#[cfg(feature = "rerun")]
#[test]
fn a_recording_with_the_budget_plots_it_and_colours_the_fragments() {
    let dir = tempfile::tempdir().unwrap();
    common::run_micro_with(
        dir.path(),
        "budget",
        "budget = true\ncolour_particles_by = \"fragment\"",
    );
    let impact = std::fs::canonicalize(dir.path().join("runs/budget/case-001/impact")).unwrap();
    let mut budget = csv::Reader::from_path(impact.join("budget.csv")).unwrap();
    let header = budget.headers().unwrap().clone();
    let e0_at = header.iter().position(|h| h == "initial_energy_j").unwrap();
    let first = budget.records().next().unwrap().unwrap();
    let e0: f64 = first[e0_at].parse().unwrap();
    let stored = [
        "kinetic_translational_j",
        "kinetic_rotational_j",
        "elastic_j",
        "capillary_j",
        "gravitational_j",
    ];
    let works = [
        "normal_damping_j",
        "tangential_damping_j",
        "sliding_j",
        "spring_rescale_j",
        "lubrication_j",
        "bridge_rupture_j",
        "bridge_formation_j",
        "background_damping_j",
    ];

    let v = read_rrd(&impact.join("impact.rrd"));
    let entities = v["entities"].as_object().unwrap();
    let frames = v["frames"].as_array().unwrap();
    let names = (stored.iter().map(|n| format!("stored/{n}")))
        .chain(works.iter().map(|n| format!("dissipated/{n}")))
        .chain(["total_j".to_owned()]);
    for name in names {
        let e = &entities[&format!("/budget/{name}")];
        assert_eq!(e["rows"].as_u64(), Some(frames.len() as u64), "{name}: {e}");
    }
    let grey = u64::from_be_bytes([0, 0, 0, 0, 200, 200, 200, 255]);
    for f in frames {
        let b = &f["budget"];
        let sum: f64 = (stored.iter().map(|n| format!("stored/{n}")))
            .chain(works.iter().map(|n| format!("dissipated/{n}")))
            .map(|n| b[&n].as_f64().unwrap())
            .sum();
        let total = b["total_j"].as_f64().unwrap();
        assert!((sum - total).abs() <= 1e-12 * e0, "{f}");
        assert!(
            (total - e0).abs() <= 1e-3 * e0,
            "the budget closes: {total} vs {e0}"
        );
        let colours = f["colours"].as_array().unwrap();
        assert!(colours.contains(&grey.into()), "{f}");
        assert!((1..=11).contains(&colours.len()), "{f}");
    }
    assert!(frames.len() > 2);
}

/// What Rerun's viewer shows of the MCAP file, through its own MCAP importer: the particles (Foxglove
/// PointCloud) as 3-D points, every particle of every frame. The bridge network (Foxglove SceneUpdate)
/// it does not convert: no line strips at all, as the README says (the .rrd recording draws them).
#[cfg(feature = "rerun")]
#[test]
fn rerun_s_mcap_importer_shows_the_particles_but_not_the_bridges_of_the_mcap_file() {
    let (_dir, impact) = recorded_impact();
    let raw = raw_frames(&std::fs::read(impact.join("impact.mcap")).unwrap());
    let out = succeeded(
        Command::new(python_with_rerun())
            .arg("tests/readers/read_mcap_in_rerun.py")
            .arg(impact.join("impact.mcap"))
            .output()
            .unwrap(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let entities = v["entities"].as_object().unwrap();
    let particles = &entities["/agglo/particles"];
    let points: Vec<u64> = (particles["points"].as_array().unwrap().iter())
        .map(|n| n.as_u64().unwrap())
        .collect();
    assert_eq!(
        points,
        raw.iter().map(|f| u64::from(f.n)).collect::<Vec<_>>(),
        "{v}"
    );
    for (entity, e) in entities {
        assert!(e["strips"].as_array().unwrap().is_empty(), "{entity}: {e}");
    }
}

/// Whether a blueprint's 3-D view (as tests/readers/read_rrd.py reads it) shows the tensile network
/// through the agglomerate: the particles, the tensile bridges and the plane in the view; the
/// particles drawn as dots of at most 3 screen points (a negative radius is in screen points) and the
/// compressive contacts hidden (`network`), or the particles at their own radius with every entity
/// shown.
#[cfg(feature = "rerun")]
fn assert_shows_the_network(layout: &serde_json::Value, network: bool, what: &str) {
    let scene = &layout["scene"];
    let contents: Vec<&str> = (scene["contents"].as_array())
        .unwrap_or_else(|| panic!("{what}: no 3-D view in {layout}"))
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    for entity in ["particles", "bridges/tensile", "plane"] {
        assert!(
            contents.contains(&format!("+ $origin/{entity}").as_str()),
            "{what}: {entity} not in the 3-D view: {contents:?}"
        );
    }
    let overrides = scene["overrides"].as_object().unwrap();
    let hidden: Vec<&String> = (overrides.iter())
        .filter(|(_, o)| o["EntityBehavior:visible"] == serde_json::json!([false]))
        .map(|(e, _)| e)
        .collect();
    let radius = overrides
        .get("/world/particles")
        .map(|o| &o["Points3D:radii"]);
    if network {
        let r = radius.and_then(|r| r[0].as_f64());
        assert!(
            r.is_some_and(|r| (-3.0..0.0).contains(&r)),
            "{what}: the particles are not dots of at most 3 screen points: {overrides:?}"
        );
        assert_eq!(hidden, ["/world/contacts/compressive"], "{what}");
    } else {
        assert!(
            radius.is_none_or(|r| r.is_null()),
            "{what}: the particles are not at their own size: {overrides:?}"
        );
        assert!(hidden.is_empty(), "{what}: {hidden:?} hidden");
    }
}

/// The viewer's order of blueprints: the one a recording embeds is made the default of `agglo`, not
/// the active one, so that a blueprint given on the viewer's command line is the one it shows.
#[cfg(feature = "rerun")]
fn activation_commands(rrd: &Path) -> Vec<(bool, bool)> {
    use rerun::log::LogMsg;
    let file = std::io::BufReader::new(std::fs::File::open(rrd).unwrap());
    let decoder = rerun::external::re_log_encoding::DecoderApp::decode_eager(file).unwrap();
    decoder
        .filter_map(|m| match m.unwrap() {
            LogMsg::BlueprintActivationCommand(c) => Some((c.make_active, c.make_default)),
            _ => None,
        })
        .collect()
}

/// Two runs of the same impact into two stores write the same `impact.rrd`, to the byte (its ids
/// count from the impact's key, it has no wall-clock timeline, its chunks are cut by frame); the
/// rerun-sdk reader opens it (the test above reads it through), and its blueprint is the default, not
/// the active one. (tests/resume.rs compares it after kills and resumes, tests/slurm.rs across
/// executors.)
#[cfg(feature = "rerun")]
#[test]
fn two_runs_of_an_impact_write_the_same_rerun_recording_with_its_blueprint_as_the_default() {
    let (_a, first) = recorded_impact();
    let (_b, second) = recorded_impact();
    let (a, b) = (
        std::fs::read(first.join("impact.rrd")).unwrap(),
        std::fs::read(second.join("impact.rrd")).unwrap(),
    );
    assert!(a.len() > 10_000, "{} bytes", a.len());
    assert!(
        a == b,
        "two runs wrote different impact.rrd ({} and {} bytes)",
        a.len(),
        b.len()
    );
    assert_eq!(
        activation_commands(&first.join("impact.rrd")),
        [(false, true)],
        "one command: the embedded blueprint made the default, not the active one"
    );
    let v = read_rrd(&first.join("impact.rrd"));
    assert_eq!(v["kind"], "recording");
    let entities = v["entities"].as_object().unwrap();
    assert!(
        entities.values().all(|e| !e["timelines"]
            .as_array()
            .unwrap()
            .contains(&"log_time".into())),
        "no wall-clock timeline: {v}"
    );
}

#[cfg(feature = "rerun")]
#[test]
fn the_blueprints_in_viz_are_rerun_blueprints_for_agglo_and_their_script_makes_them() {
    let dir = tempfile::tempdir().unwrap();
    let made = |name: &str, args: &[&str]| {
        let path = dir.path().join(name);
        succeeded(
            Command::new(python_with_rerun())
                .arg("viz/blueprint.py")
                .arg(&path)
                .args(args)
                .output()
                .unwrap(),
        );
        path
    };
    let (network, spheres) = (
        made("network.rbl", &[]),
        made("spheres.rbl", &["--spheres"]),
    );
    for (path, is_network) in [
        (Path::new("viz/agglo_network.rbl"), true),
        (network.as_path(), true),
        (Path::new("viz/agglo_spheres.rbl"), false),
        (spheres.as_path(), false),
    ] {
        let v = read_rrd(path);
        let what = path.display().to_string();
        assert_eq!(v["kind"], "blueprint", "{what}: {v}");
        assert_eq!(v["application_id"], "agglo", "{what}: {v}");
        // The layout's views (`/view/<id>`): the 3-D scene and four time-series plots.
        assert_eq!(v["views"], 5, "{what}: {v}");
        assert_shows_the_network(&v, is_network, &what);
    }
}
