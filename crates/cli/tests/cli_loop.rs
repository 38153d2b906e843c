//! `canalid loop`, `canalid step --compare` and the figures of paper 001 (Figs. 11, 14, 15)
//! end to end (issue 5): JSON keys and their consistency, figures, unstable loops, bad input.
#![allow(clippy::needless_range_loop)]

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;

const G11_FRAC: &str = "2.056/(1+4.0*s^0.91)*exp(-1.05*s)";
const EQ17: &str = "(1.401*s+0.2223)/s";
const EQ18: &str = "(1.051*s+0.3175)/s";

fn json_of(args: &[&str]) -> Value {
    let out = canalid().args(args).output().expect("run canalid");
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn step_json(controller: &str, extra: &[&str]) -> Value {
    let mut args = vec![
        "step",
        "--plant",
        G11_FRAC,
        "--controller",
        controller,
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--json",
        "-",
    ];
    args.extend_from_slice(extra);
    json_of(&args)
}

#[test]
fn loop_json_is_complete_and_consistent() {
    let v = json_of(&[
        "loop",
        "--plant",
        G11_FRAC,
        "--controller",
        EQ18,
        "--points",
        "800",
        "--json",
        "-",
    ]);
    for key in [
        "stable",
        "closed_loop_rhp_poles",
        "margins",
        "bandwidth_rad_s",
        "mt",
        "w",
        "open_loop",
        "sensitivity",
        "complementary_sensitivity",
        "control_sensitivity",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["stable"], true);
    assert_eq!(v["closed_loop_rhp_poles"], 0);
    // The sampled Nyquist curve gives the same count.
    assert_eq!(v["nyquist_encirclements"], 0);
    let w = floats(&v["w"]);
    assert_eq!(w.len(), 800);
    for k in ["magnitude", "magnitude_db", "phase_deg", "re", "im"] {
        assert_eq!(floats(&v["open_loop"][k]).len(), 800, "open_loop.{k}");
    }
    // The margins are those of `canalid step` on the same loop (the same routine, the same
    // loop C G: equal to the last digit).
    let s = step_json(EQ18, &[]);
    assert_eq!(v["margins"], s["margins"], "loop vs step margins");
    // S + T = 1 at every point, from the JSON's magnitudes and phases (phases reach a few
    // thousand degrees: rounding of cos/sin ~1e-13; JSON prints shortest round-trip digits).
    let (sm, sp) = (
        floats(&v["sensitivity"]["magnitude"]),
        floats(&v["sensitivity"]["phase_deg"]),
    );
    let (tm, tp) = (
        floats(&v["complementary_sensitivity"]["magnitude"]),
        floats(&v["complementary_sensitivity"]["phase_deg"]),
    );
    for k in 0..w.len() {
        let re = sm[k] * sp[k].to_radians().cos() + tm[k] * tp[k].to_radians().cos();
        let im = sm[k] * sp[k].to_radians().sin() + tm[k] * tp[k].to_radians().sin();
        let scale = sm[k].max(tm[k]).max(1.0);
        assert!(
            (re - 1.0).abs() < 1e-10 * scale && im.abs() < 1e-10 * scale,
            "w {}: S + T = {re} + {im} j",
            w[k]
        );
    }
    // |L| from re, im.
    let (re, im, mag) = (
        floats(&v["open_loop"]["re"]),
        floats(&v["open_loop"]["im"]),
        floats(&v["open_loop"]["magnitude"]),
    );
    for k in 0..w.len() {
        assert!((re[k].hypot(im[k]) - mag[k]).abs() < 1e-12 * mag[k]);
    }
    // The bandwidth lies between the last grid point above |T(0)|/sqrt 2 and the first below
    // (T(0) = 1, integral action); M_t is at least the grid's largest |T|.
    let bw = v["bandwidth_rad_s"].as_f64().unwrap();
    let level = 1.0 / 2f64.sqrt();
    let k = tm.iter().position(|&t| t < level).unwrap();
    assert!(w[k - 1] <= bw && bw <= w[k], "{} {bw} {}", w[k - 1], w[k]);
    let tmax = tm.iter().copied().fold(0.0, f64::max);
    let mt = v["mt"].as_f64().unwrap();
    assert!(mt >= tmax && mt - tmax < 1e-3, "{mt} {tmax}");
    // Ms of the data below the refined Ms, within the grid's resolution (800 points over
    // 3.5 decades: a relative step of 1 %, the peak parabolic: well under 1e-3).
    let ms = v["margins"]["ms"].as_f64().unwrap();
    let smax = sm.iter().copied().fold(0.0, f64::max);
    assert!(
        smax <= ms * (1.0 + 1e-12) && ms - smax < 1e-3,
        "{smax} {ms}"
    );
    // The default range: two decades below the lowest crossover.
    let lo = v["crossovers"]["gain"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["w_rad_s"].as_f64().unwrap())
        .chain(v["margins"]["w_pc"].as_f64())
        .fold(f64::INFINITY, f64::min);
    assert!((w[0] - lo / 100.0).abs() < 1e-12 * w[0], "{} vs {lo}", w[0]);
    assert_eq!(v["range"]["default"], true);
}

#[test]
fn loop_figures_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let bode = dir.path().join("bode.svg");
    let nyq = dir.path().join("nyquist.png");
    let json = dir.path().join("loop.json");
    let (_, err) = expect_success(
        canalid()
            .args(["loop", "--plant", G11_FRAC, "--controller", EQ17])
            .args(["--w-min", "1e-3", "--w-max", "20", "--points", "600"])
            .arg("--json")
            .arg(&json)
            .arg("--bode")
            .arg(&bode)
            .arg("--nyquist")
            .arg(&nyq),
    );
    assert!(err.contains("wrote"), "{err}");
    let svg = std::fs::read_to_string(&bode).unwrap();
    assert!(svg.contains("(a) |L|, |S|, |T| (dB)") && svg.contains("(b) phase of L"));
    assert!(svg.contains("w_gc"), "crossover markers");
    assert!(std::fs::read(&nyq).unwrap().starts_with(PNG_SIGNATURE));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["range"]["default"], false);
    assert_eq!(floats(&v["w"])[0], 1e-3);
    // The other formats.
    let bode_png = dir.path().join("b.png");
    let nyq_svg = dir.path().join("n.svg");
    expect_success(
        canalid()
            .args(["loop", "--plant", G11_FRAC, "--controller", EQ18])
            .arg("--bode")
            .arg(&bode_png)
            .arg("--nyquist")
            .arg(&nyq_svg),
    );
    assert!(std::fs::read(&bode_png).unwrap().starts_with(PNG_SIGNATURE));
    let svg = std::fs::read_to_string(&nyq_svg).unwrap();
    assert!(svg.contains("Nyquist diagram") && svg.contains("1/Ms"));
}

