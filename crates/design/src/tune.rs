//! PI tuning by the phase-margin condition at a crossover frequency (paper 001, eqs. 15–16)
//! and the sweep of the crossover for the least settling time (Fig. 10).
//!
//! # The condition
//!
//! For `C(s) = K_p + K_i/s` and any plant `G` (integer or fractional, with delay), asking
//! that `w_c` be a gain crossover with phase margin `phi_m`,
//!
//! ```text
//! G(j w_c) (K_p + K_i/(j w_c)) = e^{j(-pi + phi_m)}      (eq. 15)
//! ```
//!
//! is one complex equation for two real unknowns, solved in closed form:
//! `c = e^{j(-pi + phi_m)}/G(j w_c)`, `K_p = Re c`, `K_i = -w_c Im c`. Only `K_p >= 0`,
//! `K_i > 0` are accepted. The condition makes `w_c` *a* gain crossover with that margin;
//! it does not make the loop stable, which is checked separately (Nyquist count) at every
//! point of the sweep.
//!
//! # The sweep
//!
//! At each `w_c` of a grid: the PI of the condition, the stability of the loop, and the
//! closed-loop unit step ([`crate::closed_loop`], one run at the step `t_end/1000` with the
//! horizon `t_end = 6 (tau + 2 pi/w_c)`, doubled up to three times until the response has
//! settled), whose settling time for the band is recorded. The optimum is the grid point of
//! least settling time; it is then simulated again with the step-halving check and a step of
//! `t_end/2000`.
//!
//! # Refinement
//!
//! [`refine_tune_pi`] searches between the grid points next to the optimum: the settling
//! time jumps where an extreme of the response crosses the band edge and the optimum sits
//! next to such a jump, so the jump is bracketed by bisection on the band-edge crossings and
//! only the smooth pieces are searched by golden section (method in its docs).

use crate::closed_loop::{loop_metrics, LoopPlant};
use crate::metrics::{step_metrics, StepMetrics};
use crate::DesignError;
use canalid_lti::continuous::Tf;
use num_complex::Complex64;
use serde::Serialize;

/// A PI controller `K_p + K_i/s` designed at the crossover `w_c`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pi {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// The crossover it was designed for (rad/s).
    pub wc: f64,
}

impl Pi {
    /// The controller as a transfer function `(K_p s + K_i)/s`.
    ///
    /// # Panics
    /// When `kp` or `ki` is not finite: every `Pi` this crate returns has finite gains
    /// ([`pi_at_crossover`] refuses the others), so only a `Pi` built by hand with NaN or an
    /// infinity can panic here; use [`pi_tf`] to get an error instead.
    pub fn tf(&self) -> Tf {
        pi_tf(self.kp, self.ki).expect("a PI with finite gains is a valid model")
    }
}

/// `(K_p s + K_i)/s`.
///
/// Errors: [`DesignError::InvalidArgument`] when a gain is not finite.
pub fn pi_tf(kp: f64, ki: f64) -> Result<Tf, DesignError> {
    for (name, value) in [("kp", kp), ("ki", ki)] {
        if !value.is_finite() {
            return Err(DesignError::InvalidArgument {
                name,
                value,
                reason: "a PI gain must be a finite number".into(),
            });
        }
    }
    Ok(Tf::from_pairs(&[(ki, 0.0), (kp, 1.0)], &[(1.0, 1.0)], 0.0)?)
}

/// The PI that gives the phase margin `phase_margin_deg` at the gain crossover `wc`
/// (closed form, see the module docs).
pub fn pi_at_crossover<P: LoopPlant + ?Sized>(
    g: &P,
    wc: f64,
    phase_margin_deg: f64,
) -> Result<Pi, DesignError> {
    if !(wc.is_finite() && wc > 0.0) {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: "the crossover frequency must be a positive number of rad/s".into(),
        });
    }
    if !(phase_margin_deg.is_finite() && phase_margin_deg > 0.0 && phase_margin_deg < 180.0) {
        return Err(DesignError::InvalidArgument {
            name: "phase margin",
            value: phase_margin_deg,
            reason: "between 0 and 180 degrees".into(),
        });
    }
    let target = Complex64::from_polar(1.0, -std::f64::consts::PI + phase_margin_deg.to_radians());
    let gj = g.eval_jw(wc);
    if gj.norm() == 0.0 || !gj.norm().is_finite() {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: format!("the plant's response there is {gj}"),
        });
    }
    let c = target / gj;
    let (kp, ki) = (c.re, -wc * c.im);
    if !(kp.is_finite() && ki.is_finite()) {
        // A plant gain near the smallest floats (1e-200) makes the PI gains overflow.
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: format!(
                "the plant's gain there, {:.3e}, needs a PI gain beyond the largest number (Kp = {kp}, Ki = {ki}); rescale the plant's units",
                gj.norm()
            ),
        });
    }
    if kp < 0.0 || ki <= 0.0 {
        return Err(DesignError::InfeasiblePi {
            wc,
            phase_margin_deg,
            kp,
            ki,
        });
    }
    Ok(Pi { kp, ki, wc })
}

