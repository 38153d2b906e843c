//! Property: the CSV reader returns a data set or a typed error for any bytes, never panics,
//! and finishes within a time bound, with a time column or a sample time, with and without
//! resampling. The files are made of plausible rows with mutated cells (text, NaN, huge and
//! tiny numbers, ISO times, quotes, missing and extra fields) so that most of them get past
//! the header.

use canalid_data::{parse_csv, CsvOptions};
use proptest::prelude::*;
use std::time::{Duration, Instant};

/// Each case takes microseconds; the bound catches a regression to unbounded work.
const BOUND: Duration = Duration::from_secs(5);

fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (-1e6f64..1e6).prop_map(|v| format!("{v}")),
        1 => prop::sample::select(vec![
            "", "NaN", "nan", "inf", "-inf", "1e308", "-1e308", "5e-324", "abc", "\"", "\"q\"",
            "\"a,b\"", "2024-01-01T00:00:00Z", "2024-01-01 00:01:00", "1,5", " 3 ", "0x10",
            "1e400", "-0", "\u{feff}1", "\t",
        ]).prop_map(str::to_string),
    ]
}

fn csv_text() -> impl Strategy<Value = (String, bool, bool)> {
    let header = prop::sample::select(vec![
        "time_s,gate,level",
        "time_s,gate,level,extra",
        "gate,level",
        "time_s,gate,gate",
        "time_s,,level",
        "",
    ]);
    let rows = prop::collection::vec(prop::collection::vec(cell(), 0..5), 0..40);
    (header, rows, any::<bool>(), any::<bool>(), 0u32..3).prop_map(
        |(h, rows, use_time, resample, mode)| {
            let mut text = String::from(h);
            text.push('\n');
            for (k, r) in rows.iter().enumerate() {
                // Mostly increasing time stamps, so that the later checks are reached.
                let mut cells = r.clone();
                if mode > 0 && !cells.is_empty() {
                    cells[0] = format!("{}", 60 * k);
                }
                text.push_str(&cells.join(","));
                text.push(if mode == 2 { '\r' } else { '\n' });
                if mode == 2 {
                    text.push('\n');
                }
            }
            (text, use_time, resample)
        },
    )
}

fn exercise(bytes: &[u8], use_time: bool, resample: bool) {
    let start = Instant::now();
    let opts = if use_time {
        CsvOptions::with_time_column("time_s")
    } else {
        CsvOptions::with_sample_time(60.0)
    }
    .require(["gate", "level"])
    .with_resample(resample);
    if let Ok(ds) = parse_csv(bytes, "prop.csv", &opts) {
        // A data set that was accepted is a valid one.
        let g = ds.channel("gate").expect("a required channel");
        assert!(g.iter().all(|v| v.is_finite()));
        assert!(ds.sample_time_s > 0.0 && ds.sample_time_s.is_finite());
    }
    assert!(start.elapsed() < BOUND, "took {:?}", start.elapsed());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261218), ..ProptestConfig::default() })]

    #[test]
    fn any_csv_text_is_data_or_an_error((text, use_time, resample) in csv_text()) {
        exercise(text.as_bytes(), use_time, resample);
    }

    #[test]
    fn any_bytes_are_data_or_an_error(bytes in prop::collection::vec(any::<u8>(), 0..400), use_time: bool) {
        exercise(&bytes, use_time, false);
    }
}
