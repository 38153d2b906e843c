//! Regression tests for the reproducers found by mutation fuzzing of the release binary: each
//! one panicked (exit 101), aborted (134) or ran without bound before. Each now ends quickly
//! with a precise message (exit 1 or 2), or succeeds where the result is defined (the zero
//! response before a delay).

mod common;

use common::*;

fn run(args: &[&str]) -> assert_cmd::Command {
    let mut c = canalid();
    c.args(args);
    // A bound on each case: a regression to unbounded work fails the test instead of hanging.
    c.timeout(std::time::Duration::from_secs(60));
    c
}

/// `identify` on the demo data (its channels, --na 2 --nb 2 --nk 6), then `extra`.
fn demo_identify<'a>(data: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "identify", "--data", data, "--input", "gate_cm", "--output", "level", "--time", "time_s",
        "--na", "2", "--nb", "2", "--nk", "6",
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn a_delay_longer_than_the_horizon_is_a_zero_response() {
    let (out, _) = expect_success(&mut run(&[
        "simulate",
        "--model",
        "exp(-2*s)/(s+1)",
        "--step",
        "--t-end",
        "1",
        "--json",
        "-",
    ]));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let y = v["y"].as_array().unwrap();
    assert!(!y.is_empty());
    assert!(y.iter().all(|x| x.as_f64() == Some(0.0)));
}

#[test]
fn a_closed_loop_shorter_than_its_delay_says_so() {
    // The paper-001 loop over 1 s (its delay is 1.05 s): nothing settles, which is exit 1.
    expect_failure(
        &mut run(&[
            "step",
            "--plant",
            "2.056/(1+4.0*s^0.91)*exp(-1.05*s)",
            "--controller",
            "(1.051*s+0.3175)/s",
            "--t-end",
            "1",
            "--band",
            "0.05",
        ]),
        1,
        &["--t-end"],
    );
}

#[test]
fn huge_powers_point_at_the_power() {
    for m in ["1/s^1e308", "1/(1+s^1e5)", "1/(1+s^3000)"] {
        expect_failure(
            &mut run(&["simulate", "--model", m, "--step", "--t-end", "1"]),
            2,
            &["--model", "power of s", "^"],
        );
    }
}

#[test]
fn deep_nesting_is_refused_not_a_stack_overflow() {
    let deep = format!("{}1{}", "(".repeat(4400), ")".repeat(4400));
    expect_failure(
        &mut run(&["simulate", "--model", &deep, "--step", "--t-end", "1"]),
        2,
        &["nested more than 200"],
    );
    let fb = format!("{}1{}", "feedback(".repeat(3000), ",1)".repeat(3000));
    expect_failure(
        &mut run(&["freq", "--model", &fb]),
        2,
        &["nested more than 200"],
    );
}

#[test]
fn a_plant_gain_near_underflow_is_an_error() {
    expect_failure(
        &mut run(&[
            "tune",
            "pi",
            "--plant",
            "1e-200/(s+1)",
            "--phase-margin",
            "60",
            "--band",
            "0.05",
            "--wc",
            "0.2..1.2",
            "--wc-step",
            "0.01",
        ]),
        2,
        &["rescale the plant"],
    );
}

