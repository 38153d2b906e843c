//! Several inputs, one output (MISO): Ljung's multi-input polynomial model (Ljung 1999,
//! sec. 4.2, eq. 4.55),
//!
//! ```text
//! A(q) y(t) = sum_i B_i(q)/F_i(q) u_i(t - nk_i) + C(q)/D(q) e(t),
//! B_i = b_i1 + b_i2 q^-1 + .. + b_i,nb_i q^-(nb_i - 1),   F_i = 1 + f_i1 q^-1 + ..
//! ```
//!
//! with ARX (`C = D = F_i = 1`), OE (`A = C = D = 1`), ARMAX (`D = F_i = 1`) and BJ (`A = 1`)
//! as the special cases. A canal pool's downstream level responds to the upstream gate's
//! flow and to the outflow at its downstream end; measured disturbances (offtakes) are more
//! inputs.
//!
//! The inputs are passed as an [`Inputs`] matrix of shape `(N, m)`, row-major (one row per
//! sample, as a C-ordered numpy array `u[t, i]`), so that a binding can hand over its buffer.
//!
//! **Estimation.** ARX by least squares (QR) over the rows `t >= max(na, nk_i + nb_i - 1)`.
//! OE, ARMAX and BJ by the prediction-error method: minimise `V = 1/N sum eps^2`,
//! `eps = D/C (A y - sum_i B_i/F_i u_i(t - nk_i))`, filters at rest before the first sample
//! (the cost pysib and the textbook PEM minimise; records in deviation from a steady state),
//! by Gauss–Newton with Levenberg–Marquardt damping as [`crate::estimate`], with the analytic
//! gradients (Ljung 1999 sec. 10.3)
//!
//! ```text
//! d eps/d a_k  =  D/C y(t-k)                    d eps/d c_k = -1/C eps(t-k)
//! d eps/d b_ik = -D/(C F_i) u_i(t-nk_i-k+1)     d eps/d d_k =  1/C v(t-k),  v = A y - sum_i w_i
//! d eps/d f_ik =  D/(C F_i) w_i(t-k),           w_i = B_i/F_i u_i(t - nk_i).
//! ```
//!
//! Steps that make an `F_i` or `D` unstable are damped; a root of `C` outside the unit
//! circle is reflected. Initial values: ARX-based Hannan–Rissanen for ARMAX (long ARX with
//! all inputs estimates the innovations, then one regression); for OE two rounds of
//! backfitting of single-input OE models (input `i` fitted to `y` minus the other inputs'
//! current responses); BJ from the MISO OE estimate plus a Hannan–Rissanen ARMA fit of its
//! output error. Covariance `lambda_hat (J^T J)^-1`, `lambda_hat = N V/(N - d)` (Ljung 1999
//! eq. 9.18).

use crate::error::IdentError;
use crate::estimate::{Convergence, StopReason};
use crate::lsq::QrLsq;
use crate::model::{Orders, PolyModel, Structure, MAX_ORDER};
use crate::validate::{fit_percent, residual_tests, CorrelationTest, InformationCriteria};
use canalid_lti::{filter, filtered, poly};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The inputs of a record: `n_inputs` signals of `n_samples` each, stored row-major
/// (`data[t * n_inputs + i]` is input `i` at sample `t`), the layout of a `(N, m)` array.
#[derive(Clone, Debug, PartialEq)]
pub struct Inputs {
    columns: Vec<Vec<f64>>,
}

impl Inputs {
    /// From a row-major `(n_samples, n_inputs)` buffer. Errors when its length is not a
    /// multiple of `n_inputs` or `n_inputs` is 0.
    pub fn from_row_major(data: &[f64], n_inputs: usize) -> Result<Self, IdentError> {
        if n_inputs == 0 || data.len() % n_inputs != 0 {
            return Err(IdentError::InvalidOrders {
                structure: "miso".into(),
                message: format!(
                    "an input buffer of {} values is not N rows of {n_inputs} inputs",
                    data.len()
                ),
            });
        }
        let n = data.len() / n_inputs;
        let columns = (0..n_inputs)
            .map(|i| (0..n).map(|t| data[t * n_inputs + i]).collect())
            .collect();
        Ok(Inputs { columns })
    }

    /// From one vector per input (all the same length).
    pub fn from_columns(columns: Vec<Vec<f64>>) -> Result<Self, IdentError> {
        let n = columns.first().map_or(0, Vec::len);
        if columns.is_empty() {
            return Err(IdentError::InvalidOrders {
                structure: "miso".into(),
                message: "a model needs at least one input".into(),
            });
        }
        if let Some(c) = columns.iter().find(|c| c.len() != n) {
            return Err(IdentError::LengthMismatch {
                input: c.len(),
                output: n,
            });
        }
        Ok(Inputs { columns })
    }

    /// Number of inputs `m`.
    pub fn n_inputs(&self) -> usize {
        self.columns.len()
    }

    /// Number of samples `N`.
    pub fn n_samples(&self) -> usize {
        self.columns[0].len()
    }

    /// Input `i` as a signal.
    pub fn column(&self, i: usize) -> &[f64] {
        &self.columns[i]
    }

    /// All inputs, one slice each.
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.columns
    }

    /// Samples `range` of every input.
    pub fn slice(&self, range: std::ops::Range<usize>) -> Inputs {
        Inputs {
            columns: self
                .columns
                .iter()
                .map(|c| c[range.clone()].to_vec())
                .collect(),
        }
    }
}

/// Orders of a MISO model: one `nb`, `nf`, `nk` per input.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct MisoOrders {
    /// Order of A.
    pub na: usize,
    /// Number of B coefficients of each input.
    pub nb: Vec<usize>,
    /// Order of C.
    pub nc: usize,
    /// Order of D.
    pub nd: usize,
    /// Order of each F.
    pub nf: Vec<usize>,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
}

impl MisoOrders {
    /// The orders `structure` uses, the others zero (`nf` zeros for ARX and ARMAX).
    pub fn for_structure(structure: Structure, o: &MisoOrders) -> MisoOrders {
        let u = structure.uses();
        let m = o.nb.len();
        MisoOrders {
            na: if u[0] { o.na } else { 0 },
            nb: o.nb.clone(),
            nc: if u[2] { o.nc } else { 0 },
            nd: if u[3] { o.nd } else { 0 },
            nf: if u[4] { o.nf.clone() } else { vec![0; m] },
            nk: o.nk.clone(),
        }
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.nb.len()
    }

    /// Number of free parameters.
    pub fn n_params(&self) -> usize {
        self.na + self.nc + self.nd + self.nb.iter().sum::<usize>() + self.nf.iter().sum::<usize>()
    }

