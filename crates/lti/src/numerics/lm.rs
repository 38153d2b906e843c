//! A small Levenberg–Marquardt least-squares solver for few-parameter fits (step-test
//! models, the closest SOPDT, fractional models), with a forward-difference Jacobian
//! (Marquardt, *J. SIAM* 11(2), 1963; Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
//! sec. 10.3).
//!
//! Minimises `sum_i r_i(x)^2` with `(J^T J + lambda diag(J^T J)) dx = -J^T r`; `lambda` shrinks
//! tenfold after an accepted step and grows tenfold after a rejected one. Box bounds are
//! enforced by projection, with the parameters on a bound that the gradient pushes outward
//! held there for the step (an active set, as in the projected Newton methods of Bertsekas,
//! *SIAM J. Control Optim.* 20(2), 1982). Stops ([`LmStop`]) when an accepted step lowers the cost by less
//! than `1e-12` relative, when no damping (30 tenfold increases) lowers it, or after 200
//! iterations.

use nalgebra::{DMatrix, DVector};

/// The result of [`levenberg_marquardt`].
#[derive(Clone, Debug)]
pub struct LmResult {
    /// Parameters at the end.
    pub x: Vec<f64>,
    /// Residuals at the end.
    pub residuals: Vec<f64>,
    /// Jacobian at the end (rows: residuals).
    pub jacobian: DMatrix<f64>,
    /// Sum of squared residuals.
    pub cost: f64,
    /// Accepted iterations.
    pub iterations: usize,
    /// True when a convergence rule (not the iteration limit) stopped it.
    pub converged: bool,
    /// Why it stopped.
    pub stop: LmStop,
}

/// Why [`levenberg_marquardt`] stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LmStop {
    /// An accepted step lowered the cost by less than `1e-12` relative.
    SmallDecrease,
    /// No damped step lowered the cost (a minimum within the bounds, to the Jacobian's
    /// accuracy).
    NoDescent,
    /// 200 accepted steps without meeting a convergence rule.
    IterationLimit,
}

impl LmStop {
    /// True for a convergence rule (not the iteration limit).
    pub fn converged(self) -> bool {
        self != LmStop::IterationLimit
    }
}

