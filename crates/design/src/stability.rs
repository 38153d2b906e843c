//! Closed-loop stability of `L(s) = N(s)/D(s) e^{-tau s}` under unity negative feedback, by
//! the argument principle on the exact frequency response (no Padé).
//!
//! # Method
//!
//! The closed-loop poles are the zeros of `1 + L(s)` in `Re s > 0` (principal branch for
//! fractional powers). With `P` the zeros of `D` in `Re s > 0`, `m` the order of the pole of
//! `L` at the origin (`D = s^m D~`, `D~(0) != 0`) and the contour up the imaginary axis,
//! around the origin on a small half-circle to the right and back on a large half-circle
//! (where `1 + L -> 1` for a strictly proper `L`), the count of closed-loop poles is
//!
//! ```text
//! Z = P - Delta/pi + m/2,     Delta = arg(1 + L(jw)) |_{w = eps}^{w -> inf}   (unwrapped),
//! P = q/2 - arg D~(jw) |_{w = 0}^{w -> inf} / pi,    q = deg D~ (highest exponent),
//! ```
//!
//! the conjugate symmetry `L(-jw) = conj L(jw)` giving the negative half of the axis. The
//! arguments are unwrapped on a logarithmic grid from `1e-9` to `1e9` rad/s, refined by
//! bisection wherever two neighbours differ by more than 0.5 rad (a neighbour pair where
//! `|L| < 0.5` at both ends needs no refinement: `1 + L` then stays in `Re > 0`). `Z` must come
//! out within 0.2 of a whole number; otherwise (a closed-loop pole on or very near the
//! imaginary axis) the result is [`DesignError::Undecided`].
//!
//! **Poles of `L` on the imaginary axis** other than the origin (integer orders: the roots of
//! `D` with `|Re| <= 1e-7 |s|`, [`imaginary_axis_poles`]) are passed on the right, as the
//! origin is: the whole contour is moved to `Re s = eps`, `eps = 1e-9` times the smallest
//! nonzero root modulus of `D` ([`indentation`]), `m` is then 0 (the origin lies left of the
//! contour too) and the count starts at the real point `s = eps`. Those poles count as not
//! in the right half-plane (the convention of Åström & Murray, *Feedback Systems*, sec. 9.2);
//! a closed-loop pole with `0 < Re s < eps` would be missed.
//!
//! **A loop that does not roll off.** When `L` is biproper, `L(s) -> c` (the ratio of the
//! leading coefficients) on the large half-circle, which adds no turn as long as `1 + c != 0`,
//! and the count ends on the branch of `arg(1 + c)` (0 or `pi`) nearest the followed phase.
//! With a delay, `1 + c e^{-jw tau}` keeps turning at high frequency: for `|c| < 1` it never
//! encircles the origin, so the count stops at the first decade `w_e` beyond which
//! `|L(jw) e^{jw tau} - c| <= (1 - |c|)/4` at every decade point up to `1e9` rad/s (then
//! `|L| < 1` beyond, no more encirclement) and ends on the branch of 0 nearest the phase
//! there. For `|c| >= 1` with a delay the loop is neutral with a chain of closed-loop poles
//! tending to `Re s = ln|c|/tau >= 0` (Hale & Verduyn Lunel, *Introduction to Functional
//! Differential Equations*, sec. 9.1): [`DesignError::Undecided`].

use crate::DesignError;
use canalid_lti::continuous::{FracPoly, QuasiPoly, Tf};
use num_complex::Complex64;
use std::f64::consts::PI;

const W_LO: f64 = 1e-9;
const W_HI: f64 = 1e9;
const PER_DECADE: usize = 40;
const MAX_STEP: f64 = 0.5;
const MAX_DEPTH: u32 = 60;

fn wrap(x: f64) -> f64 {
    x - 2.0 * PI * ((x + PI) / (2.0 * PI)).floor()
}

