use super::*;
use std::path::PathBuf;

/// A CSV file with `content` in a fresh folder (kept alive by the guard).
fn file(content: &str) -> (tempfile::TempDir, PathBuf) {
    file_bytes(content.as_bytes())
}

fn file_bytes(content: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pool.csv");
    std::fs::write(&path, content).unwrap();
    (dir, path)
}

fn read(content: &str, opts: &CsvOptions) -> Result<Dataset, DataError> {
    let (_dir, path) = file(content);
    read_csv(&path, opts)
}

/// Reads `content` expecting an error; returns it with its message, after
/// checking that the message names the file.
fn read_err(content: &str, opts: &CsvOptions) -> (DataError, String) {
    let (_dir, path) = file(content);
    let e = read_csv(&path, opts).expect_err("expected an error");
    let msg = e.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "message does not name the file: {msg}"
    );
    (e, msg)
}

fn time_s() -> CsvOptions {
    CsvOptions::with_time_column("time_s")
}

fn assert_close(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} vs {b} (tol {tol})");
}

// ---------------------------------------------------------------- happy paths

#[test]
fn seconds_time_column() {
    let d = read("time_s,u,y\n10,1,5\n10.5,2,6\n11,3,7\n", &time_s()).unwrap();
    assert_eq!(d.sample_time_s, 0.5);
    assert_eq!(d.start_time_s, 10.0);
    assert_eq!(d.names, vec!["u", "y"]);
    assert_eq!(d.columns, vec![vec![1.0, 2.0, 3.0], vec![5.0, 6.0, 7.0]]);
    assert_eq!(d.lines, vec![2, 3, 4]);
    assert_eq!(d.time_s(), vec![10.0, 10.5, 11.0]);
    assert!(d.source.ends_with("pool.csv"));
}

#[test]
fn default_options_use_time_s_column() {
    let d = read("time_s,u\n0,1\n1,2\n", &CsvOptions::default()).unwrap();
    assert_eq!(d.sample_time_s, 1.0);
    assert_eq!(CsvOptions::default().rel_tolerance, 1e-6);
}

#[test]
fn iso_time_column_with_z() {
    let csv = "timestamp,gate_m,level_m\n\
               2021-03-04T10:15:00Z,0.1,1.5\n\
               2021-03-04T10:16:00Z,0.2,1.4\n\
               2021-03-04T10:17:00Z,0.3,1.3\n";
    let d = read(csv, &CsvOptions::with_time_column("timestamp")).unwrap();
    assert_eq!(d.sample_time_s, 60.0);
    // `date -u -d 2021-03-04T10:15:00 +%s`
    assert_eq!(d.start_time_s, 1_614_852_900.0);
    assert_eq!(d.channel("level_m").unwrap(), &[1.5, 1.4, 1.3]);
}

#[test]
fn iso_with_offset_fraction_and_space() {
    // Same instants as 10:15:00.0Z, 10:15:00.5Z, 10:15:01.0Z written in
    // three ways; a zone change mid-file must not break the sampling.
    let csv = "t,y\n\
               2021-03-04 11:15:00.0+01:00,1\n\
               2021-03-04T10:15:00.5Z,2\n\
               2021-03-04T09:15:01.0-01:00,3\n";
    let d = read(csv, &CsvOptions::with_time_column("t")).unwrap();
    assert_eq!(d.sample_time_s, 0.5);
    assert_eq!(d.start_time_s, 1_614_852_900.0);
}

#[test]
fn iso_millisecond_steps_survive_epoch_magnitude() {
    let mut csv = String::from("t,y\n");
    for k in 0..50 {
        csv.push_str(&format!("2021-03-04T10:15:00.{:03}Z,{k}\n", k * 2));
    }
    let d = read(&csv, &CsvOptions::with_time_column("t")).unwrap();
    assert_close(d.sample_time_s, 0.002, 1e-12);
}

#[test]
fn sample_time_option_without_time_column() {
    let d = read("u,y\n1,2\n3,4\n5,6\n", &CsvOptions::with_sample_time(60.0)).unwrap();
    assert_eq!(d.sample_time_s, 60.0);
    assert_eq!(d.start_time_s, 0.0);
    assert_eq!(d.names, vec!["u", "y"]);
    assert_eq!(d.time_s(), vec![0.0, 60.0, 120.0]);
    assert_eq!(d.lines, vec![2, 3, 4]);
}

