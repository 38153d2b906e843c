//! A small study on synthetic data (paper 000's eq. 17 and one more operating point), run
//! through the library: the run writes nothing, reports its steps, and its errors name the
//! study's keys.

use canalid_data::{write_csv, Dataset};
use canalid_ident::synthetic::{paper000_operating_point, paper000_prbs, simulate_with_noise};
use canalid_study::{Event, Outcome, RunOptions, Study, StudyError};
use std::path::Path;

/// Writes `bocal-a.csv` (eq. 17) and `bocal-b.csv` (slower, larger gain, nk = 7) into `dir`.
fn write_data(dir: &Path) {
    for (k, (name, time_scale, gain_scale, nk)) in [("a", 1.0, 1.0, 6), ("b", 1.3, 1.25, 7)]
        .into_iter()
        .enumerate()
    {
        let model = paper000_operating_point(time_scale, gain_scale, nk);
        let u = paper000_prbs(k as u64 + 1).generate().unwrap();
        let exp = simulate_with_noise(&model, &u, 0.05, 17 + k as u64);
        let ds = Dataset::new(
            60.0,
            vec!["gate_cm".into(), "level".into()],
            vec![exp.u, exp.y],
        )
        .unwrap();
        write_csv(&dir.join(format!("bocal-{name}.csv")), &ds, Some("time_s")).unwrap();
    }
}

const STUDY: &str = r#"name = "two regimes"
[[experiment]]
name = "a"
data = "bocal-a.csv"
input = "gate_cm"
output = "level"
time = "time_s"

[[experiment]]
name = "b"
data = "bocal-b.csv"
input = "gate_cm"
output = "level"
time = "time_s"

[identify]
structures = ["armax"]
na = 2
nb = 2
nc = 1
nk = "5..8"
split = 300
detrend = "none"

[controller]
phase_margin_deg = 45
wc = [0.0004, 0.004]
wc_step = 0.0004
"#;

fn study(dir: &Path, text: &str) -> Result<Study, StudyError> {
    let file = dir.join("study.toml");
    std::fs::write(&file, text).unwrap();
    Study::from_toml(&file)
}

