//! Parsimony checks of an estimated model: a pole and a zero that the data cannot tell
//! apart (an over-parameterised model), and a mode too slow for the record (a trend model).
//!
//! ## Pole-zero cancellation
//!
//! A model of one order too many can place its spare pole on a spare zero: the pair cancels
//! in the transfer function, the fit barely changes, and the information matrix is nearly
//! singular. The test takes every pole `p` of the input-output denominator (`A` for ARX and
//! ARMAX, `F` for OE and BJ) against every zero `z` of `B`, and for the noise model every
//! root of `C` against those of `A` (ARMAX) or `D` (BJ), and calls the pair coincident when
//!
//! ```text
//! |p - z| < 2 sd(|p - z|),
//! ```
//!
//! the sd from the parameter covariance by first-order propagation. A simple root `r` of
//! `P(z) = p_0 z^n + p_1 z^(n-1) + ... + p_n` moves with the coefficients as
//! `dr/dp_k = -r^(n-k) / P'(r)` (the implicit function theorem on `P(r) = 0`), and
//! `d|p - z| = Re(conj(p - z) / |p - z| d(p - z))`.
//!
//! ## Slow modes
//!
//! A mode with `|z|^N >= 0.5` over the `N` estimation samples has lost less than half of its
//! amplitude by the end of the record: its fitted initial state can carry an offset, a
//! season or a drift, and the model is a trend model rather than a pool's dynamics
//! ([`slow_mode_reason`]).

use crate::model::{PolyModel, Structure};
use canalid_lti::poly;
use nalgebra::DMatrix;
use num_complex::Complex64;

/// A pole and a zero that coincide within their uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cancellation {
    /// `"B/F"`, `"B/A"`, `"C/A"` or `"C/D"`: the polynomials of the zero and the pole.
    pub pair: &'static str,
    /// The pole (root of the denominator).
    pub pole: Complex64,
    /// The zero.
    pub zero: Complex64,
    /// `|pole - zero|`.
    pub distance: f64,
    /// Its standard deviation (infinite when the covariance does not determine it).
    pub std: f64,
}

impl Cancellation {
    /// A sentence for warnings.
    pub fn describe(&self) -> String {
        let c = |z: Complex64| {
            if z.im.abs() < 1e-12 {
                format!("{:.5}", z.re)
            } else {
                format!("{:.5}{:+.5}i", z.re, z.im)
            }
        };
        // B/F and B/A are the input's dynamics; C/A and C/D the noise model.
        let part = if self.pair.starts_with('C') {
            "the noise model has"
        } else {
            "the model has"
        };
        format!(
            "the pole {} and the zero {} of {} coincide within 2 sd of their difference (|p - z| = {:.3e}, sd {:.3e}): {part} an order more than the data determine",
            c(self.pole),
            c(self.zero),
            self.pair,
            self.distance,
            self.std
        )
    }
}

/// The roots of `p` (coefficients of descending powers of `z`) with their gradients with
/// respect to the coefficients `p[1..]` (the monic case) or `p[0..]`.
fn roots_with_gradients(p: &[f64], monic: bool) -> Vec<(Complex64, Vec<Complex64>)> {
    let n = p.len().saturating_sub(1);
    if n == 0 || p[0] == 0.0 {
        return Vec::new();
    }
    poly::roots(p)
        .into_iter()
        .map(|r| {
            // P'(r) = sum_i p_i (n - i) r^(n-i-1).
            let dp: Complex64 = (0..n)
                .map(|i| p[i] * (n - i) as f64 * r.powu((n - i - 1) as u32))
                .sum();
            let first = usize::from(monic);
            let grad = (first..=n).map(|k| -r.powu((n - k) as u32) / dp).collect();
            (r, grad)
        })
        .collect()
}

