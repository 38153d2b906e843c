//! Estimation: ARX by least squares, OE/ARMAX/BJ by the prediction-error method.
//!
//! ## Prediction-error method
//!
//! The parameters minimise the mean squared one-step prediction error over the `N`
//! estimation samples,
//!
//! ```text
//! V(theta) = 1/N sum_t eps(t, theta)^2,   eps = D/C ( A y - B/F u(t-nk) ),
//! ```
//!
//! with the initial conditions chosen by [`PemOptions::initial_condition`]:
//!
//! * `Estimate` (default): every value before the first sample (past outputs, past inputs,
//!   filter states) is unknown. Its effect on `eps` is a free response of `1/(C F)`, spanned
//!   by `m = max(nd+na+nf, nd+nb+nk-1, nc+nf)` shifted impulse responses; those `m`
//!   coefficients are estimated jointly with `theta` by variable projection (for each
//!   `theta` they are the least-squares optimum, `eps = (I - P) eps_0`). A record that starts
//!   away from the operating point (as after removing means) then biases nothing. The noise
//!   variance is `N V / (N - d - m)`.
//! * `Zero`: filters start at rest and the input and output before the record are zero
//!   (deviation variables of a record that starts in steady state). This is the cost pysib
//!   and the textbook PEM minimise.
//!
//! **Search.** Gauss–Newton with Levenberg–Marquardt damping: the step `delta` solves
//! `(J^T J + lambda diag(J^T J)) delta = -J^T eps`. `lambda` starts at 0 (a pure Gauss–Newton
//! step); when a step does not lower `V`, `lambda` becomes `1e-4` and grows tenfold until it
//! does; after every accepted step it shrinks tenfold (back to 0 below `1e-8`).
//!
//! **Gradients** are analytic, by filtering the regressors (Ljung 1999, sec. 10.3):
//! `d eps/d a_k = D/C y(t-k)`, `d eps/d b_k = -D/(CF) u(t-nk-k+1)`,
//! `d eps/d f_k = D/(CF) w(t-k)` with `w = B/F u(t-nk)`, `d eps/d c_k = -1/C eps(t-k)`,
//! `d eps/d d_k = 1/C v(t-k)` with `v = A y - w`.
//!
//! **Stability.** `C` must be stable for the predictor to exist; a trial step that moves a
//! root of `C` out of the unit circle has the root reflected to `1/conj(z)` (which keeps the
//! noise spectrum). A step that makes `F` or `D` unstable is rejected and damped.
//!
//! **Stopping rules** ([`StopReason`]): the Gauss–Newton expected relative decrease
//! `g^T H^-1 g / (eps^T eps)` falls below `tolerance` (converged); or an accepted step lowers
//! `V` by less than `tolerance` relative with a step below `1e-9` relative (converged); or
//! no damping up to `lambda = 1e12` lowers `V` (at the minimum to rounding); or ten accepted
//! steps together lower `V` by less than 1e-9 relative (converged: Gauss–Newton is only
//! linear on large-residual problems); or a root of `C` stays clamped at the unit circle for
//! five accepted steps (a constrained minimum: not converged); or the iteration limit is
//! reached (not converged). The last two are reported as such.
//!
//! **Initial values**: ARMAX by Hannan–Rissanen (a long ARX model estimates the innovations,
//! then `A, B, C` by least squares); OE by instrumental variables (an ARX fit, then two IV
//! passes with the simulated output as instrument); BJ from the OE estimate plus a
//! Hannan–Rissanen ARMA fit of its output error.
//!
//! **Covariance**: `P = lambda_hat (J^T J)^-1` at the optimum with
//! `lambda_hat = N V / (N - d)` (Ljung 1999, eq. 9.18 with the unbiased noise variance).
//! OE does not model the disturbance, which in a canal pool is rarely white (wind, seiches,
//! offtakes): its covariance is the sandwich `(J^T J)^-1 Q (J^T J)^-1` with the colour of
//! the residuals estimated by an AR model ([`crate::coloured`]), which reduces to the
//! formula above when the residuals are white. [`Estimate::covariance_ar_order`] says
//! which was used.

use crate::error::IdentError;
use crate::lsq::QrLsq;
use crate::model::{Orders, PolyModel, Structure};
use crate::validate::InitialCondition;
use canalid_lti::{filter, filtered, poly};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Why the prediction-error search stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Linear least squares: solved exactly, no iterations.
    LeastSquares,
    /// The expected Gauss–Newton improvement fell below the tolerance.
    ExpectedImprovement,
    /// The last accepted step changed cost and parameters by less than the tolerances.
    SmallStep,
    /// No damped step lowered the cost: the minimum is reached to rounding.
    NoFurtherDecrease,
    /// Ten accepted steps together lowered the cost by less than 1e-9 relative: Gauss–Newton
    /// converges only linearly on some large-residual problems, and the cost has settled far
    /// below its statistical resolution (~1/N).
    CostSettled,
    /// A root of C stayed clamped at the unit circle for five accepted steps: the best noise
    /// model is not invertible, the estimate is a constrained minimum on the stability
    /// boundary (typically a wrong delay or orders).
    NoiseRootAtBoundary,
    /// The iteration limit was reached before a convergence rule was met.
    MaxIterations,
}

impl StopReason {
    /// True for every reason that means a minimum was found.
    pub fn converged(self) -> bool {
        !matches!(
            self,
            StopReason::MaxIterations | StopReason::NoiseRootAtBoundary
        )
    }

    /// A sentence for reports.
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::LeastSquares => "linear least squares (exact, no iteration)",
            StopReason::ExpectedImprovement => {
                "converged: expected Gauss-Newton improvement below tolerance"
            }
            StopReason::SmallStep => "converged: cost and parameter change below tolerance",
            StopReason::NoFurtherDecrease => {
                "converged: no damped step lowers the cost (minimum to rounding)"
            }
            StopReason::CostSettled => "converged: the cost changed by less than 1e-9 relative over 10 iterations",
            StopReason::NoiseRootAtBoundary => "NOT converged: a root of C is held at the unit circle (constrained minimum; try another delay or other orders)",
            StopReason::MaxIterations => "NOT converged: iteration limit reached",
        }
    }
}

