//! Steady gradually varied flow: the backwater profile of a pool.
//!
//! With a constant flow `Q`, the depth along a prismatic reach obeys
//!
//! ```text
//! dh/dx = (S_b - S_f(h)) / (1 - F(h)^2),   S_f = n^2 Q^2 / (A^2 R^(4/3)),   F^2 = Q^2 T / (g A^3)
//! ```
//!
//! Subcritical flow is controlled from downstream, so the profile is integrated upstream from
//! the downstream depth `h(L)` in the distance `s = L - x`, by the embedded Runge-Kutta pair
//! of Dormand and Prince (1980, *J. Comput. Appl. Math.* 6(1):19-26; the RK5(4)7M
//! coefficients, as in Hairer, Nørsett and Wanner, *Solving Ordinary Differential Equations
//! I*, 2nd ed., sec. II.5, Table 5.2) with local error control: a step is accepted when the
//! difference of the fifth- and fourth-order depths is within [`DEPTH_TOLERANCE_M`], and the
//! next step is `0.9 (tol / err)^(1/5)` times the last (Hairer et al., eq. II.4.13), within a
//! factor 0.2 to 5 and at most [`MAX_SUBSTEP_M`].
//!
//! **Near critical depth** the slope `dh/dx` grows without bound (`1 - F^2 -> 0`): a fixed
//! step jumps onto a wrong profile there (with 2 m steps, a downstream depth 1 mm above
//! critical gave a profile 2 cm too deep upstream, above normal depth on an M2 curve, which
//! is impossible). The step control shortens the steps to what the curvature needs. A
//! downstream depth *at* critical depth (a free overfall) is the singular point itself: there
//! `1 - F^2 ~ c1 (h - y_c)` and `S_b - S_f ~ c0`, so `(h - y_c)^2 ~ 2 (c0 / c1) (x - L)` and the
//! profile leaves it as a square root; the integration starts from that expansion a short
//! distance upstream ([`CRITICAL_START_M`]). A downstream depth below critical is not
//! subcritical flow and is refused.

use crate::error::{positive, CanalError};
use crate::section::Reach;

/// Largest Runge-Kutta sub-step, metres.
pub const MAX_SUBSTEP_M: f64 = 2.0;

/// Local error allowed per step of the adaptive integration, metres of depth: 1e-10 m, so that
/// a profile of 10^4 steps stays within a micrometre (the errors add at most linearly).
pub const DEPTH_TOLERANCE_M: f64 = 1e-10;

/// Distance upstream of the downstream end at which a profile starting at critical depth is
/// taken up from its square-root expansion (module docs), metres: the expansion's error is
/// `O(d)` in depth relative to `O(d^(1/2))` for its leading term, below 1e-4 m at 1 mm.
pub const CRITICAL_START_M: f64 = 1e-3;

/// The most steps of the adaptive integration over one pool: a smooth profile needs tens to
/// hundreds; 10^7 bounds the work on any input.
pub const MAX_STEPS: usize = 10_000_000;

