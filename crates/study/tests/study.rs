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
    // Every step gave its result; the one failure is the verdict's: the nominal PI tuned on
    // `a` misses its phase margin on `b` (no_green_banner_over_a_pi_that_misses_...).
    assert_eq!(report.failures.len(), 1, "{:?}", report.failures);
    assert!(
        report.failures[0].starts_with("controller: no recommendation: No PI is recommended"),
        "{:?}",
        report.failures
    );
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
    // The loop of the PI shown: u(t) on every identified model, Bode and Nyquist diagrams.
    for (f, caption) in [
        ("figures/control.svg", "Control signal u(t)"),
        ("figures/loop-bode.svg", "Bode diagram of the loop"),
        ("figures/loop-nyquist.svg", "Nyquist diagram of the loop"),
    ] {
        let svg = report.figure_svg(f).unwrap_or_else(|| panic!("{f} drawn"));
        assert!(svg.contains("<svg"), "{f}");
        assert!(html.contains(caption), "{caption}");
    }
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

/// `time_s,r,u,y`: a velocity PI (kp 0.15, ki 0.08) closing the loop on the ARMAX plant
/// A = 1 - 1.5 q^-1 + 0.7 q^-2, B = 0.5 + 0.3 q^-1 (nk = 1), C = 1 - 0.5 q^-1 + 0.2 q^-2.
fn write_closed_loop(dir: &Path) {
    use canalid_data::rng::Rng;
    let n = 2000;
    let mut g = Rng::new(9);
    let mut r = Vec::with_capacity(n);
    let mut level = 1.0;
    while r.len() < n {
        for _ in 0..5 + g.below(20) {
            r.push(level);
        }
        level = -level;
    }
    r.truncate(n);
    let e: Vec<f64> = (0..n).map(|_| 0.3 * g.normal()).collect();
    let (mut y, mut u) = (vec![0.0; n], vec![0.0; n]);
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let mut er_prev = 0.0;
    for t in 0..n {
        y[t] = 1.5 * at(&y, t, 1) - 0.7 * at(&y, t, 2)
            + 0.5 * at(&u, t, 1)
            + 0.3 * at(&u, t, 2)
            + e[t]
            - 0.5 * at(&e, t, 1)
            + 0.2 * at(&e, t, 2);
        let er = r[t] - y[t];
        u[t] = at(&u, t, 1) + 0.15 * (er - er_prev) + 0.08 * er;
        er_prev = er;
    }
    let ds = Dataset::new(
        60.0,
        vec!["r".into(), "u".into(), "y".into()],
        vec![r, u, y],
    )
    .unwrap();
    write_csv(&dir.join("loop.csv"), &ds, Some("time_s")).unwrap();
}

#[test]
fn an_experiment_under_control_with_its_reference_uses_the_two_stage_method() {
    let dir = tempfile::tempdir().unwrap();
    write_closed_loop(dir.path());
    let text = |extra: &str| {
        format!(
            "name = \"loop\"\n[[experiment]]\nname = \"pi\"\ndata = \"loop.csv\"\ninputs = [\"u\"]\n\
             output = \"y\"\ntime = \"time_s\"\n{extra}\n[identify]\nstructures = [\"oe\"]\nna = 2\n\
             nb = 2\nnk = 1\nsplit = 1500\ndetrend = \"none\"\n"
        )
    };
    let run = |s: Study| {
        s.run(
            &RunOptions {
                out_dir: dir.path().join("out"),
            },
            &mut |_: &Event| {},
        )
        .unwrap()
    };
    let direct = run(study(dir.path(), &text("")).unwrap());
    let m = direct.experiments[0].model.as_ref().unwrap();
    assert!(
        m.warnings
            .iter()
            .any(|w| w.starts_with("feedback in the data")),
        "{:?}",
        m.warnings
    );
    let two = run(study(dir.path(), &text("reference = \"r\"")).unwrap());
    let m = two.experiments[0].model.as_ref().unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("two-stage method")),
        "{:?}",
        m.warnings
    );
    // f1 (= a1 of the plant, -1.5) within 3 reported sd: consistent again (the library
    // test crates/ident/tests/feedback.rs measures |z| = 1.9 on the same loop).
    let f1 = m.parameters.iter().find(|p| p.name == "f1").unwrap();
    assert!((f1.value + 1.5).abs() < 3.0 * f1.std, "{f1:?}");
}