/// Options of the prediction-error search.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PemOptions {
    /// Iteration limit (default 100).
    pub max_iterations: usize,
    /// Relative tolerance of the stopping rules (default 1e-10).
    pub tolerance: f64,
    /// Initial conditions of the predictor (default [`InitialCondition::Estimate`]; see the
    /// module docs). ARX ignores it: its rows use no pre-sample value.
    pub initial_condition: InitialCondition,
    /// Estimate a constant output offset `c` with the model: the model becomes
    /// `A (y - c) = B/F u(t-nk) + C/D e` (default false). ARX takes a constant regressor
    /// `A(1) c`; OE, ARMAX and BJ one more parameter of the prediction-error fit, beside the
    /// profiled initial state. [`Estimate::output_offset`] holds it and its sd.
    #[serde(default)]
    pub estimate_offset: bool,
}

impl Default for PemOptions {
    fn default() -> Self {
        PemOptions {
            max_iterations: 100,
            tolerance: 1e-10,
            initial_condition: InitialCondition::Estimate,
            estimate_offset: false,
        }
    }
}

/// The output offset estimated with a model ([`PemOptions::estimate_offset`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputOffset {
    /// The constant `c` in the output's units.
    pub value: f64,
    /// Its standard deviation (from the same covariance as the parameters'; infinite when
    /// the data do not determine it).
    pub std: f64,
}

/// How the search went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    /// Accepted iterations.
    pub iterations: usize,
    /// Cost evaluations.
    pub cost_evaluations: usize,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Cost at the initial estimate.
    pub initial_loss: f64,
    /// Cost at the end.
    pub final_loss: f64,
}

/// An estimated model with its statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// The model.
    pub model: PolyModel,
    /// Covariance of `model.theta()`.
    pub covariance: DMatrix<f64>,
    /// Unbiased innovation variance `N V / (N - d)`.
    pub noise_variance: f64,
    /// Loss `V`: mean squared one-step prediction error on the estimation data.
    pub loss: f64,
    /// Samples in the loss.
    pub n_samples: usize,
    /// Initial-state coefficients estimated jointly with the parameters (profiled out of
    /// the loss by variable projection); 0 for ARX and with zero initial conditions.
    pub n_initial_state: usize,
    /// Order of the AR model of the residuals the covariance accounts for
    /// ([`crate::coloured`]): 0 when the covariance is the white-noise `lambda (J^T J)^-1`
    /// (always for ARX, ARMAX and BJ, which model the noise; for OE when the residuals are
    /// white).
    pub covariance_ar_order: usize,
    /// The search record.
    pub convergence: Convergence,
    /// The output offset estimated with the model (`None` unless
    /// [`PemOptions::estimate_offset`]). [`Estimate::covariance`] is then the marginal
    /// covariance of the model parameters with the offset free.
    pub output_offset: Option<OutputOffset>,
}

impl Estimate {
    /// Standard deviations of the parameters (square roots of the covariance diagonal).
    pub fn std(&self) -> Vec<f64> {
        (0..self.covariance.nrows())
            .map(|i| self.covariance[(i, i)].max(0.0).sqrt())
            .collect()
    }
}

fn check_data(y: &[f64], u: &[f64]) -> Result<(), IdentError> {
    if y.len() != u.len() {
        return Err(IdentError::LengthMismatch {
            input: u.len(),
            output: y.len(),
        });
    }
    for (signal, x) in [("output", y), ("input", u)] {
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(IdentError::NonFiniteData {
                signal: signal.into(),
                index,
            });
        }
    }
    Ok(())
}

/// Fewest estimation samples for `orders` (of the structure they were made for): twice the
/// parameters after the initial lags, below which no variance can be estimated.
pub fn min_samples(orders: Orders) -> usize {
    let lag = orders.na.max((orders.nk + orders.nb).saturating_sub(1));
    lag + 2 * orders.n_params() + 1
}

/// Estimates a model of `structure` with `orders` from output `y` and input `u`.
pub fn estimate(
    structure: Structure,
    orders: Orders,
    sample_time_s: f64,
    y: &[f64],
    u: &[f64],
    opts: &PemOptions,
) -> Result<Estimate, IdentError> {
    let orders = Orders::for_structure(structure, orders);
    orders.validate(structure)?;
    check_data(y, u)?;
    let d = orders.n_params();
    let needed = min_samples(orders);
    if y.len() < needed {
        return Err(IdentError::TooFewSamples {
            structure: structure.name().into(),
            orders: orders.label(structure),
            parameters: d,
            needed,
            available: y.len(),
        });
    }
    match structure {
        Structure::Arx => arx(orders, sample_time_s, y, u, opts.estimate_offset),
        _ => {
            let theta0 = initial_estimate(structure, orders, y, u, opts)?;
            pem(structure, orders, sample_time_s, y, u, theta0, opts)
        }
    }
}

/// The ARX least-squares regression over the rows `t >= max(na, nk + nb - 1)`, so that no
/// value before the first sample is assumed.
fn arx_lsq(
    na: usize,
    nb: usize,
    nk: usize,
    y: &[f64],
    u: &[f64],
) -> Result<crate::lsq::LsqSolution, f64> {
    arx_lsq_with(na, nb, nk, y, u, false)
}

/// [`arx_lsq`], with a constant regressor last when `constant` (its coefficient is
/// `A(1) c` for an output offset `c`).
fn arx_lsq_with(
    na: usize,
    nb: usize,
    nk: usize,
    y: &[f64],
    u: &[f64],
    constant: bool,
) -> Result<crate::lsq::LsqSolution, f64> {
    let p = na + nb + usize::from(constant);
    let t0 = na.max((nk + nb).saturating_sub(1));
    let mut q = QrLsq::new(p);
    let mut phi = vec![0.0; p];
    if constant {
        phi[p - 1] = 1.0;
    }
    for t in t0..y.len() {
        for i in 0..na {
            phi[i] = -y[t - 1 - i];
        }
        for j in 0..nb {
            phi[na + j] = u[t - nk - j];
        }
        q.push(&phi, y[t]);
    }
    q.solve()
}