#[test]
fn unrepresentable_canal_geometry_is_refused() {
    let base = [
        "--length",
        "8000",
        "--bottom-width",
        "15",
        "--side-slope",
        "2",
        "--manning",
        "0.025",
        "--bed-slope",
        "5e-5",
        "--downstream-depth",
        "3.5",
        "--flow",
        "20",
    ];
    let with = |flag: &str, value: &str| -> Vec<String> {
        let mut v: Vec<String> = base.iter().map(|s| s.to_string()).collect();
        let i = v.iter().position(|x| x == flag).unwrap();
        v[i + 1] = value.into();
        v
    };
    for (cmd, flag, value) in [
        ("steady", "--flow", "5e-324"),
        ("steady", "--length", "1e308"),
        ("idz", "--manning", "5e-324"),
        ("idz", "--bottom-width", "1e-300"),
    ] {
        let mut args = vec!["canal".to_string(), cmd.to_string()];
        args.extend(with(flag, value));
        if cmd == "steady" {
            args.extend(["--dx".into(), "100".into()]);
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let e = expect_failure(&mut run(&refs), 2, &[flag, "must be between"]);
        // The value is printed short, not as 324 decimals.
        assert!(e.lines().next().unwrap().len() < 300, "{e}");
    }
    let mut args: Vec<String> = vec!["canal".into(), "steady".into()];
    args.extend(with("--flow", "20"));
    args.extend(["--dx".into(), "5e-324".into()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    expect_failure(&mut run(&refs), 2, &["--dx", "cells"]);
}

#[test]
fn slowly_rolling_off_loops_with_long_delays_are_bounded() {
    // e^{-2.05 s}/s^0.5 rolls off as w^-0.5: the margin grid now ends one delay period past
    // the tail where |L| < 1e-2 (issue 11), so the loop is answered, in bounded time, with
    // the closed form: |L| = 1 at w = 1, PM = 180 - 45 - 2.05 rad; the phase crossover at
    // w = (3 pi/4)/2.05, GM = sqrt(w) there (1e-6: the bisections' tolerance).
    let out = run(&[
        "loop",
        "--plant",
        "exp(-2.05*s)",
        "--controller",
        "1/s^0.5",
        "--json",
        "-",
    ])
    .output()
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m = if v["phase_margin_deg"].is_number() {
        &v
    } else {
        &v["margins"]
    };
    let pm = m["phase_margin_deg"].as_f64().unwrap();
    assert!((pm - (135.0 - 2.05f64.to_degrees())).abs() < 1e-6, "{pm}");
    let w_pc = 0.75 * std::f64::consts::PI / 2.05;
    let gm = m["gain_margin"].as_f64().unwrap();
    assert!((gm - w_pc.sqrt()).abs() < 1e-6, "{gm}");
    // A delay of 1e9 s cannot be followed: refused.
    expect_failure(
        &mut run(&["loop", "--plant", "1/(s+1)", "--controller", "exp(-1e9*s)"]),
        2,
        &["roll off"],
    );
}

#[test]
fn a_canal_run_of_a_billion_seconds_is_refused_up_front() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    expect_failure(
        &mut run(&[
            "canal",
            "simulate",
            "--scenario",
            "bocal",
            "--step",
            "0.1",
            "--duration",
            "1e9",
            "--out",
            out.to_str().unwrap(),
        ]),
        2,
        &["--duration", "solver steps"],
    );
    assert!(!out.exists());
}

#[test]
fn a_sum_of_a_hundred_lags_is_their_sum() {
    let model = format!("{}0", "1/(s+1)+".repeat(100));
    let (out, _) = expect_success(&mut run(&[
        "simulate", "--model", &model, "--step", "--t-end", "5", "--json", "-",
    ]));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let y = v["y"].as_array().unwrap();
    let last = y.last().unwrap().as_f64().unwrap();
    // 100 (1 - e^-5) = 99.326
    assert!(
        (last - 100.0 * (1.0 - (-5.0f64).exp())).abs() < 1e-6,
        "{last}"
    );
}

#[test]
fn init_writes_a_template_whose_every_key_is_valid_and_keeps_a_file() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("study.toml");
    expect_success(&mut run(&["init", f.to_str().unwrap()]));
    let text = std::fs::read_to_string(&f).unwrap();
    // Running it fails only on the data files it names, i.e. every key was read.
    expect_failure(
        &mut run(&[
            "run",
            f.to_str().unwrap(),
            "--out",
            d.path().join("r").to_str().unwrap(),
        ]),
        2,
        &["key `data`", "does not exist"],
    );
    // A second init keeps the file.
    std::fs::write(&f, "# edited\n").unwrap();
    expect_failure(&mut run(&["init", f.to_str().unwrap()]), 2, &["--force"]);
    assert_eq!(std::fs::read_to_string(&f).unwrap(), "# edited\n");
    expect_success(&mut run(&["init", f.to_str().unwrap(), "--force"]));
    assert_eq!(std::fs::read_to_string(&f).unwrap(), text);
}

#[test]
fn completions_and_man_page() {
    let (bash, _) = expect_success(&mut run(&["completions", "bash"]));
    assert!(bash.contains("_canalid()") && bash.contains("identify"));
    let (man, _) = expect_success(&mut run(&["man"]));
    assert!(man.starts_with(".ie") || man.contains(".TH canalid 1"));
    assert_eq!(man.matches(".TH ").count(), 1, "one header");
    for sub in ["canalid\\-identify", "canalid\\-run", "canalid\\-tune"] {
        assert!(man.contains(sub), "{sub} missing from the man page");
    }
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_kept() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("d.csv");
    std::fs::copy(demo_csv(), &data).unwrap();
    let before = std::fs::read(&data).unwrap();
    let link = d.path().join("link.csv");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&data, &link).unwrap();
    let identify = |flag: &str, out: &std::path::Path| {
        let mut c = run(&[
            "identify",
            "--input",
            "gate_cm",
            "--output",
            "level",
            "--time",
            "time_s",
            "--structure",
            "arx",
            "--na",
            "2",
            "--nb",
            "2",
            "--nk",
            "6",
        ]);
        c.arg("--data").arg(&data).arg(flag).arg(out);
        c
    };
    expect_failure(
        &mut identify("--json", &data),
        2,
        &["--json", "input --data"],
    );
    #[cfg(unix)]
    expect_failure(&mut identify("--json", &link), 2, &["input --data"]);
    expect_failure(
        &mut identify("--plot", &data),
        2,
        &["--plot", "input --data"],
    );
    assert_eq!(std::fs::read(&data).unwrap(), before);
    // The canal's input file.
    let input = d.path().join("in.csv");
    std::fs::write(&input, "u\n0\n0.1\n0.1\n0\n").unwrap();
    let mut c = run(&["canal", "simulate", "--scenario", "bocal", "--ts", "60"]);
    c.arg("--input-csv")
        .arg(&input)
        .arg("--input-column")
        .arg("u")
        .arg("--out")
        .arg(&input);
    expect_failure(&mut c, 2, &["--out", "input --input-csv"]);
    assert_eq!(
        std::fs::read_to_string(&input).unwrap(),
        "u\n0\n0.1\n0.1\n0\n"
    );
    // The study file of `run`.
    let study = d.path().join("study.toml");
    std::fs::write(&study, "name = \"x\"\n").unwrap();
    let mut c = run(&["run"]);
    c.arg(&study).arg("--json").arg(&study);
    expect_failure(&mut c, 2, &["--json", "input study"]);
    assert_eq!(std::fs::read_to_string(&study).unwrap(), "name = \"x\"\n");
}

