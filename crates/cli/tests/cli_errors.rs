//! Bad usage and bad input: every case exits 2 (1 for a failed analysis), names the file and
//! line/column or the flag at fault, says what to do, prints nothing on stdout, and never
//! panics.

mod common;

use common::*;
use std::path::{Path, PathBuf};

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

/// "`<path>`" as the data-crate messages quote it.
fn quoted(path: &Path) -> String {
    format!("`{}`", path.display())
}

/// The demo data with its time column removed (`gate_cm,level`).
fn demo_without_time(dir: &Path) -> PathBuf {
    let lines: Vec<String> = demo_lines()
        .iter()
        .map(|l| l.split_once(',').expect("a comma").1.to_owned())
        .collect();
    assert_eq!(lines[0], "gate_cm,level");
    write_lines(dir, "notime.csv", &lines)
}

// ---------------------------------------------------------------- the data file

#[test]
fn empty_file() {
    let d = tmp();
    let f = d.path().join("empty.csv");
    std::fs::write(&f, "").unwrap();
    expect_failure(
        &mut armax(&f),
        2,
        &[&quoted(&f), "is empty", "no header row", "name the columns"],
    );
}

#[test]
fn blank_and_comment_only_file_is_empty() {
    let d = tmp();
    let f = d.path().join("comments.csv");
    std::fs::write(&f, "# logger export\n\n   \n").unwrap();
    expect_failure(&mut armax(&f), 2, &[&quoted(&f), "is empty", "header row"]);
}

#[test]
fn header_only() {
    let d = tmp();
    let f = write_lines(d.path(), "header.csv", &["time_s,gate_cm,level".into()]);
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "header (line 1)",
            "no data rows",
            "add at least one row",
        ],
    );
}

#[test]
fn missing_data_file() {
    let d = tmp();
    let f = d.path().join("nosuch.csv");
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &format!("cannot read {}", quoted(&f)),
            "check that the path is right",
        ],
    );
}

#[test]
fn missing_column() {
    let f = demo_csv();
    let mut cmd = identify_channels(f, "gate_cm", "nosuch");
    cmd.args(["--structure", "arx", "--na", "2", "--nb", "2", "--nk", "6"]);
    expect_failure(
        &mut cmd,
        2,
        &[
            "column `nosuch` not found",
            &quoted(f),
            "available columns",
            "`time_s`, `gate_cm`, `level`",
        ],
    );
}

#[test]
fn missing_column_suggests_the_case() {
    let f = demo_csv();
    let mut cmd = identify_channels(f, "gate_cm", "Level");
    cmd.args(["--structure", "arx", "--na", "2", "--nb", "2", "--nk", "6"]);
    expect_failure(
        &mut cmd,
        2,
        &["column `Level` not found", "did you mean `level`"],
    );
}

#[test]
fn missing_time_column() {
    let d = tmp();
    let f = demo_without_time(d.path());
    expect_failure(
        &mut armax(&f),
        2,
        &["`time_s`", "not found", &quoted(&f), "`gate_cm`, `level`"],
    );
}

#[test]
fn non_numeric_cell() {
    let d = tmp();
    // Line 123 holds the sample at 121 * 60 s.
    let f = write_lines(d.path(), "text.csv", &demo_with_line(123, "7260,100,abc"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 123",
            "column `level`",
            "`abc` is not a number",
            "fix the value or remove the row",
        ],
    );
}

#[test]
fn empty_cell() {
    let d = tmp();
    let f = write_lines(d.path(), "hole.csv", &demo_with_line(31, "1740,,0.1"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 31",
            "column `gate_cm`",
            "an empty cell",
            "fix the value",
        ],
    );
}

#[test]
fn nan_cell() {
    let d = tmp();
    let f = write_lines(d.path(), "nan.csv", &demo_with_line(200, "11940,100,NaN"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 200",
            "column `level`",
            "`NaN` is not a finite number",
            "remove or interpolate",
        ],
    );
}

#[test]
fn infinite_cell() {
    let d = tmp();
    for (i, cell) in ["inf", "-inf", "Infinity"].iter().enumerate() {
        let f = write_lines(
            d.path(),
            &format!("inf{i}.csv"),
            &demo_with_line(42, &format!("2460,{cell},0.1")),
        );
        expect_failure(
            &mut armax(&f),
            2,
            &[
                &quoted(&f),
                "line 42",
                "column `gate_cm`",
                &format!("`{cell}` is not a finite number"),
                "remove or interpolate",
            ],
        );
    }
}

