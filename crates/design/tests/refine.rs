//! Refinement of the PI tuning between grid points (`tune pi --refine`, issue 5): paper 001's
//! integer G11 against a dense grid, a jump located and bracketed, the robust refinement
//! against the single-plant one and against independent margins and simulations.

use canalid_design::closed_loop::closed_loop_metrics;
use canalid_design::margins::margins;
use canalid_design::robust::{
    refine_robust_pi, robust_tune_pi, CandidateStatus, RobustTuneOptions,
};
use canalid_design::tune::{pi_at_crossover, refine_tune_pi, tune_pi, RefineOptions};
use canalid_lti::continuous::{parse, Tf};

const G_INT: &str = "2.056/(1+5.041*s)*exp(-1.05*s)";
const G_FRAC: &str = "2.056/(1+4.0*s^0.91)*exp(-1.05*s)";

fn grid(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let n = ((hi - lo) / step + 1e-9).floor() as usize;
    (0..=n)
        .map(|k| lo + k as f64 * step)
        .filter(|w| *w > 0.0)
        .collect()
}

/// Settling time of the PI of the condition at `wc` with the given horizon and step.
fn ts_at(g: &Tf, wc: f64, horizon: f64, dt: f64) -> f64 {
    let pi = pi_at_crossover(g, wc, 60.0).unwrap();
    let (_, m) = closed_loop_metrics(g, &pi.tf(), horizon, dt, 0.05).unwrap();
    m.settling_time_s.unwrap()
}

#[test]
fn integer_g11_refined_below_the_grid_and_consistent_with_a_dense_scan() {
    let g = parse(G_INT).unwrap();
    let t = tune_pi(&g, 60.0, 0.05, &grid(0.0, 1.0, 0.01)).unwrap();
    let grid_ts = t.metrics.settling_time_s.unwrap();
    assert!((t.best.wc - 0.56).abs() < 1e-12 && (grid_ts - 4.465).abs() < 1e-3);
    let r = refine_tune_pi(&g, 60.0, 0.05, &t, &RefineOptions::default()).unwrap();
    let ts = r.metrics.settling_time_s.unwrap();
    println!(
        "grid 0.56: {grid_ts:.6} s; refined w_c {:.9}: {ts:.6} s, peak {:.5}, {} evaluations, jump {:?}",
        r.best.wc, r.metrics.peak, r.evaluations, r.jump
    );
    assert!(r.improved && ts < grid_ts);
    assert_eq!(r.interval, [t.sweep[54].wc, t.sweep[56].wc]);
    assert!((r.wc_tolerance - 0.56e-6).abs() < 1e-15);
    // Every point of the refinement is the PI of the condition at its crossover.
    let p = pi_at_crossover(&g, r.best.wc, 60.0).unwrap();
    assert!((p.kp - r.best.kp).abs() < 1e-12 && (p.ki - r.best.ki).abs() < 1e-12);
    // A dense scan (0.0005 rad/s) around it, by the grid code with its own horizons: its
    // best point is the last one before the jump, 0.5665 (LOOPS.md: a 0.002 grid finds
    // 0.566, 4.413 s). The refined optimum lies within one dense step above it and is lower
    // by at most the slope there times a step (about 9 s per rad/s, 0.0045 s); 1e-4 s allows
    // for the different time steps of the two (error estimates near 5e-6).
    let dense = tune_pi(&g, 60.0, 0.05, &grid(0.55, 0.57, 0.0005)).unwrap();
    let dense_ts = dense.metrics.settling_time_s.unwrap();
    println!("dense: w_c {} {dense_ts:.6} s", dense.best.wc);
    assert!((dense.best.wc - 0.5665).abs() < 1e-9, "{:?}", dense.best);
    assert!(r.best.wc >= dense.best.wc && r.best.wc - dense.best.wc <= 0.0005);
    assert!(
        ts <= dense_ts + 1e-4 && dense_ts - ts < 0.0045,
        "{ts} vs {dense_ts}"
    );
    // The 0.002 grid of LOOPS.md.
    let coarse = tune_pi(&g, 60.0, 0.05, &grid(0.55, 0.57, 0.002)).unwrap();
    assert!((coarse.best.wc - 0.566).abs() < 1e-9);
    assert!((coarse.metrics.settling_time_s.unwrap() - 4.413).abs() < 1e-3);
    assert!(ts < coarse.metrics.settling_time_s.unwrap());
}

