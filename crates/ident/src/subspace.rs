//! Subspace identification of state-space models (several inputs and outputs): N4SID,
//! PO-MOESP and CVA.
//!
//! The model is the innovation form (Van Overschee & De Moor 1996, eq. 1.1–1.2 with
//! `w = K e`, `v = e`)
//!
//! ```text
//! x(t+1) = A x(t) + B ud(t) + K e(t),     y(t) = C x(t) + D ud(t) + e(t),
//! ud_i(t) = u_i(t - max(nk_i - 1, 0)),
//! ```
//!
//! with Ljung's delay convention: input `i` first moves the output `nk_i` samples later. An
//! input with `nk_i = 0` has a direct term (its column of `D` is estimated); with `nk_i >= 1`
//! its column of `D` is zero and the input is shifted by `nk_i - 1` samples.
//!
//! **Algorithm** (Van Overschee & De Moor 1996, *Subspace Identification for Linear
//! Systems*, Kluwer, sec. 4.3 and Fig. 4.8, "N4SID"; the weighting `W1 = I`, `W2 = I` of
//! their Table 4.1):
//!
//! 1. Each channel is scaled to unit variance on the estimation part (the subspace step is
//!    not scale invariant; the scaling is undone on `C`).
//! 2. Block Hankel matrices with `i` block rows of past inputs and outputs
//!    `W_p = [U_0|i-1; Y_0|i-1]`, future inputs `U_f = U_i|2i-1` and outputs `Y_f`
//!    (eq. 4.24 ff.), `j = N_e - 2i + 1` columns.
//! 3. The oblique projection `O_i = Y_f /_{U_f} W_p` (eq. 4.29, Theorem 12), computed as the
//!    `W_p` part of the least-squares regression of `Y_f` on `[W_p; U_f]` (the triangular
//!    factor of one QR of `[W_p; U_f; Y_f]^T`, a truncated-SVD solve so that the rank-
//!    deficient past of noise-free data is handled).
//! 4. The SVD `O_i = U S V^T` (eq. 4.33); its singular values choose the order `n`;
//!    `Gamma_i = U_1 S_1^(1/2)` (eq. 4.35) and the state sequence
//!    `X_i = Gamma_i^+ O_i` (eq. 4.37, the non-steady Kalman-filter states).
//! 5. `C` is the first block row of `Gamma_i`; `A` by the shift invariance of the extended
//!    observability matrix, `A = underline(Gamma_i)^+ overline(Gamma_i)` (eq. 4.47's
//!    `Gamma_i`-based variant, Verhaegen 1994 eq. 36).
//! 6. `B`, `D` and the initial state `x0` by linear least squares of the simulated output
//!    `y(t) = C A^t x0 + sum_k C A^(t-1-k) B ud(k) + D ud(t)` on the estimation part (as
//!    MATLAB's `n4sid` and Ljung 1999 sec. 10.6 do; consistent for open-loop data whatever
//!    the noise colour).
//! 7. `K` by regression of the state residuals on the output residuals of the state
//!    sequence, `W = X_{k+1} - A X_k - B Ud_k`, `E = Y_k - C X_k - D Ud_k`,
//!    `K = W E^T (E E^T)^-1`, and the innovation covariance `E E^T / (j - 1)`. A `K` whose
//!    predictor `A - K C` is not stable is replaced by 0 and a warning says so.
//!
//! **Weightings** ([`Weighting`], Van Overschee & De Moor 1996, Theorem 13 and Table 4.1):
//! step 4 takes the SVD of `W1 O_i W2` instead, `Gamma_i = W1^-1 U_1 S_1^(1/2)` and
//! `X_i = Gamma_i^+ O_i`: N4SID (`W1 = W2 = I`, above), PO-MOESP (`W2 = Pi_{U_f}^perp`,
//! Verhaegen 1994) and CVA (`W1 = (Y_f Pi_{U_f}^perp Y_f^T / j)^(-1/2)` as well, Larimore
//! 1990). `Pi_{U_f}^perp` is applied to the columns of `O_i^T` as `x - Q Q^T x`, `Q` an
//! orthonormal basis of the future inputs' Hankel columns.
//!
//! **Order choice** over `LO..=HI`: every order is estimated from the same projection and
//! simulated from the record start (its `x0` fitted on the estimation part only) through
//! the validation part; the chosen order is the smallest whose mean validation FIT is within
//! [`ORDER_FIT_TOLERANCE_PERCENT`] points of the best (parsimony: a higher order that buys
//! less is fitting the noise, Ljung 1999 sec. 16.4). Without a validation part the largest
//! gap `log(s_n / s_{n+1})` of the singular values decides. Both readings are reported.
//!
//! Block rows: `i = max(10, 2 HI)` unless given; the regression needs
//! `j >= 2 ((m + l) i + m i)` columns, else the record is too short for the order asked.
//!
//! **PEM refinement** ([`Refinement::Pem`], [`refine_pem`]): the subspace estimate is not
//! the minimiser of any prediction-error criterion, so it is neither efficient nor, for
//! data recorded under feedback (the future inputs correlate with the past innovations),
//! consistent. The refinement takes it as the starting point of the prediction-error method
//! (Ljung 1999, *System Identification*, 2nd ed., sec. 7.3 and 10.2), as MATLAB's `ssest`
//! does after `n4sid`:
//!
//! ```text
//! V(theta) = (1/N) sum_{t<N} e(t)^T W e(t),   e(t) = y(t) - yhat(t | theta),
//! x(t+1) = (A - K C) x(t) + (B - K D) ud(t) + K y(t),   yhat(t) = C x(t) + D ud(t),   x(0) = x0,
//! ```
//!
//! over the `N` estimation samples, `theta` = every entry of `A`, `B`, the free columns of
//! `D`, `C`, `K` and `x0` (the full parametrisation). `W` is the inverse of the subspace
//! estimate's innovation covariance `Sigma`, fixed during the search: it makes the criterion
//! invariant to the units of each output (a level in m and a flow in m^3/s count by their
//! noise, not by their numbers), it is the weight of the Gaussian maximum likelihood at the
//! noise covariance the start estimates (Ljung 1999 sec. 7.3), and fixed it
//! keeps `V` a sum of squares, which Gauss–Newton needs. Then `V = trace(I) = l` at the
//! start. With `Sigma = R R^T`, `V = (1/N) sum |R^-1 e(t)|^2`.
//!
//! *Jacobian.* The residual sensitivities come exactly from the forward sensitivity
//! recursion of the predictor (one pass of `n x p` states along the data): for a parameter
//! `th`, `Psi = dx/dth` follows
//!
//! ```text
//! Psi(t+1) = (A - K C) Psi(t) + dA x + dB ud + dK e - K (dC x + dD ud),   Psi(0) = dx0,
//! d yhat(t) = C Psi(t) + dC x + dD ud,     d e = -d yhat,
//! ```
//!
//! where `dA, ...` are the derivatives of the matrices (one unit entry for each element of
//! `theta`). The rows of `J = d(R^-1 e)/d theta` are folded into `J^T J` and `J^T R^-1 e`
//! block by block, without storing `J` and without allocating in the sample loop.
//!
//! *Local coordinates.* Every similarity `T` (`A -> T A T^-1`, `B -> T B`, `C -> C T^-1`,
//! `K -> T K`, `x0 -> T x0`) gives the same predictor, so `V` is flat along an `n^2`-
//! dimensional manifold through `theta` and `J^T J` is singular. The data-driven local
//! coordinates of McKelvey, Helmersson & Ribarits (2004, *Automatica* 40:1629) remove that
//! redundancy: the tangent of the manifold at the current model is spanned by
//! `dA = Q A - A Q`, `dB = Q B`, `dC = -C Q`, `dK = Q K`, `dx0 = Q x0` (`dD = 0`) for the
//! `n^2` elementary `Q = E_ij`, and each step is taken in an orthonormal basis `P` of its
//! orthogonal complement (the eigenvectors of `T T^T` with negligible eigenvalues),
//! recomputed at every iterate: `theta+ = theta + P delta`.
//!
//! *Levenberg–Marquardt.* `delta = -(P^T J^T J P + lambda diag(P^T J^T J P))^-1 P^T J^T R^-1 e`.
//! A step is accepted only if it lowers `V` and keeps the predictor strictly stable
//! (spectral radius of `A - K C` below 1, so the predictor, its sensitivities and `V` stay
//! defined for any record length); otherwise `lambda` grows tenfold (it shrinks by 0.3 after
//! an accepted step). The search stops on a relative decrease of `V` below 1e-10, a step
//! below 1e-10 of `|theta|`, no acceptable step while the linearised model predicts a
//! relative decrease below 1e-8 (a minimum to round-off), or after 100 iterations (the
//! report says not converged and a warning says so). Since only decreasing steps are
//! accepted, the refined model never has a larger `V` than the subspace one; a start that
//! cannot be refined (a predictor that is not stable, non-finite residuals) is kept, with a
//! warning. With an order range the order is chosen on the subspace estimates as above,
//! and the chosen order alone is refined; every later part of the report (matrices, noise
//! covariance, poles, FITs, frequency response) is then the refined model's.