#[test]
fn time_not_increasing() {
    let d = tmp();
    // Line 5 should be 180 s; 60 s goes back in time.
    let f = write_lines(d.path(), "back.csv", &demo_with_line(5, "60,100,0.0"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 5",
            "`60` is not after `120` on line 4",
            "strictly increase",
            "sort the rows",
        ],
    );
}

#[test]
fn duplicated_time() {
    let d = tmp();
    let f = write_lines(d.path(), "dup.csv", &demo_with_line(5, "120,100,0.0"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 5",
            "is not after",
            "remove duplicated samples",
        ],
    );
}

#[test]
fn gap_in_time_fails_and_resample_fixes_it() {
    let d = tmp();
    let mut lines = demo_lines();
    lines.remove(49); // file line 50 (2880 s) is lost: line 50 now holds 2940 s.
    let f = write_lines(d.path(), "gap.csv", &lines);
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 50",
            "not uniform",
            "120 s after the previous one, expected 60 s",
            "a gap of about 1 missing sample",
            "--resample",
        ],
    );
    let (stdout, _) = expect_success(armax(&f).args(["--resample", "--json", "-"]));
    let v: serde_json::Value = serde_json::from_str(&stdout).expect("JSON");
    assert_eq!(v["sample_time_s"], 60.0);
    let n = v["n_estimation"].as_u64().unwrap() + v["n_validation"].as_u64().unwrap();
    assert_eq!(n, 420, "the resampled record fills the gap");
}

#[test]
fn jitter_fails_and_resample_fixes_it() {
    let d = tmp();
    // Line 6 should be 240 s.
    let f = write_lines(d.path(), "jitter.csv", &demo_with_line(6, "250,100,0.0"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 6",
            "sampling is not uniform",
            "70 s after",
            "fix the time column, or resample the record",
            "(pass --resample)",
        ],
    );
    expect_success(armax(&f).arg("--resample"));
}

#[test]
fn ragged_row() {
    let d = tmp();
    let f = write_lines(d.path(), "short-row.csv", &demo_with_line(77, "4500,100"));
    expect_failure(
        &mut armax(&f),
        2,
        &[
            &quoted(&f),
            "line 77",
            "expected 3 fields",
            "found 2",
            "one value per column",
        ],
    );
    let f = write_lines(
        d.path(),
        "long-row.csv",
        &demo_with_line(300, "17880,100,0.1,7"),
    );
    expect_failure(
        &mut armax(&f),
        2,
        &[&quoted(&f), "line 300", "expected 3 fields", "found 4"],
    );
}

#[test]
fn bad_iso_timestamp() {
    let d = tmp();
    let mut lines = vec!["stamp,gate_cm,level".to_owned()];
    for (k, l) in demo_lines().iter().skip(1).enumerate() {
        let (_, rest) = l.split_once(',').unwrap();
        let (h, m) = (10 + k / 60, k % 60);
        let sep = if k == 9 { 'X' } else { 'T' };
        lines.push(format!("2021-03-04{sep}{h:02}:{m:02}:00Z,{rest}"));
    }
    let f = write_lines(d.path(), "iso-bad.csv", &lines);
    let mut cmd = canalid();
    cmd.arg("identify").arg("--data").arg(&f).args([
        "--input",
        "gate_cm",
        "--output",
        "level",
        "--time",
        "stamp",
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6",
    ]);
    expect_failure(
        &mut cmd,
        2,
        &[
            &quoted(&f),
            "line 11",
            "time column `stamp`",
            "`2021-03-04X10:09:00Z`",
            "ISO 8601",
        ],
    );
}

// ---------------------------------------------------------------- the data versus the model

#[test]
fn fewer_samples_than_the_model_needs() {
    // 15 rows with a varying input: the default split leaves 11 estimation samples for the
    // 6 parameters of ARMAX(2,2,2,6) and its delay.
    let d = tmp();
    let mut lines = vec!["time_s,u,y".to_owned()];
    let (mut y1, mut y2, mut u1) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..15u32 {
        let u = if (k * 7919) % 13 > 6 { 1.0 } else { -1.0 };
        let y = 1.2 * y1 - 0.4 * y2 + 0.5 * u1 + 0.01 * (1.7 * f64::from(k)).sin();
        lines.push(format!("{},{u},{y}", 60 * k));
        (y2, y1, u1) = (y1, y, u);
    }
    let f = write_lines(d.path(), "short.csv", &lines);
    let mut cmd = canalid();
    cmd.arg("identify").arg("--data").arg(&f).args([
        "--input",
        "u",
        "--output",
        "y",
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
    ]);
    expect_failure(
        &mut cmd,
        2,
        &[
            "too few samples",
            "armax na=2 nb=2 nc=2 nk=6",
            "6 parameters",
            "11 are available",
            "--split",
            "lower orders",
        ],
    );
}

