//! Pipelines run through the command line on a tiny study (tests/data/micro.toml: a 200-particle cuboid,
//! a 40-particle agglomerate, two impact velocities): what a rerun recomputes, what `status` says, stage
//! commands, the CSV source, bad input, SIGKILL in the middle of a stage, two runs at once, and `gc`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const MICRO: &str = "tests/data/micro.toml";

fn agglo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_agglo"))
}

/// A scratch folder with a store, a runs folder and (optionally edited) copies of pipeline files.
struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    fn new() -> Scratch {
        Scratch {
            dir: tempfile::tempdir().unwrap(),
        }
    }

    fn store(&self) -> PathBuf {
        self.dir.path().join("store")
    }

    fn runs(&self) -> PathBuf {
        self.dir.path().join("runs")
    }

    /// Writes `micro.toml` with `edit` applied to its text, returning its path.
    fn pipeline(&self, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
        let text = edit(std::fs::read_to_string(MICRO).unwrap());
        let p = self.dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn cmd(&self, verb: &str, pipeline: &Path) -> Command {
        let mut c = agglo();
        c.args(["--threads", "2", verb]).arg(pipeline);
        c.arg("--store").arg(self.store());
        if verb == "run" || verb == "analyze" || verb == "status" {
            c.arg("--runs").arg(self.runs());
        }
        c
    }

    fn run(&self, verb: &str, pipeline: &Path) -> Output {
        self.cmd(verb, pipeline).output().unwrap()
    }

    fn objects(&self, stage: &str) -> usize {
        std::fs::read_dir(self.store().join("objects").join(stage)).map_or(0, |d| d.count())
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", stderr(o));
    stderr(o)
}

/// The stages a run's log says it computed, in order (each line after its time stamp: the log is not
/// a terminal here).
fn computed(log: &str) -> Vec<String> {
    log.lines()
        .filter(|l| l.contains("computed in"))
        .map(|l| {
            let mut words = l.split_whitespace();
            let time = words.next().unwrap();
            assert!(humantime::parse_rfc3339(time).is_ok(), "{l}");
            words.next().unwrap().to_owned()
        })
        .collect()
}

#[test]
fn reruns_recompute_only_the_stages_whose_inputs_changed_and_status_says_why() {
    let s = Scratch::new();
    let p = s.pipeline("micro.toml", |t| t);
    let first = ok(&s.run("run", &p));
    assert_eq!(
        computed(&first),
        ["pack", "wet", "extract", "impact", "impact", "analyze"],
        "{first}"
    );
    let table = std::fs::read_to_string(s.runs().join("micro/impacts.csv")).unwrap();
    assert_eq!(table.lines().count(), 3, "{table}");
    assert!(
        s.runs()
            .join("micro/case-001/impact/timeseries.csv")
            .is_file()
    );

    // The same pipeline again: nothing.
    let second = ok(&s.run("run", &p));
    assert!(computed(&second).is_empty(), "{second}");
    assert!(second.contains("nothing to recompute"), "{second}");

    // Another impact velocity: impact (that case) and analyze only; status names the parameter first.
    let faster = s.pipeline("micro.toml", |t| t.replace("[1.0, 2.0]", "[1.0, 3.0]"));
    let status = String::from_utf8(s.run("status", &faster).stdout).unwrap();
    assert!(
        status.contains("stale: impact.v0_m_s 2.0 → 3.0"),
        "{status}"
    );
    assert!(status.contains("2 stage(s) to compute"), "{status}");
    let third = ok(&s.run("run", &faster));
    assert_eq!(computed(&third), ["impact", "analyze"], "{third}");

    // Another viscosity: wet and everything after it, not pack.
    let thicker = s.pipeline("micro.toml", |t| {
        t.replace("[impact]", "[wet]\nviscosity_pa_s = 0.5\n[impact]")
    });
    let status = String::from_utf8(s.run("status", &thicker).stdout).unwrap();
    assert!(
        status.contains("stale: wet.viscosity_pa_s 1.0 → 0.5"),
        "{status}"
    );
    assert!(status.contains("input `wetted` changed"), "{status}");
    // `status --json` gives each reason typed: the parameter and its old and new values as fields.
    let out = s.cmd("status", &thicker).arg("--json").output().unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stages = doc["cases"][0]["stages"].as_array().unwrap();
    let reason = |stage: &str| &stages.iter().find(|s| s["stage"] == stage).unwrap()["reason"];
    assert_eq!(reason("pack")["state"], "fresh", "{doc}");
    let wet = reason("wet");
    assert_eq!(wet["state"], "stale", "{doc}");
    assert_eq!(wet["since_last_run"], true, "{doc}");
    assert_eq!(
        wet["differences"],
        serde_json::json!([{ "kind": "param", "name": "wet.viscosity_pa_s", "old": 1.0, "new": 0.5 }]),
        "{doc}"
    );
    let extract = &reason("extract")["differences"][0];
    assert_eq!(extract["kind"], "input", "{doc}");
    assert_eq!(extract["role"], "wetted", "{doc}");
    let fourth = ok(&s.run("run", &thicker));
    assert_eq!(
        computed(&fourth),
        ["wet", "extract", "impact", "impact", "analyze"],
        "{fourth}"
    );
    assert_eq!(s.objects("pack"), 1);

    // Everything is intact; gc for the first pipeline removes what only the others used.
    ok(&agglo()
        .arg("verify")
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap());
    let dry = agglo()
        .arg("gc")
        .arg(&p)
        .arg("--store")
        .arg(s.store())
        .arg("--dry-run")
        .output()
        .unwrap();
    assert!(dry.status.success());
    assert_eq!(s.objects("impact"), 5);
    let gc = agglo()
        .arg("gc")
        .arg(&p)
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap();
    let said = String::from_utf8(gc.stdout).unwrap();
    assert!(said.contains("removed 7 artefact(s)"), "{said}");
    assert_eq!(
        (s.objects("pack"), s.objects("wet"), s.objects("impact")),
        (1, 1, 2)
    );
    assert!(computed(&ok(&s.run("run", &p))).is_empty());
}

#[test]
fn stage_commands_run_one_stage_and_name_the_missing_input() {
    let s = Scratch::new();
    let p = s.pipeline("micro.toml", |t| t);
    let early = s.run("impact", &p);
    assert_eq!(early.status.code(), Some(2));
    let e = stderr(&early);
    assert!(e.contains("run `agglo extract"), "{e}");
    assert_eq!(s.objects("impact"), 0);
    assert_eq!(computed(&ok(&s.run("pack", &p))), ["pack"]);
    assert_eq!(computed(&ok(&s.run("wet", &p))), ["wet"]);
    assert_eq!(computed(&ok(&s.run("extract", &p))), ["extract"]);
    let mut one = s.cmd("impact", &p);
    one.args(["--case", "1"]);
    assert_eq!(computed(&ok(&one.output().unwrap())), ["impact"]);
    let e = stderr(&s.run("analyze", &p));
    assert!(e.contains("impact of case 0"), "{e}");
    assert_eq!(computed(&ok(&s.run("impact", &p))), ["impact"]);
    assert_eq!(computed(&ok(&s.run("analyze", &p))), ["analyze"]);
    assert!(computed(&ok(&s.run("run", &p))).is_empty());
    let wrong = s.run("import", &p);
    assert_eq!(wrong.status.code(), Some(2));
}

/// A 3×3×3 simple cubic cluster of touching 0.8 mm spheres.
fn lattice_csv(path: &Path) {
    let d = 0.8e-3;
    let mut text = String::from("id,x,y,z,d\n");
    let mut id = 0;
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                text += &format!(
                    "{id},{},{},{},{d}\n",
                    i as f64 * d,
                    j as f64 * d,
                    k as f64 * d
                );
                id += 1;
            }
        }
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn an_agglomerate_from_csv_is_wetted_and_impacted_and_its_contents_are_its_identity() {
    let s = Scratch::new();
    lattice_csv(&s.dir.path().join("cluster.csv"));
    let p = s.pipeline("csv.toml", |t| {
        t.replace(
            "description",
            "agglomerate_csv = \"cluster.csv\"\ndescription",
        )
    });
    let log = ok(&s.run("run", &p));
    assert_eq!(
        computed(&log),
        ["import", "impact", "impact", "analyze"],
        "{log}"
    );
    let table = std::fs::read_to_string(s.runs().join("micro/impacts.csv")).unwrap();
    assert!(table.lines().nth(1).unwrap().contains(",27,"), "{table}");
    // The same bytes under another name: the same artefacts.
    std::fs::rename(
        s.dir.path().join("cluster.csv"),
        s.dir.path().join("renamed.csv"),
    )
    .unwrap();
    let renamed = s.pipeline("csv.toml", |t| {
        t.replace(
            "description",
            "agglomerate_csv = \"renamed.csv\"\ndescription",
        )
    });
    assert!(computed(&ok(&s.run("run", &renamed))).is_empty());
    // Other bytes: a new import.
    let text = std::fs::read_to_string(s.dir.path().join("renamed.csv")).unwrap();
    std::fs::write(
        s.dir.path().join("renamed.csv"),
        text.replace("0,0,0,0.0008", "0,0,0,0.00081"),
    )
    .unwrap();
    assert_eq!(computed(&ok(&s.run("run", &renamed)))[0], "import");
    assert_eq!(s.run("pack", &renamed).status.code(), Some(2));
}

