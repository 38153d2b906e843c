//! Recursive identification: parameters tracked sample by sample, for a pool whose dynamics
//! move with the flow regime.
//!
//! Three recursions of the linear-regression form `y(t) = phi(t)^T theta + e(t)` (Ljung 1999,
//! ch. 11; Söderström & Stoica 1989, ch. 9):
//!
//! * **RLS** (ARX): `phi(t) = [-y(t-1) .. -y(t-na), u(t-nk) .. u(t-nk-nb+1)]`.
//! * **RELS** (ARMAX, extended least squares): `phi` also holds the past residuals
//!   `eps(t-1) .. eps(t-nc)`, `eps(t) = y(t) - phi(t)^T theta(t)` (a posteriori).
//! * **RPEM** (ARMAX, recursive prediction-error method, Ljung 1999 eq. 11.60–11.63): the
//!   gain uses the gradient `psi(t) = phi(t) / C(q, theta(t))` (the regressor filtered by
//!   `1/C`) instead of `phi`; when the current `C` is not stable the filtering is skipped
//!   for that sample (the projection of Ljung 1999 sec. 11.7, done on the gradient).
//!
//! With `z = psi` (RPEM) or `z = phi` (RLS, RELS) and the a-priori error
//! `e = y(t) - phi(t)^T theta(t-1)`, every method updates (Ljung 1999 eq. 11.16, 11.66)
//!
//! ```text
//! K(t)     = P(t-1) z / (lambda + z^T P(t-1) z)
//! theta(t) = theta(t-1) + K(t) e
//! P(t)     = (P(t-1) - K(t) z^T P(t-1)) / lambda                  (forgetting factor lambda)
//! P(t)     =  P(t-1) - K(t) z^T P(t-1) + R1                       (Kalman, lambda = 1)
//! ```
//!
//! The Kalman form takes the parameters as a random walk `theta(t) = theta(t-1) + w(t)`,
//! `E w w^T = R1 = q I` in units of the noise variance (`q = R1/R2` of Ljung eq. 11.67: only
//! the ratio changes the estimate).
//!
//! **Initialisation.** `theta` and `P` start from ordinary least squares on the first
//! `n_init` rows (default `max(4 d, 20)`, `d` parameters; grown by `d` rows at a time until
//! the block determines the parameters): `P = (Phi^T Phi)^-1`. The
//! recursion then computes the least-squares estimate on all rows exactly (the matrix
//! inversion lemma is an identity), so with `lambda = 1` RLS equals batch ARX to rounding —
//! no large-`P0` approximation. For RELS and RPEM the first block is an ARX fit with `C = 1`,
//! its residuals fill the `eps` regressors and their block of `P` is `I / (n_init s^2)`, `s^2`
//! the residual variance of the block (uncorrelated residual regressors of that variance).
//!
//! **Standard deviations.** The weighted least-squares estimate with weights `lambda^(t-s)`
//! has covariance `sigma^2 P S P` with `S(t) = lambda^2 S(t-1) + z z^T` (the sandwich: the
//! weights enter squared), exact for white noise and given regressors; with `lambda = 1`,
//! `S = P^-1` and it is `sigma^2 P`. `Q = P S P` is propagated in `O(d^2)` per sample as
//! `Q(t) = (I - K z^T) Q(t-1) (I - z K^T) + K K^T` (from `P(t) = (I - K z^T) P(t-1)/lambda`
//! and `P(t) z = K`). In the Kalman form `sigma^2 P` is the posterior
//! covariance. `sigma^2` is the weighted residual cost
//! `J(t) = lambda J(t-1) + lambda e^2 / (lambda + z^T P z)` (`phi` for RLS: the exact
//! minimal weighted loss) divided by `n_eff - d`, `n_eff(t) = lambda n_eff(t-1) + 1`.

use crate::error::IdentError;
use crate::estimate::{Convergence, Estimate, StopReason};
use crate::lsq::QrLsq;
use crate::model::{parameter_names, Orders, PolyModel, Structure};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Which recursion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecursiveMethod {
    /// Recursive least squares (ARX).
    Rls,
    /// Recursive extended least squares (ARMAX).
    Rels,
    /// Recursive prediction-error method (ARMAX, gradient filtered by `1/C`).
    Rpem,
}

impl RecursiveMethod {
    /// The lowercase name (`rls`, `rels`, `rpem`).
    pub fn name(self) -> &'static str {
        match self {
            RecursiveMethod::Rls => "rls",
            RecursiveMethod::Rels => "rels",
            RecursiveMethod::Rpem => "rpem",
        }
    }

    /// The model structure the recursion estimates.
    pub fn structure(self) -> Structure {
        match self {
            RecursiveMethod::Rls => Structure::Arx,
            _ => Structure::Armax,
        }
    }
}

impl std::str::FromStr for RecursiveMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rls" => Ok(RecursiveMethod::Rls),
            "rels" => Ok(RecursiveMethod::Rels),
            "rpem" => Ok(RecursiveMethod::Rpem),
            o => Err(format!(
                "unknown recursive method '{o}': choose rls, rels or rpem"
            )),
        }
    }
}

/// How old data are discounted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Adaptation {
    /// Exponential forgetting with factor `lambda` in `(0, 1]` (memory `1/(1-lambda)`).
    Forgetting(f64),
    /// Kalman filter for random-walk parameters, `R1 = q I` in units of the noise variance.
    RandomWalk(f64),
}

/// Options of [`recursive`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecursiveOptions {
    /// The recursion.
    pub method: RecursiveMethod,
    /// Forgetting factor or random-walk variance.
    pub adaptation: Adaptation,
    /// Rows of the initial least-squares block; `None`: `max(4 d, 20)`.
    pub n_init: Option<usize>,
    /// Keep every `record_every`-th row of the trajectory (1: every sample; the last
    /// sample is always kept). A long SCADA log (10^6 samples) rarely needs every row, and
    /// storing them costs more than the recursion.
    pub record_every: usize,
}