#[test]
fn sample_time_option_loads_a_time_column_as_a_channel() {
    // With --ts the file's own time column is just data.
    let d = read("time_s,y\n0,2\n7,4\n", &CsvOptions::with_sample_time(1.0)).unwrap();
    assert_eq!(d.names, vec!["time_s", "y"]);
}

#[test]
fn semicolon_delimited_with_decimal_comma() {
    let d = read("time_s;u;y\n0;1,5;2\n0,5;2,5;3\n1;3,5;4\n", &time_s()).unwrap();
    assert_eq!(d.sample_time_s, 0.5);
    assert_eq!(d.channel("u").unwrap(), &[1.5, 2.5, 3.5]);
}

#[test]
fn semicolon_delimited_with_decimal_point() {
    let d = read("time_s;u\n0.0;1.25\n0.1;2.5\n", &time_s()).unwrap();
    assert_eq!(d.channel("u").unwrap(), &[1.25, 2.5]);
}

#[test]
fn tab_delimited() {
    let d = read("time_s\tu\n0\t1\n2\t3\n", &time_s()).unwrap();
    assert_eq!(d.sample_time_s, 2.0);
    assert_eq!(d.channel("u").unwrap(), &[1.0, 3.0]);
}

#[test]
fn comments_blank_lines_and_line_numbers() {
    let csv = "# logger 7, pool 2\n\
               # units: s, m\n\
               \n\
               time_s , u , y \n\
               0,1,2\n\
               # gate maintenance note\n\
               1,3,4\n\
               \n\
               2,5,6\n\
               \n\
               \n   \n";
    let d = read(csv, &time_s()).unwrap();
    assert_eq!(d.names, vec!["u", "y"]);
    assert_eq!(d.columns, vec![vec![1.0, 3.0, 5.0], vec![2.0, 4.0, 6.0]]);
    assert_eq!(d.lines, vec![5, 7, 9]);
}

#[test]
fn line_numbers_after_comments_in_errors() {
    let csv = "# a\n# b\ntime_s,u\n0,1\n# c\n1,oops\n";
    let (e, msg) = read_err(csv, &time_s());
    assert!(matches!(e, DataError::NonNumeric { line: 6, .. }), "{e:?}");
    assert!(msg.contains("line 6"), "{msg}");
}

#[test]
fn crlf_line_endings() {
    let d = read("time_s,u\r\n0,1\r\n1,2\r\n", &time_s()).unwrap();
    assert_eq!(d.channel("u").unwrap(), &[1.0, 2.0]);
    assert_eq!(d.lines, vec![2, 3]);
}

#[test]
fn utf8_bom_is_ignored() {
    let (_d, path) = file_bytes(b"\xEF\xBB\xBFtime_s,u\n0,1\n1,2\n");
    let d = read_csv(&path, &time_s()).unwrap();
    assert_eq!(d.names, vec!["u"]);
}

#[test]
fn quoted_names_and_values() {
    let d = read(
        "\"time_s\",\"level, upstream\"\n0,\"1.5\"\n1,1.6\n",
        &time_s(),
    )
    .unwrap();
    assert_eq!(d.names, vec!["level, upstream"]);
    assert_eq!(d.columns[0], vec![1.5, 1.6]);
}

#[test]
fn required_columns_in_given_order_and_others_unparsed() {
    let csv = "time_s,notes,y,u\n0,started,1,10\n1,gate stuck?,2,20\n";
    let opts = time_s().require(["u", "y"]);
    let d = read(csv, &opts).unwrap();
    assert_eq!(d.names, vec!["u", "y"]);
    assert_eq!(d.columns, vec![vec![10.0, 20.0], vec![1.0, 2.0]]);
    // Without `required` the notes column is loaded, and it is not numeric.
    let (e, _) = read_err(csv, &time_s());
    assert!(
        matches!(e, DataError::NonNumeric { ref column, line: 2, .. } if column == "notes"),
        "{e:?}"
    );
}

