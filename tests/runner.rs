//! The runner as a library: `agglo::runner::Runner` run on a small pipeline without the binary, its
//! observer recording what it was told.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;

use agglo::drivers::Outcome;
use agglo::pipeline::Case;
use agglo::runner::{Observer, Runner, StageObserver, load_pipeline};
use agglo::scene::Tick;
use agglo::stage::Stage;
use agglo::store::Store;

/// What the observer saw: `case N`, `start <stage> <case_of>`, `tick <stage>`, `built <stage>`,
/// `found <stage>`, `failed <stage>`.
#[derive(Default, Clone)]
struct Log(Rc<RefCell<Vec<String>>>);

impl Log {
    fn push(&self, s: String) {
        self.0.borrow_mut().push(s);
    }
    fn take(&self) -> Vec<String> {
        std::mem::take(&mut self.0.borrow_mut())
    }
}

struct StageLog {
    log: Log,
    stage: Stage,
    ticked: bool,
}

impl Observer for Log {
    fn case(&self, case: &Case, cases: usize) {
        self.push(format!("case {} of {cases}", case.index));
    }
    fn stage(&self, case_of: &str, stage: Stage, key: &str) -> Box<dyn StageObserver> {
        assert_eq!(key.len(), 64, "a stage is reported with its whole key");
        self.push(format!("start {stage} {case_of}"));
        Box::new(StageLog {
            log: self.clone(),
            stage,
            ticked: false,
        })
    }
}

impl StageObserver for StageLog {
    fn tick(&mut self, _: &Tick) {
        if !self.ticked {
            self.log.push(format!("tick {}", self.stage));
            self.ticked = true;
        }
    }
    fn finish(self: Box<Self>, o: &Outcome) {
        assert_eq!(o.artefact.manifest.key_inputs.stage, self.stage);
        let verb = if o.built { "built" } else { "found" };
        self.log.push(format!("{verb} {}", self.stage));
    }
    fn abandon(self: Box<Self>) {
        self.log.push(format!("failed {}", self.stage));
    }
}

fn count(log: &[String], line: &str) -> usize {
    log.iter().filter(|l| *l == line).count()
}