/// What happened at one crossover of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PointStatus {
    /// Simulated and settled.
    Ok,
    /// No PI with `K_p >= 0`, `K_i > 0` satisfies the condition.
    Infeasible,
    /// The loop is unstable (or its stability could not be decided).
    Unstable,
    /// Not settled within the longest horizon tried.
    NotSettled,
}

/// One point of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Crossover (rad/s).
    pub wc: f64,
    /// Proportional gain (NaN when infeasible).
    pub kp: f64,
    /// Integral gain (NaN when infeasible).
    pub ki: f64,
    /// Outcome.
    pub status: PointStatus,
    /// Settling time for the band (s), when settled.
    pub settling_time_s: Option<f64>,
    /// Peak of the response, when simulated and stable.
    pub peak: Option<f64>,
    /// True when the values come from the accurate re-simulation (the best points).
    pub refined: bool,
}

impl SweepPoint {
    /// The point of a crossover where no PI meets the condition.
    pub fn infeasible(wc: f64) -> SweepPoint {
        SweepPoint {
            wc,
            kp: f64::NAN,
            ki: f64::NAN,
            status: PointStatus::Infeasible,
            settling_time_s: None,
            peak: None,
            refined: false,
        }
    }
}

/// How many of the best grid points are simulated again accurately.
pub const REFINED: usize = 8;

/// The result of [`tune_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct Tuning {
    /// The optimum on the grid.
    pub best: Pi,
    /// Its metrics, re-simulated with the step-halving check.
    pub metrics: StepMetrics,
    /// The step-halving error estimate of the optimum's response.
    pub error_estimate: f64,
    /// Every grid point.
    pub sweep: Vec<SweepPoint>,
    /// Horizon of the optimum's accurate simulation (s); its step is `horizon_s/2000`
    /// (the refinement between grid points simulates every candidate with the same pair).
    pub horizon_s: f64,
}

pub(crate) fn horizon<P: LoopPlant + ?Sized>(g: &P, wc: f64) -> f64 {
    3.0 * (g.max_delay() + 2.0 * std::f64::consts::PI / wc)
}

/// Simulates the loop of one PI for the settling time, doubling the horizon up to 3 times.
pub(crate) fn evaluate<P: LoopPlant + ?Sized>(
    g: &P,
    pi: &Pi,
    band: f64,
) -> (PointStatus, Option<StepMetrics>) {
    if g.loop_stable(&pi.tf()).is_err() {
        return (PointStatus::Unstable, None);
    }
    evaluate_checked(g, pi, band)
}

/// [`evaluate`] for a loop whose stability the caller has counted (the robust search counts
/// it with the margins of every member).
pub(crate) fn evaluate_checked<P: LoopPlant + ?Sized>(
    g: &P,
    pi: &Pi,
    band: f64,
) -> (PointStatus, Option<StepMetrics>) {
    settle_checked(g, &pi.tf(), pi.wc, band)
}

/// The settling of the loop of any controller `c` designed for the crossover `wc` (rad/s),
/// its stability counted by the caller: one run at `t_end/1000` from the horizon
/// `3 (tau + 2 pi/w_c)`, doubled up to 3 times until the step settles. Shared by the PI and
/// the PID sweeps.
pub(crate) fn settle_checked<P: LoopPlant + ?Sized>(
    g: &P,
    c: &Tf,
    wc: f64,
    band: f64,
) -> (PointStatus, Option<StepMetrics>) {
    let mut t_end = horizon(g, wc);
    for _ in 0..4 {
        let dt = t_end / 1000.0;
        let r = match g.loop_step_once(c, t_end, dt, false) {
            Ok(r) => r,
            Err(_) => return (PointStatus::Unstable, None),
        };
        if let Ok(m) = step_metrics(&r.t, &r.y, 0.0, r.final_value, band, None) {
            if m.settling_time_s.is_some() {
                return (PointStatus::Ok, Some(m));
            }
        }
        t_end *= 2.0;
    }
    (PointStatus::NotSettled, None)
}