/// The unwrapped increase of `arg f(jw)` from `w_lo` to `w_hi`; `small(f(w))` says that no
/// refinement is needed near `w`. `None` when a bisection cannot resolve the phase.
pub(crate) fn arg_increase(
    f: &dyn Fn(f64) -> Complex64,
    small: &dyn Fn(Complex64) -> bool,
    w_lo: f64,
    w_hi: f64,
) -> Option<f64> {
    let decades = (w_hi / w_lo).log10();
    let n = (decades * PER_DECADE as f64).ceil() as usize;
    // Each grid value once (a segment's ends are its neighbours' ends too), the grid by a
    // constant ratio (one `powf`, not one per point) ending exactly at `w_hi`.
    let ratio = (w_hi / w_lo).powf(1.0 / n as f64);
    let mut w = w_lo;
    let vals: Vec<(f64, Complex64)> = (0..=n)
        .map(|k| {
            let wk = if k == n { w_hi } else { w };
            w *= ratio;
            (wk, f(wk))
        })
        .collect();
    let mut total = 0.0;
    let mut budget = MAX_BISECTIONS;
    for p in vals.windows(2) {
        total += segment(f, small, p[0].0, p[1].0, p[0].1, p[1].1, 0, &mut budget)?;
    }
    Some(total)
}

/// The most bisections one phase count makes: the phase of a long delay on a loop that stays
/// large at high frequency winds without bound, and the count is then undecided rather than
/// computed for hours.
const MAX_BISECTIONS: usize = 2_000_000;

#[allow(clippy::too_many_arguments)]
fn segment(
    f: &dyn Fn(f64) -> Complex64,
    small: &dyn Fn(Complex64) -> bool,
    a: f64,
    b: f64,
    fa: Complex64,
    fb: Complex64,
    depth: u32,
    budget: &mut usize,
) -> Option<f64> {
    // arg(fb/fa) in (-pi, pi]: the wrapped difference of the two phases with one atan2
    // (both phases where the product under- or overflows).
    let p = fb * fa.conj();
    let d = if p.norm_sqr().is_normal() {
        p.arg()
    } else {
        wrap(fb.arg() - fa.arg())
    };
    if d.abs() <= MAX_STEP || (small(fa) && small(fb)) {
        return Some(d);
    }
    if depth >= MAX_DEPTH || fa.norm_sqr() == 0.0 || fb.norm_sqr() == 0.0 || *budget == 0 {
        return None;
    }
    *budget -= 1;
    let m = (a * b).sqrt();
    let fm = f(m);
    Some(
        segment(f, small, a, m, fa, fm, depth + 1, budget)?
            + segment(f, small, m, b, fm, fb, depth + 1, budget)?,
    )
}

/// The coefficients of an integer-order polynomial in decreasing powers (`None` for a
/// fractional one or a negative power).
fn coefficients_desc(p: &FracPoly) -> Option<Vec<f64>> {
    if !p.is_integer() {
        return None;
    }
    let n = p.leading()?.power.round();
    if n < 0.0 || p.lowest()?.power.round() < 0.0 {
        return None;
    }
    let n = n as usize;
    let mut c = vec![0.0; n + 1];
    for t in p.terms() {
        c[n - t.power.round() as usize] += t.coef;
    }
    Some(c)
}

/// The roots of an integer-order polynomial (`None` when fractional).
pub(crate) fn poly_roots(p: &FracPoly) -> Option<Vec<Complex64>> {
    coefficients_desc(p).map(|c| canalid_lti::poly::roots(&c))
}

/// The frequencies `w0 > 0` of the poles of `l` on the imaginary axis other than the origin:
/// the roots `s` of an integer-order `D` with `Im s > 0` and `|Re s| <= 1e-7 |s|`, increasing.
/// Empty for a fractional `D` (whose axis zeros are not searched).
pub fn imaginary_axis_poles(l: &Tf) -> Vec<f64> {
    den_axis_zeros(&l.den)
}

fn den_axis_zeros(den: &FracPoly) -> Vec<f64> {
    let Some(r) = poly_roots(den) else {
        return Vec::new();
    };
    let mut w: Vec<f64> = r
        .iter()
        .filter(|z| z.norm() > 0.0 && z.im > 0.0 && z.re.abs() <= 1e-7 * z.norm())
        .map(|z| z.im)
        .collect();
    w.sort_by(f64::total_cmp);
    w.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs());
    w
}

/// The shift `eps` of the contour past the poles on the imaginary axis (module docs): `1e-9`
/// times the smallest nonzero root modulus of `D`, 0 without such poles.
pub fn indentation(l: &Tf) -> f64 {
    den_indentation(&l.den)
}

fn den_indentation(den: &FracPoly) -> f64 {
    if den_axis_zeros(den).is_empty() {
        return 0.0;
    }
    let r = poly_roots(den).unwrap_or_default();
    let m = r
        .iter()
        .map(|z| z.norm())
        .filter(|&x| x > 0.0)
        .fold(f64::INFINITY, f64::min);
    1e-9 * m
}

