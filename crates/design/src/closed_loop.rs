//! Step response of the unity-feedback loop `y = G u`, `u = C (r - y)` with exact delays.
//!
//! # Method
//!
//! The closed loop of a delayed plant is not a rational transfer function, so it is not
//! simulated as one (and no Padé is used). With `L = C G` (a [`Tf`], the delays add) and its
//! impulse response `l`, the output solves the Volterra equation `y = l * e`, `e = r - y`.
//! The error `e` is approximated by its **first-order hold** on the grid `t_k = k h`
//! (piecewise linear, with the jump of the step at `t = 0`), and `l * e` is then evaluated
//! **exactly** from the step response `S_L` and the ramp response `R_L` of `L` (computed by
//! `canalid_lti::continuous::simulate`, exact for integer orders, ~1e-10 for fractional):
//!
//! ```text
//! y_k = e_0 w0_k + sum_{j=1}^{k} e_j w_{k-j},
//! w0_m = S_L(t_m) - (R_L(t_m) - R_L(t_{m-1}))/h,
//! w_m  = (R_L(t_{m+1}) - 2 R_L(t_m) + R_L(t_{m-1}))/h,     R_L(t_{-1}) = 0,
//! ```
//!
//! the hat functions of the hold mapped through `L`. Each step is implicit only through
//! `w_0 = R_L(h)/h` (zero when the loop delay exceeds `h`) and is solved in closed form,
//! `y_k = (A_k + w_0 r)/(1 + w_0)`. The control signal is `u = c * e` with the same weights
//! built from the step and ramp responses of `C`.
//!
//! **Cost.** For an integer-order `L` the sums are not formed term by term: from the lag
//! `M = ceil(tau/h + 1)` on, `w_m = C Phi^(m-M) xi` is the free response of the state the
//! hat left behind ([`canalid_lti::continuous::HoldTail`]), so each sum is a few head terms
//! plus `C z_k` with `z_k = Phi z_{k-1} + xi e_{k-M}`, and a run costs `O(n)` steps instead
//! of `O(n^2)`; for a fractional `L` the sums are online convolutions
//! (`canalid_lti::numerics::convolution`), `O(n log^2 n)`. Both give the same numbers to rounding
//! (tested).
//!
//! **Error.** The only approximation is the hold of `e`: `O(h^2)` where `e` is smooth
//! (`O(h)` contributions near a jump of `e`, which only a biproper `L` with delay produces,
//! and a lower order near the `t^alpha` onsets of a fractional plant). [`closed_loop_step`]
//! runs the scheme at `h` and `h/2`, returns the `h/2` result and the largest difference of
//! the two on the common grid as the error estimate (an overestimate for an `O(h^2)` scheme
//! by a factor of about 3). Tested against the exact method-of-steps series of a FOPDT and
//! an integrator under P control (tests in `tests/closed_loop.rs`).
//!
//! **Open-loop-unstable loops.** When `L` (integer orders) has poles in the closed right
//! half-plane other than the origin, its step and ramp responses grow like `e^{pt}` and the
//! sum above cancels them in floating point: the error grows with `t` however stable the
//! loop. The closed loop is then simulated as one system:
//!
//! * without delay, exactly: `y` is the step response of `T = N/(D + N)` and `u` that of
//!   `C D/(D + N)` (`L = N/D`), by `canalid_lti::continuous::simulate` (exact for integer
//!   orders);
//! * with a delay, by the same hold scheme on a **stable factorisation** (the coprime
//!   factorisation of Vidyasagar, *Control System Synthesis*, ch. 4, with a polynomial
//!   factor): with `F` the polynomial of `D`'s leading coefficient whose roots are those of
//!   `D` with every root in `Re s >= -0.5 |s|` moved to `-max(|Re s|, 0.5 |s|) + j Im s` (and
//!   roots at the origin to `-r`, `r` the geometric mean of the nonzero root moduli),
//!   `D y = N e^{-tau s} e` reads `y = M y + P (r - y)` with `M = (F - D)/F` (strictly
//!   proper) and `P = N e^{-tau s}/F`, both stable: their step and ramp responses stay
//!   bounded, and the held-signal sums do not cancel. Each step is again implicit only
//!   through `w_0` of `M` and `P` and is solved in closed form.
//!
//! The loop is checked for stability first ([`crate::stability`]); an unstable loop is an
//! error, not a response.