    /// The single-input orders of channel `i`.
    pub fn channel(&self, i: usize) -> Orders {
        Orders {
            na: self.na,
            nb: self.nb[i],
            nc: self.nc,
            nd: self.nd,
            nf: self.nf[i],
            nk: self.nk[i],
        }
    }

    /// Checks the orders for `structure` and `m` inputs.
    pub fn validate(&self, structure: Structure, m: usize) -> Result<(), IdentError> {
        let bad = |message: String| IdentError::InvalidOrders {
            structure: structure.name().into(),
            message,
        };
        if self.nb.len() != m || self.nf.len() != m || self.nk.len() != m {
            return Err(bad(format!(
                "nb, nf and nk need one entry per input ({m} inputs; got {}, {}, {})",
                self.nb.len(),
                self.nf.len(),
                self.nk.len()
            )));
        }
        for i in 0..m {
            self.channel(i).validate(structure).map_err(|e| match e {
                IdentError::InvalidOrders { message, .. } => {
                    bad(format!("input {}: {message}", i + 1))
                }
                e => e,
            })?;
        }
        if self.na > MAX_ORDER || self.nc > MAX_ORDER || self.nd > MAX_ORDER {
            return Err(bad(format!("orders above the maximum {MAX_ORDER}")));
        }
        Ok(())
    }

    /// The orders as printed, e.g. `na=2 nb=[2,2] nc=2 nk=[6,2]`.
    pub fn label(&self, structure: Structure) -> String {
        let u = structure.uses();
        let list = |v: &[usize]| {
            format!(
                "[{}]",
                v.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(",")
            )
        };
        let mut s = String::new();
        if u[0] {
            s.push_str(&format!("na={} ", self.na));
        }
        s.push_str(&format!("nb={} ", list(&self.nb)));
        if u[2] {
            s.push_str(&format!("nc={} ", self.nc));
        }
        if u[3] {
            s.push_str(&format!("nd={} ", self.nd));
        }
        if u[4] {
            s.push_str(&format!("nf={} ", list(&self.nf)));
        }
        s.push_str(&format!("nk={}", list(&self.nk)));
        s
    }

    /// First row free of pre-sample values in the ARX regression.
    fn arx_start(&self) -> usize {
        let mut t0 = self.na;
        for i in 0..self.n_inputs() {
            t0 = t0.max((self.nk[i] + self.nb[i]).saturating_sub(1));
        }
        t0
    }
}

/// A MISO polynomial model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoModel {
    /// Structure.
    pub structure: Structure,
    /// Orders.
    pub orders: MisoOrders,
    /// Sample time, s.
    pub sample_time_s: f64,
    /// `[1, a1, ..]`.
    pub a: Vec<f64>,
    /// `B_i`, without the delay's leading zeros.
    pub b: Vec<Vec<f64>>,
    /// `[1, c1, ..]`.
    pub c: Vec<f64>,
    /// `[1, d1, ..]`.
    pub d: Vec<f64>,
    /// `F_i = [1, f_i1, ..]`.
    pub f: Vec<Vec<f64>>,
}

fn monic(x: &[f64]) -> Vec<f64> {
    let mut p = Vec::with_capacity(x.len() + 1);
    p.push(1.0);
    p.extend_from_slice(x);
    p
}

impl MisoModel {
    /// From `theta = [a.., b_1.., .., b_m.., c.., d.., f_1.., .., f_m..]`.
    ///
    /// # Panics
    /// If `theta.len() != orders.n_params()` (a programming error).
    pub fn from_theta(
        structure: Structure,
        orders: MisoOrders,
        sample_time_s: f64,
        theta: &[f64],
    ) -> Self {
        assert_eq!(theta.len(), orders.n_params(), "parameter vector length");
        let mut k = 0;
        let mut take = |n: usize| {
            let s = &theta[k..k + n];
            k += n;
            s.to_vec()
        };
        let a = monic(&take(orders.na));
        let b: Vec<Vec<f64>> = orders.nb.iter().map(|&n| take(n)).collect();
        let c = monic(&take(orders.nc));
        let d = monic(&take(orders.nd));
        let f: Vec<Vec<f64>> = orders.nf.iter().map(|&n| monic(&take(n))).collect();
        MisoModel {
            structure,
            orders,
            sample_time_s,
            a,
            b,
            c,
            d,
            f,
        }
    }

    /// The parameter vector in the order of [`MisoModel::from_theta`].
    pub fn theta(&self) -> Vec<f64> {
        let mut t = self.a[1..].to_vec();
        for b in &self.b {
            t.extend_from_slice(b);
        }
        t.extend_from_slice(&self.c[1..]);
        t.extend_from_slice(&self.d[1..]);
        for f in &self.f {
            t.extend_from_slice(&f[1..]);
        }
        t
    }

    /// Parameter names: `a1..`, `b1_u1..` (coefficient, then input), `c1..`, `d1..`, `f1_u1..`.
    pub fn parameter_names(&self) -> Vec<String> {
        let o = &self.orders;
        let mut names: Vec<String> = (1..=o.na).map(|k| format!("a{k}")).collect();
        for (i, &n) in o.nb.iter().enumerate() {
            names.extend((1..=n).map(|k| format!("b{k}_u{}", i + 1)));
        }
        names.extend((1..=o.nc).map(|k| format!("c{k}")));
        names.extend((1..=o.nd).map(|k| format!("d{k}")));
        for (i, &n) in o.nf.iter().enumerate() {
            names.extend((1..=n).map(|k| format!("f{k}_u{}", i + 1)));
        }
        names
    }

    /// `B_i` with its `nk_i` leading zeros.
    pub fn b_delayed(&self, i: usize) -> Vec<f64> {
        let mut v = vec![0.0; self.orders.nk[i]];
        v.extend_from_slice(&self.b[i]);
        v
    }

    /// The response of the output to input `i` alone, `B_i q^-nk_i / (A F_i) u_i`, from rest.
    pub fn channel_response(&self, i: usize, u: &[f64]) -> Vec<f64> {
        filtered(&self.b_delayed(i), &poly::mul(&self.a, &self.f[i]), u)
    }

    /// Noise-free simulation from rest: the sum of the channel responses.
    pub fn simulate(&self, u: &Inputs) -> Vec<f64> {
        let mut y = vec![0.0; u.n_samples()];
        for i in 0..u.n_inputs() {
            for (yt, v) in y.iter_mut().zip(self.channel_response(i, u.column(i))) {
                *yt += v;
            }
        }
        y
    }

