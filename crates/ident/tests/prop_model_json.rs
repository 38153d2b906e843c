//! Property: a model file read back with `model_file::read_model_json`, and the continuous
//! reading and model set computed from it, give a value or a typed error for any mutation of
//! a file that `identify` wrote, never a panic, within a time bound.

use canalid_ident::continuous::continuous_report;
use canalid_ident::model_file::read_model_json;
use canalid_ident::synthetic::paper000_eq17;
use canalid_ident::uncertainty::uncertainty;
use canalid_ident::{identify, IdentifyOptions, Orders, Record, Structure};
use proptest::prelude::*;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// A d2c and a 40-sample model set take milliseconds; the bound catches unbounded work.
const BOUND: Duration = Duration::from_secs(10);

/// An ARMAX(2,2,2,6) identified on paper 000's eq. (17), as `identify --json` writes it.
fn written() -> &'static serde_json::Value {
    static V: OnceLock<serde_json::Value> = OnceLock::new();
    V.get_or_init(|| {
        let truth = paper000_eq17();
        let u: Vec<f64> = (0..420)
            .map(|t| if (t / 7) % 3 == 0 { 100.0 } else { -100.0 })
            .collect();
        let mut y = truth.simulate(&u);
        for (k, v) in y.iter_mut().enumerate() {
            *v += 0.01 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
        }
        let rec = Record {
            y: &y,
            u: &u,
            n_estimation: 300,
            sample_time_s: 60.0,
        };
        let orders = Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        };
        let r = identify(&rec, Structure::Armax, orders, &IdentifyOptions::default()).unwrap();
        serde_json::to_value(&r).unwrap()
    })
}

/// Paths to every number of the model-defining keys.
fn number_paths(v: &serde_json::Value) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for key in [
        "A",
        "B",
        "C",
        "D",
        "F",
        "covariance",
        "sample_time_s",
        "orders",
    ] {
        let mut stack = vec![(vec![key.to_string()], &v[key])];
        while let Some((path, x)) = stack.pop() {
            match x {
                serde_json::Value::Array(a) => {
                    for (i, e) in a.iter().enumerate() {
                        let mut p = path.clone();
                        p.push(i.to_string());
                        stack.push((p, e));
                    }
                }
                serde_json::Value::Object(o) => {
                    for (k, e) in o {
                        let mut p = path.clone();
                        p.push(k.clone());
                        stack.push((p, e));
                    }
                }
                _ => out.push(path),
            }
        }
    }
    out
}

fn set(v: &mut serde_json::Value, path: &[String], new: serde_json::Value) {
    let mut x = v;
    for p in path {
        x = match p.parse::<usize>() {
            Ok(i) if x.is_array() => &mut x[i],
            _ => &mut x[p.as_str()],
        };
    }
    *x = new;
}

fn replacement() -> impl Strategy<Value = serde_json::Value> {
    prop_oneof![
        prop::sample::select(vec![
            0.0, -1.0, 1.0, 2.0, 1e308, -1e308, 5e-324, 1e-300, 0.9999999, 1.0000001, 1e6,
        ])
        .prop_map(serde_json::Value::from),
        (-3.0f64..3.0).prop_map(serde_json::Value::from),
        prop::sample::select(vec![0u64, 1, 2, 7, 1000, 100_000]).prop_map(serde_json::Value::from),
        Just(serde_json::Value::Null),
        Just(serde_json::Value::from("x")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261218), ..ProptestConfig::default() })]

    #[test]
    fn any_mutated_model_file_is_a_model_or_an_error(
        picks in prop::collection::vec((any::<prop::sample::Index>(), replacement()), 1..4)
    ) {
        let mut v = written().clone();
        let paths = number_paths(&v);
        for (i, r) in picks {
            set(&mut v, &paths[i.index(paths.len())], r);
        }
        let text = v.to_string();
        let start = Instant::now();
        if let Ok(m) = read_model_json(&text, "prop.json") {
            let _ = continuous_report(&m.model, m.covariance.as_ref());
            if let Some(cov) = &m.covariance {
                if m.model.is_stable() {
                    let _ = uncertainty(&m.model, cov, 0.95, 40, 3600.0, &[(0, 1)], 1);
                }
            }
        }
        prop_assert!(start.elapsed() < BOUND, "took {:?}: {text}", start.elapsed());
    }
}

#[test]
fn the_unmutated_file_reads_back_and_runs_the_whole_path() {
    let m = read_model_json(&written().to_string(), "prop.json").unwrap();
    assert!(m.model.is_stable());
    continuous_report(&m.model, m.covariance.as_ref()).unwrap();
    let cov = m.covariance.unwrap();
    assert!(uncertainty(&m.model, &cov, 0.95, 40, 3600.0, &[(0, 1)], 1).is_some());
}