use crate::metrics::{step_metrics, StepMetrics};
use crate::stability::check_stable;
use crate::DesignError;
use canalid_lti::continuous::{simulate, Excitation, Method, SimOptions, Tf};
use canalid_lti::numerics::convolution::{OnlineConvolution, OnlineKernel};
use serde::Serialize;

/// A simulated closed-loop step response.
#[derive(Clone, Debug, Serialize)]
pub struct ClosedLoopStep {
    /// Times `k h` (s).
    pub t: Vec<f64>,
    /// The output `y` for a unit reference step.
    pub y: Vec<f64>,
    /// The control signal `u = C (r - y)`.
    pub u: Vec<f64>,
    /// The step `h` of the returned result (s).
    pub dt: f64,
    /// `max_k |y_h(t_k) - y_{h/2}(t_k)|`, the step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// The analytic final value `L(0)/(1 + L(0))` (1 with integral action).
    pub final_value: f64,
}

fn integrator() -> Tf {
    Tf::from_pairs(&[(1.0, 0.0)], &[(1.0, 1.0)], 0.0).expect("1/s is a valid model")
}

/// The step and ramp responses of `g` at `k h`, `k = 0..=n` (the ramp one sample longer).
pub(crate) fn step_and_ramp(
    g: &Tf,
    h: f64,
    n: usize,
    method: Method,
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    let opts = SimOptions { dt: h, method };
    let t_end = n as f64 * h;
    let s = simulate(g, Excitation::Step, t_end, &opts)?.y;
    let r = simulate(&g.mul(&integrator()), Excitation::Step, t_end + h, &opts)?.y;
    if s.len() < n + 1 || r.len() < n + 2 {
        return Err(DesignError::InvalidArgument {
            name: "dt",
            value: h,
            reason: "the horizon is not a whole number of steps".into(),
        });
    }
    Ok((s, r))
}

/// The hold weights `(w0, w)` of the module docs from `S` and `R`.
pub(crate) fn weights(s: &[f64], r: &[f64], h: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let rr = |m: isize| if m <= 0 { 0.0 } else { r[m as usize] };
    let w0 = (0..=n)
        .map(|m| s[m] - (rr(m as isize) - rr(m as isize - 1)) / h)
        .collect();
    let w = (0..=n)
        .map(|m| {
            let m = m as isize;
            (rr(m + 1) - 2.0 * rr(m) + rr(m - 1)) / h
        })
        .collect();
    (w0, w)
}

/// How the closed loop of `l` is simulated (module docs).
enum Scheme {
    /// The hold scheme on `L` itself.
    Direct,
    /// Exactly, as `T = N/(D + N)` and `C D/(D + N)`.
    Exact(Tf, Tf),
    /// The hold scheme on the stable factorisation `(M, P)`.
    Split(Tf, Tf),
}

fn poly_from_roots(
    lead: f64,
    roots: &[num_complex::Complex64],
) -> canalid_lti::continuous::FracPoly {
    let c = canalid_lti::poly::from_roots(roots);
    let n = c.len() - 1;
    let pairs: Vec<(f64, f64)> = c
        .iter()
        .enumerate()
        .map(|(k, a)| (lead * a, (n - k) as f64))
        .collect();
    canalid_lti::continuous::FracPoly::new(&pairs)
}

fn scheme(c: &Tf, l: &Tf) -> Result<Scheme, DesignError> {
    if !l.is_integer_order() {
        return Ok(Scheme::Direct);
    }
    let Some(roots) = crate::stability::poly_roots(&l.den) else {
        return Ok(Scheme::Direct);
    };
    let unstable = roots
        .iter()
        .any(|z| z.norm() > 0.0 && z.re >= -1e-7 * z.norm());
    if !unstable {
        return Ok(Scheme::Direct);
    }
    let sum = l.den.add(&l.num);
    if l.delay == 0.0 {
        let t = Tf::new(l.num.clone(), sum.clone(), 0.0)?;
        let u = c.mul(&Tf::new(l.den.clone(), sum, 0.0)?);
        return Ok(Scheme::Exact(t, u));
    }
    let moduli: Vec<f64> = roots
        .iter()
        .map(|z| z.norm())
        .filter(|&x| x > 0.0)
        .collect();
    let scale = if moduli.is_empty() {
        1.0
    } else {
        (moduli.iter().map(|x| x.ln()).sum::<f64>() / moduli.len() as f64).exp()
    };
    let f_roots: Vec<num_complex::Complex64> = roots
        .iter()
        .map(|z| {
            if z.norm() == 0.0 {
                num_complex::Complex64::new(-scale, 0.0)
            } else if z.re >= -0.5 * z.norm() {
                num_complex::Complex64::new(-(z.re.abs().max(0.5 * z.norm())), z.im)
            } else {
                *z
            }
        })
        .collect();
    let lead = l.den.leading().map(|t| t.coef).unwrap_or(1.0);
    let f = poly_from_roots(lead, &f_roots);
    let m = Tf::new(f.add(&l.den.scale(-1.0)), f.clone(), 0.0)?;
    let p = Tf::new(l.num.clone(), f, l.delay)?;
    Ok(Scheme::Split(m, p))
}