#[test]
fn required_duplicates_are_merged() {
    let d = read("time_s,u\n0,1\n1,2\n", &time_s().require(["u", "u"])).unwrap();
    assert_eq!(d.names, vec!["u"]);
}

#[test]
fn coarsely_printed_times_pass_and_give_precise_step() {
    // 0.1 s data printed to one decimal.
    let mut csv = String::from("time_s,u\n");
    for k in 0..1000 {
        csv.push_str(&format!("{:.1},{k}\n", k as f64 * 0.1));
    }
    let d = read(&csv, &time_s()).unwrap();
    assert_close(d.sample_time_s, 0.1, 1e-12);
    // 1/3 s data printed to three decimals: steps of 0.333 and 0.334.
    let mut csv = String::from("time_s,u\n");
    for k in 0..300 {
        csv.push_str(&format!("{:.3},{k}\n", k as f64 / 3.0));
    }
    let d = read(&csv, &time_s()).unwrap();
    assert_close(d.sample_time_s, 1.0 / 3.0, 1e-5);
}

#[test]
fn epoch_seconds_printed_to_milliseconds() {
    let mut csv = String::from("time_s,u\n");
    for k in 0..100 {
        csv.push_str(&format!("{:.3},{k}\n", 1_614_852_900.0 + k as f64 * 0.1));
    }
    let d = read(&csv, &time_s()).unwrap();
    assert_close(d.sample_time_s, 0.1, 1e-9);
    assert_eq!(d.start_time_s, 1_614_852_900.0);
}

#[test]
fn resample_fills_a_gap_linearly() {
    // Sample at t = 3 s is missing; y(3) = (y(2) + y(4)) / 2 = (4 + 16) / 2.
    let csv = "time_s,u,y\n0,0,0\n1,1,1\n2,2,4\n4,4,16\n5,5,25\n";
    let (e, _) = read_err(csv, &time_s());
    assert!(matches!(e, DataError::NonUniform { line: 5, .. }), "{e:?}");
    let d = read(csv, &time_s().with_resample(true)).unwrap();
    assert_eq!(d.sample_time_s, 1.0);
    assert_eq!(d.channel("y").unwrap(), &[0.0, 1.0, 4.0, 10.0, 16.0, 25.0]);
    assert_eq!(d.channel("u").unwrap(), &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    // The invented sample carries the line of the sample before the gap.
    assert_eq!(d.lines, vec![2, 3, 4, 4, 5, 6]);
}

#[test]
fn resample_irregular_times_against_hand_values() {
    // Steps 1, 1, 1.5, 1, 1 -> median 1; grid 0..=5 within span 5.5.
    let csv = "time_s,y\n10,0\n11,2\n12,4\n13.5,1\n14.5,3\n15.5,7\n";
    let d = read(csv, &time_s().with_resample(true)).unwrap();
    assert_eq!(d.sample_time_s, 1.0);
    assert_eq!(d.start_time_s, 10.0);
    // t=13: between (12, 4) and (13.5, 1): 4 + (1 - 4) * (1 / 1.5) = 2.
    // t=14: between (13.5, 1) and (14.5, 3): 1 + 2 * 0.5 = 2.
    // t=15: between (14.5, 3) and (15.5, 7): 3 + 4 * 0.5 = 5.
    let want = [0.0, 2.0, 4.0, 2.0, 2.0, 5.0];
    let got = d.channel("y").unwrap();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert_close(*g, w, 1e-12);
    }
}

#[test]
fn resample_of_uniform_data_changes_nothing() {
    let csv = "time_s,y\n0,1\n2,5\n4,3\n";
    let a = read(csv, &time_s()).unwrap();
    let b = read(csv, &time_s().with_resample(true)).unwrap();
    assert_eq!(a.columns, b.columns);
    assert_eq!(a.lines, b.lines);
    assert_eq!(a.sample_time_s, b.sample_time_s);
}

// ---------------------------------------------------------------- writing

fn awkward() -> Dataset {
    Dataset::new(
        0.1,
        vec!["gate_m".into(), "level, m".into()],
        vec![
            vec![0.1 + 0.2, 1e-300, -0.0, 123_456_789.123_456_78, 5e-324],
            vec![std::f64::consts::PI, -1.0 / 3.0, 2.5e10, -7.0, 0.0],
        ],
    )
    .unwrap()
}

