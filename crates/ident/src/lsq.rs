//! Linear least squares by a streamed Householder QR.
//!
//! The regression `y(t) = phi(t)^T theta + e(t)` is solved without forming the normal
//! equations: rows are taken in blocks, each block is stacked under the current triangular
//! factor `[R z; 0 rho]` and re-triangularised. Memory stays at one block whatever the
//! record length (10^6 samples of a canal SCADA log need no 40 MB regressor matrix), and the
//! conditioning is that of the regressors, not its square.

use nalgebra::DMatrix;

/// Rows per block. Large enough to amortise the triangle, small enough to stay in cache.
const BLOCK_ROWS: usize = 2048;

/// The triangular factor of an augmented regression `[Phi | y]`.
#[derive(Clone, Debug)]
pub struct QrLsq {
    p: usize,
    /// Column-major (p+1) x (p+1) upper triangle.
    r: Vec<f64>,
    rows: usize,
    block: Vec<f64>,
    block_rows: usize,
}

/// The least-squares solution and what comes with it.
#[derive(Clone, Debug)]
pub struct LsqSolution {
    /// Estimated parameters.
    pub theta: Vec<f64>,
    /// Sum of squared residuals.
    pub rss: f64,
    /// Number of rows used.
    pub rows: usize,
    /// `(R^T R)^-1 = (Phi^T Phi)^-1`, for the covariance `sigma^2 (Phi^T Phi)^-1`.
    pub inv_gram: DMatrix<f64>,
    /// max |R_ii| / min |R_ii|, a cheap condition estimate.
    pub condition: f64,
}

impl QrLsq {
    /// A regression with `p` parameters.
    pub fn new(p: usize) -> Self {
        let n = p + 1;
        QrLsq {
            p,
            r: vec![0.0; n * n],
            rows: 0,
            block: vec![0.0; (BLOCK_ROWS + n) * n],
            block_rows: 0,
        }
    }

    /// Adds one row `phi` (length p) with target `y`.
    #[inline]
    pub fn push(&mut self, phi: &[f64], y: f64) {
        let n = self.p + 1;
        let m = BLOCK_ROWS + n;
        let i = n + self.block_rows;
        for (j, v) in phi.iter().enumerate() {
            self.block[j * m + i] = *v;
        }
        self.block[self.p * m + i] = y;
        self.block_rows += 1;
        self.rows += 1;
        if self.block_rows == BLOCK_ROWS {
            self.flush();
        }
    }

    /// Triangularises the stacked `[R; block]`.
    fn flush(&mut self) {
        if self.block_rows == 0 {
            return;
        }
        let n = self.p + 1;
        let m_total = BLOCK_ROWS + n;
        let m = n + self.block_rows;
        // Copy the current triangle on top of the block.
        for j in 0..n {
            for i in 0..n {
                self.block[j * m_total + i] = if i <= j { self.r[j * n + i] } else { 0.0 };
            }
        }
        let a = &mut self.block;
        for j in 0..n {
            let col = j * m_total;
            let mut norm2 = 0.0;
            for i in j..m {
                norm2 += a[col + i] * a[col + i];
            }
            if norm2 == 0.0 {
                continue;
            }
            let x0 = a[col + j];
            let alpha = if x0 >= 0.0 {
                -norm2.sqrt()
            } else {
                norm2.sqrt()
            };
            // v = x - alpha e1, stored in place; |v|^2 = 2 (norm2 - alpha x0).
            a[col + j] = x0 - alpha;
            let vnorm2 = 2.0 * (norm2 - alpha * x0);
            if vnorm2 == 0.0 {
                a[col + j] = alpha;
                continue;
            }
            let scale = 2.0 / vnorm2;
            for k in j + 1..n {
                let ck = k * m_total;
                let mut s = 0.0;
                for i in j..m {
                    s += a[col + i] * a[ck + i];
                }
                let s = s * scale;
                for i in j..m {
                    a[ck + i] -= s * a[col + i];
                }
            }
            a[col + j] = alpha;
        }
        for j in 0..n {
            for i in 0..=j {
                self.r[j * n + i] = a[j * m_total + i];
            }
        }
        self.block_rows = 0;
    }

