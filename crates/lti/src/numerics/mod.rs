//! The one-dimensional searches and the least-squares solver shared by every crate of
//! canalid: bisection on a sign change, golden-section search, the maximum of a sampled
//! function refined between its neighbours, Levenberg–Marquardt ([`lm`]), and convolution
//! of sampled signals, all at once or online inside a loop ([`convolution`]).
//!
//! ```
//! use canalid_lti::numerics::{bisect, golden_section_min, refine_grid_max};
//! // The root of x^2 - 2 in [1, 2].
//! let r = bisect(1.0, 2.0, 1e-14, &|x| x * x - 2.0);
//! assert!((r - 2f64.sqrt()).abs() < 1e-13);
//! // The minimum of (x - 0.3)^2 on [0, 1].
//! let (x, _) = golden_section_min(0.0, 1.0, 1e-10, 200, |x| Ok::<_, ()>((x - 0.3).powi(2)))
//!     .unwrap();
//! assert!((x - 0.3).abs() < 1e-9);
//! // The peak of a resonance sampled on a coarse grid, refined.
//! let f = |w: f64| 1.0 / ((1.0 - w * w).powi(2) + (0.2 * w).powi(2)).sqrt();
//! let grid: Vec<f64> = (1..40).map(|k| 0.05 * k as f64).collect();
//! let (w, peak) = refine_grid_max(&grid, &f, 1e-12);
//! // |H| peaks at w = sqrt(1 - 2 zeta^2) with zeta = 0.1 (peak 1/(2 zeta sqrt(1 - zeta^2))).
//! assert!((w - (1.0f64 - 0.02).sqrt()).abs() < 1e-6);
//! assert!((peak - 1.0 / (0.2 * (1.0f64 - 0.01).sqrt())).abs() < 1e-10);
//! ```

pub mod convolution;
pub mod lm;

pub use lm::{levenberg_marquardt, LmResult, LmStop};

/// The golden ratio's conjugate `(sqrt 5 - 1)/2`, the shrink factor of golden section.
const GOLDEN: f64 = 0.618_033_988_749_894_9;

