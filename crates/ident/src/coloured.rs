//! Parameter covariance of an output-error estimate when the output error is coloured.
//!
//! An OE model `y = B/F u + v` leaves the disturbance `v` unmodelled. The estimate stays
//! consistent for open-loop data whatever the colour of `v`, but the textbook covariance
//! `P = lambda (J^T J)^-1` assumes `v` white. With `v = H e` (`e` white, variance
//! `lambda_e`) the asymptotic covariance is the sandwich of Ljung (1999, *System
//! Identification*, 2nd ed., Theorem 9.1, `P = [V"]^-1 Q [V"]^-1`, with `Q` evaluated for an output
//! error `v = H e`):
//!
//! ```text
//! theta_hat - theta ~ (J^T J)^-1 sum_t psi(t) v(t),          psi = -d eps/d theta,
//! sum_t psi(t) v(t) = sum_t psi(t) sum_k h_k e(t-k) = sum_s e(s) psi~(s),
//! psi~(s) = sum_k h_k psi(s+k)          (psi filtered by H run backwards in time),
//! P = (J^T J)^-1 [lambda_e sum_s psi~(s) psi~(s)^T] (J^T J)^-1.
//! ```
//!
//! For open-loop data `psi` depends on the input only, so `e(s)` is independent of
//! `psi~(s)` and the middle term is exact. With `H = 1` it is `lambda (J^T J)^-1` again.
//!
//! `H` is estimated from the residuals: an AR model `A_e(q) eps = e` fitted by
//! Levinson–Durbin on the biased autocovariances (always stable), its order chosen by AIC
//! `N ln sigma_p^2 + 2 p` over `0..=min(30, N/10)` (the usual rule for prewhitening a
//! spectrum: it errs on the side of a longer model, and a spurious small coefficient moves
//! the covariance by O(1/N)). `H = 1/A_e`, and the backward filtering is the recursion
//! `psi~(s) = psi(s) - sum_i a_i psi~(s+i)`. When AIC chooses order 0 the residuals are
//! white to the resolution of the record and the white-noise formula is kept.
//!
//! This is a parametric form of the heteroscedasticity-and-autocorrelation-consistent
//! covariance (a Newey & West 1987, *Econometrica* 55:703, lag window does the same
//! nonparametrically, with more variance at short records).

use nalgebra::DMatrix;

/// The covariance formula a report states, for `ar_order` as in
/// [`crate::estimate::Estimate::covariance_ar_order`].
pub fn describe(ar_order: usize, output_error: bool) -> String {
    match (ar_order, output_error) {
        (0, true) => "lambda (J^T J)^-1: the output error's residuals are white (AR order 0 by AIC)".into(),
        (0, false) => "lambda (J^T J)^-1: white innovations (the noise is modelled)".into(),
        (p, _) => format!(
            "(J^T J)^-1 Q (J^T J)^-1: the output error is coloured, Q from an AR({p}) model of the residuals (Ljung 1999, Theorem 9.1)"
        ),
    }
}

/// Largest AR order tried for the residual colour.
pub const MAX_AR_ORDER: usize = 30;