#[test]
fn the_runner_runs_each_stage_once_reports_it_and_links_the_results() {
    let work = tempfile::tempdir().unwrap();
    let pipeline = Path::new("tests/data/micro.toml");
    let loaded = load_pipeline(pipeline).unwrap();
    let store = Store::open(work.path().join("store")).unwrap();
    let runs = work.path().join("runs");
    let log = Log::default();

    // One stage alone, before its input exists: refused, naming the stage to run first.
    let e = Runner::new(&loaded, pipeline, &store, &log)
        .run(Some(Stage::Wet), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("wet needs the pack artefact"), "{e}");
    assert!(e.contains("agglo pack"), "{e}");
    assert!(log.take().iter().all(|l| !l.starts_with("built")));

    // The whole pipeline: one packing, wet and extract shared by the two impacts, then the analysis.
    // The second case starts at the deepest artefact there, the shared agglomerate: its packing and
    // wetting are not needed.
    let report = Runner::new(&loaded, pipeline, &store, &log)
        .linking_results_in(&runs)
        .run(None, &[])
        .unwrap();
    let seen = log.take();
    assert_eq!(report.computed, 6, "{seen:?}");
    for (line, n) in [
        ("case 0 of 2", 1),
        ("case 1 of 2", 1),
        ("built pack", 1),
        ("found pack", 0),
        ("found wet", 0),
        ("found extract", 1),
        ("built wet", 1),
        ("built extract", 1),
        ("built impact", 2),
        ("start analyze all cases", 1),
        ("built analyze", 1),
        ("tick pack", 1),
        ("tick impact", 2),
    ] {
        assert_eq!(count(&seen, line), n, "{line:?} in {seen:?}");
    }
    // In order: a case's stages one after another, the analysis last.
    let starts: Vec<&String> = seen.iter().filter(|l| l.starts_with("start")).collect();
    assert_eq!(
        starts,
        [
            "start pack case 0/2",
            "start wet case 0/2",
            "start extract case 0/2",
            "start impact case 0/2",
            "start extract case 1/2",
            "start impact case 1/2",
            "start analyze all cases",
        ]
    );
    let results = report.results.clone().expect("linked");
    assert_eq!(results, runs.join("micro"));
    for f in ["pipeline.toml", "cases.csv", "case-000/impact", "analysis"] {
        assert!(results.join(f).exists(), "{f}");
    }
    let analysis = report.analysis.clone().expect("analysed");
    assert_eq!(analysis.manifest.key, loaded.plan.analyze.key());
    // Every stage's artefact but the analysis (which is beside them).
    assert_eq!(report.artefacts.len(), 5, "{:?}", report.artefacts.keys());

    // Again: everything is found, nothing computed.
    let again = Runner::new(&loaded, pipeline, &store, &log)
        .run(None, &[])
        .unwrap();
    let seen = log.take();
    assert_eq!(again.computed, 0);
    assert!(seen.iter().all(|l| !l.starts_with("built")), "{seen:?}");
    assert!(again.results.is_none(), "linked only when asked");

    // One case alone: no analysis (it needs every case).
    let one = Runner::new(&loaded, pipeline, &store, &log)
        .run(Some(Stage::Impact), &[1])
        .unwrap();
    assert_eq!(
        log.take(),
        ["case 1 of 2", "start impact case 1/2", "found impact"]
    );
    assert!(one.analysis.is_none());

    // A case the plan does not have, and a stage it does not have.
    let e = Runner::new(&loaded, pipeline, &store, &log)
        .run(None, &[2])
        .unwrap_err()
        .to_string();
    assert!(e.contains("--case 2: the pipeline has cases 0 to 1"), "{e}");
    let e = Runner::new(&loaded, pipeline, &store, &log)
        .run(Some(Stage::Import), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no import stage"), "{e}");
}

#[test]
fn a_failing_stage_is_reported_abandoned_and_nothing_of_it_is_committed() {
    let work = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("tests/data/micro.toml")
        .unwrap()
        .replace("max_steps = 200000", "max_steps = 10");
    let pipeline = work.path().join("short.toml");
    std::fs::write(&pipeline, text).unwrap();
    let loaded = load_pipeline(&pipeline).unwrap();
    let store = Store::open(work.path().join("store")).unwrap();
    let log = Log::default();
    let e = Runner::new(&loaded, &pipeline, &store, &log)
        .run(None, &[])
        .unwrap_err();
    let seen = log.take();
    assert!(
        seen.contains(&"failed extract".to_owned()),
        "{seen:?} {e:#}"
    );
    assert!(!seen.iter().any(|l| l.contains("impact")), "{seen:?}");
    let kept: Vec<Stage> = store.list().unwrap().into_iter().map(|(s, _)| s).collect();
    assert_eq!(kept, [Stage::Pack, Stage::Wet]);
}

#[test]
fn an_impact_with_every_measure_writes_them_beside_its_time_series_under_its_own_key() {
    let work = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("tests/data/micro.toml").unwrap()
        + "\n[impact.stress]\nmeasures = true\n";
    let pipeline = work.path().join("measured.toml");
    std::fs::write(&pipeline, text).unwrap();
    let (plain, measured) = (
        load_pipeline(Path::new("tests/data/micro.toml")).unwrap(),
        load_pipeline(&pipeline).unwrap(),
    );
    // The agglomerate is the same; the impact is another.
    let (a, b) = (&plain.plan.cases[0], &measured.plan.cases[0]);
    assert_eq!(a.key(Stage::Extract), b.key(Stage::Extract));
    assert_ne!(a.impact_key(), b.impact_key());
    let store = Store::open(work.path().join("store")).unwrap();
    let log = Log::default();
    let report = Runner::new(&measured, &pipeline, &store, &log)
        .run(Some(Stage::Pack), &[0])
        .and_then(|_| Runner::new(&measured, &pipeline, &store, &log).run(Some(Stage::Wet), &[0]))
        .and_then(|_| {
            Runner::new(&measured, &pipeline, &store, &log).run(Some(Stage::Extract), &[0])
        })
        .and_then(|_| {
            Runner::new(&measured, &pipeline, &store, &log).run(Some(Stage::Impact), &[0])
        })
        .unwrap();
    let impact = &report.artefacts[&(Stage::Impact, b.impact_key())];
    let text = std::fs::read_to_string(impact.file(agglo::drivers::MEASURES)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("t_s,d_p,sigma_t_net_pull_pa,"),
        "{header}"
    );
    let series = std::fs::read_to_string(impact.file(agglo::drivers::TIMESERIES)).unwrap();
    assert_eq!(
        lines.count(),
        series.lines().count() - 1,
        "a row per sample"
    );
    assert!(impact.manifest.files.contains_key(agglo::drivers::MEASURES));
}