impl RecursiveOptions {
    /// Options of `method` with `adaptation`, the default initial block and every row kept.
    pub fn new(method: RecursiveMethod, adaptation: Adaptation) -> Self {
        RecursiveOptions {
            method,
            adaptation,
            n_init: None,
            record_every: 1,
        }
    }
}

/// Parameter trajectories over a record.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Parameter names (`a1.., b1.., c1..`).
    pub names: Vec<String>,
    /// Sample index of each row (the first is the last row of the initial block).
    pub samples: Vec<usize>,
    /// `theta(t)`, one row per entry of `samples`, row-major (`samples.len() x d`).
    pub theta: Vec<f64>,
    /// Standard deviations, same layout as `theta`.
    pub std: Vec<f64>,
    /// The final estimate (model, covariance, noise variance, loss over the tracked rows).
    pub last: Estimate,
    /// Rows of the initial least-squares block.
    pub n_init: usize,
}

impl Trajectory {
    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.names.len()
    }

    /// Row `i` of the parameter trajectory.
    pub fn theta_at(&self, i: usize) -> &[f64] {
        let d = self.n_params();
        &self.theta[i * d..(i + 1) * d]
    }

    /// Row `i` of the standard deviations.
    pub fn std_at(&self, i: usize) -> &[f64] {
        let d = self.n_params();
        &self.std[i * d..(i + 1) * d]
    }
}

