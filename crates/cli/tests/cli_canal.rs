//! `canalid canal idz | steady | simulate`: results against published values, the CSV that
//! `identify` reads, and bad input (exit 2, the message names the flag, key or file and
//! says what to do).

mod common;

use common::*;

/// Corning pool 1 (ASCE test canal 2): 7 km, 7 m bed width, side slope 1.5, n = 0.02,
/// S_b = 1e-4, downstream depth 2.1 m.
const CORNING: [&str; 12] = [
    "--length",
    "7000",
    "--bottom-width",
    "7",
    "--side-slope",
    "1.5",
    "--manning",
    "0.02",
    "--bed-slope",
    "1e-4",
    "--downstream-depth",
    "2.1",
];

fn canal(sub: &str) -> assert_cmd::Command {
    let mut cmd = canalid();
    cmd.args(["canal", sub]);
    cmd
}

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("not JSON ({e}):\n{stdout}"))
}

#[test]
fn idz_matches_litrico_and_fromion_table_4() {
    let (out, _) = expect_success(
        canal("idz")
            .args(CORNING)
            .args(["--flow", "2.7", "--json", "-"]),
    );
    let v = json(&out);
    // Litrico and Fromion (2004), Table 4, pool 1 at 2.7 m3/s: tau_d = 1821.4 s,
    // p21 = 0.0246, p22 = 0.0225 s/m2 (published to these digits).
    assert!((v["delay_s"].as_f64().unwrap() - 1821.4).abs() < 0.5, "{v}");
    assert!((v["p21"].as_f64().unwrap() - 0.0246).abs() < 1e-4);
    assert!((v["p22"].as_f64().unwrap() - 0.0225).abs() < 1e-4);
    assert!(v["area_m2"].as_f64().unwrap() > 0.0);
    // Human output without --json.
    let (out, _) = expect_success(canal("idz").args(CORNING).args(["--flow", "2.7"]));
    assert!(
        out.contains("IDZ") && out.contains("delay 1821.4 s"),
        "{out}"
    );
}

#[test]
fn steady_profile_is_a_backwater_curve_from_the_downstream_depth() {
    let (out, _) = expect_success(
        canal("steady")
            .args(CORNING)
            .args(["--flow", "2.7", "--dx", "100", "--json", "-"]),
    );
    let v = json(&out);
    let x: Vec<f64> = v["x_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let h: Vec<f64> = v["depth_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(x.len(), 71);
    assert_eq!((x[0], x[70]), (0.0, 7000.0));
    assert_eq!(h[70], 2.1);
    // M1 curve (2.1 m above the normal depth 0.84 m): the depth falls upstream, and the
    // water surface rises downstream by less than the bed falls (7000 x 1e-4 = 0.7 m).
    assert!(h.windows(2).all(|w| w[0] < w[1]), "{h:?}");
    let surface_rise = (h[70] - 0.7) - h[0];
    assert!(surface_rise < 0.0 && surface_rise > -0.7, "{surface_rise}");
}

#[test]
fn simulate_writes_the_csv_identify_reads_and_the_documented_example_runs() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("bocal.csv");
    // The example of `canalid canal simulate --help`.
    let (out, _) = expect_success(
        canal("simulate")
            .args([
                "--scenario",
                "bocal",
                "--prbs",
                "0.10",
                "--base-interval",
                "600",
                "--max-hold",
                "3000",
                "--duration",
                "25200",
                "--ts",
                "60",
                "--noise-std",
                "0.002",
                "--quantisation",
                "0.001",
                "--json",
                "-",
                "--out",
            ])
            .arg(&csv),
    );
    let v = json(&out);
    assert_eq!(v["samples"], 420);
    assert_eq!(v["saturated_samples"], 0);
    assert_eq!(v["sensor_position_m"], 2000.0);
    assert!(v["relative_volume_imbalance"].as_f64().unwrap().abs() < 1e-9);
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("time_s,gate_opening_m,level_m,level_true_m"),
        "{header}"
    );
    assert_eq!(text.lines().count(), 421);
    let (out, _) = expect_success(canalid().args(["identify", "--data"]).arg(&csv).args([
        "--input",
        "gate_opening_m",
        "--output",
        "level_m",
        "--time",
        "time_s",
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "2",
        "--nk",
        "6",
        "--split",
        "300",
        "--json",
        "-",
    ]));
    let m = json(&out);
    let fit = m["fit_percent"]["validation"].as_f64().unwrap();
    assert!(fit > 60.0, "FIT {fit}");
}

#[test]
fn simulate_reports_gate_saturation() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("sat.csv");
    // The head gate is 1.5 m high and opens 0.46 m at 20 m3/s: +1.2 m is held at 1.5 m.
    let (out, _) = expect_success(
        canal("simulate")
            .args([
                "--scenario",
                "bocal",
                "--step",
                "1.2",
                "--step-time",
                "600",
                "--duration",
                "1200",
                "--out",
            ])
            .arg(&csv),
    );
    assert!(
        out.contains("saturated") && out.contains("10 of 20 samples"),
        "{out}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let last = text.lines().last().unwrap();
    assert_eq!(last.split(',').nth(1).unwrap().parse::<f64>().unwrap(), 1.5);
}

// ---------------------------------------------------------------- bad input