/// The exact closed-loop run of [`Scheme::Exact`].
fn run_exact(
    t: &Tf,
    u: &Tf,
    h: f64,
    n: usize,
    with_u: bool,
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    let opts = SimOptions {
        dt: h,
        method: Method::Exact,
    };
    let t_end = n as f64 * h;
    let mut y = simulate(t, Excitation::Step, t_end, &opts)?.y;
    y.resize(n + 1, *y.last().unwrap_or(&0.0));
    let uu = if with_u {
        let mut v = simulate(u, Excitation::Step, t_end, &opts)?.y;
        v.resize(n + 1, *v.last().unwrap_or(&0.0));
        v
    } else {
        vec![0.0; n + 1]
    };
    Ok((y, uu))
}

/// The hold scheme on the stable factorisation `y = M y + P (r - y)` (module docs).
fn run_split(
    c: &Tf,
    m: &Tf,
    p: &Tf,
    h: f64,
    n: usize,
    with_u: bool,
    method: Method,
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    let (sm, rm) = step_and_ramp(m, h, n, method)?;
    let (w0m, wm) = weights(&sm, &rm, h, n);
    let (sp, rp) = step_and_ramp(p, h, n, method)?;
    let (w0p, wp) = weights(&sp, &rp, h, n);
    let mut sum_m = HeldSum::new(m, h, &wm, 1)?;
    let mut sum_p = HeldSum::new(p, h, &wp, 1)?;
    let r = 1.0;
    let mut e = vec![0.0; n + 1];
    let mut y = vec![0.0; n + 1];
    y[0] = w0p[0] * r / (1.0 - w0m[0] + w0p[0]);
    e[0] = r - y[0];
    for k in 1..=n {
        let a = y[0] * w0m[k] + e[0] * w0p[k] + sum_m.next(&y, k) + sum_p.next(&e, k);
        y[k] = (a + wp[0] * r) / (1.0 - wm[0] + wp[0]);
        e[k] = r - y[k];
    }
    let u = if with_u {
        control(c, &e, h, n, method)?
    } else {
        vec![0.0; n + 1]
    };
    Ok((y, u))
}

/// The held-signal sums `S_k = sum_{j=1}^{k-lo} x_j w_{k-j}` of the scheme, for
/// `k = 1, 2, ...` in order, as the signal `x` grows.
///
/// For an integer-order block (the exact method) the weights from `M` on are the free
/// response `w_m = C Phi^(m-M) xi` of the state the hat left behind
/// ([`canalid_lti::continuous::HoldTail`]), so `S_k` is the few weights `w_lo..w_{M-1}`
/// (zero before the delay has passed, skipped) plus `C z_k` with the recursion
/// `z_k = Phi z_{k-1} + xi x_{k-M}`: `O(n)` over the run. Otherwise (fractional orders,
/// Oustaloup) the sums are online convolutions over the whole kernel, `O(n log^2 n)`. The tail is checked against the
/// weights themselves on its first samples and not used if they disagree by more than
/// `1e-9` of the largest weight (the two compute the same numbers in exact arithmetic).
struct HeldSum<'a> {
    w: &'a [f64],
    lo: usize,
    mode: SumMode,
}

enum SumMode {
    /// Online sums over the whole kernel (`x_0` entered as 0).
    Dense(OnlineConvolution),
    /// The head `[head_lo, start)` of nonzero weights and the tail recursion.
    Tail {
        head_lo: usize,
        start: usize,
        order: usize,
        phi: Vec<f64>,
        c: Vec<f64>,
        xi: Vec<f64>,
        z: Vec<f64>,
        next: Vec<f64>,
    },
}

