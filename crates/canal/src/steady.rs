//! Steady gradually varied flow: the backwater profile of a pool.
//!
//! With a constant flow `Q`, the depth along a prismatic reach obeys
//!
//! ```text
//! dh/dx = (S_b - S_f(h)) / (1 - F(h)^2),   S_f = n^2 Q^2 / (A^2 R^(4/3)),   F^2 = Q^2 T / (g A^3)
//! ```
//!
//! Subcritical flow is controlled from downstream, so the profile is integrated upstream from
//! the downstream depth `h(L)` with the classical fourth-order Runge-Kutta method on sub-steps
//! of at most [`MAX_SUBSTEP_M`]. The truncation error is `O(dx^4)`: with 2 m sub-steps it is
//! far below a micrometre on the pools of this crate (the test against an independent
//! quadrature of `dx/dh` shows it), so the 1 mm acceptance is met with a wide margin.

use crate::error::{positive, CanalError};
use crate::section::Reach;

/// Largest Runge-Kutta sub-step, metres.
pub const MAX_SUBSTEP_M: f64 = 2.0;

/// A steady depth profile at nodes from the upstream end (`x = 0`) to the downstream end.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SteadyProfile {
    /// Node positions, metres from the upstream end.
    pub x_m: Vec<f64>,
    /// Depth at each node, metres.
    pub depth_m: Vec<f64>,
    /// The flow, m3/s.
    pub flow_m3s: f64,
    /// Normal depth, metres (`None` when the bed does not fall).
    pub normal_depth_m: Option<f64>,
    /// Critical depth, metres.
    pub critical_depth_m: f64,
}

/// Number of equal cells of at most `dx_m` covering `length_m` (at least 1).
pub fn cells_for(length_m: f64, dx_m: f64) -> usize {
    ((length_m / dx_m) * (1.0 - 1e-12)).ceil().max(1.0) as usize
}

/// The most cells a pool is cut into: 10^6 cells of a Preissmann or backwater grid is 1 m
/// steps over 1000 km, far beyond what a canal needs, and keeps the memory of a run bounded.
pub const MAX_CELLS: usize = 1_000_000;

/// [`cells_for`], refused beyond [`MAX_CELLS`] (a `dx_m` of 5e-324 m would ask for more cells
/// than memory holds).
pub fn checked_cells(length_m: f64, dx_m: f64) -> Result<usize, CanalError> {
    let cells = (length_m / dx_m).ceil();
    if !(cells.is_finite() && cells <= MAX_CELLS as f64) {
        return Err(CanalError::InvalidParameter {
            name: "dx_m".into(),
            value: dx_m,
            reason: format!(
                "cuts a {length_m} m pool into {cells:.3e} cells; at most {MAX_CELLS} are \
                 allowed: give a step of at least {:.3e} m",
                length_m / MAX_CELLS as f64
            ),
        });
    }
    Ok(cells_for(length_m, dx_m))
}

/// The depth slope `dh/dx = (S_b - S_f)/(1 - F^2)`, or an error when the flow is not
/// subcritical or the depth not positive.
pub fn depth_slope(
    reach: &Reach,
    flow_m3s: f64,
    depth_m: f64,
    x_m: f64,
) -> Result<f64, CanalError> {
    if !(depth_m.is_finite() && depth_m > 0.0) {
        return Err(CanalError::Dry {
            location: format!("x = {x_m:.1} m"),
            time_s: 0.0,
            depth_m,
        });
    }
    let f = reach.section.froude(flow_m3s, depth_m);
    if f >= 1.0 {
        return Err(CanalError::NotSubcritical {
            location: format!("x = {x_m:.1} m of the steady profile"),
            depth_m,
            flow_m3s,
            froude: f,
        });
    }
    Ok((reach.bed_slope - reach.friction_slope(flow_m3s, depth_m)) / (1.0 - f * f))
}