use crate::error::IdentError;
use crate::lsq::QrLsq;
use crate::validate::fit_percent;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;

mod pem;

/// Points of mean validation FIT by which a lower order may trail the best and still be
/// chosen (see the module docs).
pub const ORDER_FIT_TOLERANCE_PERCENT: f64 = 0.5;

/// Relative singular-value threshold below which a direction of the data is taken as
/// absent (numerical rank): 1e-10 is far above the round-off of a QR of well-scaled data
/// (about 1e-14) and far below any direction that noise or excitation puts in real data.
const RANK_TOL: f64 = 1e-10;

/// A state-space model in innovation form (see the module docs), discrete time.
#[derive(Clone, Debug, PartialEq)]
pub struct SsModel {
    /// State matrix, n x n.
    pub a: DMatrix<f64>,
    /// Input matrix, n x m (acting on the delayed inputs).
    pub b: DMatrix<f64>,
    /// Output matrix, l x n.
    pub c: DMatrix<f64>,
    /// Direct term, l x m (zero columns for inputs with `nk >= 1`).
    pub d: DMatrix<f64>,
    /// Innovation gain, n x l.
    pub k: DMatrix<f64>,
    /// Initial state at the first sample of the record.
    pub x0: DVector<f64>,
    /// Delay of each input, samples (Ljung's convention, see the module docs).
    pub nk: Vec<usize>,
    /// Sample time, s.
    pub sample_time_s: f64,
}

impl SsModel {
    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }

    /// Shift of input `i` before it enters `B` and `D`, samples.
    pub fn shift(&self, i: usize) -> usize {
        self.nk[i].saturating_sub(1)
    }

    /// Simulated outputs (one vector per output) for the inputs `u` (one vector per input),
    /// from `x0`, without noise.
    pub fn simulate(&self, u: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.run(u, None)
    }

    /// One-step-ahead predictions of the outputs `y` with the Kalman predictor
    /// `x(t+1) = A x + B ud + K (y - C x - D ud)`, from `x0`.
    pub fn predict(&self, y: &[Vec<f64>], u: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.run(u, Some(y))
    }

    fn run(&self, u: &[Vec<f64>], y: Option<&[Vec<f64>]>) -> Vec<Vec<f64>> {
        let n_samples = u.first().map_or(0, Vec::len);
        let (n, l) = (self.n_states(), self.n_outputs());
        let ud = delayed(u, &self.nk);
        let mut x = self.x0.clone();
        let mut out = vec![vec![0.0; n_samples]; l];
        // Work vectors reused at every sample (no allocation in the loop).
        let mut uv = DVector::zeros(self.n_inputs());
        let mut yh = DVector::zeros(l);
        let mut e = DVector::zeros(l);
        let mut next = DVector::zeros(n);
        for t in 0..n_samples {
            for (i, c) in ud.iter().enumerate() {
                uv[i] = c[t];
            }
            yh.gemv(1.0, &self.c, &x, 0.0);
            yh.gemv(1.0, &self.d, &uv, 1.0);
            for o in 0..l {
                out[o][t] = yh[o];
            }
            next.gemv(1.0, &self.a, &x, 0.0);
            next.gemv(1.0, &self.b, &uv, 1.0);
            if let Some(y) = y {
                for o in 0..l {
                    e[o] = y[o][t] - yh[o];
                }
                next.gemv(1.0, &self.k, &e, 1.0);
            }
            std::mem::swap(&mut x, &mut next);
        }
        out
    }

    /// Frequency response at `w_rad_s` (rad/s): the l x m matrix
    /// `G(z) = (C (zI - A)^-1 B + D) diag(z^-shift_i)`, `z = exp(j w Ts)`.
    pub fn frequency_response(&self, w_rad_s: f64) -> DMatrix<Complex64> {
        let z = Complex64::from_polar(1.0, w_rad_s * self.sample_time_s);
        let n = self.n_states();
        let a = self.a.map(|v| Complex64::new(v, 0.0));
        let zi_a = DMatrix::from_diagonal_element(n, n, z) - a;
        let b = self.b.map(|v| Complex64::new(v, 0.0));
        let x = zi_a
            .lu()
            .solve(&b)
            .unwrap_or_else(|| DMatrix::from_element(n, b.ncols(), Complex64::new(f64::NAN, 0.0)));
        let mut g =
            self.c.map(|v| Complex64::new(v, 0.0)) * x + self.d.map(|v| Complex64::new(v, 0.0));
        for i in 0..self.n_inputs() {
            let s = z.powi(-(self.shift(i) as i32));
            for o in 0..self.n_outputs() {
                g[(o, i)] *= s;
            }
        }
        g
    }

    /// Markov parameter `h(k)` (l x m): the response at sample `k` to a unit pulse at 0 of
    /// each input, delays included. State-basis free, so two realisations of one transfer
    /// function have the same Markov parameters.
    pub fn markov(&self, k: usize) -> DMatrix<f64> {
        let (l, m) = (self.n_outputs(), self.n_inputs());
        let mut h = DMatrix::zeros(l, m);
        for i in 0..m {
            let s = self.shift(i);
            if k < s {
                continue;
            }
            let kk = k - s;
            let col = if kk == 0 {
                self.d.column(i).into_owned()
            } else {
                let mut v = self.b.column(i).into_owned();
                for _ in 1..kk {
                    v = &self.a * v;
                }
                &self.c * v
            };
            h.set_column(i, &col);
        }
        h
    }

    /// Eigenvalues of `A` as `[re, im]`.
    pub fn poles(&self) -> Vec<[f64; 2]> {
        self.a
            .complex_eigenvalues()
            .iter()
            .map(|z| [z.re, z.im])
            .collect()
    }
}

