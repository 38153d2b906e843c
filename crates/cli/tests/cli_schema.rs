//! Every subcommand's JSON says its schema (`schema_version`), so that scripts can tell a
//! change of keys from a change of numbers; and the schema itself (keys and value types,
//! not numbers) is a snapshot (insta, `tests/snapshots/`), as is the study page's skeleton,
//! so that a schema change is deliberate: `cargo insta review` (or `INSTA_UPDATE=always`)
//! after a change that is meant.

mod common;

use common::*;

use serde_json::Value;

/// The keys and value types of `v`, numbers and texts left out: an array shows the skeleton
/// of its first element (and `[]` when empty).
fn skeleton(v: &Value) -> Value {
    match v {
        Value::Null => Value::from("null"),
        Value::Bool(_) => Value::from("bool"),
        Value::Number(_) => Value::from("number"),
        Value::String(_) => Value::from("string"),
        Value::Array(a) => Value::Array(a.first().map(skeleton).into_iter().collect()),
        Value::Object(m) => {
            Value::Object(m.iter().map(|(k, v)| (k.clone(), skeleton(v))).collect())
        }
    }
}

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
        let name = args[..2]
            .iter()
            .filter(|a| !a.starts_with('-'))
            .copied()
            .collect::<Vec<_>>()
            .join("-");
        insta::assert_snapshot!(
            format!("json-{name}"),
            serde_json::to_string_pretty(&skeleton(&v)).unwrap()
        );
    }
}

/// The study page's outline (section and sub-headings, figures and tables per section) and
/// the schema of its report.json, on the demo.
#[test]
fn the_study_report_skeleton_is_deliberate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    expect_success(canalid().arg("demo").arg("--out").arg(&out));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let mut outline = String::new();
    for section in html.split("<section").skip(1) {
        let title = section
            .split("<h2")
            .nth(1)
            .and_then(|h| h.split('>').nth(1))
            .and_then(|t| t.split('<').next())
            .unwrap_or("?");
        outline.push_str(&format!(
            "{title}: {} figure(s), {} table(s), {} note(s)\n",
            section.matches("<figure>").count(),
            section.matches("<table>").count(),
            section.matches("class=\"note").count(),
        ));
        for h3 in section.split("<h3>").skip(1) {
            // The heading's kind, not its numbers (an experiment's chosen model is a
            // decision tested elsewhere).
            let t = h3.split('<').next().unwrap_or("");
            let kind = t.split_once(": ").map_or(t, |(name, _)| name);
            outline.push_str(&format!("  - {kind}\n"));
        }
    }
    insta::assert_snapshot!("html-study-outline", outline);
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    insta::assert_snapshot!(
        "json-run-report",
        serde_json::to_string_pretty(&skeleton(&report)).unwrap()
    );
}