impl<'a> HeldSum<'a> {
    /// The sums over `w` (the hat weights of `g` at the step `h`, `w_0..w_n`) from the
    /// lag `lo` (0 or 1) on.
    fn new(g: &Tf, h: f64, w: &'a [f64], lo: usize) -> Result<Self, DesignError> {
        let dense = |w: &'a [f64]| HeldSum {
            w,
            lo,
            mode: SumMode::Dense(dense_sums(w)),
        };
        // Both simulation methods are exact for an integer-order block, and a fractional
        // one has no tail (`None`).
        let Some(t) = canalid_lti::continuous::hold_tail(g, h)? else {
            return Ok(dense(w));
        };
        let n = w.len().saturating_sub(1);
        let big = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let order = t.order;
        // The free response against the weights on the first samples of the tail.
        let mut x = t.xi.clone();
        for m in t.start..=n.min(t.start + order + 3) {
            let wm: f64 = t.c.iter().zip(&x).map(|(a, b)| a * b).sum();
            let agrees = (wm - w[m]).abs() <= 1e-9 * big;
            if !agrees {
                return Ok(dense(w));
            }
            x = matvec(&t.phi, &x, order);
        }
        let head_lo = (lo..t.start.min(n + 1))
            .find(|&m| w[m] != 0.0)
            .unwrap_or(t.start);
        Ok(HeldSum {
            w,
            lo,
            mode: SumMode::Tail {
                head_lo,
                start: t.start,
                order,
                phi: t.phi,
                c: t.c,
                xi: t.xi,
                z: vec![0.0; order],
                next: vec![0.0; order],
            },
        })
    }

    /// `S_k` for the signal `x` (`x[1..=k-lo]` known); called for `k = 1, 2, ...` in order.
    fn next(&mut self, x: &[f64], k: usize) -> f64 {
        let lo = self.lo;
        match &mut self.mode {
            SumMode::Dense(sums) => {
                if k <= lo {
                    return 0.0;
                }
                // sum_{j=1}^{k-lo} x_j w_{k-j}: the history of x_1..x_{k-1} (x_0 as 0),
                // and x_k w_0 when lo = 0.
                while sums.len() < k {
                    let j = sums.len();
                    sums.push(if j == 0 { 0.0 } else { x[j] });
                }
                let head = if lo == 0 { x[k] * self.w[0] } else { 0.0 };
                sums.history() + head
            }
            SumMode::Tail {
                head_lo,
                start,
                order,
                phi,
                c,
                xi,
                z,
                next,
            } => {
                let (start, order) = (*start, *order);
                if k > start {
                    // z_k = Phi z_{k-1} + xi x_{k-M}.
                    let xk = x[k - start];
                    for i in 0..order {
                        let row = &phi[i * order..(i + 1) * order];
                        next[i] =
                            row.iter().zip(z.iter()).map(|(a, b)| a * b).sum::<f64>() + xi[i] * xk;
                    }
                    std::mem::swap(z, next);
                }
                let mut s: f64 = c.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
                // The head: lags m in [max(lo, head_lo), min(M, k)), j = k - m >= 1.
                let top = start.min(k);
                for m in (*head_lo).max(lo)..top {
                    s += x[k - m] * self.w[m];
                }
                s
            }
        }
    }
}

fn matvec(a: &[f64], x: &[f64], n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (0..n).map(|j| a[i * n + j] * x[j]).sum())
        .collect()
}

/// The online sums over the kernel `w` ([`canalid_lti::numerics::convolution`]).
fn dense_sums(w: &[f64]) -> OnlineConvolution {
    OnlineConvolution::new(std::sync::Arc::new(OnlineKernel::new(w)))
}

/// `u = c * e` for the held error `e` (module docs).
fn control(c: &Tf, e: &[f64], h: f64, n: usize, method: Method) -> Result<Vec<f64>, DesignError> {
    let (sc, rc) = step_and_ramp(c, h, n, method)?;
    let (w0c, wc) = weights(&sc, &rc, h, n);
    let mut sum = HeldSum::new(c, h, &wc[..=n], 0)?;
    let mut u = vec![0.0; n + 1];
    u[0] = e[0] * w0c[0];
    for k in 1..=n {
        // sum_{j=1}^{k} e_j wc_{k-j}.
        u[k] = e[0] * w0c[k] + sum.next(e, k);
    }
    Ok(u)
}

