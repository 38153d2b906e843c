//! The prediction-error refinement of a subspace model: Levenberg–Marquardt over the fully
//! parametrised innovation form in data-driven local coordinates (the math and the sources
//! are in the docs of [`crate::subspace`], "PEM refinement").

use super::SsModel;
use nalgebra::{DMatrix, DVector};

/// Spectral radius of `a` by a Schur decomposition with a bounded number of sweeps:
/// infinite when `a` is not finite or the iteration does not converge (a candidate that is
/// then rejected, never a hang on extreme entries).
pub(crate) fn radius(a: &DMatrix<f64>) -> f64 {
    if !a.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    match nalgebra::linalg::Schur::try_new(a.clone(), f64::EPSILON, 10_000) {
        Some(s) => {
            let r = s
                .complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            if r.is_finite() {
                r
            } else {
                f64::INFINITY
            }
        }
        None => f64::INFINITY,
    }
}

/// Iteration cap (Gauss–Newton directions).
pub(crate) const MAX_ITERATIONS: usize = 100;
/// Stop when an accepted step lowers `V` by less than this fraction.
const REL_COST_TOL: f64 = 1e-10;
/// Stop when an accepted step is shorter than this fraction of the parameter vector.
const REL_STEP_TOL: f64 = 1e-10;
/// Damping beyond which no step is tried any more.
const MAX_DAMPING: f64 = 1e12;
/// Samples per block of Jacobian rows folded into `J^T J` at once (one matrix product per
/// block instead of a rank-`l` update per sample).
const BLOCK: usize = 256;

/// Where each matrix of the model sits in the parameter vector `theta`: `vec(A)`, `vec(B)`,
/// the free columns of `D`, `vec(C)`, `vec(K)`, `x0` (column-major vectorisations).
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub n: usize,
    pub m: usize,
    pub l: usize,
    /// Inputs with a direct term (`nk = 0`).
    pub d_inputs: Vec<usize>,
    pub a: usize,
    pub b: usize,
    pub d: usize,
    pub c: usize,
    pub k: usize,
    pub x0: usize,
    /// Number of parameters.
    pub p: usize,
}

impl Layout {
    pub fn new(model: &SsModel) -> Self {
        let (n, m, l) = (model.n_states(), model.n_inputs(), model.n_outputs());
        let d_inputs: Vec<usize> = (0..m).filter(|&i| model.nk[i] == 0).collect();
        let a = 0;
        let b = a + n * n;
        let d = b + n * m;
        let c = d + l * d_inputs.len();
        let k = c + l * n;
        let x0 = k + n * l;
        Layout {
            n,
            m,
            l,
            d_inputs,
            a,
            b,
            d,
            c,
            k,
            x0,
            p: x0 + n,
        }
    }

    pub fn pack(&self, mdl: &SsModel) -> DVector<f64> {
        let (n, m, l) = (self.n, self.m, self.l);
        let mut th = DVector::zeros(self.p);
        for j in 0..n {
            for i in 0..n {
                th[self.a + i + n * j] = mdl.a[(i, j)];
            }
        }
        for j in 0..m {
            for i in 0..n {
                th[self.b + i + n * j] = mdl.b[(i, j)];
            }
        }
        for (q, &j) in self.d_inputs.iter().enumerate() {
            for o in 0..l {
                th[self.d + o + l * q] = mdl.d[(o, j)];
            }
        }
        for j in 0..n {
            for o in 0..l {
                th[self.c + o + l * j] = mdl.c[(o, j)];
            }
        }
        for o in 0..l {
            for i in 0..n {
                th[self.k + i + n * o] = mdl.k[(i, o)];
            }
        }
        for i in 0..n {
            th[self.x0 + i] = mdl.x0[i];
        }
        th
    }

    /// The model of `th`, delays and sample time from `template`.
    pub fn unpack(&self, th: &DVector<f64>, template: &SsModel) -> SsModel {
        let (n, m, l) = (self.n, self.m, self.l);
        let mut d = DMatrix::zeros(l, m);
        for (q, &j) in self.d_inputs.iter().enumerate() {
            for o in 0..l {
                d[(o, j)] = th[self.d + o + l * q];
            }
        }
        SsModel {
            a: DMatrix::from_fn(n, n, |i, j| th[self.a + i + n * j]),
            b: DMatrix::from_fn(n, m, |i, j| th[self.b + i + n * j]),
            c: DMatrix::from_fn(l, n, |o, j| th[self.c + o + l * j]),
            d,
            k: DMatrix::from_fn(n, l, |i, o| th[self.k + i + n * o]),
            x0: DVector::from_fn(n, |i, _| th[self.x0 + i]),
            nk: template.nk.clone(),
            sample_time_s: template.sample_time_s,
        }
    }

