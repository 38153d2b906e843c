//! Field records that start at rest (issue 21): the operating point estimated with the
//! model, selection by what the input explains, and a gain that the data determine.
//!
//! The pool: `0.040 (500 s + 1) / ((880 s + 1)(81 s + 1)) e^{-300 s}` at 60 s, poles and
//! zero mapped by `z = e^{-Ts/T}` and the gain matched at `z = 1` (a discrete pool with the
//! continuous pool's time scales; the truth of the test is this discrete model). The record
//! starts at rest at a gate opening of 250 cm and a level of 312.4 cm above the datum, then
//! the gate follows paper 000's PRBS (±100 cm, 600 s base, 3000 s longest hold, 7 h), with a
//! level noise of 1 mm (0.1 cm) white.

use canalid_data::{prepare, Dataset, Detrend, PrepareOptions, Split};
use canalid_ident::model::{Orders, PolyModel, Structure};
use canalid_ident::synthetic::paper000_prbs;
use canalid_ident::{search_ranked, IdentifyOptions, PemOptions, RankBy, Record, SearchSpace};

const TS: f64 = 60.0;
const GAIN: f64 = 0.040;

fn pool(nk: usize) -> PolyModel {
    let p = |t: f64| (-TS / t).exp();
    let (p1, p2, z) = (p(880.0), p(81.0), p(500.0));
    let a = [1.0, -(p1 + p2), p1 * p2];
    // B = b (1 - z q^-1), gain B(1)/A(1) = GAIN.
    let a1: f64 = a.iter().sum();
    let b = GAIN * a1 / (1.0 - z);
    PolyModel::from_theta(
        Structure::Oe,
        Orders {
            nb: 2,
            nf: 2,
            nk,
            ..Default::default()
        },
        TS,
        &[b, -b * z, a[1], a[2]],
    )
}

/// The record as a field experiment makes it: raw gate opening and level.
fn field_record(seed: u64, nk: usize) -> Dataset {
    let prbs = paper000_prbs(seed).generate().expect("valid PRBS");
    let m = pool(nk);
    let response = m.simulate(&prbs);
    let mut rng = canalid_data::rng::Rng::new(seed ^ 0xF1E1D);
    let gate: Vec<f64> = prbs.iter().map(|d| 250.0 + d).collect();
    let level: Vec<f64> = response
        .iter()
        .map(|r| 312.4 + r + 0.1 * rng.normal())
        .collect();
    Dataset::new(
        TS,
        vec!["gate_cm".into(), "level_cm".into()],
        vec![gate, level],
    )
    .expect("valid record")
}

fn space() -> SearchSpace {
    SearchSpace {
        structures: vec![Structure::Arx, Structure::Oe, Structure::Armax],
        na: 1..=3,
        nb: 1..=3,
        nc: 1..=2,
        nd: 0..=0,
        nf: 1..=3,
        nk: 3..=7,
    }
}

fn run(ds: &Dataset, detrend: Detrend) -> canalid_ident::SearchReport {
    let p = prepare(
        ds,
        &PrepareOptions {
            input: "gate_cm".into(),
            output: "level_cm".into(),
            split: Split::Fraction(0.7),
            detrend,
            ..Default::default()
        },
    )
    .expect("prepared");
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let opts = IdentifyOptions {
        pem: PemOptions {
            estimate_offset: detrend.estimates_offset(),
            ..Default::default()
        },
        ..Default::default()
    };
    search_ranked(&rec, &space(), &opts, RankBy::FitValidation).expect("search")
}