    /// One-step prediction errors `D/C (A y - sum_i B_i/F_i u_i(t - nk_i))`, filters at rest.
    pub fn residuals(&self, y: &[f64], u: &Inputs) -> Vec<f64> {
        let mut v = filtered(&self.a, &[1.0], y);
        for i in 0..u.n_inputs() {
            let w = filtered(&self.b_delayed(i), &self.f[i], u.column(i));
            for (vt, wt) in v.iter_mut().zip(&w) {
                *vt -= wt;
            }
        }
        filtered(&self.d, &self.c, &v)
    }

    /// Channel `i` as a single-input model: `A y = B_i/F_i u_i(t - nk_i) + C/D e` (the
    /// same noise model), for its continuous-time reading, static gain and admissibility.
    pub fn channel(&self, i: usize) -> PolyModel {
        PolyModel {
            structure: self.structure,
            orders: self.orders.channel(i),
            sample_time_s: self.sample_time_s,
            a: self.a.clone(),
            b: self.b[i].clone(),
            c: self.c.clone(),
            d: self.d.clone(),
            f: self.f[i].clone(),
        }
    }

    /// Indices in `theta` of channel `i`'s single-input parameters `[a.., b_i.., c.., d.., f_i..]`
    /// (the order of [`PolyModel::theta`]).
    pub fn channel_indices(&self, i: usize) -> Vec<usize> {
        let o = &self.orders;
        let m = o.n_inputs();
        let nb_total: usize = o.nb.iter().sum();
        let mut idx: Vec<usize> = (0..o.na).collect();
        let b0 = o.na + o.nb[..i].iter().sum::<usize>();
        idx.extend(b0..b0 + o.nb[i]);
        let c0 = o.na + nb_total;
        idx.extend(c0..c0 + o.nc + o.nd);
        let f0 = c0 + o.nc + o.nd + o.nf[..i].iter().sum::<usize>();
        idx.extend(f0..f0 + o.nf[i]);
        debug_assert!(i < m);
        idx
    }

    /// `None` when every channel is admissible ([`PolyModel::inadmissible_reason`]), else
    /// why not, naming the input.
    pub fn inadmissible_reason(&self, names: &[String]) -> Option<String> {
        (0..self.orders.n_inputs()).find_map(|i| {
            self.channel(i).inadmissible_reason().map(|r| {
                format!(
                    "input {}: {r}",
                    names.get(i).cloned().unwrap_or_else(|| (i + 1).to_string())
                )
            })
        })
    }
}

/// A MISO estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct MisoEstimate {
    /// The model.
    pub model: MisoModel,
    /// Covariance of `model.theta()`.
    pub covariance: DMatrix<f64>,
    /// `N V/(N - d)`.
    pub noise_variance: f64,
    /// `V`.
    pub loss: f64,
    /// Samples in the loss.
    pub n_samples: usize,
    /// Order of the AR model of the residuals the covariance accounts for
    /// ([`crate::coloured`]); 0 for the white-noise formula (ARX, ARMAX, BJ, and OE with
    /// white residuals).
    pub covariance_ar_order: usize,
    /// The search record.
    pub convergence: Convergence,
}

impl MisoEstimate {
    /// Standard deviations.
    pub fn std(&self) -> Vec<f64> {
        (0..self.covariance.nrows())
            .map(|i| self.covariance[(i, i)].max(0.0).sqrt())
            .collect()
    }
}

/// Estimates a MISO model of `structure` and `orders` (see the module docs).
///
/// Errors: [`IdentError::InvalidOrders`], [`IdentError::LengthMismatch`],
/// [`IdentError::NonFiniteData`], [`IdentError::TooFewSamples`],
/// [`IdentError::RankDeficient`], [`IdentError::Diverged`].
pub fn estimate_miso(
    structure: Structure,
    orders: &MisoOrders,
    sample_time_s: f64,
    y: &[f64],
    u: &Inputs,
    max_iterations: usize,
) -> Result<MisoEstimate, IdentError> {
    let o = MisoOrders::for_structure(structure, orders);
    o.validate(structure, u.n_inputs())?;
    if u.n_samples() != y.len() {
        return Err(IdentError::LengthMismatch {
            input: u.n_samples(),
            output: y.len(),
        });
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(IdentError::NonFiniteData {
            signal: "output".into(),
            index,
        });
    }
    for (i, c) in u.columns().iter().enumerate() {
        if let Some(index) = c.iter().position(|v| !v.is_finite()) {
            return Err(IdentError::NonFiniteData {
                signal: format!("input {}", i + 1),
                index,
            });
        }
    }
    let d = o.n_params();
    let needed = o.arx_start() + 2 * d + 1;
    if y.len() < needed {
        return Err(IdentError::TooFewSamples {
            structure: structure.name().into(),
            orders: o.label(structure),
            parameters: d,
            needed,
            available: y.len(),
        });
    }
    let rank = |condition| IdentError::RankDeficient {
        structure: structure.name().into(),
        orders: o.label(structure),
        condition,
    };
    match structure {
        Structure::Arx => {
            let s = arx_lsq(&o, y, u).map_err(rank)?;
            let n = s.rows;
            let loss = s.rss / n as f64;
            let noise_variance = s.rss / (n - d) as f64;
            Ok(MisoEstimate {
                model: MisoModel::from_theta(Structure::Arx, o, sample_time_s, &s.theta),
                covariance: s.inv_gram * noise_variance,
                noise_variance,
                loss,
                n_samples: n,
                covariance_ar_order: 0,
                convergence: Convergence {
                    iterations: 0,
                    cost_evaluations: 1,
                    stop_reason: StopReason::LeastSquares,
                    initial_loss: loss,
                    final_loss: loss,
                },
            })
        }
        _ => {
            let theta0 = initial(structure, &o, y, u, max_iterations).map_err(rank)?;
            pem(structure, o, sample_time_s, y, u, theta0, max_iterations)
        }
    }
}

/// ARX least squares over rows `t >= arx_start`: regressors `[-y(t-1).., u_i(t-nk_i)..]`.
fn arx_lsq(o: &MisoOrders, y: &[f64], u: &Inputs) -> Result<crate::lsq::LsqSolution, f64> {
    let p = o.na + o.nb.iter().sum::<usize>();
    let mut q = QrLsq::new(p);
    let mut phi = vec![0.0; p];
    for t in o.arx_start()..y.len() {
        for i in 0..o.na {
            phi[i] = -y[t - 1 - i];
        }
        let mut k = o.na;
        for (i, col) in u.columns().iter().enumerate() {
            for j in 0..o.nb[i] {
                phi[k] = col[t - o.nk[i] - j];
                k += 1;
            }
        }
        q.push(&phi, y[t]);
    }
    q.solve()
}