/// Inputs shifted by `max(nk_i - 1, 0)` samples (zeros before the record).
fn delayed(u: &[Vec<f64>], nk: &[usize]) -> Vec<Vec<f64>> {
    u.iter()
        .zip(nk)
        .map(|(c, &k)| {
            let s = k.saturating_sub(1).min(c.len());
            let mut v = vec![0.0; s];
            v.extend_from_slice(&c[..c.len() - s]);
            v
        })
        .collect()
}

fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// What to estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct SubspaceOptions {
    /// State order, or a range to choose from.
    pub nx: RangeInclusive<usize>,
    /// Delay of each input, samples (one entry per input).
    pub nk: Vec<usize>,
    /// Block rows `i` of the Hankel matrices; `None` for `max(10, 2 HI)`.
    pub block_rows: Option<usize>,
    /// The weighting of the subspace step.
    pub weighting: Weighting,
    /// What follows the subspace estimate: nothing, or the prediction-error refinement
    /// (see the module docs, "PEM refinement").
    pub refine: Refinement,
}

/// The step after the subspace estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refinement {
    /// The subspace estimate is the model.
    #[default]
    None,
    /// The subspace estimate starts a prediction-error minimisation over every matrix of
    /// the innovation form and `x0` (Levenberg–Marquardt in data-driven local coordinates;
    /// see the module docs, "PEM refinement").
    Pem,
}

impl Refinement {
    /// `"none"` or `"pem"`.
    pub fn name(self) -> &'static str {
        match self {
            Refinement::None => "none",
            Refinement::Pem => "pem",
        }
    }
}

impl std::str::FromStr for Refinement {
    type Err = IdentError;
    fn from_str(s: &str) -> Result<Self, IdentError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "none" => Ok(Refinement::None),
            "pem" => Ok(Refinement::Pem),
            _ => Err(IdentError::InvalidOrders {
                structure: "ss".into(),
                message: format!("unknown refinement `{s}`: pem (or none)"),
            }),
        }
    }
}

/// What the prediction-error refinement did (see the module docs, "PEM refinement").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefinementReport {
    /// `"pem"`.
    pub method: String,
    /// The criterion minimised, with its weight.
    pub criterion: String,
    /// Gauss–Newton directions computed (Jacobian evaluations).
    pub iterations: usize,
    /// Whether a stopping rule other than the iteration cap ended the search (a relative
    /// cost change below 1e-10, a step below 1e-10 of the parameters, or a minimum to
    /// round-off).
    pub converged: bool,
    /// `V` of the subspace estimate (`null` when not finite).
    pub cost_initial: Option<f64>,
    /// `V` of the model reported (`<= cost_initial`; `null` when not finite).
    pub cost_final: Option<f64>,
    /// Why the search stopped, or why it did not start.
    pub stop_reason: String,
    /// Parameters of the full parametrisation (`A`, `B`, free columns of `D`, `C`, `K`,
    /// `x0`).
    pub parameters: usize,
    /// Dimension of the local coordinates the steps were taken in (`parameters - nx^2`
    /// for a minimal model).
    pub free_parameters: usize,
}

/// The weighting of the subspace step: the order and the observability matrix come from the
/// SVD `W1 O_i W2 = U S V^T`, `Gamma_i = W1^-1 U_1 S_1^(1/2)` (Van Overschee & De Moor 1996,
/// Theorem 13 and Table 4.1). All three are consistent for open-loop data; they weight the
/// directions of the data differently, which matters for finite records and for the order
/// choice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Weighting {
    /// `W1 = I`, `W2 = I`: N4SID (Van Overschee & De Moor 1994, *Automatica* 30:75).
    #[default]
    N4sid,
    /// `W1 = I`, `W2 = Pi_{U_f}^perp` (the projection on the orthogonal complement of the
    /// future inputs' row space): PO-MOESP (Verhaegen 1994, *Automatica* 30:61).
    Moesp,
    /// `W1 = (Y_f Pi_{U_f}^perp Y_f^T / j)^(-1/2)`, `W2 = Pi_{U_f}^perp`: canonical variate
    /// analysis (Larimore 1990, *Proc. 29th IEEE CDC*, 596); its singular values are the
    /// canonical correlations between the past and the future outputs, corrected for the
    /// future inputs. Needs noise in every output (the weight inverts the covariance of
    /// `Y_f` given `U_f`).
    Cva,
}

impl Weighting {
    /// `"n4sid"`, `"moesp"` or `"cva"`.
    pub fn name(self) -> &'static str {
        match self {
            Weighting::N4sid => "n4sid",
            Weighting::Moesp => "moesp",
            Weighting::Cva => "cva",
        }
    }

    /// The weights and their source, for reports.
    pub fn description(self) -> &'static str {
        match self {
            Weighting::N4sid => "W1 = I, W2 = I (N4SID; Van Overschee & De Moor 1996, Table 4.1)",
            Weighting::Moesp => {
                "W1 = I, W2 = projection on the complement of U_f (PO-MOESP, Verhaegen 1994; Van Overschee & De Moor 1996, Table 4.1)"
            }
            Weighting::Cva => {
                "W1 = (Y_f P Y_f^T / j)^(-1/2), W2 = P, P the projection on the complement of U_f (CVA, Larimore 1990; Van Overschee & De Moor 1996, Table 4.1)"
            }
        }
    }
}

impl std::str::FromStr for Weighting {
    type Err = IdentError;
    fn from_str(s: &str) -> Result<Self, IdentError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "n4sid" => Ok(Weighting::N4sid),
            "moesp" => Ok(Weighting::Moesp),
            "cva" => Ok(Weighting::Cva),
            _ => Err(IdentError::InvalidOrders {
                structure: "ss".into(),
                message: format!("unknown subspace weighting `{s}`: one of n4sid, moesp, cva"),
            }),
        }
    }
}

/// A record for subspace identification: `l` outputs, `m` inputs, all of one length.
#[derive(Clone, Copy, Debug)]
pub struct SsRecord<'a> {
    /// Outputs, one vector each.
    pub y: &'a [Vec<f64>],
    /// Inputs, one vector each.
    pub u: &'a [Vec<f64>],
    /// Samples of the estimation part (the first ones); the rest validates.
    pub n_estimation: usize,
    /// Sample time, s.
    pub sample_time_s: f64,
}

/// The order chosen over a range and what chose it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrderChoice {
    /// Orders tried.
    pub orders: Vec<usize>,
    /// Mean validation FIT % of each order (`null` without validation or when it failed).
    pub fit_validation: Vec<Option<f64>>,
    /// The order with the largest singular-value gap `log(s_n/s_(n+1))` in the range.
    pub gap_order: usize,
    /// The order chosen.
    pub chosen: usize,
    /// The rule that chose it.
    pub rule: String,
}

/// Frequency response of one input–output pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelResponse {
    /// Input name.
    pub input: String,
    /// Output name.
    pub output: String,
    /// |G| at each frequency, output units per input unit.
    pub magnitude: Vec<f64>,
    /// arg G at each frequency, degrees (unwrapped).
    pub phase_deg: Vec<f64>,
}

/// The frequency response on a grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrequencyResponse {
    /// Frequencies, rad/s.
    pub w_rad_s: Vec<f64>,
    /// One entry per (output, input) pair, outputs outer.
    pub channels: Vec<ChannelResponse>,
}