/// One run of the scheme at step `h` with `n` steps: `(y, u)`.
fn run(
    c: &Tf,
    l: &Tf,
    h: f64,
    n: usize,
    with_u: bool,
    method: Method,
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    match scheme(c, l)? {
        Scheme::Direct => {}
        Scheme::Exact(t, u) => return run_exact(&t, &u, h, n, with_u),
        Scheme::Split(m, p) => return run_split(c, &m, &p, h, n, with_u, method),
    }
    let (sl, rl) = step_and_ramp(l, h, n, method)?;
    let (w0l, wl) = weights(&sl, &rl, h, n);
    let mut sum = HeldSum::new(l, h, &wl[..=n], 1)?;
    let r = 1.0;
    let mut e = vec![0.0; n + 1];
    let mut y = vec![0.0; n + 1];
    y[0] = w0l[0] * r / (1.0 + w0l[0]);
    e[0] = r - y[0];
    for k in 1..=n {
        // sum_{j=1}^{k-1} e_j wl_{k-j}.
        let a = e[0] * w0l[k] + sum.next(&e, k);
        y[k] = (a + wl[0] * r) / (1.0 + wl[0]);
        e[k] = r - y[k];
    }
    let u = if with_u {
        control(c, &e, h, n, method)?
    } else {
        vec![0.0; n + 1]
    };
    Ok((y, u))
}

/// The unit step response of the unity-feedback loop of `controller` and `plant` over
/// `[0, t_end]` at the step `dt` (the result is computed at `dt/2` too, see the module
/// docs); an unstable loop is [`DesignError::Unstable`].
pub fn closed_loop_step(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
) -> Result<ClosedLoopStep, DesignError> {
    closed_loop_step_with(plant, controller, t_end, dt, Method::Exact)
}

/// As [`closed_loop_step`], with the fractional powers simulated by `method` (the Oustaloup
/// approximation is an explicit option, for comparison with tools that use it).
pub fn closed_loop_step_with(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    method: Method,
) -> Result<ClosedLoopStep, DesignError> {
    if !(t_end.is_finite() && t_end > 0.0) {
        return Err(DesignError::InvalidArgument {
            name: "t_end",
            value: t_end,
            reason: "the horizon must be a positive number of seconds".into(),
        });
    }
    if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
        return Err(DesignError::InvalidArgument {
            name: "dt",
            value: dt,
            reason: format!("the time step must be positive and at most t_end = {t_end} s"),
        });
    }
    let n = steps(t_end, dt)?;
    let l = controller.mul(plant);
    check_stable(&l)?;
    let (y1, _) = run(controller, &l, dt, n, false, method)?;
    let h = dt / 2.0;
    let (y2, u2) = run(controller, &l, h, 2 * n, true, method)?;
    let error_estimate = (0..=n).fold(0.0f64, |m, k| m.max((y1[k] - y2[2 * k]).abs()));
    Ok(ClosedLoopStep {
        t: (0..=2 * n).map(|k| k as f64 * h).collect(),
        y: y2,
        u: u2,
        dt: h,
        error_estimate,
        final_value: final_value(&l),
    })
}

fn steps(t_end: f64, dt: f64) -> Result<usize, DesignError> {
    let n = (t_end / dt + 1e-9).floor() as usize;
    if n > 200_000 {
        return Err(DesignError::InvalidArgument {
            name: "t_end/dt",
            value: n as f64,
            reason: "at most 200000 steps (the scheme costs n^2); increase dt".into(),
        });
    }
    Ok(n.max(1))
}

/// The analytic final value of the closed-loop unit step, `L(0)/(1 + L(0))`, 1 when `L`
/// has a pole at the origin (integral action).
pub fn final_value(l: &Tf) -> f64 {
    let l0 = l.static_gain();
    if l0.is_infinite() {
        1.0
    } else {
        l0 / (1.0 + l0)
    }
}

/// One run of the scheme at the step `dt`, without the stability check or the halving
/// (`error_estimate` is NaN); `u` is computed only when `with_u`. The caller must have
/// checked stability.
pub(crate) fn run_once(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    with_u: bool,
) -> Result<ClosedLoopStep, DesignError> {
    let n = steps(t_end, dt)?;
    let l = controller.mul(plant);
    let (y, u) = run(controller, &l, dt, n, with_u, Method::Exact)?;
    Ok(ClosedLoopStep {
        t: (0..=n).map(|k| k as f64 * dt).collect(),
        y,
        u,
        dt,
        error_estimate: f64::NAN,
        final_value: final_value(&l),
    })
}

