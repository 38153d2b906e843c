//! A controller over paper 001's operating points (the G11 of Tables 1, 2 and 3).

use canalid_design::closed_loop::closed_loop_metrics;
use canalid_design::margins::margins;
use canalid_design::robust::evaluate;
use canalid_design::tune::pi_tf;
use canalid_lti::continuous::{builtin, Tf};

fn g11_set() -> Vec<(String, Tf)> {
    [
        "paper001-table1",
        "paper001-table2",
        "paper001-table3-step5",
        "paper001-table3-step6",
    ]
    .iter()
    .map(|n| (n.to_string(), builtin(n).unwrap().g[0][0].clone()))
    .collect()
}

#[test]
fn eq17_and_eq18_over_the_operating_points() {
    let set = g11_set();
    for (label, kp, ki) in [("eq17", 1.401, 0.2223), ("eq18", 1.051, 0.3175)] {
        let c = pi_tf(kp, ki).unwrap();
        let r = evaluate(&c, &set, 80.0, 0.05).unwrap();
        for m in &r.members {
            println!(
                "{label} on {}: rhp {} GM {:?} PM {:?} DM {:?} Ms {:?} ts {:?} peak {:?}",
                m.name,
                m.rhp_poles,
                m.gain_margin,
                m.phase_margin_deg,
                m.delay_margin_s,
                m.ms,
                m.settling_time_s,
                m.peak
            );
        }
        println!("{label} worst: {:?}", r.worst);
        // Each member equals the single-plant computations.
        for (m, (_, g)) in r.members.iter().zip(&set) {
            if m.rhp_poles == 0 {
                let mg = margins(&c.mul(g)).unwrap();
                assert_eq!(m.phase_margin_deg, mg.phase_margin_deg);
                let (_, s) = closed_loop_metrics(g, &c, 80.0, 0.04, 0.05).unwrap();
                assert_eq!(m.settling_time_s, s.settling_time_s);
            }
        }
        // The worst case is the extreme over the members.
        let pm_min = r
            .members
            .iter()
            .filter_map(|m| m.phase_margin_deg)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(r.worst.phase_margin_deg, Some(pm_min));
        if r.worst.all_settled {
            let ts_max = r
                .members
                .iter()
                .filter_map(|m| m.settling_time_s)
                .fold(0.0, f64::max);
            assert_eq!(r.worst.settling_time_s, Some(ts_max));
        }
    }
}

#[test]
fn an_unstable_member_makes_the_set_unstable() {
    let mut set = g11_set();
    set.push(("high gain".into(), Tf::fopdt(20.0, 1.0, 1.05).unwrap()));
    let r = evaluate(&pi_tf(1.401, 0.2223).unwrap(), &set, 80.0, 0.05).unwrap();
    assert!(!r.worst.all_stable);
    assert!(r.members.last().unwrap().rhp_poles > 0);
    assert_eq!(r.members.last().unwrap().settling_time_s, None);
    assert_eq!(r.worst.peak, None);
    assert_eq!(r.worst.settling_time_s, None);
}

mod sets {
    use canalid_design::closed_loop::closed_loop_metrics;
    use canalid_design::margins::margins;
    use canalid_design::robust::{
        box_members, evaluate, robust_tune_pi, sopdt, RobustTuneOptions, SopdtBox,
    };
    use canalid_design::tune::{pi_tf, tune_pi};
    use canalid_lti::continuous::{builtin, parse, Tf};

    #[test]
    fn a_one_member_set_gives_the_single_loop_metrics() {
        let g = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
        let c = pi_tf(1.051, 0.3175).unwrap();
        let r = evaluate(&c, &[("g".into(), g.clone())], 40.0, 0.05).unwrap();
        let (_, m) = closed_loop_metrics(&g, &c, 40.0, 40.0 / 2000.0, 0.05).unwrap();
        let mg = margins(&c.mul(&g)).unwrap();
        let a = &r.members[0];
        assert_eq!(a.rhp_poles, 0);
        assert_eq!(a.settling_time_s, m.settling_time_s);
        assert_eq!(a.peak, Some(m.peak));
        assert_eq!(a.phase_margin_deg, mg.phase_margin_deg);
        assert_eq!(r.worst.settling_time_s, m.settling_time_s);
        assert_eq!(r.worst.ms, Some(mg.ms));
        assert!((m.settling_time_s.unwrap() - 5.6134).abs() < 1e-3);
    }