/// Relative distance to critical depth below which a downstream depth is taken as critical
/// (`|h - y_c| <= 1e-9 y_c`, the precision of the critical depth's own root).
const AT_CRITICAL: f64 = 1e-9;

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
    let l = reach.length_m;
    let yc = reach.critical_depth_m(flow_m3s)?;
    let mut depth = vec![0.0; n + 1];
    depth[n] = downstream_depth_m;
    // dh/ds with s = L - x, the distance upstream.
    let slope = |h: f64, s: f64| depth_slope(reach, flow_m3s, h, l - s).map(|d| -d);
    let (mut s, mut h) = if (downstream_depth_m - yc).abs() <= AT_CRITICAL * yc {
        // At critical depth: leave the singular point by its square-root expansion.
        critical_start(reach, flow_m3s, yc, (0.5 * cell).min(CRITICAL_START_M))?
    } else {
        // Check the downstream end itself (below critical: an error).
        slope(downstream_depth_m, 0.0)?;
        (0.0, downstream_depth_m)
    };
    let mut step = MAX_SUBSTEP_M.min(cell);
    let mut steps = 0usize;
    for j in (0..n).rev() {
        let s_node = l - j as f64 * cell;
        while s < s_node {
            steps += 1;
            if steps > MAX_STEPS {
                return Err(CanalError::InvalidParameter {
                    name: "downstream_depth_m".into(),
                    value: downstream_depth_m,
                    reason: format!(
                        "the backwater profile needs more than {MAX_STEPS} steps at                          x = {:.1} m: the depth there ({h:.6} m) is too close to critical                          ({yc:.6} m)",
                        l - s
                    ),
                });
            }
            let last = s_node - s <= step * (1.0 + 1e-12);
            let hs = if last { s_node - s } else { step };
            match dormand_prince(&slope, s, h, hs) {
                Ok((h5, err)) if err <= DEPTH_TOLERANCE_M => {
                    s = if last { s_node } else { s + hs };
                    h = h5;
                    step = grow(hs, err).min(MAX_SUBSTEP_M);
                }
                Ok((_, err)) => step = hs * shrink(err),
                // A trial stage beyond critical depth: the step was too long to tell;
                // shorten it (down to the bound of the step count).
                Err(_) if hs > 1e-9 * l.max(1.0) => step = 0.25 * hs,
                Err(e) => return Err(e),
            }
        }
        slope(h, s_node)?;
        depth[j] = h;
    }
    Ok(SteadyProfile {
        x_m: (0..=n).map(|j| j as f64 * cell).collect(),
        depth_m: depth,
        flow_m3s,
        normal_depth_m: reach.normal_depth_m(flow_m3s).ok(),
        critical_depth_m: yc,
    })
}

/// Step factor after an accepted step with local error `err` (Hairer et al., eq. II.4.13,
/// safety 0.9, at most 5 times longer).
fn grow(step: f64, err: f64) -> f64 {
    let f = if err > 0.0 {
        0.9 * (DEPTH_TOLERANCE_M / err).powf(0.2)
    } else {
        5.0
    };
    step * f.clamp(1.0, 5.0)
}

/// Step factor after a rejected step (at least 5 times shorter at worst).
fn shrink(err: f64) -> f64 {
    if err.is_finite() {
        (0.9 * (DEPTH_TOLERANCE_M / err).powf(0.2)).clamp(0.2, 0.9)
    } else {
        0.2
    }
}

/// One Dormand-Prince RK5(4) step of `dh/ds = f(h, s)` from `(s, h)` over `hs`: the
/// fifth-order depth and the estimate of its local error, `|h5 - h4|`.
fn dormand_prince(
    f: &dyn Fn(f64, f64) -> Result<f64, CanalError>,
    s: f64,
    h: f64,
    hs: f64,
) -> Result<(f64, f64), CanalError> {
    // Hairer, Nørsett and Wanner, Table 5.2 (the coefficients as exact fractions).
    const C: [f64; 6] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 6] = [
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    // b (fifth order) is the last row of A; e = b - b^ (fourth order), with k7 = f(h5).
    const E: [f64; 7] = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
    let mut k = [0.0f64; 7];
    k[0] = f(h, s)?;
    for i in 0..6 {
        let hi = h + hs * (0..=i).map(|j| A[i][j] * k[j]).sum::<f64>();
        k[i + 1] = f(hi, s + C[i] * hs)?;
    }
    let h5 = h + hs * (0..6).map(|j| A[5][j] * k[j]).sum::<f64>();
    let err = (hs * (0..7).map(|j| E[j] * k[j]).sum::<f64>()).abs();
    Ok((h5, err))
}

