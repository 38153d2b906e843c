//! Time simulation: step, impulse and sampled inputs, exact delays.
//!
//! # Method
//!
//! Every response is built from one kernel, the step response `S(t)` of `G(s)` without its
//! delay, sampled on the grid shifted by the delay. With the step `h`, the delay
//! `tau = (d + eps) h` (`d` whole, `0 <= eps < 1`) and an input held constant between
//! samples (zero-order hold, `u(t) = u_j` on `[t_j, t_{j+1})`), the output is exactly
//!
//! ```text
//! y(t_k) = sum_j (u_j - u_{j-1}) S(t_k - t_j - tau) = sum_j du_j K_{k-d-j},   K_m = S(m h - eps h)
//! ```
//!
//! so the delay is never rounded: the kernel is evaluated at `m h - eps h` itself. (A delay
//! within `1e-9` of a step of a grid point is taken as that grid point.) The sum is a
//! convolution, done directly for short records and by FFT for long ones.
//!
//! **Integer orders** ([`Tf::is_integer_order`]): `S` comes from a state-space realisation
//! (controllable canonical form) and the exponential of the augmented matrix
//! `[[A, B], [0, 0]]`, stepped exactly from grid point to grid point: exact to rounding, the
//! ZOH-discretised model itself.
//!
//! **Fractional orders**: `S` is the inverse Laplace transform of `F(s) = G(s)/s`, computed on
//! the principal branch as
//!
//! ```text
//! S(t) = sum_p Res_p + (1/2 pi i) int_C e^{z t} (F(z) - sum_p R_p/(z - p)) dz
//! ```
//!
//! where `p` runs over the poles of `G` on the principal sheet (zeros of `D`, found in closed
//! form for two-term denominators `a s^p + b s^r` and as roots of a polynomial in `s^{1/m}`
//! for commensurate orders), `R_p = N(p)/(p D'(p))`, and `C` is the parabola
//! `z(u) = mu (1 + i u)^2` (Weideman & Trefethen, *Math. Comp.* 76, 2007). Removing the
//! poles leaves only the branch cut on the negative real axis, so the same contour works for
//! any pole, however lightly damped. Times are grouped in windows `[t_a, 2 t_a]`; in each the
//! trapezoidal rule with step `k = 2 pi / L`, `mu = L/(8 t_b)` and `N = 20` nodes (by symmetry)
//! has discretisation and truncation errors below `e^{-L}`, `L = 30` (`~1e-13`), and a
//! rounding amplification of `e^{mu t} <= e^{L/8} = 42`. The observed error against the
//! Mittag-Leffler closed forms is below `1e-10` of the gain (tests; the convergence study
//! is in the crate's `CONTINUOUS.md`). The error does not depend on the time step: a
//! coarse grid is as accurate as a fine one.
//!
//! A step response that is infinite at `t = 0+` (numerator exponent above the denominator's
//! by less than one, e.g. `s/(1 + 10 s^0.9)`) is given there the mean over the first step,
//! `R(h)/h` with `R` the ramp response; a Dirac impulse `d_0 delta(t)` of a biproper model is
//! left out of the impulse response. Both are reported in [`Simulation::notes`].

use super::oustaloup::{self, OustaloupSpec};
use super::tf::{FracPoly, Tf};
use super::ModelError;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

/// How fractional powers are simulated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub enum Method {
    /// Exact for integer orders, inverse Laplace transform on a contour for fractional ones.
    #[default]
    Exact,
    /// Every fractional power replaced by its Oustaloup approximation, then exact.
    Oustaloup(OustaloupSpec),
}

/// Simulation settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// The output (and input) sample time `h` in seconds.
    pub dt: f64,
    /// The method for fractional powers.
    pub method: Method,
}

/// What drives the model.
#[derive(Clone, Copy, Debug)]
pub enum Excitation<'a> {
    /// A unit step at `t = 0`.
    Step,
    /// A unit Dirac impulse at `t = 0`: the output is the impulse response `g(t)`.
    Impulse,
    /// Input samples `u_k` at `t_k = k h`, held constant between samples; the model starts at
    /// rest (`u_{-1} = 0`, deviation variables).
    Input(&'a [f64]),
}

/// A simulated response.
#[derive(Clone, Debug, Serialize)]
pub struct Simulation {
    /// Times `k h`, `k = 0..n`.
    pub t: Vec<f64>,
    /// The output at those times.
    pub y: Vec<f64>,
    /// `"exact-state-space"`, `"exact-contour"` or `"oustaloup"`.
    pub method: &'static str,
    /// How the delay was placed and any value that needed a convention.
    pub notes: Vec<String>,
}

/// The largest number of samples of one simulation (about 80 MB of work arrays).
pub const MAX_SAMPLES: usize = 10_000_000;

/// The number of samples `n` of a simulation over `[0, t_end]` at step `dt`
/// (`t_end` is rounded down to a whole number of steps, within `1e-9` of a step).
pub fn sample_count(t_end: f64, dt: f64) -> Result<usize, ModelError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ModelError::InvalidArgument {
            name: "dt",
            value: dt,
            reason: "the time step must be a positive number of seconds".into(),
        });
    }
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err(ModelError::InvalidArgument {
            name: "t_end",
            value: t_end,
            reason: "the horizon must be a number of seconds >= 0".into(),
        });
    }
    let n = (t_end / dt + 1e-9).floor() + 1.0;
    if n > MAX_SAMPLES as f64 {
        return Err(ModelError::InvalidArgument {
            name: "t_end/dt",
            value: n,
            reason: format!("at most {MAX_SAMPLES} samples; increase dt or shorten the horizon"),
        });
    }
    Ok(n as usize)
}

/// Simulates `g` from rest over `[0, t_end]` with step `opts.dt`.
///
/// ```
/// use canalid_lti::continuous::{parse, simulate, Excitation, SimOptions, Method};
/// let g = parse("1/(1+2s)").unwrap();
/// let opts = SimOptions { dt: 0.1, method: Method::Exact };
/// let r = simulate(&g, Excitation::Step, 10.0, &opts).unwrap();
/// assert!((r.y[100] - (1.0 - (-5.0f64).exp())).abs() < 1e-12);
/// ```
pub fn simulate(
    g: &Tf,
    excitation: Excitation<'_>,
    t_end: f64,
    opts: &SimOptions,
) -> Result<Simulation, ModelError> {
    let dt = opts.dt;
    let n = sample_count(t_end, dt)?;
    if let Excitation::Input(u) = excitation {
        if u.len() < n {
            return Err(ModelError::InvalidArgument {
                name: "input samples",
                value: u.len() as f64,
                reason: format!(
                    "{n} samples are needed for {t_end} s at dt = {dt} s; give a longer input or a shorter horizon"
                ),
            });
        }
        if let Some(k) = u[..n].iter().position(|v| !v.is_finite()) {
            return Err(ModelError::InvalidArgument {
                name: "input sample",
                value: u[k],
                reason: format!("input sample {k} (t = {} s) is not finite", k as f64 * dt),
            });
        }
    }
    let mut notes = Vec::new();
    let (d, eps) = split_delay(g.delay, dt);
    if g.delay > 0.0 {
        if eps == 0.0 {
            notes.push(format!("delay {} s = {} steps", g.delay, d));
        } else {
            notes.push(format!(
                "delay {} s = {} steps + {:.6} of a step, applied exactly (kernel evaluated between grid points)",
                g.delay, d, eps
            ));
        }
    }
    let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    // A delay longer than the horizon: the response is zero over the whole horizon.
    let d = (d as usize).min(n);
    let m = n.saturating_sub(d);
    let kind = match excitation {
        Excitation::Impulse => Kind::Impulse,
        _ => Kind::Step,
    };
    let (kernel, method) = if m == 0 {
        (Vec::new(), "exact")
    } else {
        kernel(
            &g.without_delay(),
            kind,
            eps * dt,
            dt,
            m,
            opts.method,
            &mut notes,
        )?
    };
    let mut y = vec![0.0; n];
    match excitation {
        Excitation::Step | Excitation::Impulse => y[d..].copy_from_slice(&kernel),
        Excitation::Input(u) => {
            let du: Vec<f64> = (0..m)
                .map(|j| u[j] - if j == 0 { 0.0 } else { u[j - 1] })
                .collect();
            let c = convolve(&du, &kernel);
            y[d..].copy_from_slice(&c[..m]);
            notes.push(
                "input held constant between samples (zero-order hold), model at rest before t = 0"
                    .into(),
            );
        }
    }
    if let Some(k) = y.iter().position(|v| !v.is_finite()) {
        // An unstable model over a long horizon, or a realisation beyond double precision:
        // a response with an infinity or NaN in it is not a result.
        return Err(ModelError::Unsupported {
            reason: format!(
                "the response overflows double precision at t = {:.6e} s (sample {k}); simulate a shorter horizon, or a model whose coefficients are not this large",
                t[k]
            ),
        });
    }
    Ok(Simulation {
        t,
        y,
        method,
        notes,
    })
}