/// `L(s) -> c` for large `s`: the ratio of the leading coefficients of a biproper `l`, 0 for a
/// strictly proper one (`NaN` for an improper one).
pub fn high_frequency_limit(l: &Tf) -> f64 {
    match l.high_frequency_excess() {
        None => 0.0,
        Some(x) if x < -1e-12 => 0.0,
        Some(x) if x.abs() <= 1e-12 => {
            let (n, d) = (l.num.leading(), l.den.leading());
            match (n, d) {
                (Some(n), Some(d)) => n.coef / d.coef,
                _ => 0.0,
            }
        }
        Some(_) => f64::NAN,
    }
}

/// The number of zeros of a (fractional) polynomial `D` with `Re s > 0` on the principal
/// sheet, not counting a zero at the origin nor (integer orders) on the imaginary axis (see
/// the module docs).
pub fn rhp_zeros(den: &FracPoly) -> Result<i64, DesignError> {
    rhp_zeros_shifted(den, den_indentation(den))
}

/// The zeros of `D` with `Re s > eps` (the contour `Re s = eps`; `eps = 0` the axis itself,
/// the origin not counted).
fn rhp_zeros_shifted(den: &FracPoly, eps: f64) -> Result<i64, DesignError> {
    let low = den.lowest().map(|t| t.power).unwrap_or(0.0);
    let reduced = den.shift(-low);
    let top = match reduced.leading() {
        Some(t) => t,
        None => {
            return Err(DesignError::Undecided {
                reason: "the denominator is zero".into(),
            })
        }
    };
    let q = top.power;
    if q == 0.0 {
        return Ok(0);
    }
    let at = |w: f64| {
        if eps > 0.0 {
            reduced.eval(Complex64::new(eps, w))
        } else {
            reduced.eval_jw(w)
        }
    };
    let w_lo = if eps > 0.0 {
        W_LO.min(1e-3 * eps)
    } else {
        W_LO
    };
    let inc = arg_increase(&at, &|_| false, w_lo, W_HI).ok_or_else(|| DesignError::Undecided {
        reason: "a zero of the denominator lies on the imaginary axis".into(),
    })?;
    // Corrections from the end points of the grid to w = 0 and w = inf.
    let start = at(w_lo).arg();
    let exact_start = if eps > 0.0 {
        if reduced.eval(Complex64::new(eps, 0.0)).re < 0.0 {
            PI
        } else {
            0.0
        }
    } else {
        let c0 = reduced.lowest().map(|t| t.coef).unwrap_or(1.0);
        if c0 < 0.0 {
            PI
        } else {
            0.0
        }
    };
    let end = start + inc;
    let asym = if top.coef < 0.0 { PI } else { 0.0 } + q * PI / 2.0;
    let exact_end = asym + 2.0 * PI * ((end - asym) / (2.0 * PI)).round();
    let exact_start = exact_start + 2.0 * PI * ((start - exact_start) / (2.0 * PI)).round();
    let delta = exact_end - exact_start;
    let z = q / 2.0 - delta / PI;
    let r = z.round();
    if (z - r).abs() > 0.2 {
        return Err(DesignError::Undecided {
            reason: format!("the count of right-half-plane poles of the loop came out as {z:.3}"),
        });
    }
    Ok(r as i64)
}