#[test]
fn loop_unstable_writes_the_open_loop_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("u.json");
    let nyq = dir.path().join("u.svg");
    let bode = dir.path().join("ub.svg");
    let out = canalid()
        .args(["loop", "--plant", "exp(-s)/s", "--controller", "1.6"])
        .arg("--json")
        .arg(&json)
        .arg("--nyquist")
        .arg(&nyq)
        .arg("--bode")
        .arg(&bode)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("unstable") && err.contains("2 closed-loop pole(s) in the right half-plane"),
        "{err}"
    );
    assert!(err.contains("--bode not written"), "{err}");
    assert!(!bode.exists());
    assert!(std::fs::read_to_string(&nyq)
        .unwrap()
        .contains("Nyquist diagram"));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["stable"], false);
    assert_eq!(v["closed_loop_rhp_poles"], 2);
    assert_eq!(v["nyquist_encirclements"], 2);
    // The margins are those of L, given for an unstable loop too (issue 11: as
    // python-control's stability_margins and MATLAB's margin): 1.6 e^{-s}/s crosses -180°
    // at w = pi/2 where |L| = 1.6/(pi/2), so GM = pi/3.2 < 1.
    let gm = v["margins"]["gain_margin"].as_f64().unwrap();
    assert!((gm - std::f64::consts::PI / 3.2).abs() < 1e-9, "{gm}");
    for k in [
        "sensitivity",
        "complementary_sensitivity",
        "control_sensitivity",
        "bandwidth_rad_s",
        "mt",
    ] {
        assert!(v[k].is_null(), "{k} of an unstable loop: {}", v[k]);
    }
    assert_eq!(floats(&v["open_loop"]["re"]).len(), 1000);
}

#[test]
fn loop_bad_input_is_exit_2_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "loop",
        "--plant",
        "1/(1+s)*exp(-0.2*s)",
        "--controller",
        "1",
    ];
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--plant".into(), "1/(1+s".into()], "--plant"),
        (vec!["--controller".into(), "s^2".into()], "--controller"),
        (
            vec!["--w-min".into(), "10".into(), "--w-max".into(), "1".into()],
            "--w-min",
        ),
        (vec!["--w-min".into(), "NaN".into()], "--w-min"),
        (vec!["--w-max".into(), "-3".into()], "--w-max"),
        (vec!["--points".into(), "1".into()], "--points"),
        (vec!["--points".into(), "1000000".into()], "--points"),
        (vec!["--bode".into(), "fig.pdf".into()], "--bode"),
        (vec!["--nyquist".into(), "fig".into()], "--nyquist"),
        (
            vec![
                "--json".into(),
                dir.path()
                    .join("missing/x.json")
                    .to_string_lossy()
                    .into_owned(),
            ],
            "--json",
        ),
    ];
    for (extra, flag) in cases {
        let mut cmd = canalid();
        // Later occurrences of --plant/--controller are refused by clap; build them fresh.
        let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        for pair in extra.chunks(2) {
            if let Some(i) = args.iter().position(|a| *a == pair[0]) {
                args[i + 1] = pair[1].clone();
            } else {
                args.extend_from_slice(pair);
            }
        }
        cmd.args(&args);
        expect_failure(&mut cmd, 2, &[flag]);
    }
}