#[test]
fn the_offset_is_estimated_and_the_chosen_model_determines_the_gain() {
    let mut worst_z: f64 = 0.0;
    for seed in 1..=5u64 {
        let ds = field_record(seed, 5);
        let r = run(&ds, Detrend::Offset);
        let b = &r.best;
        let sd = b.static_gain_std();
        let z = (b.static_gain - GAIN) / sd;
        let pp = b.preprocessing.as_ref().expect("offset reported");
        let mean_run = run(&ds, Detrend::Mean);
        eprintln!(
            "seed {seed}: offset -> {} {} K = {:.4} +/- {:.4} ({z:+.2} sd), FIT {:.1} / from rest {:.1}, offset fitted {:.4} +/- {:.4}; mean -> {} {} K = {:.4} +/- {:.4}",
            b.structure,
            b.orders.label(b.structure),
            b.static_gain,
            sd,
            b.fit_percent.validation.unwrap_or(f64::NAN),
            b.fit_percent.validation_from_rest.unwrap_or(f64::NAN),
            pp.output_offset_fitted.unwrap_or(f64::NAN),
            pp.output_offset_std.unwrap_or(f64::NAN),
            mean_run.best.structure,
            mean_run.best.orders.label(mean_run.best.structure),
            mean_run.best.static_gain,
            mean_run.best.static_gain_std(),
        );
        // The chosen model determines its gain, and the gain is the pool's: within 3 sd
        // (a 0.3 % two-sided chance per record under the model's own covariance).
        assert!(
            b.undetermined_gain_reason().is_none(),
            "seed {seed}: {:?}",
            b.undetermined_gain_reason()
        );
        assert!(
            z.abs() < 3.0,
            "seed {seed}: gain {} vs {GAIN}, sd {sd}",
            b.static_gain
        );
        assert!(!b.free_response_dominates, "seed {seed}");
        assert!(b.estimation.converged, "seed {seed}");
        assert!(pp.output_offset_std.is_some_and(|s| s.is_finite()));
        // The selection is explained.
        let sel = r.selection.as_ref().expect("selection");
        assert_eq!(sel.ranked_by, "fit_validation");
        assert!(!sel.rules.is_empty());
        worst_z = worst_z.max(z.abs());
    }
    eprintln!("worst |z| of the gain over 5 records: {worst_z:.2}");
}

#[test]
fn offset_estimation_recovers_the_constant_of_a_known_model() {
    // OE(2,2,5) at the truth's orders: the fitted constant equals the level's operating
    // point relative to the input's mean, 312.4 + K (mean(gate) - 250), within 3 sd.
    let ds = field_record(11, 5);
    let p = prepare(
        &ds,
        &PrepareOptions {
            input: "gate_cm".into(),
            output: "level_cm".into(),
            split: Split::All,
            detrend: Detrend::Offset,
            ..Default::default()
        },
    )
    .unwrap();
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: TS,
    };
    let opts = IdentifyOptions {
        pem: PemOptions {
            estimate_offset: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let o = Orders {
        nb: 2,
        nf: 2,
        nk: 5,
        ..Default::default()
    };
    let gate = ds.channel("gate_cm").unwrap();
    let u_mean = gate.iter().sum::<f64>() / gate.len() as f64;
    let truth = 312.4 + GAIN * (u_mean - 250.0);
    for s in [Structure::Oe, Structure::Arx] {
        let o = if s == Structure::Arx {
            Orders { na: 2, nf: 0, ..o }
        } else {
            o
        };
        let r = canalid_ident::identify(&rec, s, o, &opts).unwrap();
        let r = r.with_preparation("offset", u_mean, p.y_offset[0]);
        let pp = r.preprocessing.unwrap();
        let sd = pp.output_offset_std.unwrap();
        eprintln!(
            "{s}: offset {:.5} +/- {sd:.5} vs {truth:.5} (first estimate {:.5})",
            pp.output_offset, p.y_offset[0]
        );
        assert!(
            (pp.output_offset - truth).abs() < 3.0 * sd,
            "{s}: {} vs {truth} (sd {sd})",
            pp.output_offset
        );
        // The sd is the size a constant's estimate has under 0.1 cm noise over 420
        // samples: between 0.1/sqrt(420) = 0.005 and 20 times that (the initial state
        // and the slow pole share the constant's direction).
        assert!(sd > 0.004 && sd < 0.1, "{s}: sd {sd}");
    }
}