/// The arguments every crossover sweep checks: a non-empty grid `wcs` and a settling `band`
/// in `(0, 1)`.
pub(crate) fn check_sweep(wcs: &[f64], band: f64) -> Result<(), DesignError> {
    if wcs.is_empty() {
        return Err(DesignError::InvalidArgument {
            name: "wc grid",
            value: 0.0,
            reason: "no crossover frequencies to sweep".into(),
        });
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(DesignError::InvalidArgument {
            name: "band",
            value: band,
            reason: "a fraction of the step size in (0, 1), e.g. 0.05".into(),
        });
    }
    Ok(())
}

/// The sweep of `wcs` (rad/s) with the phase margin `phase_margin_deg` and the settling
/// `band`, and its optimum (least settling time).
pub fn tune_pi<P: LoopPlant + ?Sized>(
    g: &P,
    phase_margin_deg: f64,
    band: f64,
    wcs: &[f64],
) -> Result<Tuning, DesignError> {
    check_sweep(wcs, band)?;
    let mut sweep = Vec::with_capacity(wcs.len());
    for &wc in wcs {
        let pi = match pi_at_crossover(g, wc, phase_margin_deg) {
            Ok(p) => p,
            Err(DesignError::InfeasiblePi { .. }) => {
                sweep.push(SweepPoint::infeasible(wc));
                continue;
            }
            Err(e) => return Err(e),
        };
        let (status, m) = evaluate(g, &pi, band);
        let ts = m.as_ref().and_then(|m| m.settling_time_s);
        sweep.push(SweepPoint {
            wc,
            kp: pi.kp,
            ki: pi.ki,
            status,
            settling_time_s: ts,
            peak: m.map(|m| m.peak),
            refined: false,
        });
    }
    if sweep.iter().all(|p| p.settling_time_s.is_none()) {
        return Err(DesignError::InvalidArgument {
            name: "wc grid",
            value: wcs.len() as f64,
            reason: "no crossover of the grid gives a stable loop that settles".into(),
        });
    }
    // The least settling time sits where an extreme of the response just stays inside the
    // band, so a small simulation error can move a point across the jump: the best
    // REFINED points are simulated again accurately (step t_end/2000 and its half) and the
    // optimum is chosen among those values, which replace the sweep's.
    let mut order: Vec<usize> = (0..sweep.len())
        .filter(|&i| sweep[i].settling_time_s.is_some())
        .collect();
    order.sort_by(|&a, &b| {
        sweep[a]
            .settling_time_s
            .partial_cmp(&sweep[b].settling_time_s)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut chosen: Option<(f64, usize, StepMetrics, f64, f64)> = None;
    for &i in order.iter().take(REFINED) {
        let p = &sweep[i];
        let pi = Pi {
            kp: p.kp,
            ki: p.ki,
            wc: p.wc,
        };
        let t_end = horizon(g, pi.wc).max(3.0 * p.settling_time_s.unwrap_or(0.0));
        let (r, m) = loop_metrics(g, &pi.tf(), t_end, t_end / 2000.0, band)?;
        let Some(ts) = m.settling_time_s else {
            continue;
        };
        sweep[i].settling_time_s = Some(ts);
        sweep[i].peak = Some(m.peak);
        sweep[i].refined = true;
        if chosen.as_ref().is_none_or(|c| ts < c.0) {
            chosen = Some((ts, i, m, r.error_estimate, t_end));
        }
    }
    let (_, i, metrics, error_estimate, horizon_s) =
        chosen.ok_or(DesignError::InvalidArgument {
            name: "wc grid",
            value: wcs.len() as f64,
            reason: "no crossover of the grid settles when simulated accurately".into(),
        })?;
    let pi = Pi {
        kp: sweep[i].kp,
        ki: sweep[i].ki,
        wc: sweep[i].wc,
    };
    Ok(Tuning {
        best: pi,
        metrics,
        error_estimate,
        sweep,
        horizon_s,
    })
}

/// Options of the refinement between grid points ([`refine_tune_pi`],
/// [`crate::robust::refine_robust_pi`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RefineOptions {
    /// Tolerance on each coordinate, relative to its value at the grid optimum: jumps are
    /// located and golden sections stopped to `relative_tolerance * |x*|`.
    pub relative_tolerance: f64,
    /// Intervals of the local scan across the refinement interval.
    pub scan_intervals: usize,
}

impl Default for RefineOptions {
    /// `relative_tolerance = 1e-6` (1e-6 × 0.56 rad/s for paper 001's eq. 17; 1.4e-10 rad/s
    /// at a canal's 1.4e-4 rad/s), `scan_intervals = 20`.
    fn default() -> Self {
        RefineOptions {
            relative_tolerance: 1e-6,
            scan_intervals: 20,
        }
    }
}

impl RefineOptions {
    pub(crate) fn check(&self) -> Result<(), DesignError> {
        let r = self.relative_tolerance;
        if !(r.is_finite() && (1e-12..=1e-2).contains(&r)) {
            return Err(DesignError::InvalidArgument {
                name: "refinement tolerance",
                value: r,
                reason: "a relative tolerance between 1e-12 and 1e-2, e.g. 1e-6".into(),
            });
        }
        if !(2..=1000).contains(&self.scan_intervals) {
            return Err(DesignError::InvalidArgument {
                name: "scan intervals",
                value: self.scan_intervals as f64,
                reason: "between 2 and 1000".into(),
            });
        }
        Ok(())
    }
}

/// One evaluation of the objective on a line of the refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Probe {
    /// The objective (a settling time, or the worst over a set); infinite when the point is
    /// not a candidate (infeasible, unstable, outside the margins, not settled).
    pub value: f64,
    /// The smooth piece of the objective the point lies on: the member that sets the
    /// objective and the number of band-edge crossings of its response (`None`: not a
    /// candidate). Within a piece the objective is smooth; between pieces it jumps (an
    /// extreme of the response crosses the band edge) or has a kink (another member
    /// becomes the worst).
    pub piece: Option<(usize, usize)>,
}