    #[test]
    fn box_members_are_the_centre_and_the_corners_or_a_grid() {
        let b = SopdtBox {
            gain: [0.01, 0.1],
            t1: [500.0, 15000.0],
            t2: Some([10.0, 300.0]),
            delay: [300.0, 360.0],
        };
        let m = box_members(&b, None).unwrap();
        assert_eq!(m.len(), 17);
        assert_eq!(m[0].0, "centre");
        let c = &m[0].1;
        assert!((c.static_gain() - 0.055).abs() < 1e-12 && (c.delay - 330.0).abs() < 1e-12);
        // K/((T1 s+1)(T2 s+1)) at s = j/1000 against the product of the two factors.
        let w = 1e-3;
        let g = sopdt(0.1, 15000.0, Some(300.0), 360.0).unwrap();
        let f = |t: f64| num_complex::Complex64::new(1.0, t * w);
        let want =
            0.1 * num_complex::Complex64::from_polar(1.0, -360.0 * w) / (f(15000.0) * f(300.0));
        assert!((g.eval_jw(w) - want).norm() < 1e-12 * want.norm());
        assert_eq!(box_members(&b, Some(3)).unwrap().len(), 81);
        assert_eq!(box_members(&b, Some(2)).unwrap().len(), 17);
        let bad = SopdtBox {
            gain: [-0.1, 0.1],
            ..b
        };
        assert!(box_members(&bad, None).is_err());
    }

    /// `k e^{-s}/(s + 1)` under P = 1 is stable iff `k < sqrt(1 + w^2)`, `atan w + w = pi`.
    #[test]
    fn a_box_whose_corner_is_unstable_is_flagged() {
        let (mut lo, mut hi) = (1.0f64, 3.0f64);
        for _ in 0..100 {
            let w = 0.5 * (lo + hi);
            if w.atan() + w < std::f64::consts::PI {
                lo = w;
            } else {
                hi = w;
            }
        }
        let k_crit = (1.0 + lo * lo).sqrt();
        assert!((k_crit - 2.2618).abs() < 1e-3);
        let b = SopdtBox {
            gain: [0.5, 3.0],
            t1: [1.0, 1.0],
            t2: None,
            delay: [1.0, 1.0],
        };
        let set = box_members(&b, None).unwrap();
        assert_eq!(set.len(), 3);
        let p = Tf::from_pairs(&[(1.0, 0.0)], &[(1.0, 0.0)], 0.0).unwrap();
        let r = evaluate(&p, &set, 60.0, 0.05).unwrap();
        for m in &r.members {
            let k = if m.name == "centre" {
                1.75
            } else {
                m.name[2..].split(',').next().unwrap().parse().unwrap()
            };
            assert_eq!(m.rhp_poles > 0, k > k_crit, "{m:?}");
            if m.rhp_poles > 0 {
                assert!(m.settling_time_s.is_none() && m.peak.is_none() && m.ms.is_none());
            } else {
                // Final value k/(1+k), no integral action.
                assert!(m.settling_time_s.is_some());
            }
        }
        assert!(!r.worst.all_stable);
        assert!(r.worst.peak.is_none() && r.worst.settling_time_s.is_none());
        // Slightly inside the boundary: stable; slightly outside: not.
        let p2 = |k: f64| {
            let set = vec![("k".to_string(), sopdt(k, 1.0, None, 1.0).unwrap())];
            evaluate(&p, &set, 200.0, 0.05).unwrap().worst.all_stable
        };
        assert!(p2(0.98 * k_crit) && !p2(1.02 * k_crit));
    }

    fn wcs() -> Vec<f64> {
        (30..=80).map(|k| k as f64 * 0.01).collect()
    }