/// Starting values (see the module docs); the error is a condition number.
fn initial(
    structure: Structure,
    o: &MisoOrders,
    y: &[f64],
    u: &Inputs,
    max_iterations: usize,
) -> Result<Vec<f64>, f64> {
    let m = u.n_inputs();
    let n = y.len();
    match structure {
        Structure::Armax => {
            // Long ARX on all inputs for the innovations, then regression on y, u, e lags.
            let lo = (2 * o.nc + 6).min(n / (8 * (m + 1))).max(o.na + o.nc);
            let long = MisoOrders {
                na: lo,
                nb: vec![lo; m],
                nc: 0,
                nd: 0,
                nf: vec![0; m],
                nk: o.nk.clone(),
            };
            let e: Vec<f64> = match arx_lsq(&long, y, u) {
                Ok(s) => {
                    let mdl = MisoModel::from_theta(Structure::Arx, long.clone(), 1.0, &s.theta);
                    let mut e = mdl.residuals(y, u);
                    for v in e.iter_mut().take(long.arx_start()) {
                        *v = 0.0;
                    }
                    e
                }
                Err(_) => vec![0.0; n],
            };
            let pb: usize = o.nb.iter().sum();
            let p = o.na + pb + o.nc;
            let t0 = o.arx_start().max(long.arx_start() + o.nc);
            let mut q = QrLsq::new(p);
            let mut phi = vec![0.0; p];
            for t in t0..n {
                for i in 0..o.na {
                    phi[i] = -y[t - 1 - i];
                }
                let mut k = o.na;
                for (i, col) in u.columns().iter().enumerate() {
                    for j in 0..o.nb[i] {
                        phi[k] = col[t - o.nk[i] - j];
                        k += 1;
                    }
                }
                for i in 0..o.nc {
                    phi[k + i] = e[t - 1 - i];
                }
                q.push(&phi, y[t]);
            }
            let mut th = match q.solve() {
                Ok(s) => s.theta,
                Err(_) => {
                    let mut t = arx_lsq(o, y, u)?.theta;
                    t.resize(p, 0.0);
                    t
                }
            };
            let c = poly::stabilize(&monic(&th[o.na + pb..]), 1e-3);
            th.truncate(o.na + pb);
            th.extend_from_slice(&c[1..]);
            Ok(th)
        }
        Structure::Oe | Structure::Bj => {
            // Backfitting of single-input OE models.
            let mut b: Vec<Vec<f64>> = o.nb.iter().map(|&k| vec![0.0; k]).collect();
            let mut f: Vec<Vec<f64>> = o.nf.iter().map(|&k| monic(&vec![0.0; k])).collect();
            let mut w: Vec<Vec<f64>> = vec![vec![0.0; n]; m];
            let sub = crate::estimate::PemOptions {
                max_iterations: 30,
                ..Default::default()
            };
            for _round in 0..2 {
                for i in 0..m {
                    let target: Vec<f64> = (0..n)
                        .map(|t| y[t] - (0..m).filter(|&j| j != i).map(|j| w[j][t]).sum::<f64>())
                        .collect();
                    let oi = Orders {
                        nb: o.nb[i],
                        nf: o.nf[i],
                        nk: o.nk[i],
                        ..Default::default()
                    };
                    if let Ok(est) = crate::estimate::estimate(
                        Structure::Oe,
                        oi,
                        1.0,
                        &target,
                        u.column(i),
                        &sub,
                    ) {
                        b[i] = est.model.b.clone();
                        f[i] = est.model.f.clone();
                        w[i] = filtered(&est.model.b_delayed(), &f[i], u.column(i));
                    }
                }
            }
            let oe = MisoOrders {
                na: 0,
                nc: 0,
                nd: 0,
                ..o.clone()
            };
            let mut th: Vec<f64> = b.iter().flatten().copied().collect();
            for fi in &f {
                th.extend_from_slice(&fi[1..]);
            }
            if structure == Structure::Oe {
                return Ok(th);
            }
            let est =
                pem(Structure::Oe, oe, 1.0, y, u, th, max_iterations).map_err(|_| f64::INFINITY)?;
            let mo = est.model;
            let sim = mo.simulate(u);
            let v: Vec<f64> = y.iter().zip(&sim).map(|(a, b)| a - b).collect();
            let (c, d) = crate::estimate::hannan_rissanen_arma(&v, o.nc, o.nd);
            let mut th: Vec<f64> = mo.b.iter().flatten().copied().collect();
            th.extend_from_slice(&c[1..]);
            th.extend_from_slice(&d[1..]);
            for fi in &mo.f {
                th.extend_from_slice(&fi[1..]);
            }
            Ok(th)
        }
        Structure::Arx => unreachable!("ARX is solved directly"),
    }
}

/// The prediction errors and the Jacobian of a MISO model, filters at rest.
struct Work<'a> {
    y: &'a [f64],
    u: &'a Inputs,
    eps: Vec<f64>,
    v: Vec<f64>,
    w: Vec<Vec<f64>>,
    evaluations: usize,
}

impl<'a> Work<'a> {
    fn cost(&mut self, m: &MisoModel) -> f64 {
        self.evaluations += 1;
        let n = self.y.len();
        self.v = filtered(&m.a, &[1.0], self.y);
        for i in 0..self.u.n_inputs() {
            let mut wi = vec![0.0; n];
            filter(&m.b_delayed(i), &m.f[i], self.u.column(i), &mut wi);
            for (vt, wt) in self.v.iter_mut().zip(&wi) {
                *vt -= wt;
            }
            self.w[i] = wi;
        }
        self.eps = filtered(&m.d, &m.c, &self.v);
        self.eps.iter().map(|e| e * e).sum::<f64>() / n as f64
    }