#[test]
fn idz_and_steady_bad_values_name_the_flag() {
    let mut bad_flow = CORNING.to_vec();
    bad_flow.extend(["--flow", "-1"]);
    expect_failure(canal("idz").args(&bad_flow), 2, &["--flow -1", "> 0"]);
    let mut bad_n: Vec<&str> = CORNING.to_vec();
    bad_n[7] = "0";
    bad_n.extend(["--flow", "2.7"]);
    expect_failure(canal("idz").args(&bad_n), 2, &["--manning 0", "> 0"]);
    let mut good = CORNING.to_vec();
    good.extend(["--flow", "2.7"]);
    expect_failure(
        canal("steady").args(&good).args(["--dx", "0"]),
        2,
        &["--dx 0", "> 0"],
    );
    // A missing flag: clap names it.
    expect_failure(canal("steady").args(&good), 2, &["--dx"]);
    // A pool that chokes: the message says what to change.
    let mut choke = CORNING.to_vec();
    choke[11] = "0.2";
    choke.extend(["--flow", "11"]);
    expect_failure(canal("idz").args(&choke), 2, &["not subcritical", "raise"]);
}

#[test]
fn simulate_bad_input_names_the_flag_key_or_file() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let sim = |extra: &[&str]| {
        let mut c = canal("simulate");
        c.args(extra).arg("--out").arg(&out);
        c
    };
    expect_failure(
        &mut sim(&["--scenario", "nosuch", "--duration", "600"]),
        2,
        &["--scenario nosuch", "bocal, lab, asce1, asce2"],
    );
    expect_failure(
        &mut sim(&["--scenario", "bocal"]),
        2,
        &["--duration", "--input-csv"],
    );
    expect_failure(
        &mut sim(&["--scenario", "bocal", "--duration", "600", "--flow", "0"]),
        2,
        &["--flow 0", "> 0"],
    );
    expect_failure(
        &mut sim(&[
            "--scenario",
            "bocal",
            "--duration",
            "600",
            "--sensor-position",
            "9000",
        ]),
        2,
        &["--sensor-position 9000", "0 to 8000 m"],
    );
    expect_failure(
        &mut sim(&[
            "--scenario",
            "bocal",
            "--duration",
            "600",
            "--offtake-change",
            "3600:zero:1",
        ]),
        2,
        &["--offtake-change 3600:zero:1", "TIME_S:INDEX:VALUE"],
    );
    // --out in a folder that does not exist.
    let mut c = canal("simulate");
    c.args(["--scenario", "bocal", "--duration", "600", "--out"])
        .arg(d.path().join("missing").join("x.csv"));
    expect_failure(&mut c, 2, &["--out", "does not exist"]);
    // A scenario file with a misspelt key: the file and the key are named.
    let toml = d.path().join("flume.toml");
    std::fs::write(
        &toml,
        "name = \"flume\"\n[upstream]\ntype = \"flow\"\n[[pool]]\nlength_m = 10.0\n\
         bottom_width_m = 0.3\nbed_slope = 1e-3\nmaning_n = 0.012\ntarget_depth_m = 0.2\n\
         [downstream]\ntype = \"level\"\n[steady]\ninflow_m3s = 0.01\n",
    )
    .unwrap();
    let toml_s = toml.display().to_string();
    expect_failure(
        &mut sim(&["--scenario", &toml_s, "--duration", "600"]),
        2,
        &[&toml_s, "maning_n"],
    );
    // A gate too low for the steady flow: the gate, its height and the fix are named.
    let gate = d.path().join("gate.toml");
    std::fs::write(
        &gate,
        "name = \"low gate\"\n[upstream]\ntype = \"reservoir\"\nlevel_m = 3.5\n\
         gate = { width_m = 30.0, sill_elevation_m = 0.0, height_m = 0.2 }\n[[pool]]\n\
         length_m = 8000.0\nbottom_width_m = 15.0\nside_slope = 2.0\nbed_slope = 5e-5\n\
         manning_n = 0.025\ntarget_depth_m = 3.5\n[downstream]\ntype = \"level\"\n\
         [steady]\ninflow_m3s = 20.0\n",
    )
    .unwrap();
    let gate_s = gate.display().to_string();
    expect_failure(
        &mut sim(&["--scenario", &gate_s, "--duration", "600"]),
        2,
        &["head gate", "gate height of 0.2 m", "height_m"],
    );
}

#[test]
fn idz_outside_its_domain_warns_on_stderr_even_with_json_on_stdout() {
    // Corning pool 1 drawn down to 1.5 m at 11 m3/s (normal depth 1.86 m): an M2 profile,
    // outside the backwater (M1) profiles the IDZ approximation is derived for.
    let mut args = CORNING.to_vec();
    args[11] = "1.5";
    let (out, err) = expect_success(
        canal("idz")
            .args(&args)
            .args(["--flow", "11", "--json", "-"]),
    );
    assert!(err.contains("warning: drawdown profile"), "{err}");
    let v = json(&out);
    assert!(v["warnings"][0].as_str().unwrap().contains("drawdown"));
    // Inside the domain (2.1 m, backwater): no warning.
    let (_, err) = expect_success(canal("idz").args(CORNING).args(["--flow", "11"]));
    assert!(!err.contains("warning"), "{err}");
}
