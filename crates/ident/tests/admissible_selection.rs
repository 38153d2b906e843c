//! Issue 10: the model a search hands to the user is one that can be used. Simulated systems
//! with a known truth; fixed seeds.

use canalid_data::PrbsSpec;
use canalid_ident::synthetic::{paper000_operating_point, simulate_with_noise};
use canalid_ident::validate::fit_percent;
use canalid_ident::{
    identify, search, search_ranked, IdentifyOptions, InitialCondition, ModelReport, Orders,
    PolyModel, RankBy, Record, SearchReport, SearchSpace, Structure,
};

/// A PRBS gate of `hours` at 60 s (±100, switching on multiples of 300 s, holds <= 1800 s).
fn prbs(hours: f64, seed: u64) -> Vec<f64> {
    PrbsSpec {
        amplitude: 100.0,
        base_interval_s: 300.0,
        max_hold_s: 1800.0,
        duration_s: hours * 3600.0,
        sample_time_s: 60.0,
        seed,
    }
    .generate()
    .unwrap()
}

/// Deviations from the estimation part's means, as `identify --detrend mean` gives.
fn centred(x: &[f64], ne: usize) -> Vec<f64> {
    let m = x[..ne].iter().sum::<f64>() / ne as f64;
    x.iter().map(|v| v - m).collect()
}

fn label(r: &ModelReport) -> String {
    format!("{} {}", r.structure, r.orders.label(r.structure))
}

/// Checks the rules of issue 10 on a search's choice, and returns the FIT of the chosen
/// model simulated from rest at the record's start (`PolyModel::simulate`, an independent
/// code path from the reported, carried FIT).
fn check_choice(r: &SearchReport, y: &[f64], u: &[f64], ne: usize, nk: usize, what: &str) {
    let b = &r.best;
    assert!(
        b.admissible,
        "{what}: {} {:?}",
        label(b),
        b.inadmissible_reason
    );
    assert!(b.stable);
    assert_eq!(
        b.effective_nk,
        nk,
        "{what}: {} {:?}",
        label(b),
        b.parameters
    );
    assert_eq!(b.fit_percent.initial_condition, InitialCondition::Carry);
    let from_rest = fit_percent(&y[ne..], &b.model().simulate(u)[ne..]);
    let reported = b.fit_percent.validation.unwrap();
    eprintln!(
        "{what}: {} FIT {reported:.2} (from rest {from_rest:.2})",
        label(b)
    );
    // "Within a few points": the carried simulation differs from the one from rest only by
    // the initial state fitted on the estimation part, whose effect has decayed by then.
    assert!(
        (reported - from_rest).abs() < 3.0,
        "{what}: {reported} vs {from_rest}"
    );
    // No candidate ranked above an inadmissible one.
    let first_bad = r
        .candidates
        .iter()
        .position(|c| c.admissible == Some(false));
    if let Some(p) = first_bad {
        assert!(r.candidates[p..].iter().all(|c| c.admissible != Some(true)));
        assert!(r.candidates[p..].iter().all(|c| c.rank_aic.is_none()));
    }
}

fn space(structures: &[Structure], nk: std::ops::RangeInclusive<usize>) -> SearchSpace {
    SearchSpace {
        structures: structures.to_vec(),
        na: 1..=3,
        nb: 1..=3,
        nc: 1..=2,
        nd: 1..=2,
        nf: 1..=3,
        nk,
    }
}

#[test]
fn default_search_on_known_systems_is_admissible_with_the_true_delay() {
    let all = [
        Structure::Arx,
        Structure::Oe,
        Structure::Armax,
        Structure::Bj,
    ];
    // Eq. (17) moved to a slower, stronger operating point with an 8-sample delay.
    let slow = paper000_operating_point(1.5, 1.2, 8);
    // A Box-Jenkins pool with a noise pole at 0.95 (issue 10's case).
    let bj = PolyModel::from_theta(
        Structure::Bj,
        Orders {
            nb: 2,
            nc: 1,
            nd: 1,
            nf: 2,
            nk: 4,
            ..Default::default()
        },
        60.0,
        &[0.012, -0.010, 0.3, -0.95, -1.412, 0.4464],
    );
    for (name, truth, noise, nk) in [("slow ARMAX", &slow, 0.05, 8), ("BJ", &bj, 0.03, 4)] {
        for seed in 1..=3 {
            let u0 = prbs(7.0, seed);
            let e = simulate_with_noise(truth, &u0, noise, seed + 40);
            let ne = 300;
            let (y, u) = (centred(&e.y, ne), centred(&u0, ne));
            let rec = Record {
                y: &y,
                u: &u,
                n_estimation: ne,
                sample_time_s: 60.0,
            };
            let r = search(
                &rec,
                &space(&all, nk - 3..=nk + 3),
                &IdentifyOptions::default(),
            )
            .unwrap();
            check_choice(&r, &y, &u, ne, nk, &format!("{name} seed {seed}"));
        }
    }
}