#[test]
fn input_without_excitation() {
    let d = tmp();
    let lines: Vec<String> = demo_lines()
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return l.clone();
            }
            let v: Vec<&str> = l.split(',').collect();
            format!("{},50,{}", v[0], v[2])
        })
        .collect();
    let f = write_lines(d.path(), "constant.csv", &lines);
    expect_failure(
        &mut armax(&f),
        2,
        &[
            "input `gate_cm` never changes",
            "constant at 50",
            &format!("file {}", f.display()),
            "estimation part",
            "an experiment in which this input varies",
        ],
    );
}

// ---------------------------------------------------------------- orders and structures

fn with_orders(structure: &str, orders: &[(&str, &str)], search: bool) -> assert_cmd::Command {
    let mut cmd = identify(demo_csv());
    cmd.args(["--structure", structure]);
    for (flag, v) in orders {
        cmd.arg(format!("--{flag}")).arg(v);
    }
    if search {
        cmd.arg("--search");
    }
    cmd
}

const ARMAX: [(&str, &str); 4] = [("na", "2"), ("nb", "2"), ("nc", "2"), ("nk", "6")];

/// ARMAX(2,2,2,6) with one order replaced.
fn armax_with(flag: &str, value: &str, search: bool) -> assert_cmd::Command {
    let orders: Vec<(&str, &str)> = ARMAX
        .iter()
        .map(|&(f, v)| if f == flag { (f, value) } else { (f, v) })
        .collect();
    with_orders("armax", &orders, search)
}

#[test]
fn absurd_order() {
    expect_failure(
        &mut armax_with("na", "500", false),
        2,
        &[
            "--na 500",
            "above the supported maximum order 50",
            "from 0 to 50",
        ],
    );
}

#[test]
fn absurd_order_in_a_search() {
    // Not silently cut down to 0..50, and not enumerated for ever.
    for range in ["0..5000", "1..99999999999999"] {
        expect_failure(
            &mut armax_with("nk", range, true),
            2,
            &[
                &format!("--nk {range}"),
                "supported maximum order",
                "from 0 to 50",
            ],
        );
    }
}

#[test]
fn negative_order() {
    expect_failure(
        &mut armax_with("na", "-1", false),
        2,
        &["--na -1", "whole numbers >= 0", "e.g. --na 2"],
    );
}

#[test]
fn non_numeric_order() {
    expect_failure(
        &mut armax_with("nb", "two", false),
        2,
        &["--nb two", "whole numbers >= 0"],
    );
}

#[test]
fn range_without_search() {
    expect_failure(
        &mut armax_with("na", "1..3", false),
        2,
        &["--na 1..3", "range of orders needs --search", "one number"],
    );
}

#[test]
fn empty_range() {
    expect_failure(
        &mut armax_with("na", "3..1", true),
        2,
        &["--na 3..1", "range is empty", "LO > HI"],
    );
}

#[test]
fn unknown_structure() {
    expect_failure(
        &mut with_orders("armx", &ARMAX, false),
        2,
        &["--structure", "'armx'", "choose arx, oe, armax or bj"],
    );
}

#[test]
fn list_of_structures_without_search() {
    expect_failure(
        &mut with_orders("arx,armax", &ARMAX, false),
        2,
        &["--structure", "list of structures needs --search"],
    );
}

#[test]
fn armax_without_nc() {
    expect_failure(
        &mut with_orders("armax", &[("na", "2"), ("nb", "2"), ("nk", "6")], false),
        2,
        &["--nc is required for armax"],
    );
}

#[test]
fn arx_without_nk() {
    expect_failure(
        &mut with_orders("arx", &[("na", "2"), ("nb", "2")], false),
        2,
        &["--nk is required for arx"],
    );
}

#[test]
fn zero_nb() {
    expect_failure(
        &mut with_orders("arx", &[("na", "2"), ("nb", "0"), ("nk", "6")], false),
        2,
        &["invalid orders for arx", "nb must be at least 1"],
    );
}