#[test]
fn write_then_read_is_identical() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let d = awkward().with_start_time_s(1_000.0);
    write_csv(&path, &d, None).unwrap();
    let back = read_csv(&path, &CsvOptions::default()).unwrap();
    assert_eq!(back.names, d.names);
    for (a, b) in back.columns.iter().zip(&d.columns) {
        let a: Vec<u64> = a.iter().map(|v| v.to_bits()).collect();
        let b: Vec<u64> = b.iter().map(|v| v.to_bits()).collect();
        assert_eq!(a, b);
    }
    assert_close(back.sample_time_s, 0.1, 1e-12);
    assert_eq!(back.start_time_s, 1_000.0);
    assert_eq!(back.lines, vec![2, 3, 4, 5, 6]);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.starts_with("time_s,gate_m,\"level, m\"\n1000,0.30000000000000004,"),
        "{text}"
    );
}

#[test]
fn write_custom_time_column_and_replace_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    std::fs::write(&path, "old content").unwrap();
    let d = Dataset::new(2.0, vec!["y".into()], vec![vec![1.0, 2.0]]).unwrap();
    write_csv(&path, &d, Some("t")).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "t,y\n0,1\n2,2\n");
    // Only the target remains: the temporary file was renamed, not left over.
    let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(entries.len(), 1);
}