/// Fig. 11: eqs. (17), (18) and the paper's PID on the fractional G11.
#[test]
fn step_compare_keeps_the_main_keys_and_matches_single_runs() {
    let pid = "(0.02*s^2+0.2*s+0.08)/(s*(0.01*s+1))";
    let alone = step_json(EQ18, &[]);
    let v = step_json(
        EQ18,
        &["--compare", EQ17, "--compare", pid, "--compare", "5"],
    );
    // Every top-level key of the single run is unchanged.
    for (k, x) in alone.as_object().unwrap() {
        assert_eq!(&v[k], x, "key {k} changed by --compare");
    }
    let cmp = v["compare"].as_array().unwrap();
    assert_eq!(cmp.len(), 3);
    // Each compared controller equals its own `canalid step` run (the same computation).
    for (entry, c) in cmp.iter().zip([EQ17, pid]) {
        let single = step_json(c, &[]);
        assert_eq!(entry["controller"], c);
        assert_eq!(entry["stable"], true);
        for k in [
            "settling_time_s",
            "peak",
            "overshoot_percent",
            "control_peak",
            "iae",
            "margins",
        ] {
            assert_eq!(entry[k], single[k], "{c}: {k}");
        }
    }
    // Table 4 (converged values in LOOPS.md): eq. 17 7.2325 s / 1.03609, PID 14.588 s.
    assert!((cmp[0]["settling_time_s"].as_f64().unwrap() - 7.2325).abs() < 2e-3);
    assert!((cmp[0]["peak"].as_f64().unwrap() - 1.03609).abs() < 1e-4);
    assert!((cmp[1]["settling_time_s"].as_f64().unwrap() - 14.588).abs() < 2e-2);
    // The unstable one: no numbers.
    assert_eq!(cmp[2]["stable"], false);
    assert_eq!(cmp[2]["closed_loop_rhp_poles"], 2);
    for k in ["settling_time_s", "peak", "margins", "iae"] {
        assert!(cmp[2].get(k).is_none(), "{k} of an unstable loop");
    }
    // The figure: two panels.
    let dir = tempfile::tempdir().unwrap();
    let fig = dir.path().join("fig11.svg");
    let (out, err) = expect_success(
        canalid()
            .args(["step", "--plant", G11_FRAC, "--controller", EQ18])
            .args(["--t-end", "40", "--band", "0.05", "--compare", EQ17])
            .args(["--compare", "5", "--plot"])
            .arg(&fig),
    );
    assert!(
        out.contains("compare (1.401*s+0.2223)/s: settling"),
        "{out}"
    );
    assert!(out.contains("compare 5: unstable"), "{out}");
    assert!(err.contains("note: --compare 5"), "{err}");
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.contains("(a) closed-loop unit step") && svg.contains("(b) control signal"));
    let png = dir.path().join("fig11.png");
    expect_success(
        canalid()
            .args(["step", "--plant", G11_FRAC, "--controller", EQ18])
            .args([
                "--t-end",
                "40",
                "--band",
                "0.05",
                "--compare",
                EQ17,
                "--plot",
            ])
            .arg(&png),
    );
    assert!(std::fs::read(&png).unwrap().starts_with(PNG_SIGNATURE));
    expect_failure(
        canalid()
            .args(["step", "--plant", G11_FRAC, "--controller", EQ18])
            .args(["--t-end", "40", "--band", "0.05", "--compare", "1/(s+"]),
        2,
        &["--compare"],
    );
}

fn tito_freq(controller: &str, extra: &[&str]) -> Value {
    let mut args = vec![
        "tito",
        "freq",
        "--model",
        "paper001-table2",
        "--controller",
        controller,
        "--w-min",
        "1e-3",
        "--w-max",
        "10",
        "--points",
        "300",
        "--json",
        "-",
    ];
    args.extend_from_slice(extra);
    json_of(&args)
}

