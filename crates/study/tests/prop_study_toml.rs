//! Property: reading a study file (`Study::from_toml`) returns a study or a typed error for any
//! text, never panics, and finishes within a time bound. The texts are a valid study with
//! lines dropped, duplicated or edited, values replaced by values of every kind and magnitude,
//! and unknown keys and tables: most of them get past the TOML syntax into the study's own
//! checks (keys, types, ranges, files), which is where the study's code is.

use canalid_study::{Study, StudyError};
use proptest::prelude::*;
use std::time::{Duration, Instant};

/// Each case must end well within this: reading is milliseconds, the bound catches a
/// regression to unbounded work (a huge order range, a huge grid), not a slow machine.
const BOUND: Duration = Duration::from_secs(5);

const VALID: &str = r#"name = "Bocal pool"
description = "three regimes"
[[experiment]]
name = "a"
data = "a.csv"
input = "gate_cm"
output = "level"
time = "time_s"
operating_point = "Q = 3.5 m3/s"
flow_m3s = 3.5
[[experiment]]
name = "b"
data = "a.csv"
inputs = ["gate_cm"]
output = "level"
ts = 60
[identify]
structures = ["arx", "oe"]
na = "1..3"
nb = 2
nk = "5..8"
split = 300
detrend = "mean"
rank_by = "fit"
[uncertainty]
confidence = 0.95
[controller]
phase_margin_deg = 45
band = 0.05
wc = [0.0004, 0.004]
wc_step = 0.0004
robust = true
gain_margin = 1.5
design_pm = [45, 75]
design_pm_step = 10
[closed_loop]
scenario = "asce2"
test = "unscheduled"
tune = "idz"
ts_s = 60
"#;

fn value() -> impl Strategy<Value = String> {
    prop::sample::select(vec![
        "0",
        "-1",
        "1e308",
        "5e-324",
        "-0.0",
        "nan",
        "inf",
        "-inf",
        "1e400",
        "18446744073709551616",
        "\"\"",
        "\"0..1000000000\"",
        "\"5..3\"",
        "\"1..\"",
        "\"a.csv\"",
        "\"/\"",
        "\"..\"",
        "\"none\"",
        "\"quadratic\"",
        "true",
        "false",
        "[]",
        "[1]",
        "[1, 2, 3]",
        "[\"x\"]",
        "[0.0004]",
        "[1e-300, 1e300]",
        "{}",
        "{a = 1}",
        "1979-05-27",
        "0.7",
        "1.5",
        "\"oe\"",
        "\"asce1\"",
        "\"daily\"",
        "\"\\u0000\"",
        "\"é\"",
        "300",
        "100000000000",
    ])
    .prop_map(str::to_string)
}

#[derive(Clone, Debug)]
enum Edit {
    Drop(usize),
    Duplicate(usize),
    Value(usize, String),
    Insert(usize, String),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (0..60usize).prop_map(Edit::Drop),
        (0..60usize).prop_map(Edit::Duplicate),
        (0..60usize, value()).prop_map(|(i, v)| Edit::Value(i, v)),
        (
            0..60usize,
            prop::sample::select(vec![
                "unknown = 1",
                "[unknown]",
                "[[identify]]",
                "[[experiment]]",
                "name = \"a\"",
                "structures = \"arx,oe,bj,ss\"",
                "reference = \"gate_cm\"",
                "nx = 4",
                "=",
                "[",
                "\"",
                "x = \"\"\"",
            ])
        )
            .prop_map(|(i, l)| Edit::Insert(i, l.to_string())),
        (0..2000usize).prop_map(Edit::Truncate),
    ]
}

fn apply(edits: &[Edit]) -> String {
    let mut lines: Vec<String> = VALID.lines().map(str::to_string).collect();
    for e in edits {
        let n = lines.len().max(1);
        match e {
            Edit::Drop(i) if !lines.is_empty() => {
                lines.remove(i % n);
            }
            Edit::Duplicate(i) if !lines.is_empty() => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Edit::Value(i, v) if !lines.is_empty() => {
                let l = &mut lines[i % n];
                if let Some(k) = l.find('=') {
                    l.truncate(k + 1);
                    l.push(' ');
                    l.push_str(v);
                }
            }
            Edit::Insert(i, l) => lines.insert(i % (lines.len() + 1), l.clone()),
            Edit::Truncate(k) => {
                let mut t = lines.join("\n");
                let mut cut = (*k).min(t.len());
                while !t.is_char_boundary(cut) {
                    cut -= 1;
                }
                t.truncate(cut);
                lines = t.lines().map(str::to_string).collect();
            }
            _ => {}
        }
    }
    lines.join("\n")
}

fn exercise(dir: &std::path::Path, text: &str) {
    let file = dir.join("study.toml");
    std::fs::write(&file, text).unwrap();
    let start = Instant::now();
    match Study::from_toml(&file) {
        Ok(_) => {}
        Err(e) => {
            // A typed error with a message that names the file; never a flag.
            let msg = e.to_string();
            assert!(!msg.is_empty());
            assert!(
                !msg.contains("--"),
                "a study error names a flag: {msg}\n{text}"
            );
            let _: &StudyError = &e;
        }
    }
    assert!(
        start.elapsed() < BOUND,
        "took {:?}:\n{text}",
        start.elapsed()
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 600, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261218), ..ProptestConfig::default() })]

    #[test]
    fn any_edit_of_a_study_is_a_study_or_an_error(edits in prop::collection::vec(edit(), 1..6)) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.csv"), "time_s,gate_cm,level\n0,1,2\n60,2,3\n").unwrap();
        exercise(dir.path(), &apply(&edits));
    }

    #[test]
    fn any_unicode_text_is_a_study_or_an_error(text in "\\PC{0,200}") {
        let dir = tempfile::tempdir().unwrap();
        exercise(dir.path(), &text);
    }
}

#[test]
fn the_unedited_study_reads() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.csv"), "time_s,gate_cm,level\n0,1,2\n").unwrap();
    let file = dir.path().join("study.toml");
    std::fs::write(&file, VALID).unwrap();
    // The base of the edits is a valid study (else the edits would test little).
    Study::from_toml(&file).unwrap();
}