    /// The tangent of the similarity orbit `T = I + Q` at `mdl` (p x n^2), one column per
    /// elementary `Q = E_ij`: `dA = Q A - A Q`, `dB = Q B`, `dC = -C Q`, `dK = Q K`,
    /// `dx0 = Q x0`, `dD = 0`.
    pub fn tangent(&self, mdl: &SsModel) -> DMatrix<f64> {
        let (n, m, l) = (self.n, self.m, self.l);
        let mut t = DMatrix::zeros(self.p, n * n);
        for i in 0..n {
            for j in 0..n {
                let col = i + n * j;
                // (E_ij A): row i is A's row j; (A E_ij): column j is A's column i.
                for c in 0..n {
                    t[(self.a + i + n * c, col)] += mdl.a[(j, c)];
                }
                for r in 0..n {
                    t[(self.a + r + n * j, col)] -= mdl.a[(r, i)];
                }
                for c in 0..m {
                    t[(self.b + i + n * c, col)] = mdl.b[(j, c)];
                }
                // (C E_ij): column j is C's column i.
                for o in 0..l {
                    t[(self.c + o + l * j, col)] = -mdl.c[(o, i)];
                }
                for o in 0..l {
                    t[(self.k + i + n * o, col)] = mdl.k[(j, o)];
                }
                t[(self.x0 + i, col)] = mdl.x0[j];
            }
        }
        t
    }
}

/// The estimation data of the criterion.
#[derive(Clone, Copy)]
pub(crate) struct Data<'a> {
    pub y: &'a [Vec<f64>],
    /// Delayed inputs.
    pub ud: &'a [Vec<f64>],
    /// Samples `[0, ne)`.
    pub ne: usize,
    /// `R^-1` with `Sigma = R R^T` (Cholesky): `e^T W e = |R^-1 e|^2`, `W = Sigma^-1`.
    pub rinv: &'a DMatrix<f64>,
}

/// `V = (1/N) sum |R^-1 e(t)|^2` of the Kalman predictor from `x0` (non-finite when the
/// predictor diverges).
pub(crate) fn cost(mdl: &SsModel, data: &Data) -> f64 {
    let (n, m, l) = (mdl.n_states(), mdl.n_inputs(), mdl.n_outputs());
    let mut x = mdl.x0.clone();
    let mut xn = DVector::zeros(n);
    let mut uv = DVector::zeros(m);
    let mut e = DVector::zeros(l);
    let mut eps = DVector::zeros(l);
    let mut s = 0.0;
    for t in 0..data.ne {
        for k in 0..m {
            uv[k] = data.ud[k][t];
        }
        for o in 0..l {
            e[o] = data.y[o][t];
        }
        e.gemv(-1.0, &mdl.c, &x, 1.0);
        e.gemv(-1.0, &mdl.d, &uv, 1.0);
        eps.gemv(1.0, data.rinv, &e, 0.0);
        s += eps.norm_squared();
        xn.gemv(1.0, &mdl.a, &x, 0.0);
        xn.gemv(1.0, &mdl.b, &uv, 1.0);
        xn.gemv(1.0, &mdl.k, &e, 1.0);
        std::mem::swap(&mut x, &mut xn);
    }
    s / data.ne.max(1) as f64
}