#[test]
fn a_small_study_runs_in_memory_and_writes_on_request() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let s = study(dir.path(), STUDY).unwrap();
    let out = dir.path().join("report");
    let mut events = Vec::new();
    let report = s
        .run(
            &RunOptions {
                out_dir: out.clone(),
            },
            &mut |e: &Event| events.push(e.clone()),
        )
        .unwrap();
    // Pure: nothing was written.
    assert!(!out.exists());
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    // The observer heard of every step, in order.
    assert!(matches!(events[0], Event::Checked { experiments: 2, .. }));
    assert!(
        matches!(&events[1], Event::ExperimentStarted { index: 1, total: 2, name, .. } if name == "a")
    );
    assert!(
        matches!(&events[2], Event::ExperimentFinished { model: Some(m), .. } if m.starts_with("ARMAX"))
    );
    let steps: Vec<String> = events
        .iter()
        .filter(|e| matches!(e, Event::Step { .. }))
        .map(|e| e.to_string())
        .collect();
    assert_eq!(steps[0], "model set over 2 experiment(s)");
    assert!(
        steps.iter().any(|s| s == "controller: figures"),
        "{steps:?}"
    );
    // The delays found are those of the data (nk = 6 and 7 at 60 s).
    let nk: Vec<usize> = report
        .experiments
        .iter()
        .map(|e| e.model.as_ref().unwrap().orders.nk)
        .collect();
    assert_eq!(nk, vec![6, 7]);
    let set = report.model_set.ok().expect("a model set");
    assert_eq!(set.ranges.delay_s, [300.0, 420.0]);
    let c = report.controller.ok().expect("a controller");
    assert!(c.nominal_pi.ok().is_some());
    assert!(matches!(c.robust_pi, Outcome::Skipped { .. }));
    // Figures are in memory, and the page inlines them.
    let svg = report.figure_svg("figures/compare-a.svg").unwrap();
    assert!(svg.contains("<svg"));
    let html = report.to_html();
    assert!(html.contains("two regimes") && html.contains("<svg"));
    // Issue 14's figures: the raw data first, each model's Bode band, the steps overlaid,
    // and links to the files beside the page (never outside it).
    for e in &report.experiments {
        for f in [&e.figures.data, &e.figures.bode_band] {
            let f = f.as_ref().expect("figure drawn");
            assert!(report.figure_svg(f).is_some(), "{f}");
        }
    }
    assert_eq!(report.steps_figure.as_deref(), Some("figures/steps.svg"));
    let data_at = html
        .find("the raw data, input")
        .expect("data figure caption");
    let compare_at = html
        .find("(figures/compare-a.svg)")
        .expect("compare caption");
    assert!(data_at < compare_at, "the raw data come before the models");
    assert!(
        html.contains("<a href=\"report.json\">") && html.contains("<a href=\"models/a.json\">")
    );
    // Self-contained: the only URLs are the SVG namespaces.
    assert!(html
        .match_indices("://")
        .all(|(i, _)| html[..i].ends_with("http") && html[i..].starts_with("://www.w3.org/")));

    report.write(&out).unwrap();
    for f in report
        .files
        .figures
        .iter()
        .chain(&report.files.models)
        .chain([&report.files.report_json, &report.files.report_html])
    {
        assert!(out.join(f).is_file(), "{f}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["study"]["identify"]["nk"], "5..8");
    assert_eq!(json["study"]["identify"]["split"], "300");
    assert_eq!(json["study"]["out_dir"], out.display().to_string());
    // No temporary file is left behind.
    let stray: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(stray.is_empty());
}

#[test]
fn errors_name_the_study_keys_not_flags() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let run = |text: &str| {
        let s = study(dir.path(), text)?;
        s.run(&RunOptions::default(), &mut canalid_study::Quiet)
    };
    // A column that is not in the file: the key `output` of the second experiment, line 13.
    let e = run(&STUDY
        .replacen("output = \"level\"\ntime", "output = \"lvl\"\ntime", 2)
        .replacen("output = \"lvl\"", "output = \"level\"", 1))
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(&e, StudyError::Data { key: "output", line: 13, experiment, .. } if experiment == "b"),
        "{msg}"
    );
    assert!(
        msg.contains("study.toml line 13: [[experiment]] `b`, key `output`"),
        "{msg}"
    );
    assert!(msg.contains("`lvl`"), "{msg}");
    assert!(e.is_input_error());
    // A split that leaves no validation data.
    let e = run(&STUDY.replace("split = 300", "split = 5000")).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, StudyError::Split { .. }), "{msg}");
    assert!(msg.contains("[identify] key `split` = 5000"), "{msg}");
    // A missing data file.
    let e = run(&STUDY.replace("bocal-b.csv", "nowhere.csv")).unwrap_err();
    assert!(matches!(e, StudyError::MissingDataFile { .. }), "{e}");
    assert!(e.to_string().contains("key `data`"), "{e}");
    // A bad value in the study itself.
    let e = run(&STUDY.replace("detrend = \"none\"", "detrend = \"quadratic\"")).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, StudyError::Invalid { line: 23, .. }), "{msg}");
    assert!(
        msg.contains("[identify] `detrend = \"quadratic\"`"),
        "{msg}"
    );
    assert!(!msg.contains("--"), "{msg}");
}

#[test]
fn a_chosen_model_without_continuous_equivalent_falls_back_with_a_warning() {
    // A first-order pool with a strong second B tap: the FIT-best OE has nb = 2 > nf = 1,
    // which no continuous model of order 1 samples to (issue 10, item 6).
    let dir = tempfile::tempdir().unwrap();
    let model = canalid_ident::PolyModel::from_theta(
        canalid_ident::Structure::Oe,
        canalid_ident::Orders {
            nb: 2,
            nf: 1,
            nk: 3,
            ..Default::default()
        },
        60.0,
        &[0.002, 0.004, -0.9],
    );
    let u = paper000_prbs(3).generate().unwrap();
    let exp = simulate_with_noise(&model, &u, 0.02, 5);
    let ds = Dataset::new(
        60.0,
        vec!["gate_cm".into(), "level".into()],
        vec![exp.u, exp.y],
    )
    .unwrap();
    write_csv(&dir.path().join("pool.csv"), &ds, Some("time_s")).unwrap();
    let text = r#"name = "fallback"
[[experiment]]
name = "p"
data = "pool.csv"
input = "gate_cm"
output = "level"
time = "time_s"

[identify]
structures = ["oe"]
nb = "1..3"
nf = 1
nk = 3
split = 300
"#;
    let s = study(dir.path(), text).unwrap();
    let report = s
        .run(
            &RunOptions {
                out_dir: dir.path().join("report"),
            },
            &mut |_: &Event| {},
        )
        .unwrap();
    assert!(report.failures.is_empty(), "{:?}", report.failures);
    let e = &report.experiments[0];
    let m = e.model.as_ref().unwrap();
    assert_eq!((m.orders.nb, m.orders.nf), (1, 1), "{:?}", m.orders);
    assert!(m.continuous.is_some() && m.admissible);
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains("has no continuous equivalent")
                && w.contains("the study uses OE nb=1 nf=1 nk=3")),
        "{:?}",
        report.warnings
    );
    assert!(report.model_set.ok().is_some());
}