/// The first pole-zero pair of `m` that coincides within 2 sd ([module docs](self)), with
/// `cov` the covariance of `m.theta()`; `None` when none does or the covariance has the
/// wrong size.
pub fn cancellation(m: &PolyModel, cov: &DMatrix<f64>) -> Option<Cancellation> {
    let o = m.orders;
    let d = o.n_params();
    // A diverged estimate (non-finite coefficients) has no roots to compare: its
    // divergence is reported as such, not as a cancellation of NaNs.
    if cov.nrows() != d || cov.ncols() != d || m.theta().iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (ia, ib, ic, id, i_f) = (
        0,
        o.na,
        o.na + o.nb,
        o.na + o.nb + o.nc,
        o.na + o.nb + o.nc + o.nd,
    );
    // (zero polynomial, its theta start, monic), (pole polynomial, its start, monic), label.
    type Side<'a> = (&'a [f64], usize, bool);
    let mut pairs: Vec<(Side, Side, &'static str)> = Vec::new();
    let den_g: Side = match m.structure {
        Structure::Oe | Structure::Bj => (&m.f, i_f, true),
        _ => (&m.a, ia, true),
    };
    let label_g = if matches!(m.structure, Structure::Oe | Structure::Bj) {
        "B/F"
    } else {
        "B/A"
    };
    pairs.push(((&m.b, ib, false), den_g, label_g));
    match m.structure {
        Structure::Armax if o.nc > 0 => pairs.push(((&m.c, ic, true), (&m.a, ia, true), "C/A")),
        Structure::Bj if o.nc > 0 && o.nd > 0 => {
            pairs.push(((&m.c, ic, true), (&m.d, id, true), "C/D"))
        }
        _ => {}
    }
    for ((zp, zs, zm), (pp, ps, pm), label) in pairs {
        let zeros = roots_with_gradients(zp, zm);
        let poles = roots_with_gradients(pp, pm);
        for (pole, gp) in &poles {
            for (zero, gz) in &zeros {
                if !(pole.is_finite() && zero.is_finite()) {
                    continue;
                }
                let diff = pole - zero;
                let dist = diff.norm();
                let dir = if dist > 0.0 {
                    diff.conj() / dist
                } else {
                    Complex64::new(1.0, 0.0)
                };
                // Gradient of |p - z| over theta.
                let mut g = vec![0.0; d];
                for (k, gk) in gp.iter().enumerate() {
                    g[ps + k] += (dir * gk).re;
                }
                for (k, gk) in gz.iter().enumerate() {
                    g[zs + k] -= (dir * gk).re;
                }
                let var: f64 = (0..d)
                    .map(|i| (0..d).map(|j| g[i] * cov[(i, j)] * g[j]).sum::<f64>())
                    .sum();
                let std = if var.is_finite() && var >= 0.0 {
                    var.sqrt()
                } else {
                    f64::INFINITY
                };
                if dist < 2.0 * std || !std.is_finite() {
                    return Some(Cancellation {
                        pair: label,
                        pole: *pole,
                        zero: *zero,
                        distance: dist,
                        std,
                    });
                }
            }
        }
    }
    None
}

/// The largest `|z|^n` above which a mode is a trend over `n` samples.
pub const SLOW_MODE_LIMIT: f64 = 0.5;