/// The delay `tau = (d + eps) h` split into whole steps `d` and a fraction `0 <= eps < 1` of
/// a step; a fraction within `1e-9` of a whole step is that step (module docs).
fn split_delay(tau: f64, h: f64) -> (f64, f64) {
    let ratio = tau / h;
    let d = ratio.floor();
    let eps = ratio - d;
    if eps > 1.0 - 1e-9 {
        (d + 1.0, 0.0)
    } else if eps < 1e-9 {
        (d, 0.0)
    } else {
        (d, eps)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Kind {
    Step,
    Impulse,
}

/// The kernel (step or impulse response of `g`, no delay) at `m h - shift`, `m = 0..count`,
/// `0 <= shift < h`; zero at negative times.
pub(crate) fn kernel(
    g: &Tf,
    kind: Kind,
    shift: f64,
    dt: f64,
    count: usize,
    method: Method,
    notes: &mut Vec<String>,
) -> Result<(Vec<f64>, &'static str), ModelError> {
    let excess = g.high_frequency_excess().unwrap_or(f64::NEG_INFINITY);
    let limit = match kind {
        Kind::Step => 1.0,
        Kind::Impulse => 0.0,
    };
    if excess > 1e-12 && (g.is_integer_order() || excess >= limit) {
        return Err(ModelError::Improper { excess });
    }
    if g.num.is_zero() {
        return Ok((vec![0.0; count], "exact"));
    }
    let times: Vec<f64> = (0..count).map(|k| k as f64 * dt - shift).collect();
    match method {
        Method::Oustaloup(spec) if !g.is_integer_order() => {
            spec.validate()?;
            let ss = oustaloup_realization(g, &spec)?;
            notes.push(format!(
                "fractional powers replaced by Oustaloup approximations on [{}, {}] rad/s with {} poles each",
                spec.w_low,
                spec.w_high,
                2 * spec.order + 1
            ));
            Ok((ss_kernel(&ss, kind, &times, dt, notes), "oustaloup"))
        }
        _ if g.is_integer_order() => {
            let ss = StateSpace::from_integer_tf(g)?;
            Ok((ss_kernel(&ss, kind, &times, dt, notes), "exact-state-space"))
        }
        _ => Ok((contour_kernel(g, kind, &times, dt, notes)?, "exact-contour")),
    }
}

/// A single-input single-output state-space model `x' = A x + B u`, `y = C x + D u`.
#[derive(Clone, Debug)]
pub(crate) struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub c: DVector<f64>,
    pub d: f64,
}

impl StateSpace {
    fn gain(d: f64) -> Self {
        StateSpace {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d,
        }
    }

    fn order(&self) -> usize {
        self.b.len()
    }

    /// Controllable canonical form of an integer-order proper `N/D`.
    pub fn from_integer_tf(g: &Tf) -> Result<Self, ModelError> {
        let low = g
            .num
            .lowest()
            .map(|t| t.power)
            .unwrap_or(0.0)
            .min(g.den.lowest().map(|t| t.power).unwrap_or(0.0));
        let coeffs = |p: &FracPoly| -> Vec<f64> {
            let top = p
                .leading()
                .map(|t| (t.power - low).round() as usize)
                .unwrap_or(0);
            let mut c = vec![0.0; top + 1];
            for t in p.terms() {
                c[(t.power - low).round() as usize] += t.coef;
            }
            c
        };
        // The realisation has the order of the denominator; refuse it before allocating an
        // order x order matrix for a degree no root finder or matrix exponential handles.
        let degree = |p: &FracPoly| p.leading().map(|t| t.power - low).unwrap_or(0.0);
        let order = degree(&g.den).max(degree(&g.num));
        if order > MAX_COMMENSURATE_DEGREE as f64 {
            return Err(ModelError::Unsupported {
                reason: format!(
                    "the model has order {order}; orders above {MAX_COMMENSURATE_DEGREE} are not simulated (their poles are not reliable)"
                ),
            });
        }
        let mut a = coeffs(&g.den);
        let mut b = coeffs(&g.num);
        let n = a.len() - 1;
        if b.len() > n + 1 {
            return Err(ModelError::Improper {
                excess: (b.len() - 1 - n) as f64,
            });
        }
        b.resize(n + 1, 0.0);
        let lead = a[n];
        for v in a.iter_mut() {
            *v /= lead;
        }
        for v in b.iter_mut() {
            *v /= lead;
        }
        let d0 = b[n];
        if n == 0 {
            return Ok(Self::gain(d0));
        }
        let mut am = DMatrix::zeros(n, n);
        for i in 0..n - 1 {
            am[(i, i + 1)] = 1.0;
        }
        for j in 0..n {
            am[(n - 1, j)] = -a[j];
        }
        let mut bm = DVector::zeros(n);
        bm[n - 1] = 1.0;
        let cm = DVector::from_iterator(n, (0..n).map(|i| b[i] - d0 * a[i]));
        Ok(StateSpace {
            a: am,
            b: bm,
            c: cm,
            d: d0,
        })
    }

    /// `(s + z)/(s + p)` times `k`.
    fn section(k: f64, z: f64, p: f64) -> Self {
        StateSpace {
            a: DMatrix::from_element(1, 1, -p),
            b: DVector::from_element(1, 1.0),
            c: DVector::from_element(1, k * (z - p)),
            d: k,
        }
    }

    /// `1/s`.
    fn integrator() -> Self {
        StateSpace {
            a: DMatrix::zeros(1, 1),
            b: DVector::from_element(1, 1.0),
            c: DVector::from_element(1, 1.0),
            d: 0.0,
        }
    }

    /// `other` after `self` (the output of `self` drives `other`).
    fn then(&self, other: &StateSpace) -> StateSpace {
        let (n1, n2) = (self.order(), other.order());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        let bc = &other.b * self.c.transpose();
        a.view_mut((n1, 0), (n2, n1)).copy_from(&bc);
        let mut b = DVector::zeros(n1 + n2);
        b.rows_mut(0, n1).copy_from(&self.b);
        b.rows_mut(n1, n2).copy_from(&(&other.b * self.d));
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&(&self.c * other.d));
        c.rows_mut(n1, n2).copy_from(&other.c);
        StateSpace {
            a,
            b,
            c,
            d: self.d * other.d,
        }
    }

    /// `self + other` (same input, outputs added).
    fn plus(&self, other: &StateSpace) -> StateSpace {
        let (n1, n2) = (self.order(), other.order());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        let mut b = DVector::zeros(n1 + n2);
        b.rows_mut(0, n1).copy_from(&self.b);
        b.rows_mut(n1, n2).copy_from(&other.b);
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&self.c);
        c.rows_mut(n1, n2).copy_from(&other.c);
        StateSpace {
            a,
            b,
            c,
            d: self.d + other.d,
        }
    }

    fn scaled(&self, k: f64) -> StateSpace {
        StateSpace {
            c: &self.c * k,
            d: self.d * k,
            ..self.clone()
        }
    }

    /// The inverse system (needs `d != 0`).
    fn inverse(&self) -> Option<StateSpace> {
        if self.d == 0.0 || !self.d.is_finite() {
            return None;
        }
        let di = 1.0 / self.d;
        Some(StateSpace {
            a: &self.a - &self.b * self.c.transpose() * di,
            b: &self.b * di,
            c: &self.c * (-di),
            d: di,
        })
    }
}