#[test]
fn an_impact_that_ends_with_sigma_t_still_rising_says_so_with_the_fix() {
    // The 27-particle lattice: within D_p = 0.002 of the contact σ_t is still rising (the warning, at
    // each velocity); by D_p = 2 it has peaked and fallen (no warning).
    let s = Scratch::new();
    lattice_csv(&s.dir.path().join("cluster.csv"));
    let window = |d_p: &str| {
        s.pipeline(&format!("window_{d_p}.toml"), |t| {
            t.replace(
                "description",
                "agglomerate_csv = \"cluster.csv\"\ndescription",
            )
            .replace("duration_d_p = 0.1", &format!("duration_d_p = {d_p}"))
        })
    };
    let short = ok(&s.run("run", &window("0.002")));
    let warnings: Vec<&str> = short
        .lines()
        .filter(|l| l.contains("at the end of the window"))
        .collect();
    assert_eq!(warnings.len(), 2, "{short}");
    for w in warnings {
        assert!(
            w.contains("(impact.duration_d_p = 0.002)") && w.contains("raise impact.duration_d_p"),
            "{w}"
        );
    }
    let long = ok(&s.run("run", &window("2.0")));
    assert_eq!(computed(&long), ["impact", "impact", "analyze"], "{long}");
    assert!(!long.contains("at the end of the window"), "{long}");
}