#[test]
fn output_folders_keep_what_the_user_put_there() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let demo = |extra: &[&str]| {
        let mut c = run(&["demo", "--no-study", "--out", out.to_str().unwrap()]);
        c.args(extra);
        c
    };
    expect_success(&mut demo(&[]));
    // Its own, unchanged output: a second run may replace it.
    expect_success(&mut demo(&[]));
    // An edited data file is kept.
    let data = out.join("bocal-prbs.csv");
    std::fs::write(&data, "time_s,gate_cm,level\n0,1,2\n").unwrap();
    expect_failure(&mut demo(&[]), 2, &["--out", "edited", "--force"]);
    assert_eq!(
        std::fs::read_to_string(&data).unwrap(),
        "time_s,gate_cm,level\n0,1,2\n"
    );
    expect_success(&mut demo(&["--force"]));
    // A user's file in the folder of a run.
    let study = d.path().join("s.toml");
    std::fs::write(&study, "name = \"x\"\n").unwrap();
    let rep = d.path().join("rep");
    std::fs::create_dir_all(&rep).unwrap();
    std::fs::write(rep.join("notes.txt"), "mine").unwrap();
    let mut c = run(&["run"]);
    c.arg(&study).arg("--out").arg(&rep);
    expect_failure(&mut c, 2, &["notes.txt", "--force"]);
    assert_eq!(
        std::fs::read_to_string(rep.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn a_scenario_value_out_of_range_names_the_file_and_the_pool() {
    let d = tempfile::tempdir().unwrap();
    let sc = d.path().join("two.toml");
    std::fs::write(
        &sc,
        "name = \"two\"\n[upstream]\ntype = \"flow\"\n[[pool]]\nname = \"p1\"\nlength_m = 1000.0\n\
         bottom_width_m = 5.0\nbed_slope = 1e-4\nmanning_n = 5e-324\ntarget_depth_m = 1.8\n\
         [downstream]\ntype = \"level\"\n[steady]\ninflow_m3s = 3.0\n",
    )
    .unwrap();
    let out = d.path().join("o.csv");
    let mut c = run(&["canal", "simulate", "--step", "0.1", "--duration", "600"]);
    c.arg("--scenario").arg(&sc).arg("--out").arg(&out);
    let e = expect_failure(&mut c, 2, &["two.toml", "`p1`", "manning_n = 4.94066e-324"]);
    assert!(e.len() < 400, "{e}");
}

#[test]
fn identify_reads_scada_date_formats() {
    // The demo data with its time column in day/month/year, as a SCADA export writes it.
    let lines = demo_lines();
    let mut out = vec!["date,gate_cm,level".to_string()];
    for l in &lines[1..] {
        let (t, rest) = l.split_once(',').unwrap();
        let s: i64 = t.parse::<f64>().unwrap() as i64;
        let (h, m) = (s / 3600, (s / 60) % 60);
        out.push(format!("18/12/2026 {:02}:{:02}:00,{rest}", 6 + h, m));
    }
    let d = tempfile::tempdir().unwrap();
    let f = write_lines(d.path(), "scada.csv", &out);
    let args = |fmt: &str| {
        let mut c = run(&[
            "identify",
            "--input",
            "gate_cm",
            "--output",
            "level",
            "--time",
            "date",
            "--structure",
            "arx",
            "--na",
            "2",
            "--nb",
            "2",
            "--nk",
            "6",
            "--json",
            "-",
        ]);
        c.arg("--data").arg(&f).arg("--time-format").arg(fmt);
        c
    };
    let (json, _) = expect_success(&mut args("%d/%m/%Y %H:%M:%S"));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["sample_time_s"].as_f64(), Some(60.0));
    // Read month first, 18 is no month: the line and the format are named.
    expect_failure(&mut args("%m/%d/%Y %H:%M:%S"), 2, &["line 2", "%m/%d/%Y"]);
}

#[test]
fn counts_and_durations_over_the_budget_are_refused_before_any_work() {
    // Issue 22: each of these panicked ("capacity overflow"), aborted on a failed allocation
    // or ran without bound. Now a message names the flag, the estimate and the limit.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let out = out.to_str().unwrap();
    let huge = "18446744073709551615";
    for (args, needles) in [
        (
            vec![
                "design",
                "mls",
                "--bits",
                "7",
                "--clock",
                "1",
                "--amplitude",
                "1",
                "--samples",
                huge,
                "--ts",
                "60",
                "--out",
                out,
            ],
            vec![
                "--samples: the signal is 1.845e19 samples",
                "lower --samples",
            ],
        ),
        (
            vec![
                "design",
                "prbs",
                "--amplitude",
                "1",
                "--base-interval",
                "600",
                "--max-hold",
                "3000",
                "--duration",
                "1e9",
                "--ts",
                "60",
                "--out",
                out,
            ],
            vec!["--duration, --ts", "1.667e7 samples", "raise --ts"],
        ),
        (
            vec![
                "design",
                "step",
                "--amplitude",
                "1",
                "--step-time",
                "0",
                "--duration",
                "1e12",
                "--ts",
                "60",
                "--out",
                out,
            ],
            vec!["--duration, --ts", "over the limit"],
        ),
        (
            vec![
                "robust",
                "--box",
                "K=1..2,T1=1..2,tau=1..2",
                "--grid",
                huge,
                "--controller",
                "1+1/s",
                "--t-end",
                "100",
                "--band",
                "0.05",
            ],
            vec!["--grid", "members", "lower --grid"],
        ),
        (
            vec![
                "tito",
                "freq",
                "--model",
                "paper001-table1",
                "--points",
                huge,
            ],
            vec!["--points", "frequencies", "lower --points"],
        ),
    ] {
        expect_failure(&mut run(&args), 2, &needles);
    }
    // Nothing was written, not even a temporary file.
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn non_finite_numbers_are_refused_not_written() {
    // Issue 22: each of these exited 0 with NaN or inf in the file it wrote.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let json = d.path().join("m.json");
    let (out, json) = (out.to_str().unwrap(), json.to_str().unwrap());
    let data = demo_csv().to_str().unwrap();
    let ident = |extra: &[&'static str]| demo_identify(data, &[&["--json", json], extra].concat());
    for (args, needles) in [
        (
            vec![
                "design",
                "prbs",
                "--amplitude",
                "1",
                "--base-interval",
                "600",
                "--max-hold",
                "3000",
                "--duration",
                "25200",
                "--ts",
                "60",
                "--offset",
                "nan",
                "--out",
                out,
            ],
            vec!["--offset NaN", "finite"],
        ),
        (
            vec![
                "design",
                "mls",
                "--bits",
                "7",
                "--clock",
                "1",
                "--amplitude",
                "1",
                "--samples",
                "100",
                "--ts",
                "1e308",
                "--out",
                out,
            ],
            vec!["--ts 1e308", "1e12 s"],
        ),
        (
            ident(&[
                "--structure",
                "armax",
                "--nc",
                "2",
                "--recursive",
                "rpem",
                "--forgetting",
                "1e-308",
            ]),
            vec!["--forgetting 1e-308", "diverged"],
        ),
        (
            ident(&[
                "--structure",
                "arx",
                "--recursive",
                "rls",
                "--random-walk",
                "1e308",
            ]),
            vec!["--random-walk 1e308", "diverged"],
        ),
    ] {
        let err = expect_failure(&mut run(&args), 2, &needles);
        assert!(!err.contains("NaNNaN"), "{err}");
    }
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn two_outputs_on_one_file_are_refused_before_any_work() {
    // Issue 22: each exited 0 and kept only one of its two outputs.
    let d = tempfile::tempdir().unwrap();
    let same = d.path().join("run.csv");
    let same = same.to_str().unwrap();
    // The same file written another way: through `.` in the path.
    let dotted = format!("{}/./run.csv", d.path().display());
    let data = demo_csv().to_str().unwrap();
    for args in [
        vec![
            "canal",
            "control",
            "--scenario",
            "asce2",
            "--test",
            "scheduled",
            "--tune",
            "idz",
            "--json",
            same,
            "--out",
            same,
        ],
        vec![
            "design",
            "prbs",
            "--amplitude",
            "1",
            "--base-interval",
            "600",
            "--max-hold",
            "3000",
            "--duration",
            "25200",
            "--ts",
            "60",
            "--out",
            same,
            "--json",
            dotted.as_str(),
        ],
        demo_identify(
            data,
            &[
                "--structure",
                "arx",
                "--recursive",
                "rls",
                "--forgetting",
                "0.99",
                "--json",
                same,
                "--out",
                same,
            ],
        ),
        vec![
            "canal",
            "simulate",
            "--scenario",
            "bocal",
            "--duration",
            "600",
            "--json",
            same,
            "--out",
            same,
        ],
    ] {
        expect_failure(
            &mut run(&args),
            2,
            &["the same file as", "one of the two outputs would be lost"],
        );
    }
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn absurd_physical_values_name_their_flag() {
    // Issue 22: a sensor noise of 1e308 m wrote levels of 5.8e45 m; an operating point of
    // 1e308 was reported only as "the estimate diverged".
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("c.csv");
    let out = out.to_str().unwrap();
    let data = demo_csv().to_str().unwrap();
    for (args, needles) in [
        (
            vec![
                "canal",
                "simulate",
                "--scenario",
                "bocal",
                "--duration",
                "600",
                "--noise-std",
                "1e308",
                "--out",
                out,
            ],
            vec!["--noise-std 1e308", "metres"],
        ),
        (
            vec![
                "canal",
                "simulate",
                "--scenario",
                "bocal",
                "--duration",
                "600",
                "--ts",
                "1e308",
                "--out",
                out,
            ],
            vec!["--ts 1e308"],
        ),
        (
            demo_identify(data, &["--structure", "arx", "--u0", "1e308"]),
            vec!["--u0 1e308", "far outside", "`gate_cm` (-100 to 100)"],
        ),
    ] {
        let err = expect_failure(&mut run(&args), 2, &needles);
        // No number of 300 digits in a message.
        assert!(!err.contains("00000000000000000000"), "{err}");
    }
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn a_horizon_too_long_for_the_loop_names_the_time_step_not_a_longer_horizon() {
    // Issue 22: `robust --t-end 1e9` simulated at t_end/2000 = 5e5 s a loop whose time
    // scale is 5 s, called it "not settled", advised a longer --t-end and failed the whole
    // command over an empty figure.
    let d = tempfile::tempdir().unwrap();
    let fig = d.path().join("r.svg");
    let args = [
        "robust",
        "--plants",
        "2/(1+5*s)*exp(-1*s)",
        "--controller",
        "0.5+0.1/s",
        "--band",
        "0.05",
        "--plot",
        fig.to_str().unwrap(),
        "--t-end",
    ];
    let (_, err) = expect_success(&mut run(&[&args[..], &["1e9"]].concat()));
    assert!(err.contains("time step (t_end/2000 = 500000 s)"), "{err}");
    assert!(err.contains("give a --t-end of at most 2000 s"), "{err}");
    assert!(!err.contains("give a longer --t-end"), "{err}");
    assert!(!fig.exists());
    // At the advised horizon the same loop settles and the figure is drawn.
    let (out, _) = expect_success(&mut run(&[&args[..], &["2000"]].concat()));
    assert!(out.contains("settling 12.7"), "{out}");
    assert!(fig.exists());
}

#[test]
fn the_budget_flag_raises_every_limit_and_is_offered() {
    // Just over the 10^7-sample limit of a written signal: the message offers the factor;
    // `--budget 2` admits the count (the command then fails on a later, cheap check:
    // nothing is written here because the output folder does not exist).
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("no-such-folder").join("x.csv");
    let out = out.to_str().unwrap();
    let mls = |extra: &[&str]| {
        let mut a = vec![
            "design",
            "mls",
            "--bits",
            "7",
            "--clock",
            "1",
            "--amplitude",
            "1",
            "--samples",
            "15000000",
            "--ts",
            "60",
            "--out",
            out,
        ];
        a.extend_from_slice(extra);
        common::canalid().args(&a).output().unwrap()
    };
    let r = mls(&[]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--samples") && err.contains("--budget 2"),
        "{err}"
    );
    let r = mls(&["--budget", "2"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!err.contains("over the limit"), "{err}");
    for bad in ["0.5", "2000", "nan"] {
        let r = mls(&["--budget", bad]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("--budget"), "{bad}: {err}");
    }
}

#[test]
fn data_of_1e300_is_a_unit_error_for_every_estimator() {
    // Issue 22: subspace identification on an output of 1e300 did not return (its sums of
    // squares overflow); ARX and PEM met the same overflow. The reader now refuses a cell
    // beyond 1e100 by file, line and column, before any estimator runs.
    let d = tempfile::tempdir().unwrap();
    let huge = d.path().join("huge.csv");
    let text = std::fs::read_to_string(demo_csv()).unwrap();
    let mut rows = text.lines();
    let mut out = format!("{}\n", rows.next().unwrap());
    for r in rows {
        let c: Vec<&str> = r.split(',').collect();
        let y: f64 = c[2].parse().unwrap();
        out.push_str(&format!("{},{},{:e}\n", c[0], c[1], y * 1e300));
    }
    std::fs::write(&huge, out).unwrap();
    let data = huge.to_str().unwrap();
    let ss = vec![
        "identify",
        "--data",
        data,
        "--input",
        "gate_cm",
        "--output",
        "level",
        "--time",
        "time_s",
        "--structure",
        "ss",
        "--nx",
        "2",
    ];
    for args in [
        ss,
        demo_identify(data, &["--structure", "arx"]),
        demo_identify(data, &["--structure", "oe", "--nf", "2"]),
    ] {
        expect_failure(
            &mut run(&args),
            2,
            &["huge.csv", "line 2", "`level`", "beyond +-1e100", "units"],
        );
    }
}