/// The number of closed-loop poles with `Re s > 0` of the unity-feedback loop around `l`.
pub fn closed_loop_rhp_poles(l: &Tf) -> Result<i64, DesignError> {
    let eps = indentation(l);
    let p = rhp_zeros_shifted(&l.den, eps)?;
    if l.num.is_zero() {
        return Ok(p);
    }
    let m = if eps > 0.0 {
        0.0
    } else {
        match (l.num.lowest(), l.den.lowest()) {
            (Some(n), Some(d)) => (d.power - n.power).max(0.0),
            _ => 0.0,
        }
    };
    let c = high_frequency_limit(l);
    if !c.is_finite() {
        return Err(DesignError::Undecided {
            reason: "the loop is improper (L(s) grows without bound at high frequency)".into(),
        });
    }
    let rational = l.without_delay();
    let at = |w: f64| {
        if eps > 0.0 {
            l.eval(Complex64::new(eps, w))
        } else {
            l.eval_jw(w)
        }
    };
    let mut w_end = W_HI;
    if l.delay > 0.0 && c != 0.0 {
        if c.abs() >= 1.0 {
            return Err(DesignError::Undecided {
                reason: format!(
                    "|L(jw)| tends to {:.4} >= 1 at high frequency with a delay: a neutral loop with a chain of closed-loop poles towards Re s = {:.4e} >= 0",
                    c.abs(),
                    c.abs().ln() / l.delay
                ),
            });
        }
        // The first decade from which the rational part stays within (1 - |c|)/4 of c.
        let tol = 0.25 * (1.0 - c.abs());
        let mut w = W_HI;
        while w > 10.0 * W_LO && (rational.eval_jw(w / 10.0) - c).norm() <= tol {
            w /= 10.0;
        }
        w_end = w;
    } else if c == 0.0 {
        let hi = l.eval_jw(W_HI).norm();
        if hi >= 0.9 {
            return Err(DesignError::Undecided {
                reason: format!(
                    "|L(jw)| = {hi:.3} at w = 1e9 rad/s: the open loop must roll off below 0.9"
                ),
            });
        }
    } else if (1.0 + c).abs() <= 1e-12 {
        return Err(DesignError::Undecided {
            reason: "1 + L(s) tends to 0 at high frequency (L -> -1): the closed loop is improper"
                .into(),
        });
    }
    let one = Complex64::new(1.0, 0.0);
    let f = |w: f64| one + at(w);
    // |L| < 0.5, read from the value f = 1 + L already computed.
    let small = |v: Complex64| (v - one).norm_sqr() < 0.25;
    let w_lo = if eps > 0.0 {
        W_LO.min(1e-3 * eps)
    } else {
        W_LO
    };
    let mut delta = arg_increase(&f, &small, w_lo, w_end).ok_or_else(|| DesignError::Undecided {
        reason: "1 + L(jw) passes through zero (a closed-loop pole on the imaginary axis), or its phase winds too fast to follow (a long delay on a loop that does not roll off)".into(),
    })?;
    // The end on the branch of arg(1 + c) (0 with a delay: |c| < 1 there) nearest the phase
    // followed; the start, on the shifted contour, from the real point s = eps.
    let target_end = if l.delay == 0.0 && 1.0 + c < 0.0 {
        PI
    } else {
        0.0
    };
    delta += wrap(target_end - f(w_end).arg());
    if eps > 0.0 {
        let f0 = one + l.eval(Complex64::new(eps, 0.0));
        delta += wrap(f(w_lo).arg() - f0.arg());
    }
    let z = p as f64 - delta / PI + m / 2.0;
    let r = z.round();
    if (z - r).abs() > 0.2 {
        return Err(DesignError::Undecided {
            reason: format!(
                "the Nyquist count of closed-loop poles came out as {z:.3} (a pole near the imaginary axis?)"
            ),
        });
    }
    Ok(r as i64)
}

/// `Ok(())` when the unity-feedback loop around `l` is stable, [`DesignError::Unstable`]
/// otherwise.
pub fn check_stable(l: &Tf) -> Result<(), DesignError> {
    match closed_loop_rhp_poles(l)? {
        0 => Ok(()),
        n => Err(DesignError::Unstable { rhp_poles: n }),
    }
}