    #[test]
    fn robust_tuning_on_one_member_is_the_nominal_design() {
        let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
        let nominal = tune_pi(&g, 60.0, 0.05, &wcs()).unwrap();
        let opts = RobustTuneOptions {
            phase_margin_deg: 60.0,
            gain_margin: None,
            band: 0.05,
            wcs: wcs(),
            design_pms_deg: vec![60.0],
        };
        let r = robust_tune_pi(&g, &[("g".into(), g.clone())], &opts).unwrap();
        assert!((r.best.kp - nominal.best.kp).abs() < 1e-9, "{r:?}");
        assert!((r.best.ki - nominal.best.ki).abs() < 1e-9);
        assert!((r.worst_settling_time_s - nominal.metrics.settling_time_s.unwrap()).abs() < 1e-9);
        assert!((r.best.wc - 0.56).abs() < 1e-9 && (r.best.kp - 1.401).abs() < 1e-3);
    }

    #[test]
    fn a_member_that_blocks_the_grid_is_named_with_its_reasons() {
        // The design plant and a member with 8 times its gain: a PI with PM >= 60° on the
        // first (the only design PM) has a gain margin of at most about 3 there, so it is
        // unstable or short of the margins on the second at every crossover of the grid.
        // The first rejects nothing: the blocking member is the second, alone on each.
        let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
        let hot = parse("16.448/(1+5.041*s)*exp(-1.05*s)").unwrap();
        let opts = RobustTuneOptions {
            phase_margin_deg: 60.0,
            gain_margin: Some(2.0),
            band: 0.05,
            wcs: wcs(),
            design_pms_deg: vec![60.0],
        };
        let set = [("design".to_string(), g.clone()), ("hot".to_string(), hot)];
        let e = robust_tune_pi(&g, &set, &opts).unwrap_err();
        let canalid_design::DesignError::NoRobustCandidate {
            blocking,
            candidates,
            ..
        } = &e
        else {
            panic!("{e}");
        };
        assert_eq!(*candidates, wcs().len());
        assert_eq!(blocking.len(), 1, "{blocking:?}");
        let b = &blocking[0];
        assert_eq!(b.name, "hot");
        assert_eq!(
            b.rejects,
            b.unstable + b.phase_margin_below + b.gain_margin_below
        );
        assert_eq!(b.alone, b.rejects);
        assert!(b.rejects > 0 && b.rejects <= *candidates);
        let text = e.to_string();
        assert!(text.contains("`hot` rejects"), "{text}");
        assert!(text.contains(&format!("alone on {}", b.alone)), "{text}");
    }

    #[test]
    fn robust_tuning_keeps_the_margins_on_every_operating_point() {
        let set: Vec<(String, Tf)> = [
            "paper001-table1",
            "paper001-table3-step5",
            "paper001-table3-step6",
        ]
        .iter()
        .map(|n| (n.to_string(), builtin(n).unwrap().g[0][0].clone()))
        .collect();
        let opts = RobustTuneOptions {
            phase_margin_deg: 45.0,
            gain_margin: Some(2.0),
            band: 0.05,
            wcs: (3..=20).map(|k| k as f64 * 0.04).collect(),
            design_pms_deg: (0..8).map(|k| 45.0 + 5.0 * k as f64).collect(),
        };
        let r = robust_tune_pi(&set[0].1, &set, &opts).unwrap();
        let c = r.best.tf();
        let mut worst = 0.0f64;
        for (name, g) in &set {
            let mg = margins(&c.mul(g)).unwrap();
            println!(
                "{name}: PM {:?} GM {:?}",
                mg.phase_margin_deg, mg.gain_margin
            );
            assert!(
                mg.phase_margin_deg.unwrap() >= 45.0 - 1e-6,
                "{name}: {mg:?}"
            );
            assert!(mg.gain_margin.is_none_or(|v| v >= 2.0), "{name}: {mg:?}");
            let (_, m) = closed_loop_metrics(g, &c, 60.0, 0.02, 0.05).unwrap();
            worst = worst.max(m.settling_time_s.unwrap());
        }
        println!(
            "{:?} design PM {} worst {} (independent {worst})",
            r.best, r.design_pm_deg, r.worst_settling_time_s
        );
        assert!((worst - r.worst_settling_time_s).abs() < 2e-3 * worst);
        // No feasible candidate of the grid has a smaller refined worst case.
        for c in r.candidates.iter().filter(|c| c.refined) {
            assert!(c.worst_settling_time_s.unwrap() >= r.worst_settling_time_s);
        }
    }
}