/// ARX by least squares through QR; with `offset`, a constant regressor `k0 = A(1) c`, so
/// `c = k0 / A(1)` with its sd by the delta method (`dc/dk0 = 1/A(1)`,
/// `dc/da_i = -k0/A(1)^2`).
fn arx(
    orders: Orders,
    ts: f64,
    y: &[f64],
    u: &[f64],
    offset: bool,
) -> Result<Estimate, IdentError> {
    let s = arx_lsq_with(orders.na, orders.nb, orders.nk, y, u, offset).map_err(|condition| {
        IdentError::RankDeficient {
            structure: "arx".into(),
            orders: orders.label(Structure::Arx),
            condition,
        }
    })?;
    let d = orders.n_params();
    let n = s.rows;
    let loss = s.rss / n as f64;
    let noise_variance = s.rss / (n - d - usize::from(offset)) as f64;
    if !loss.is_finite() {
        return Err(IdentError::Diverged {
            structure: "arx".into(),
            orders: orders.label(Structure::Arx),
        });
    }
    let model = PolyModel::from_theta(Structure::Arx, orders, ts, &s.theta[..d]);
    let full = s.inv_gram * noise_variance;
    let output_offset = offset.then(|| {
        let a1: f64 = 1.0 + s.theta[..orders.na].iter().sum::<f64>();
        let k0 = s.theta[d];
        let mut grad = vec![0.0; d + 1];
        for g in grad.iter_mut().take(orders.na) {
            *g = -k0 / (a1 * a1);
        }
        grad[d] = 1.0 / a1;
        let var: f64 = (0..=d)
            .map(|i| {
                (0..=d)
                    .map(|j| grad[i] * full[(i, j)] * grad[j])
                    .sum::<f64>()
            })
            .sum();
        OutputOffset {
            value: k0 / a1,
            std: finite_std(var),
        }
    });
    Ok(Estimate {
        model,
        covariance: full.view((0, 0), (d, d)).into_owned(),
        noise_variance,
        loss,
        n_samples: n,
        n_initial_state: 0,
        covariance_ar_order: 0,
        output_offset,
        convergence: Convergence {
            iterations: 0,
            cost_evaluations: 1,
            stop_reason: StopReason::LeastSquares,
            initial_loss: loss,
            final_loss: loss,
        },
    })
}

/// The sd of a variance, infinite when it is not a positive finite number (not identifiable).
fn finite_std(var: f64) -> f64 {
    if var.is_finite() && var >= 0.0 {
        var.sqrt()
    } else {
        f64::INFINITY
    }
}

/// Innovations estimated by a long ARX model, zero before its first row.
fn long_arx_innovations(y: &[f64], u: Option<(&[f64], usize)>, order: usize) -> Option<Vec<f64>> {
    let n = y.len();
    let (nb, nk) = match u {
        Some((_, nk)) => (order, nk),
        None => (0, 0),
    };
    let p = order + nb;
    let t0 = order.max((nk + nb).saturating_sub(1));
    if n <= t0 + 2 * p {
        return None;
    }
    let mut q = QrLsq::new(p);
    let mut phi = vec![0.0; p];
    let fill = |t: usize, phi: &mut [f64]| {
        for i in 0..order {
            phi[i] = -y[t - 1 - i];
        }
        if let Some((u, nk)) = u {
            for j in 0..nb {
                phi[order + j] = u[t - nk - j];
            }
        }
    };
    for t in t0..n {
        fill(t, &mut phi);
        q.push(&phi, y[t]);
    }
    let s = q.solve().ok()?;
    let mut e = vec![0.0; n];
    for t in t0..n {
        fill(t, &mut phi);
        let pred: f64 = phi.iter().zip(&s.theta).map(|(a, b)| a * b).sum();
        e[t] = y[t] - pred;
    }
    Some(e)
}

/// Order of the long AR(X) model used to estimate innovations.
fn long_order(n: usize, nc: usize, nd: usize) -> usize {
    (2 * (nc + nd) + 6).min(n / 8).max(nc + nd + 1)
}

/// Hannan–Rissanen estimate of ARMA `D v = C e` for a series `v`: returns (c, d) monic.
pub(crate) fn hannan_rissanen_arma(v: &[f64], nc: usize, nd: usize) -> (Vec<f64>, Vec<f64>) {
    let mut c = vec![1.0];
    c.resize(nc + 1, 0.0);
    let mut d = vec![1.0];
    d.resize(nd + 1, 0.0);
    let Some(e) = long_arx_innovations(v, None, long_order(v.len(), nc, nd)) else {
        return (c, d);
    };
    let p = nc + nd;
    let t0 = long_order(v.len(), nc, nd) + nc.max(nd);
    let mut q = QrLsq::new(p);
    let mut phi = vec![0.0; p];
    for t in t0..v.len() {
        for i in 0..nd {
            phi[i] = -v[t - 1 - i];
        }
        for i in 0..nc {
            phi[nd + i] = e[t - 1 - i];
        }
        q.push(&phi, v[t] - e[t]);
    }
    if let Ok(s) = q.solve() {
        d[1..].copy_from_slice(&s.theta[..nd]);
        c[1..].copy_from_slice(&s.theta[nd..]);
    }
    (poly::stabilize(&c, 1e-3), poly::stabilize(&d, 1e-3))
}

/// Instrumental-variable estimate of the OE model `y = B/F u(t-nk)`.
fn iv_oe(nb: usize, nf: usize, nk: usize, y: &[f64], u: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let s = arx_lsq(nf, nb, nk, y, u).ok()?;
    let mut f = vec![1.0];
    f.extend_from_slice(&s.theta[..nf]);
    let mut b = s.theta[nf..].to_vec();
    let p = nf + nb;
    let t0 = nf.max(nk + nb - 1);
    for _ in 0..2 {
        let f_stable = poly::stabilize(&f, 1e-3);
        let mut bd = vec![0.0; nk];
        bd.extend_from_slice(&b);
        let x = filtered(&bd, &f_stable, u);
        let mut zt_phi = DMatrix::<f64>::zeros(p, p);
        let mut zt_y = DVector::<f64>::zeros(p);
        let mut phi = vec![0.0; p];
        let mut zeta = vec![0.0; p];
        for t in t0..y.len() {
            for i in 0..nf {
                phi[i] = -y[t - 1 - i];
                zeta[i] = -x[t - 1 - i];
            }
            for j in 0..nb {
                phi[nf + j] = u[t - nk - j];
                zeta[nf + j] = u[t - nk - j];
            }
            for r in 0..p {
                for c in 0..p {
                    zt_phi[(r, c)] += zeta[r] * phi[c];
                }
                zt_y[r] += zeta[r] * y[t];
            }
        }
        let sol = zt_phi.lu().solve(&zt_y)?;
        if sol.iter().any(|v| !v.is_finite()) {
            break;
        }
        f[1..].copy_from_slice(&sol.as_slice()[..nf]);
        b = sol.as_slice()[nf..].to_vec();
    }
    Some((b, poly::stabilize(&f, 1e-3)))
}