/// Tracks the parameters of an ARX (`RLS`) or ARMAX (`RELS`, `RPEM`) model of `orders`
/// over the record `y`, `u` (see the module docs for the recursions).
///
/// Errors: [`IdentError::InvalidOrders`] (ARMAX without `nc`, a forgetting factor outside
/// `(0, 1]`, a negative random-walk variance), [`IdentError::LengthMismatch`],
/// [`IdentError::NonFiniteData`], [`IdentError::TooFewSamples`] (record shorter than the
/// initial block plus its lags), [`IdentError::RankDeficient`] (the initial block does not
/// determine the parameters: give a longer one).
pub fn recursive(
    orders: Orders,
    sample_time_s: f64,
    y: &[f64],
    u: &[f64],
    opts: &RecursiveOptions,
) -> Result<Trajectory, IdentError> {
    let structure = opts.method.structure();
    let o = Orders::for_structure(structure, orders);
    o.validate(structure)?;
    let bad = |message: String| IdentError::InvalidOrders {
        structure: opts.method.name().into(),
        message,
    };
    let (lambda, q) = match opts.adaptation {
        Adaptation::Forgetting(l) if l > 0.0 && l <= 1.0 => (l, 0.0),
        Adaptation::RandomWalk(q) if q >= 0.0 && q.is_finite() => (1.0, q),
        Adaptation::Forgetting(l) => {
            return Err(bad(format!(
                "forgetting factor {l} is outside (0, 1]; 0.99 remembers about 100 samples"
            )))
        }
        Adaptation::RandomWalk(q) => {
            return Err(bad(format!(
                "random-walk variance {q} must be a finite number >= 0"
            )))
        }
    };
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
    let (na, nb, nc, nk) = (o.na, o.nb, o.nc, o.nk);
    let d = na + nb + nc;
    let n = y.len();
    let t0 = na.max(nc).max((nk + nb).saturating_sub(1));
    let n_init = opts.n_init.unwrap_or((4 * d).max(20)).max(na + nb + 1);
    if n < t0 + n_init + 1 {
        return Err(IdentError::TooFewSamples {
            structure: opts.method.name().into(),
            orders: o.label(structure),
            parameters: d,
            needed: t0 + n_init + 1,
            available: n,
        });
    }
    let fill_arx = |t: usize, phi: &mut [f64]| {
        for i in 0..na {
            phi[i] = -y[t - 1 - i];
        }
        for j in 0..nb {
            phi[na + j] = u[t - nk - j];
        }
    };
    // Initial block: ARX least squares on rows t0 .. t0 + n_init, the block grown (by d
    // rows at a time) until it determines the parameters: a record that starts with the
    // input held still would otherwise have no estimate to start from.
    let pa = na + nb;
    let mut lsq = QrLsq::new(pa);
    let mut phi = vec![0.0; d];
    let mut t = t0;
    let mut last_condition = f64::INFINITY;
    let sol = loop {
        fill_arx(t, &mut phi[..pa]);
        lsq.push(&phi[..pa], y[t]);
        t += 1;
        let rows = t - t0;
        if rows >= n_init && (rows - n_init) % d.max(1) == 0 {
            match lsq.clone().solve() {
                Ok(s) => break s,
                Err(c) => last_condition = c,
            }
        }
        if t + 1 >= n {
            return Err(IdentError::RankDeficient {
                structure: opts.method.name().into(),
                orders: o.label(structure),
                condition: last_condition,
            });
        }
    };
    let n_init = t - t0;
    let mut theta = vec![0.0; d];
    theta[..pa].copy_from_slice(&sol.theta);
    let mut p = vec![0.0; d * d];
    // Symmetric to the bit from the start: the updates keep it so (see `Track::run`).
    for i in 0..pa {
        for j in 0..pa {
            p[i * d + j] = 0.5 * (sol.inv_gram[(i, j)] + sol.inv_gram[(j, i)]);
        }
    }
    // Residuals of the initial block (a posteriori), for the eps regressors.
    let mut eps = vec![0.0; n];
    for t in t0..t0 + n_init {
        fill_arx(t, &mut phi[..pa]);
        eps[t] = y[t] - dot(&phi[..pa], &theta[..pa]);
    }
    let s2 = (sol.rss / n_init as f64).max(f64::MIN_POSITIVE);
    for i in pa..d {
        p[i * d + i] = 1.0 / (n_init as f64 * s2);
    }
    // Q = P S P, the sandwich, starts at P (S = P^-1: the block is unweighted).
    let sandwich = lambda < 1.0;
    let mut qm = if sandwich { p.clone() } else { Vec::new() };
    let cost = sol.rss;
    let n_eff = n_init as f64;
    let names = parameter_names(&o);
    let every = opts.record_every.max(1);
    let first_sample = t0 + n_init - 1;
    // Rows kept: samples first_sample + k * every, and the last one.
    let kept = |t: usize| (t - first_sample) % every == 0 || t == n - 1;
    // Every `every`-th sample from `first_sample`, then the last one if it is not among them
    // (built by steps, not by filtering every sample: 10^6 pushes into a growing vector
    // were a tenth of the time of a long record).
    let mut samples: Vec<usize> = trajectory_vec((n - first_sample).div_ceil(every) + 1);
    samples.extend((first_sample..n).step_by(every));
    if samples.last() != Some(&(n - 1)) {
        samples.push(n - 1);
    }
    debug_assert!(samples.iter().all(|&t| kept(t)));
    let rows = samples.len();
    let mut out_theta = trajectory_buffer(rows * d);
    let mut out_std = trajectory_buffer(rows * d);
    let mut pz = vec![0.0; d];
    let mut kv = vec![0.0; d];
    let mut w = vec![0.0; d];
    let mut z = vec![0.0; d];
    // psi history for RPEM: psi(t-i), i = 1..nc.
    let mut psi_hist = vec![0.0; nc.max(1) * d];
    let record0 = |row: usize,
                   theta: &[f64],
                   cov: &[f64],
                   sigma2: f64,
                   out_theta: &mut [f64],
                   out_std: &mut [f64]| {
        out_theta[row * d..(row + 1) * d].copy_from_slice(theta);
        for (i, sd) in out_std[row * d..(row + 1) * d].iter_mut().enumerate() {
            *sd = (sigma2 * cov[i * d + i]).max(0.0).sqrt();
        }
    };
    let sigma2_of = |cost: f64, n_eff: f64| cost / (n_eff - d as f64).max(1.0);
    record0(
        0,
        &theta,
        &p,
        sigma2_of(cost, n_eff),
        &mut out_theta,
        &mut out_std,
    );
    let mut tr = Track {
        y,
        u,
        na,
        nb,
        nk,
        nc,
        d,
        lambda,
        q,
        sandwich,
        rpem: opts.method == RecursiveMethod::Rpem && nc > 0,
        first_sample,
        every,
        phi: &mut phi,
        eps: &mut eps,
        theta: &mut theta,
        p: &mut p,
        qm: &mut qm,
        pz: &mut pz,
        kv: &mut kv,
        w: &mut w,
        z: &mut z,
        psi_hist: &mut psi_hist,
        out_theta: &mut out_theta,
        out_std: &mut out_std,
        cost,
        n_eff,
        rss_tracked: 0.0,
        row: 0,
    };
    // The loop compiled for each small number of parameters (constant trip counts: the
    // products below unrolled and vectorised), the general one beyond.
    let from = t0 + n_init;
    #[cfg(test)]
    let general = tests::PATH.get() == tests::Path::General;
    #[cfg(not(test))]
    let general = false;
    match (if general { 0 } else { d }, tr.rpem) {
        (1, false) => tr.run_fixed::<1>(from),
        (2, false) => tr.run_fixed::<2>(from),
        (3, false) => tr.run_fixed::<3>(from),
        (4, false) => tr.run_fixed::<4>(from),
        (5, false) => tr.run_fixed::<5>(from),
        (6, false) => tr.run_fixed::<6>(from),
        (7, false) => tr.run_fixed::<7>(from),
        (8, false) => tr.run_fixed::<8>(from),
        (9, false) => tr.run_fixed::<9>(from),
        (10, false) => tr.run_fixed::<10>(from),
        (1, true) => tr.run::<1>(from),
        (2, true) => tr.run::<2>(from),
        (3, true) => tr.run::<3>(from),
        (4, true) => tr.run::<4>(from),
        (5, true) => tr.run::<5>(from),
        (6, true) => tr.run::<6>(from),
        (_, true) | (0 | 11.., false) => tr.run::<0>(from),
    }
    let (cost, n_eff, rss_tracked) = (tr.cost, tr.n_eff, tr.rss_tracked);
    let last_t = n - 1;
    let sigma2 = sigma2_of(cost, n_eff);
    let cov = if sandwich { &qm } else { &p };
    let covariance = DMatrix::from_fn(d, d, |i, j| {
        sigma2 * 0.5 * (cov[i * d + j] + cov[j * d + i])
    });
    let tracked = (last_t + 1 - (t0 + n_init)).max(1);
    let loss = rss_tracked / tracked as f64;
    let model = PolyModel::from_theta(structure, o, sample_time_s, &theta);
    Ok(Trajectory {
        n_init,
        names,
        samples,
        theta: out_theta,
        std: out_std,
        last: Estimate {
            model,
            covariance,
            noise_variance: sigma2,
            loss,
            n_samples: tracked,
            n_initial_state: 0,
            covariance_ar_order: 0,
            output_offset: None,
            convergence: Convergence {
                iterations: 0,
                cost_evaluations: 0,
                stop_reason: StopReason::LeastSquares,
                initial_loss: sol.rss / n_init as f64,
                final_loss: loss,
            },
        },
    })
}

