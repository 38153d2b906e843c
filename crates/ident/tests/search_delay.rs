//! The search finds the delay of paper 000's model (nk = 6 at 60 s, the paper's 360 s).

// Index loops over parameter vectors read like the statistics they compute.
#![allow(clippy::needless_range_loop)]

use canalid_ident::synthetic::bocal_experiment;
use canalid_ident::{identify, search, IdentifyOptions, Record, SearchSpace, Structure};

fn paper_space() -> SearchSpace {
    SearchSpace {
        structures: vec![Structure::Arx, Structure::Oe, Structure::Armax],
        na: 1..=3,
        nb: 1..=3,
        nc: 1..=2,
        nd: 0..=0,
        nf: 1..=3,
        nk: 3..=12,
    }
}

#[test]
fn paper_search_picks_nk_6_and_armax() {
    // Five experiments (PRBS and noise seeds 1..=5), estimation on the first 300 samples as
    // in the paper, validation on the last 120.
    for seed in 1..=5 {
        let e = bocal_experiment(seed).unwrap();
        let rec = Record {
            y: &e.y,
            u: &e.u,
            n_estimation: 300,
            sample_time_s: 60.0,
        };
        let r = search(&rec, &paper_space(), &IdentifyOptions::default()).unwrap();
        assert_eq!(r.candidates.len(), 360);
        assert!(
            r.candidates.iter().all(|c| c.error.is_none()),
            "seed {seed}: a candidate failed"
        );
        let b = &r.best;
        eprintln!(
            "seed {seed}: best {} {:?} FIT {:.2}",
            b.structure,
            b.orders,
            b.fit_percent.validation.unwrap()
        );
        // The paper's delay: the first significant response is at lag 6. Nested candidates
        // with a spare leading tap (nk = 5, b1 ~ 0) are within 0.01 % FIT of each other on a
        // 120-sample validation part, so the rank-1 nk may be 5 with b1 insignificant.
        assert_eq!(b.effective_nk, 6, "seed {seed}: {:?}", b.parameters);
        if seed == 1 {
            assert_eq!(b.orders.nk, 6, "the demo's experiment");
        }
        // The table is ranked by validation FIT, best first, the admissible candidates
        // before the others (issue 10).
        let n_adm = r
            .candidates
            .iter()
            .take_while(|c| c.admissible == Some(true))
            .count();
        assert!(r.candidates[n_adm..]
            .iter()
            .all(|c| c.admissible == Some(false) && c.inadmissible_reason.is_some()));
        assert!(b.admissible && r.best_rank == 1);
        // By FIT, except where a selection rule moved a candidate down (issue 21): the
        // non-converged after the converged, an over-parameterised candidate just below a
        // simpler one of its structure and delay within one point of FIT.
        for w in r.candidates[..n_adm].windows(2) {
            let (f0, f1) = (w[0].fit_validation.unwrap(), w[1].fit_validation.unwrap());
            assert!(
                f0 >= f1
                    || (w[0].converged && !w[1].converged)
                    || (w[1].overparameterised == Some(true) && f1 - f0 <= 1.0),
                "seed {seed}: {:?} above {:?}",
                w[0],
                w[1]
            );
        }
        eprintln!("  {} of 360 not admissible", 360 - n_adm);
        // The AIC- and MDL-best candidates have the true delay too, or a smaller nk whose
        // extra leading B coefficients are not significant (|b| < 2 sd): the same effective
        // delay of 6 samples with a spare tap, as MATLAB's delay heuristics read it.
        for c in r
            .candidates
            .iter()
            .filter(|c| c.rank_aic == Some(1) || c.rank_mdl == Some(1))
        {
            assert_eq!(c.structure, Structure::Armax, "seed {seed}");
            assert!(c.orders.nk <= 6, "seed {seed}: {c:?}");
            let o = c.orders;
            let m = identify(&rec, c.structure, o, &IdentifyOptions::default()).unwrap();
            let extra = 6 - c.orders.nk;
            assert!(o.nb > extra, "seed {seed}: the model must reach lag 6");
            for p in &m.parameters[o.na..o.na + extra] {
                assert!(
                    p.value.abs() < 2.0 * p.std,
                    "seed {seed}: {} = {} +/- {}",
                    p.name,
                    p.value,
                    p.std
                );
            }
            eprintln!("  AIC/MDL best {:?} passes", c.orders);
        }
    }
}