/// The matrices of the model, row-major (`A[r][c]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct SsMatrices {
    /// State matrix.
    pub A: Vec<Vec<f64>>,
    /// Input matrix.
    pub B: Vec<Vec<f64>>,
    /// Output matrix.
    pub C: Vec<Vec<f64>>,
    /// Direct term.
    pub D: Vec<Vec<f64>>,
    /// Innovation gain.
    pub K: Vec<Vec<f64>>,
    /// Initial state.
    pub x0: Vec<f64>,
}

/// FIT % per output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SsFit {
    /// Simulation FIT on the estimation part, per output.
    pub estimation: Vec<f64>,
    /// Simulation FIT on the validation part (carried on from the record start), per output.
    pub validation: Option<Vec<f64>>,
    /// One-step-prediction FIT on the validation part (estimation part without one), per
    /// output.
    pub prediction: Vec<f64>,
    /// `"carry"`: simulated from the record start with `x0` fitted on the estimation part.
    pub initial_condition: String,
}

/// A subspace model with its validation: the object `identify --structure ss --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SsReport {
    /// 1.
    pub schema_version: u32,
    /// `"ss"`.
    pub structure: String,
    /// The weighting's name: `"n4sid"`, `"moesp"` or `"cva"` ([`Weighting::name`]).
    pub method: String,
    /// The weighting used.
    pub weighting: String,
    /// Sample time, s.
    pub sample_time_s: f64,
    /// Input names.
    pub inputs: Vec<String>,
    /// Output names.
    pub outputs: Vec<String>,
    /// State order.
    pub nx: usize,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
    /// Hankel block rows.
    pub block_rows: usize,
    /// The matrices.
    pub ss: SsMatrices,
    /// Innovation covariance, l x l.
    pub noise_covariance: Vec<Vec<f64>>,
    /// Singular values of the (scaled) oblique projection, largest first.
    pub singular_values: Vec<f64>,
    /// Poles (eigenvalues of A), `[re, im]`.
    pub poles: Vec<[f64; 2]>,
    /// Whether every pole is inside the unit circle.
    pub stable: bool,
    /// FIT %.
    pub fit_percent: SsFit,
    /// The order choice, with a range of orders.
    pub order_choice: Option<OrderChoice>,
    /// Frequency response from 2 pi/(N Ts) to pi/Ts.
    pub frequency_response: FrequencyResponse,
    /// The prediction-error refinement, when asked (`null` otherwise). The matrices, the
    /// noise covariance, the poles, the FITs and the frequency response are then those of
    /// the refined model.
    #[serde(default)]
    pub refinement: Option<RefinementReport>,
    /// Estimation samples.
    pub n_estimation: usize,
    /// Validation samples.
    pub n_validation: usize,
    /// Warnings.
    pub warnings: Vec<String>,
}