/// `s^{-x}`, `x >= 0`: whole integrators and the Oustaloup approximation of the fraction.
fn inverse_power(x: f64, spec: &OustaloupSpec) -> StateSpace {
    let whole = x.floor();
    let frac = x - whole;
    let mut ss = StateSpace::gain(1.0);
    if frac > 1e-12 {
        // s^{-f} ~ (1/K) prod (s + w_k)/(s + w'_k): zeros and poles swap.
        let (k, zeros, poles) = oustaloup::factors(frac, spec);
        for (i, (z, p)) in zeros.iter().zip(&poles).enumerate() {
            // The gain goes on the first section only.
            let ki = if i == 0 { 1.0 / k } else { 1.0 };
            ss = ss.then(&StateSpace::section(ki, *p, *z));
        }
    }
    for _ in 0..whole as usize {
        ss = ss.then(&StateSpace::integrator());
    }
    ss
}

/// A state-space model of `g` with every fractional power approximated (Oustaloup):
/// `G = N' D'^{-1}` with `N' = N/s^{p}`, `D' = D/s^{p}` (`p` the highest power of `D`), both
/// sums of `c s^{-x}` terms, realised term by term and combined in state space (no
/// polynomial expansion, whose coefficients would span dozens of decades).
fn oustaloup_realization(g: &Tf, spec: &OustaloupSpec) -> Result<StateSpace, ModelError> {
    let top = g.den.leading().map(|t| t.power).unwrap_or(0.0);
    let side = |p: &FracPoly| -> Result<StateSpace, ModelError> {
        let mut acc: Option<StateSpace> = None;
        for t in p.terms() {
            let x = top - t.power;
            if x < -1e-12 {
                return Err(ModelError::Improper { excess: -x });
            }
            let term = inverse_power(x.max(0.0), spec).scaled(t.coef);
            acc = Some(match acc {
                None => term,
                Some(a) => a.plus(&term),
            });
        }
        Ok(acc.unwrap_or_else(|| StateSpace::gain(0.0)))
    };
    let n = side(&g.num)?;
    let d = side(&g.den)?;
    let di = d.inverse().ok_or_else(|| ModelError::Unsupported {
        reason:
            "the Oustaloup realisation of the denominator has no direct term; use the exact method"
                .into(),
    })?;
    Ok(di.then(&n))
}