/// The state of the recursive loop of [`recursive`] (its `for t` loop as a method, so that
/// it can be compiled for a constant number of parameters `D`; `D = 0` reads `d`).
struct Track<'a> {
    y: &'a [f64],
    u: &'a [f64],
    na: usize,
    nb: usize,
    nk: usize,
    nc: usize,
    d: usize,
    lambda: f64,
    q: f64,
    sandwich: bool,
    rpem: bool,
    first_sample: usize,
    every: usize,
    phi: &'a mut [f64],
    eps: &'a mut [f64],
    theta: &'a mut [f64],
    p: &'a mut [f64],
    qm: &'a mut [f64],
    pz: &'a mut [f64],
    kv: &'a mut [f64],
    w: &'a mut [f64],
    z: &'a mut [f64],
    psi_hist: &'a mut [f64],
    out_theta: &'a mut [f64],
    out_std: &'a mut [f64],
    cost: f64,
    n_eff: f64,
    rss_tracked: f64,
    row: usize,
}

impl Track<'_> {
    /// Samples `from..n`: the update of the module docs, each kept sample recorded.
    #[inline(always)]
    fn run<const D: usize>(&mut self, from: usize) {
        let d = if D > 0 { D } else { self.d };
        let (y, u) = (self.y, self.u);
        let (na, nb, nk, nc) = (self.na, self.nb, self.nk, self.nc);
        let pa = na + nb;
        let (lambda, q, sandwich) = (self.lambda, self.q, self.sandwich);
        let n = y.len();
        let il = 1.0 / lambda;
        let phi = &mut self.phi[..d];
        let theta = &mut self.theta[..d];
        let p = &mut self.p[..d * d];
        let pz = &mut self.pz[..d];
        let kv = &mut self.kv[..d];
        let w = &mut self.w[..d];
        let z = &mut self.z[..d];
        let qm = &mut self.qm[..if sandwich { d * d } else { 0 }];
        let eps = &mut *self.eps;
        let psi_hist = &mut *self.psi_hist;
        for t in from..n {
            for i in 0..na {
                phi[i] = -y[t - 1 - i];
            }
            for j in 0..nb {
                phi[na + j] = u[t - nk - j];
            }
            for i in 0..nc {
                phi[pa + i] = eps[t - 1 - i];
            }
            let e = y[t] - dot(phi, theta);
            // Gradient direction z.
            if self.rpem {
                let c = &theta[pa..];
                let stable = canalid_lti::poly::is_stable(&monic(c));
                for k in 0..d {
                    let mut v = phi[k];
                    if stable {
                        for i in 0..nc {
                            v -= c[i] * psi_hist[i * d + k];
                        }
                    }
                    z[k] = v;
                }
                psi_hist.copy_within(0..(nc - 1) * d, d);
                psi_hist[..d].copy_from_slice(z);
            } else {
                z.copy_from_slice(phi);
            }
            for (pzi, row) in pz.iter_mut().zip(p.chunks_exact(d)) {
                *pzi = dot(row, z);
            }
            let denom = lambda + dot(z, pz);
            let inv = 1.0 / denom;
            // K = P z / denom = P(t) z.
            for (ki, pzi) in kv.iter_mut().zip(pz.iter()) {
                *ki = pzi * inv;
            }
            let k = &*kv;
            for (th, ki) in theta.iter_mut().zip(k) {
                *th += ki * e;
            }
            // P <- (P - P z z^T P / denom) / lambda (+ q I), with (pz_i pz_j) / denom: the
            // product is commutative, so P stays exactly symmetric. An asymmetric update
            // (P - K (z^T P)) lets rounding grow like lambda^-t in the antisymmetric part
            // (Ljung & Ljung 1985, Automatica 21:157): 1e-15 to 1e-5 in 3000 samples at
            // lambda = 0.995, measured.
            // (P / lambda computed while the division runs: off the dependency chain.)
            let inv_l = inv * il;
            for (prow, &pzi) in p.chunks_exact_mut(d).zip(pz.iter()) {
                for (pij, &pzj) in prow.iter_mut().zip(pz.iter()) {
                    *pij = *pij * il - pzi * pzj * inv_l;
                }
            }
            if q > 0.0 {
                for i in 0..d {
                    p[i * d + i] += q;
                }
            }
            if sandwich {
                // Q = P S P with S(t) = lambda^2 S(t-1) + z z^T and P(t) = (I - K z^T) P /
                // lambda: Q(t) = (I - K z^T) Q (I - z K^T) + K K^T (P(t) z = K), O(d^2).
                for (wi, row) in w.iter_mut().zip(qm.chunks_exact(d)) {
                    *wi = dot(row, z);
                }
                let zw = 1.0 + dot(z, w);
                // Each term symmetric in (i, j) to the bit, as for P.
                for (qrow, (&ki, &wi)) in qm.chunks_exact_mut(d).zip(k.iter().zip(w.iter())) {
                    for (qij, (&kj, &wj)) in qrow.iter_mut().zip(k.iter().zip(w.iter())) {
                        *qij += ki * kj * zw - (ki * wj + wi * kj);
                    }
                }
            }
            self.cost = lambda * self.cost + lambda * e * e / denom;
            self.n_eff = lambda * self.n_eff + 1.0;
            eps[t] = y[t] - dot(phi, theta);
            self.rss_tracked += e * e;
            if (t - self.first_sample) % self.every == 0 || t == n - 1 {
                self.row += 1;
                let sigma2 = self.cost / (self.n_eff - d as f64).max(1.0);
                let cov: &[f64] = if sandwich { qm } else { p };
                let r = self.row;
                self.out_theta[r * d..(r + 1) * d].copy_from_slice(theta);
                for (i, sd) in self.out_std[r * d..(r + 1) * d].iter_mut().enumerate() {
                    *sd = (sigma2 * cov[i * d + i]).max(0.0).sqrt();
                }
            }
        }
    }
}