impl SsReport {
    /// The model back from the report.
    pub fn model(&self) -> SsModel {
        let m = |v: &Vec<Vec<f64>>, r: usize, c: usize| {
            DMatrix::from_fn(r, c, |i, j| {
                v.get(i).and_then(|row| row.get(j)).copied().unwrap_or(0.0)
            })
        };
        let (n, mi, l) = (self.nx, self.inputs.len(), self.outputs.len());
        SsModel {
            a: m(&self.ss.A, n, n),
            b: m(&self.ss.B, n, mi),
            c: m(&self.ss.C, l, n),
            d: m(&self.ss.D, l, mi),
            k: m(&self.ss.K, n, l),
            x0: DVector::from_vec(self.ss.x0.clone()),
            nk: self.nk.clone(),
            sample_time_s: self.sample_time_s,
        }
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// The projection step shared by every order.
struct Projection {
    /// Left singular vectors of the scaled O_i (l i x r).
    u: DMatrix<f64>,
    /// Singular values.
    s: Vec<f64>,
    /// O_i^T (j x l i), scaled.
    oi_t: DMatrix<f64>,
    /// Highest order the data support (numerical rank of O_i, bounded by the rank of the
    /// past).
    max_order: usize,
    i: usize,
    /// `(W1, W1^-1)` of a weighting with `W1 != I` (CVA).
    w1: Option<W1Pair>,
}

/// `(W1, W1^-1)`.
type W1Pair = (DMatrix<f64>, DMatrix<f64>);

fn check(rec: &SsRecord, nk: &[usize]) -> Result<(), IdentError> {
    let n = rec.y.first().map_or(0, Vec::len);
    if rec.y.is_empty() || rec.u.is_empty() {
        return Err(IdentError::InvalidOrders {
            structure: "ss".into(),
            message: "a state-space model needs at least one input and one output".into(),
        });
    }
    if nk.len() != rec.u.len() {
        return Err(IdentError::InvalidOrders {
            structure: "ss".into(),
            message: format!("{} delays for {} inputs", nk.len(), rec.u.len()),
        });
    }
    for c in rec.y.iter().chain(rec.u) {
        if c.len() != n {
            return Err(IdentError::LengthMismatch {
                input: c.len(),
                output: n,
            });
        }
    }
    for (name, set) in [("output", rec.y), ("input", rec.u)] {
        for (k, c) in set.iter().enumerate() {
            if let Some(t) = c.iter().position(|v| !v.is_finite()) {
                return Err(IdentError::NonFiniteData {
                    signal: format!("{name} {}", k + 1),
                    index: t,
                });
            }
        }
    }
    let ne = rec.n_estimation.min(n);
    for (k, c) in rec.u.iter().enumerate() {
        let c = &c[..ne];
        let mean = c.iter().sum::<f64>() / ne.max(1) as f64;
        if c.iter()
            .all(|v| (v - mean).abs() <= 1e-12 * mean.abs().max(1e-300))
        {
            return Err(IdentError::NoExcitation { input: k + 1 });
        }
    }
    Ok(())
}

fn std_dev(c: &[f64]) -> f64 {
    let n = c.len().max(1) as f64;
    let mean = c.iter().sum::<f64>() / n;
    (c.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

fn project(
    y: &[Vec<f64>],
    ud: &[Vec<f64>],
    ne: usize,
    i: usize,
    nx_hi: usize,
    weighting: Weighting,
) -> Result<Projection, IdentError> {
    let (l, m) = (y.len(), ud.len());
    let p = 2 * m * i + l * i;
    let needed_cols = 2 * (p + l * i);
    let j = (ne + 1).saturating_sub(2 * i);
    if j < needed_cols || l * (i - 1) < nx_hi {
        let needed = needed_cols + 2 * i - 1;
        return Err(IdentError::TooFewSamples {
            structure: "ss".into(),
            orders: format!("nx={nx_hi}, {i} block rows"),
            parameters: p + l * i,
            needed,
            available: ne,
        });
    }
    let sy: Vec<f64> = y.iter().map(|c| std_dev(&c[..ne]).max(1e-300)).collect();
    let su: Vec<f64> = ud.iter().map(|c| std_dev(&c[..ne]).max(1e-300)).collect();
    // [U_p; Y_p; U_f | Y_f]^T, one row per Hankel column.
    let mut h = DMatrix::<f64>::zeros(j, p + l * i);
    for c in 0..j {
        let mut col = 0;
        for r in 0..i {
            for (k, u) in ud.iter().enumerate() {
                h[(c, col)] = u[c + r] / su[k];
                col += 1;
            }
        }
        for r in 0..i {
            for (o, yo) in y.iter().enumerate() {
                h[(c, col)] = yo[c + r] / sy[o];
                col += 1;
            }
        }
        for r in i..2 * i {
            for (k, u) in ud.iter().enumerate() {
                h[(c, col)] = u[c + r] / su[k];
                col += 1;
            }
        }
        for r in i..2 * i {
            for (o, yo) in y.iter().enumerate() {
                h[(c, col)] = yo[c + r] / sy[o];
                col += 1;
            }
        }
    }
    let pw = (m + l) * i;
    let r = tall_r(&h);
    let r11 = r.view((0, 0), (p, p)).into_owned();
    let r12 = r.view((0, p), (p, l * i)).into_owned();
    let svd = r11.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let rank = svd
        .singular_values
        .iter()
        .filter(|&&s| s > RANK_TOL * smax)
        .count();
    // The inputs must excite all 2 m i directions of [U_p; U_f]: check the input columns.
    // With h = Q R (Q orthonormal columns), any set of h's columns has the singular values
    // of the same columns of R: the j-row matrices need no second factorisation.
    let uidx: Vec<usize> = (0..m * i).chain(pw..p).collect();
    let ru = DMatrix::from_fn(r.nrows(), uidx.len(), |a, b| r[(a, uidx[b])]);
    let su_svd = ru.svd(false, false).singular_values;
    let urank = su_svd
        .iter()
        .filter(|&&s| s > RANK_TOL * su_svd.max())
        .count();
    if urank < 2 * m * i {
        return Err(IdentError::DegenerateHankel {
            rank: urank,
            needed: 2 * m * i,
            block_rows: i,
        });
    }
    let theta = svd
        .solve(&r12, RANK_TOL * smax)
        .map_err(|_| IdentError::DegenerateHankel {
            rank,
            needed: p,
            block_rows: i,
        })?;
    let theta_w = theta.rows(0, pw).into_owned();
    let phi_w = h.columns(0, pw).into_owned();
    let oi_t = &phi_w * &theta_w; // j x l i
                                  // O_i^T = Q M with M = R[:, W_p] theta_w: (W1 O_i W2)^T = Q M_w, whose transpose has the
                                  // left singular vectors and singular values of M_w^T.
    let mo = r.columns(0, pw) * &theta_w;
    let (mw, w1) = weigh(&r, &mo, pw, m * i, p, l * i, j, weighting)?;
    let so = mw.transpose().svd(true, false);
    let s: Vec<f64> = so.singular_values.iter().copied().collect();
    let s0 = s.first().copied().unwrap_or(0.0);
    let orank = s.iter().filter(|&&v| v > RANK_TOL * s0 * 1e2).count();
    // The past carries at most rank - 2 m i state directions (noise-free data).
    let max_order = orank.min(rank.saturating_sub(2 * m * i)).min(l * (i - 1));
    Ok(Projection {
        u: so.u.expect("computed"),
        s,
        oi_t,
        max_order,
        i,
        w1,
    })
}

/// The triangular factor `R` of a tall `a = Q R` (rows of `R` up to their signs), as a
/// tall-skinny QR (Demmel, Grigori, Hoemmen & Langou 2012, *SIAM J. Sci. Comput.* 34:A206):
/// Householder QR of blocks of rows that fit in the cache, then of their stacked factors.
/// The same factor as one QR of the whole matrix in exact arithmetic (`A^T A = R^T R` is
/// kept at every stage), at a fraction of the memory traffic: one QR of a 7000 x 80 Hankel
/// matrix streams all of it once per column.
fn tall_r(a: &DMatrix<f64>) -> DMatrix<f64> {
    const BLOCK: usize = 1536;
    let (rows, cols) = a.shape();
    if rows <= 2 * BLOCK.max(cols) {
        return a.clone().qr().r();
    }
    let block = BLOCK.max(2 * cols);
    let mut stacked = DMatrix::<f64>::zeros(0, cols);
    let mut start = 0;
    while start < rows {
        let len = block.min(rows - start);
        let r = a.rows(start, len).into_owned().qr().r();
        let k = stacked.nrows();
        stacked = stacked.insert_rows(k, r.nrows(), 0.0);
        stacked.rows_mut(k, r.nrows()).copy_from(&r);
        start += len;
    }
    tall_r(&stacked)
}

/// `M_w` with `(W1 O_i W2)^T = Q M_w`, from `O_i^T = Q M` and the triangular factor
/// `h = Q R` of the scaled Hankel columns (future inputs in columns `uf0..uf0 + nuf`, future
/// outputs in `yf0..yf0 + nyf`, `j` rows), and `(W1, W1^-1)` when `W1 != I`. Every matrix
/// here lives in the column space of `Q`, so `W2 = Pi^perp` is `x - Q_u (Q_u^T x)` with
/// `Q_u` an orthonormal basis of `R`'s future-input columns, and the covariance of CVA is
/// `R_yf^T Pi^perp R_yf / j`.
#[allow(clippy::too_many_arguments)]
fn weigh(
    r: &DMatrix<f64>,
    mo: &DMatrix<f64>,
    uf0: usize,
    nuf: usize,
    yf0: usize,
    nyf: usize,
    j: usize,
    weighting: Weighting,
) -> Result<(DMatrix<f64>, Option<W1Pair>), IdentError> {
    if weighting == Weighting::N4sid {
        return Ok((mo.clone(), None));
    }
    let q = r.columns(uf0, nuf).into_owned().qr().q();
    let perp = |x: &DMatrix<f64>| x - &q * (q.transpose() * x);
    let ow = perp(mo);
    if weighting == Weighting::Moesp {
        return Ok((ow, None));
    }
    let yfp = perp(&r.columns(yf0, nyf).into_owned());
    let cov = (yfp.transpose() * &yfp) / j as f64;
    let eig = cov.symmetric_eigen();
    let big = eig.eigenvalues.max();
    let rank = eig.eigenvalues.iter().filter(|&&v| v > 1e-12 * big).count();
    if rank < nyf {
        return Err(IdentError::SingularWeighting { rank, needed: nyf });
    }
    let v = &eig.eigenvectors;
    let scale = |f: fn(f64) -> f64| {
        let d = DMatrix::from_diagonal(&eig.eigenvalues.map(f));
        v * d * v.transpose()
    };
    let w1 = scale(|x| 1.0 / x.sqrt());
    let w1_inv = scale(f64::sqrt);
    Ok((ow * w1.transpose(), Some((w1, w1_inv))))
}

/// Estimates the model of order `n` from a projection.
fn realise(
    pr: &Projection,
    rec: &SsRecord,
    ud: &[Vec<f64>],
    nk: &[usize],
    n: usize,
    warnings: &mut Vec<String>,
) -> Result<SsModel, IdentError> {
    let (l, m) = (rec.y.len(), rec.u.len());
    let ne = rec.n_estimation;
    let i = pr.i;
    if n == 0 || n > pr.max_order {
        return Err(IdentError::OrderNotSupported {
            order: n,
            max_order: pr.max_order,
            block_rows: i,
        });
    }
    let sy: Vec<f64> = rec
        .y
        .iter()
        .map(|c| std_dev(&c[..ne]).max(1e-300))
        .collect();
    let u1 = pr.u.columns(0, n).into_owned();
    let sqrt_s = DVector::from_fn(n, |k, _| pr.s[k].sqrt());
    let mut gamma = DMatrix::from_fn(l * i, n, |r, c| u1[(r, c)] * sqrt_s[c]);
    if let Some((_, w1_inv)) = &pr.w1 {
        gamma = w1_inv * gamma;
    }
    let up = gamma.rows(0, l * (i - 1)).into_owned();
    let down = gamma.rows(l, l * (i - 1)).into_owned();
    let a = up
        .svd(true, true)
        .solve(&down, 0.0)
        .map_err(|_| IdentError::OrderNotSupported {
            order: n,
            max_order: pr.max_order,
            block_rows: i,
        })?;
    let c = DMatrix::from_fn(l, n, |o, k| gamma[(o, k)] * sy[o]);
    // B, D, x0 by least squares of the simulated output on the estimation part.
    let d_inputs: Vec<usize> = (0..m).filter(|&k| nk[k] == 0).collect();
    let (bm, dm, x0) = bdx(&a, &c, None, rec.y, ud, ne, &d_inputs)?;
    // K from the state sequence X_i = Gamma^+ O_i (scaled basis = this basis).
    let inv_sqrt = DVector::from_fn(n, |k, _| 1.0 / sqrt_s[k]);
    // X_i = Gamma^+ O_i = S^(-1/2) U_1^T W1 O_i (W1 = I but for CVA).
    let w1_u1 = match &pr.w1 {
        Some((w1, _)) => w1.transpose() * &u1,
        None => u1.clone(),
    };
    let xs_t = (&pr.oi_t * &w1_u1) * DMatrix::from_diagonal(&inv_sqrt); // j x n
    let j = xs_t.nrows();
    let mut we = DMatrix::<f64>::zeros(n, l);
    let mut ee = DMatrix::<f64>::zeros(l, l);
    // Work vectors reused at every column (no allocation in the loop).
    let (mut x, mut uv) = (DVector::zeros(n), DVector::zeros(m));
    let (mut e, mut w) = (DVector::zeros(l), DVector::zeros(n));
    for col in 0..j - 1 {
        let t = col + i;
        for k in 0..n {
            x[k] = xs_t[(col, k)];
            w[k] = xs_t[(col + 1, k)];
        }
        for (k, u) in ud.iter().enumerate() {
            uv[k] = u[t];
        }
        for o in 0..l {
            e[o] = rec.y[o][t];
        }
        // e = y - C x - D u, w = x1 - A x - B u.
        e.gemv(-1.0, &c, &x, 1.0);
        e.gemv(-1.0, &dm, &uv, 1.0);
        w.gemv(-1.0, &a, &x, 1.0);
        w.gemv(-1.0, &bm, &uv, 1.0);
        we.ger(1.0, &w, &e, 1.0);
        ee.ger(1.0, &e, &e, 1.0);
    }
    let cov = &ee / (j - 1) as f64;
    let yvar: f64 = sy.iter().map(|s| s * s).sum::<f64>() / l as f64;
    let mut k = DMatrix::zeros(n, l);
    if cov.trace() > 1e-10 * yvar {
        if let Some(inv) = ee.clone().try_inverse() {
            let cand = &we * inv;
            if spectral_radius(&(&a - &cand * &c)) < 1.0 {
                k = cand;
            } else {
                warnings.push(format!(
                    "nx={n}: the innovation gain from the state sequence gives an unstable \
                     predictor A - K C; K is set to 0 (the one-step prediction is the simulation)"
                ));
            }
        }
    }
    // With a noise model, B, D and x0 again by least squares of the one-step predictor
    // (linear in them for fixed A, C, K): the prediction-error estimate, efficient under
    // coloured noise where the simulation fit is not (as ARMAX against OE).
    let (bm, dm, x0) = if k.iter().any(|v| *v != 0.0) {
        bdx(&a, &c, Some(&k), rec.y, ud, ne, &d_inputs)?
    } else {
        (bm, dm, x0)
    };
    Ok(SsModel {
        a,
        b: bm,
        c,
        d: dm,
        k,
        x0,
        nk: nk.to_vec(),
        sample_time_s: rec.sample_time_s,
    })
}

/// `B`, `D` (columns `d_inputs`) and `x0` by linear least squares on samples `[0, ne)`:
/// without `k` of the simulated output `y = C A^t x0 + sum C A^(t-1-s) B ud(s) + D ud(t)`;
/// with `k` of the one-step predictor, `Ab = A - K C`,
/// `yhat = C Ab^t x0 + sum C Ab^(t-1-s) ((B - K D) ud(s) + K y(s)) + D ud(t)`.
#[allow(clippy::type_complexity)]
fn bdx(
    a: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k: Option<&DMatrix<f64>>,
    y: &[Vec<f64>],
    ud: &[Vec<f64>],
    ne: usize,
    d_inputs: &[usize],
) -> Result<(DMatrix<f64>, DMatrix<f64>, DVector<f64>), IdentError> {
    let (n, l, m) = (a.nrows(), c.nrows(), ud.len());
    let ab = match k {
        Some(k) => a - k * c,
        None => a.clone(),
    };
    let nd = d_inputs.len();
    let np = n * m + l * nd + n;
    let mut lsq = QrLsq::new(np);
    let mut z: Vec<DMatrix<f64>> = vec![DMatrix::zeros(n, n); m];
    let mut xi = DVector::<f64>::zeros(n); // the predictor's response to y
    let mut cap = c.clone(); // C Ab^t
    let mut phi = vec![0.0; np];
    let mut cz: Vec<DMatrix<f64>> = vec![DMatrix::zeros(l, n); m];
    let czk: Option<Vec<DMatrix<f64>>> = k.map(|_| vec![DMatrix::zeros(l, l); m]);
    let mut czk = czk;
    // Work matrices reused at every sample (no allocation in the loop).
    let mut cxi = DVector::<f64>::zeros(l);
    let mut nz = DMatrix::<f64>::zeros(n, n);
    let mut ncap = DMatrix::<f64>::zeros(l, n);
    let mut nxi = DVector::<f64>::zeros(n);
    let mut yv = DVector::<f64>::zeros(l);
    for t in 0..ne {
        for b in 0..m {
            cz[b].gemm(1.0, c, &z[b], 0.0);
        }
        if let (Some(kk), Some(czk)) = (k, czk.as_mut()) {
            for b in 0..m {
                czk[b].gemm(1.0, &cz[b], kk, 0.0);
            }
        }
        cxi.gemv(1.0, c, &xi, 0.0);
        for o in 0..l {
            phi.iter_mut().for_each(|v| *v = 0.0);
            for b in 0..m {
                for a_ in 0..n {
                    phi[b * n + a_] = cz[b][(o, a_)];
                }
            }
            for (q, &b) in d_inputs.iter().enumerate() {
                // D[o', b] enters output o directly (o' = o) and through -C Z_b K[:, o'].
                for o2 in 0..l {
                    let mut v = if o2 == o { ud[b][t] } else { 0.0 };
                    if let Some(czk) = &czk {
                        v -= czk[b][(o, o2)];
                    }
                    phi[n * m + q * l + o2] = v;
                }
            }
            for kx in 0..n {
                phi[n * m + l * nd + kx] = cap[(o, kx)];
            }
            lsq.push(&phi, y[o][t] - cxi[o]);
        }
        for b in 0..m {
            nz.gemm(1.0, &ab, &z[b], 0.0);
            for kx in 0..n {
                nz[(kx, kx)] += ud[b][t];
            }
            std::mem::swap(&mut z[b], &mut nz);
        }
        if let Some(kk) = k {
            for o in 0..l {
                yv[o] = y[o][t];
            }
            nxi.gemv(1.0, &ab, &xi, 0.0);
            nxi.gemv(1.0, kk, &yv, 1.0);
            std::mem::swap(&mut xi, &mut nxi);
        }
        ncap.gemm(1.0, &cap, &ab, 0.0);
        std::mem::swap(&mut cap, &mut ncap);
        if !cap.iter().all(|v| v.is_finite()) || !xi.iter().all(|v| v.is_finite()) {
            return Err(IdentError::Diverged {
                structure: "ss".into(),
                orders: format!("nx={n}"),
            });
        }
    }
    let sol = lsq.solve().map_err(|cond| IdentError::RankDeficient {
        structure: "ss".into(),
        orders: format!("nx={n}"),
        condition: cond,
    })?;
    let th = &sol.theta;
    let bm = DMatrix::from_fn(n, m, |a_, b| th[b * n + a_]);
    let mut dm = DMatrix::zeros(l, m);
    for (q, &b) in d_inputs.iter().enumerate() {
        for o in 0..l {
            dm[(o, b)] = th[n * m + q * l + o];
        }
    }
    let x0 = DVector::from_fn(n, |kx, _| th[n * m + l * nd + kx]);
    Ok((bm, dm, x0))
}

/// The (validation, estimation) mean FIT of a model and the per-output FITs.
fn fits(model: &SsModel, rec: &SsRecord) -> (Vec<f64>, Option<Vec<f64>>, Vec<f64>) {
    let ne = rec.n_estimation;
    let n = rec.y[0].len();
    let sim = model.simulate(rec.u);
    let pred = model.predict(rec.y, rec.u);
    let est: Vec<f64> = (0..rec.y.len())
        .map(|o| fit_percent(&rec.y[o][..ne], &sim[o][..ne]))
        .collect();
    let val = (ne < n).then(|| {
        (0..rec.y.len())
            .map(|o| fit_percent(&rec.y[o][ne..], &sim[o][ne..]))
            .collect()
    });
    let range = if ne < n { ne..n } else { 0..ne };
    let p = (0..rec.y.len())
        .map(|o| fit_percent(&rec.y[o][range.clone()], &pred[o][range.clone()]))
        .collect();
    (est, val, p)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Estimates a state-space model by subspace identification (the weighting of
/// `opts.weighting`), choosing the order over `opts.nx`, refines the chosen model by the
/// prediction-error method when `opts.refine` asks (see the module docs), and validates it.
/// `input_names` and `output_names` label the report.
///
/// Errors: [`IdentError::NoExcitation`] for a constant input,
/// [`IdentError::TooFewSamples`] when the record is too short for the block rows the
/// highest order needs, [`IdentError::DegenerateHankel`] when the inputs do not excite the
/// Hankel matrix, [`IdentError::OrderNotSupported`] when the data carry fewer state
/// directions than the order asked.
pub fn identify_ss(
    rec: &SsRecord,
    opts: &SubspaceOptions,
    input_names: &[String],
    output_names: &[String],
) -> Result<SsReport, IdentError> {
    check(rec, &opts.nk)?;
    let (lo, hi) = (*opts.nx.start(), *opts.nx.end());
    if lo == 0 || lo > hi {
        return Err(IdentError::InvalidOrders {
            structure: "ss".into(),
            message: format!(
                "the state order range {lo}..{hi} must be non-empty and start at 1 or more"
            ),
        });
    }
    let (l, m) = (rec.y.len(), rec.u.len());
    let n = rec.y[0].len();
    let ne = rec.n_estimation.min(n);
    let rec = SsRecord {
        n_estimation: ne,
        ..*rec
    };
    let i = opts.block_rows.unwrap_or((2 * hi).max(10)).max(2);
    let ud = delayed(rec.u, &opts.nk);
    let pr = project(rec.y, &ud, ne, i, hi, opts.weighting)?;
    let mut warnings = Vec::new();
    let orders: Vec<usize> = (lo..=hi).collect();
    let gap_order = orders
        .iter()
        .copied()
        .filter(|&k| k < pr.s.len())
        .max_by(|&a, &b| {
            let g = |k: usize| (pr.s[k - 1] / pr.s[k].max(1e-300)).ln();
            g(a).total_cmp(&g(b))
        })
        .unwrap_or(lo);
    let (model, choice) = if lo == hi {
        (realise(&pr, &rec, &ud, &opts.nk, lo, &mut warnings)?, None)
    } else {
        let mut models = Vec::new();
        let mut fitv = Vec::new();
        for &k in &orders {
            let mut w = Vec::new();
            match realise(&pr, &rec, &ud, &opts.nk, k, &mut w) {
                Ok(mdl) => {
                    let (_, v, _) = fits(&mdl, &rec);
                    fitv.push(v.map(|v| mean(&v)).filter(|f| f.is_finite()));
                    models.push(Some((mdl, w)));
                }
                Err(_) => {
                    fitv.push(None);
                    models.push(None);
                }
            }
        }
        let best = fitv
            .iter()
            .flatten()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let (chosen, rule) = if best.is_finite() {
            let idx = fitv
                .iter()
                .position(|f| f.is_some_and(|f| f >= best - ORDER_FIT_TOLERANCE_PERCENT))
                .expect("the best is in the list");
            (
                orders[idx],
                format!(
                    "smallest order whose mean validation FIT is within {ORDER_FIT_TOLERANCE_PERCENT} points of the best ({best:.2} %)"
                ),
            )
        } else {
            let k = gap_order.min(pr.max_order).max(lo);
            (
                k,
                "largest singular-value gap log(s_n/s_(n+1)) (no validation part)".to_string(),
            )
        };
        let idx = chosen - lo;
        let (mdl, mut w) = match models[idx].take() {
            Some(x) => x,
            None => {
                let mut w = Vec::new();
                (realise(&pr, &rec, &ud, &opts.nk, chosen, &mut w)?, w)
            }
        };
        warnings.append(&mut w);
        if orders.iter().any(|&k| k > pr.max_order) {
            warnings.push(format!(
                "the data support at most {} states with {} block rows; higher orders of the range were not estimated",
                pr.max_order, pr.i
            ));
        }
        (
            mdl,
            Some(OrderChoice {
                orders: orders.clone(),
                fit_validation: fitv,
                gap_order,
                chosen,
                rule,
            }),
        )
    };
    let (model, refinement) = match opts.refine {
        Refinement::None => (model, None),
        Refinement::Pem => {
            let (mdl, rep) = refine_from(model, &rec, &ud, &mut warnings);
            (mdl, Some(rep))
        }
    };
    let (est, val, pred) = fits(&model, &rec);
    let poles = model.poles();
    let stable = poles.iter().all(|p| p[0].hypot(p[1]) < 1.0);
    if !stable {
        warnings.push("the estimated A has a pole on or outside the unit circle".into());
    }
    let ts = rec.sample_time_s;
    let w_lo = 2.0 * std::f64::consts::PI / (n as f64 * ts);
    let w_hi = std::f64::consts::PI / ts;
    let npts = 64;
    let w: Vec<f64> = (0..npts)
        .map(|k| w_lo * (w_hi / w_lo).powf(k as f64 / (npts - 1) as f64))
        .collect();
    let g: Vec<DMatrix<Complex64>> = w.iter().map(|&wk| model.frequency_response(wk)).collect();
    let mut channels = Vec::new();
    for o in 0..l {
        for k in 0..m {
            let mut phase = Vec::with_capacity(npts);
            let mut prev: Option<f64> = None;
            for gk in &g {
                let mut ph = gk[(o, k)].arg().to_degrees();
                if let Some(p) = prev {
                    ph -= 360.0 * ((ph - p) / 360.0).round();
                }
                prev = Some(ph);
                phase.push(ph);
            }
            channels.push(ChannelResponse {
                input: input_names
                    .get(k)
                    .cloned()
                    .unwrap_or_else(|| format!("u{}", k + 1)),
                output: output_names
                    .get(o)
                    .cloned()
                    .unwrap_or_else(|| format!("y{}", o + 1)),
                magnitude: g.iter().map(|gk| gk[(o, k)].norm()).collect(),
                phase_deg: phase,
            });
        }
    }
    let cov = innovation_covariance(&model, &rec);
    Ok(SsReport {
        schema_version: 1,
        structure: "ss".into(),
        method: opts.weighting.name().into(),
        weighting: opts.weighting.description().into(),
        sample_time_s: ts,
        inputs: (0..m)
            .map(|k| {
                input_names
                    .get(k)
                    .cloned()
                    .unwrap_or_else(|| format!("u{}", k + 1))
            })
            .collect(),
        outputs: (0..l)
            .map(|o| {
                output_names
                    .get(o)
                    .cloned()
                    .unwrap_or_else(|| format!("y{}", o + 1))
            })
            .collect(),
        nx: model.n_states(),
        nk: opts.nk.clone(),
        block_rows: pr.i,
        ss: SsMatrices {
            A: rows(&model.a),
            B: rows(&model.b),
            C: rows(&model.c),
            D: rows(&model.d),
            K: rows(&model.k),
            x0: model.x0.iter().copied().collect(),
        },
        noise_covariance: rows(&cov),
        singular_values: pr.s.clone(),
        poles,
        stable,
        fit_percent: SsFit {
            estimation: est,
            validation: val,
            prediction: pred,
            initial_condition: "carry".into(),
        },
        order_choice: choice,
        frequency_response: FrequencyResponse {
            w_rad_s: w,
            channels,
        },
        refinement,
        n_estimation: ne,
        n_validation: n - ne,
        warnings,
    })
}

/// The covariance of the one-step prediction errors on the estimation part (`1/N_e`).
fn innovation_covariance(model: &SsModel, rec: &SsRecord) -> DMatrix<f64> {
    let ne = rec.n_estimation;
    let l = rec.y.len();
    let pe = model.predict(rec.y, rec.u);
    DMatrix::from_fn(l, l, |a, b| {
        (0..ne)
            .map(|t| (rec.y[a][t] - pe[a][t]) * (rec.y[b][t] - pe[b][t]))
            .sum::<f64>()
            / ne as f64
    })
}

/// The prediction-error refinement (see the module docs, "PEM refinement") of any model of
/// the innovation form on the estimation part of `rec`, with the weight `W` the inverse of
/// `model`'s own innovation covariance there: the refined model, the report and the
/// warnings. `model` itself comes back, with a warning, when the refinement cannot start
/// (a predictor `A - K C` that is not stable, non-finite residuals). [`identify_ss`] with
/// [`Refinement::Pem`] calls this on its subspace estimate.
///
/// Errors: [`IdentError::InvalidOrders`] when the record's channels do not match the
/// model's inputs and outputs, and the data errors of [`identify_ss`] (lengths, non-finite
/// values, constant inputs).
pub fn refine_pem(
    model: &SsModel,
    rec: &SsRecord,
) -> Result<(SsModel, RefinementReport, Vec<String>), IdentError> {
    check(rec, &model.nk)?;
    if rec.y.len() != model.n_outputs() || model.a.ncols() != model.n_states() {
        return Err(IdentError::InvalidOrders {
            structure: "ss".into(),
            message: format!(
                "a model of {} outputs and {} states for a record of {} outputs",
                model.n_outputs(),
                model.n_states(),
                rec.y.len()
            ),
        });
    }
    let n = rec.y[0].len();
    let rec = SsRecord {
        n_estimation: rec.n_estimation.min(n),
        ..*rec
    };
    let ud = delayed(rec.u, &model.nk);
    let mut warnings = Vec::new();
    let (m, r) = refine_from(model.clone(), &rec, &ud, &mut warnings);
    Ok((m, r, warnings))
}

/// [`refine_pem`] on checked data, `ud` the delayed inputs.
fn refine_from(
    model: SsModel,
    rec: &SsRecord,
    ud: &[Vec<f64>],
    warnings: &mut Vec<String>,
) -> (SsModel, RefinementReport) {
    let ne = rec.n_estimation;
    let l = model.n_outputs();
    let criterion = format!(
        "V = (1/N) sum_t e(t)^T W e(t) over the N = {ne} estimation samples, e = y - yhat of \
         the Kalman predictor from x0; W = the inverse of the subspace estimate's innovation \
         covariance (fixed)"
    );
    let lay_p = pem::Layout::new(&model).p;
    let report =
        |iterations, converged, c0: f64, c1: f64, stop_reason: String, free| RefinementReport {
            method: "pem".into(),
            criterion: criterion.clone(),
            iterations,
            converged,
            cost_initial: c0.is_finite().then_some(c0),
            cost_final: c1.is_finite().then_some(c1),
            stop_reason,
            parameters: lay_p,
            free_parameters: free,
        };
    let sigma = innovation_covariance(&model, rec);
    let scale = sigma.trace() / l as f64;
    // A tiny ridge keeps the weight defined for (nearly) noise-free data, where the
    // innovation covariance is round-off.
    let rinv = scale
        .is_finite()
        .then(|| &sigma + DMatrix::identity(l, l) * (1e-12 * scale + f64::MIN_POSITIVE))
        .and_then(|s| s.cholesky())
        .and_then(|ch| ch.l().try_inverse())
        .filter(|r| r.iter().all(|v| v.is_finite()));
    let Some(rinv) = rinv else {
        let why = "the innovation covariance of the subspace estimate is not finite".to_string();
        warnings.push(format!(
            "PEM refinement not done: {why}; the model is the subspace estimate"
        ));
        return (model, report(0, false, f64::NAN, f64::NAN, why, lay_p));
    };
    let data = pem::Data {
        y: rec.y,
        ud,
        ne,
        rinv: &rinv,
    };
    let rho = pem::radius(&(&model.a - &model.k * &model.c));
    let v0 = pem::cost(&model, &data);
    let stable_predictor = rho < 1.0; // false for NaN too
    if !stable_predictor || !v0.is_finite() {
        let why = if !stable_predictor {
            format!("the subspace predictor A - K C is not stable (spectral radius {rho:.4})")
        } else {
            "the subspace predictor's cost is not finite".to_string()
        };
        warnings.push(format!(
            "PEM refinement not done: {why}; the model is the subspace estimate"
        ));
        return (model, report(0, false, v0, v0, why, lay_p));
    }
    let out = pem::refine(&model, &data, pem::MAX_ITERATIONS);
    if !out.converged {
        warnings.push(format!(
            "PEM refinement not converged after {} iterations ({}); the model is the best \
             found (cost {:.6e}, subspace {:.6e})",
            out.iterations, out.stop_reason, out.cost_final, out.cost_initial
        ));
    }
    let rep = report(
        out.iterations,
        out.converged,
        out.cost_initial,
        out.cost_final,
        out.stop_reason,
        out.free_parameters,
    );
    (out.model, rep)
}