#[test]
fn write_into_missing_folder_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-such-folder").join("out.csv");
    let e = write_csv(&path, &awkward(), None).unwrap_err();
    assert!(matches!(e, DataError::Write { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("folder exists"), "{msg}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn write_refuses_time_name_clash_and_bad_names() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let d = Dataset::new(1.0, vec!["time_s".into()], vec![vec![1.0]]).unwrap();
    let e = write_csv(&path, &d, None).unwrap_err();
    assert!(matches!(e, DataError::TimeColumnClash { .. }), "{e:?}");
    assert!(e.to_string().contains("choose another time column name"));
    assert!(write_csv(&path, &awkward(), Some("")).is_err());
    assert!(!path.exists());
}

#[test]
fn write_refuses_inconsistent_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let mut d = awkward();
    d.columns[1].pop();
    assert!(matches!(
        write_csv(&path, &d, None),
        Err(DataError::LengthMismatch { .. })
    ));
    let mut d = awkward();
    d.sample_time_s = 0.0;
    assert!(matches!(
        write_csv(&path, &d, None),
        Err(DataError::InvalidSampleTime { .. })
    ));
}

#[test]
fn parse_csv_from_memory() {
    let d = parse_csv(b"time_s,u\n0,1\n1,2\n", "<stdin>", &time_s()).unwrap();
    assert_eq!(d.source, "<stdin>");
    let e = parse_csv(b"time_s,u\n0,x\n", "<stdin>", &time_s()).unwrap_err();
    assert!(e.to_string().contains("`<stdin>` line 2"), "{e}");
}

// ---------------------------------------------------------------- errors

#[test]
fn error_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.csv");
    let e = read_csv(&path, &time_s()).unwrap_err();
    assert!(matches!(e, DataError::Read { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("check that the path is right"), "{msg}");
    assert!(std::error::Error::source(&e).is_some());
}

#[test]
fn error_empty_file() {
    for content in ["", "\n\n", "   \n", "# only a comment\n\n# another\n"] {
        let (e, msg) = read_err(content, &time_s());
        assert!(
            matches!(e, DataError::EmptyFile { .. }),
            "{content:?}: {e:?}"
        );
        assert!(msg.contains("is empty"), "{msg}");
        assert!(msg.contains("must name the columns"), "{msg}");
    }
}

#[test]
fn error_header_only() {
    let (e, msg) = read_err("# c\ntime_s,u,y\n\n", &time_s());
    assert!(
        matches!(e, DataError::NoDataRows { header_line: 2, .. }),
        "{e:?}"
    );
    assert!(msg.contains("line 2"), "{msg}");
    assert!(msg.contains("add at least one row"), "{msg}");
}

#[test]
fn error_header_missing() {
    let (e, msg) = read_err("0,1,2\n1,2,3\n", &time_s());
    assert!(matches!(e, DataError::NoHeader { line: 1, .. }), "{e:?}");
    assert!(msg.contains("line 1"), "{msg}");
    assert!(msg.contains("add a header row"), "{msg}");
    let (e, _) = read_err("2021-03-04T10:15:00Z,1\n", &time_s());
    assert!(matches!(e, DataError::NoHeader { .. }), "{e:?}");
}

#[test]
fn error_duplicate_column() {
    let (e, msg) = read_err("time_s,u,y,u\n0,1,2,3\n", &time_s());
    match &e {
        DataError::DuplicateColumn {
            line,
            name,
            first,
            second,
            ..
        } => {
            assert_eq!((*line, name.as_str(), *first, *second), (1, "u", 2, 4));
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("line 1"), "{msg}");
    assert!(msg.contains("`u` appears twice"), "{msg}");
    assert!(msg.contains("rename one"), "{msg}");
}

#[test]
fn error_empty_column_name() {
    let (e, msg) = read_err("time_s,u,\n0,1,\n", &time_s());
    assert!(
        matches!(
            e,
            DataError::EmptyColumnName {
                line: 1,
                column: 3,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(msg.contains("column 3"), "{msg}");
    assert!(msg.contains("trailing delimiter"), "{msg}");
}

#[test]
fn error_missing_required_column() {
    let (e, msg) = read_err("time_s,u,level\n0,1,2\n", &time_s().require(["u", "Level"]));
    match &e {
        DataError::MissingColumn {
            name, available, ..
        } => {
            assert_eq!(name, "Level");
            assert_eq!(available, &vec!["time_s", "u", "level"]);
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("`time_s`, `u`, `level`"), "{msg}");
    assert!(msg.contains("did you mean `level`"), "{msg}");
}

#[test]
fn error_missing_time_column() {
    let (e, msg) = read_err("t,u\n0,1\n", &time_s());
    assert!(
        matches!(e, DataError::MissingColumn { ref name, .. } if name == "time_s"),
        "{e:?}"
    );
    assert!(msg.contains("available columns: `t`, `u`"), "{msg}");
}

#[test]
fn error_no_channels() {
    let (e, msg) = read_err("time_s\n0\n1\n", &time_s());
    assert!(matches!(e, DataError::NoChannels { .. }), "{e:?}");
    assert!(msg.contains("add the measured channels"), "{msg}");
}

#[test]
fn error_non_numeric_cell() {
    let (e, msg) = read_err("time_s,u,y\n0,1,2\n1,2,n/a\n", &time_s());
    match &e {
        DataError::NonNumeric {
            line, column, text, ..
        } => assert_eq!((*line, column.as_str(), text.as_str()), (3, "y", "n/a")),
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("column `y`"), "{msg}");
    assert!(msg.contains("`n/a`"), "{msg}");
    assert!(msg.contains("fix the value or remove the row"), "{msg}");
}

#[test]
fn error_empty_cell() {
    let (e, msg) = read_err("time_s,u,y\n0,1,2\n1,,3\n", &time_s());
    assert!(matches!(e, DataError::NonNumeric { line: 3, .. }), "{e:?}");
    assert!(msg.contains("an empty cell"), "{msg}");
}

#[test]
fn decimal_comma_is_not_accepted_with_comma_delimiter() {
    // A quoted "1,5" is one field, but with the comma as delimiter a decimal
    // comma is not guessed: the file's numbers use a decimal point.
    let (e, _) = read_err("time_s,u\n0,\"1,5\"\n", &time_s());
    assert!(matches!(e, DataError::NonNumeric { .. }), "{e:?}");
}

#[test]
fn error_nan_and_infinity() {
    for (cell, text) in [
        ("NaN", "NaN"),
        ("inf", "inf"),
        ("-Infinity", "-Infinity"),
        ("1e400", "1e400"),
    ] {
        let csv = format!("time_s,u,y\n0,1,2\n1,2,{cell}\n");
        let (e, msg) = read_err(&csv, &time_s());
        match &e {
            DataError::NonFinite {
                line,
                column,
                text: t,
                ..
            } => assert_eq!((*line, column.as_str(), t.as_str()), (3, "y", text)),
            other => panic!("{other:?}"),
        }
        assert!(msg.contains("line 3"), "{msg}");
        assert!(msg.contains("NaN/inf are not allowed"), "{msg}");
        assert!(msg.contains("remove or interpolate the row"), "{msg}");
    }
    let (e, _) = read_err("time_s,u\n0,1\nnan,2\n", &time_s());
    assert!(
        matches!(e, DataError::NonFinite { ref column, line: 3, .. } if column == "time_s"),
        "{e:?}"
    );
}

#[test]
fn error_time_not_increasing() {
    let (e, msg) = read_err("time_s,u\n0,1\n1,2\n1,3\n", &time_s());
    match &e {
        DataError::TimeNotIncreasing {
            line,
            previous_line,
            previous_s,
            time_s,
            ..
        } => assert_eq!(
            (*line, *previous_line, *previous_s, *time_s),
            (4, 3, 1.0, 1.0)
        ),
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("line 4"), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("sort the rows"), "{msg}");
    let (e, msg) = read_err(
        "t,u\n2021-03-04T10:16:00Z,1\n2021-03-04T10:15:00Z,2\n",
        &CsvOptions::with_time_column("t"),
    );
    assert!(
        matches!(e, DataError::TimeNotIncreasing { line: 3, .. }),
        "{e:?}"
    );
    assert!(
        msg.contains("`2021-03-04T10:15:00Z` is not after `2021-03-04T10:16:00Z`"),
        "{msg}"
    );
}

#[test]
fn error_non_uniform_jitter() {
    let (e, msg) = read_err("time_s,u\n0,1\n1,2\n2,3\n3.2,4\n4.2,5\n5.2,6\n", &time_s());
    match &e {
        DataError::NonUniform {
            line,
            expected_step_s,
            found_step_s,
            ..
        } => {
            assert_eq!(*line, 5);
            assert_eq!(*expected_step_s, 1.0);
            assert_close(*found_step_s, 1.2, 1e-12);
        }
        other => panic!("{other:?}"),
    }
    assert!(msg.contains("line 5"), "{msg}");
    assert!(msg.contains("expected 1 s"), "{msg}");
    assert!(
        msg.contains("resample the record (interpolate it onto a uniform grid)"),
        "{msg}"
    );
    assert!(!msg.contains("gap"), "{msg}");
}

#[test]
fn error_non_uniform_gap() {
    let (e, msg) = read_err("time_s,u\n0,1\n60,2\n120,3\n300,4\n360,5\n", &time_s());
    assert!(matches!(e, DataError::NonUniform { line: 5, .. }), "{e:?}");
    assert!(
        msg.contains("180 s after the previous one, expected 60 s"),
        "{msg}"
    );
    assert!(msg.contains("a gap of about 2 missing sample(s)"), "{msg}");
    // The library names no command-line flag: the CLI adds it where the command has one.
    assert!(
        msg.contains("resample the record") && !msg.contains("--"),
        "{msg}"
    );
}

#[test]
fn one_missing_sample_is_caught_even_with_coarse_printing() {
    // Printed to whole seconds at a 1 s step: the tolerance is capped at a
    // quarter step, so a 2 s step is still an error.
    let (e, _) = read_err("time_s,u\n0,1\n1,2\n2,3\n4,4\n5,5\n", &time_s());
    assert!(matches!(e, DataError::NonUniform { line: 5, .. }), "{e:?}");
}

#[test]
fn tolerance_option_is_honoured_and_validated() {
    let csv = "time_s,u\n0,1\n1.0,2\n2.0,3\n3.05,4\n4.0,5\n";
    assert!(read(csv, &time_s()).is_err());
    let loose = CsvOptions {
        rel_tolerance: 0.1,
        ..time_s()
    };
    assert!(read(csv, &loose).is_ok());
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        let opts = CsvOptions {
            rel_tolerance: bad,
            ..time_s()
        };
        assert!(matches!(
            read(csv, &opts),
            Err(DataError::InvalidTolerance { .. })
        ));
    }
}

#[test]
fn error_ragged_row() {
    let (e, msg) = read_err("time_s,u,y\n0,1,2\n1,2\n", &time_s());
    assert!(
        matches!(
            e,
            DataError::RaggedRow {
                line: 3,
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("expected 3 fields"), "{msg}");
    assert!(msg.contains("found 2"), "{msg}");
    assert!(msg.contains("one value per column"), "{msg}");
    let (e, _) = read_err("time_s,u,y\n0,1,2,9\n", &time_s());
    assert!(
        matches!(
            e,
            DataError::RaggedRow {
                line: 2,
                found: 4,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn error_bad_sample_time() {
    for ts in [0.0, -60.0, f64::NAN, f64::INFINITY] {
        let (_d, path) = file("u\n1\n");
        let e = read_csv(&path, &CsvOptions::with_sample_time(ts)).unwrap_err();
        assert!(matches!(e, DataError::InvalidSampleTime { .. }), "{e:?}");
        assert!(e.to_string().contains("give a positive sample time"), "{e}");
    }
}

#[test]
fn error_too_few_rows_for_time_column() {
    let (e, msg) = read_err("time_s,u\n0,1\n", &time_s());
    assert!(matches!(e, DataError::TooFewRows { rows: 1, .. }), "{e:?}");
    assert!(
        msg.contains("give the sample time") && !msg.contains("--"),
        "{msg}"
    );
}

#[test]
fn error_invalid_time_text() {
    let (e, msg) = read_err("time_s,u\nnoon,1\n", &time_s());
    assert!(matches!(e, DataError::InvalidTime { line: 2, .. }), "{e:?}");
    assert!(msg.contains("line 2"), "{msg}");
    assert!(
        msg.contains("neither a number of seconds nor an ISO 8601 timestamp"),
        "{msg}"
    );
    assert!(msg.contains("2021-03-04T10:15:00Z"), "{msg}");

    let (e, msg) = read_err("time_s,u\n2021-02-30T10:00:00,1\n", &time_s());
    assert!(matches!(e, DataError::InvalidTime { .. }), "{e:?}");
    assert!(msg.contains("day 30 does not exist"), "{msg}");

    let (e, msg) = read_err("time_s,u\n0,1\n2021-03-04T10:00:00,2\n", &time_s());
    assert!(matches!(e, DataError::InvalidTime { line: 3, .. }), "{e:?}");
    assert!(msg.contains("rows above hold seconds"), "{msg}");

    let (e, msg) = read_err("time_s,u\n2021-03-04T10:00:00,1\n60,2\n", &time_s());
    assert!(matches!(e, DataError::InvalidTime { line: 3, .. }), "{e:?}");
    assert!(msg.contains("rows above hold ISO timestamps"), "{msg}");

    let (e, msg) = read_err("time_s,u\n0,1\nlater,2\n", &time_s());
    assert!(matches!(e, DataError::InvalidTime { line: 3, .. }), "{e:?}");
    assert!(
        msg.contains("not a number of seconds like the rows above"),
        "{msg}"
    );
}

#[test]
fn error_not_utf8() {
    let (_d, path) = file_bytes(b"time_s,u\n0,1\n1,\xff\xfe\n");
    let e = read_csv(&path, &time_s()).unwrap_err();
    assert!(matches!(e, DataError::NotUtf8 { line: 3, .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(&path.display().to_string()), "{msg}");
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("save the file as UTF-8"), "{msg}");
}

#[test]
fn error_unclosed_quote() {
    let (e, msg) = read_err("time_s,u\n0,1\n1,\"2\n2,3\n", &time_s());
    assert!(
        matches!(e, DataError::UnclosedQuote { line: 3, .. }),
        "{e:?}"
    );
    assert!(msg.contains("line 3"), "{msg}");
    assert!(msg.contains("add the closing"), "{msg}");
}

#[test]
fn awkward_names_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("names.csv");
    let names = ["level \"up\"", " padded ", "a;b", "x,y"];
    let d = Dataset::new(
        1.0,
        names.iter().map(|s| s.to_string()).collect(),
        vec![vec![1.0, 2.0]; 4],
    )
    .unwrap();
    write_csv(&path, &d, Some("#time")).unwrap();
    let back = read_csv(&path, &CsvOptions::with_time_column("#time")).unwrap();
    assert_eq!(back.names, d.names);
    assert_eq!(back.columns, d.columns);
}

#[test]
fn error_resample_too_large() {
    let csv = "time_s,u\n0,1\n0.000001,2\n0.000002,3\n0.000003,4\n1000000000,5\n";
    let (e, msg) = read_err(csv, &time_s());
    assert!(matches!(e, DataError::NonUniform { .. }), "{e:?}");
    assert!(msg.contains("gap"), "{msg}");
    let e = read(csv, &time_s().with_resample(true)).unwrap_err();
    assert!(matches!(e, DataError::TooManySamples { .. }), "{e:?}");
}

#[test]
fn printed_ulp_values() {
    assert_eq!(printed_ulp("12.30"), 1e-2);
    assert_eq!(printed_ulp("7"), 1.0);
    assert_eq!(printed_ulp("-7.5"), 1e-1);
    assert_eq!(printed_ulp("1.5e-3"), 1e-4);
    assert_eq!(printed_ulp("2E2"), 100.0);
    assert_eq!(printed_ulp("0,25"), 1e-2);
}

#[test]
fn median_values() {
    assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
    assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    assert!(median(&[]).is_nan());
}

#[test]
fn delimiter_detection() {
    assert_eq!(detect_delimiter(b"# a;b\nt,u\n"), b',');
    assert_eq!(detect_delimiter(b"t;u\n0,5;1\n"), b';');
    assert_eq!(detect_delimiter(b"t\tu\n"), b'\t');
    assert_eq!(detect_delimiter(b"u\n1\n"), b',');
    assert_eq!(detect_delimiter(b""), b',');
    // Only a `#` in the first column starts a comment, for both readers.
    assert_eq!(detect_delimiter(b"\n  \n# x,y\nt;u\n"), b';');
}

#[test]
fn times_near_f64_limits_do_not_slip_through() {
    let csv = "time_s,u\n-1e308,1\n1e308,2\n1.5e308,3\n";
    let e = read(csv, &time_s()).unwrap_err();
    assert!(
        matches!(
            e,
            DataError::NonUniform { .. } | DataError::InvalidSampleTime { .. }
        ),
        "{e:?}"
    );
}

#[test]
fn scada_date_formats_with_time_format() {
    // A SCADA export, day first, one minute apart, across a month end.
    let text = "time,gate,level\n31/01/2024 23:58:00,1,2\n31/01/2024 23:59:00,1,2\n01/02/2024 00:00:00,2,3\n01/02/2024 00:01:00,2,3\n";
    let opts =
        CsvOptions::with_time_column("time").with_time_format(Some("%d/%m/%Y %H:%M:%S".into()));
    let ds = parse_csv(text.as_bytes(), "scada.csv", &opts).unwrap();
    assert_eq!(ds.sample_time_s, 60.0);
    assert_eq!(ds.len(), 4);
    // The same day read month first would be 31 January vs a 13th month: a clear error at the
    // first row that does not match, naming line, column, format.
    let us =
        CsvOptions::with_time_column("time").with_time_format(Some("%m/%d/%Y %H:%M:%S".into()));
    let e = parse_csv(text.as_bytes(), "scada.csv", &us)
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 2") && e.contains("%m/%d/%Y"), "{e}");
    // Fractions of a second and zones: 10:00:00.5+01:00 is 09:00:00.5 UTC, 0.5 s after
    // 09:00:00Z.
    let text = "t,u,y\n2024-03-01 09:00:00.000 +0000,0,0\n2024-03-01 10:00:00.500 +0100,1,1\n2024-03-01 09:00:01.000 +0000,0,0\n";
    let z =
        CsvOptions::with_time_column("t").with_time_format(Some("%Y-%m-%d %H:%M:%S%.f %z".into()));
    let ds = parse_csv(text.as_bytes(), "z.csv", &z).unwrap();
    assert!(
        (ds.sample_time_s - 0.5).abs() < 1e-12,
        "{}",
        ds.sample_time_s
    );
    // A format that is not one.
    for bad in ["%Q", "no fields"] {
        let o = CsvOptions::with_time_column("t").with_time_format(Some(bad.into()));
        let e = parse_csv(text.as_bytes(), "z.csv", &o).unwrap_err();
        assert!(
            matches!(e, DataError::InvalidTimeFormat { .. }),
            "{bad}: {e}"
        );
    }
}
