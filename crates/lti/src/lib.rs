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
    let monic = a[0] == 1.0;
    let n = x.len();
    let (nb, na) = (b.len(), a.len());
    // The first samples, where some taps reach before t = 0.
    let warm = nb.max(na).saturating_sub(1).min(n);
    for t in 0..warm {
        let mut acc = 0.0;
        let jb = nb.min(t + 1);
        for (j, bj) in b[..jb].iter().enumerate() {
            acc += bj * x[t - j];
        }
        let ia = na.min(t + 1);
        for i in (1..ia).rev() {
            acc -= a[i] * y[t - i];
        }
        y[t] = if monic { acc } else { acc * inv_a0 };
    }
    // Every tap in range: no bounds to take, and the feedback taps summed from the oldest
    // output to `y(t-1)`, so that the chain from one output to the next (the recursion's
    // latency, which bounds its speed) is one multiply and one subtract (and no scaling by
    // `1/a_0` for a monic `A`, the usual case). Short monic filters (the estimators' own)
    // keep their taps and past outputs in registers.
    if monic && warm < n {
        macro_rules! fixed {
            ($($nb:literal, $na:literal);*) => {
                match (nb, na) {
                    $(($nb, $na) => {
                        let bb: [f64; $nb] = b.try_into().expect("nb taps");
                        let aa: [f64; $na] = a.try_into().expect("na taps");
                        return filter_fixed(&bb, &aa, x, y, warm);
                    })*
                    _ => {}
                }
            };
        }
        fixed!(1, 1; 1, 2; 1, 3; 1, 4; 2, 1; 2, 2; 2, 3; 2, 4;
               3, 1; 3, 2; 3, 3; 3, 4; 4, 1; 4, 2; 4, 3; 4, 4);
    }
    for t in warm..n {
        let mut acc = 0.0;
        for (bj, xv) in b.iter().zip(x[t + 1 - nb..=t].iter().rev()) {
            acc += bj * xv;
        }
        let (done, rest) = y.split_at_mut(t);
        // past[k] = y(t - (na - 1) + k), so y(t - i) = past[na - 1 - i].
        let past = &done[t + 1 - na..];
        for (ai, yv) in a[1..].iter().rev().zip(past) {
            acc -= ai * yv;
        }
        rest[0] = if monic { acc } else { acc * inv_a0 };
    }
}

/// The steady part of [`filter`] (`t >= warm`, every tap in range) for a monic `A` of `NA`
/// coefficients and `NB` numerator taps known at compile time: the same sums in the same
/// order, with the last `NA - 1` outputs carried in a small array (registers).
fn filter_fixed<const NB: usize, const NA: usize>(
    b: &[f64; NB],
    a: &[f64; NA],
    x: &[f64],
    y: &mut [f64],
    warm: usize,
) {
    // past[k] = y(t - (NA - 1) + k), k = 0..NA-1 (oldest first), as in the general loop.
    let mut past = [0.0; NA];
    for k in 0..NA.saturating_sub(1) {
        past[k] = y[warm + k + 1 - NA];
    }
    for t in warm..x.len() {
        let xs = &x[t + 1 - NB..=t];
        let mut acc = 0.0;
        for j in 0..NB {
            acc += b[j] * xs[NB - 1 - j];
        }
        for k in 0..NA - 1 {
            acc -= a[NA - 1 - k] * past[k];
        }
        y[t] = acc;
        if NA > 1 {
            past.copy_within(1..NA - 1, 0);
            past[NA - 2] = acc;
        }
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
    fn filter_equals_the_difference_equation_for_every_shape() {
        // The steady-state loop (taps in range) and the warm-up against the difference
        // equation written out, for B and A longer and shorter than each other and than the
        // signal, monic or not. A stable A (poles 0.9, -0.5, 0.3 scaled): the sums stay
        // bounded, and the two differ only by the order of the additions (1e-13).
        let x: Vec<f64> = (0..50).map(|k| ((k * 7919) % 13) as f64 - 6.0).collect();
        let a3 = [1.0, -0.7, -0.42, 0.135];
        for b in [
            &[0.5][..],
            &[0.0, 1.0, -0.3],
            &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        ] {
            for (a, a0) in [
                (&a3[..1], 1.0),
                (&a3[..2], 1.0),
                (&a3[..], 1.0),
                (&a3[..], 2.5),
            ] {
                let a: Vec<f64> = a.iter().map(|v| v * a0).collect();
                for n in [0usize, 1, 2, 5, 50] {
                    let y = filtered(b, &a, &x[..n]);
                    let mut r = vec![0.0; n];
                    for t in 0..n {
                        let mut acc = 0.0;
                        for (j, bj) in b.iter().enumerate().filter(|(j, _)| *j <= t) {
                            acc += bj * x[t - j];
                        }
                        for (i, ai) in a.iter().enumerate().skip(1).filter(|(i, _)| *i <= t) {
                            acc -= ai * r[t - i];
                        }
                        r[t] = acc / a[0];
                    }
                    for t in 0..n {
                        assert!((y[t] - r[t]).abs() <= 1e-13 * (1.0 + r[t].abs()), "{t}");
                    }
                }
            }
        }
    }

    #[test]
    fn delay_shifts() {
        assert_eq!(delayed(&[1.0, 2.0, 3.0], 1), vec![0.0, 1.0, 2.0]);
        assert_eq!(delayed(&[1.0, 2.0], 5), vec![0.0, 0.0]);
    }
}