#[test]
fn the_refined_optimum_sits_at_a_jump_that_is_bracketed() {
    // Fractional G11: the grid's optimum 0.64 (4.075 s) is followed by 6.00 s at 0.65.
    let g = parse(G_FRAC).unwrap();
    let t = tune_pi(&g, 60.0, 0.05, &grid(0.5, 0.8, 0.01)).unwrap();
    assert!((t.best.wc - 0.64).abs() < 1e-12);
    let r = refine_tune_pi(&g, 60.0, 0.05, &t, &RefineOptions::default()).unwrap();
    let ts = r.metrics.settling_time_s.unwrap();
    let j = r.jump.expect("the optimum sits at a jump");
    println!(
        "refined w_c {:.9}: {ts:.6} s; jump to {:?} s at {:.9} ({} evaluations)",
        r.best.wc, j.settling_time_after_s, j.wc_after, r.evaluations
    );
    assert!(r.improved && ts < t.metrics.settling_time_s.unwrap());
    assert_eq!(j.wc_before, r.best.wc);
    assert!(j.wc_after > j.wc_before && j.wc_after - j.wc_before <= r.wc_tolerance);
    // Independently of the refinement's bookkeeping, the loop simulated directly with the
    // same horizon and step: the optimum reproduces, one tolerance past it the settling time
    // has jumped by more than a second (an oscillation's extreme now leaves the band).
    let (h, dt) = (t.horizon_s, t.horizon_s / 2000.0);
    assert_eq!(ts_at(&g, r.best.wc, h, dt), ts);
    let past = ts_at(&g, r.best.wc + r.wc_tolerance, h, dt);
    assert!(past > ts + 1.0, "{past} vs {ts}");
    // The jump is a property of the model, not of the time step: with half the step it
    // lies within 1e-4 rad/s of the located one (the simulation errors, ~1e-6 in y, move it
    // by about 1e-6 / (d extreme / d w_c)).
    let before = ts_at(&g, r.best.wc - 1e-4, h, dt / 2.0);
    let after = ts_at(&g, r.best.wc + 1e-4, h, dt / 2.0);
    println!("half step: {before:.6} s at -1e-4, {after:.6} s at +1e-4");
    assert!((before - ts).abs() < 1e-3 && after > ts + 1.0);
}

#[test]
fn robust_refinement_on_one_member_is_the_single_plant_refinement() {
    let g = parse(G_INT).unwrap();
    let wcs = grid(0.5, 0.62, 0.01);
    let t = tune_pi(&g, 60.0, 0.05, &wcs).unwrap();
    let r = refine_tune_pi(&g, 60.0, 0.05, &t, &RefineOptions::default()).unwrap();
    let opts = RobustTuneOptions {
        phase_margin_deg: 60.0,
        gain_margin: None,
        band: 0.05,
        wcs,
        design_pms_deg: vec![60.0],
    };
    let set = [("g".to_string(), g.clone())];
    let rt = robust_tune_pi(&g, &set, &opts).unwrap();
    let rr = refine_robust_pi(&g, &set, &opts, &rt, &RefineOptions::default()).unwrap();
    // The same points are simulated with the same horizon and step: equal to rounding.
    assert!(
        (rr.best.wc - r.best.wc).abs() < 1e-12,
        "{:?} vs {:?}",
        rr.best,
        r.best
    );
    assert!((rr.best.kp - r.best.kp).abs() < 1e-12 && (rr.best.ki - r.best.ki).abs() < 1e-12);
    let ts = r.metrics.settling_time_s.unwrap();
    assert!((rr.worst_settling_time_s - ts).abs() < 1e-12);
    assert_eq!(rr.design_pm_deg, 60.0);
    assert_eq!(rr.ridge_steps, 0);
}