/// The best point of [`refine_line`], and the located jump it sits at, if any:
/// `(last x on its piece, first x past the jump)`, at most the tolerance apart.
pub(crate) struct Line {
    pub x: f64,
    pub value: f64,
    pub jump: Option<(f64, f64)>,
}

/// How many times the response `y` (from rest, towards `y_final`) crosses the edges of the
/// settling band: the inequality `|y - y_f| > band |y_f|` of [`crate::metrics`], counted
/// where it changes between consecutive samples.
pub(crate) fn band_crossings(y: &[f64], y_final: f64, band: f64) -> usize {
    let lim = band * y_final.abs();
    let out = |v: f64| (v - y_final).abs() > lim;
    y.windows(2).filter(|w| out(w[0]) != out(w[1])).count()
}

fn probe<F>(f: &mut F, x: f64, seen: &mut Vec<(f64, f64)>) -> Result<Probe, DesignError>
where
    F: FnMut(f64) -> Result<Probe, DesignError>,
{
    let p = f(x)?;
    seen.push((x, p.value));
    Ok(p)
}

/// The least objective on `[lo, hi]` near `x0` (see [`refine_tune_pi`] for the method):
/// a scan of `intervals` equal steps (plus `x0`); on each side of the best scan point,
/// bisection on the location of a change of piece (to `tol`) when its neighbour lies on
/// another piece; golden section (to `tol`, when `golden`) on the smooth part between; the
/// least value of every point evaluated (ties: `x0`, then the first evaluated).
pub(crate) fn refine_line<F>(
    f: &mut F,
    lo: f64,
    hi: f64,
    x0: f64,
    tol: f64,
    intervals: usize,
    golden: bool,
) -> Result<Line, DesignError>
where
    F: FnMut(f64) -> Result<Probe, DesignError>,
{
    let mut seen = Vec::new();
    let p0 = probe(f, x0, &mut seen)?;
    if hi - lo <= tol || (hi - lo).is_nan() {
        return Ok(Line {
            x: x0,
            value: p0.value,
            jump: None,
        });
    }
    let n = intervals.max(2);
    let mut pts = vec![(x0, p0)];
    for k in 0..=n {
        let x = lo + (hi - lo) * k as f64 / n as f64;
        if (x - x0).abs() > 0.5 * tol {
            pts.push((x, probe(f, x, &mut seen)?));
        }
    }
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut k = pts.iter().position(|p| p.0 == x0).unwrap_or(0);
    for (i, p) in pts.iter().enumerate() {
        if p.1.value < pts[k].1.value {
            k = i;
        }
    }
    let (xk, pk) = pts[k];
    let mut jumps = Vec::new();
    let (mut left, mut right) = (xk, xk);
    if pk.value.is_finite() {
        for side in [-1isize, 1] {
            let j = k as isize + side;
            if j < 0 || j as usize >= pts.len() {
                continue;
            }
            let (xj, pj) = pts[j as usize];
            let end = if pj.piece == pk.piece {
                xj
            } else {
                // The piece of xk ends somewhere in (xk, xj): bisection on its end, the
                // side of each midpoint decided by its piece (not by its value, which near
                // the jump differs little from the piece's own trend).
                let (mut a, mut b) = (xk, xj);
                while (b - a).abs() > tol {
                    let m = 0.5 * (a + b);
                    if probe(f, m, &mut seen)?.piece == pk.piece {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                jumps.push((a, b));
                a
            };
            if side < 0 {
                left = end;
            } else {
                right = end;
            }
        }
    }
    // When the best point so far is a bisection's end, the piece decreases towards its jump
    // through every bisection point kept on it: no interior minimum is left to look for.
    let best_so_far = seen
        .iter()
        .copied()
        .fold(seen[0], |best, p| if p.1 < best.1 { p } else { best });
    let at_jump = jumps.iter().any(|&(a, _)| a == best_so_far.0);
    if golden && !at_jump && right - left > tol {
        // Golden section for an interior minimum of the smooth piece; every point is kept
        // in `seen`, from which the best is read below.
        canalid_lti::numerics::golden_section_min(left, right, tol, 200, |x| {
            probe(f, x, &mut seen).map(|p| p.value)
        })?;
    }
    let (x, value) = seen
        .iter()
        .copied()
        .fold(seen[0], |best, p| if p.1 < best.1 { p } else { best });
    let jump = jumps.into_iter().find(|&(a, _)| (x - a).abs() <= tol);
    Ok(Line { x, value, jump })
}

/// A point simulated by the refinement of [`refine_tune_pi`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RefinePoint {
    /// Crossover (rad/s).
    pub wc: f64,
    /// Proportional gain (NaN when infeasible).
    pub kp: f64,
    /// Integral gain (NaN when infeasible).
    pub ki: f64,
    /// Settling time (s); `None` when infeasible, unstable or not settled.
    pub settling_time_s: Option<f64>,
    /// Peak of the response, when settled.
    pub peak: Option<f64>,
    /// Crossings of the band edges by the response (the piece of the settling time).
    pub band_crossings: Option<usize>,
}

/// The jump of the settling time next to the refined optimum: the optimum is the last
/// point before it, `wc_after` the first point past it, at most the tolerance away.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Jump {
    /// The last crossover on the optimum's piece (the refined optimum).
    pub wc_before: f64,
    /// The first crossover past the jump.
    pub wc_after: f64,
    /// Settling time at `wc_before` (s).
    pub settling_time_before_s: f64,
    /// Settling time at `wc_after` (s); `None` when that point is not a candidate.
    pub settling_time_after_s: Option<f64>,
}