/// The depth at distance `d` upstream of a downstream end at critical depth `yc`, from the
/// square-root expansion of the module docs; `(d, h)`.
fn critical_start(reach: &Reach, flow_m3s: f64, yc: f64, d: f64) -> Result<(f64, f64), CanalError> {
    let x = reach.length_m;
    // 1 - F^2 ~ c1 (h - yc): c1 = -d(F^2)/dh at yc, by a central difference over 1e-6 yc.
    let e = 1e-6 * yc;
    let f2 = |h: f64| reach.section.froude(flow_m3s, h).powi(2);
    let c1 = -(f2(yc + e) - f2(yc - e)) / (2.0 * e);
    let c0 = reach.bed_slope - reach.friction_slope(flow_m3s, yc);
    // Upstream of the end (s = L - x > 0), the depth rises when c0 < 0 (S_f > S_b: the M2,
    // H2 or A2 drawdown to an overfall); otherwise the flow upstream would be supercritical.
    if !(c1 > 0.0 && c0 < 0.0) {
        return Err(CanalError::NotSubcritical {
            location: format!("x = {x:.1} m (the downstream end, at critical depth)"),
            depth_m: yc,
            flow_m3s,
            froude: 1.0,
        });
    }
    Ok((d, yc + (2.0 * (-c0) / c1 * d).sqrt()))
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
    fn near_critical_depth_the_step_control_keeps_to_the_profile() {
        // Issue 12's reproducer: a rectangular channel 5 m wide, n 0.014, S_b 5e-4, 10 m3/s
        // (y_c = 0.7415 m, y_n = 1.3619 m) over 2 km; the downstream depth 1 and 2 mm above
        // critical depth. Fixed 2 m RK4 steps gave 1.3644 m upstream for +1 mm, above normal
        // depth on an M2 curve; an independent pure-Python RK4 on 1e-5 m to 0.5 m steps gives
        // 1.344365 m for both. The quadrature of `dx/dh` (smooth at y_c) is the oracle here.
        let r = Reach::new(2000.0, Section::rectangle(5.0).unwrap(), 5e-4, 0.014).unwrap();
        let yc = r.critical_depth_m(10.0).unwrap();
        let yn = r.normal_depth_m(10.0).unwrap();
        for dy in [1e-3, 2e-3, 1e-5] {
            let p = backwater(&r, 10.0, yc + dy, 50.0).unwrap();
            // M2: between critical and normal depth, rising upstream.
            assert!(p.depth_m.iter().all(|h| *h > yc && *h < yn), "{dy}");
            assert!(p.depth_m.windows(2).all(|w| w[0] > w[1]), "{dy}");
            assert!(
                (p.depth_m[0] - 1.344365).abs() < 2e-6,
                "{dy}: {}",
                p.depth_m[0]
            );
            check_against_quadrature(r, 10.0, yc + dy);
        }
        // At critical depth itself (a free overfall): the square-root start, then the same
        // profile within the expansion's error.
        let p = backwater(&r, 10.0, yc, 50.0).unwrap();
        assert_eq!(*p.depth_m.last().unwrap(), yc);
        assert!((p.depth_m[0] - 1.344365).abs() < 2e-6, "{}", p.depth_m[0]);
        for (x, h) in p.x_m.iter().zip(&p.depth_m).take(p.x_m.len() - 1) {
            let d = distance_upstream(&r, 10.0, yc, *h);
            let slope = depth_slope(&r, 10.0, *h, *x).unwrap();
            // 1e-4 m: the bound on the expansion's error at the first step (CRITICAL_START_M).
            assert!(((2000.0 - x) - d).abs() * slope.abs() < 1e-4, "x {x}");
        }
        // Below critical: not subcritical flow at the end.
        assert!(matches!(
            backwater(&r, 10.0, yc - 1e-3, 50.0),
            Err(CanalError::NotSubcritical { .. })
        ));
        // A steep bed (y_n < y_c) under a high downstream level: the S1 profile falls
        // towards critical depth upstream and chokes there: an error, in bounded work.
        let steep = Reach::new(2000.0, Section::rectangle(5.0).unwrap(), 2e-2, 0.014).unwrap();
        assert!(matches!(
            backwater(&steep, 10.0, yc + 0.3, 50.0),
            Err(CanalError::NotSubcritical { .. })
        ));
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