/// The three operating points of `canalid demo`'s study: eq. (17) and two synthetic flows
/// ([`paper000_operating_point`]), the truths of the data written by [`write_flows`].
const FLOWS: [(&str, f64, f64, usize); 3] = [
    ("nominal", 1.0, 1.0, 6),
    ("slower", 1.3, 1.25, 7),
    ("faster", 0.8, 0.8, 5),
];

/// Writes `bocal-NAME.csv` for each of [`FLOWS`] (the paper's PRBS, innovations of sd 0.05)
/// and returns the study's `[[experiment]]` tables.
fn write_flows(dir: &Path) -> String {
    let mut text = String::new();
    for (k, (name, time_scale, gain_scale, nk)) in FLOWS.into_iter().enumerate() {
        let model = paper000_operating_point(time_scale, gain_scale, nk);
        let u = paper000_prbs(k as u64 + 1).generate().unwrap();
        let exp = simulate_with_noise(&model, &u, 0.05, 101 + k as u64);
        let ds = Dataset::new(
            60.0,
            vec!["gate_cm".into(), "level".into()],
            vec![exp.u, exp.y],
        )
        .unwrap();
        write_csv(&dir.join(format!("bocal-{name}.csv")), &ds, Some("time_s")).unwrap();
        text.push_str(&format!(
            "[[experiment]]\nname = \"{name}\"\ndata = \"bocal-{name}.csv\"\ninput = \"gate_cm\"\noutput = \"level\"\ntime = \"time_s\"\n\n"
        ));
    }
    text
}

/// The search and specification of the demo's study (PM 45°, robust PI with GM 1.5).
const FLOWS_STUDY: &str = r#"
[identify]
structures = ["armax"]
na = 2
nb = "1..2"
nc = "1..2"
nk = "3..12"
split = 300
detrend = "none"

[controller]
phase_margin_deg = 45
band = 0.05
wc = [0.0004, 0.004]
wc_step = 0.0004
robust = true
gain_margin = 1.5
design_pm = [65, 85]
design_pm_step = 10
"#;

/// The true continuous plant of each flow: the exact ZOH equivalent of the model that made
/// the data (its noise model aside).
fn truths() -> Vec<(String, canalid_design::Tf)> {
    FLOWS
        .iter()
        .map(|(name, ts, gs, nk)| {
            let m = paper000_operating_point(*ts, *gs, *nk);
            let c = canalid_ident::continuous::d2c_plant(&m).unwrap();
            (name.to_string(), c.to_tf().unwrap())
        })
        .collect()
}