#[test]
fn an_unstable_arx_whose_fitted_state_hides_its_divergent_mode_is_refused() {
    // Issue 10's failure: an ARX with a pole at 1.39 whose initial state, estimated on the
    // validation part, cancels the divergent mode there. Data that such a model fits: the
    // level anticipates the gate (an operator who moves the gate after the level has begun
    // to move), y(t) = 0.72 y(t+1) + 0.01 u(t-2), i.e. the bounded solution of
    // y(t) = 1.389 y(t-1) - 0.0139 u(t-3), plus measurement noise.
    let n = 420;
    let ne = 300;
    let u0 = prbs(7.0, 3);
    let mut acausal = vec![0.0; n];
    for t in (0..n).rev() {
        let next = if t + 1 < n { acausal[t + 1] } else { 0.0 };
        let ut = if t >= 2 { u0[t - 2] } else { 0.0 };
        acausal[t] = 0.72 * next + 0.01 * ut;
    }
    let mut rng = canalid_data::rng::Rng::new(77);
    let y0: Vec<f64> = acausal.iter().map(|a| a + 0.01 * rng.normal()).collect();
    let (y, u) = (centred(&y0, ne), centred(&u0, ne));
    let rec = Record {
        y: &y,
        u: &u,
        n_estimation: ne,
        sample_time_s: 60.0,
    };
    let grid = SearchSpace {
        structures: vec![Structure::Arx, Structure::Oe],
        na: 1..=2,
        nb: 1..=2,
        nc: 0..=0,
        nd: 0..=0,
        nf: 1..=2,
        nk: 1..=4,
    };
    // The old default: initial state estimated on the validation part, unstable models
    // ranked. Its best is the unstable ARX, with a FIT that looks good.
    let old = IdentifyOptions {
        initial_condition: InitialCondition::Estimate,
        allow_unstable: true,
        ..Default::default()
    };
    let r_old = search(&rec, &grid, &old).unwrap();
    let top = r_old
        .candidates
        .iter()
        .filter(|c| c.fit_validation.is_some())
        .max_by(|a, b| {
            a.fit_validation
                .unwrap()
                .total_cmp(&b.fit_validation.unwrap())
        })
        .unwrap();
    let b = &identify(&rec, top.structure, top.orders, &old).unwrap();
    // Even under the old options it is no longer chosen: simulated from rest its FIT is far
    // below, so its fitted initial state, not the input, explains the validation data.
    assert_eq!(top.free_response_dominates, Some(true), "{top:?}");
    assert!(
        (r_old.best.structure, r_old.best.orders) != (top.structure, top.orders),
        "{}",
        label(&r_old.best)
    );
    let pole = b.model().a.get(1).map(|a1| -a1).unwrap_or(0.0);
    eprintln!(
        "old default: {} pole {pole:.3} FIT {:.1}",
        label(b),
        b.fit_percent.validation.unwrap()
    );
    assert_eq!(b.structure, Structure::Arx);
    assert!(!b.admissible && !b.stable && pole > 1.1, "{pole}");
    assert!(b.fit_percent.validation.unwrap() > 50.0);
    // The same model carried on from the start of the record diverges.
    let carried = identify(
        &rec,
        b.structure,
        b.orders,
        &IdentifyOptions {
            allow_unstable: true,
            ..Default::default()
        },
    )
    .unwrap();
    let fc = carried.fit_percent.validation.unwrap_or(f64::NEG_INFINITY);
    eprintln!("  carried on from the record start: FIT {fc:.3e}");
    assert!(fc.is_nan() || fc < -1000.0, "{fc}");
    // The new default refuses it: listed, flagged with the reason, not chosen.
    let r = search(&rec, &grid, &IdentifyOptions::default()).unwrap();
    assert!(r.best.admissible);
    let row = r
        .candidates
        .iter()
        .find(|c| c.structure == b.structure && c.orders == b.orders)
        .unwrap();
    assert_eq!(row.admissible, Some(false));
    assert!(row.inadmissible_reason.as_deref().unwrap().contains("A F"));
    assert!(
        row.rank
            > r.candidates
                .iter()
                .filter(|c| c.admissible == Some(true))
                .count()
    );
    // And allowed, it is simulated honestly (carried): it is not the best either.
    let allowed = IdentifyOptions {
        allow_unstable: true,
        ..Default::default()
    };
    let ra = search(&rec, &grid, &allowed).unwrap();
    assert!(ra.allow_unstable);
    assert!(ra.best.stable, "{}", label(&ra.best));
}

