//! The robust PI of paper 001's operating points, on the grid and refined (the table of
//! crates/design/LOOPS.md; about a minute: fractional plants, every point three accurate
//! simulations). Run: `cargo run --release -p canalid-design --example robust_operating_points`.
//! It checks what it prints: the refined worst case is no worse than the grid's, and every
//! member keeps PM >= 45 deg and GM >= 2 under the refined PI (exit code 101 otherwise).

use canalid_design::margins::margins;
use canalid_design::robust::{refine_robust_pi, robust_tune_pi, RobustTuneOptions};
use canalid_design::tune::RefineOptions;
use canalid_lti::continuous::{builtin, Tf};

fn main() {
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
    let t = robust_tune_pi(&set[0].1, &set, &opts).unwrap();
    let r = refine_robust_pi(&set[0].1, &set, &opts, &t, &RefineOptions::default()).unwrap();
    println!(
        "grid: w_c {} PM {} worst {:.5}; refined: w_c {:.7} PM {:.5} worst {:.5} ({} points, {} passes, {} ridge steps, boundary {:?})",
        t.best.wc, t.design_pm_deg, t.worst_settling_time_s, r.best.wc, r.design_pm_deg,
        r.worst_settling_time_s, r.evaluations, r.passes, r.ridge_steps, r.boundary
    );
    assert!(r.worst_settling_time_s <= t.worst_settling_time_s);
    for (name, g) in &set {
        let mg = margins(&r.best.tf().mul(g)).unwrap();
        assert!(
            mg.phase_margin_deg.unwrap() >= 45.0 - 1e-6,
            "{name}: {mg:?}"
        );
        assert!(mg.gain_margin.is_none_or(|v| v >= 2.0), "{name}: {mg:?}");
    }
}