    /// Solves the regression. `None` when fewer rows than parameters were given or the
    /// regressors are rank deficient (smallest |R_ii| below `1e-10` of the largest).
    pub fn solve(mut self) -> Result<LsqSolution, f64> {
        self.flush();
        let p = self.p;
        let n = p + 1;
        if self.rows < p {
            return Err(f64::INFINITY);
        }
        let r = |i: usize, j: usize| self.r[j * n + i];
        let mut dmax: f64 = 0.0;
        let mut dmin = f64::INFINITY;
        for i in 0..p {
            dmax = dmax.max(r(i, i).abs());
            dmin = dmin.min(r(i, i).abs());
        }
        let condition = if p == 0 { 1.0 } else { dmax / dmin };
        if p > 0 && (dmin.is_nan() || dmin <= 1e-10 * dmax) {
            return Err(condition);
        }
        let mut theta = vec![0.0; p];
        for i in (0..p).rev() {
            let mut s = r(i, p);
            for (j, tj) in theta.iter().enumerate().skip(i + 1) {
                s -= r(i, j) * tj;
            }
            theta[i] = s / r(i, i);
        }
        // R^-1 by back substitution, then (R^T R)^-1 = R^-1 R^-T.
        let mut rinv = DMatrix::<f64>::zeros(p, p);
        for c in 0..p {
            for i in (0..=c).rev() {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for j in i + 1..=c {
                    s -= r(i, j) * rinv[(j, c)];
                }
                rinv[(i, c)] = s / r(i, i);
            }
        }
        let inv_gram = &rinv * rinv.transpose();
        let rss = r(p, p) * r(p, p);
        Ok(LsqSolution {
            theta,
            rss,
            rows: self.rows,
            inv_gram,
            condition,
        })
    }
}

/// `J^T J` and `J^T eps` of a Jacobian stored column-major (`N x p`, one column per
/// parameter), as the Gauss–Newton searches of [`crate::estimate`] and [`crate::miso`] form
/// them.
pub(crate) fn normal_matrix(
    j: &[f64],
    n: usize,
    eps: &[f64],
) -> (nalgebra::DMatrix<f64>, nalgebra::DVector<f64>) {
    let p = j.len() / n.max(1);
    let mut h = nalgebra::DMatrix::<f64>::zeros(p, p);
    let mut g = nalgebra::DVector::<f64>::zeros(p);
    for a in 0..p {
        let ja = &j[a * n..(a + 1) * n];
        g[a] = ja.iter().zip(eps).map(|(x, e)| x * e).sum();
        for b in 0..=a {
            let jb = &j[b * n..(b + 1) * n];
            let s: f64 = ja.iter().zip(jb).map(|(x, y)| x * y).sum();
            h[(a, b)] = s;
            h[(b, a)] = s;
        }
    }
    (h, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_normal_equations_on_a_small_problem() {
        // y = 2 + 3 x on 5 points with a known residual.
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
        let ys = [2.1, 4.9, 8.1, 10.9, 14.1];
        let mut q = QrLsq::new(2);
        for (x, y) in xs.iter().zip(&ys) {
            q.push(&[1.0, *x], *y);
        }
        let s = q.solve().unwrap();
        // Closed form: slope = Sxy/Sxx, intercept = ybar - slope xbar.
        let xbar = 2.0;
        let ybar: f64 = ys.iter().sum::<f64>() / 5.0;
        let sxy: f64 = xs
            .iter()
            .zip(&ys)
            .map(|(x, y)| (x - xbar) * (y - ybar))
            .sum();
        let slope = sxy / 10.0;
        assert!((s.theta[1] - slope).abs() < 1e-12);
        assert!((s.theta[0] - (ybar - slope * xbar)).abs() < 1e-12);
        let rss: f64 = xs
            .iter()
            .zip(&ys)
            .map(|(x, y)| (y - s.theta[0] - s.theta[1] * x).powi(2))
            .sum();
        assert!((s.rss - rss).abs() < 1e-12);
        // (Phi^T Phi)^-1 for [1 x]: [[sum x^2, -sum x], [-sum x, n]] / det.
        let det = 5.0 * 30.0 - 100.0;
        assert!((s.inv_gram[(0, 0)] - 30.0 / det).abs() < 1e-12);
        assert!((s.inv_gram[(0, 1)] + 10.0 / det).abs() < 1e-12);
    }

    #[test]
    fn blocks_do_not_change_the_answer() {
        // 5000 rows span three blocks; compare with one dense SVD solution.
        let n = 5000;
        let mut q = QrLsq::new(3);
        let mut phi = DMatrix::<f64>::zeros(n, 3);
        let mut y = nalgebra::DVector::<f64>::zeros(n);
        for i in 0..n {
            let t = i as f64;
            let row = [(t * 0.01).sin(), (t * 0.003).cos(), 1.0];
            let yi = 0.5 * row[0] - 2.0 * row[1] + 0.25 + 0.01 * ((i * 7919 % 97) as f64 - 48.0);
            q.push(&row, yi);
            for j in 0..3 {
                phi[(i, j)] = row[j];
            }
            y[i] = yi;
        }
        let s = q.solve().unwrap();
        let dense = phi
            .clone()
            .svd(true, true)
            .solve(&y, 1e-14)
            .expect("full rank");
        for j in 0..3 {
            assert!((s.theta[j] - dense[j]).abs() < 1e-10, "{j}");
        }
    }

    #[test]
    fn rank_deficiency_is_reported() {
        let mut q = QrLsq::new(2);
        for i in 0..10 {
            q.push(&[1.0, 1.0], i as f64);
        }
        assert!(q.solve().is_err());
    }
}