// ---------------------------------------------------------------- other flags

fn armax_ts(data: &Path, ts: &str) -> assert_cmd::Command {
    let mut cmd = canalid();
    cmd.arg("identify")
        .arg("--data")
        .arg(data)
        .args(["--input", "gate_cm", "--output", "level", "--ts", ts])
        .args(
            ARMAX
                .iter()
                .flat_map(|(f, v)| [format!("--{f}"), v.to_string()]),
        )
        .args(["--structure", "armax"]);
    cmd
}

#[test]
fn zero_sample_time() {
    let d = tmp();
    let f = demo_without_time(d.path());
    expect_failure(
        &mut armax_ts(&f, "0"),
        2,
        &["--ts 0", "positive number of seconds"],
    );
}

#[test]
fn negative_sample_time() {
    let d = tmp();
    let f = demo_without_time(d.path());
    expect_failure(
        &mut armax_ts(&f, "-5"),
        2,
        &["--ts -5", "positive number of seconds"],
    );
}

#[test]
fn non_finite_sample_time() {
    let d = tmp();
    let f = demo_without_time(d.path());
    expect_failure(
        &mut armax_ts(&f, "inf"),
        2,
        &["--ts inf", "positive number of seconds"],
    );
}

#[test]
fn time_and_ts_together() {
    expect_failure(
        armax(demo_csv()).args(["--ts", "60"]),
        2,
        &["--time", "--ts", "cannot be used with"],
    );
}

#[test]
fn neither_time_nor_ts() {
    let mut cmd = canalid();
    cmd.arg("identify")
        .arg("--data")
        .arg(demo_csv())
        .args(["--input", "gate_cm", "--output", "level"])
        .args(["--structure", "arx", "--na", "2", "--nb", "2", "--nk", "6"]);
    expect_failure(&mut cmd, 2, &["--time"]);
}

#[test]
fn split_above_one() {
    expect_failure(
        armax(demo_csv()).args(["--split", "1.5"]),
        2,
        &[
            "split `1.5`",
            "not strictly between 0 and 1",
            "such as `0.7`",
        ],
    );
}

#[test]
fn split_zero() {
    expect_failure(
        armax(demo_csv()).args(["--split", "0"]),
        2,
        &["split `0`", "at least 1", "such as `300`"],
    );
}

#[test]
fn split_beyond_the_record() {
    expect_failure(
        armax(demo_csv()).args(["--split", "10000"]),
        2,
        &[
            "split",
            "10000 estimation and 0 validation samples out of 420",
            "choose a smaller split",
        ],
    );
}

#[test]
fn split_not_a_number() {
    expect_failure(
        armax(demo_csv()).args(["--split", "half"]),
        2,
        &["split `half`", "not a number", "such as `0.7`"],
    );
}

#[test]
fn non_finite_operating_point() {
    expect_failure(
        armax(demo_csv()).args(["--u0", "nan"]),
        2,
        &["--u0 NaN", "finite number", "`gate_cm`"],
    );
    expect_failure(
        armax(demo_csv()).args(["--y0", "-inf"]),
        2,
        &["--y0 -inf", "finite number", "`level`"],
    );
}

#[test]
fn unknown_detrend() {
    expect_failure(
        armax(demo_csv()).args(["--detrend", "quadratic"]),
        2,
        &["--detrend", "quadratic", "mean"],
    );
}

// ---------------------------------------------------------------- output paths