#[test]
fn bad_values_are_refused_before_any_work_and_name_the_value() {
    let s = Scratch::new();
    for (edit, names) in [
        (
            "[wet]\nviscosity_pa_s = -1.0\n[impact]",
            "viscosity_pa_s = -1",
        ),
        ("[impact]\ntime_step_s = 1e-6", "time_step_s"),
        ("[impact]\nmax_steps = 0", "impact.max_steps = 0"),
        (
            "[pack]\nd_max_over_d_min = 0.5",
            "pack.d_max_over_d_min = 0.5",
        ),
    ] {
        let p = s.pipeline("bad.toml", |t| {
            // Insert after the first table header of that name (or replace the pack table's).
            if edit.starts_with("[pack]") {
                t.replace("[pack]", edit)
            } else {
                t.replace("[impact]", edit)
            }
        });
        let out = s.run("run", &p);
        assert_eq!(out.status.code(), Some(2), "{edit}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(names), "{edit}: {e}");
        assert_eq!(s.objects("pack"), 0, "{edit}: work started");
    }
}

/// Starts `cmd` and SIGKILLs it as soon as a build folder of `stage` appears in the store (the stage is
/// running), or when it ends by itself.
fn kill_during(s: &Scratch, p: &Path, stage: &str) -> bool {
    let mut child = s
        .cmd("run", p)
        .stderr(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let tmp = s.store().join("tmp");
    let start = Instant::now();
    loop {
        let building = std::fs::read_dir(&tmp).is_ok_and(|d| {
            d.flatten().any(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with(&format!("{stage}-"))
            })
        });
        if building {
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            return true;
        }
        if child.try_wait().unwrap().is_some() || start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_run_killed_in_the_middle_of_a_stage_finishes_on_restart_with_the_same_results() {
    let s = Scratch::new();
    // Longer impacts, so that there is a middle to kill them in.
    let p = s.pipeline("micro.toml", |t| {
        t.replace("duration_d_p = 0.1", "duration_d_p = 0.5")
    });
    for stage in ["pack", "extract", "impact"] {
        assert!(kill_during(&s, &p, stage), "{stage} never ran");
        assert_eq!(s.objects(stage), 0, "{stage} committed though killed");
    }
    // The killed impact left its build folder in tmp/ (nothing under objects/); gc removes it.
    assert!(std::fs::read_dir(s.store().join("tmp")).unwrap().count() >= 1);
    let gc = agglo()
        .arg("gc")
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap();
    let said = String::from_utf8(gc.stdout).unwrap();
    assert!(
        said.contains("removed 0 artefact(s), 1 abandoned build folder(s)"),
        "{said}"
    );
    assert_eq!(std::fs::read_dir(s.store().join("tmp")).unwrap().count(), 0);
    let log = ok(&s.run("run", &p));
    assert_eq!(computed(&log), ["impact", "impact", "analyze"], "{log}");
    ok(&agglo()
        .arg("verify")
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap());
    // An uninterrupted run in another store gives the same table, bit for bit.
    let clean = Scratch::new();
    let q = clean.pipeline("micro.toml", |t| {
        t.replace("duration_d_p = 0.1", "duration_d_p = 0.5")
    });
    ok(&clean.run("run", &q));
    let read = |sc: &Scratch| std::fs::read(sc.runs().join("micro/impacts.csv")).unwrap();
    assert_eq!(read(&s), read(&clean));
}

#[test]
fn two_runs_at_once_on_one_store_compute_each_stage_once() {
    let s = Scratch::new();
    let p = s.pipeline("micro.toml", |t| t);
    let spawn = || {
        let mut c = agglo();
        c.args(["--threads", "1", "run"])
            .arg(&p)
            .arg("--store")
            .arg(s.store())
            .arg("--runs")
            .arg(s.runs())
            .stderr(Stdio::piped())
            .stdout(Stdio::null());
        c.spawn().unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let mut all = computed(&ok(&a));
    all.extend(computed(&ok(&b)));
    all.sort();
    assert_eq!(
        all,
        ["analyze", "extract", "impact", "impact", "pack", "wet"],
        "{}\n{}",
        stderr(&a),
        stderr(&b)
    );
    ok(&agglo()
        .arg("verify")
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap());
}

#[test]
fn a_tampered_artefact_stops_the_run_before_any_work_and_is_named() {
    let s = Scratch::new();
    let p = s.pipeline("micro.toml", |t| t);
    ok(&s.run("run", &p));
    let wet = std::fs::read_dir(s.store().join("objects/wet"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let state = wet.join("state.json");
    let text = std::fs::read_to_string(&state).unwrap();
    std::fs::write(&state, text.replacen('1', "2", 1)).unwrap();
    let out = s.run("run", &p);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(
        e.contains("corrupt artefact") && e.contains("state.json"),
        "{e}"
    );
    // Found before any work: no stage line was printed.
    assert!(
        !e.contains("in the store") && computed(&e).is_empty(),
        "{e}"
    );
    let v = agglo()
        .arg("verify")
        .arg("--store")
        .arg(s.store())
        .output()
        .unwrap();
    assert_eq!(v.status.code(), Some(1));
    assert!(String::from_utf8(v.stdout).unwrap().contains("DAMAGED"));
}