impl Track<'_> {
    /// [`Track::run`] for RLS and RELS (no RPEM filter) with `D` parameters: the same
    /// update, with the state (`theta`, `P`, `Q`, `phi`) in local arrays of constant size
    /// that the compiler keeps in registers (the slices of `run` are re-read and re-stored
    /// at every sample, as they may alias the outputs), `P z` and `Q z` formed from whole
    /// rows (the matrices are symmetric), and the kept samples counted down instead of a
    /// division per sample. The arithmetic is that of `run` but for the order of the terms
    /// of the sums.
    fn run_fixed<const D: usize>(&mut self, from: usize) {
        // The same loop compiled for AVX2 when the processor has it: with `D` up to 4 a row
        // of `P` is one vector register. LLVM contracts no multiply-add without fast-math,
        // so both versions compute the same operations in the same order: the results are
        // bit-identical (a test checks it), only faster.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && self.avx2_allowed() {
            // SAFETY: the processor supports AVX2 (checked just above).
            unsafe { self.run_fixed_avx2::<D>(from) };
            return;
        }
        self.run_fixed_body::<D>(from);
    }

    /// Whether the AVX2 build of the loop may run (tests compare it with the portable one).
    #[cfg(target_arch = "x86_64")]
    fn avx2_allowed(&self) -> bool {
        #[cfg(test)]
        return tests::PATH.get() != tests::Path::Portable;
        #[cfg(not(test))]
        true
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_fixed_avx2<const D: usize>(&mut self, from: usize) {
        self.run_fixed_body::<D>(from);
    }

    #[inline(always)]
    fn run_fixed_body<const D: usize>(&mut self, from: usize) {
        debug_assert!(!self.rpem && D == self.d);
        let (y, u) = (self.y, self.u);
        let (na, nb, nk, nc) = (self.na, self.nb, self.nk, self.nc);
        let pa = na + nb;
        let (lambda, q, sandwich) = (self.lambda, self.q, self.sandwich);
        let n = y.len();
        let il = 1.0 / lambda;
        let mut theta = [0.0; D];
        theta.copy_from_slice(&self.theta[..D]);
        let mut p = [[0.0; D]; D];
        let mut qm = [[0.0; D]; D];
        for i in 0..D {
            p[i].copy_from_slice(&self.p[i * D..(i + 1) * D]);
            if sandwich {
                qm[i].copy_from_slice(&self.qm[i * D..(i + 1) * D]);
            }
        }
        // `P` and `Q` are symmetric, so `P z` is the combination of the rows of `P` with the
        // weights `z` (`sum_j z_j P[j]`): whole rows multiplied and added, one vector
        // register per row for `D <= 4` with AVX, and no horizontal sum on the dependency
        // chain `P -> P z -> z^T P z -> K -> P`.
        let comb = |m: &[[f64; D]; D], z: &[f64; D]| -> [f64; D] {
            let mut r = [0.0; D];
            for (row, &zj) in m.iter().zip(z) {
                for (ri, mi) in r.iter_mut().zip(row) {
                    *ri += zj * mi;
                }
            }
            r
        };
        // Four partial sums, added as a tree (the dot products left are off the chain or
        // once per sample).
        let dotn = |a: &[f64; D], b: &[f64; D]| -> f64 {
            let mut s = [0.0; 4];
            for k in 0..D {
                s[k % 4] += a[k] * b[k];
            }
            (s[0] + s[1]) + (s[2] + s[3])
        };
        let eps = &mut *self.eps;
        let (mut cost, mut n_eff, mut rss) = (self.cost, self.n_eff, self.rss_tracked);
        let mut row = self.row;
        // Samples to the next kept one: kept are first_sample + k every, and n - 1.
        let mut to_keep = if from <= self.first_sample {
            self.first_sample - from
        } else {
            let past = (from - self.first_sample) % self.every;
            if past == 0 {
                0
            } else {
                self.every - past
            }
        };
        let mut phi = [0.0; D];
        for t in from..n {
            for i in 0..na {
                phi[i] = -y[t - 1 - i];
            }
            for j in 0..nb {
                phi[na + j] = u[t - nk - j];
            }
            for i in 0..nc {
                phi[pa + i] = eps[t - 1 - i];
            }
            let z = &phi;
            let e = y[t] - dotn(&phi, &theta);
            // pz = P z, the gain K = pz / denom.
            let pz = comb(&p, z);
            let denom = lambda + dotn(z, &pz);
            let inv = 1.0 / denom;
            let mut k = [0.0; D];
            for (ki, pi) in k.iter_mut().zip(&pz) {
                *ki = pi * inv;
            }
            for (ti, ki) in theta.iter_mut().zip(&k) {
                *ti += ki * e;
            }
            // P <- (P - pz pz^T / denom) / lambda, exactly symmetric (see `run`).
            let inv_l = inv * il;
            for (prow, &pzi) in p.iter_mut().zip(&pz) {
                for (pij, pzj) in prow.iter_mut().zip(&pz) {
                    *pij = *pij * il - pzi * pzj * inv_l;
                }
            }
            if q > 0.0 {
                for (i, prow) in p.iter_mut().enumerate() {
                    prow[i] += q;
                }
            }
            if sandwich {
                // Q <- (I - K z^T) Q (I - z K^T) + K K^T
                //    = Q - K w^T - w K^T + (1 + z^T w) K K^T,   w = Q z.
                let w = comb(&qm, z);
                let zw = 1.0 + dotn(z, &w);
                for ((qrow, &ki), &wi) in qm.iter_mut().zip(&k).zip(&w) {
                    for ((qij, kj), wj) in qrow.iter_mut().zip(&k).zip(&w) {
                        *qij += ki * kj * zw - (ki * wj + wi * kj);
                    }
                }
            }
            cost = lambda * cost + lambda * e * e / denom;
            n_eff = lambda * n_eff + 1.0;
            // The a-posteriori residual feeds the eps regressors of RELS; RLS has none.
            if nc > 0 {
                eps[t] = y[t] - dotn(&phi, &theta);
            }
            rss += e * e;
            let keep = to_keep == 0;
            to_keep = if keep { self.every - 1 } else { to_keep - 1 };
            if keep || t == n - 1 {
                row += 1;
                let sigma2 = cost / (n_eff - D as f64).max(1.0);
                let cov = if sandwich { &qm } else { &p };
                let out_t = &mut self.out_theta[row * D..(row + 1) * D];
                out_t.copy_from_slice(&theta);
                let out_s = &mut self.out_std[row * D..(row + 1) * D];
                for (i, o) in out_s.iter_mut().enumerate() {
                    *o = (sigma2 * cov[i][i]).max(0.0).sqrt();
                }
            }
        }
        self.theta[..D].copy_from_slice(&theta);
        for i in 0..D {
            self.p[i * D..(i + 1) * D].copy_from_slice(&p[i]);
            if sandwich {
                self.qm[i * D..(i + 1) * D].copy_from_slice(&qm[i]);
            }
        }
        (self.cost, self.n_eff, self.rss_tracked, self.row) = (cost, n_eff, rss, row);
    }
}