/// The starting parameters of the prediction-error search.
fn initial_estimate(
    structure: Structure,
    o: Orders,
    y: &[f64],
    u: &[f64],
    opts: &PemOptions,
) -> Result<Vec<f64>, IdentError> {
    let rank = |condition| IdentError::RankDeficient {
        structure: structure.name().into(),
        orders: o.label(structure),
        condition,
    };
    let mut theta = Vec::with_capacity(o.n_params());
    match structure {
        Structure::Arx => unreachable!("ARX is solved directly"),
        Structure::Armax => {
            // Hannan–Rissanen with the input: innovations from a long ARX model, then one
            // linear regression on lagged y, u and innovations.
            let lo = long_order(y.len(), o.nc, 0).max(o.na + o.nc);
            let e =
                long_arx_innovations(y, Some((u, o.nk)), lo).ok_or_else(|| rank(f64::INFINITY))?;
            let p = o.na + o.nb + o.nc;
            let t0 = lo.max(o.nk + lo) + o.nc;
            let mut q = QrLsq::new(p);
            let mut phi = vec![0.0; p];
            for t in t0.min(y.len())..y.len() {
                for i in 0..o.na {
                    phi[i] = -y[t - 1 - i];
                }
                for j in 0..o.nb {
                    phi[o.na + j] = u[t - o.nk - j];
                }
                for i in 0..o.nc {
                    phi[o.na + o.nb + i] = e[t - 1 - i];
                }
                q.push(&phi, y[t]);
            }
            let s = match q.solve() {
                Ok(s) => s.theta,
                // Too short for the long model: fall back to ARX with C = 1.
                Err(_) => {
                    let s = arx_lsq(o.na, o.nb, o.nk, y, u).map_err(rank)?;
                    let mut t = s.theta;
                    t.resize(p, 0.0);
                    t
                }
            };
            let mut c = vec![1.0];
            c.extend_from_slice(&s[o.na + o.nb..]);
            let c = poly::stabilize(&c, 1e-3);
            theta.extend_from_slice(&s[..o.na + o.nb]);
            theta.extend_from_slice(&c[1..]);
        }
        Structure::Oe => {
            let (b, f) = iv_oe(o.nb, o.nf, o.nk, y, u).ok_or_else(|| rank(f64::INFINITY))?;
            theta.extend_from_slice(&b);
            theta.extend_from_slice(&f[1..]);
        }
        Structure::Bj => {
            let oe = Orders { nc: 0, nd: 0, ..o };
            let (b, f) = match iv_oe(o.nb, o.nf, o.nk, y, u) {
                Some(x) => x,
                None => return Err(rank(f64::INFINITY)),
            };
            // Refine the deterministic part first: the BJ optimum's B/F is close to OE's.
            let mut t_oe = b.clone();
            t_oe.extend_from_slice(&f[1..]);
            let oe_est = pem(Structure::Oe, oe, 1.0, y, u, t_oe, opts)?;
            let m = oe_est.model;
            let v: Vec<f64> = y.iter().zip(m.simulate(u)).map(|(a, b)| a - b).collect();
            let (c, d) = hannan_rissanen_arma(&v, o.nc, o.nd);
            theta.extend_from_slice(&m.b);
            theta.extend_from_slice(&c[1..]);
            theta.extend_from_slice(&d[1..]);
            theta.extend_from_slice(&m.f[1..]);
        }
    }
    Ok(theta)
}

/// Orthogonal projector onto the span of the free responses of the predictor
/// `eps = (D A F y - D B q^-nk u + r) / (C F)`: the columns `h(t - i)`, `i < m`, with `h` the
/// impulse response of `1/(C F)`. Every unknown value before the first sample (of `y`, of
/// `u`, of the filter states) enters as such a forcing `r` at `t < m`.
///
/// The Gram matrix `G = Gamma^T Gamma` comes from lagged products of `h` in `O(m N)`, and
/// `P x = Gamma G^-1 Gamma^T x`. Normal equations are safe here: the top `m x m` block of
/// `Gamma` is unit lower-triangular Toeplitz, so `sigma_min(Gamma) >= 1/(1 + |h|_1)`-ish and
/// `cond(G) <~ 4/(1 - |pole|)^2` (4e6 for a pole at 0.999), far inside double precision.
struct Projector {
    m: usize,
    h: Vec<f64>,
    chol: nalgebra::Cholesky<f64, nalgebra::Dyn>,
}

impl Projector {
    fn new(cf: &[f64], n: usize, m: usize) -> Option<Projector> {
        let h = canalid_lti::impulse_response(&[1.0], cf, n);
        let mut g = DMatrix::<f64>::zeros(m, m);
        for d in 0..m {
            // prefix[l] = sum_{s < l} h(s) h(s + d)
            let mut acc = 0.0;
            let mut prefix = vec![0.0; n + 1];
            for s in 0..n - d {
                acc += h[s] * h[s + d];
                prefix[s + 1] = acc;
            }
            for j in d..m {
                let v = prefix[n - j];
                g[(j - d, j)] = v;
                g[(j, j - d)] = v;
            }
        }
        // A pole within ~1e-8 of z = 1 can make G numerically semi-definite; a ridge of
        // 1e-12 of its trace keeps the projection (and the cost) defined instead of silently
        // falling back to zero initial conditions.
        let trace = g.trace();
        let chol = g.clone().cholesky().or_else(|| {
            let mut r = g;
            for i in 0..m {
                r[(i, i)] += 1e-12 * trace;
            }
            r.cholesky()
        })?;
        Some(Projector { m, h, chol })
    }

    /// `Gamma^T x`.
    fn correlate(&self, x: &[f64]) -> DVector<f64> {
        let n = x.len();
        DVector::from_iterator(
            self.m,
            (0..self.m).map(|i| {
                self.h[..n - i]
                    .iter()
                    .zip(&x[i..])
                    .map(|(a, b)| a * b)
                    .sum()
            }),
        )
    }

