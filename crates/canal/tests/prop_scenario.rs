//! Property: a scenario file read with `scenario::from_toml`, and the steady state it starts
//! from, give a value or a typed error for any text, never a panic, within a time bound. The
//! texts are a valid two-pool scenario with one value replaced (zero, negative, tiny, huge,
//! NaN, a string, a table) or one line dropped, so that they reach the checks behind the
//! TOML syntax.

use canalid_canal::scenario::from_toml;
use canalid_canal::solver::steady_state;
use proptest::prelude::*;
use std::time::{Duration, Instant};

/// A steady state of a short pool takes milliseconds; the bound catches unbounded work.
const BOUND: Duration = Duration::from_secs(10);

const VALID: &str = r#"name = "two pools"
[solver]
dx_m = 50.0
theta = 0.6
[upstream]
type = "reservoir"
level_m = 2.5
gate = { width_m = 5.0, sill_elevation_m = 0.0, cd = 0.61, cc = 0.611, height_m = 2.0 }
[[pool]]
name = "p1"
length_m = 1000.0
bottom_width_m = 5.0
side_slope = 1.5
bed_slope = 1e-4
manning_n = 0.02
upstream_bed_elevation_m = 0.0
target_depth_m = 1.8
offtakes = [ { name = "o1", position_m = 500.0, flow_m3s = 0.2 } ]
gate = { width_m = 5.0, sill_elevation_m = -0.1, cd = 0.61, cc = 0.611 }
[[pool]]
name = "p2"
length_m = 800.0
bottom_width_m = 4.0
side_slope = 1.5
bed_slope = 1e-4
manning_n = 0.02
upstream_bed_elevation_m = -0.2
target_depth_m = 1.6
[downstream]
type = "weir"
weir = { width_m = 4.0, mu = 0.4 }
[steady]
inflow_m3s = 3.0
"#;

fn replacement() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0", "-1", "-0.0", "5e-324", "1e-300", "1e308", "-1e308", "nan", "inf", "-inf",
            "\"x\"", "{}", "[]", "true", "1e5", "0.999999", "1", "2", "100000",
        ])
        .prop_map(str::to_string),
        (-1e3f64..1e3).prop_map(|v| format!("{v:e}")),
    ]
}

fn mutated() -> impl Strategy<Value = String> {
    let lines: Vec<&'static str> = VALID.lines().collect();
    let n = lines.len();
    (0..n, replacement(), any::<bool>()).prop_map(move |(k, r, drop)| {
        let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        if drop {
            out.remove(k);
        } else if let Some((key, _)) = out[k].split_once(" = ") {
            if !out[k].contains('{') {
                out[k] = format!("{key} = {r}");
            } else {
                // Inside an inline table, replace the first number.
                let line = out[k].clone();
                if let Some(i) = line.find(|c: char| c.is_ascii_digit()) {
                    let j = line[i..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                        .map_or(line.len(), |j| i + j);
                    out[k] = format!("{}{}{}", &line[..i], r, &line[j..]);
                }
            }
        }
        out.join("\n")
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261218), ..ProptestConfig::default() })]

    #[test]
    fn any_mutated_scenario_is_a_canal_or_an_error(text in mutated()) {
        let start = Instant::now();
        if let Ok(s) = from_toml(&text, "prop.toml") {
            let _ = steady_state(&s.canal, s.options.dx_m, &s.steady);
        }
        prop_assert!(start.elapsed() < BOUND, "took {:?}:\n{text}", start.elapsed());
    }
}

#[test]
fn the_unmutated_scenario_is_valid() {
    // The property above is only worth something if its base case runs the whole path.
    let s = from_toml(VALID, "prop.toml").unwrap();
    steady_state(&s.canal, s.options.dx_m, &s.steady).unwrap();
}