/// Why `m` is a trend model over `n` estimation samples: its slowest input-output mode
/// keeps `|z|^n >= 0.5` ([`SLOW_MODE_LIMIT`]); `None` for a model whose every mode decays
/// within the record (or that is unstable, which [`PolyModel::inadmissible_reason`] says).
pub fn slow_mode_reason(m: &PolyModel, n: usize) -> Option<String> {
    let g = m.g_denominator();
    if g.len() <= 1 {
        return None;
    }
    let r = poly::max_root_modulus(&g);
    if r.is_nan() || r >= 1.0 {
        return None;
    }
    let left = r.powf(n as f64);
    (left >= SLOW_MODE_LIMIT).then(|| {
        let tau = -m.sample_time_s / r.ln();
        format!(
            "A F has a mode at |z| = {r:.5} (time constant {tau:.4e} s) that keeps {:.0} % of its amplitude over the {n} estimation samples: a trend model, whose fitted initial state plays an offset or a drift",
            100.0 * left
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Orders;

    fn oe(b: &[f64], f: &[f64]) -> PolyModel {
        let orders = Orders {
            nb: b.len(),
            nf: f.len() - 1,
            nk: 1,
            ..Orders::default()
        };
        let mut theta = b.to_vec();
        theta.extend_from_slice(&f[1..]);
        PolyModel::from_theta(Structure::Oe, orders, 60.0, &theta)
    }

    #[test]
    fn root_gradients_match_finite_differences() {
        // F = 1 - 1.5 z^-1 + 0.56 z^-2: roots 0.8 and 0.7.
        let f = [1.0, -1.5, 0.56];
        let r = roots_with_gradients(&f, true);
        let h = 1e-6;
        let nearest = |rs: &[Complex64], root: &Complex64| {
            *rs.iter()
                .min_by(|a, b| (*a - root).norm().total_cmp(&(*b - root).norm()))
                .unwrap()
        };
        for k in 1..3 {
            let (mut fp, mut fm) = (f, f);
            fp[k] += h;
            fm[k] -= h;
            let (rp, rm) = (poly::roots(&fp), poly::roots(&fm));
            for (root, grad) in &r {
                let fd = (nearest(&rp, root) - nearest(&rm, root)) / (2.0 * h);
                // A central difference errs by h^2 r'''/6: with roots 0.1 apart r''' is of
                // order 1e4, so about 1e-8; rounding adds eps/h ~ 1e-10 times 1/|p'(r)| = 10.
                // 1e-6 relative to the gradient (8 here) leaves room for both and still
                // catches a wrong sign or a factor.
                assert!(
                    (fd - grad[k - 1]).norm() < 1e-6 * (1.0 + grad[k - 1].norm()),
                    "{fd} {}",
                    grad[k - 1]
                );
            }
        }
    }

    #[test]
    fn a_cancelling_pair_is_found_and_a_distinct_one_is_not() {
        // B/F = (1 - 0.5 z^-1) / ((1 - 0.9 z^-1)(1 - 0.5 z^-1 + 0.001)) nearly cancels.
        let f = poly::mul(&[1.0, -0.9], &[1.0, -0.501]);
        let m = oe(&[1.0, -0.5], &f);
        let cov = DMatrix::<f64>::identity(4, 4) * 1e-4;
        let c = cancellation(&m, &cov).expect("cancels");
        assert_eq!(c.pair, "B/F");
        assert!((c.pole.re - 0.501).abs() < 1e-9 && (c.zero.re - 0.5).abs() < 1e-9);
        assert!(c.describe().contains("coincide"));
        // The same model with a covariance 1e6 times smaller tells them apart:
        // sd ~ 1e-5 against a distance of 1e-3.
        let tight = DMatrix::<f64>::identity(4, 4) * 1e-10;
        assert!(cancellation(&m, &tight).is_none());
        // A zero far from every pole is no cancellation at sd 1e-2.
        let m = oe(&[1.0, 0.5], &f);
        assert!(cancellation(&m, &cov).is_none());
    }

    #[test]
    fn slow_modes_are_trend_models() {
        // |z| = 0.999 over 300 samples keeps 0.74 of its amplitude; 0.98 keeps 0.2 %.
        let slow = oe(&[1.0], &[1.0, -0.999]);
        let r = slow_mode_reason(&slow, 300).expect("trend");
        assert!(r.contains("0.99900") && r.contains("74 %"), "{r}");
        assert!(slow_mode_reason(&oe(&[1.0], &[1.0, -0.98]), 300).is_none());
        // Unstable models are left to the admissibility test.
        assert!(slow_mode_reason(&oe(&[1.0], &[1.0, -1.01]), 300).is_none());
    }
}