    /// `x <- (I - P) x`.
    fn remove(&self, x: &mut [f64]) {
        let c = self.chol.solve(&self.correlate(x));
        let n = x.len();
        for (i, ci) in c.iter().enumerate() {
            for (xt, ht) in x[i..].iter_mut().zip(&self.h[..n - i]) {
                *xt -= ci * ht;
            }
        }
    }
}

/// Number of free-response columns for the orders (see [`Projector`]), at most `n / 4`.
fn ic_dimension(o: &Orders, n: usize) -> usize {
    let m = (o.nd + o.na + o.nf)
        .max(o.nd + o.nb + o.nk - 1)
        .max(o.nc + o.nf);
    m.min(n / 4)
}

/// Workspace of the prediction-error cost and its Jacobian.
struct Pem<'a> {
    structure: Structure,
    o: Orders,
    /// The output as given.
    y_raw: &'a [f64],
    /// The output less the offset of the last cost evaluation (`y_raw` without an offset).
    y: Vec<f64>,
    /// Whether a constant output offset is a parameter (the last column of the Jacobian).
    offset: bool,
    u: &'a [f64],
    ic: InitialCondition,
    /// `A y`.
    ay: Vec<f64>,
    w: Vec<f64>,
    /// `v = A y - B/F u(t-nk)`, zero initial conditions.
    v: Vec<f64>,
    /// Prediction errors (with the initial-state part removed when estimated).
    eps: Vec<f64>,
    projector: Option<Projector>,
    cost_evaluations: usize,
}

impl<'a> Pem<'a> {
    fn new(
        structure: Structure,
        o: Orders,
        y: &'a [f64],
        u: &'a [f64],
        ic: InitialCondition,
    ) -> Self {
        let n = y.len();
        Pem {
            structure,
            o,
            y_raw: y,
            y: y.to_vec(),
            offset: false,
            u,
            ic,
            ay: vec![0.0; n],
            w: vec![0.0; n],
            v: vec![0.0; n],
            eps: vec![0.0; n],
            projector: None,
            cost_evaluations: 0,
        }
    }

    fn model(&self, theta: &[f64]) -> PolyModel {
        PolyModel::from_theta(self.structure, self.o, 1.0, theta)
    }

    /// Columns of the Jacobian: the model's parameters and the offset when estimated.
    fn n_cols(&self) -> usize {
        self.o.n_params() + usize::from(self.offset)
    }

    /// eps(theta, c): [`Pem::cost`] of the model on the output less the offset `c`.
    fn cost_at(&mut self, m: &PolyModel, c: f64) -> f64 {
        if self.offset {
            for (yi, ri) in self.y.iter_mut().zip(self.y_raw) {
                *yi = ri - c;
            }
        }
        self.cost(m)
    }

    /// Number of initial-state parameters profiled out of the cost.
    fn ic_parameters(&self) -> usize {
        self.projector.as_ref().map_or(0, |p| p.m)
    }

    /// eps(theta) into self.eps (and w, v); returns V = mean eps^2.
    fn cost(&mut self, m: &PolyModel) -> f64 {
        self.cost_evaluations += 1;
        let n = self.y.len();
        filter(&m.b_delayed(), &m.f, self.u, &mut self.w);
        if m.a.len() > 1 {
            filter(&m.a, &[1.0], &self.y, &mut self.ay);
        } else {
            self.ay.copy_from_slice(&self.y);
        }
        for ((vi, ai), wi) in self.v.iter_mut().zip(&self.ay).zip(&self.w) {
            *vi = ai - wi;
        }
        if m.c.len() > 1 || m.d.len() > 1 {
            filter(&m.d, &m.c, &self.v, &mut self.eps);
        } else {
            self.eps.copy_from_slice(&self.v);
        }
        self.projector = None;
        if self.ic != InitialCondition::Zero {
            let dim = ic_dimension(&self.o, n);
            if dim > 0 {
                if let Some(proj) = Projector::new(&poly::mul(&m.c, &m.f), n, dim) {
                    proj.remove(&mut self.eps);
                    self.projector = Some(proj);
                }
            }
        }
        self.eps.iter().map(|e| e * e).sum::<f64>() / n as f64
    }