/// The backwater profile of `reach` at flow `flow_m3s` from the downstream depth
/// `downstream_depth_m`, at the nodes of `cells_for(L, dx_m)` equal cells.
///
/// Errors: [`CanalError::InvalidParameter`] for a flow, depth or `dx_m` that is not > 0;
/// [`CanalError::NotSubcritical`] when the profile reaches critical depth (the downstream
/// depth is too low for this flow: the pool would choke); [`CanalError::Dry`].
///
/// ```
/// use canalid_canal::{steady::backwater, Reach, Section};
/// let reach = Reach::new(7000.0, Section::trapezoid(7.0, 1.5)?, 1e-4, 0.02)?;
/// let p = backwater(&reach, 2.7, 2.1, 100.0)?;
/// assert_eq!(p.x_m.len(), 71);
/// assert_eq!(*p.depth_m.last().unwrap(), 2.1);
/// // Under backwater the surface is nearly level: upstream, the depth is 2.1 m less the bed
/// // drop S_b L = 0.7 m, plus the 5 cm the friction adds.
/// assert!((p.depth_m[0] - 1.454).abs() < 1e-3);
/// # Ok::<(), canalid_canal::CanalError>(())
/// ```
pub fn backwater(
    reach: &Reach,
    flow_m3s: f64,
    downstream_depth_m: f64,
    dx_m: f64,
) -> Result<SteadyProfile, CanalError> {
    reach.validate()?;
    positive("flow_m3s", flow_m3s)?;
    positive("downstream_depth_m", downstream_depth_m)?;
    positive("dx_m", dx_m)?;
    let n = checked_cells(reach.length_m, dx_m)?;
    let cell = reach.length_m / n as f64;
    let sub = (cell / MAX_SUBSTEP_M).ceil().max(1.0) as usize;
    let hstep = cell / sub as f64;
    let mut depth = vec![0.0; n + 1];
    depth[n] = downstream_depth_m;
    // Check the downstream end itself.
    depth_slope(reach, flow_m3s, downstream_depth_m, reach.length_m)?;
    let mut h = downstream_depth_m;
    for j in (0..n).rev() {
        for s in 0..sub {
            // Integrate towards x decreasing: x -> x - hstep.
            let x = (j + 1) as f64 * cell - s as f64 * hstep;
            let k1 = depth_slope(reach, flow_m3s, h, x)?;
            let k2 = depth_slope(reach, flow_m3s, h - 0.5 * hstep * k1, x - 0.5 * hstep)?;
            let k3 = depth_slope(reach, flow_m3s, h - 0.5 * hstep * k2, x - 0.5 * hstep)?;
            let k4 = depth_slope(reach, flow_m3s, h - hstep * k3, x - hstep)?;
            h -= hstep * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
        }
        depth_slope(reach, flow_m3s, h, j as f64 * cell)?;
        depth[j] = h;
    }
    Ok(SteadyProfile {
        x_m: (0..=n).map(|j| j as f64 * cell).collect(),
        depth_m: depth,
        flow_m3s,
        normal_depth_m: reach.normal_depth_m(flow_m3s).ok(),
        critical_depth_m: reach.critical_depth_m(flow_m3s)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::section::Section;

    /// Independent oracle: the distance over which the depth changes from `h_x` (downstream)
    /// to `h` (upstream) is the integral `L - x(h) = -int_{h_x}^{h} (1 - F^2)/(S_b - S_f) dh`
    /// (the "direct integration" method of Chow, *Open-Channel Hydraulics*, ch. 10). The
    /// integrand has a pole at normal depth, so it is integrated in `u = ln|y - y_n|`
    /// (`dy = (y - y_n) du`, a smooth integrand) by composite 5-point Gauss-Legendre
    /// quadrature on 400 panels. It integrates over depth, not distance, and shares no code
    /// with the Runge-Kutta profile.
    fn distance_upstream(reach: &Reach, q: f64, h_x: f64, h: f64) -> f64 {
        const X: [f64; 5] = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        const W: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        let yn = reach.normal_depth_m(q).unwrap();
        let sigma = (h_x - yn).signum();
        let g = |u: f64| {
            let y = yn + sigma * u.exp();
            let a = reach.section.area_m2(y);
            let t = reach.section.top_width_m(y);
            let p = reach.section.wetted_perimeter_m(y);
            let r = a / p;
            let f2 = q * q * t / (9.81 * a * a * a);
            let sf = reach.manning_n.powi(2) * q * q / (a * a * r.powf(4.0 / 3.0));
            (1.0 - f2) / (reach.bed_slope - sf) * sigma * u.exp()
        };
        let (u0, u1) = ((sigma * (h_x - yn)).ln(), (sigma * (h - yn)).ln());
        let panels = 400;
        let w = (u1 - u0) / panels as f64;
        let mut s = 0.0;
        for k in 0..panels {
            let mid = u0 + (k as f64 + 0.5) * w;
            for (xi, wi) in X.iter().zip(W) {
                s += wi * g(mid + 0.5 * w * xi) * 0.5 * w;
            }
        }
        -s
    }

    fn check_against_quadrature(reach: Reach, q: f64, h_x: f64) {
        let p = backwater(&reach, q, h_x, 100.0).unwrap();
        let l = reach.length_m;
        let yn = p.normal_depth_m.unwrap();
        let mut worst = 0.0f64;
        for (x, h) in p.x_m.iter().zip(&p.depth_m) {
            if (h - yn).abs() < 1e-7 {
                // Joined normal depth (to 0.1 um): the exact profile lies between y_n and h.
                continue;
            }
            // The quadrature places depth h at distance d upstream of the end; the depth
            // error at x is the position error times the surface slope there.
            let d = distance_upstream(&reach, q, h_x, *h);
            let slope = depth_slope(&reach, q, *h, *x).unwrap();
            worst = worst.max(((l - x) - d).abs() * slope.abs());
        }
        // Acceptance: 1 mm. The measured agreement is far tighter (see the second bound).
        eprintln!("Q {q}, h_x {h_x}: worst depth error {worst:.2e} m");
        assert!(worst < 1e-3, "worst depth error {worst} m");
        assert!(worst < 1e-7, "worst depth error {worst} m");
    }

    #[test]
    fn m1_profiles_agree_with_direct_integration() {
        // Corning pool 1 at both tabulated flows, target depth 2.1 m (flat, deep backwater).
        let c1 = Reach::new(7000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap();
        check_against_quadrature(c1, 2.7, 2.1);
        check_against_quadrature(c1, 11.0, 2.1);
        // WM pool 2 (steep, 1.2 km, 0.9 m target): the profile joins normal depth upstream.
        let wm2 = Reach::new(1200.0, Section::trapezoid(1.0, 1.5).unwrap(), 2e-3, 0.014).unwrap();
        check_against_quadrature(wm2, 1.8, 0.9);
        // A rectangular laboratory flume.
        let lab = Reach::new(5.0, Section::rectangle(0.08).unwrap(), 1e-3, 0.01).unwrap();
        let p = backwater(&lab, 0.0015, 0.2, 0.1).unwrap();
        assert_eq!(p.x_m.len(), 51);
    }

    #[test]
    fn m2_drawdown_agrees_too() {
        // Downstream depth below normal: the surface falls towards the end (M2).
        let c1 = Reach::new(3000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap();
        let yn = c1.normal_depth_m(11.0).unwrap();
        let p = backwater(&c1, 11.0, yn - 0.3, 100.0).unwrap();
        assert!(p.depth_m.windows(2).all(|w| w[0] > w[1]));
        check_against_quadrature(c1, 11.0, yn - 0.3);
    }

    #[test]
    fn uniform_flow_is_a_flat_profile() {
        let c1 = Reach::new(7000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap();
        let yn = c1.normal_depth_m(11.0).unwrap();
        let p = backwater(&c1, 11.0, yn, 100.0).unwrap();
        for h in &p.depth_m {
            assert!((h - yn).abs() < 1e-9);
        }
    }

    #[test]
    fn choking_is_an_error_not_a_number() {
        // A tiny downstream depth on a flat bed reaches critical flow: error.
        let c1 = Reach::new(7000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap();
        let yc = c1.critical_depth_m(11.0).unwrap();
        assert!(matches!(
            backwater(&c1, 11.0, yc * 0.9, 100.0),
            Err(CanalError::NotSubcritical { .. })
        ));
        // Just above critical depth the M2 profile moves away from it upstream: fine.
        assert!(backwater(&c1, 11.0, yc * 1.02, 100.0).is_ok());
        assert!(backwater(&c1, -1.0, 2.0, 100.0).is_err());
        assert!(backwater(&c1, 1.0, 2.0, 0.0).is_err());
    }
}