/// The point in `[a, b]` where `f` changes sign, by bisection until the bracket is at most
/// `rel_tol` times its midpoint wide (at most 200 halvings); `f(a)` and `f(b)` should have
/// opposite signs (otherwise the end on the side of `f(a)`'s sign moves to `b`).
pub fn bisect(mut a: f64, mut b: f64, rel_tol: f64, f: &dyn Fn(f64) -> f64) -> f64 {
    let fa0 = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (b - a).abs() <= rel_tol * m.abs() {
            break;
        }
        if (f(m) > 0.0) == (fa0 > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// Golden-section search for a minimum of a unimodal `f` on `[a, b]` (Kiefer, *Proc. AMS*
/// 4(3), 1953): one evaluation per step, the bracket shrinking by `0.618` until it is at most
/// `tol` wide or after `max_steps` steps. Returns the best point evaluated and its value.
/// The first error of `f` stops the search and is returned.
pub fn golden_section_min<E>(
    a: f64,
    b: f64,
    tol: f64,
    max_steps: usize,
    mut f: impl FnMut(f64) -> Result<f64, E>,
) -> Result<(f64, f64), E> {
    let (mut a, mut b) = (a.min(b), a.max(b));
    let mut c = b - GOLDEN * (b - a);
    let mut d = a + GOLDEN * (b - a);
    let mut fc = f(c)?;
    let mut fd = f(d)?;
    let mut best = if fd < fc { (d, fd) } else { (c, fc) };
    for _ in 0..max_steps {
        if b - a <= tol {
            break;
        }
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - GOLDEN * (b - a);
            fc = f(c)?;
            if fc < best.1 {
                best = (c, fc);
            }
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + GOLDEN * (b - a);
            fd = f(d)?;
            if fd < best.1 {
                best = (d, fd);
            }
        }
    }
    Ok(best)
}

/// The largest of `f` over the sorted `grid`, refined by golden section between the grid
/// point of the largest value and its two neighbours, to a bracket `rel_tol` times its
/// position wide: `(x, f(x))`, never below the grid's largest value (the grid point is
/// kept when the refinement does not beat it, e.g. a maximum at an end of the grid).
/// NaN values are ignored; an empty grid or one of NaN values gives `(NaN, NaN)`.
pub fn refine_grid_max(grid: &[f64], f: &dyn Fn(f64) -> f64, rel_tol: f64) -> (f64, f64) {
    let (mut kb, mut best) = (usize::MAX, f64::NEG_INFINITY);
    for (k, &x) in grid.iter().enumerate() {
        let v = f(x);
        if v > best {
            best = v;
            kb = k;
        }
    }
    if kb == usize::MAX {
        return (f64::NAN, f64::NAN);
    }
    refine_max_at(grid, kb, best, f, rel_tol)
}

/// [`refine_grid_max`] when the largest grid value `best = f(grid[kb])` is already known.
pub fn refine_max_at(
    grid: &[f64],
    kb: usize,
    best: f64,
    f: &dyn Fn(f64) -> f64,
    rel_tol: f64,
) -> (f64, f64) {
    let a = grid[kb.saturating_sub(1)];
    let b = grid[(kb + 1).min(grid.len() - 1)];
    let tol = rel_tol * a.abs().max(b.abs());
    let Ok((x, neg)) = golden_section_min(a, b, tol, 200, |x| {
        let v = f(x);
        Ok::<_, std::convert::Infallible>(if v.is_nan() { f64::INFINITY } else { -v })
    });
    if -neg > best {
        (x, -neg)
    } else {
        (grid[kb], best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_stops_at_the_relative_width() {
        // cos has its root at pi/2 in [1, 2]; 1e-12 relative gives about 1.6e-12 absolute.
        let r = bisect(1.0, 2.0, 1e-12, &f64::cos);
        assert!((r - std::f64::consts::FRAC_PI_2).abs() < 2e-12);
        // A decreasing function: the sign of f(a) decides which end moves.
        let r = bisect(0.0, 3.0, 1e-14, &|x| 1.0 - x);
        assert!((r - 1.0).abs() < 1e-13);
    }

    #[test]
    fn golden_section_shrinks_by_the_golden_ratio_and_stops_on_errors() {
        let mut calls = 0;
        let (x, v) = golden_section_min(0.0, 4.0, 1e-9, 500, |x| {
            calls += 1;
            Ok::<_, ()>((x - 1.0).powi(2) + 2.0)
        })
        .unwrap();
        assert!((x - 1.0).abs() < 1e-8 && (v - 2.0).abs() < 1e-15);
        // 4 * 0.618^n <= 1e-9 after n = 46 steps: 2 + 46 evaluations.
        assert_eq!(calls, 48);
        let e = golden_section_min(
            0.0,
            1.0,
            1e-9,
            500,
            |x| if x > 0.5 { Err(x) } else { Ok(x) },
        );
        assert!(e.is_err());
    }

    #[test]
    fn a_maximum_at_the_grid_end_is_kept() {
        let grid = [0.0, 1.0, 2.0];
        // The refinement in [1, 2] cannot beat f(2) = 2: the grid point itself.
        let (x, v) = refine_grid_max(&grid, &|x| x, 1e-12);
        assert_eq!((x, v), (2.0, 2.0));
        let (x, v) = refine_grid_max(&[], &|x| x, 1e-12);
        assert!(x.is_nan() && v.is_nan());
        // NaN below 0.5 is no maximum: the refinement walks to the edge of the defined part.
        let (x, v) = refine_grid_max(&grid, &|x| if x < 0.5 { f64::NAN } else { -x }, 1e-12);
        assert!((0.5..0.5 + 1e-9).contains(&x) && v == -x, "{x} {v}");
    }
}