    /// `J^T J` and `J^T eps` at the point whose cost was evaluated last.
    ///
    /// With the initial state profiled out (variable projection), the columns are
    /// derivatives at the fixed optimal initial state, projected by `I - P`; then `J^T eps`
    /// is the exact gradient of the profiled cost (envelope theorem) and `J^T J` its
    /// Gauss–Newton Hessian.
    fn normal_equations(&mut self, m: &PolyModel) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.y.len();
        let p = self.n_cols();
        let j = self.jacobian(m);
        let (mut h, g) = crate::lsq::normal_matrix(&j, n, &self.eps);
        // Projected Gauss-Newton matrix J^T (I - P) J = J^T J - B^T G^-1 B, B = Gamma^T J;
        // J^T eps needs no projection since eps is already orthogonal to Gamma.
        if let Some(proj) = &self.projector {
            let mut bm = DMatrix::<f64>::zeros(proj.m, p);
            for a in 0..p {
                bm.set_column(a, &proj.correlate(&j[a * n..(a + 1) * n]));
            }
            let gib = proj.chol.solve(&bm);
            h -= bm.transpose() * gib;
        }
        (h, g)
    }

    /// `(I - P) J`, column-major: the Jacobian of the profiled residuals (see
    /// [`Pem::normal_equations`]), for the covariance under coloured noise.
    fn projected_jacobian(&mut self, m: &PolyModel) -> Vec<f64> {
        let n = self.y.len();
        let mut j = self.jacobian(m);
        if let Some(proj) = &self.projector {
            for col in j.chunks_mut(n) {
                proj.remove(col);
            }
        }
        j
    }

    /// `d eps / d theta` at the point whose cost was evaluated last, column-major `N x d`,
    /// at fixed initial values.
    fn jacobian(&mut self, m: &PolyModel) -> Vec<f64> {
        let o = self.o;
        let n = self.y.len();
        let p = self.n_cols();
        let cf = poly::mul(&m.c, &m.f);
        let mut cols: Vec<Vec<f64>> = Vec::with_capacity(6);
        // Each parameter's column is a base signal shifted by `lag`, times a sign, plus an
        // optional second base signal (f columns).
        let mut spec: Vec<(usize, Option<usize>, usize, f64)> = Vec::with_capacity(p);
        if o.na > 0 {
            cols.push(filtered(&m.d, &m.c, &self.y));
            for k in 1..=o.na {
                spec.push((cols.len() - 1, None, k, 1.0));
            }
        }
        cols.push(filtered(&m.d, &cf, self.u));
        for k in 1..=o.nb {
            spec.push((cols.len() - 1, None, o.nk + k - 1, -1.0));
        }
        if o.nc > 0 {
            cols.push(filtered(&[1.0], &m.c, &self.eps));
            for k in 1..=o.nc {
                spec.push((cols.len() - 1, None, k, -1.0));
            }
        }
        if o.nd > 0 {
            cols.push(filtered(&[1.0], &m.c, &self.v));
            for k in 1..=o.nd {
                spec.push((cols.len() - 1, None, k, 1.0));
            }
        }
        if o.nf > 0 {
            // d eps/d f_k = D/(C F) (A y)(t-k) - 1/F eps(t-k); with zero initial conditions
            // this is D/(C F) w(t-k).
            cols.push(filtered(&m.d, &cf, &self.ay));
            let first = cols.len() - 1;
            cols.push(filtered(&[1.0], &m.f, &self.eps));
            for k in 1..=o.nf {
                spec.push((first, Some(first + 1), k, 1.0));
            }
        }
        // Materialise J column-major (N x p): small, and the products below vectorise.
        let mut j = vec![0.0; n * p];
        for (c, &(base, minus, lag, sign)) in spec.iter().enumerate() {
            let dst = &mut j[c * n..(c + 1) * n];
            if lag < n {
                for (d, x) in dst[lag..].iter_mut().zip(&cols[base][..n - lag]) {
                    *d = sign * x;
                }
                if let Some(mi) = minus {
                    for (d, x) in dst[lag..].iter_mut().zip(&cols[mi][..n - lag]) {
                        *d -= sign * x;
                    }
                }
            }
        }
        if self.offset {
            // d eps / d c = -D/C (A 1): the offset's step through the predictor, from rest
            // at the record's start (the profiled initial state takes the rest).
            let ones = vec![1.0; n];
            let a1 = filtered(&m.a, &[1.0], &ones);
            let g = filtered(&m.d, &m.c, &a1);
            for (d, x) in j[(p - 1) * n..].iter_mut().zip(&g) {
                *d = -x;
            }
        }
        j
    }
}

fn damped_solve(h: &DMatrix<f64>, g: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
    let p = h.nrows();
    let dmax = (0..p).map(|i| h[(i, i)]).fold(0.0, f64::max);
    let mut m = h.clone();
    for i in 0..p {
        let di = h[(i, i)].max(1e-12 * dmax).max(f64::MIN_POSITIVE);
        m[(i, i)] += lambda * di;
    }
    let chol = m.cholesky()?;
    let delta = -chol.solve(g);
    delta.iter().all(|v| v.is_finite()).then_some(delta)
}