/// The settling metrics of the closed-loop step as [`closed_loop_metrics`] computes them
/// (the same run at `dt/2`, so the same `y` and the same settling time), for a loop whose
/// stability the caller has checked: no Nyquist count, no coarse run for the error estimate
/// and no control signal (the metrics' control fields are `None`). The robust search
/// re-simulates dozens of members per candidate and reads only their settling times.
pub(crate) fn settling_metrics_checked(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    band: f64,
) -> Result<StepMetrics, DesignError> {
    let n = steps(t_end, dt)?;
    let l = controller.mul(plant);
    let h = dt / 2.0;
    let (y, _) = run(controller, &l, h, 2 * n, false, Method::Exact)?;
    let t: Vec<f64> = (0..=2 * n).map(|k| k as f64 * h).collect();
    step_metrics(&t, &y, 0.0, final_value(&l), band, None)
}

/// The closed-loop step of [`closed_loop_step`] and its metrics for the settling `band`.
pub fn closed_loop_metrics(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    band: f64,
) -> Result<(ClosedLoopStep, StepMetrics), DesignError> {
    let r = closed_loop_step(plant, controller, t_end, dt)?;
    let m = step_metrics(&r.t, &r.y, 0.0, r.final_value, band, Some(&r.u))?;
    Ok((r, m))
}

/// A plant the loop tools (PI tuning, step metrics) take: one transfer function [`Tf`], or a
/// quasi-rational model with several delayed paths ([`canalid_lti::continuous::QuasiTf`],
/// simulated as a block diagram, [`crate::interconnect`]). The loop is always
/// `u = C (r - y)`, `y = G u`, with `C` a [`Tf`].
pub trait LoopPlant {
    /// `G(jw)`, delays included.
    fn eval_jw(&self, w: f64) -> num_complex::Complex64;
    /// The largest delay (s): it sets the simulation horizons of the tuning sweep.
    fn max_delay(&self) -> f64;
    /// `Ok(())` when the loop with `controller` is stable, [`DesignError::Unstable`] otherwise.
    fn loop_stable(&self, controller: &Tf) -> Result<(), DesignError>;
    /// The unit step of the loop with the step-halving check ([`closed_loop_step`]).
    fn loop_step(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
    ) -> Result<ClosedLoopStep, DesignError>;
    /// One run at the step `dt`, without the stability check or the halving
    /// (`error_estimate` NaN); `u` only when `with_u`. The caller checked stability.
    fn loop_step_once(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
        with_u: bool,
    ) -> Result<ClosedLoopStep, DesignError>;
}

impl LoopPlant for Tf {
    fn eval_jw(&self, w: f64) -> num_complex::Complex64 {
        Tf::eval_jw(self, w)
    }
    fn max_delay(&self) -> f64 {
        self.delay
    }
    fn loop_stable(&self, controller: &Tf) -> Result<(), DesignError> {
        check_stable(&controller.mul(self))
    }
    fn loop_step(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
    ) -> Result<ClosedLoopStep, DesignError> {
        closed_loop_step(self, controller, t_end, dt)
    }
    fn loop_step_once(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
        with_u: bool,
    ) -> Result<ClosedLoopStep, DesignError> {
        run_once(self, controller, t_end, dt, with_u)
    }
}

/// The loop of a quasi-rational plant as diagrams: `y` from `C G/(1 + C G)` (`C G` one
/// diagram, the error the only held signal), `u` from `C/(1 + C G)`.
fn quasi_loops(
    g: &canalid_lti::continuous::QuasiTf,
    controller: &Tf,
) -> Result<(crate::interconnect::System, crate::interconnect::System), DesignError> {
    use crate::interconnect::System;
    let l = canalid_lti::continuous::QuasiTf::from_tf(controller).mul(g);
    let y = System::feedback(System::from_quasi(&l)?, System::gain(1.0));
    let u = System::feedback(System::block(controller.clone()), System::from_quasi(g)?);
    Ok((y, u))
}