/// AR model of `x` by Levinson–Durbin with the order chosen by AIC over
/// `0..=min(max_order, N/10)`: returns `[1, a1, .., ap]` and the innovation variance (mean
/// square). The biased autocovariance estimate makes every order's model stable.
pub fn ar_by_aic(x: &[f64], max_order: usize) -> (Vec<f64>, f64) {
    let n = x.len();
    let pmax = max_order.min(n / 10);
    let r: Vec<f64> = (0..=pmax)
        .map(|k| {
            x[..n - k]
                .iter()
                .zip(&x[k..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / n as f64
        })
        .collect();
    if r[0] <= 0.0 || !r[0].is_finite() {
        return (vec![1.0], r[0].max(0.0));
    }
    let aic = |var: f64, p: usize| n as f64 * var.ln() + 2.0 * p as f64;
    let mut a = vec![1.0];
    let mut var = r[0];
    let mut best = (aic(var, 0), a.clone(), var);
    for p in 1..=pmax {
        // Reflection coefficient k_p = -(r_p + sum a_i r_(p-i)) / var.
        let acc: f64 = r[p] + (1..p).map(|i| a[i] * r[p - i]).sum::<f64>();
        let k = -acc / var;
        if !k.is_finite() || k.abs() >= 1.0 {
            break;
        }
        let mut next = a.clone();
        next.push(0.0);
        for i in 1..p {
            next[i] = a[i] + k * a[p - i];
        }
        next[p] = k;
        a = next;
        var *= 1.0 - k * k;
        if var <= 0.0 {
            break;
        }
        let c = aic(var, p);
        if c < best.0 {
            best = (c, a.clone(), var);
        }
    }
    (best.1, best.2)
}

/// The sandwich covariance of the module docs for an output-error estimate.
///
/// `j` is the Jacobian `d eps/d theta`, column-major `n x p` (one column per parameter,
/// projected like the residuals when initial values are profiled out), `h = J^T J` (the
/// information matrix the search used), `eps` the residuals at the estimate, and
/// `dof` the degrees of freedom left (`N - d - m`) that make the variance unbiased as in the
/// white-noise formula. Returns the covariance and the AR order of the residual model;
/// `None` when `h` is singular.
pub fn output_error_covariance(
    j: &[f64],
    n: usize,
    p: usize,
    eps: &[f64],
    h: &DMatrix<f64>,
    dof: usize,
) -> Option<(DMatrix<f64>, usize)> {
    let (ar, var) = ar_by_aic(eps, MAX_AR_ORDER);
    let order = ar.len() - 1;
    let lambda_e = var * n as f64 / dof.max(1) as f64;
    let hinv = h.clone().cholesky()?.inverse();
    let mut q = DMatrix::<f64>::zeros(p, p);
    if order == 0 {
        q.copy_from(h);
    } else {
        let mut filt = vec![0.0; n * p];
        for c in 0..p {
            let src = &j[c * n..(c + 1) * n];
            let dst = &mut filt[c * n..(c + 1) * n];
            for s in (0..n).rev() {
                let mut v = src[s];
                for (i, ai) in ar.iter().enumerate().skip(1) {
                    if s + i < n {
                        v -= ai * dst[s + i];
                    }
                }
                dst[s] = v;
            }
        }
        for a in 0..p {
            let fa = &filt[a * n..(a + 1) * n];
            for b in 0..=a {
                let fb = &filt[b * n..(b + 1) * n];
                let s: f64 = fa.iter().zip(fb).map(|(x, y)| x * y).sum();
                q[(a, b)] = s;
                q[(b, a)] = s;
            }
        }
    }
    let mut cov = &hinv * q * &hinv * lambda_e;
    // Symmetric to rounding.
    let t = cov.transpose();
    cov = (cov + t) * 0.5;
    cov.iter().all(|v| v.is_finite()).then_some((cov, order))
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_data::rng::Rng;

    #[test]
    fn levinson_finds_an_ar1_and_white_noise() {
        let mut r = Rng::new(3);
        let n = 20_000;
        let e: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let (a, var) = ar_by_aic(&e, 30);
        // White: AIC keeps order 0 or a few coefficients of O(1/sqrt(N)) = 0.007.
        assert!(a[1..].iter().all(|c| c.abs() < 0.03), "{a:?}");
        assert!((var - 1.0).abs() < 0.03, "{var}");
        let mut x = vec![0.0; n];
        for t in 1..n {
            x[t] = 0.9 * x[t - 1] + e[t];
        }
        let (a, var) = ar_by_aic(&x, 30);
        // AR(1) 0.9: a1 = -0.9 to a few standard errors sqrt((1 - 0.81)/N) = 0.003.
        assert!((a[1] + 0.9).abs() < 0.015, "{a:?}");
        assert!((var - 1.0).abs() < 0.03, "{var}");
    }

    #[test]
    fn sandwich_of_a_mean_under_ar1_noise_is_the_long_run_variance() {
        // theta = the mean of v: J = -1 column, h = N. Var(mean) of an AR(1) with coefficient
        // phi and innovation variance 1 is sigma^2_lr / N with the long-run variance
        // 1/(1 - phi)^2 = 100 for phi = 0.9 (a closed form, Hamilton 1994, eq. 7.2.8).
        let mut r = Rng::new(9);
        let n = 50_000;
        let mut v = vec![0.0; n];
        let mut prev = 0.0;
        for vt in v.iter_mut() {
            prev = 0.9 * prev + r.normal();
            *vt = prev;
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let eps: Vec<f64> = v.iter().map(|x| x - mean).collect();
        let j = vec![-1.0; n];
        let h = DMatrix::from_element(1, 1, n as f64);
        let (cov, order) = output_error_covariance(&j, n, 1, &eps, &h, n - 1).unwrap();
        assert!(order >= 1);
        let lr = cov[(0, 0)] * n as f64;
        // Sampling error of the AR(1) fit: a1 to ~0.002, so 1/(1-phi)^2 to ~4 %.
        assert!((lr / 100.0 - 1.0).abs() < 0.1, "{lr}");
    }
}