/// The kernel of a state-space model on `times` (uniform, step `dt`, first value in
/// `(-dt, 0]`), by exact steps of the augmented exponential.
fn ss_kernel(
    ss: &StateSpace,
    kind: Kind,
    times: &[f64],
    dt: f64,
    notes: &mut Vec<String>,
) -> Vec<f64> {
    let n = ss.order();
    let mut out = vec![0.0; times.len()];
    if n == 0 {
        if kind == Kind::Step {
            for (o, t) in out.iter_mut().zip(times) {
                if *t >= 0.0 {
                    *o = ss.d;
                }
            }
        } else if ss.d != 0.0 {
            notes.push(format!(
                "the direct term {} delta(t) of the impulse response is not shown",
                ss.d
            ));
        }
        return out;
    }
    if kind == Kind::Impulse && ss.d != 0.0 {
        notes.push(format!(
            "the direct term {} delta(t) of the impulse response is not shown",
            ss.d
        ));
    }
    let mut m = DMatrix::zeros(n + 1, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(&ss.a);
    m.view_mut((0, n), (n, 1)).copy_from(&ss.b);
    let step = (&m * dt).exp();
    let first = times.iter().position(|t| *t >= 0.0).unwrap_or(times.len());
    if first == times.len() {
        return out;
    }
    // Augmented state z = [x; u]: the step has u = 1, x(0) = 0; the impulse x(0+) = B, u = 0.
    let mut z = DVector::zeros(n + 1);
    match kind {
        Kind::Step => z[n] = 1.0,
        Kind::Impulse => z.rows_mut(0, n).copy_from(&ss.b),
    }
    let t0 = times[first];
    if t0 > 0.0 {
        z = (&m * t0).exp() * z;
    }
    for k in first..times.len() {
        let x = z.rows(0, n);
        out[k] = ss.c.dot(&x) + if kind == Kind::Step { ss.d } else { 0.0 };
        z = &step * &z;
    }
    out
}

/// The roots of the polynomial `c` (highest power first), kept for the polynomials met
/// last: the step and the ramp response of a block, at a step and at half of it, share the
/// polynomial `P` of their denominators (`D` and `s D`), and its roots (an eigenvalue
/// problem of the commensurate degree, up to 400) cost more than the rest of the
/// simulation. Keyed by the exact bits of the coefficients; at most 64 polynomials kept.
fn roots_kept(c: &[f64]) -> Vec<Complex64> {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    type Kept = Mutex<HashMap<Vec<u64>, Vec<Complex64>>>;
    static KEPT: OnceLock<Kept> = OnceLock::new();
    let key: Vec<u64> = c.iter().map(|v| v.to_bits()).collect();
    let kept = KEPT.get_or_init(|| Mutex::new(HashMap::new()));
    // A poisoned lock (a panic elsewhere while holding it) only loses the memo.
    if let Ok(m) = kept.lock() {
        if let Some(r) = m.get(&key) {
            return r.clone();
        }
    }
    let r = crate::poly::roots(c);
    if let Ok(mut m) = kept.lock() {
        if m.len() >= 64 {
            m.clear();
        }
        m.insert(key, r.clone());
    }
    r
}

/// Principal-sheet poles of `1/D(s)` (zeros of `D` with `|arg s| < pi`, `s != 0`).
fn principal_poles(den: &FracPoly) -> Result<Vec<Complex64>, ModelError> {
    let terms = den.terms();
    if terms.len() <= 1 {
        return Ok(Vec::new());
    }
    let on_cut = |th: f64| (th.abs() - std::f64::consts::PI).abs() < 1e-9;
    if terms.len() == 2 {
        // a s^p + b s^r = 0  <=>  s^alpha = -b/a, alpha = p - r.
        let (lo, hi) = (terms[0], terms[1]);
        let alpha = hi.power - lo.power;
        let rho = -lo.coef / hi.coef;
        let r = rho.abs().powf(1.0 / alpha);
        let base = if rho < 0.0 { std::f64::consts::PI } else { 0.0 };
        let mut out = Vec::new();
        let kmax = (alpha / 2.0).ceil() as i64 + 1;
        for k in -kmax..=kmax {
            let th = (base + 2.0 * std::f64::consts::PI * k as f64) / alpha;
            if th.abs() < std::f64::consts::PI && !on_cut(th) {
                out.push(Complex64::from_polar(r, th));
            }
        }
        return Ok(out);
    }
    // Commensurate orders: all exponents multiples of 1/m, D = s^{p0} P(s^{1/m}).
    let p0 = terms[0].power;
    let (m, degree) = commensurate_degree(terms).ok_or_else(|| ModelError::Unsupported {
        reason: "the exponents of the denominator have no common divisor 1/m with m <= 1000; use the Oustaloup method".into(),
    })?;
    if degree > MAX_COMMENSURATE_DEGREE {
        return Err(ModelError::Unsupported {
            reason: format!(
                "the denominator is a polynomial of degree {degree} in s^(1/{m}); above 400 its roots are not reliable, use the Oustaloup method"
            ),
        });
    }
    // Coefficients highest power first, as `poly::roots` takes them.
    let mut c = vec![0.0; degree + 1];
    for t in terms {
        let i = ((t.power - p0) * m as f64).round() as usize;
        c[degree - i] += t.coef;
    }
    let mut out: Vec<Complex64> = Vec::new();
    let limit = std::f64::consts::PI / m as f64;
    for lam in roots_kept(&c) {
        if lam.norm() == 0.0 {
            continue;
        }
        let th = lam.arg();
        if th.abs() < limit * (1.0 - 1e-9) {
            let mut s = Complex64::from_polar(lam.norm().powi(m as i32), th * m as f64);
            // Newton on D itself: the polynomial roots lose digits for large degrees.
            let dd = den.derivative();
            for _ in 0..4 {
                let f = den.eval(s);
                let fp = dd.eval(s);
                if fp.norm() > 0.0 {
                    let step = f / fp;
                    if step.is_finite() && step.norm() < 0.1 * s.norm() {
                        s -= step;
                    }
                }
            }
            if !on_cut(s.arg()) && !out.iter().any(|q| (q - s).norm() < 1e-9 * s.norm()) {
                out.push(s);
            }
        }
    }
    Ok(out)
}

/// `L` of the contour rule: errors `e^{-L}`.
const CONTOUR_L: f64 = 30.0;
/// Nodes of the contour rule on each half of the parabola (see the module notes).
const CONTOUR_N: usize = 20;
/// The ratio `t_b/t_a` of a time window.
const WINDOW: f64 = 2.0;
/// Steps of the exponentials' recurrence between two exact evaluations.
const RESEED: usize = 16;

/// The inverse Laplace transform of `F(s) - sum_p R_p/(s - p)` plus the pole terms, on
/// uniform positive `times`.
pub(crate) fn inverse_laplace(
    f: &dyn Fn(Complex64) -> Complex64,
    poles: &[(Complex64, Complex64)],
    times: &[f64],
) -> Vec<f64> {
    inverse_laplace_with(f, poles, times, CONTOUR_L, CONTOUR_N)
}

/// [`inverse_laplace`] with the rule's `L` and node count given (for the convergence study).
pub(crate) fn inverse_laplace_with(
    f: &dyn Fn(Complex64) -> Complex64,
    poles: &[(Complex64, Complex64)],
    times: &[f64],
    big_l: f64,
    nodes: usize,
) -> Vec<f64> {
    let mut out = vec![0.0; times.len()];
    let h = 2.0 * std::f64::consts::PI / big_l;
    let smooth = |z: Complex64| -> Complex64 {
        let mut v = f(z);
        for (p, r) in poles {
            v -= r / (z - p);
        }
        v
    };
    let mut i = 0;
    let mut w = vec![Complex64::new(0.0, 0.0); nodes + 1];
    let mut zs = vec![Complex64::new(0.0, 0.0); nodes + 1];
    let mut e = vec![Complex64::new(0.0, 0.0); nodes + 1];
    let mut r = vec![Complex64::new(0.0, 0.0); nodes + 1];
    let mut pole_e = vec![Complex64::new(0.0, 0.0); poles.len()];
    let mut pole_ratio = vec![Complex64::new(0.0, 0.0); poles.len()];
    while i < times.len() {
        let ta = times[i];
        let mut j = i;
        while j + 1 < times.len() && times[j + 1] <= WINDOW * ta {
            j += 1;
        }
        let tb = times[j];
        let mut mu = big_l / (8.0 * tb);
        // Keep the nodes away from the removed poles (cancellation in `smooth`).
        for _ in 0..4 {
            let close = (0..=nodes).any(|k| {
                let u = h * k as f64;
                let z = mu * Complex64::new(1.0, u) * Complex64::new(1.0, u);
                poles
                    .iter()
                    .any(|(p, _)| (z - p).norm() < 1e-6 * p.norm().max(mu))
                    || poles
                        .iter()
                        .any(|(p, _)| (z.conj() - p).norm() < 1e-6 * p.norm().max(mu))
            });
            if !close {
                break;
            }
            mu *= 1.013;
        }
        for k in 0..=nodes {
            let u = h * k as f64;
            let one_iu = Complex64::new(1.0, u);
            let z = mu * one_iu * one_iu;
            let dz = Complex64::new(0.0, 2.0 * mu) * one_iu;
            let weight = if k == 0 { 0.5 } else { 1.0 };
            zs[k] = z;
            w[k] = smooth(z) * dz * (weight * h / std::f64::consts::PI);
        }
        let dt = if j > i { times[i + 1] - times[i] } else { 0.0 };
        for k in 0..=nodes {
            r[k] = (zs[k] * dt).exp();
        }
        for (q, (p, _)) in poles.iter().enumerate() {
            pole_ratio[q] = (p * dt).exp();
        }
        for (step, idx) in (i..=j).enumerate() {
            let t = times[idx];
            // e^{z t} by the recurrence e^{z (t + dt)} = e^{z t} e^{z dt}, restarted from
            // the exponential itself every RESEED steps: the recurrence's relative error
            // grows by about one rounding a step (the 16 steps kept the results of the exact exponentials to 2e-13, 64 steps moved them by 1e-11), and the
            // complex exponentials (the cost of the rule) are RESEED times fewer.
            if step % RESEED == 0 {
                for k in 0..=nodes {
                    e[k] = (zs[k] * t).exp();
                }
                for (q, (p, _)) in poles.iter().enumerate() {
                    pole_e[q] = (p * t).exp();
                }
            }
            let mut acc = 0.0;
            for k in 0..=nodes {
                acc += (w[k] * e[k]).im;
                e[k] *= r[k];
            }
            let mut res = Complex64::new(0.0, 0.0);
            for (q, (_, rp)) in poles.iter().enumerate() {
                res += rp * pole_e[q];
                pole_e[q] *= pole_ratio[q];
            }
            out[idx] = acc + res.re;
        }
        i = j + 1;
    }
    out
}

/// The kernel of a fractional model by the contour inverse Laplace transform.
fn contour_kernel(
    g: &Tf,
    kind: Kind,
    times: &[f64],
    dt: f64,
    notes: &mut Vec<String>,
) -> Result<Vec<f64>, ModelError> {
    let poles = principal_poles(&g.den)?;
    let dd = g.den.derivative();
    let excess = g.high_frequency_excess().unwrap_or(f64::NEG_INFINITY);
    let (ln, ld) = (g.num.leading(), g.den.leading());
    let lead_ratio = match (ln, ld) {
        (Some(a), Some(b)) => a.coef / b.coef,
        _ => 0.0,
    };
    // The power of 1/s: 1 for the step, 0 for the impulse, 2 for the ramp.
    let build = |k: i32| -> Result<Vec<(Complex64, Complex64)>, ModelError> {
        let mut out = Vec::new();
        for &p in &poles {
            let dp = dd.eval(p);
            if dp.norm() < 1e-10 * (1.0 + g.den.eval(p * 2.0).norm() / p.norm()) {
                return Err(ModelError::Unsupported {
                    reason: format!("the denominator has a repeated root at s = {p}; the contour method needs simple poles, use the Oustaloup method"),
                });
            }
            out.push((p, g.num.eval(p) / (p.powi(k) * dp)));
        }
        Ok(out)
    };
    let direct = if excess.abs() < 1e-12 {
        lead_ratio
    } else {
        0.0
    };
    let k = match kind {
        Kind::Step => 1,
        Kind::Impulse => 0,
    };
    let f = move |z: Complex64| -> Complex64 {
        let v = g.num.eval(z) / g.den.eval(z);
        if k == 1 {
            v / z
        } else {
            v - direct
        }
    };
    let res = build(k)?;
    let positive: Vec<usize> = (0..times.len()).filter(|&i| times[i] > 0.0).collect();
    let pt: Vec<f64> = positive.iter().map(|&i| times[i]).collect();
    let vals = inverse_laplace(&f, &res, &pt);
    let mut out = vec![0.0; times.len()];
    for (v, &i) in vals.iter().zip(&positive) {
        out[i] = *v;
    }
    if let Some(i0) = times.iter().position(|t| *t == 0.0) {
        // The value at t = 0 exactly (the delay falls on a grid point).
        out[i0] = match kind {
            Kind::Step if excess < -1e-12 => 0.0,
            Kind::Step if excess.abs() <= 1e-12 => lead_ratio,
            Kind::Step => {
                let ramp = move |z: Complex64| g.num.eval(z) / (g.den.eval(z) * z * z);
                let r = inverse_laplace(&ramp, &build(2)?, &[dt])[0];
                notes.push(format!(
                    "the step response is infinite at t = delay; the value there is its mean over the first step ({})",
                    r / dt
                ));
                r / dt
            }
            Kind::Impulse if excess < -1.0 - 1e-12 => 0.0,
            Kind::Impulse if (excess + 1.0).abs() <= 1e-12 => lead_ratio,
            Kind::Impulse => {
                let s1 = inverse_laplace(
                    &move |z: Complex64| g.num.eval(z) / g.den.eval(z) / z,
                    &build(1)?,
                    &[dt],
                )[0];
                let v = (s1 - direct) / dt;
                notes.push(format!(
                    "the impulse response is infinite at t = delay; the value there is its mean over the first step ({v})"
                ));
                v
            }
        };
    }
    if kind == Kind::Impulse && direct != 0.0 {
        notes.push(format!(
            "the direct term {direct} delta(t) of the impulse response is not shown"
        ));
    }
    Ok(out)
}

// Full linear convolution truncated to `a.len()`: direct below 4096 samples, FFT above.
pub(crate) use crate::numerics::convolution::convolve;

/// The largest degree of the polynomial `P` in `D = s^{p0} P(s^{1/m})` whose roots the exact
/// fractional simulation computes (beyond it they are not reliable).
pub const MAX_COMMENSURATE_DEGREE: usize = 400;

/// For terms with exponents `p0 < p1 < ...`: the least `m <= 1000` with every `p_i - p0` a
/// multiple of `1/m`, and the degree `(p_max - p0) m` of `P` in `D = s^{p0} P(s^{1/m})`
/// (`None` when there is no such `m`). The exact simulation of a fractional model needs
/// the degree of its denominator at most [`MAX_COMMENSURATE_DEGREE`].
pub fn commensurate_degree(terms: &[super::tf::Term]) -> Option<(usize, usize)> {
    let p0 = terms.first()?.power;
    let span = terms.last().map(|t| t.power).unwrap_or(0.0) - p0;
    let m = (1..=1000usize).find(|&m| {
        terms.iter().all(|t| {
            let x = (t.power - p0) * m as f64;
            (x - x.round()).abs() < 1e-7
        })
    })?;
    Some((m, (span * m as f64).round() as usize))
}

/// The exact tail of the first-order-hold ("hat") response of an integer-order model.
///
/// The hat of half-width `h` centred at `t = 0`, `hat(t) = max(0, 1 - |t|/h)`, is the basis
/// function of a signal held piecewise linearly on the grid `t_k = k h`. Through
/// `g = G e^{-tau s}` (`G` rational with the realisation `x' = A x + B v`, `y = C x + D v`)
/// its response `w(t)` is, once the delayed hat has passed (`t >= tau + h`), the free
/// response of the state the hat left behind:
///
/// ```text
/// w(m h) = C Phi^(m - M) xi,    m >= M = min { m : m h >= tau + h },
/// Phi = e^{A h},   xi = e^{A (M h - tau - h)} x_hat,
/// x_hat = int_{-h}^{h} e^{A (h - s)} B hat(s) ds,
/// ```
///
/// so that a convolution `sum_{m >= M} e_{k-m} w_m` is the state recursion
/// `z_{k+1} = Phi z_k + xi e_{k+1-M}`, `sum = C z_k`: `O(n)` work over `n` steps instead of
/// `O(n^2)`. `x_hat` is the state of the augmented system `[x; v; v']` (`v'' = 0`) driven by
/// the slope `1/h` for `h`, then `-1/h` for `h` (the block exponential of Van Loan,
/// *IEEE Trans. Autom. Control* 23, 1978). The delay is split as [`simulate`] splits it (a
/// fraction within `1e-9` of a whole step is that step), so the tail continues the hold
/// weights built from simulated step and ramp responses.
#[derive(Clone, Debug)]
pub struct HoldTail {
    /// `M`, the first index of the tail.
    pub start: usize,
    /// The state dimension `n` (0: the tail is zero).
    pub order: usize,
    /// `Phi = e^{A h}`, row-major `n x n`.
    pub phi: Vec<f64>,
    /// The output row `C`.
    pub c: Vec<f64>,
    /// The state `xi` at `t = M h`.
    pub xi: Vec<f64>,
}

/// The [`HoldTail`] of `g` at the step `h`; `None` for a fractional model (no finite state)
/// or a step that is not a positive number.
pub fn hold_tail(g: &Tf, h: f64) -> Result<Option<HoldTail>, ModelError> {
    if !(g.is_integer_order() && h.is_finite() && h > 0.0 && g.delay.is_finite()) {
        return Ok(None);
    }
    let (d, eps) = split_delay(g.delay, h);
    if d > MAX_SAMPLES as f64 {
        return Ok(None);
    }
    let (start, delta) = if eps == 0.0 {
        (d as usize + 1, 0.0)
    } else {
        (d as usize + 2, (1.0 - eps) * h)
    };
    let ss = StateSpace::from_integer_tf(&g.without_delay())?;
    let n = ss.order();
    if n == 0 {
        return Ok(Some(HoldTail {
            start,
            order: 0,
            phi: Vec::new(),
            c: Vec::new(),
            xi: Vec::new(),
        }));
    }
    let mut m = DMatrix::zeros(n + 2, n + 2);
    m.view_mut((0, 0), (n, n)).copy_from(&ss.a);
    m.view_mut((0, n), (n, 1)).copy_from(&ss.b);
    m[(n, n + 1)] = 1.0;
    let e = (&m * h).exp();
    // Rising half of the hat (v from 0 to 1), then the falling half (v from 1 to 0).
    let mut z = DVector::zeros(n + 2);
    z[n + 1] = 1.0 / h;
    z = &e * z;
    z[n] = 1.0;
    z[n + 1] = -1.0 / h;
    z = &e * z;
    let x_hat: DVector<f64> = z.rows(0, n).into_owned();
    let xi = if delta > 0.0 {
        (&ss.a * delta).exp() * x_hat
    } else {
        x_hat
    };
    let phi: Vec<f64> = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| e[(i, j)])
        .collect();
    if phi.iter().chain(xi.iter()).any(|v| !v.is_finite()) {
        return Ok(None);
    }
    Ok(Some(HoldTail {
        start,
        order: n,
        phi,
        c: ss.c.iter().copied().collect(),
        xi: xi.iter().copied().collect(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::parse;
    use mittagleffler::MittagLeffler;

    /// The hold tail continues the hat weights `(R_{m+1} - 2 R_m + R_{m-1})/h` built from the
    /// simulated ramp response (an independent computation: the augmented ZOH exponential
    /// stepped grid point to grid point) to rounding: the weights are second differences of
    /// ramp values up to `|R| ~ K t`, so their rounding is ~`1e-16 |R|/h`, far below the
    /// `1e-10` of the largest weight asked here.
    #[test]
    fn hold_tail_continues_the_simulated_hat_weights() {
        let cases = [
            ("2*exp(-1.3*s)/((1+3*s)*(1+0.5*s))", 0.2), // fractional delay step
            ("(2*s+1)/(s+1)*exp(-0.4*s)", 0.2),         // biproper, whole-step delay
            (
                "(40+0.1/s)*0.04*exp(-240*s)*(1-480*s)/((1+450*s)*(1+20*s))",
                7.3,
            ),
            ("1/(s^2+0.2*s+1)", 0.05), // lightly damped, no delay
            ("3/s", 0.1),              // a pure integrator
        ];
        for (expr, h) in cases {
            let g = parse(expr).unwrap();
            let n = 400;
            let ramp = g.mul(&parse("1/s").unwrap());
            let r = simulate(&ramp, Excitation::Step, (n + 1) as f64 * h, &opts(h))
                .unwrap()
                .y;
            let rr = |m: usize| if m == 0 { 0.0 } else { r[m] };
            let w: Vec<f64> = (1..n)
                .map(|m| (rr(m + 1) - 2.0 * rr(m) + rr(m - 1)) / h)
                .collect();
            let big = w.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let tail = hold_tail(&g, h).unwrap().expect("integer order");
            let nx = tail.order;
            let mut x = tail.xi.clone();
            for m in tail.start..n {
                let wm: f64 = tail.c.iter().zip(&x).map(|(a, b)| a * b).sum();
                assert!(
                    (wm - w[m - 1]).abs() <= 1e-10 * big,
                    "{expr}: w_{m} = {} by the tail, {} from the ramp",
                    wm,
                    w[m - 1]
                );
                x = (0..nx)
                    .map(|i| (0..nx).map(|j| tail.phi[i * nx + j] * x[j]).sum())
                    .collect();
            }
            // Before the tail starts the hat is still passing: the first weight of the tail
            // is the first one the free response gives, not earlier.
            let delay_steps = g.delay / h;
            assert!(tail.start as f64 >= delay_steps + 1.0 - 1e-9, "{expr}");
            assert!((tail.start as f64) < delay_steps + 2.0, "{expr}");
        }
        assert!(hold_tail(&parse("1/(1+s^0.5)").unwrap(), 0.1)
            .unwrap()
            .is_none());
    }

    fn opts(dt: f64) -> SimOptions {
        SimOptions {
            dt,
            method: Method::Exact,
        }
    }

    fn ml(alpha: f64, beta: f64, z: f64) -> f64 {
        z.mittag_leffler(alpha, beta).unwrap().re
    }

    #[test]
    fn reference_erfcx_table_alpha_half() {
        // Step of 1/(s^0.5 + 1) is 1 - erfcx(sqrt t); reference table of erfcx.
        let g = parse("1/(1+s^0.5)").unwrap();
        let table = [
            (0.5, 0.6156903442),
            (1.0, 0.4275835762),
            (2.0, 0.2553956763),
            (3.0, 0.1790011512),
            (5.0, 0.1107046377),
        ];
        let times: Vec<f64> = table.iter().map(|(x, _)| x * x).collect();
        let mut notes = Vec::new();
        for (t, (_, e)) in times.iter().zip(&table) {
            // A one-point grid at t: the kernel at m h - shift with h = t, shift = 0.
            let (k, _) = kernel(&g, Kind::Step, 0.0, *t, 2, Method::Exact, &mut notes).unwrap();
            // The table has 10 digits.
            assert!(
                (k[1] - (1.0 - e)).abs() < 1e-10,
                "t={t}: {} vs {}",
                k[1],
                1.0 - e
            );
        }
    }

    #[test]
    fn reference_canal_oracles() {
        // K = 1, T = 300, alpha = 0.8 (reference §6.4, 12 digits).
        let step = parse("1/(300 s^0.8 + 1)").unwrap();
        let ramp = parse("1/(s (300 s^0.8 + 1))").unwrap();
        let rows = [
            (100.0, 0.130906421492, 7.46385804003),
            (300.0, 0.281413470081, 49.8216373721),
            (1000.0, 0.555958719081, 356.493538722),
            (3000.0, 0.812076152528, 1784.76903685),
        ];
        let r1 = simulate(&step, Excitation::Step, 3000.0, &opts(100.0)).unwrap();
        let r2 = simulate(&ramp, Excitation::Step, 3000.0, &opts(100.0)).unwrap();
        for (t, a, b) in rows {
            let k = (t / 100.0) as usize;
            assert!((r1.y[k] - a).abs() < 1e-11, "t={t}: {} vs {a}", r1.y[k]);
            // Printed to 12 significant digits.
            assert!((r2.y[k] - b).abs() < 1e-9 * b, "t={t}: {} vs {b}", r2.y[k]);
        }
    }

    #[test]
    fn a_delay_longer_than_the_horizon_gives_zero() {
        // exp(-2 s)/(s+1) over 1 s: nothing has arrived yet (this panicked before).
        let g = parse("exp(-2*s)/(s+1)").unwrap();
        for ex in [Excitation::Step, Excitation::Impulse] {
            let r = simulate(&g, ex, 1.0, &opts(0.01)).unwrap();
            assert_eq!(r.y.len(), 101);
            assert!(r.y.iter().all(|&v| v == 0.0));
        }
        let u = vec![1.0; 101];
        let r = simulate(&g, Excitation::Input(&u), 1.0, &opts(0.01)).unwrap();
        assert!(r.y.iter().all(|&v| v == 0.0));
        // A delay of exactly the horizon: only the last sample could differ, and the step
        // response there is 1 - e^0 = 0.
        let g = parse("exp(-1*s)/(s+1)").unwrap();
        let r = simulate(&g, Excitation::Step, 1.0, &opts(0.01)).unwrap();
        assert!(r.y.iter().all(|&v| v.abs() < 1e-12));
        // The fractional one of paper 001 over 1 s with its 1.05 s delay.
        let g = Tf::fractional_fopdt(2.056, 4.0, 0.91, 1.05).unwrap();
        let r = simulate(&g, Excitation::Step, 1.0, &opts(0.001)).unwrap();
        assert!(r.y.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn a_sum_over_one_denominator_keeps_it() {
        // 100 equal lags: 100 (1 - e^{-t}), not the (s+1)^100 that simulated to 1e71.
        let text = format!("{}0", "1/(s+1)+".repeat(100));
        let g = parse(&text).unwrap();
        assert_eq!(g.den.terms().len(), 2);
        let r = simulate(&g, Excitation::Step, 5.0, &opts(0.01)).unwrap();
        for (t, y) in r.t.iter().zip(&r.y) {
            assert!((y - 100.0 * (1.0 - (-t).exp())).abs() < 1e-9, "t {t}: {y}");
        }
    }

    #[test]
    fn an_overflowing_response_is_an_error() {
        // e^{700 t} passes 1.8e308 near t = 1.014 s.
        let g = parse("1/(s-700)").unwrap();
        let e = simulate(&g, Excitation::Step, 2.0, &opts(0.01)).unwrap_err();
        assert!(e.to_string().contains("overflows"), "{e}");
    }

    #[test]
    fn orders_beyond_the_limit_are_refused_before_allocating() {
        // 1/(1+s^3000) ran 43 s and 1/(1+s^100000) tried to allocate 80 GB.
        for d in [401u32, 1000] {
            let g = Tf::from_pairs(&[(1.0, 0.0)], &[(1.0, 0.0), (1.0, d as f64)], 0.0).unwrap();
            let e = simulate(&g, Excitation::Step, 1.0, &opts(0.01)).unwrap_err();
            assert!(e.to_string().contains("400"), "{e}");
        }
        let g = Tf::from_pairs(&[(1.0, 0.0)], &[(1.0, 0.0), (1.0, 20.0)], 0.0).unwrap();
        assert!(simulate(&g, Excitation::Step, 1.0, &opts(0.01)).is_ok());
    }

    #[test]
    fn acceptance_fractional_fopdt_against_mittag_leffler() {
        // 2.056/(1+4 s^0.91) e^{-1.05 s} at the default step (t_end/1000 = 0.04 s): the delay
        // is 26.25 steps, so every kernel value sits between grid points.
        let (k, t, a, tau) = (2.056, 4.0, 0.91, 1.05);
        let g = Tf::fractional_fopdt(k, t, a, tau).unwrap();
        let r = simulate(&g, Excitation::Step, 40.0, &opts(0.04)).unwrap();
        let mut worst = 0.0f64;
        for (ti, yi) in r.t.iter().zip(&r.y) {
            let exact = if *ti > tau {
                k * (1.0 - ml(a, 1.0, -(ti - tau).powf(a) / t))
            } else {
                0.0
            };
            worst = worst.max((yi - exact).abs());
        }
        // Acceptance 1e-3 K, aim 1e-5 K; the method gives ~1e-12.
        assert!(worst < 1e-10 * k, "max error {worst}");
        assert_eq!(r.method, "exact-contour");
    }

    #[test]
    fn fractional_zero_impulse_and_oscillatory_poles() {
        // K s^beta/(1 + T s^alpha): step (K/T) t^{alpha-beta} E_{alpha, alpha-beta+1}(-t^alpha/T),
        // impulse (K/T) t^{alpha-beta-1} E_{alpha, alpha-beta}(-t^alpha/T). Includes alpha > 1
        // (complex poles on the principal sheet, Table 3's 1.7) and beta = alpha (biproper).
        for (kk, tt, a, b) in [
            (0.291, 1.5, 1.1, 0.88),
            (-0.1, 0.1, 1.7, 0.0),
            (3.0, 10.0, 1.2, 1.2),
            (1.0, 1.0, 1.95, 0.3),
            (1.2, 10.0, 0.9, 0.5),
            (0.5, 2.0, 0.3, 0.0),
        ] {
            let g = Tf::fractional_zero(kk, tt, a, b, 0.0).unwrap();
            let r = simulate(&g, Excitation::Step, 30.0, &opts(0.1)).unwrap();
            let h = simulate(&g, Excitation::Impulse, 30.0, &opts(0.1)).unwrap();
            for i in 1..r.t.len() {
                let t = r.t[i];
                let x = -t.powf(a) / tt;
                let s = kk / tt * t.powf(a - b) * ml(a, a - b + 1.0, x);
                let imp = kk / tt * t.powf(a - b - 1.0) * ml(a, a - b, x);
                assert!(
                    (r.y[i] - s).abs() < 1e-9 * (1.0 + s.abs()),
                    "{a},{b} t={t}: {} vs {s}",
                    r.y[i]
                );
                assert!(
                    (h.y[i] - imp).abs() < 1e-8 * (1.0 + imp.abs()),
                    "{a},{b} t={t}: {} vs {imp}",
                    h.y[i]
                );
            }
        }
    }

    #[test]
    fn integer_systems_against_analytic_responses() {
        // 0.8/((3s+1)(0.5s+1)) e^{-0.337 s}: y = 0.8 (1 - (3 e^{-t/3} - 0.5 e^{-2t})/2.5).
        let g = parse("0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)").unwrap();
        let r = simulate(&g, Excitation::Step, 20.0, &opts(0.01)).unwrap();
        assert_eq!(r.method, "exact-state-space");
        for (t, y) in r.t.iter().zip(&r.y) {
            let s = t - 0.337;
            let exact = if s > 0.0 {
                0.8 * (1.0 - (3.0 * (-s / 3.0).exp() - 0.5 * (-2.0 * s).exp()) / 2.5)
            } else {
                0.0
            };
            assert!((y - exact).abs() < 1e-12, "t={t}");
        }
        // Impulse of the undamped G_{11,5} of eq. (6): 2.827442/((s+0.29)(s^2+67.24)).
        let g = parse("2.827442/((s+0.29)(s^2+67.24))").unwrap();
        let h = simulate(&g, Excitation::Impulse, 40.0, &opts(0.05)).unwrap();
        let (a, w) = (0.29f64, 67.24f64.sqrt());
        for (t, y) in h.t.iter().zip(&h.y) {
            // Partial fractions: K [e^{-a t} - cos(w t) + (a/w) sin(w t)]/(a^2 + w^2).
            let exact = 2.827442 * ((-a * t).exp() - (w * t).cos() + a / w * (w * t).sin())
                / (a * a + w * w);
            assert!((y - exact).abs() < 1e-11, "t={t}");
        }
        // The PI controller of eq. (18): step = 1.051 + 0.3175 t.
        let g = parse("(1.051*s+0.3175)/s").unwrap();
        let r = simulate(&g, Excitation::Step, 10.0, &opts(0.5)).unwrap();
        for (t, y) in r.t.iter().zip(&r.y) {
            assert!((y - (1.051 + 0.3175 * t)).abs() < 1e-12);
        }
    }

    #[test]
    fn contour_agrees_with_state_space_on_integer_models() {
        // The two methods are independent: the contour kernel is called directly on integer
        // models, which `simulate` would send to the state-space method.
        for text in [
            "2/(1+5s)",
            "0.8/((3s+1)(0.5s+1))",
            "(s+2)/((s+1)(s^2+0.4s+4))",
            "1/(s(1+2s))",
        ] {
            let g = parse(text).unwrap();
            let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.05 - 0.013).collect();
            let mut notes = Vec::new();
            let ss = StateSpace::from_integer_tf(&g).unwrap();
            let a = ss_kernel(&ss, Kind::Step, &times, 0.05, &mut notes);
            let b = contour_kernel(&g, Kind::Step, &times, 0.05, &mut notes).unwrap();
            for i in 0..times.len() {
                assert!(
                    (a[i] - b[i]).abs() < 1e-9 * (1.0 + a[i].abs()),
                    "{text} t={}: {} vs {}",
                    times[i],
                    a[i],
                    b[i]
                );
            }
        }
    }

    #[test]
    fn delays_between_grid_points_are_exact() {
        // 1/(1+s) delayed by 0.337 s on a 0.1 s grid: y = 1 - e^{-(t - 0.337)} for t > 0.337.
        let g = parse("1/(1+s) exp(-0.337 s)").unwrap();
        let r = simulate(&g, Excitation::Step, 5.0, &opts(0.1)).unwrap();
        assert!(r.notes[0].contains("3 steps + 0.37"), "{:?}", r.notes);
        for (t, y) in r.t.iter().zip(&r.y) {
            let exact = if *t > 0.337 {
                1.0 - (-(t - 0.337)).exp()
            } else {
                0.0
            };
            assert!((y - exact).abs() < 1e-13, "t={t}");
        }
        // Moving the delay by a tenth of a step moves the response continuously.
        let g2 = parse("1/(1+s) exp(-0.347 s)").unwrap();
        let r2 = simulate(&g2, Excitation::Step, 5.0, &opts(0.1)).unwrap();
        let diff =
            r.y.iter()
                .zip(&r2.y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        assert!(diff > 0.009 && diff < 0.0101, "{diff}");
    }

    #[test]
    fn sampled_input_equals_superposed_steps() {
        // ZOH input: the response to u is the sum of delayed, scaled step responses.
        let g = Tf::fractional_fopdt(2.056, 4.0, 0.91, 1.05).unwrap();
        let dt = 0.1;
        let n = 300;
        let u: Vec<f64> = (0..n)
            .map(|k| {
                if k < 50 {
                    0.0
                } else if k < 120 {
                    1.5
                } else {
                    -0.5
                }
            })
            .collect();
        let r = simulate(&g, Excitation::Input(&u), (n - 1) as f64 * dt, &opts(dt)).unwrap();
        let s = simulate(&g, Excitation::Step, (n - 1) as f64 * dt, &opts(dt)).unwrap();
        for k in 0..n {
            let mut e = 0.0;
            if k >= 50 {
                e += 1.5 * s.y[k - 50];
            }
            if k >= 120 {
                e += -2.0 * s.y[k - 120];
            }
            assert!((r.y[k] - e).abs() < 1e-12, "k={k}");
        }
        // FFT and direct convolution agree.
        let a: Vec<f64> = (0..5000).map(|k| ((k * 7919) % 13) as f64 - 6.0).collect();
        let b: Vec<f64> = (0..5000).map(|k| (-(k as f64) / 900.0).exp()).collect();
        let fft = convolve(&a, &b);
        for i in [0usize, 1, 17, 2500, 4999] {
            let direct: f64 = (0..=i).map(|j| a[j] * b[i - j]).sum();
            assert!((fft[i] - direct).abs() < 1e-9, "i={i}");
        }
    }

    #[test]
    fn multi_term_fractional_denominator_by_roots() {
        // 1/((1 + 4 s^0.5)(1 + s^0.5)) = (4/3)/(... ) partial fractions in s^0.5:
        // 1/((1+4x)(1+x)) = (4/3)/(1+4x) - (1/3)/(1+x), x = s^0.5.
        let g = parse("1/((1+4s^0.5)(1+s^0.5))").unwrap();
        let a = Tf::fractional_fopdt(4.0 / 3.0, 4.0, 0.5, 0.0).unwrap();
        let b = Tf::fractional_fopdt(-1.0 / 3.0, 1.0, 0.5, 0.0).unwrap();
        let r = simulate(&g, Excitation::Step, 20.0, &opts(0.1)).unwrap();
        let ra = simulate(&a, Excitation::Step, 20.0, &opts(0.1)).unwrap();
        let rb = simulate(&b, Excitation::Step, 20.0, &opts(0.1)).unwrap();
        for k in 0..r.y.len() {
            assert!((r.y[k] - ra.y[k] - rb.y[k]).abs() < 1e-10, "k={k}");
        }
        // Complex poles on the principal sheet: (1 + 0.2 s^1.5)(1 + s^0.5); against the
        // Oustaloup realisation in its band (a loose, independent check).
        let g = parse("1/((1+0.2s^1.5)(1+s^0.5))").unwrap();
        let r = simulate(&g, Excitation::Step, 20.0, &opts(0.1)).unwrap();
        let o = simulate(
            &g,
            Excitation::Step,
            20.0,
            &SimOptions {
                dt: 0.1,
                method: Method::Oustaloup(OustaloupSpec {
                    w_low: 1e-4,
                    w_high: 1e4,
                    order: 10,
                }),
            },
        )
        .unwrap();
        let worst =
            r.y.iter()
                .zip(&o.y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
        assert!(worst < 5e-3, "{worst}");
    }

    #[test]
    fn oustaloup_is_close_inside_its_band_and_drifts_outside() {
        let g = Tf::fractional_fopdt(2.056, 4.0, 0.91, 1.05).unwrap();
        let exact = simulate(&g, Excitation::Step, 40.0, &opts(0.04)).unwrap();
        let run = |spec| {
            simulate(
                &g,
                Excitation::Step,
                40.0,
                &SimOptions {
                    dt: 0.04,
                    method: Method::Oustaloup(spec),
                },
            )
            .unwrap()
        };
        let err = |r: &Simulation| {
            r.y.iter()
                .zip(&exact.y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let default = run(OustaloupSpec::default());
        let wide = run(OustaloupSpec {
            w_low: 1e-5,
            w_high: 1e5,
            order: 12,
        });
        let narrow = run(OustaloupSpec {
            w_low: 1e-1,
            w_high: 1e1,
            order: 5,
        });
        assert_eq!(default.method, "oustaloup");
        // Measured: default ~1e-2 K, wide band and high order ~1e-3 K, one decade each side
        // of 1 rad/s ~1e-1 K: the approximation error, not the simulation.
        assert!(
            err(&wide) < err(&default) && err(&default) < err(&narrow),
            "{} {} {}",
            err(&wide),
            err(&default),
            err(&narrow)
        );
        assert!(err(&wide) < 0.01 * 2.056);
    }

    #[test]
    fn improper_and_bad_arguments_are_errors() {
        let g = parse("s^2/(1+s)").unwrap();
        assert!(matches!(
            simulate(&g, Excitation::Step, 1.0, &opts(0.1)),
            Err(ModelError::Improper { .. })
        ));
        let g = parse("1/(1+s)").unwrap();
        assert!(simulate(&g, Excitation::Step, 1.0, &opts(0.0)).is_err());
        assert!(simulate(&g, Excitation::Step, f64::NAN, &opts(0.1)).is_err());
        assert!(simulate(&g, Excitation::Input(&[1.0, 2.0]), 1.0, &opts(0.1)).is_err());
        assert!(simulate(&g, Excitation::Input(&[f64::NAN; 11]), 1.0, &opts(0.1)).is_err());
        // Table 3's s/(1+10 s^0.9) has an infinite step response at 0+: the first value is
        // the mean over the first step, the rest is exact.
        let g = parse("1.2 s/(1+10 s^0.9)").unwrap();
        let r = simulate(&g, Excitation::Step, 10.0, &opts(0.1)).unwrap();
        assert!(r.notes.iter().any(|n| n.contains("infinite")));
        for k in 1..r.y.len() {
            let t = r.t[k];
            let exact = 0.12 * t.powf(-0.1) * ml(0.9, 0.9, -t.powf(0.9) / 10.0);
            assert!((r.y[k] - exact).abs() < 1e-9, "t={t}");
        }
        assert!(r.y[0] > r.y[1]);
    }

    /// Max error of the fractional FOPDT step (acceptance model) against Mittag-Leffler, for
    /// a rule with `L` and `nodes`, on the grid `dt` over 40 s.
    fn study_error(big_l: f64, nodes: usize, dt: f64) -> f64 {
        let g = Tf::fractional_fopdt(2.056, 4.0, 0.91, 0.0).unwrap();
        let f = |z: Complex64| g.num.eval(z) / (g.den.eval(z) * z);
        let times: Vec<f64> = (1..=(40.0 / dt).round() as usize)
            .map(|k| k as f64 * dt)
            .collect();
        let y = inverse_laplace_with(&f, &[], &times, big_l, nodes);
        times
            .iter()
            .zip(&y)
            .map(|(t, v)| (v - 2.056 * (1.0 - ml(0.91, 1.0, -t.powf(0.91) / 4.0))).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn convergence_is_geometric_in_the_nodes_and_free_of_the_step() {
        // The rule's error falls geometrically with (L, N) scaled together (N = 2L/3 keeps
        // (hN)^2 = 1 + 8 Lambda), and does not depend on the time step.
        let e10 = study_error(15.0, 10, 0.04);
        let e15 = study_error(22.5, 15, 0.04);
        let e20 = study_error(30.0, 20, 0.04);
        assert!(
            e10 > 1e-8 && e15 < e10 / 30.0 && e20 < e15 / 30.0,
            "{e10:e} {e15:e} {e20:e}"
        );
        assert!(e20 < 1e-11);
        let coarse = study_error(30.0, 20, 0.4);
        assert!(coarse < 1e-11, "{coarse:e}");
    }

    /// The convergence table of CONTINUOUS.md (print it with
    /// `cargo test -p canalid-lti --release -- --nocapture convergence_table`); asserts the
    /// geometric decrease it documents down to the default rule.
    #[test]
    fn convergence_table() {
        println!("| L | N | max error, dt = 0.04 s | max error, dt = 0.4 s |");
        let mut previous = f64::INFINITY;
        for (l, n) in [
            (6.0, 4),
            (9.0, 6),
            (12.0, 8),
            (15.0, 10),
            (18.0, 12),
            (22.5, 15),
            (27.0, 18),
            (30.0, 20),
            (36.0, 24),
        ] {
            let (fine, coarse) = (study_error(l, n, 0.04), study_error(l, n, 0.4));
            println!("| {l} | {n} | {fine:.1e} | {coarse:.1e} |");
            if n <= 20 {
                // Each row at least 10x better than the last, and the time step irrelevant.
                assert!(
                    fine < previous / 10.0,
                    "N = {n}: {fine:e} after {previous:e}"
                );
                assert!(
                    coarse < 3.0 * fine.max(1e-14),
                    "N = {n}: dt matters ({coarse:e} vs {fine:e})"
                );
                previous = fine;
            }
        }
        assert!(previous < 1e-12);
    }

    /// The figures quoted in CONTINUOUS.md (print them with
    /// `cargo test -p canalid-lti --release -- --nocapture measured_figures`); asserts the
    /// exact method's 1e-12 K and that widening the Oustaloup band lowers its error.
    #[test]
    fn measured_figures() {
        let mut oustaloup_errors = Vec::new();
        let (k, t, a, tau) = (2.056, 4.0, 0.91, 1.05);
        let g = Tf::fractional_fopdt(k, t, a, tau).unwrap();
        let exact = |ti: f64| {
            if ti > tau {
                k * (1.0 - ml(a, 1.0, -(ti - tau).powf(a) / t))
            } else {
                0.0
            }
        };
        for dt in [0.4, 0.04, 0.004] {
            let r = simulate(&g, Excitation::Step, 40.0, &opts(dt)).unwrap();
            let worst =
                r.t.iter()
                    .zip(&r.y)
                    .map(|(ti, y)| (y - exact(*ti)).abs())
                    .fold(0.0, f64::max);
            println!("exact method, dt = {dt}: max error {:.1e} K", worst / k);
            assert!(worst / k < 1e-12, "dt = {dt}: {:e}", worst / k);
        }
        for spec in [
            OustaloupSpec {
                w_low: 1e-1,
                w_high: 1e1,
                order: 5,
            },
            OustaloupSpec::default(),
            OustaloupSpec {
                w_low: 1e-4,
                w_high: 1e4,
                order: 8,
            },
            OustaloupSpec {
                w_low: 1e-5,
                w_high: 1e5,
                order: 12,
            },
        ] {
            let r = simulate(
                &g,
                Excitation::Step,
                40.0,
                &SimOptions {
                    dt: 0.04,
                    method: Method::Oustaloup(spec),
                },
            )
            .unwrap();
            let worst =
                r.t.iter()
                    .zip(&r.y)
                    .map(|(ti, y)| (y - exact(*ti)).abs())
                    .fold(0.0, f64::max);
            println!(
                "oustaloup [{}, {}] N = {}: max error {:.1e} K",
                spec.w_low,
                spec.w_high,
                spec.order,
                worst / k
            );
            oustaloup_errors.push(worst / k);
        }
        for w in oustaloup_errors.windows(2) {
            assert!(w[1] < w[0], "{oustaloup_errors:?}");
        }
    }
}