/// Standard deviation of the static gain by the delta method, the gradient by central
/// differences of `PolyModel::static_gain` (independent of any analytic formula).
fn gain_std(r: &ModelReport) -> f64 {
    let th: Vec<f64> = r.parameters.iter().map(|p| p.value).collect();
    let k = |t: &[f64]| PolyModel::from_theta(r.structure, r.orders, 60.0, t).static_gain();
    let g: Vec<f64> = (0..th.len())
        .map(|i| {
            let h = 1e-7 * th[i].abs().max(1e-4);
            let (mut tp, mut tm) = (th.clone(), th.clone());
            tp[i] += h;
            tm[i] -= h;
            (k(&tp) - k(&tm)) / (2.0 * h)
        })
        .collect();
    let mut v = 0.0;
    for i in 0..th.len() {
        for j in 0..th.len() {
            v += g[i] * r.covariance[i][j] * g[j];
        }
    }
    v.sqrt()
}

#[test]
fn information_criteria_on_a_drifting_level_pick_a_model_that_passes_with_the_right_gain() {
    // Eq. (17)'s plant as OE, a slow disturbance (noise through 1/(1 - 0.99 q^-1), a level
    // that wanders by centimetres over the record) on top of white measurement noise.
    let truth = PolyModel::from_theta(
        Structure::Bj,
        Orders {
            nb: 2,
            nc: 1,
            nd: 1,
            nf: 2,
            nk: 6,
            ..Default::default()
        },
        60.0,
        &[0.01232, -0.01094, 0.5, -0.99, -1.412, 0.4464],
    );
    let all = [
        Structure::Arx,
        Structure::Oe,
        Structure::Armax,
        Structure::Bj,
    ];
    for seed in 1..=2 {
        let u0 = prbs(7.0, seed + 10);
        let e = simulate_with_noise(&truth, &u0, 0.03, seed + 60);
        let ne = 300;
        let (y, u) = (centred(&e.y, ne), centred(&u0, ne));
        let rec = Record {
            y: &y,
            u: &u,
            n_estimation: ne,
            sample_time_s: 60.0,
        };
        let opts = IdentifyOptions::default();
        let reference = identify(&rec, Structure::Bj, truth.orders, &opts).unwrap();
        let k_ref = reference.static_gain;
        for rank_by in [RankBy::Aic, RankBy::Aicc, RankBy::Mdl] {
            let r = search_ranked(&rec, &space(&all, 3..=9), &opts, rank_by).unwrap();
            let b = &r.best;
            let (k, sd) = (b.static_gain, gain_std(b));
            eprintln!(
                "seed {seed} {}: {} (rank {}) gain {k:.4} +/- {sd:.4} vs {k_ref:.4} (truth {:.4}) {:?}",
                rank_by.name(),
                label(b),
                r.best_rank,
                truth.static_gain(),
                r.warnings
            );
            assert!(b.admissible && b.residual_tests.pass, "{}", label(b));
            assert!((k - k_ref).abs() <= 2.0 * sd, "{k} +/- {sd} vs {k_ref}");
            assert_eq!(b.effective_nk, 6);
        }
    }
}