/// Prediction-error minimisation from `theta0`.
fn pem(
    structure: Structure,
    o: Orders,
    ts: f64,
    y: &[f64],
    u: &[f64],
    theta0: Vec<f64>,
    opts: &PemOptions,
) -> Result<Estimate, IdentError> {
    let n = y.len();
    let diverged = || IdentError::Diverged {
        structure: structure.name().into(),
        orders: o.label(structure),
    };
    let mut ws = Pem::new(structure, o, y, u, opts.initial_condition);
    ws.offset = opts.estimate_offset;
    let d = o.n_params();
    // The offset, a parameter beside theta (0 without one: then it is never moved).
    let mut c = 0.0;
    let mut model = ws.model(&theta0);
    // A start outside the stability region has its roots reflected inside.
    model.c = poly::stabilize(&model.c, 1e-3);
    model.d = poly::stabilize(&model.d, 1e-3);
    model.f = poly::stabilize(&model.f, 1e-3);
    let mut theta = model.theta();
    let mut cost = ws.cost_at(&model, c);
    if !cost.is_finite() {
        return Err(diverged());
    }
    let initial_loss = cost;
    let mut lambda = 0.0f64;
    let mut iterations = 0;
    let tol = opts.tolerance;
    let mut recent = std::collections::VecDeque::with_capacity(11);
    let mut clamped_steps = 0usize;
    let stop_reason = 'outer: loop {
        if iterations >= opts.max_iterations {
            break StopReason::MaxIterations;
        }
        recent.push_back(cost);
        if recent.len() > 10 {
            let old = recent.pop_front().unwrap_or(cost);
            if (old - cost) / cost < 1e-9 {
                break StopReason::CostSettled;
            }
        }
        if clamped_steps >= 5 {
            break StopReason::NoiseRootAtBoundary;
        }
        let (h, g) = ws.normal_equations(&model);
        let sse = cost * n as f64;
        // Expected GN decrease relative to the cost: g^T H^-1 g / sse.
        if let Some(gn) = damped_solve(&h, &g, 0.0) {
            let expected = -g.dot(&gn) / sse.max(f64::MIN_POSITIVE);
            if expected < tol {
                break StopReason::ExpectedImprovement;
            }
        }
        loop {
            let Some(delta) = damped_solve(&h, &g, lambda) else {
                lambda = if lambda == 0.0 { 1e-4 } else { lambda * 10.0 };
                if lambda > 1e12 {
                    break 'outer StopReason::NoFurtherDecrease;
                }
                continue;
            };
            let trial_theta: Vec<f64> =
                theta.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
            let trial_c = if ws.offset { c + delta[d] } else { c };
            let mut trial = ws.model(&trial_theta);
            let mut admissible = poly::is_stable(&trial.f) && poly::is_stable(&trial.d);
            let mut clamped = false;
            if admissible && !poly::is_stable(&trial.c) {
                let reflected = poly::stabilize(&trial.c, 1e-6);
                // A root pushed onto the circle (not merely reflected) is clamped there.
                clamped = poly::max_root_modulus(&reflected) > 1.0 - 1e-5;
                trial.c = reflected;
                admissible = poly::is_stable(&trial.c);
            }
            if admissible {
                let trial_cost = ws.cost_at(&trial, trial_c);
                if trial_cost.is_finite() && trial_cost < cost {
                    let rel = (cost - trial_cost) / cost;
                    let trial_theta = trial.theta();
                    let step: f64 = trial_theta
                        .iter()
                        .zip(&theta)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt();
                    let size: f64 = theta.iter().map(|a| a * a).sum::<f64>().sqrt();
                    theta = trial_theta;
                    model = trial;
                    cost = trial_cost;
                    c = trial_c;
                    iterations += 1;
                    clamped_steps = if clamped { clamped_steps + 1 } else { 0 };
                    lambda = if lambda < 1e-7 { 0.0 } else { lambda / 10.0 };
                    if rel < tol && step < 1e-9 * (1.0 + size) {
                        break 'outer StopReason::SmallStep;
                    }
                    continue 'outer;
                }
            }
            lambda = if lambda == 0.0 { 1e-4 } else { lambda * 10.0 };
            if lambda > 1e12 {
                break 'outer StopReason::NoFurtherDecrease;
            }
        }
    };
    // Residuals and Jacobian at the final point for the covariance.
    cost = ws.cost_at(&model, c);
    if !cost.is_finite() || theta.iter().any(|v| !v.is_finite()) || !c.is_finite() {
        return Err(diverged());
    }
    let (h, _) = ws.normal_equations(&model);
    // Columns of the information matrix: the parameters and the offset when estimated.
    let dc = ws.n_cols();
    // The profiled initial-state parameters and the offset use degrees of freedom too.
    let dof = n - dc - ws.ic_parameters();
    let noise_variance = cost * n as f64 / dof as f64;
    // OE leaves the disturbance unmodelled: its covariance takes the residuals' colour
    // into account (crate::coloured); the other structures model the noise.
    let coloured = (structure == Structure::Oe)
        .then(|| {
            let j = ws.projected_jacobian(&model);
            crate::coloured::output_error_covariance(&j, n, dc, &ws.eps, &h, dof)
        })
        .flatten();
    let covariance_ar_order = coloured.as_ref().map_or(0, |c| c.1);
    let covariance = match h.clone().cholesky() {
        Some(_) if coloured.is_some() => coloured.map(|c| c.0).expect("checked"),
        Some(ch) => ch.inverse() * noise_variance,
        None => {
            // Singular information matrix: the parameters are not identifiable from these
            // data (e.g. a pole-zero cancellation). Report infinite variance, never a number
            // that looks meaningful.
            let pinv = h
                .pseudo_inverse(1e-12)
                .unwrap_or_else(|_| DMatrix::from_element(dc, dc, f64::INFINITY));
            let mut cv = pinv * noise_variance;
            for i in 0..dc {
                if cv[(i, i)].is_nan() || cv[(i, i)] <= 0.0 {
                    cv[(i, i)] = f64::INFINITY;
                }
            }
            cv
        }
    };
    let output_offset = ws.offset.then(|| OutputOffset {
        value: c,
        std: finite_std(covariance[(d, d)]),
    });
    let covariance = covariance.view((0, 0), (d, d)).into_owned();
    model.sample_time_s = ts;
    Ok(Estimate {
        model,
        covariance,
        noise_variance,
        loss: cost,
        n_samples: n,
        n_initial_state: ws.ic_parameters(),
        covariance_ar_order,
        output_offset,
        convergence: Convergence {
            iterations,
            cost_evaluations: ws.cost_evaluations,
            stop_reason,
            initial_loss,
            final_loss: cost,
        },
    })
}