/// One pass of the predictor with its forward sensitivities. The weighted residuals
/// `eps(t) = R^-1 e(t)` and their Jacobian rows `d eps / d theta = -R^-1 d yhat / d theta`
/// are handed to `flush` in blocks: `flush(jt, r, rows)` with the first `rows` columns of
/// `jt` (p x rows) the Jacobian rows and `r` the residuals. Returns `V`.
///
/// The state sensitivity `Psi = dx/dtheta` (n x p) follows
/// `Psi(t+1) = (A - K C) Psi(t) + S(t)` from `Psi(0) = [0 .. 0 I]` (the `x0` columns), with
/// `S` the direct term of each parameter: `e_i x_j` for `A_ij`, `e_i ud_j` for `B_ij`,
/// `e_i e_j` for `K_ij`, `-K_:i x_j` for `C_ij`, `-K_:i ud_j` for `D_ij`; and
/// `d yhat = C Psi + (e_i x_j for C_ij, e_i ud_j for D_ij)`.
pub(crate) fn sweep<F>(mdl: &SsModel, lay: &Layout, data: &Data, mut flush: F) -> f64
where
    F: FnMut(&DMatrix<f64>, &DVector<f64>, usize),
{
    let (n, m, l, p) = (lay.n, lay.m, lay.l, lay.p);
    let abar = &mdl.a - &mdl.k * &mdl.c;
    let mut x = mdl.x0.clone();
    let mut xn = DVector::zeros(n);
    let mut psi = DMatrix::zeros(n, p);
    for i in 0..n {
        psi[(i, lay.x0 + i)] = 1.0;
    }
    let mut psin = DMatrix::zeros(n, p);
    let mut gy = DMatrix::zeros(l, p);
    let mut gw = DMatrix::zeros(l, p);
    let mut uv = DVector::zeros(m);
    let mut e = DVector::zeros(l);
    let mut eps = DVector::zeros(l);
    let rows = BLOCK * l;
    let mut jt = DMatrix::zeros(p, rows);
    let mut rb = DVector::zeros(rows);
    let mut used = 0;
    let mut s = 0.0;
    for t in 0..data.ne {
        for k in 0..m {
            uv[k] = data.ud[k][t];
        }
        for o in 0..l {
            e[o] = data.y[o][t];
        }
        e.gemv(-1.0, &mdl.c, &x, 1.0);
        e.gemv(-1.0, &mdl.d, &uv, 1.0);
        eps.gemv(1.0, data.rinv, &e, 0.0);
        s += eps.norm_squared();
        // d yhat = C Psi + dC x + dD ud.
        gy.gemm(1.0, &mdl.c, &psi, 0.0);
        for j in 0..n {
            for o in 0..l {
                gy[(o, lay.c + o + l * j)] += x[j];
            }
        }
        for (q, &b) in lay.d_inputs.iter().enumerate() {
            for o in 0..l {
                gy[(o, lay.d + o + l * q)] += uv[b];
            }
        }
        gw.gemm(-1.0, data.rinv, &gy, 0.0);
        for o in 0..l {
            let col = used * l + o;
            for k in 0..p {
                jt[(k, col)] = gw[(o, k)];
            }
            rb[col] = eps[o];
        }
        used += 1;
        if used == BLOCK {
            flush(&jt, &rb, used * l);
            used = 0;
        }
        // Psi(t+1) = (A - K C) Psi + dA x + dB ud + dK e - K (dC x + dD ud).
        psin.gemm(1.0, &abar, &psi, 0.0);
        for j in 0..n {
            for i in 0..n {
                psin[(i, lay.a + i + n * j)] += x[j];
            }
        }
        for j in 0..m {
            for i in 0..n {
                psin[(i, lay.b + i + n * j)] += uv[j];
            }
        }
        for o in 0..l {
            for i in 0..n {
                psin[(i, lay.k + i + n * o)] += e[o];
            }
        }
        for j in 0..n {
            for o in 0..l {
                let col = lay.c + o + l * j;
                for i in 0..n {
                    psin[(i, col)] -= mdl.k[(i, o)] * x[j];
                }
            }
        }
        for (q, &b) in lay.d_inputs.iter().enumerate() {
            for o in 0..l {
                let col = lay.d + o + l * q;
                for i in 0..n {
                    psin[(i, col)] -= mdl.k[(i, o)] * uv[b];
                }
            }
        }
        std::mem::swap(&mut psi, &mut psin);
        xn.gemv(1.0, &mdl.a, &x, 0.0);
        xn.gemv(1.0, &mdl.b, &uv, 1.0);
        xn.gemv(1.0, &mdl.k, &e, 1.0);
        std::mem::swap(&mut x, &mut xn);
    }
    if used > 0 {
        flush(&jt, &rb, used * l);
    }
    s / data.ne.max(1) as f64
}

/// `(J^T J, J^T eps, V)` at `mdl`.
fn normal_equations(mdl: &SsModel, lay: &Layout, data: &Data) -> (DMatrix<f64>, DVector<f64>, f64) {
    let p = lay.p;
    let mut h = DMatrix::zeros(p, p);
    let mut g = DVector::zeros(p);
    let mut jb = DMatrix::zeros(BLOCK * lay.l, p);
    let v = sweep(mdl, lay, data, |jt, r, rows| {
        let jv = jt.columns(0, rows);
        jb.rows_mut(0, rows).tr_copy_from(&jv);
        h.gemm(1.0, &jv, &jb.rows(0, rows), 1.0);
        g.gemv(1.0, &jv, &r.rows(0, rows), 1.0);
    });
    (h, g, v)
}