/// Issue 11's acceptance on pools whose truth is known: the recommended PI keeps
/// PM >= spec - 5° and GM >= spec - 0.2 on the *true* plants (not the identified ones), and
/// its worst settling time on them is within 1.3 times that of the best candidate of the
/// robust grid that keeps those margins on all of them.
#[test]
fn the_recommended_pi_holds_on_the_true_plants_at_three_flows() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "name = \"three flows\"\n{}{FLOWS_STUDY}",
        write_flows(dir.path())
    );
    let s = study(dir.path(), &text).unwrap();
    let report = s
        .run(&RunOptions::default(), &mut canalid_study::Quiet)
        .unwrap();
    let c = report.controller.ok().expect("a controller");
    let key = c.recommended.as_deref().unwrap_or_else(|| {
        panic!("no recommendation: {}", c.verdict.summary);
    });
    let (kp, ki) = match key {
        "nominal_pi" => {
            let p = c.nominal_pi.ok().unwrap();
            (p.kp, p.ki)
        }
        "robust_pi" => {
            let p = c.robust_pi.ok().unwrap();
            (p.kp, p.ki)
        }
        other => panic!("unknown key {other}"),
    };
    // The identified set: 3 models and 20 samples of each ellipsoid.
    assert_eq!(c.check_set.kind, "identified");
    assert_eq!(c.check_set.n_models, 3 * 21);
    assert_eq!(
        c.check_set.n_evaluated + c.check_set.excluded.len(),
        c.check_set.n_models
    );
    let truths = truths();
    let pi = |kp: f64, ki: f64| canalid_design::tune::Pi { kp, ki, wc: 1.0 }.tf();
    let (pm_min, gm_min) = (45.0 - 5.0, 1.5 - 0.2);
    let holds = |kp: f64, ki: f64| -> Option<f64> {
        let r = canalid_design::robust::evaluate(&pi(kp, ki), &truths, 40_000.0, 0.05).ok()?;
        let ok = r.members.iter().all(|m| {
            m.rhp_poles == 0
                && m.phase_margin_deg.is_some_and(|p| p >= pm_min)
                && m.gain_margin.is_none_or(|g| g >= gm_min)
        });
        (ok && r.worst.all_settled).then(|| {
            r.members
                .iter()
                .filter_map(|m| m.settling_time_s)
                .fold(0.0, f64::max)
        })
    };
    // The margins on each truth, by the margins routine on C G (the loop as written).
    for (name, g) in &truths {
        let m = canalid_design::margins::margins(&pi(kp, ki).mul(g)).unwrap();
        let pm = m.phase_margin_deg.unwrap();
        eprintln!(
            "{key} Kp {kp:.4} Ki {ki:.5} on the true `{name}`: PM {pm:.2}°, GM {:?}",
            m.gain_margin
        );
        assert!(pm >= pm_min, "{key} on the true `{name}`: PM {pm}°");
        if let Some(gm) = m.gain_margin {
            assert!(gm >= gm_min, "{key} on the true `{name}`: GM {gm}");
        }
    }
    let worst = holds(kp, ki).expect("the recommended PI settles on every truth");
    let best = c
        .robust_pi
        .ok()
        .unwrap()
        .candidates
        .iter()
        .filter(|cand| cand.kp.is_finite() && cand.ki.is_finite())
        .filter_map(|cand| holds(cand.kp, cand.ki))
        .fold(f64::INFINITY, f64::min);
    eprintln!("worst settling on the truths {worst:.0} s, best holding candidate {best:.0} s");
    assert!(
        worst <= 1.3 * best,
        "worst settling {worst} s against the best candidate's {best} s"
    );
    // The same against PIs the search never saw: a grid over (Kp, Ki) itself, from a quarter
    // to four times the recommended gains in steps of 2^(1/3), judged directly on the truths
    // (margins first, then the settling of the loops that keep them).
    let scale = |k: i32| 2f64.powf(f64::from(k) / 3.0);
    let mut dense_best = (f64::INFINITY, 0.0, 0.0);
    for i in -6..=6 {
        for j in -6..=6 {
            let (p, q) = (kp * scale(i), ki * scale(j));
            let keeps = truths.iter().all(|(_, g)| {
                let l = pi(p, q).mul(g);
                matches!(canalid_design::stability::closed_loop_rhp_poles(&l), Ok(0))
                    && canalid_design::margins::margins(&l).is_ok_and(|m| {
                        m.phase_margin_deg.is_some_and(|v| v >= pm_min)
                            && m.gain_margin.is_none_or(|v| v >= gm_min)
                    })
            });
            if let Some(ts) = keeps.then(|| holds(p, q)).flatten() {
                if ts < dense_best.0 {
                    dense_best = (ts, p, q);
                }
            }
        }
    }
    eprintln!(
        "best PI of the (Kp, Ki) grid on the truths: Kp {:.4} Ki {:.5}, worst settling {:.0} s",
        dense_best.1, dense_best.2, dense_best.0
    );
    assert!(
        worst <= 1.3 * dense_best.0,
        "worst settling {worst} s against {} s for Kp {} Ki {} of the (Kp, Ki) grid",
        dense_best.0,
        dense_best.1,
        dense_best.2
    );
    // The verdict at the top of the page, its tone that of the recommendation.
    let html = report.to_html();
    let verdict_at = html.find("Verdict").expect("a verdict section");
    assert!(verdict_at < html.find("Experiments").unwrap_or(usize::MAX));
    assert!(html.contains("Recommended: the "), "{}", c.verdict.summary);
}