    /// `J^T J` and `J^T eps` at the last evaluated point.
    fn normal_equations(&self, m: &MisoModel) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.y.len();
        let j = self.jacobian(m);
        crate::lsq::normal_matrix(&j, n, &self.eps)
    }

    /// `d eps / d theta` at the last evaluated point, column-major `N x d`.
    fn jacobian(&self, m: &MisoModel) -> Vec<f64> {
        let o = &m.orders;
        let n = self.y.len();
        let p = o.n_params();
        let mut j = vec![0.0; n * p];
        let mut col = 0;
        let put = |base: &[f64], lag: usize, sign: f64, j: &mut [f64], col: &mut usize| {
            let dst = &mut j[*col * n..(*col + 1) * n];
            if lag < n {
                for (d, x) in dst[lag..].iter_mut().zip(&base[..n - lag]) {
                    *d = sign * x;
                }
            }
            *col += 1;
        };
        if o.na > 0 {
            let b = filtered(&m.d, &m.c, self.y);
            for k in 1..=o.na {
                put(&b, k, 1.0, &mut j, &mut col);
            }
        }
        let mut cf_list = Vec::with_capacity(o.n_inputs());
        for i in 0..o.n_inputs() {
            let cf = poly::mul(&m.c, &m.f[i]);
            let b = filtered(&m.d, &cf, self.u.column(i));
            for k in 1..=o.nb[i] {
                put(&b, o.nk[i] + k - 1, -1.0, &mut j, &mut col);
            }
            cf_list.push(cf);
        }
        if o.nc > 0 {
            let b = filtered(&[1.0], &m.c, &self.eps);
            for k in 1..=o.nc {
                put(&b, k, -1.0, &mut j, &mut col);
            }
        }
        if o.nd > 0 {
            let b = filtered(&[1.0], &m.c, &self.v);
            for k in 1..=o.nd {
                put(&b, k, 1.0, &mut j, &mut col);
            }
        }
        for i in 0..o.n_inputs() {
            if o.nf[i] > 0 {
                let b = filtered(&m.d, &cf_list[i], &self.w[i]);
                for k in 1..=o.nf[i] {
                    put(&b, k, 1.0, &mut j, &mut col);
                }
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
        m[(i, i)] += lambda * h[(i, i)].max(1e-12 * dmax).max(f64::MIN_POSITIVE);
    }
    let delta = -m.cholesky()?.solve(g);
    delta.iter().all(|v| v.is_finite()).then_some(delta)
}

/// Gauss–Newton / Levenberg–Marquardt from `theta0` (the rules of [`crate::estimate`]:
/// expected improvement, small step, no further decrease, cost settled over ten steps).
fn pem(
    structure: Structure,
    o: MisoOrders,
    ts: f64,
    y: &[f64],
    u: &Inputs,
    theta0: Vec<f64>,
    max_iterations: usize,
) -> Result<MisoEstimate, IdentError> {
    let n = y.len();
    let diverged = || IdentError::Diverged {
        structure: structure.name().into(),
        orders: o.label(structure),
    };
    let mut ws = Work {
        y,
        u,
        eps: vec![0.0; n],
        v: vec![0.0; n],
        w: vec![vec![0.0; n]; u.n_inputs()],
        evaluations: 0,
    };
    let stab = |mut m: MisoModel| {
        m.c = poly::stabilize(&m.c, 1e-3);
        m.d = poly::stabilize(&m.d, 1e-3);
        for f in m.f.iter_mut() {
            *f = poly::stabilize(f, 1e-3);
        }
        m
    };
    let mut model = stab(MisoModel::from_theta(structure, o.clone(), ts, &theta0));
    let mut theta = model.theta();
    let mut cost = ws.cost(&model);
    if !cost.is_finite() {
        return Err(diverged());
    }
    let initial_loss = cost;
    let tol = 1e-10;
    let mut lambda = 0.0f64;
    let mut iterations = 0;
    let mut recent = std::collections::VecDeque::with_capacity(11);
    let stop_reason = 'outer: loop {
        if iterations >= max_iterations {
            break StopReason::MaxIterations;
        }
        recent.push_back(cost);
        if recent.len() > 10 {
            let old = recent.pop_front().unwrap_or(cost);
            if (old - cost) / cost < 1e-9 {
                break StopReason::CostSettled;
            }
        }
        let (h, g) = ws.normal_equations(&model);
        let sse = cost * n as f64;
        if let Some(gn) = damped_solve(&h, &g, 0.0) {
            if -g.dot(&gn) / sse.max(f64::MIN_POSITIVE) < tol {
                break StopReason::ExpectedImprovement;
            }
        }
        loop {
            if let Some(delta) = damped_solve(&h, &g, lambda) {
                let trial_theta: Vec<f64> =
                    theta.iter().zip(delta.iter()).map(|(a, b)| a + b).collect();
                let mut trial = MisoModel::from_theta(structure, o.clone(), ts, &trial_theta);
                let ok = poly::is_stable(&trial.d) && trial.f.iter().all(|f| poly::is_stable(f));
                if ok {
                    if !poly::is_stable(&trial.c) {
                        trial.c = poly::stabilize(&trial.c, 1e-6);
                    }
                    let trial_cost = ws.cost(&trial);
                    if trial_cost.is_finite() && trial_cost < cost {
                        let rel = (cost - trial_cost) / cost;
                        let new_theta = trial.theta();
                        let step: f64 = new_theta
                            .iter()
                            .zip(&theta)
                            .map(|(a, b)| (a - b) * (a - b))
                            .sum::<f64>()
                            .sqrt();
                        let size: f64 = theta.iter().map(|a| a * a).sum::<f64>().sqrt();
                        theta = new_theta;
                        model = trial;
                        cost = trial_cost;
                        iterations += 1;
                        lambda = if lambda < 1e-7 { 0.0 } else { lambda / 10.0 };
                        if rel < tol && step < 1e-9 * (1.0 + size) {
                            break 'outer StopReason::SmallStep;
                        }
                        continue 'outer;
                    }
                }
            }
            lambda = if lambda == 0.0 { 1e-4 } else { lambda * 10.0 };
            if lambda > 1e12 {
                break 'outer StopReason::NoFurtherDecrease;
            }
        }
    };
    cost = ws.cost(&model);
    if !cost.is_finite() {
        return Err(diverged());
    }
    let (h, _) = ws.normal_equations(&model);
    let d = o.n_params();
    let noise_variance = cost * n as f64 / (n - d) as f64;
    // OE leaves the disturbance unmodelled: the covariance accounts for the residuals'
    // colour (crate::coloured), as the single-input estimate does.
    let coloured = (structure == Structure::Oe)
        .then(|| {
            let j = ws.jacobian(&model);
            crate::coloured::output_error_covariance(&j, n, d, &ws.eps, &h, n - d)
        })
        .flatten();
    let covariance_ar_order = coloured.as_ref().map_or(0, |c| c.1);
    let covariance = match (h.clone().cholesky(), coloured) {
        (Some(_), Some((c, _))) => c,
        (Some(ch), None) => ch.inverse() * noise_variance,
        (None, _) => DMatrix::from_element(d, d, f64::INFINITY),
    };
    Ok(MisoEstimate {
        model,
        covariance,
        noise_variance,
        loss: cost,
        n_samples: n,
        covariance_ar_order,
        convergence: Convergence {
            iterations,
            cost_evaluations: ws.evaluations,
            stop_reason,
            initial_loss,
            final_loss: cost,
        },
    })
}

/// A record with several inputs, split into estimation `[0, n_estimation)` and validation.
#[derive(Clone, Copy, Debug)]
pub struct MisoRecord<'a> {
    /// Output (deviations).
    pub y: &'a [f64],
    /// Inputs (deviations), `(N, m)`.
    pub u: &'a Inputs,
    /// Estimation samples.
    pub n_estimation: usize,
    /// Sample time, s.
    pub sample_time_s: f64,
}