/// The number of zeros with `Re s > 0` (principal sheet, the origin not counted) of a
/// quasi-polynomial `P(s) = sum_i c_i s^{q_i} e^{-tau_i s}`: the poles of an
/// interconnection of delayed blocks ([`crate::interconnect`]).
///
/// # Method
///
/// `P` is divided by `s^{q_min} e^{-tau_min s}` (neither has zeros in `Re s > 0`). If the
/// highest power `q` of `s` then appears only in the delay-free term `c_0 s^q` (*retarded*),
/// `P(s)/(c_0 s^q) -> 1` uniformly on the right half of a large circle (every other term is
/// bounded there by a lower power, `|e^{-tau s}| <= 1`), and the argument principle gives,
/// as for a polynomial, `Z = q/2 - Delta/pi` with `Delta` the increase of `arg P(jw)` from
/// `w = 0` to `w -> inf`. The same holds when the top power also appears with delays but
/// the sum of those coefficients is below `0.9 |c_0|` (a formally stable neutral
/// quasi-polynomial: `P/(c_0 s^q)` then stays in the disc of radius 0.9 around 1 on the
/// large circle). Any other neutral or advanced quasi-polynomial has chains of zeros that
/// approach or cross the axis: [`DesignError::Undecided`].
///
/// The phase is unwrapped on a logarithmic grid from `1e-9` to `1e9` rad/s as in
/// [`closed_loop_rhp_poles`], with each interval bisected while the phase moves by more
/// than 0.5 rad, and also while the delayed terms are not dominated by the principal one
/// and the interval is longer than `1/tau_max` (so that no full turn of `e^{-jw tau}` can
/// hide between two samples).
pub fn quasi_rhp_zeros(p: &QuasiPoly) -> Result<i64, DesignError> {
    let (Some(low), Some(d0)) = (p.min_power(), p.min_delay()) else {
        return Err(DesignError::Undecided {
            reason: "the denominator is zero".into(),
        });
    };
    let r = p.shift(-low, -d0);
    let q = r.max_power().unwrap_or(0.0);
    let top: Vec<_> = r
        .terms()
        .iter()
        .filter(|t| (t.power - q).abs() < 1e-12)
        .copied()
        .collect();
    let principal = top.iter().find(|t| t.delay == 0.0).copied();
    let Some(c0) = principal else {
        return Err(DesignError::Undecided {
            reason: "the highest power of s in the characteristic quasi-polynomial carries a \
                delay (advanced type): its zeros are not confined to a left half-plane"
                .into(),
        });
    };
    let others: f64 = top
        .iter()
        .filter(|t| t.delay != 0.0)
        .map(|t| t.coef.abs())
        .sum();
    if others >= 0.9 * c0.coef.abs() {
        return Err(DesignError::Undecided {
            reason: format!(
                "the characteristic quasi-polynomial is neutral with delayed top-power terms of \
                 total size {:.3} against {:.3} for the principal one (>= 0.9): a chain of poles \
                 approaches the imaginary axis; make the loop strictly proper",
                others,
                c0.coef.abs()
            ),
        });
    }
    if q == 0.0 {
        // Only constants: r is c0 plus delayed constants smaller than 0.9 |c0|, never zero.
        return Ok(0);
    }
    let tau_max = r.terms().iter().map(|t| t.delay).fold(0.0, f64::max);
    let f = |w: f64| r.eval_jw(w);
    let lead = |w: f64| Complex64::from_polar(c0.coef * w.powf(q), q * PI / 2.0);
    let dominated = |w: f64| (f(w) / lead(w) - 1.0).norm() < 0.5;
    let start_value: f64 = r
        .terms()
        .iter()
        .filter(|t| t.power == 0.0)
        .map(|t| t.coef)
        .sum();
    let scale: f64 = r
        .terms()
        .iter()
        .filter(|t| t.power == 0.0)
        .map(|t| t.coef.abs())
        .sum();
    if start_value.abs() <= 1e-12 * scale || scale == 0.0 {
        return Err(DesignError::Undecided {
            reason: "the characteristic quasi-polynomial vanishes at s = 0 beyond the factored \
                power of s (terms with different delays cancel there)"
                .into(),
        });
    }
    let inc =
        quasi_arg_increase(&f, &dominated, tau_max).ok_or_else(|| DesignError::Undecided {
            reason: "a pole lies on or very near the imaginary axis".into(),
        })?;
    let start = f(W_LO).arg();
    let exact_start = if start_value < 0.0 { PI } else { 0.0 };
    let exact_start = exact_start + 2.0 * PI * ((start - exact_start) / (2.0 * PI)).round();
    let end = start + inc;
    let asym = if c0.coef < 0.0 { PI } else { 0.0 } + q * PI / 2.0;
    let exact_end = asym + 2.0 * PI * ((end - asym) / (2.0 * PI)).round();
    let z = q / 2.0 - (exact_end - exact_start) / PI;
    let rz = z.round();
    if (z - rz).abs() > 0.2 {
        return Err(DesignError::Undecided {
            reason: format!("the count of right-half-plane poles came out as {z:.3}"),
        });
    }
    Ok(rz as i64)
}

fn quasi_arg_increase(
    f: &dyn Fn(f64) -> Complex64,
    dominated: &dyn Fn(f64) -> bool,
    tau_max: f64,
) -> Option<f64> {
    let decades = (W_HI / W_LO).log10();
    let n = (decades * PER_DECADE as f64).ceil() as usize;
    let grid: Vec<f64> = (0..=n)
        .map(|k| W_LO * (W_HI / W_LO).powf(k as f64 / n as f64))
        .collect();
    let mut total = 0.0;
    let mut budget = 2_000_000usize;
    for p in grid.windows(2) {
        total += quasi_segment(
            f,
            dominated,
            tau_max,
            p[0],
            p[1],
            f(p[0]),
            f(p[1]),
            0,
            &mut budget,
        )?;
    }
    Some(total)
}