/// An empty vector with room for `len` values of a trajectory. Above a few megabytes, on
/// Linux, the kernel is asked to back it with transparent huge pages before it is first
/// written: writing a fresh 32 MB buffer otherwise costs 8192 page faults, which took about
/// a third of the time of a 10^6-sample RLS run (measured with `perf`). Where the kernel
/// declines (THP disabled), the buffer is an ordinary one.
fn trajectory_vec<T>(len: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(len);
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let bytes = len * std::mem::size_of::<T>();
        if bytes >= 2 * HUGE {
            let start = v.as_ptr() as usize;
            // The advice applies to whole 2 MB pages inside the allocation.
            let first = start.div_ceil(HUGE) * HUGE;
            let end = (start + bytes) / HUGE * HUGE;
            if end > first {
                // SAFETY: [first, end) lies inside the allocation of `v`, which is not yet
                // read or written; MADV_HUGEPAGE changes how the kernel backs the pages,
                // never their contents, and its failure (e.g. THP disabled) is harmless.
                unsafe {
                    libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
                }
            }
        }
    }
    v
}

/// [`trajectory_vec`] filled with zeros.
fn trajectory_buffer(len: usize) -> Vec<f64> {
    let mut v = trajectory_vec(len);
    v.resize(len, 0.0);
    v
}