#[test]
fn robust_refinement_keeps_the_margins_and_lowers_the_worst_case() {
    let set: Vec<(String, Tf)> = [G_INT, "2.4/(1+6*s)*exp(-1.3*s)", "1.6/(1+4*s)*exp(-0.9*s)"]
        .iter()
        .map(|e| (e.to_string(), parse(e).unwrap()))
        .collect();
    let opts = RobustTuneOptions {
        phase_margin_deg: 55.0,
        gain_margin: Some(2.5),
        band: 0.05,
        wcs: grid(0.36, 0.48, 0.04),
        design_pms_deg: vec![60.0, 65.0, 70.0],
    };
    let t = robust_tune_pi(&set[0].1, &set, &opts).unwrap();
    // A coarse tolerance keeps the test to seconds (each point is 3 accurate simulations).
    let ro = RefineOptions {
        relative_tolerance: 1e-3,
        scan_intervals: 6,
    };
    let r = refine_robust_pi(&set[0].1, &set, &opts, &t, &ro).unwrap();
    println!(
        "grid: w_c {} PM {} worst {:.5}; refined: w_c {:.7} PM {:.5} worst {:.5} ({} points, {} passes, {} ridge steps, boundary {:?})",
        t.best.wc, t.design_pm_deg, t.worst_settling_time_s, r.best.wc, r.design_pm_deg,
        r.worst_settling_time_s, r.evaluations, r.passes, r.ridge_steps, r.boundary
    );
    assert!(r.worst_settling_time_s <= t.worst_settling_time_s);
    // Inside the grid cell of the optimum.
    assert!(r.best.wc >= r.wc_interval[0] && r.best.wc <= r.wc_interval[1]);
    assert!(
        r.design_pm_deg >= r.design_pm_interval[0] && r.design_pm_deg <= r.design_pm_interval[1]
    );
    // The refined PI is the condition's on the nominal at its (w_c, design PM).
    let p = pi_at_crossover(&set[0].1, r.best.wc, r.design_pm_deg).unwrap();
    assert!((p.kp - r.best.kp).abs() < 1e-12 && (p.ki - r.best.ki).abs() < 1e-12);
    // Margins on every member by the margins code directly, and the worst settling time by
    // independent simulations with another step (t_end 60 s, step 0.01 s): a kink between
    // two members is continuous, so the worst case agrees to the simulation error.
    let c = r.best.tf();
    let mut worst = 0.0f64;
    for (name, g) in &set {
        let mg = margins(&c.mul(g)).unwrap();
        assert!(
            mg.phase_margin_deg.unwrap() >= 55.0 - 1e-6,
            "{name}: {mg:?}"
        );
        assert!(mg.gain_margin.is_none_or(|v| v >= 2.5), "{name}: {mg:?}");
        let (_, m) = closed_loop_metrics(g, &c, 60.0, 0.02, 0.05).unwrap();
        worst = worst.max(m.settling_time_s.unwrap());
    }
    println!("independent worst case {worst:.5}");
    assert!((worst - r.worst_settling_time_s).abs() < 2e-3 * worst);
    // The points are judged as in the grid: no refined point with status Ok violates the
    // margins, and the reported worst case is the least over the feasible points.
    for p in r.points.iter().filter(|p| p.status == CandidateStatus::Ok) {
        assert!(p.min_phase_margin_deg.is_none_or(|v| v >= 55.0 - 1e-6));
        assert!(p.worst_settling_time_s.unwrap() >= r.worst_settling_time_s);
    }
}
