//! # canalid-lti — linear time-invariant building blocks
//!
//! Polynomials in the delay operator `q^-1`, discrete filtering and root finding: the
//! arithmetic under every identified canal-pool model of canalid.
//!
//! A polynomial is a coefficient slice in increasing powers of `q^-1`:
//! `[p0, p1, p2]` is `p0 + p1 q^-1 + p2 q^-2`. Its roots are the roots in `z` of
//! `p0 z^n + p1 z^(n-1) + ... + pn`, so a filter `1/A(q)` is stable when every root of `A`
//! lies strictly inside the unit circle.
//!
//! ```
//! use canalid_lti::{filter, poly};
//! // y(t) = 0.5 y(t-1) + u(t): the impulse response is 0.5^t.
//! let a = [1.0, -0.5];
//! let mut y = vec![0.0; 4];
//! filter(&[1.0], &a, &[1.0, 0.0, 0.0, 0.0], &mut y);
//! assert_eq!(y, vec![1.0, 0.5, 0.25, 0.125]);
//! assert!(poly::is_stable(&a));
//! let r = poly::roots(&[1.0, -1.5, 0.56]); // (z - 0.8)(z - 0.7)
//! let mut re: Vec<f64> = r.iter().map(|z| z.re).collect();
//! re.sort_by(f64::total_cmp);
//! assert!((re[0] - 0.7).abs() < 1e-12 && (re[1] - 0.8).abs() < 1e-12);
//! ```
#![deny(missing_docs)]
// Index loops mirror the difference equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod continuous;
pub mod numerics;
pub mod poly;

pub use num_complex::Complex64;

/// Filters `x` through `B(q)/A(q)` from rest (zero initial conditions), writing into `y`.
///
/// `y(t) = ( sum_j b_j x(t-j) - sum_{i>=1} a_i y(t-i) ) / a_0`.
///
/// # Panics
/// If `a` is empty, `a[0] == 0`, or `y` and `x` differ in length (programming errors).
pub fn filter(b: &[f64], a: &[f64], x: &[f64], y: &mut [f64]) {
    assert!(
        !a.is_empty() && a[0] != 0.0,
        "filter: a[0] must be non-zero"
    );
    assert_eq!(x.len(), y.len(), "filter: input and output lengths differ");
    let inv_a0 = 1.0 / a[0];
    let n = x.len();
    for t in 0..n {
        let mut acc = 0.0;
        let jb = b.len().min(t + 1);
        for (j, bj) in b[..jb].iter().enumerate() {
            acc += bj * x[t - j];
        }
        let ia = a.len().min(t + 1);
        for (i, ai) in a[..ia].iter().enumerate().skip(1) {
            acc -= ai * y[t - i];
        }
        y[t] = acc * inv_a0;
    }
}

/// Like [`filter`] but returns a new vector.
pub fn filtered(b: &[f64], a: &[f64], x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    filter(b, a, x, &mut y);
    y
}

/// Delays `x` by `d` samples with zero fill: `y(t) = x(t-d)`.
pub fn delayed(x: &[f64], d: usize) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    if d < x.len() {
        y[d..].copy_from_slice(&x[..x.len() - d]);
    }
    y
}

/// The first `n` samples of the impulse response of `B(q)/A(q)`.
pub fn impulse_response(b: &[f64], a: &[f64], n: usize) -> Vec<f64> {
    let mut x = vec![0.0; n];
    if n > 0 {
        x[0] = 1.0;
    }
    filtered(b, a, &x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_matches_closed_form_second_order() {
        // 1/((1-0.9q^-1)(1-0.5q^-1)): impulse response (0.9^(t+1) - 0.5^(t+1))/0.4.
        let a = poly::mul(&[1.0, -0.9], &[1.0, -0.5]);
        let h = impulse_response(&[1.0], &a, 50);
        for (t, ht) in h.iter().enumerate() {
            let exact = (0.9f64.powi(t as i32 + 1) - 0.5f64.powi(t as i32 + 1)) / 0.4;
            assert!((ht - exact).abs() < 1e-12, "t={t}");
        }
    }

    #[test]
    fn filter_fir_and_non_monic() {
        let y = filtered(&[2.0, 4.0], &[2.0], &[1.0, 1.0, 1.0]);
        assert_eq!(y, vec![1.0, 3.0, 3.0]);
    }

    #[test]
    fn delay_shifts() {
        assert_eq!(delayed(&[1.0, 2.0, 3.0], 1), vec![0.0, 1.0, 2.0]);
        assert_eq!(delayed(&[1.0, 2.0], 5), vec![0.0, 0.0]);
    }
}