fn monic(c: &[f64]) -> Vec<f64> {
    let mut m = Vec::with_capacity(c.len() + 1);
    m.push(1.0);
    m.extend_from_slice(c);
    m
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The trajectory as CSV: `time_s` (sample index times the sample time), then for every
/// parameter its value and `<name>_std`.
pub fn trajectory_csv(tr: &Trajectory, sample_time_s: f64, start_time_s: f64) -> String {
    let d = tr.n_params();
    let mut s = String::from("time_s");
    for name in &tr.names {
        s.push_str(&format!(",{name},{name}_std"));
    }
    s.push('\n');
    for (i, &t) in tr.samples.iter().enumerate() {
        s.push_str(&format!("{}", start_time_s + t as f64 * sample_time_s));
        for k in 0..d {
            s.push_str(&format!(
                ",{:e},{:e}",
                tr.theta[i * d + k],
                tr.std[i * d + k]
            ));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{estimate, PemOptions};
    use canalid_data::rng::Rng;
    use std::cell::Cell;

    /// Which loop `recursive` runs in this thread (the comparisons of the loops below).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub(super) enum Path {
        /// The fastest one the processor allows.
        Default,
        /// The fixed-size loop without AVX2.
        Portable,
        /// The general loop (`run::<0>`).
        General,
    }

    thread_local! {
        pub(super) static PATH: Cell<Path> = const { Cell::new(Path::Default) };
    }

    fn with_path<T>(path: Path, f: impl FnOnce() -> T) -> T {
        PATH.set(path);
        let r = f();
        PATH.set(Path::Default);
        r
    }

    #[test]
    fn the_fast_loops_compute_what_the_general_loop_computes() {
        // RLS with forgetting (the sandwich std), the Kalman form and RELS: the fixed-size
        // loop with AVX2 equals the portable build bit for bit (same operations, same
        // order), and the general loop to rounding (sums in another order). Measured: 3e-15
        // (RLS) and 4e-12 (RELS, whose residual regressors carry the differences on). With
        // the former update P - K (z^T P), not symmetric to the bit, the two loops drifted
        // apart to 9e-6 in 5000 samples at lambda = 0.995: this test caught it.
        let n = 5000;
        let u = prbs(n, 4);
        let mut r = Rng::new(5);
        let y: Vec<f64> = {
            let truth = PolyModel::from_theta(
                Structure::Armax,
                Orders {
                    na: 2,
                    nb: 2,
                    nc: 1,
                    nk: 2,
                    ..Default::default()
                },
                60.0,
                &[-1.5, 0.7, 1.0, 0.5, 0.4],
            );
            let e: Vec<f64> = (0..n).map(|_| 0.2 * r.normal()).collect();
            let s = truth.simulate(&u);
            let v = canalid_lti::filtered(&truth.c, &truth.a, &e);
            s.iter().zip(&v).map(|(a, b)| a + b).collect()
        };
        let cases = [
            (RecursiveMethod::Rls, 0, Adaptation::Forgetting(0.995)),
            (RecursiveMethod::Rls, 0, Adaptation::RandomWalk(1e-4)),
            (RecursiveMethod::Rels, 1, Adaptation::Forgetting(0.998)),
        ];
        for (method, nc, adaptation) in cases {
            let o = Orders {
                na: 2,
                nb: 2,
                nc,
                nk: 2,
                ..Default::default()
            };
            let opts = RecursiveOptions::new(method, adaptation);
            let run = |path| with_path(path, || recursive(o, 60.0, &y, &u, &opts).unwrap());
            let (fast, portable, general) =
                (run(Path::Default), run(Path::Portable), run(Path::General));
            assert_eq!(fast.theta, portable.theta, "{method:?}");
            assert_eq!(fast.std, portable.std, "{method:?}");
            let worst = fast
                .theta
                .iter()
                .chain(&fast.std)
                .zip(general.theta.iter().chain(&general.std))
                .map(|(a, b)| (a - b).abs() / b.abs().max(1e-3))
                .fold(0.0, f64::max);
            eprintln!("{method:?} {adaptation:?}: worst relative difference {worst:.1e}");
            assert!(worst <= 1e-10, "{method:?}: {worst}");
        }
    }

    fn prbs(n: usize, seed: u64) -> Vec<f64> {
        let mut r = Rng::new(seed);
        let mut u = Vec::with_capacity(n);
        let mut level = 1.0;
        while u.len() < n {
            let hold = 3 + r.below(8) as usize;
            for _ in 0..hold {
                u.push(level);
            }
            level = -level;
        }
        u.truncate(n);
        u
    }

    #[test]
    fn rls_with_lambda_one_is_batch_arx() {
        let o = Orders {
            na: 2,
            nb: 2,
            nk: 3,
            ..Default::default()
        };
        let truth = PolyModel::from_theta(Structure::Arx, o, 60.0, &[-1.5, 0.7, 1.0, 0.5]);
        let n = 2000;
        let u = prbs(n, 1);
        let mut r = Rng::new(2);
        let e: Vec<f64> = (0..n).map(|_| 0.3 * r.normal()).collect();
        let ys = truth.simulate(&u);
        let v = canalid_lti::filtered(&[1.0], &truth.a, &e);
        let y: Vec<f64> = ys.iter().zip(&v).map(|(a, b)| a + b).collect();
        let tr = recursive(
            o,
            60.0,
            &y,
            &u,
            &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(1.0)),
        )
        .unwrap();
        let batch = estimate(Structure::Arx, o, 60.0, &y, &u, &PemOptions::default()).unwrap();
        let th = batch.model.theta();
        let sd = batch.std();
        let last = tr.last.model.theta();
        let last_sd = tr.std_at(tr.samples.len() - 1);
        for i in 0..4 {
            // Same least-squares problem (rows t >= max(na, nk+nb-1)), solved by QR once and
            // by the matrix inversion lemma 1990 times: agreement to rounding, 1e-8 relative.
            assert!(
                (last[i] - th[i]).abs() < 1e-8 * (1.0 + th[i].abs()),
                "{i}: {} vs {}",
                last[i],
                th[i]
            );
            assert!((last_sd[i] - sd[i]).abs() < 1e-8 * sd[i], "{i}");
        }
        assert!((tr.last.noise_variance - batch.noise_variance).abs() < 1e-8);
        // A prefix of the record too: row k of the trajectory is LS on rows up to its sample.
        let k = 500;
        let t = tr.samples[k];
        let pre = estimate(
            Structure::Arx,
            o,
            60.0,
            &y[..=t],
            &u[..=t],
            &PemOptions::default(),
        )
        .unwrap();
        for (a, b) in tr.theta_at(k).iter().zip(pre.model.theta()) {
            assert!((a - b).abs() < 1e-8 * (1.0 + b.abs()));
        }
    }

    /// New value of b1 after the step.
    const B_NEW: f64 = 1.5;

    /// ARX(1,1) data whose b1 steps from 1 to [`B_NEW`] at `t_step`, noise sd 0.5.
    ///
    /// The size of the step matters: after `k` samples the weight of the data before the
    /// step is `lambda^k`, so the bias is about `lambda^k Delta`, within 2 sd once
    /// `k > ln(Delta / 2 sd) / (1 - lambda)`; fewer than `3/(1 - lambda)` samples needs
    /// `Delta < 2 e^3 sd = 40 sd`. Here `Delta = 0.5` is 14 sd at `lambda = 0.99` (and 20 at
    /// 0.995): the step is far outside the estimate's band before it happens.
    fn step_data(n: usize, t_step: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let u = prbs(n, seed);
        let mut r = Rng::new(seed + 100);
        let mut y = vec![0.0; n];
        for t in 1..n {
            let b = if t < t_step { 1.0 } else { B_NEW };
            y[t] = 0.7 * y[t - 1] + b * u[t - 1] + 0.5 * r.normal();
        }
        (y, u)
    }

    /// The first sample after `from` with the estimate of parameter `k` within 2 sd of
    /// `truth`, provided the estimate is then tracked: within 2 sd on at least 80 % of the
    /// samples from there to the end (a 2 sd band holds 95 % of a tracked estimate; a
    /// crossing on the way holds none).
    fn first_tracked(tr: &Trajectory, from: usize, k: usize, truth: f64) -> Option<usize> {
        let rows: Vec<usize> = (0..tr.samples.len())
            .filter(|&i| tr.samples[i] >= from)
            .collect();
        let ok = |i: usize| (tr.theta_at(i)[k] - truth).abs() < 2.0 * tr.std_at(i)[k];
        let first = rows.iter().position(|&i| ok(i))?;
        let rest = &rows[first..];
        let inside = rest.iter().filter(|&&i| ok(i)).count();
        (inside as f64 >= 0.8 * rest.len() as f64).then_some(tr.samples[rows[first]])
    }

    #[test]
    fn forgetting_tracks_a_parameter_step_within_three_memories() {
        let o = Orders {
            na: 1,
            nb: 1,
            nk: 1,
            ..Default::default()
        };
        let (n, t_step) = (3000, 1500);
        for lambda in [0.99, 0.995] {
            for seed in 1..=10 {
                let (y, u) = step_data(n, t_step, seed);
                let tr = recursive(
                    o,
                    1.0,
                    &y,
                    &u,
                    &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(lambda)),
                )
                .unwrap();
                let lag = first_tracked(&tr, t_step, 1, B_NEW).expect("tracked") - t_step;
                let limit = (3.0 / (1.0 - lambda)) as usize;
                assert!(lag < limit, "lambda {lambda} seed {seed}: {lag} >= {limit}");
                // Not trivially: before the step the estimate is the old value, the new
                // one is far outside its 2 sd.
                let i = tr.samples.iter().position(|&t| t == t_step - 1).unwrap();
                assert!((tr.theta_at(i)[1] - 1.0).abs() < 3.0 * tr.std_at(i)[1]);
                assert!((tr.theta_at(i)[1] - B_NEW).abs() > 10.0 * tr.std_at(i)[1]);
            }
        }
    }

    #[test]
    fn kalman_random_walk_tracks_the_step_too() {
        let o = Orders {
            na: 1,
            nb: 1,
            nk: 1,
            ..Default::default()
        };
        let (y, u) = step_data(3000, 1500, 4);
        let tr = recursive(
            o,
            1.0,
            &y,
            &u,
            &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::RandomWalk(1e-4)),
        )
        .unwrap();
        let lag = first_tracked(&tr, 1500, 1, B_NEW).expect("tracked") - 1500;
        assert!(lag < 300, "{lag}");
    }

    #[test]
    fn sandwich_std_matches_monte_carlo_spread() {
        // Weighted LS with lambda = 0.98 on a stationary ARX(1,1): the reported sd of b1 at
        // the end equals the spread over 300 records within 15 % (the sd of a sample sd of
        // 300 values is 4 %).
        let o = Orders {
            na: 1,
            nb: 1,
            nk: 1,
            ..Default::default()
        };
        let mut est = Vec::new();
        let mut rep = Vec::new();
        for seed in 0..300 {
            let (y, u) = step_data(800, usize::MAX, 1000 + seed);
            let tr = recursive(
                o,
                1.0,
                &y,
                &u,
                &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(0.98)),
            )
            .unwrap();
            est.push(tr.last.model.b[0]);
            rep.push(tr.last.std()[1]);
        }
        let m = est.iter().sum::<f64>() / 300.0;
        let spread = (est.iter().map(|e| (e - m).powi(2)).sum::<f64>() / 299.0).sqrt();
        let mean_sd = rep.iter().sum::<f64>() / 300.0;
        assert!(
            (mean_sd / spread - 1.0).abs() < 0.15,
            "reported {mean_sd}, spread {spread}"
        );
    }

    #[test]
    fn rels_and_rpem_converge_to_armax() {
        let o = Orders {
            na: 1,
            nb: 1,
            nc: 1,
            nk: 1,
            ..Default::default()
        };
        let truth = PolyModel::from_theta(Structure::Armax, o, 1.0, &[-0.7, 1.0, 0.5]);
        let n = 20_000;
        let u = prbs(n, 9);
        let mut r = Rng::new(10);
        let e: Vec<f64> = (0..n).map(|_| 0.5 * r.normal()).collect();
        let ys = truth.simulate(&u);
        let v = canalid_lti::filtered(&truth.c, &truth.a, &e);
        let y: Vec<f64> = ys.iter().zip(&v).map(|(a, b)| a + b).collect();
        for method in [RecursiveMethod::Rels, RecursiveMethod::Rpem] {
            let tr = recursive(
                o,
                1.0,
                &y,
                &u,
                &RecursiveOptions::new(method, Adaptation::Forgetting(1.0)),
            )
            .unwrap();
            let th = tr.last.model.theta();
            let sd = tr.last.std();
            for (i, (a, b)) in th.iter().zip(truth.theta()).enumerate() {
                // 4 sd: ELS/RPEM are asymptotically the PEM estimate; on 2e4 samples the sd
                // are ~0.01, so the truth is resolved to a few percent.
                assert!(
                    (a - b).abs() < 4.0 * sd[i] && sd[i] < 0.03,
                    "{method:?} {i}: {a} vs {b} sd {}",
                    sd[i]
                );
            }
        }
    }

    #[test]
    fn bad_options_are_errors() {
        let o = Orders {
            na: 1,
            nb: 1,
            nk: 1,
            ..Default::default()
        };
        let (y, u) = step_data(100, 50, 1);
        for a in [
            Adaptation::Forgetting(0.0),
            Adaptation::Forgetting(1.2),
            Adaptation::RandomWalk(-1.0),
        ] {
            let r = recursive(
                o,
                1.0,
                &y,
                &u,
                &RecursiveOptions::new(RecursiveMethod::Rls, a),
            );
            assert!(matches!(r, Err(IdentError::InvalidOrders { .. })), "{a:?}");
        }
        let r = recursive(
            o,
            1.0,
            &y[..10],
            &u[..10],
            &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(0.99)),
        );
        assert!(matches!(r, Err(IdentError::TooFewSamples { .. })));
    }
}