fn jacobian(
    f: &dyn Fn(&[f64]) -> Vec<f64>,
    x: &[f64],
    r: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> DMatrix<f64> {
    let mut j = DMatrix::<f64>::zeros(r.len(), x.len());
    for k in 0..x.len() {
        let mut h = 1e-7
            * x[k]
                .abs()
                .max(1e-4 * (hi[k] - lo[k]).abs().min(1.0))
                .max(1e-10);
        // Step away from an active upper bound.
        if x[k] + h > hi[k] {
            h = -h;
        }
        let mut xp = x.to_vec();
        xp[k] += h;
        let rp = f(&xp);
        for i in 0..r.len() {
            j[(i, k)] = (rp[i] - r[i]) / h;
        }
    }
    j
}

/// Minimises `|f(x)|^2` from `x0` within `[lo, hi]`.
///
/// # Panics
/// If the lengths of `x0`, `lo` and `hi` differ (a programming error).
pub fn levenberg_marquardt(
    f: &dyn Fn(&[f64]) -> Vec<f64>,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
) -> LmResult {
    assert!(x0.len() == lo.len() && lo.len() == hi.len());
    let clamp = |x: &mut [f64]| {
        for k in 0..x.len() {
            x[k] = x[k].clamp(lo[k], hi[k]);
        }
    };
    let mut x = x0.to_vec();
    clamp(&mut x);
    let mut r = f(&x);
    let sse = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut cost = sse(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut stop = LmStop::IterationLimit;
    for _ in 0..200 {
        let j = jacobian(f, &x, &r, lo, hi);
        let jt = j.transpose();
        let h = &jt * &j;
        let mut g = &jt * DVector::from_column_slice(&r);
        // Parameters on a bound that the descent direction -g pushes outward are held there
        // (their row and column of the step's system removed): a step computed with them
        // free and then clipped crawls along the bound (200 iterations on Rosenbrock's
        // valley with x1 <= 0.5, see the tests).
        let held: Vec<bool> = (0..x.len())
            .map(|k| (x[k] <= lo[k] && g[k] > 0.0) || (x[k] >= hi[k] && g[k] < 0.0))
            .collect();
        for k in 0..x.len() {
            if held[k] {
                g[k] = 0.0;
            }
        }
        let mut accepted = false;
        for _ in 0..30 {
            let mut a = h.clone();
            for i in 0..x.len() {
                a[(i, i)] += lambda * h[(i, i)].max(1e-12 * h.diagonal().max());
            }
            for k in (0..x.len()).filter(|&k| held[k]) {
                a.row_mut(k).fill(0.0);
                a.column_mut(k).fill(0.0);
                a[(k, k)] = 1.0;
            }
            let Some(ch) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let dx = -ch.solve(&g);
            let mut xn: Vec<f64> = x.iter().zip(dx.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut xn);
            let rn = f(&xn);
            let cn = sse(&rn);
            if cn.is_finite() && cn < cost {
                let rel = (cost - cn) / cost.max(1e-300);
                x = xn;
                r = rn;
                cost = cn;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                iterations += 1;
                if rel < 1e-12 {
                    stop = LmStop::SmallDecrease;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            stop = LmStop::NoDescent;
        }
        if stop != LmStop::IterationLimit {
            break;
        }
    }
    let jacobian = jacobian(f, &x, &r, lo, hi);
    LmResult {
        x,
        residuals: r,
        jacobian,
        cost,
        iterations,
        converged: stop.converged(),
        stop,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_and_respects_bounds() {
        // y = 2 (1 - exp(-t/3)) sampled exactly: recovers (2, 3).
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.3).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (1.0 - (-t / 3.0).exp())).collect();
        let f = |x: &[f64]| {
            t.iter()
                .zip(&y)
                .map(|(t, y)| x[0] * (1.0 - (-t / x[1]).exp()) - y)
                .collect::<Vec<_>>()
        };
        let r = levenberg_marquardt(&f, &[1.0, 1.0], &[0.0, 0.1], &[10.0, 100.0]);
        assert!(r.converged && r.stop.converged());
        assert!(
            (r.x[0] - 2.0).abs() < 1e-8 && (r.x[1] - 3.0).abs() < 1e-8,
            "{:?}",
            r.x
        );
        // With the time constant bounded below the truth, it sits on the bound.
        let r = levenberg_marquardt(&f, &[1.0, 1.0], &[0.0, 0.1], &[10.0, 2.0]);
        assert_eq!(r.x[1], 2.0);
    }
}

#[cfg(test)]
mod stop_tests {
    use super::*;

    /// Rosenbrock's valley from (-1.2, 1) (Moré, Garbow & Hillstrom, *ACM TOMS* 7(1), 1981,
    /// problem 1: residuals 10 (x2 - x1^2) and 1 - x1, minimum (1, 1)): converges there; with
    /// the bounds excluding the minimum, it stops on the bound.
    #[test]
    fn rosenbrock_converges_and_reports_why() {
        let f = |x: &[f64]| vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]];
        let r = levenberg_marquardt(&f, &[-1.2, 1.0], &[-5.0, -5.0], &[5.0, 5.0]);
        assert!(r.stop.converged(), "{:?}", r.stop);
        assert!(
            (r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
            "{:?}",
            r.x
        );
        let r = levenberg_marquardt(&f, &[-1.2, 1.0], &[-5.0, -5.0], &[0.5, 5.0]);
        // On the bound x1 = 0.5 the valley's floor is x2 = x1^2 = 0.25, the cost (1 - x1)^2.
        assert_eq!(r.x[0], 0.5);
        assert!(r.converged, "{:?} after {} steps", r.stop, r.iterations);
        assert!(
            (r.x[1] - 0.25).abs() < 1e-6 && (r.cost - 0.25).abs() < 1e-9,
            "{:?}",
            r.x
        );
    }
}
