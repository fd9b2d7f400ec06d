//! Property tests (proptest) of the two parsers of user files, the pipeline TOML and the agglomerate
//! CSV: whatever the bytes, they return a value or an error, never panic; and a valid file with one
//! value replaced by an arbitrary number is accepted or refused with a message naming the key.

use std::path::Path;

use proptest::prelude::*;

const MICRO: &str = include_str!("data/micro.toml");
const CSV: &str = "id,x,y,z,d\n0,0,0,0,0.0008\n1,0.0008,0,0,0.0008\n2,0,0.0008,0,0.0008\n";

/// Valid text with a random splice: a slice of it replaced by arbitrary characters.
fn spliced(base: &'static str) -> impl Strategy<Value = String> {
    (0..=base.len(), 0..16usize, ".{0,24}").prop_map(move |(at, cut, insert)| {
        let at = (0..=at)
            .rev()
            .find(|&k| base.is_char_boundary(k))
            .unwrap_or(0);
        let end = (at + cut..=base.len())
            .find(|&k| base.is_char_boundary(k))
            .unwrap_or(base.len());
        format!("{}{insert}{}", &base[..at], &base[end..])
    })
}

fn plan_text(text: &str) {
    if let Ok(file) = agglo::pipeline::parse(text, "fuzz.toml") {
        let _ = agglo::pipeline::plan(&file, Path::new("."));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn the_pipeline_parser_and_planner_never_panic_on_arbitrary_text(text in "\\PC{0,200}") {
        plan_text(&text);
    }

    #[test]
    fn the_pipeline_parser_and_planner_never_panic_on_spliced_pipelines(text in spliced(MICRO)) {
        plan_text(&text);
    }

    #[test]
    fn a_number_in_a_pipeline_is_taken_or_refused_by_name(
        key in prop::sample::select(vec![
            "pack.n_particles", "pack.pressure_tolerance", "extract.n_particles",
            "extract.kinetic_tolerance", "impact.duration_d_p", "impact.sample_every_steps",
        ]),
        value in prop_oneof![any::<f64>(), any::<i64>().prop_map(|v| v as f64), -1e3f64..1e3],
    ) {
        let (table, name) = key.split_once('.').unwrap();
        // Integers where the key takes one, floats otherwise (TOML has both).
        let literal = if name.contains("n_particles") || name.ends_with("steps") {
            format!("{}", value as i64)
        } else if value.is_nan() {
            "nan".to_owned()
        } else if value.is_infinite() {
            (if value > 0.0 { "inf" } else { "-inf" }).to_owned()
        } else {
            format!("{value:?}")
        };
        let text = MICRO.replacen(&format!("[{table}]\n"), &format!("[{table}]\n{name} = {literal}\n"), 1);
        // The key is set twice when micro.toml has it already: TOML refuses a duplicate, by name.
        match agglo::pipeline::parse(&text, "fuzz.toml") {
            Err(e) => prop_assert!(e.to_string().contains(name), "{e}"),
            Ok(file) => if let Err(e) = agglo::pipeline::plan(&file, Path::new(".")) {
                prop_assert!(e.to_string().contains(name), "{key} = {literal}: {e}");
            },
        }
    }

    #[test]
    fn the_csv_parser_never_panics_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let _ = agglo::io::csv::parse_agglomerate(bytes.as_slice(), Path::new("fuzz.csv"));
    }

    #[test]
    fn the_csv_parser_never_panics_on_spliced_files(text in spliced(CSV)) {
        match agglo::io::csv::parse_agglomerate(text.as_bytes(), Path::new("fuzz.csv")) {
            // What it accepts is usable: finite positions, positive diameters.
            Ok(a) => prop_assert!(a.particles.iter().all(|p| p.diameter_m > 0.0
                && p.pos_m.iter().all(|c| c.is_finite()))),
            Err(e) => prop_assert!(e.to_string().contains("fuzz.csv"), "{e}"),
        }
    }
}