/// The prediction-error cost `V(theta)` of a given model on data, with the initial
/// conditions of `ic`, as minimised by [`estimate`] for OE, ARMAX and BJ.
pub fn pem_loss(model: &PolyModel, y: &[f64], u: &[f64], ic: InitialCondition) -> f64 {
    let mut ws = Pem::new(model.structure, model.orders, y, u, ic);
    ws.cost(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-noise so the unit tests need no RNG crate.
    fn noise(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|_| {
                // Sum of 12 uniforms minus 6: approximately standard normal.
                let mut acc = 0.0;
                for _ in 0..12 {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    acc += (s >> 11) as f64 / (1u64 << 53) as f64;
                }
                scale * (acc - 6.0)
            })
            .collect()
    }

    fn prbs(n: usize) -> Vec<f64> {
        let holds = [10, 30, 20, 50, 10, 40, 20, 30, 10, 50, 20, 40];
        let mut u = Vec::with_capacity(n);
        let mut level = 100.0;
        let mut i = 0;
        while u.len() < n {
            for _ in 0..holds[i % holds.len()] {
                u.push(level);
            }
            level = -level;
            i += 1;
        }
        u.truncate(n);
        u
    }

    fn truth() -> PolyModel {
        crate::synthetic::paper000_eq17()
    }

    fn data(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let m = truth();
        let u = prbs(n);
        let e = noise(n, seed, 0.05);
        let ys = m.simulate(&u);
        let v = filtered(&m.c, &m.a, &e);
        (ys.iter().zip(&v).map(|(a, b)| a + b).collect(), u)
    }

    #[test]
    fn noise_free_arx_is_exact() {
        let m = PolyModel::from_theta(
            Structure::Arx,
            Orders {
                na: 2,
                nb: 2,
                nk: 3,
                ..Default::default()
            },
            1.0,
            &[-1.5, 0.7, 1.0, 0.5],
        );
        let u = prbs(300);
        let y = m.simulate(&u);
        let est = estimate(
            Structure::Arx,
            m.orders,
            1.0,
            &y,
            &u,
            &PemOptions::default(),
        )
        .unwrap();
        for (a, b) in est.model.theta().iter().zip(m.theta()) {
            assert!((a - b).abs() < 1e-10);
        }
    }

    #[test]
    fn armax_gradient_vanishes_at_the_returned_minimum() {
        let (y, u) = data(420, 1);
        let o = Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        };
        let est = estimate(Structure::Armax, o, 60.0, &y, &u, &PemOptions::default()).unwrap();
        assert!(
            est.convergence.stop_reason.converged(),
            "{:?}",
            est.convergence
        );
        let th = est.model.theta();
        // Central finite differences of V around the optimum, independent of the analytic
        // Jacobian. The Newton step they imply, delta = -(N / (2 lambda)) P grad V, must be
        // far below one standard deviation: the returned point is the minimum.
        let n = y.len() as f64;
        let mut grad = vec![0.0; th.len()];
        for i in 0..th.len() {
            let h = 1e-6 * th[i].abs().max(1e-3);
            let mut tp = th.clone();
            tp[i] += h;
            let mut tm = th.clone();
            tm[i] -= h;
            let ic = InitialCondition::Estimate;
            let vp = pem_loss(
                &PolyModel::from_theta(Structure::Armax, o, 60.0, &tp),
                &y,
                &u,
                ic,
            );
            let vm = pem_loss(
                &PolyModel::from_theta(Structure::Armax, o, 60.0, &tm),
                &y,
                &u,
                ic,
            );
            grad[i] = (vp - vm) / (2.0 * h);
        }
        let sd = est.std();
        for i in 0..th.len() {
            let delta: f64 = (0..th.len())
                .map(|j| est.covariance[(i, j)] * grad[j])
                .sum::<f64>()
                * n
                / (2.0 * est.noise_variance);
            assert!(
                delta.abs() < 1e-3 * sd[i],
                "param {i}: Newton step {delta} vs sd {}",
                sd[i]
            );
        }
        // And it is close to the truth (N = 420, see the Monte Carlo test for the statistics).
        let t = truth().theta();
        assert!((th[0] - t[0]).abs() < 0.05 && (th[1] - t[1]).abs() < 0.05);
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences_for_bj() {
        // Gauss-Newton normal equations g = J^T eps: compare with a numerical J^T eps.
        let o = Orders {
            nb: 2,
            nc: 1,
            nd: 2,
            nf: 2,
            nk: 2,
            ..Default::default()
        };
        let m = PolyModel::from_theta(
            Structure::Bj,
            o,
            1.0,
            &[0.8, 0.3, 0.4, -0.5, 0.2, -1.2, 0.5],
        );
        let u = prbs(300);
        let e = noise(300, 3, 0.1);
        let y: Vec<f64> = m
            .simulate(&u)
            .iter()
            .zip(filtered(&m.c, &m.d, &e))
            .map(|(a, b)| a + b)
            .collect();
        // Evaluate at a perturbed point so that the gradient is not zero.
        let th: Vec<f64> = m.theta().iter().map(|t| t * 1.05 + 0.01).collect();
        let mp = PolyModel::from_theta(Structure::Bj, o, 1.0, &th);
        for ic in [InitialCondition::Zero, InitialCondition::Estimate] {
            let mut ws = Pem::new(Structure::Bj, o, &y, &u, ic);
            ws.cost(&mp);
            let (_, g) = ws.normal_equations(&mp);
            for i in 0..th.len() {
                let h = 1e-6;
                let mut tp = th.clone();
                tp[i] += h;
                let mut tm = th.clone();
                tm[i] -= h;
                let vp = pem_loss(
                    &PolyModel::from_theta(Structure::Bj, o, 1.0, &tp),
                    &y,
                    &u,
                    ic,
                );
                let vm = pem_loss(
                    &PolyModel::from_theta(Structure::Bj, o, 1.0, &tm),
                    &y,
                    &u,
                    ic,
                );
                // dV/dtheta = 2/N J^T eps (exact also for the profiled cost).
                let num = (vp - vm) / (2.0 * h);
                let ana = 2.0 * g[i] / 300.0;
                assert!(
                    (num - ana).abs() < 1e-6 * (1.0 + ana.abs()),
                    "{ic:?} param {i}: {num} vs {ana}"
                );
            }
        }
    }

    #[test]
    fn oe_and_bj_recover_their_systems() {
        let o = Orders {
            nb: 2,
            nf: 2,
            nk: 6,
            ..Default::default()
        };
        let t = truth();
        let u = prbs(600);
        let clean = t.simulate(&u);
        let e = noise(600, 9, 0.05);
        let y: Vec<f64> = clean.iter().zip(&e).map(|(a, b)| a + b).collect();
        let est = estimate(Structure::Oe, o, 60.0, &y, &u, &PemOptions::default()).unwrap();
        let f = &est.model.f;
        assert!(
            (f[1] + 1.412).abs() < 0.02 && (f[2] - 0.4464).abs() < 0.02,
            "{f:?}"
        );
        let sd = est.std();
        // The estimate is within 4 sd of the truth for every parameter.
        let truth_oe = [0.01232, -0.01094, -1.412, 0.4464];
        for (i, (a, b)) in est.model.theta().iter().zip(truth_oe).enumerate() {
            assert!(
                (a - b).abs() < 4.0 * sd[i],
                "param {i}: {a} vs {b} (sd {})",
                sd[i]
            );
        }
        // BJ on coloured noise.
        let v = filtered(&[1.0, 0.5], &[1.0, -0.8], &e);
        let y: Vec<f64> = clean.iter().zip(&v).map(|(a, b)| a + b).collect();
        let ob = Orders {
            nb: 2,
            nc: 1,
            nd: 1,
            nf: 2,
            nk: 6,
            ..Default::default()
        };
        let est = estimate(Structure::Bj, ob, 60.0, &y, &u, &PemOptions::default()).unwrap();
        assert!(est.convergence.stop_reason.converged());
        let m = &est.model;
        assert!(
            (m.c[1] - 0.5).abs() < 0.15 && (m.d[1] + 0.8).abs() < 0.1,
            "{:?} {:?}",
            m.c,
            m.d
        );
        assert!((m.f[1] + 1.412).abs() < 0.05, "{:?}", m.f);
    }

    #[test]
    fn too_few_samples_is_an_error() {
        let (y, u) = data(12, 1);
        let o = Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        };
        let err = estimate(Structure::Armax, o, 60.0, &y, &u, &PemOptions::default()).unwrap_err();
        assert!(matches!(err, IdentError::TooFewSamples { .. }), "{err}");
    }

    #[test]
    fn constant_input_is_rank_deficient() {
        let y: Vec<f64> = noise(200, 4, 1.0);
        let u = vec![1.0; 200];
        let o = Orders {
            na: 1,
            nb: 2,
            nk: 1,
            ..Default::default()
        };
        let err = estimate(Structure::Arx, o, 60.0, &y, &u, &PemOptions::default()).unwrap_err();
        assert!(matches!(err, IdentError::RankDeficient { .. }), "{err}");
    }
}