/// Fig. 14: the gate-to-y_dwe response under eqs. (17) and (18).
#[test]
fn tito_freq_compare_and_figure() {
    let alone17 = tito_freq(EQ17, &[]);
    let alone18 = tito_freq(EQ18, &[]);
    let v = tito_freq(
        EQ17,
        &["--compare-controller", EQ18, "--compare-controller", "10"],
    );
    for k in [
        "w",
        "magnitude",
        "magnitude_db",
        "phase_deg",
        "bandwidth_rad_s",
    ] {
        assert_eq!(v[k], alone17[k], "{k}");
    }
    let c = &v["compare"][0];
    assert_eq!(c["stable"], true);
    for k in ["magnitude", "magnitude_db", "phase_deg", "bandwidth_rad_s"] {
        assert_eq!(c[k], alone18[k], "compare {k}");
    }
    // The paper's claim: eq. (18) gives the wider bandwidth (first fall of |H| below
    // |H(0)|/sqrt 2: 0.2444 against 0.2117 rad/s).
    let (b17, b18) = (
        v["bandwidth_rad_s"].as_f64().unwrap(),
        c["bandwidth_rad_s"].as_f64().unwrap(),
    );
    assert!(b18 > b17, "{b18} vs {b17}");
    assert!(
        (b17 - 0.2117).abs() < 1e-3 && (b18 - 0.2444).abs() < 1e-3,
        "{b17} {b18}"
    );
    // |H| at the bandwidth: between the grid neighbours' magnitudes around the level.
    let h0 = 0.3563 * 0.8653 / 2.056;
    let (w, m) = (floats(&v["w"]), floats(&v["magnitude"]));
    let k = m.iter().position(|&x| x < h0 / 2f64.sqrt()).unwrap();
    assert!(w[k - 1] <= b17 && b17 <= w[k]);
    let u = &v["compare"][1];
    assert_eq!(u["stable"], false);
    assert!(u.get("magnitude").is_none());
    let dir = tempfile::tempdir().unwrap();
    for name in ["fig14.svg", "fig14.png"] {
        let fig = dir.path().join(name);
        expect_success(
            canalid()
                .args([
                    "tito",
                    "freq",
                    "--model",
                    "paper001-table2",
                    "--controller",
                    EQ17,
                ])
                .args(["--compare-controller", EQ18, "--plot"])
                .arg(&fig),
        );
        check_figure(&fig, "(a) |H| of gate u2");
    }
    // An unstable main pump loop is an error, not numbers.
    expect_failure(
        canalid().args([
            "tito",
            "freq",
            "--model",
            "paper001-table2",
            "--controller",
            "10",
        ]),
        1,
        &["unstable", "2 closed-loop pole(s)"],
    );
}

fn check_figure(path: &Path, title: &str) {
    let bytes = std::fs::read(path).unwrap();
    if path.extension().unwrap() == "png" {
        assert!(bytes.starts_with(PNG_SIGNATURE));
    } else {
        assert!(String::from_utf8_lossy(&bytes).contains(title));
    }
}

/// Fig. 15: the gate step of y_dwe under eqs. (17) and (18).
#[test]
fn tito_step_compare_and_figure() {
    let run = |c: &str, extra: &[&str]| {
        let mut args = vec![
            "tito",
            "step",
            "--model",
            "paper001-table2",
            "--input",
            "u2",
            "--output",
            "y2",
            "--close-pump-loop",
            "--controller",
            c,
            "--t-end",
            "60",
            "--band",
            "0.05",
            "--json",
            "-",
        ];
        args.extend_from_slice(extra);
        json_of(&args)
    };
    let alone = run(EQ18, &[]);
    let v = run(EQ17, &["--compare-controller", EQ18]);
    let c = &v["compare"][0];
    for k in [
        "settling_time_s",
        "peak",
        "overshoot_percent",
        "control_peak",
        "iae",
    ] {
        assert_eq!(c[k], alone[k], "{k}");
    }
    // The paper's claim: faster with eq. (18) (11.63 s against 14.13 s, 5 % band).
    let (t17, t18) = (
        v["settling_time_s"].as_f64().unwrap(),
        c["settling_time_s"].as_f64().unwrap(),
    );
    assert!(t18 < t17, "{t18} vs {t17}");
    let dir = tempfile::tempdir().unwrap();
    for name in ["fig15.svg", "fig15.png"] {
        let fig = dir.path().join(name);
        expect_success(
            canalid()
                .args([
                    "tito",
                    "step",
                    "--model",
                    "paper001-table2",
                    "--input",
                    "u2",
                ])
                .args(["--output", "y2", "--close-pump-loop", "--controller", EQ17])
                .args([
                    "--compare-controller",
                    EQ18,
                    "--t-end",
                    "60",
                    "--band",
                    "0.05",
                ])
                .arg("--plot")
                .arg(&fig),
        );
        check_figure(&fig, "(b) pump command u1");
    }
    // Without the loop there is no controller to compare (clap: exit 2).
    let out = canalid()
        .args([
            "tito",
            "step",
            "--model",
            "paper001-table1",
            "--input",
            "u2",
        ])
        .args(["--output", "y2", "--t-end", "60", "--band", "0.05"])
        .args(["--compare-controller", EQ18])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