#[allow(clippy::too_many_arguments)]
fn quasi_segment(
    f: &dyn Fn(f64) -> Complex64,
    dominated: &dyn Fn(f64) -> bool,
    tau_max: f64,
    a: f64,
    b: f64,
    fa: Complex64,
    fb: Complex64,
    depth: u32,
    budget: &mut usize,
) -> Option<f64> {
    let d = wrap(fb.arg() - fa.arg());
    let resolved = tau_max * (b - a) <= 1.0 || (dominated(a) && dominated(b));
    if d.abs() <= MAX_STEP && resolved {
        return Some(d);
    }
    if depth >= MAX_DEPTH || fa.norm() == 0.0 || fb.norm() == 0.0 || *budget == 0 {
        return None;
    }
    *budget -= 1;
    let m = 0.5 * (a + b);
    let fm = f(m);
    Some(
        quasi_segment(f, dominated, tau_max, a, m, fa, fm, depth + 1, budget)?
            + quasi_segment(f, dominated, tau_max, m, b, fm, fb, depth + 1, budget)?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_lti::continuous::parse;

    fn z(e: &str) -> i64 {
        closed_loop_rhp_poles(&parse(e).unwrap()).unwrap()
    }

    #[test]
    fn fractional_integrator_with_delay_boundary() {
        // k e^{-tau s}/s^alpha: 1 + L = 0 on the axis at w = (pi - alpha pi/2)/tau with
        // k = w^alpha (the phase alpha pi/2 + w tau = pi and |L| = 1 there).
        for alpha in [0.5, 0.91, 1.3] {
            let tau = 1.05;
            let w = (PI - alpha * PI / 2.0) / tau;
            let k = w.powf(alpha);
            for (f, want) in [(0.97, 0), (1.03, 2)] {
                let l = Tf::from_pairs(&[(f * k, 0.0)], &[(1.0, alpha)], tau).unwrap();
                assert_eq!(
                    closed_loop_rhp_poles(&l).unwrap(),
                    want,
                    "alpha {alpha} f {f}"
                );
            }
        }
    }

    #[test]
    fn delay_margin_is_the_stability_boundary() {
        // Adding the delay margin to the loop's delay brings it to the boundary.
        let g = parse("2.056/(1+4*s^0.91)*exp(-1.05*s)").unwrap();
        let c = parse("(1.051*s+0.3175)/s").unwrap();
        let l = c.mul(&g);
        let dm = crate::margins::margins(&l).unwrap().delay_margin_s.unwrap();
        for (f, stable) in [(0.98, true), (1.02, false)] {
            let mut m = l.clone();
            m.delay += f * dm;
            assert_eq!(closed_loop_rhp_poles(&m).unwrap() == 0, stable, "f {f}");
        }
    }

    #[test]
    fn open_loop_unstable_poles_are_counted() {
        assert_eq!(rhp_zeros(&parse("1/(s-1)").unwrap().den).unwrap(), 1);
        assert_eq!(
            rhp_zeros(&parse("1/((s-1)*(s^2-s+4))").unwrap().den).unwrap(),
            3
        );
        assert_eq!(
            rhp_zeros(&parse("1/((s+1)*(s^2+s+4))").unwrap().den).unwrap(),
            0
        );
        assert_eq!(
            rhp_zeros(&parse("1/(s*(1+4*s^0.91))").unwrap().den).unwrap(),
            0
        );
        // s^1.5 - 1 has the zero s = 1 on the principal sheet (arg 0), the others off it.
        assert_eq!(rhp_zeros(&parse("1/(s^1.5-1)").unwrap().den).unwrap(), 1);
    }

    #[test]
    fn integrator_with_delay_is_stable_below_pi_over_2() {
        // k e^{-s}/s is stable iff k < pi/2 (the characteristic s + k e^{-s}).
        assert_eq!(z("1.5/s*exp(-s)"), 0);
        assert_eq!(z("1.6/s*exp(-s)"), 2);
        // 1/(s^3+2s^2+3s+4) with gain k: Routh, stable iff k < 2 (gm 2, sec. 9.2).
        assert_eq!(z("1.9/(s^3+2*s^2+3*s+4)"), 0);
        assert_eq!(z("2.1/(s^3+2*s^2+3*s+4)"), 2);
        // An unstable plant stabilised by feedback: 2/(s-1) closes to s+1.
        assert_eq!(z("2/(s-1)"), 0);
        assert_eq!(z("0.5/(s-1)"), 1);
    }
}