/// An orthonormal basis (p x r) of the orthogonal complement of the columns of `t`: the
/// eigenvectors of `t t^T` whose eigenvalues are below `1e-10` of the largest (singular
/// values below 1e-5 of the largest count as absent), at least `p - rank` of them.
fn complement(t: &DMatrix<f64>) -> DMatrix<f64> {
    let p = t.nrows();
    let eig = (t * t.transpose()).symmetric_eigen();
    let big = eig.eigenvalues.max().max(0.0);
    let mut idx: Vec<usize> = (0..p).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let small = idx
        .iter()
        .filter(|&&i| eig.eigenvalues[i] <= 1e-10 * big)
        .count();
    let r = small.max(p.saturating_sub(t.ncols()));
    DMatrix::from_fn(p, r, |a, b| eig.eigenvectors[(a, idx[b])])
}

/// What the refinement did.
#[derive(Clone, Debug)]
pub(crate) struct Outcome {
    pub model: SsModel,
    pub iterations: usize,
    pub converged: bool,
    pub cost_initial: f64,
    pub cost_final: f64,
    pub stop_reason: String,
    /// Dimension of the local coordinates at the last iterate.
    pub free_parameters: usize,
}

/// Levenberg–Marquardt from `start` (whose predictor must be stable and cost finite: the
/// caller checks), at most `max_iterations` Gauss–Newton directions. Every accepted step
/// lowers `V`, so the result is never worse than `start`.
pub(crate) fn refine(start: &SsModel, data: &Data, max_iterations: usize) -> Outcome {
    let lay = Layout::new(start);
    let mut th = lay.pack(start);
    let mut cur = start.clone();
    let v0 = cost(start, data);
    let mut v = v0;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut free = lay.p;
    let s_total = |v: f64| v * data.ne as f64;
    let (converged, reason) = loop {
        if v == 0.0 {
            break (
                true,
                "the model predicts the estimation data exactly".to_string(),
            );
        }
        if iterations == max_iterations {
            break (
                false,
                format!("iteration cap ({max_iterations}) reached: not converged"),
            );
        }
        iterations += 1;
        let (h, g, _) = normal_equations(&cur, &lay, data);
        if !h.iter().chain(g.iter()).all(|x| x.is_finite()) {
            break (false, "non-finite Jacobian".to_string());
        }
        let pm = complement(&lay.tangent(&cur));
        free = pm.ncols();
        let hr = pm.transpose() * &h * &pm;
        let gr = pm.transpose() * &g;
        let dmax = hr.diagonal().max().max(f64::MIN_POSITIVE);
        let mut first_prediction: Option<f64> = None;
        let mut accepted = None;
        while lambda <= MAX_DAMPING {
            let mut a = hr.clone();
            for i in 0..a.nrows() {
                a[(i, i)] += lambda * hr[(i, i)].max(1e-12 * dmax);
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = -ch.solve(&gr);
            if first_prediction.is_none() {
                // Predicted relative decrease of sum |eps|^2 by the linearised model:
                // -(2 g^T d + d^T H d) / S.
                let pred = -(2.0 * gr.dot(&delta) + delta.dot(&(&hr * &delta))) / s_total(v);
                first_prediction = Some(pred);
            }
            let step = &pm * &delta;
            let th_new = &th + &step;
            if !th_new.iter().all(|x| x.is_finite()) {
                lambda *= 10.0;
                continue;
            }
            let cand = lay.unpack(&th_new, &cur);
            if radius(&(&cand.a - &cand.k * &cand.c)) >= 1.0 {
                lambda *= 10.0;
                continue;
            }
            let vn = cost(&cand, data);
            if vn.is_finite() && vn < v {
                accepted = Some((th_new, cand, vn, step.norm()));
                break;
            }
            lambda *= 10.0;
        }
        let Some((th_new, cand, vn, step_norm)) = accepted else {
            let pred = first_prediction.unwrap_or(f64::NAN);
            if pred.is_finite() && pred < 1e-8 {
                break (
                    true,
                    format!(
                        "no step lowers the cost; the Gauss-Newton step predicts a relative decrease of {pred:.1e} (a minimum to round-off)"
                    ),
                );
            }
            break (
                false,
                "no step lowers the cost while keeping the predictor A - K C stable (damping limit)"
                    .to_string(),
            );
        };
        let rel = (v - vn) / v;
        let th_norm = th.norm();
        th = th_new;
        cur = cand;
        v = vn;
        lambda = (lambda * 0.3).max(1e-12);
        if rel < REL_COST_TOL {
            break (
                true,
                format!("relative cost change {rel:.1e} < {REL_COST_TOL:e}"),
            );
        }
        if step_norm < REL_STEP_TOL * th_norm {
            break (
                true,
                format!("step {step_norm:.1e} below {REL_STEP_TOL:e} of the parameters"),
            );
        }
    };
    Outcome {
        model: cur,
        iterations,
        converged,
        cost_initial: v0,
        cost_final: v,
        stop_reason: reason,
        free_parameters: free,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_data::rng::Rng;

    /// A third-order model with two outputs and two inputs, the first with a direct term
    /// (so every block of `theta` is exercised), and a stable predictor.
    fn model() -> SsModel {
        SsModel {
            a: DMatrix::from_row_slice(3, 3, &[0.8, 0.2, 0.0, -0.2, 0.7, 0.1, 0.05, 0.0, 0.5]),
            b: DMatrix::from_row_slice(3, 2, &[0.3, -0.1, 0.2, 0.4, -0.5, 0.1]),
            c: DMatrix::from_row_slice(2, 3, &[1.0, 0.3, -0.4, 0.2, -0.7, 0.9]),
            d: DMatrix::from_row_slice(2, 2, &[0.25, 0.0, -0.15, 0.0]),
            k: DMatrix::from_row_slice(3, 2, &[0.3, 0.1, -0.2, 0.2, 0.1, 0.25]),
            x0: DVector::from_vec(vec![0.5, -1.0, 0.3]),
            nk: vec![0, 2],
            sample_time_s: 60.0,
        }
    }

    /// The sensitivity recursion's Jacobian against central differences of the residuals
    /// computed by `SsModel::predict` (an independent path). With steps `h = 1e-6 (1 +
    /// |theta_k|)` the difference quotient is off by `O(h^2)` (truncation, ~1e-12 relative)
    /// plus `O(eps_mach |eps| / h)` (round-off, ~1e-10 relative); 1e-6 of the largest
    /// entry leaves room for both over 300 samples.
    #[test]
    fn sensitivity_jacobian_matches_central_differences() {
        let truth = model();
        let n_s = 300;
        let mut r = Rng::new(5);
        let u: Vec<Vec<f64>> = (0..2)
            .map(|_| (0..n_s).map(|_| r.normal()).collect())
            .collect();
        let y: Vec<Vec<f64>> = truth
            .simulate(&u)
            .into_iter()
            .map(|c| c.into_iter().map(|v| v + 0.3 * r.normal()).collect())
            .collect();
        let ud = super::super::delayed(&u, &truth.nk);
        let rinv = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, -0.5, 1.5]);
        let data = Data {
            y: &y,
            ud: &ud,
            ne: n_s,
            rinv: &rinv,
        };
        let lay = Layout::new(&truth);
        assert_eq!(lay.p, 9 + 6 + 2 + 6 + 6 + 3);
        let mut j = DMatrix::<f64>::zeros(0, lay.p);
        let mut res = Vec::new();
        let v = sweep(&truth, &lay, &data, |jt, rb, rows| {
            let k = j.nrows();
            j = j.clone().insert_rows(k, rows, 0.0);
            for rr in 0..rows {
                for c in 0..lay.p {
                    j[(k + rr, c)] = jt[(c, rr)];
                }
                res.push(rb[rr]);
            }
        });
        assert_eq!(j.nrows(), 2 * n_s);
        let residuals = |m: &SsModel| -> Vec<f64> {
            let p = m.predict(&y, &u);
            let mut out = Vec::new();
            for t in 0..n_s {
                let e = DVector::from_fn(2, |o, _| y[o][t] - p[o][t]);
                let w = &rinv * e;
                out.extend_from_slice(w.as_slice());
            }
            out
        };
        let r0 = residuals(&truth);
        let rmax = r0.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (a, b) in r0.iter().zip(&res) {
            assert!((a - b).abs() <= 1e-12 * rmax, "residuals {a} vs {b}");
        }
        let v_direct = r0.iter().map(|x| x * x).sum::<f64>() / n_s as f64;
        assert!((v - v_direct).abs() <= 1e-12 * v_direct);
        assert!((cost(&truth, &data) - v_direct).abs() <= 1e-12 * v_direct);
        let th = lay.pack(&truth);
        assert_eq!(lay.unpack(&th, &truth), truth);
        let jmax = j.amax();
        for k in 0..lay.p {
            let h = 1e-6 * (1.0 + th[k].abs());
            let mut tp = th.clone();
            tp[k] += h;
            let mut tm = th.clone();
            tm[k] -= h;
            let (rp, rm) = (
                residuals(&lay.unpack(&tp, &truth)),
                residuals(&lay.unpack(&tm, &truth)),
            );
            let mut worst = 0.0f64;
            for row in 0..2 * n_s {
                let fd = (rp[row] - rm[row]) / (2.0 * h);
                worst = worst.max((fd - j[(row, k)]).abs());
            }
            assert!(
                worst <= 1e-6 * jmax,
                "parameter {k}: worst difference {worst:e} (largest entry {jmax:e})"
            );
        }
    }

    /// The iteration cap: one direction from a perturbed start lowers the cost but does not
    /// converge, and the outcome says so; without the cap the search converges lower still.
    #[test]
    fn iteration_cap_is_not_converged() {
        let truth = model();
        let n_s = 400;
        let mut r = Rng::new(9);
        let u: Vec<Vec<f64>> = (0..2)
            .map(|_| (0..n_s).map(|_| r.normal()).collect())
            .collect();
        let e: Vec<Vec<f64>> = (0..2)
            .map(|_| (0..n_s).map(|_| 0.1 * r.normal()).collect())
            .collect();
        // The innovation form driven by innovations of sd 0.1.
        let ud = super::super::delayed(&u, &truth.nk);
        let mut y = vec![vec![0.0; n_s]; 2];
        let mut x = truth.x0.clone();
        for t in 0..n_s {
            let uv = DVector::from_fn(2, |i, _| ud[i][t]);
            let ev = DVector::from_fn(2, |o, _| e[o][t]);
            let yt = &truth.c * &x + &truth.d * &uv + &ev;
            y[0][t] = yt[0];
            y[1][t] = yt[1];
            x = &truth.a * &x + &truth.b * &uv + &truth.k * &ev;
        }
        let rinv = DMatrix::identity(2, 2) * 10.0;
        let data = Data {
            y: &y,
            ud: &ud,
            ne: n_s,
            rinv: &rinv,
        };
        let mut start = truth.clone();
        start.b *= 0.7;
        start.c[(0, 0)] += 0.2;
        let capped = refine(&start, &data, 1);
        assert_eq!(capped.iterations, 1);
        assert!(!capped.converged);
        assert!(capped.stop_reason.contains("iteration cap"));
        assert!(capped.cost_final < capped.cost_initial);
        let full = refine(&start, &data, MAX_ITERATIONS);
        assert!(full.converged, "{}", full.stop_reason);
        assert!(full.cost_final <= capped.cost_final);
        // Near the truth: V close to that of the true innovations (100 x 2 x 0.1^2 = 2).
        assert!(full.cost_final < 2.0 * 1.1, "{}", full.cost_final);
    }

    /// The tangent directions are those of the similarity orbit: the models `T M T^-1`
    /// with `T = I + s Q` move along the tangent column of `Q` to first order, and the
    /// complement is orthogonal to every tangent column.
    #[test]
    fn tangent_is_the_similarity_orbit() {
        let m0 = model();
        let lay = Layout::new(&m0);
        let t = lay.tangent(&m0);
        let th0 = lay.pack(&m0);
        let s = 1e-7;
        for (i, j) in [(0, 1), (2, 0), (1, 1)] {
            let mut tm = DMatrix::<f64>::identity(3, 3);
            tm[(i, j)] += s;
            let ti = tm.clone().try_inverse().unwrap();
            let m1 = SsModel {
                a: &tm * &m0.a * &ti,
                b: &tm * &m0.b,
                c: &m0.c * &ti,
                k: &tm * &m0.k,
                x0: &tm * &m0.x0,
                ..m0.clone()
            };
            let d = (lay.pack(&m1) - &th0) / s;
            let col = t.column(i + 3 * j);
            assert!((d - col).amax() < 1e-6, "Q = E_{i}{j}");
        }
        let p = complement(&t);
        assert_eq!(p.ncols(), lay.p - 9);
        assert!((p.transpose() * &t).amax() < 1e-10);
        assert!(
            (p.transpose() * &p - DMatrix::<f64>::identity(p.ncols(), p.ncols())).amax() < 1e-10
        );
    }
}