/// The result of [`refine_tune_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct Refinement {
    /// The refined optimum (the grid optimum when nothing better was found).
    pub best: Pi,
    /// Its metrics (step-halving simulation).
    pub metrics: StepMetrics,
    /// Its step-halving error estimate.
    pub error_estimate: f64,
    /// True when a point of lower settling time than the grid optimum was found.
    pub improved: bool,
    /// The interval searched: the grid points next to the grid optimum (rad/s).
    pub interval: [f64; 2],
    /// Accurate simulations run (the grid optimum's included).
    pub evaluations: usize,
    /// Tolerance on `w_c` of the jump locations and golden sections (rad/s).
    pub wc_tolerance: f64,
    /// The jump the refined optimum sits at, when it does.
    pub jump: Option<Jump>,
    /// Every point simulated, by increasing `w_c`.
    pub points: Vec<RefinePoint>,
}

/// Refinement of the optimum of [`tune_pi`] between its neighbouring grid points.
///
/// # Method
///
/// The settling time against `w_c` is piecewise smooth: it jumps where an extreme of the
/// response crosses the band edge, and the optimum usually sits right next to such a jump
/// (approached from the side where the extreme stays inside the band), so a golden section
/// alone would converge to the wrong place. On `[w_lo, w_hi]`, the grid points either side
/// of the grid optimum `w*`:
///
/// 1. a scan of `scan_intervals` equal steps (and `w*`);
/// 2. each point's *piece* is the number of band-edge crossings of its response (constant
///    on a smooth piece, changed by 2 when an extreme leaves the band); next to the best
///    scan point, a neighbour on another piece brackets a jump, whose location is found by
///    bisection on the piece to `tol = relative_tolerance * w*`;
/// 3. a golden section (to `tol`) on the smooth part between, for an interior minimum;
/// 4. the least settling time of every point simulated; the grid optimum is kept when no
///    point is strictly better.
///
/// Every candidate is simulated with the step-halving [`closed_loop_metrics`] at the
/// horizon and step of the grid optimum's accurate simulation ([`Tuning::horizon_s`], step
/// `horizon_s/2000`), so the grid optimum's value is reproduced exactly and the refined
/// value is never above it. A point that does not settle within that horizon (at least 3
/// times the grid optimum's settling time) is not a candidate. The tolerance locates the
/// jump of the *simulated* response; the true jump is uncertain by the simulation error
/// (the error estimate over the slope of the extreme against `w_c`), and any model error
/// moves it: a point at the located jump is as fragile as the grid's optimum, only closer.
pub fn refine_tune_pi<P: LoopPlant + ?Sized>(
    g: &P,
    phase_margin_deg: f64,
    band: f64,
    t: &Tuning,
    opts: &RefineOptions,
) -> Result<Refinement, DesignError> {
    opts.check()?;
    let w0 = t.best.wc;
    let lo = t
        .sweep
        .iter()
        .map(|p| p.wc)
        .filter(|&w| w < w0)
        .fold(w0, |m, w| if m == w0 || w > m { w } else { m });
    let hi = t
        .sweep
        .iter()
        .map(|p| p.wc)
        .filter(|&w| w > w0)
        .fold(w0, |m, w| if m == w0 || w < m { w } else { m });
    let tol = opts.relative_tolerance * w0;
    let horizon = t.horizon_s;
    type Cached = (f64, Option<Pi>, Option<(StepMetrics, f64, usize)>);
    let mut cache: Vec<Cached> = Vec::new();
    let line = {
        let mut f = |w: f64| -> Result<Probe, DesignError> {
            let hit = cache.iter().find(|c| c.0 == w).map(|c| {
                c.2.as_ref().map(|(m, _, n)| Probe {
                    value: m.settling_time_s.unwrap_or(f64::INFINITY),
                    piece: Some((0, *n)),
                })
            });
            if let Some(p) = hit {
                return Ok(p.unwrap_or(Probe {
                    value: f64::INFINITY,
                    piece: None,
                }));
            }
            let pi = match pi_at_crossover(g, w, phase_margin_deg) {
                Ok(p) => Some(p),
                Err(DesignError::InfeasiblePi { .. }) => None,
                Err(e) => return Err(e),
            };
            let res = match &pi {
                None => None,
                Some(pi) => match loop_metrics(g, &pi.tf(), horizon, horizon / 2000.0, band) {
                    Ok((r, m)) => m.settling_time_s.is_some().then(|| {
                        let n = band_crossings(&r.y, r.final_value, band);
                        (m, r.error_estimate, n)
                    }),
                    Err(DesignError::Unstable { .. } | DesignError::Undecided { .. }) => None,
                    Err(e) => return Err(e),
                },
            };
            let p = match &res {
                Some((m, _, n)) => Probe {
                    value: m.settling_time_s.unwrap_or(f64::INFINITY),
                    piece: Some((0, *n)),
                },
                None => Probe {
                    value: f64::INFINITY,
                    piece: None,
                },
            };
            cache.push((w, pi, res));
            Ok(p)
        };
        refine_line(&mut f, lo, hi, w0, tol, opts.scan_intervals, true)?
    };
    let grid_ts = t.metrics.settling_time_s.unwrap_or(f64::INFINITY);
    let improved = line.value < grid_ts && line.x != w0;
    let (best, metrics, error_estimate) = match cache.iter().find(|c| c.0 == line.x) {
        Some((_, Some(pi), Some((m, e, _)))) if improved => (*pi, m.clone(), *e),
        _ => (t.best, t.metrics.clone(), t.error_estimate),
    };
    let ts_at = |w: f64| {
        cache
            .iter()
            .find(|c| c.0 == w)
            .and_then(|c| c.2.as_ref())
            .and_then(|c| c.0.settling_time_s)
    };
    let jump = line.jump.filter(|_| best.wc == line.x).map(|(a, b)| Jump {
        wc_before: a,
        wc_after: b,
        settling_time_before_s: ts_at(a).unwrap_or(f64::NAN),
        settling_time_after_s: ts_at(b),
    });
    let mut points: Vec<RefinePoint> = cache
        .iter()
        .map(|(w, pi, res)| RefinePoint {
            wc: *w,
            kp: pi.map(|p| p.kp).unwrap_or(f64::NAN),
            ki: pi.map(|p| p.ki).unwrap_or(f64::NAN),
            settling_time_s: res.as_ref().and_then(|r| r.0.settling_time_s),
            peak: res.as_ref().map(|r| r.0.peak),
            band_crossings: res.as_ref().map(|r| r.2),
        })
        .collect();
    points.sort_by(|a, b| a.wc.total_cmp(&b.wc));
    Ok(Refinement {
        best,
        metrics,
        error_estimate,
        improved,
        interval: [lo, hi],
        evaluations: cache.len(),
        wc_tolerance: tol,
        jump,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `refine_line` on functions whose minimiser is known in closed form.
    fn run(f: impl Fn(f64) -> Probe, lo: f64, hi: f64, x0: f64) -> (Line, usize) {
        let mut n = 0;
        let mut g = |x: f64| {
            n += 1;
            Ok(f(x))
        };
        let line = refine_line(&mut g, lo, hi, x0, 1e-9, 20, true).unwrap();
        (line, n)
    }

    fn smooth(v: f64) -> Probe {
        Probe {
            value: v,
            piece: Some((0, 3)),
        }
    }

    #[test]
    fn an_interior_minimum_is_found_by_golden_section() {
        // (x - 0.5371)^2 + 1 on [0.5, 0.6]: golden section to 1e-9 in x, but the values
        // cannot tell points apart closer than sqrt(eps f / f'') = 1.5e-8 to the minimum.
        let (l, n) = run(|x| smooth((x - 0.5371).powi(2) + 1.0), 0.5, 0.6, 0.55);
        assert!((l.x - 0.5371).abs() < 3e-8, "{}", l.x);
        assert!(l.jump.is_none() && n < 80, "{n} evaluations");
    }

    #[test]
    fn a_minimum_next_to_a_jump_is_bracketed_to_the_tolerance() {
        // Decreasing up to x_j = 0.5573, then a jump up by 2 (another piece): the infimum is
        // approached from the left, the last point on the left piece is within 1e-9 of x_j.
        let xj = 0.5573;
        let f = |x: f64| {
            if x <= xj {
                smooth(4.5 - 10.0 * (x - 0.5))
            } else {
                Probe {
                    value: 6.5 - 10.0 * (x - 0.5),
                    piece: Some((0, 5)),
                }
            }
        };
        let (l, _) = run(f, 0.55, 0.57, 0.56);
        let (a, b) = l.jump.expect("a jump");
        assert!(a <= xj && b > xj && b - a <= 1e-9, "{a} {b}");
        assert_eq!(l.x, a);
        assert!((l.value - (4.5 - 10.0 * (xj - 0.5))).abs() < 2e-8);
    }

    #[test]
    fn an_infeasible_region_and_a_kink_are_located() {
        // max of two lines (a kink at 0.5432, the pieces named by the larger one), and
        // infeasible above 0.58: the minimum is the kink.
        let f = |x: f64| {
            if x > 0.58 {
                return Probe {
                    value: f64::INFINITY,
                    piece: None,
                };
            }
            let (u, v) = (2.0 - 3.0 * (x - 0.5432), 2.0 + 5.0 * (x - 0.5432));
            Probe {
                value: u.max(v),
                piece: Some((usize::from(v > u), 1)),
            }
        };
        let (l, _) = run(f, 0.5, 0.6, 0.52);
        assert!(
            (l.x - 0.5432).abs() < 2e-9 && (l.value - 2.0).abs() < 1e-8,
            "{}",
            l.x
        );
        // Started on the infeasible side's edge: the feasible end is located too.
        let g = |x: f64| {
            if x > 0.58 {
                Probe {
                    value: f64::INFINITY,
                    piece: None,
                }
            } else {
                smooth(10.0 - x)
            }
        };
        let (l, _) = run(g, 0.5, 0.6, 0.55);
        let (a, b) = l.jump.expect("the edge of the feasible region");
        assert!(a <= 0.58 && b > 0.58 && b - a <= 1e-9 && l.x == a);
    }

    #[test]
    fn band_crossings_count_the_excursions() {
        // Rises through 0.95, overshoots past 1.05 and comes back: 3 crossings.
        let y = [0.0, 0.5, 0.97, 1.08, 1.02, 0.99, 1.0];
        assert_eq!(band_crossings(&y, 1.0, 0.05), 3);
        assert_eq!(band_crossings(&y, 1.0, 0.1), 1);
    }
}

/// One point of [`tune_pi_disturbance`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DisturbancePoint {
    /// Crossover (rad/s).
    pub wc: f64,
    /// Proportional gain (NaN when infeasible).
    pub kp: f64,
    /// Integral gain (NaN when infeasible).
    pub ki: f64,
    /// Outcome.
    pub status: PointStatus,
    /// `int |y|` of the unit input-disturbance response, when it recovered.
    pub iae: Option<f64>,
    /// Time to recover into the band times the peak deviation (s).
    pub recovery_time_s: Option<f64>,
    /// The peak deviation.
    pub peak_deviation: Option<f64>,
}

/// The result of [`tune_pi_disturbance`].
#[derive(Clone, Debug, Serialize)]
pub struct DisturbanceTuning {
    /// The PI of least IAE.
    pub best: Pi,
    /// Its point of the sweep (IAE, recovery, peak deviation).
    pub point: DisturbancePoint,
    /// The step-halving error estimate of its response.
    pub error_estimate: f64,
    /// Every grid point.
    pub sweep: Vec<DisturbancePoint>,
}

/// PI tuning for load-disturbance rejection: at each `w_c` of `wcs` the PI of the
/// phase-margin condition ([`pi_at_crossover`]), the stability of its loop, and the response
/// to a unit step at the plant input ([`crate::closed_loop::input_disturbance_step`], horizon
/// `3 (tau + 2 pi/w_c)` with step `horizon/1000`, doubled up to 3 times until the deviation
/// is back within `band` times its peak and ends below 1e-3 of it); the optimum is the least IAE `int |y|` (the
/// criterion of Åström & Hägglund, *Advanced PID Control*, 2006, ch. 4: with integral
/// action `int y = 1/K_i`, so IAE >= 1/K_i, equal when `y` keeps its sign).
pub fn tune_pi_disturbance(
    g: &Tf,
    phase_margin_deg: f64,
    band: f64,
    wcs: &[f64],
) -> Result<DisturbanceTuning, DesignError> {
    use crate::closed_loop::input_disturbance_step;
    use crate::metrics::disturbance_metrics;
    if !(band > 0.0 && band < 1.0) {
        return Err(DesignError::InvalidArgument {
            name: "band",
            value: band,
            reason: "a fraction of the peak deviation in (0, 1), e.g. 0.05".into(),
        });
    }
    let mut sweep = Vec::with_capacity(wcs.len());
    let mut best: Option<(f64, Pi, usize, f64)> = None;
    for &wc in wcs {
        let mut point = DisturbancePoint {
            wc,
            kp: f64::NAN,
            ki: f64::NAN,
            status: PointStatus::Infeasible,
            iae: None,
            recovery_time_s: None,
            peak_deviation: None,
        };
        let pi = match pi_at_crossover(g, wc, phase_margin_deg) {
            Ok(p) => p,
            Err(DesignError::InfeasiblePi { .. }) => {
                sweep.push(point);
                continue;
            }
            Err(e) => return Err(e),
        };
        (point.kp, point.ki) = (pi.kp, pi.ki);
        let c = pi.tf();
        point.status = PointStatus::Unstable;
        if crate::stability::check_stable(&c.mul(g)).is_ok() {
            point.status = PointStatus::NotSettled;
            let mut t_end = horizon(g, wc);
            for _ in 0..4 {
                let Ok(r) = input_disturbance_step(g, &c, t_end, t_end / 1000.0) else {
                    point.status = PointStatus::Unstable;
                    break;
                };
                let m = disturbance_metrics(&r.t, &r.y, r.final_value, band)?;
                // Recovered, and the tail left beyond the record small (1e-3 of the peak
                // deviation), so that the IAE is not truncated.
                let last = (r.y.last().copied().unwrap_or(0.0) - r.final_value).abs();
                let tail_ok = last <= 1e-3 * (m.peak - m.final_value).abs();
                if let (Some(rec), true) = (m.settling_time_s, tail_ok) {
                    point.status = PointStatus::Ok;
                    point.iae = Some(m.iae);
                    point.recovery_time_s = Some(rec);
                    point.peak_deviation = Some(m.peak - m.final_value);
                    if best.as_ref().is_none_or(|b| m.iae < b.0) {
                        best = Some((m.iae, pi, sweep.len(), r.error_estimate));
                    }
                    break;
                }
                t_end *= 2.0;
            }
        }
        sweep.push(point);
    }
    let (_, pi, i, error_estimate) = best.ok_or(DesignError::InvalidArgument {
        name: "wc grid",
        value: wcs.len() as f64,
        reason: "no crossover of the grid gives a stable loop that recovers from the disturbance"
            .into(),
    })?;
    Ok(DisturbanceTuning {
        best: pi,
        point: sweep[i].clone(),
        error_estimate,
        sweep,
    })
}
