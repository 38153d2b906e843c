//! Every subcommand's JSON says its schema (`schema_version`), so that scripts can tell a
//! change of keys from a change of numbers.

mod common;

use common::*;

fn json_of(args: &[&str]) -> serde_json::Value {
    let (out, _) = expect_success(canalid().args(args));
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {out}"))
}

#[test]
fn every_subcommand_json_has_a_schema_version() {
    let plant = "2.056/(1+4*s^0.91)*exp(-1.05*s)";
    let pi = "(1.051*s+0.3175)/s";
    let canal = [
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
        "--json",
        "-",
    ];
    let mut cases: Vec<Vec<&str>> = vec![
        vec![
            "simulate", "--model", plant, "--step", "--t-end", "10", "--json", "-",
        ],
        vec![
            "step",
            "--plant",
            plant,
            "--controller",
            pi,
            "--t-end",
            "40",
            "--band",
            "0.05",
            "--json",
            "-",
        ],
        vec!["loop", "--plant", plant, "--controller", pi, "--json", "-"],
        vec![
            "tune",
            "pi",
            "--plant",
            "2.056/(1+5.041*s)*exp(-1.05*s)",
            "--phase-margin",
            "60",
            "--band",
            "0.05",
            "--wc",
            "0.2..1.2",
            "--wc-step",
            "0.05",
            "--json",
            "-",
        ],
        vec![
            "tito",
            "step",
            "--model",
            "paper001-table1",
            "--input",
            "u2",
            "--output",
            "y2",
            "--close-pump-loop",
            "--t-end",
            "20",
            "--band",
            "0.05",
            "--json",
            "-",
        ],
    ];
    let mut idz = vec!["canal", "idz"];
    idz.extend(canal);
    cases.push(idz);
    let demo = demo_csv().to_str().unwrap().to_string();
    let armax = vec![
        "identify",
        "--data",
        demo.as_str(),
        "--input",
        "gate_cm",
        "--output",
        "level",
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
    ];
    cases.push(armax);
    for args in &cases {
        let v = json_of(args);
        assert!(
            v["schema_version"].as_u64().is_some_and(|n| n >= 1),
            "{args:?}: no schema_version"
        );
    }
}