/// One parameter of a MISO report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoParameter {
    /// Name (`a1`, `b1_u2`, ..).
    pub name: String,
    /// Value.
    pub value: f64,
    /// Standard deviation.
    pub std: f64,
}

/// Orders as printed in the MISO JSON (lists for the per-input orders).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoOrdersJson {
    /// Order of A.
    pub na: usize,
    /// Per input.
    pub nb: Vec<usize>,
    /// Order of C.
    pub nc: usize,
    /// Order of D.
    pub nd: usize,
    /// Per input.
    pub nf: Vec<usize>,
    /// Per input, samples.
    pub nk: Vec<usize>,
}

/// Residual tests of a MISO model: whiteness, and independence from each input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoResidualTests {
    /// `validation` or `estimation`.
    pub data: String,
    /// Samples.
    pub n: usize,
    /// Largest lag.
    pub max_lag: usize,
    /// Confidence of the bounds.
    pub confidence: f64,
    /// Autocorrelation of the residuals.
    pub whiteness: CorrelationTest,
    /// Ljung–Box statistic.
    pub ljung_box: crate::validate::LjungBox,
    /// Cross-correlation with each input, in input order.
    pub independence: Vec<CorrelationTest>,
    /// All tests pass.
    pub pass: bool,
}

/// FIT of a MISO model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoFit {
    /// Simulation FIT on the estimation part, %.
    pub estimation: f64,
    /// Simulation FIT on the validation part (simulated from rest at the record start and
    /// carried on), %.
    pub validation: Option<f64>,
    /// `"inf"`: simulation.
    pub horizon: String,
    /// One-step prediction FIT on the validation part (or the estimation part without one).
    pub prediction_1_step: f64,
}

/// The JSON report of a MISO model (see the crate docs for the keys).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoReport {
    /// 1.
    pub schema_version: u32,
    /// Structure.
    pub structure: Structure,
    /// Sample time, s.
    pub sample_time_s: f64,
    /// Input names.
    pub inputs: Vec<String>,
    /// Orders.
    pub orders: MisoOrdersJson,
    /// `[1, a1, ..]`.
    #[serde(rename = "A")]
    pub a: Vec<f64>,
    /// One list per input.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// `[1, c1, ..]`.
    #[serde(rename = "C")]
    pub c: Vec<f64>,
    /// `[1, d1, ..]`.
    #[serde(rename = "D")]
    pub d: Vec<f64>,
    /// One list per input.
    #[serde(rename = "F")]
    pub f: Vec<Vec<f64>>,
    /// Parameters.
    pub parameters: Vec<MisoParameter>,
    /// Covariance.
    pub covariance: Vec<Vec<f64>>,
    /// Noise variance.
    pub noise_variance: f64,
    /// Loss.
    pub loss: f64,
    /// Static gain of each channel, `B_i(1)/(A(1) F_i(1))`.
    pub static_gain: Vec<f64>,
    /// Whether every `A F_i` is stable.
    pub stable: bool,
    /// Admissible (every channel, see [`PolyModel::inadmissible_reason`]).
    pub admissible: bool,
    /// Why not.
    pub inadmissible_reason: Option<String>,
    /// FIT.
    pub fit_percent: MisoFit,
    /// Residual tests.
    pub residual_tests: MisoResidualTests,
    /// AIC, AICc, MDL, FPE.
    pub information_criteria: InformationCriteria,
    /// How the estimate went.
    pub estimation: MisoEstimationInfo,
    /// Estimation samples.
    pub n_estimation: usize,
    /// Validation samples.
    pub n_validation: usize,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Continuous reading per channel (with `continuous`), in input order; `null` for a
    /// channel without one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub continuous: Option<Vec<Option<crate::continuous::ContinuousReport>>>,
}

/// Estimation record of a MISO report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoEstimationInfo {
    /// Method.
    pub method: String,
    /// Samples in the loss.
    pub n_samples: usize,
    /// Accepted iterations.
    pub iterations: usize,
    /// Why it stopped.
    pub stop_reason: StopReason,
    /// Whether converged.
    pub converged: bool,
    /// Initial condition of the estimate.
    pub initial_condition: String,
    /// The covariance formula used ([`crate::coloured::describe`]).
    #[serde(default)]
    pub covariance: String,
    /// AR order of the residual model in the covariance; 0 for the white-noise formula.
    #[serde(default)]
    pub covariance_ar_order: usize,
}

impl MisoReport {
    /// The model.
    pub fn model(&self) -> MisoModel {
        MisoModel {
            structure: self.structure,
            orders: MisoOrders {
                na: self.orders.na,
                nb: self.orders.nb.clone(),
                nc: self.orders.nc,
                nd: self.orders.nd,
                nf: self.orders.nf.clone(),
                nk: self.orders.nk.clone(),
            },
            sample_time_s: self.sample_time_s,
            a: self.a.clone(),
            b: self.b.clone(),
            c: self.c.clone(),
            d: self.d.clone(),
            f: self.f.clone(),
        }
    }

    /// Adds the continuous reading of each channel ([`crate::continuous::continuous_report`]
    /// of [`MisoModel::channel`] with its block of the covariance); a channel without one
    /// gets `null` and a warning.
    pub fn with_continuous(mut self) -> Self {
        let m = self.model();
        let d = self.parameters.len();
        let cov = DMatrix::from_fn(d, d, |i, j| self.covariance[i][j]);
        let mut out = Vec::new();
        for i in 0..m.orders.n_inputs() {
            let idx = m.channel_indices(i);
            let sub = DMatrix::from_fn(idx.len(), idx.len(), |r, c| cov[(idx[r], idx[c])]);
            let ok = sub.iter().all(|v| v.is_finite());
            match crate::continuous::continuous_report(&m.channel(i), ok.then_some(&sub)) {
                Ok(c) => out.push(Some(c)),
                Err(e) => {
                    self.warnings.push(format!(
                        "input {}: no continuous reading: {e}",
                        self.inputs[i]
                    ));
                    out.push(None);
                }
            }
        }
        self.continuous = Some(out);
        self
    }
}

