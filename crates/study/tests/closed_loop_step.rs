//! The study's `[closed_loop]` step (issue 12, item 6): the controllers canalid recommends
//! for an ASCE test canal, run on the Saint-Venant canal under a built-in test, in the
//! report with their indicators and figure; bad keys are named.

use canalid_data::{write_csv, Dataset};
use canalid_ident::synthetic::{paper000_operating_point, paper000_prbs, simulate_with_noise};
use canalid_study::{Outcome, RunOptions, Study, StudyError};
use std::path::Path;

fn write_data(dir: &Path) {
    let model = paper000_operating_point(1.0, 1.0, 6);
    let u = paper000_prbs(1).generate().unwrap();
    let exp = simulate_with_noise(&model, &u, 0.05, 17);
    let ds = Dataset::new(
        60.0,
        vec!["gate_cm".into(), "level".into()],
        vec![exp.u, exp.y],
    )
    .unwrap();
    write_csv(&dir.join("bocal-a.csv"), &ds, Some("time_s")).unwrap();
}

const STUDY: &str = r#"name = "closed loop"
[[experiment]]
name = "a"
data = "bocal-a.csv"
input = "gate_cm"
output = "level"
time = "time_s"

[identify]
structures = ["arx"]
na = 2
nb = 2
nk = 6
split = 300

[closed_loop]
scenario = "asce2"
test = "unscheduled"
tune = "idz"
"#;

fn study(dir: &Path, text: &str) -> Result<Study, StudyError> {
    let file = dir.join("study.toml");
    std::fs::write(&file, text).unwrap();
    Study::from_toml(&file)
}

#[test]
fn the_closed_loop_step_runs_the_asce_canal_and_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let s = study(dir.path(), STUDY).unwrap();
    let report = s
        .run(&RunOptions::default(), &mut canalid_study::Quiet)
        .unwrap();
    let r = match &report.closed_loop {
        Outcome::Ok(r) => r,
        other => panic!("closed loop not run: {other:?}"),
    };
    // ASCE canal 2 has 8 pools: one controller and one line of indicators per pool.
    assert_eq!(r.controllers.len(), 8);
    assert_eq!(r.indicators.pools.len(), 8);
    for c in &r.controllers {
        assert!(c.kp > 0.0 && c.ki > 0.0 && c.ts_s == 60.0, "{c:?}");
    }
    // The issue's goal for the tuned decentralised PI on canalid's schedule: StE max <= 1 %
    // and MAE max <= 20 % (`canal control` reaches it with IDZ tuning too; see its tests).
    assert!(
        r.indicators.max.ste_percent <= 1.0,
        "{:?}",
        r.indicators.max
    );
    assert!(
        r.indicators.max.mae_percent <= 20.0,
        "{:?}",
        r.indicators.max
    );
    // Mass balance of the Preissmann run closes to 1e-5 (issue 12's acceptance).
    assert!(r.balance.relative_imbalance.abs() < 1e-5, "{:?}", r.balance);
    assert!(r.test_description.contains("canalid's schedule"));
    // Its figure is its own (the controller step draws figures/closed-loop.svg).
    let fig = r.figure.as_deref().expect("a figure");
    assert_eq!(fig, "figures/canal-closed-loop.svg");
    assert!(report.figure_svg(fig).unwrap().contains("<svg"));
    let html = report.to_html();
    assert!(html.contains("Closed loop on the virtual canal"));
    assert!(html.contains("(figures/canal-closed-loop.svg)"));
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["closed_loop"]["indicators"]["pools"][7]["pool"], 8);
}

#[test]
fn without_the_table_the_step_is_skipped_and_bad_keys_are_named() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let head = STUDY.split("[closed_loop]").next().unwrap();
    let s = study(dir.path(), head).unwrap();
    assert!(s.closed_loop.is_none());
    for (bad, key) in [
        ("scenario = \"bocal\"", "scenario"),
        ("test = \"daily\"", "test"),
        ("tune = \"magic\"", "tune"),
        ("ts_s = -1", "ts_s"),
        ("pools = 3", "pools"),
    ] {
        let text = format!("{head}[closed_loop]\nscenario = \"asce2\"\ntest = \"unscheduled\"\n");
        let field = bad.split(' ').next().unwrap();
        let text = if text.contains(&format!("{field} =")) {
            text.lines()
                .map(|l| {
                    if l.starts_with(&format!("{field} =")) {
                        bad
                    } else {
                        l
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        } else {
            format!("{text}{bad}\n")
        };
        let e = study(dir.path(), &text).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(key), "{bad}: {msg}");
        assert!(msg.contains("closed_loop"), "{bad}: {msg}");
        assert!(!msg.contains("--"), "{bad}: {msg}");
    }
}