/// A controller that misses its specification on an identified model gets no green banner:
/// the nominal PI, tuned for PM 45° on the first experiment, is checked on the second,
/// slower one, where (computed here on its exact continuous model) its PM is below 45°.
#[test]
fn no_green_banner_over_a_pi_that_misses_on_an_identified_model() {
    let dir = tempfile::tempdir().unwrap();
    write_data(dir.path());
    let s = study(dir.path(), STUDY).unwrap();
    let report = s
        .run(&RunOptions::default(), &mut canalid_study::Quiet)
        .unwrap();
    let c = report.controller.ok().expect("a controller");
    let p = c.nominal_pi.ok().expect("a nominal PI");
    let b = report.experiments[1].model.as_ref().unwrap();
    let g = b
        .continuous
        .as_ref()
        .unwrap()
        .transfer_function
        .to_tf()
        .unwrap();
    let l = canalid_design::tune::Pi {
        kp: p.kp,
        ki: p.ki,
        wc: p.wc,
    }
    .tf()
    .mul(&g);
    let pm = canalid_design::margins::margins(&l)
        .unwrap()
        .phase_margin_deg
        .unwrap();
    // The premise, 1° clear of the specification.
    assert!(
        pm < 44.0,
        "PM {pm}° on `b`: the premise of the test does not hold"
    );
    assert_eq!(c.recommended, None, "{}", c.verdict.summary);
    let j = &c.verdict.judgements[0];
    assert!(!j.meets_specification);
    assert!(
        j.failures
            .iter()
            .any(|f| f.starts_with("PM ") && f.contains("`b`")),
        "{:?}",
        j.failures
    );
    assert!(c.verdict.summary.contains("No PI is recommended"));
    let html = report.to_html();
    assert!(
        !html.contains("Every step gave its result."),
        "a green banner"
    );
    assert!(html.contains("<div class=\"note bad\">No PI is recommended"));
    // report.json: `recommended` is null, every PI keeps kp and ki.
    let json: serde_json::Value = serde_json::to_value(&report).unwrap();
    assert!(json["controller"]["recommended"].is_null());
    assert!(json["controller"]["nominal_pi"]["kp"].is_number());
    assert!(json["controller"]["nominal_pi"]["ki"].is_number());
}

/// `time_s,gate,offtake,level`: the ARMAX pool A = 1 - 1.5 q^-1 + 0.7 q^-2, C = 1 + 0.5 q^-1
/// with the gate (B = 0.5 + 0.3 q^-1, nk = 3) and a measured offtake leaving it (B = -0.4 -
/// 0.2 q^-1, nk = 1), both random holds of 3 to 12 samples, innovations of sd 0.1.
fn write_two_inputs(dir: &Path) {
    use canalid_data::rng::Rng;
    let n = 2000;
    let mut g = Rng::new(21);
    let holds = |g: &mut Rng| {
        let mut v = Vec::with_capacity(n);
        let mut level = 1.0;
        while v.len() < n {
            for _ in 0..3 + g.below(10) {
                v.push(level);
            }
            level = -level;
        }
        v.truncate(n);
        v
    };
    let gate = holds(&mut g);
    let offtake = holds(&mut g);
    let e: Vec<f64> = (0..n).map(|_| 0.1 * g.normal()).collect();
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let mut y = vec![0.0; n];
    for t in 0..n {
        y[t] =
            1.5 * at(&y, t, 1) - 0.7 * at(&y, t, 2) + 0.5 * at(&gate, t, 3) + 0.3 * at(&gate, t, 4)
                - 0.4 * at(&offtake, t, 1)
                - 0.2 * at(&offtake, t, 2)
                + e[t]
                + 0.5 * at(&e, t, 1);
    }
    let ds = Dataset::new(
        60.0,
        vec!["gate".into(), "offtake".into(), "level".into()],
        vec![gate, offtake, y],
    )
    .unwrap();
    write_csv(&dir.join("pool.csv"), &ds, Some("time_s")).unwrap();
}