/// Estimates on the estimation part, validates on the rest, reports.
///
/// `names` are the input names (`u1, u2, ..` when empty). FIT by simulation from rest at
/// the record start, carried on through the validation part; residual tests on the
/// validation part (the estimation part without one) after the start-up transient.
pub fn identify_miso(
    rec: &MisoRecord<'_>,
    structure: Structure,
    orders: &MisoOrders,
    names: &[String],
    max_lag: usize,
    max_iterations: usize,
) -> Result<MisoReport, IdentError> {
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let names: Vec<String> = if names.len() == rec.u.n_inputs() {
        names.to_vec()
    } else {
        (1..=rec.u.n_inputs()).map(|i| format!("u{i}")).collect()
    };
    let est = estimate_miso(
        structure,
        orders,
        rec.sample_time_s,
        &rec.y[..ne],
        &rec.u.slice(0..ne),
        max_iterations,
    )?;
    crate::identify::check_validation_length(
        &crate::identify::Record {
            y: rec.y,
            u: rec.y,
            n_estimation: ne,
            sample_time_s: rec.sample_time_s,
        },
        est.model.orders.n_params(),
    )?;
    Ok(report_miso(rec, est, &names, max_lag))
}

/// The report of an estimate on a record.
pub fn report_miso(
    rec: &MisoRecord<'_>,
    est: MisoEstimate,
    names: &[String],
    max_lag: usize,
) -> MisoReport {
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let m = &est.model;
    let o = &m.orders;
    let sim = m.simulate(rec.u);
    let fit_est = fit_percent(&rec.y[..ne], &sim[..ne]);
    let has_val = ne < n;
    let fit_val = has_val.then(|| fit_percent(&rec.y[ne..], &sim[ne..]));
    let eps = m.residuals(rec.y, rec.u);
    let pred: Vec<f64> = rec.y.iter().zip(&eps).map(|(a, b)| a - b).collect();
    let (range, data) = if has_val {
        (ne..n, "validation")
    } else {
        let skip = o
            .arx_start()
            .max(o.nf.iter().copied().max().unwrap_or(0))
            .min(ne / 4);
        (skip..ne, "estimation")
    };
    let prediction_1_step = fit_percent(&rec.y[range.clone()], &pred[range.clone()]);
    let tests: Vec<_> = (0..rec.u.n_inputs())
        .map(|i| {
            residual_tests(
                &eps[range.clone()],
                &rec.u.column(i)[range.clone()],
                max_lag,
                o.nc + o.nd,
                data,
            )
        })
        .collect();
    let first = tests[0].clone();
    let independence: Vec<CorrelationTest> = tests.iter().map(|t| t.independence.clone()).collect();
    // Each single-input test set passes when its whiteness, Ljung-Box and independence
    // tests do; whiteness is the same in all of them.
    let pass = tests.iter().all(|t| t.pass);
    let residual_tests = MisoResidualTests {
        data: data.into(),
        n: first.n,
        max_lag: first.max_lag,
        confidence: first.confidence,
        whiteness: first.whiteness,
        ljung_box: first.ljung_box,
        independence,
        pass,
    };
    let d = o.n_params();
    let std = est.std();
    let theta = m.theta();
    let parameters = m
        .parameter_names()
        .into_iter()
        .zip(theta.iter().zip(&std))
        .map(|(name, (v, s))| MisoParameter {
            name,
            value: *v,
            std: *s,
        })
        .collect();
    let covariance = (0..d)
        .map(|i| (0..d).map(|j| est.covariance[(i, j)]).collect())
        .collect();
    let static_gain = (0..o.n_inputs())
        .map(|i| m.channel(i).static_gain())
        .collect();
    let stable = (0..o.n_inputs()).all(|i| m.channel(i).is_stable());
    let inadmissible_reason = m.inadmissible_reason(names);
    let mut warnings = Vec::new();
    if !est.convergence.stop_reason.converged() {
        warnings.push(format!(
            "the prediction-error search did not converge ({})",
            est.convergence.stop_reason.describe()
        ));
    }
    if let Some(r) = &inadmissible_reason {
        warnings.push(format!("not admissible: {r}"));
    }
    for (i, t) in residual_tests.independence.iter().enumerate() {
        if !t.pass {
            warnings.push(format!(
                "the residuals are correlated with input {} (lags {:?}): its delay or orders may be wrong",
                names[i], t.lags_outside
            ));
        }
    }
    let ls = est.convergence.stop_reason == StopReason::LeastSquares;
    MisoReport {
        schema_version: crate::identify::SCHEMA_VERSION,
        structure: m.structure,
        sample_time_s: rec.sample_time_s,
        inputs: names.to_vec(),
        orders: MisoOrdersJson {
            na: o.na,
            nb: o.nb.clone(),
            nc: o.nc,
            nd: o.nd,
            nf: o.nf.clone(),
            nk: o.nk.clone(),
        },
        a: m.a.clone(),
        b: m.b.clone(),
        c: m.c.clone(),
        d: m.d.clone(),
        f: m.f.clone(),
        parameters,
        covariance,
        noise_variance: est.noise_variance,
        loss: est.loss,
        static_gain,
        stable,
        admissible: inadmissible_reason.is_none(),
        inadmissible_reason,
        fit_percent: MisoFit {
            estimation: fit_est,
            validation: fit_val,
            horizon: "inf".into(),
            prediction_1_step,
        },
        residual_tests,
        information_criteria: InformationCriteria::new(est.loss, d, est.n_samples),
        estimation: MisoEstimationInfo {
            method: if ls {
                "least squares (QR)".into()
            } else {
                "prediction error (Gauss-Newton / Levenberg-Marquardt)".into()
            },
            n_samples: est.n_samples,
            iterations: est.convergence.iterations,
            stop_reason: est.convergence.stop_reason,
            converged: est.convergence.stop_reason.converged(),
            initial_condition: if ls {
                "rows t >= max(na, nk_i+nb_i-1): no value before the first sample is used".into()
            } else {
                "zero: filters start at rest at the first estimation sample".into()
            },
            covariance: crate::coloured::describe(
                est.covariance_ar_order,
                m.structure == Structure::Oe,
            ),
            covariance_ar_order: est.covariance_ar_order,
        },
        n_estimation: ne,
        n_validation: n - ne,
        warnings,
        continuous: None,
    }
}

/// A grid of MISO candidates: one range per order, per input for `nb`, `nf`, `nk`.
#[derive(Clone, Debug, PartialEq)]
pub struct MisoSearchSpace {
    /// Structures.
    pub structures: Vec<Structure>,
    /// Range of na.
    pub na: std::ops::RangeInclusive<usize>,
    /// Range of nb per input.
    pub nb: Vec<std::ops::RangeInclusive<usize>>,
    /// Range of nc.
    pub nc: std::ops::RangeInclusive<usize>,
    /// Range of nd.
    pub nd: std::ops::RangeInclusive<usize>,
    /// Range of nf per input.
    pub nf: Vec<std::ops::RangeInclusive<usize>>,
    /// Range of nk per input.
    pub nk: Vec<std::ops::RangeInclusive<usize>>,
}

/// Upper bound on the candidates of a MISO search (a typo in a range is caught before
/// hours of work).
pub const MAX_MISO_CANDIDATES: usize = 20_000;