#[test]
fn json_into_missing_folder_fails_before_the_analysis() {
    let d = tmp();
    let target = d.path().join("nodir").join("result.json");
    let target_s = target.to_string_lossy().into_owned();
    let needles = [
        "--json",
        target_s.as_str(),
        "does not exist",
        "create it or choose another path",
    ];
    let t0 = std::time::Instant::now();
    // A search that would take seconds: it must not start.
    let mut cmd = identify(demo_csv());
    cmd.args([
        "--search",
        "--structure",
        "arx,oe,armax",
        "--na",
        "1..3",
        "--nb",
        "1..3",
        "--nc",
        "1..2",
        "--nk",
        "3..12",
        "--json",
        &target_s,
    ]);
    expect_failure(&mut cmd, 2, &needles);
    assert!(
        t0.elapsed() < std::time::Duration::from_secs(20),
        "the refusal took {:?}",
        t0.elapsed()
    );
    // Checked even before the data are read: a missing data file is not reported first.
    let stderr = expect_failure(
        armax(&d.path().join("nosuch.csv")).args(["--json", &target_s]),
        2,
        &needles,
    );
    assert!(!stderr.contains("cannot read"), "{stderr}");
    assert!(!target.exists());
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn json_into_a_folder() {
    let d = tmp();
    let dir = d.path().to_string_lossy().into_owned();
    expect_failure(
        armax(demo_csv()).args(["--json", &dir]),
        2,
        &["--json", "is a folder", "give a file name"],
    );
}

#[test]
fn plot_with_unsupported_extension() {
    let d = tmp();
    let target = d.path().join("out.jpg");
    let stderr = expect_failure(
        armax(&d.path().join("nosuch.csv"))
            .arg("--plot")
            .arg(&target),
        2,
        &["--plot", "out.jpg", "use .svg or .png"],
    );
    assert!(!stderr.contains("cannot read"), "checked first: {stderr}");
    expect_failure(
        armax(demo_csv()).arg("--plot").arg(d.path().join("out")),
        2,
        &["--plot", "use .svg or .png"],
    );
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn plot_into_missing_folder() {
    let d = tmp();
    let target = d.path().join("nodir").join("out.svg");
    let stderr = expect_failure(
        armax(&d.path().join("nosuch.csv"))
            .arg("--plot")
            .arg(&target),
        2,
        &[
            "--plot",
            &target.to_string_lossy(),
            "does not exist",
            "create it or choose another path",
        ],
    );
    assert!(!stderr.contains("cannot read"), "checked first: {stderr}");
}

#[test]
fn demo_into_a_file() {
    let d = tmp();
    let f = d.path().join("taken");
    std::fs::write(&f, "x").unwrap();
    expect_failure(
        canalid().args(["demo", "--out"]).arg(&f),
        2,
        &["--out", "cannot create the folder"],
    );
}

#[test]
fn no_subcommand_and_unknown_flag() {
    let out = canalid().output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains("identify") && stderr.contains("demo"),
        "{stderr}"
    );
    expect_failure(armax(demo_csv()).arg("--frobnicate"), 2, &["--frobnicate"]);
}

/// A `time_s,u,y` file of `n` rows at 60 s with the input and output given per row index.
fn uy_file(
    dir: &std::path::Path,
    name: &str,
    n: usize,
    u: fn(usize) -> usize,
    y: fn(usize) -> usize,
) -> PathBuf {
    let mut lines = vec!["time_s,u,y".to_string()];
    lines.extend((0..n).map(|k| format!("{},{},{}", k * 60, u(k), y(k))));
    write_lines(dir, name, &lines)
}

/// Runs `cmd` and returns its exit code and stderr.
fn code_and_stderr(cmd: &mut assert_cmd::Command) -> (Option<i32>, String) {
    let out = cmd.output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn same_column_for_input_and_output() {
    let dir = tempfile::tempdir().unwrap();
    let f = uy_file(dir.path(), "d.csv", 100, |k| (k / 7) % 2, |k| k % 3);
    let (code, err) = code_and_stderr(identify_channels(&f, "y", "y").args([
        "--structure",
        "arx",
        "--na",
        "1",
        "--nb",
        "1",
        "--nk",
        "1",
    ]));
    assert_eq!(code, Some(2));
    assert!(err.contains("--input and --output are both `y`"), "{err}");
}

#[test]
fn search_with_every_candidate_too_large_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let f = uy_file(
        dir.path(),
        "short.csv",
        15,
        |k| (k / 3) % 2,
        |k| (k * 7) % 5,
    );
    let (code, err) = code_and_stderr(identify_channels(&f, "u", "y").args([
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "2",
        "--nk",
        "5..6",
        "--search",
    ]));
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("too few samples") && err.contains("short.csv"),
        "{err}"
    );
}

#[test]
fn search_grid_too_large_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let f = uy_file(dir.path(), "d.csv", 200, |k| (k / 7) % 2, |k| (k * 7) % 5);
    let (code, err) = code_and_stderr(identify_channels(&f, "u", "y").args([
        "--structure",
        "bj",
        "--nb",
        "1..50",
        "--nc",
        "0..50",
        "--nd",
        "0..50",
        "--nf",
        "1..50",
        "--nk",
        "0..50",
        "--search",
    ]));
    assert_eq!(code, Some(2));
    assert!(err.contains("narrow the order ranges"), "{err}");
}
