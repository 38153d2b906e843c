//! Benchmark of the robust PI over a set of identified models (divan):
//! `cargo bench -p canalid-study --bench robust_set`. Target (issue 11): the robust PI over
//! 3 operating points x 20 ellipsoid samples each (63 members with the identified models)
//! in at most 2 s on 2 cores.

use canalid_design::robust::{robust_tune_pi, RobustTuneOptions};
use canalid_design::Tf;
use canalid_ident::modelset::{identified_set, OperatingPoint, Sampling};
use canalid_ident::synthetic::{paper000_operating_point, paper000_prbs, simulate_with_noise};
use canalid_ident::{identify, IdentifyOptions, Orders, Record, Structure};

fn main() {
    divan::main();
}

/// The three flows of `canalid demo`'s study, each identified as ARMAX 2/2/1 at its delay
/// from the paper's PRBS with innovations of sd 0.05; their identified set with 20 samples
/// of each eq. (2) ellipsoid, in continuous time.
fn members() -> Vec<(String, Tf)> {
    let points: Vec<OperatingPoint> = [
        ("nominal", 1.0, 1.0, 6usize),
        ("slower", 1.3, 1.25, 7),
        ("faster", 0.8, 0.8, 5),
    ]
    .into_iter()
    .enumerate()
    .map(|(k, (name, ts, gs, nk))| {
        let truth = paper000_operating_point(ts, gs, nk);
        let u = paper000_prbs(k as u64 + 1).generate().unwrap();
        let e = simulate_with_noise(&truth, &u, 0.05, 101 + k as u64);
        let rec = Record {
            y: &e.y,
            u: &e.u,
            n_estimation: 300,
            sample_time_s: 60.0,
        };
        let orders = Orders {
            na: 2,
            nb: 2,
            nc: 1,
            nk,
            ..Default::default()
        };
        let model = identify(&rec, Structure::Armax, orders, &IdentifyOptions::default())
            .unwrap()
            .with_continuous()
            .unwrap();
        OperatingPoint {
            label: name.into(),
            data: format!("{name}.csv"),
            model,
        }
    })
    .collect();
    let set = identified_set(&points, &Sampling::default()).unwrap();
    set.members()
        .map(|(n, c)| (n.to_string(), c.to_tf().unwrap()))
        .collect()
}

/// The demo's robust grid: 10 crossovers 0.0004..0.004 rad/s x design PM 65, 75, 85°,
/// PM >= 45° and GM >= 1.5 on every member; the set built outside the timing.
#[divan::bench(sample_count = 5)]
fn robust_pi_3_points_x_20_samples(b: divan::Bencher) {
    let set = members();
    assert!(set.len() >= 55, "{} members evaluated", set.len());
    let opts = RobustTuneOptions {
        phase_margin_deg: 45.0,
        gain_margin: Some(1.5),
        band: 0.05,
        wcs: (1..=10).map(|k| 0.0004 * k as f64).collect(),
        design_pms_deg: vec![65.0, 75.0, 85.0],
    };
    b.bench(|| robust_tune_pi(&set[0].1, &set, &opts).unwrap().best.kp);
}