impl MisoSearchSpace {
    /// Every distinct (structure, orders) of the grid (unused orders collapsed to 0).
    pub fn candidates(&self) -> Vec<(Structure, MisoOrders)> {
        let mut out = Vec::new();
        let m = self.nb.len();
        for &s in &self.structures {
            let u = s.uses();
            let r = |on: bool, x: &std::ops::RangeInclusive<usize>| -> Vec<usize> {
                if on {
                    x.clone().collect()
                } else {
                    vec![0]
                }
            };
            // Per-input (nb, nf, nk) tuples, then their cartesian product.
            let mut per_input: Vec<Vec<(usize, usize, usize)>> = Vec::with_capacity(m);
            for i in 0..m {
                let mut v = Vec::new();
                for nb in self.nb[i].clone() {
                    for nf in r(u[4], &self.nf[i]) {
                        for nk in self.nk[i].clone() {
                            v.push((nb, nf, nk));
                        }
                    }
                }
                per_input.push(v);
            }
            let mut combos: Vec<Vec<(usize, usize, usize)>> = vec![Vec::new()];
            for v in &per_input {
                let mut next = Vec::with_capacity(combos.len() * v.len());
                for c in &combos {
                    for x in v {
                        let mut c2 = c.clone();
                        c2.push(*x);
                        next.push(c2);
                    }
                }
                combos = next;
                if combos.len() > MAX_MISO_CANDIDATES {
                    break;
                }
            }
            for na in r(u[0], &self.na) {
                for nc in r(u[2], &self.nc) {
                    for nd in r(u[3], &self.nd) {
                        for c in &combos {
                            let o = MisoOrders {
                                na,
                                nc,
                                nd,
                                nb: c.iter().map(|x| x.0).collect(),
                                nf: c.iter().map(|x| x.1).collect(),
                                nk: c.iter().map(|x| x.2).collect(),
                            };
                            if o.validate(s, m).is_ok() && !out.contains(&(s, o.clone())) {
                                out.push((s, o));
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// One row of a MISO search table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoCandidate {
    /// Rank (1 = best).
    pub rank: usize,
    /// Structure.
    pub structure: Structure,
    /// Orders.
    pub orders: MisoOrdersJson,
    /// Parameters.
    pub n_params: usize,
    /// Validation FIT, %.
    pub fit_validation: Option<f64>,
    /// Estimation FIT, %.
    pub fit_estimation: Option<f64>,
    /// AIC.
    pub aic: Option<f64>,
    /// Admissible.
    pub admissible: bool,
    /// Residual tests pass.
    pub residual_tests_pass: bool,
    /// Error of a candidate that could not be estimated.
    pub error: Option<String>,
}

/// A MISO search: the ranked table and the best model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MisoSearchReport {
    /// 1.
    pub schema_version: u32,
    /// `fit` (validation FIT) or `aic`.
    pub ranked_by: String,
    /// The ranked table.
    pub candidates: Vec<MisoCandidate>,
    /// The best admissible model.
    pub best: MisoReport,
}

/// Estimates every candidate of `space` in parallel and ranks them: by validation FIT
/// (AIC on the estimation part when the record has no validation part); the admissible
/// candidates first. The best is the first admissible one.
///
/// Errors: [`IdentError::InvalidOrders`] for an empty or too large grid,
/// [`IdentError::NoAdmissibleCandidate`] when no candidate is admissible.
pub fn search_miso(
    rec: &MisoRecord<'_>,
    space: &MisoSearchSpace,
    names: &[String],
    max_lag: usize,
    max_iterations: usize,
) -> Result<MisoSearchReport, IdentError> {
    let cands = space.candidates();
    if cands.is_empty() || cands.len() > MAX_MISO_CANDIDATES {
        return Err(IdentError::InvalidOrders {
            structure: "search".into(),
            message: format!(
                "the grid has {} valid candidates; give between 1 and {MAX_MISO_CANDIDATES}",
                cands.len()
            ),
        });
    }
    let by_fit = rec.n_estimation < rec.y.len();
    let results: Vec<(Structure, MisoOrders, Result<MisoReport, IdentError>)> = cands
        .into_par_iter()
        .map(|(s, o)| {
            let r = identify_miso(rec, s, &o, names, max_lag, max_iterations);
            (s, o, r)
        })
        .collect();
    let score = |r: &MisoReport| {
        if by_fit {
            -r.fit_percent.validation.unwrap_or(f64::NEG_INFINITY)
        } else {
            r.information_criteria.aic
        }
    };
    let mut idx: Vec<usize> = (0..results.len()).collect();
    idx.sort_by(|&a, &b| {
        let key = |i: usize| match &results[i].2 {
            Ok(r) => (if r.admissible { 0 } else { 1 }, score(r)),
            Err(_) => (2, f64::INFINITY),
        };
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let mut table = Vec::with_capacity(idx.len());
    for (rank, &i) in idx.iter().enumerate() {
        let (s, o, r) = &results[i];
        let oj = MisoOrdersJson {
            na: o.na,
            nb: o.nb.clone(),
            nc: o.nc,
            nd: o.nd,
            nf: o.nf.clone(),
            nk: o.nk.clone(),
        };
        table.push(match r {
            Ok(r) => MisoCandidate {
                rank: rank + 1,
                structure: *s,
                orders: oj,
                n_params: o.n_params(),
                fit_validation: r.fit_percent.validation,
                fit_estimation: Some(r.fit_percent.estimation),
                aic: Some(r.information_criteria.aic),
                admissible: r.admissible,
                residual_tests_pass: r.residual_tests.pass,
                error: None,
            },
            Err(e) => MisoCandidate {
                rank: rank + 1,
                structure: *s,
                orders: oj,
                n_params: o.n_params(),
                fit_validation: None,
                fit_estimation: None,
                aic: None,
                admissible: false,
                residual_tests_pass: false,
                error: Some(e.to_string()),
            },
        });
    }
    let best = idx
        .iter()
        .find_map(|&i| match &results[i].2 {
            Ok(r) if r.admissible => Some(r.clone()),
            _ => None,
        })
        .ok_or_else(|| {
            let (s, o, r) = &results[idx[0]];
            IdentError::NoAdmissibleCandidate {
                count: results.len(),
                first: format!("{} {}", s.name(), o.label(*s)),
                reason: match r {
                    Ok(r) => r.inadmissible_reason.clone().unwrap_or_default(),
                    Err(e) => e.to_string(),
                },
            }
        })?;
    Ok(MisoSearchReport {
        schema_version: crate::identify::SCHEMA_VERSION,
        ranked_by: if by_fit { "fit".into() } else { "aic".into() },
        candidates: table,
        best,
    })
}