impl LoopPlant for canalid_lti::continuous::QuasiTf {
    fn eval_jw(&self, w: f64) -> num_complex::Complex64 {
        canalid_lti::continuous::QuasiTf::eval_jw(self, w)
    }
    fn max_delay(&self) -> f64 {
        canalid_lti::continuous::QuasiTf::max_delay(self)
    }
    fn loop_stable(&self, controller: &Tf) -> Result<(), DesignError> {
        quasi_loops(self, controller)?.0.check_stable()
    }
    fn loop_step(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
    ) -> Result<ClosedLoopStep, DesignError> {
        let (ys, us) = quasi_loops(self, controller)?;
        let y = ys.step(t_end, dt)?;
        let u = us.step(t_end, dt)?;
        Ok(ClosedLoopStep {
            t: y.t,
            y: y.y,
            u: u.y,
            dt: y.dt,
            // Two diagrams are stepped here: the larger of their estimates.
            error_estimate: y.error_estimate.max(u.error_estimate),
            final_value: y.final_value,
        })
    }
    fn loop_step_once(
        &self,
        controller: &Tf,
        t_end: f64,
        dt: f64,
        with_u: bool,
    ) -> Result<ClosedLoopStep, DesignError> {
        let n = steps(t_end, dt)?;
        let (ys, us) = quasi_loops(self, controller)?;
        let y = ys.step_once(dt, n, None)?;
        let u = if with_u {
            us.step_once(dt, n, None)?
        } else {
            vec![0.0; n + 1]
        };
        Ok(ClosedLoopStep {
            t: (0..=n).map(|k| k as f64 * dt).collect(),
            y,
            u,
            dt,
            error_estimate: f64::NAN,
            final_value: ys.static_gain()?,
        })
    }
}

/// The closed-loop step of any [`LoopPlant`] and its metrics for the settling `band`
/// ([`closed_loop_metrics`] for a [`Tf`]).
pub fn loop_metrics<P: LoopPlant + ?Sized>(
    plant: &P,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    band: f64,
) -> Result<(ClosedLoopStep, StepMetrics), DesignError> {
    let r = plant.loop_step(controller, t_end, dt)?;
    let m = step_metrics(&r.t, &r.y, 0.0, r.final_value, band, Some(&r.u))?;
    Ok((r, m))
}

/// The response of the loop to a unit step load disturbance at the plant input (an offtake
/// change): `y = G (d + u)`, `u = -C y`, from rest.
#[derive(Clone, Debug, Serialize)]
pub struct DisturbanceStep {
    /// Times `k h` (s).
    pub t: Vec<f64>,
    /// The output deviation `y`.
    pub y: Vec<f64>,
    /// The controller's output `u = -C y` (the plant input is `1 + u`).
    pub u: Vec<f64>,
    /// The step of the result (s).
    pub dt: f64,
    /// `max_k |y_h(t_k) - y_{h/2}(t_k)|`.
    pub error_estimate: f64,
    /// The analytic final value `G(0)/(1 + L(0))` (0 with integral action in `C`).
    pub final_value: f64,
}

/// One run of the input-disturbance response at step `h`: `y = s_G - L * y` with `s_G` the
/// exact step response of `G` and the hold weights of `L` (module docs); without delay and
/// for an open-loop-unstable `L`, exactly as the step of `G D/(D + N)`.
fn run_disturbance(
    plant: &Tf,
    controller: &Tf,
    h: f64,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    let l = controller.mul(plant);
    let opts = SimOptions {
        dt: h,
        method: Method::Exact,
    };
    let t_end = n as f64 * h;
    let y = match scheme(controller, &l)? {
        Scheme::Direct => {
            let mut sg = simulate(plant, Excitation::Step, t_end, &opts)?.y;
            sg.resize(n + 1, *sg.last().unwrap_or(&0.0));
            let (s, r) = step_and_ramp(&l, h, n, Method::Exact)?;
            let (w0, w) = weights(&s, &r, h, n);
            let mut sum = HeldSum::new(&l, h, &w, 1)?;
            let mut y = vec![0.0; n + 1];
            y[0] = sg[0] / (1.0 + w0[0]);
            for k in 1..=n {
                let a = y[0] * w0[k] + sum.next(&y, k);
                y[k] = (sg[k] - a) / (1.0 + w[0]);
            }
            y
        }
        Scheme::Exact(..) => {
            // G/(1 + L) = Ng Dc/(Dc Dg + Nc Ng), formed without the plant's unstable
            // factor (a cancelled e^{pt} mode would grow from rounding).
            let gs = Tf::new(
                plant.num.mul(&controller.den),
                controller
                    .den
                    .mul(&plant.den)
                    .add(&controller.num.mul(&plant.num)),
                0.0,
            )?;
            let mut y = simulate(&gs, Excitation::Step, t_end, &opts)?.y;
            y.resize(n + 1, *y.last().unwrap_or(&0.0));
            y
        }
        Scheme::Split(..) => {
            return Err(DesignError::Undecided {
                reason: "the input-disturbance response of an open-loop-unstable plant with a delay is not simulated (its step response grows without bound)".into(),
            })
        }
    };
    let e: Vec<f64> = y.iter().map(|v| -v).collect();
    let u = control(controller, &e, h, n, Method::Exact)?;
    Ok((y, u))
}