#[test]
fn a_measured_offtake_is_identified_jointly_and_removed_before_the_gate_model() {
    let dir = tempfile::tempdir().unwrap();
    write_two_inputs(dir.path());
    let text = |inputs: &str| {
        format!(
            "name = \"pool\"\n[[experiment]]\nname = \"p\"\ndata = \"pool.csv\"\ninputs = {inputs}\n\
             output = \"level\"\ntime = \"time_s\"\n[identify]\nstructures = [\"armax\"]\nna = 2\n\
             nb = 2\nnc = 1\nnk = \"2..4\"\nsplit = 1500\ndetrend = \"none\"\n"
        )
    };
    let run = |s: Study| {
        s.run(
            &RunOptions {
                out_dir: dir.path().join("out"),
            },
            &mut |_: &Event| {},
        )
        .unwrap()
    };
    let joint = run(study(dir.path(), &text("[\"gate\", \"offtake\"]")).unwrap());
    let e = &joint.experiments[0];
    let d = e.disturbances.as_ref().expect("the joint model");
    // The search over the offtake's delay 0..4 finds 1, the gate's 3; the static gains are
    // B(1)/A(1) = 0.8/0.2 = 4 and -0.6/0.2 = -3.
    assert_eq!(d.nk, [3, 1]);
    assert!(
        (d.static_gains[0] - 4.0).abs() < 0.3,
        "{:?}",
        d.static_gains
    );
    assert!(
        (d.static_gains[1] + 3.0).abs() < 0.3,
        "{:?}",
        d.static_gains
    );
    assert!(d.model_file.as_deref() == Some("models/p-joint.json"));
    let m = e.model.as_ref().unwrap();
    assert_eq!(m.orders.nk, 3);
    let truth = [("a1", -1.5), ("a2", 0.7), ("b1", 0.5), ("b2", 0.3)];
    let mut worst_joint: f64 = 0.0;
    for (name, t) in truth {
        let p = m.parameters.iter().find(|p| p.name == name).unwrap();
        worst_joint = worst_joint.max((p.value - t).abs() / p.std);
    }
    assert!(
        joint
            .warnings
            .iter()
            .any(|w| w.contains("identified jointly") && w.contains("`offtake`")),
        "{:?}",
        joint.warnings
    );
    // The same pool with the offtake left out: its effect is an unmodelled, coloured
    // disturbance that the ARMAX noise model cannot carry.
    let alone = run(study(dir.path(), &text("[\"gate\"]")).unwrap());
    let ea = &alone.experiments[0];
    assert!(ea.disturbances.is_none());
    let ma = ea.model.as_ref().unwrap();
    let worst_alone = truth
        .iter()
        .map(|(name, t)| {
            let p = ma.parameters.iter().find(|p| p.name == *name).unwrap();
            (p.value - t).abs() / p.std
        })
        .fold(0.0, f64::max);
    eprintln!(
        "worst |z|: {worst_joint:.2} with the offtake, {worst_alone:.2} without (nk {})",
        ma.orders.nk
    );
    // Every gate parameter within 3 sd with the offtake identified; without it, biased.
    assert!(worst_joint < 3.0, "worst |z| {worst_joint}");
    assert!(
        worst_alone > 5.0,
        "worst |z| without the offtake {worst_alone}"
    );
    // The controller part runs on the gate's channel.
    assert!(joint.model_set.ok().is_some());
    // The commands of the report start with the joint search.
    let c = joint
        .commands
        .iter()
        .find(|c| c.step.starts_with("joint model of `p`"))
        .expect("the joint command");
    assert!(
        c.command.contains("--input gate,offtake") && c.command.contains("--nk 2..4,0..4"),
        "{}",
        c.command
    );
}

#[test]
fn the_two_stage_method_projects_the_gate_on_the_reference_and_the_offtake() {
    // The pool of `write_two_inputs` with a reference column: the projection runs over
    // both external signals, and the note says so (the statistics of the projection are
    // tested in crates/cli/tests/cli_miso.rs).
    let dir = tempfile::tempdir().unwrap();
    write_two_inputs(dir.path());
    let ds = canalid_data::read_csv(
        &dir.path().join("pool.csv"),
        &canalid_data::CsvOptions::with_time_column("time_s".to_string()),
    )
    .unwrap();
    let gate = ds.channel("gate").unwrap().to_vec();
    // A "reference" that explains most of the gate: the gate's own steps, slightly moved.
    let r: Vec<f64> = gate
        .iter()
        .enumerate()
        .map(|(t, g)| g + 0.1 * ((t / 50) % 2) as f64)
        .collect();
    let names = ["gate", "offtake", "level"];
    let mut cols: Vec<Vec<f64>> = names
        .iter()
        .map(|n| ds.channel(n).unwrap().to_vec())
        .collect();
    cols.push(r);
    let out = Dataset::new(
        60.0,
        names
            .iter()
            .map(|s| s.to_string())
            .chain(["r".to_string()])
            .collect(),
        cols,
    )
    .unwrap();
    write_csv(&dir.path().join("loop.csv"), &out, Some("time_s")).unwrap();
    let text = "name = \"pool\"\n[[experiment]]\nname = \"p\"\ndata = \"loop.csv\"\n\
                inputs = [\"gate\", \"offtake\"]\nreference = \"r\"\noutput = \"level\"\n\
                time = \"time_s\"\n[identify]\nstructures = [\"armax\"]\nna = 2\nnb = 2\nnc = 1\n\
                nk = \"2..4\"\nsplit = 1500\ndetrend = \"none\"\n";
    let rep = study(dir.path(), text)
        .unwrap()
        .run(
            &RunOptions {
                out_dir: dir.path().join("out"),
            },
            &mut |_: &Event| {},
        )
        .unwrap();
    let w = &rep.experiments[0].model.as_ref().unwrap().warnings;
    assert!(
        w.iter().any(|w| w.contains("two-stage method")
            && w.contains("the inputs no controller moves (`offtake`)")),
        "{w:?}"
    );
    assert_eq!(rep.experiments[0].disturbances.as_ref().unwrap().nk, [3, 1]);
}