/// The response to a unit step load disturbance at the plant input over `[0, t_end]` (step
/// `dt`, computed at `dt/2` too for the error estimate); an unstable loop is
/// [`DesignError::Unstable`].
pub fn input_disturbance_step(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
) -> Result<DisturbanceStep, DesignError> {
    if !(t_end.is_finite() && t_end > 0.0 && dt.is_finite() && dt > 0.0 && dt <= t_end) {
        return Err(DesignError::InvalidArgument {
            name: "dt",
            value: dt,
            reason: format!("need 0 < dt <= t_end (t_end = {t_end} s)"),
        });
    }
    let n = steps(t_end, dt)?;
    let l = controller.mul(plant);
    check_stable(&l)?;
    let (y1, _) = run_disturbance(plant, controller, dt, n)?;
    let h = dt / 2.0;
    let (y2, u2) = run_disturbance(plant, controller, h, 2 * n)?;
    let error_estimate = (0..=n).fold(0.0f64, |m, k| m.max((y1[k] - y2[2 * k]).abs()));
    let l0 = l.static_gain();
    // G(0)/(1 + L(0)): 0 with an integrator in C; 1/C(0) when only G has one.
    let final_value = if l0.is_infinite() {
        if pole_at_origin(controller) {
            0.0
        } else {
            1.0 / controller.static_gain()
        }
    } else {
        plant.static_gain() / (1.0 + l0)
    };
    Ok(DisturbanceStep {
        t: (0..=2 * n).map(|k| k as f64 * h).collect(),
        y: y2,
        u: u2,
        dt: h,
        error_estimate,
        final_value: if final_value.is_finite() {
            final_value
        } else {
            0.0
        },
    })
}

fn pole_at_origin(g: &Tf) -> bool {
    crate::frequency::pole_order_at_origin(g) > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_lti::continuous::parse;

    /// The tail recursion and the dense dot product are the same sum in exact arithmetic:
    /// on a PI loop around a delayed plant with a zero (the identified-pool shape, whose
    /// delay falls between grid points) and on a delay-free lightly damped block, over
    /// 3000 steps, they agree to `1e-12` of the largest partial sum (rounding of sums of
    /// ~3000 terms of either order), and the integer-order blocks do take the recursion.
    #[test]
    fn tail_recursion_equals_the_dense_sum() {
        for (expr, h) in [
            (
                "(40+0.1/s)*0.04*exp(-243.7*s)*(1-480*s)/((1+450*s)*(1+20*s))",
                5.0,
            ),
            ("2/(s^2+0.3*s+1)", 0.05),
            ("(3+1/s)", 0.2),
        ] {
            let g = parse(expr).unwrap();
            let n = 3000;
            let (s, r) = step_and_ramp(&g, h, n, Method::Exact).unwrap();
            let (_, w) = weights(&s, &r, h, n);
            // A signal with a jump, a slow drift and an oscillation.
            let x: Vec<f64> = (0..=n)
                .map(|k| {
                    let t = k as f64 * h;
                    1.0 - (-t / 700.0).exp() + 0.3 * (t / 37.0).sin()
                })
                .collect();
            for lo in [0, 1] {
                let mut tail = HeldSum::new(&g, h, &w, lo).unwrap();
                assert!(matches!(tail.mode, SumMode::Tail { .. }), "{expr}");
                let mut dense = HeldSum {
                    w: &w,
                    lo,
                    mode: SumMode::Dense(dense_sums(&w)),
                };
                let (a, b): (Vec<f64>, Vec<f64>) = (1..=n)
                    .map(|k| (tail.next(&x, k), dense.next(&x, k)))
                    .unzip();
                let big = b.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
                for (k, (p, q)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        (p - q).abs() <= 1e-12 * big,
                        "{expr}, lo {lo}, k {}: {p} by the tail, {q} dense",
                        k + 1
                    );
                }
            }
        }
        // A fractional block keeps the dense sum.
        let g = parse("1/(1+10*s^0.8)").unwrap();
        let (s, r) = step_and_ramp(&g, 0.1, 50, Method::Exact).unwrap();
        let (_, w) = weights(&s, &r, 0.1, 50);
        assert!(matches!(
            HeldSum::new(&g, 0.1, &w, 1).unwrap().mode,
            SumMode::Dense(_)
        ));
    }
}
