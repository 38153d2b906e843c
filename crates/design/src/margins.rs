//! Gain, phase and delay margins and the sensitivity peak of a loop `L(jw)`, from the exact
//! frequency response (delay `e^{-j w tau}` exact, fractional powers on the principal
//! branch).
//!
//! # Definitions
//!
//! * **Gain crossovers** `w_gc`: `|L(j w_gc)| = 1`; the phase margin at each is
//!   `PM = 180° + arg L(j w_gc)`, wrapped to `(-180°, 180°]`. The reported phase margin is
//!   the one of smallest `|PM|` (python-control's choice); `None` (infinite) without a gain
//!   crossover.
//! * **Phase crossovers** `w_pc`: `arg L(j w_pc) = -180° + 360° k` (the unwrapped phase,
//!   delay included), and `w = 0` when `L(0)` is finite and negative; the gain margin at each
//!   is `GM = 1/|L(j w_pc)|`. The reported one is the one closest to 1 in ratio
//!   (`min |ln GM|`, python-control's choice). Phase crossovers where `|L| < 1e-3`
//!   (`GM > 1000`) are not searched.
//! * **Delay margin** `DM = min PM_i (rad) / w_gc,i` over the crossovers with `PM_i > 0`: the
//!   extra delay that brings a crossover to -180°.
//! * **Sensitivity peak** `M_s = max_w 1/|1 + L(jw)|` and its frequency (the stability
//!   margin `s_m = 1/M_s` of python-control).
//!
//! Crossings are located on a logarithmic grid of at least 200 points per decade from
//! `1e-7` rad/s up to where `|L|` stays below `1e-3` (a biproper `L -> c`: where
//! `|L e^{jw tau} - c|` stays below `1e-3 max(1, |c|)`), also fine enough that the delay
//! turns the phase by at most 0.05 rad per step, then refined by bisection to `1e-12`
//! relative.
//!
//! The margins are those of the open loop, whether or not the closed loop is stable (as
//! python-control's `stability_margins` and MATLAB's `margin` give them): for an unstable
//! closed loop they say how far the loop is from the boundary, not that it is stable.
//!
//! Poles of `L` on the imaginary axis ([`crate::stability::imaginary_axis_poles`]) are passed
//! on the right as in the Nyquist contour: `L` is evaluated at `eps + jw` with the
//! [`crate::stability::indentation`] `eps`, so that its phase turns continuously (by `-pi`
//! per simple pole) instead of jumping; a phase crossover within `1e-6` relative of such a
//! pole (where `|L|` is infinite) is not a gain margin and is dropped.

use crate::DesignError;
use canalid_lti::continuous::{QuasiTf, Tf};
use num_complex::Complex64;
use serde::Serialize;
use std::f64::consts::PI;

/// The margins of a loop (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Margins {
    /// Gain margin (ratio); `None` when there is no phase crossover (infinite).
    pub gain_margin: Option<f64>,
    /// Phase crossover of the gain margin (rad/s).
    pub w_pc: Option<f64>,
    /// Phase margin (degrees); `None` when there is no gain crossover (infinite).
    pub phase_margin_deg: Option<f64>,
    /// Gain crossover of the phase margin (rad/s).
    pub w_gc: Option<f64>,
    /// Delay margin (s); `None` when no crossover has a positive phase margin.
    pub delay_margin_s: Option<f64>,
    /// Sensitivity peak `M_s`.
    pub ms: f64,
    /// Frequency of `M_s` (rad/s).
    pub w_ms: f64,
    /// Every gain crossover `(w, PM in degrees)`.
    pub gain_crossovers: Vec<(f64, f64)>,
    /// Every phase crossover `(w, GM)` searched.
    pub phase_crossovers: Vec<(f64, f64)>,
}

const W_LO: f64 = 1e-7;

/// `|z|` as `sqrt(re^2 + im^2)` (within an ulp of `hypot`, which is several times slower and
/// whose care against overflow is needed only when the square is not a normal number).
fn fast_norm(z: Complex64) -> f64 {
    let s = z.norm_sqr();
    if s.is_normal() {
        s.sqrt()
    } else {
        z.norm()
    }
}

/// Phase of the rational part (no delay) near `prev`, in radians.
fn near(v: Complex64, prev: f64) -> f64 {
    let a = v.arg();
    a + 2.0 * PI * ((prev - a) / (2.0 * PI)).round()
}

fn low_phase(l: &Tf) -> f64 {
    match (l.num.lowest(), l.den.lowest()) {
        (Some(n), Some(d)) => {
            let sign = if n.coef / d.coef < 0.0 { -PI } else { 0.0 };
            sign + PI / 2.0 * (n.power - d.power)
        }
        _ => 0.0,
    }
}

/// The margins of the loop `l` (see the module docs).
pub fn margins(l: &Tf) -> Result<Margins, DesignError> {
    if l.num.is_zero() {
        return Err(DesignError::InvalidArgument {
            name: "loop",
            value: 0.0,
            reason: "the loop gain is zero".into(),
        });
    }
    let rational = l.without_delay();
    let eps = crate::stability::indentation(l);
    let limit = crate::stability::high_frequency_limit(l);
    if !limit.is_finite() {
        return Err(DesignError::InvalidArgument {
            name: "loop",
            value: limit,
            reason: "the loop is improper; margins need a proper loop".into(),
        });
    }
    let at = |w: f64| {
        if eps > 0.0 {
            rational.eval(Complex64::new(eps, w))
        } else {
            rational.eval_jw(w)
        }
    };
    margins_of(&LoopResponse {
        rational: &at,
        delay: l.delay,
        grid_delay: l.delay,
        static_gain: l.static_gain(),
        low_phase: low_phase(l),
        limit,
        axis_poles: crate::stability::imaginary_axis_poles(l),
    })
}

/// The margins of a quasi-rational loop `L(s) = N(s)/D(s)` (an interconnection of delayed
/// blocks, several delays): the same definitions and search as [`margins`], with the phase
/// of `L(jw)` followed by continuity on a grid where no delay turns by more than 0.05 rad per
/// step (it cannot be split into a rational part and one `-w tau`).
pub fn quasi_margins(l: &QuasiTf) -> Result<Margins, DesignError> {
    if l.num.is_zero() {
        return Err(DesignError::InvalidArgument {
            name: "loop",
            value: 0.0,
            reason: "the loop gain is zero".into(),
        });
    }
    margins_of(&LoopResponse {
        rational: &|w| l.eval_jw(w),
        delay: 0.0,
        grid_delay: l.max_delay(),
        static_gain: l.static_gain(),
        low_phase: l.low_frequency_phase(),
        limit: 0.0,
        axis_poles: Vec::new(),
    })
}

/// What the margin search needs of a loop: `L(jw) = rational(w) e^{-j w delay}`, the delay
/// that bounds the grid step (`grid_delay dw <= 0.05` rad), `L(0)` and the low-frequency
/// phase asymptote of `rational`.
struct LoopResponse<'a> {
    rational: &'a dyn Fn(f64) -> Complex64,
    delay: f64,
    grid_delay: f64,
    static_gain: f64,
    low_phase: f64,
    /// `lim L` at high frequency (0 strictly proper).
    limit: f64,
    /// Frequencies of the poles on the imaginary axis.
    axis_poles: Vec<f64>,
}

/// The point in `[a, b]` where `f` changes sign, by bisection to a relative width of 1e-12
/// ([`canalid_lti::numerics::bisect`]); shared by the continuous and the sampled margin
/// searches.
pub(crate) fn bisect(a: f64, b: f64, f: &dyn Fn(f64) -> f64) -> f64 {
    canalid_lti::numerics::bisect(a, b, 1e-12, f)
}

/// The most frequencies of the margin grid (memory about 32 bytes each): enough to follow a
/// 1000 s delay up to 100 rad/s in 0.05 rad steps.
pub const MAX_GRID_POINTS: usize = 2_000_000;

fn margins_of(lr: &LoopResponse<'_>) -> Result<Margins, DesignError> {
    let rational = lr.rational;
    let tau = lr.delay;
    let eval = |w: f64| rational(w) * Complex64::from_polar(1.0, -w * tau);
    // Upper end: beyond the last decade point where |L| >= 1e-3 (|L e^{jw tau} - c| for a
    // biproper loop).
    let c = lr.limit;
    let dev_tol = 1e-3 * c.abs().max(1.0);
    let dev = |w: f64| (rational(w) - c).norm();
    let mut w_hi = 10.0 * W_LO;
    let mut w = W_LO;
    while w < 1e9 {
        if dev(w) >= dev_tol {
            w_hi = 10.0 * w;
        }
        w *= 10f64.powf(0.1);
    }
    if dev(1e9) >= dev_tol {
        return Err(DesignError::InvalidArgument {
            name: "loop",
            value: eval(1e9).norm(),
            reason:
                "|L(jw)| does not fall below 1e-3 by 1e9 rad/s; margins need a loop that rolls off"
                    .into(),
        });
    }
    // With a delay and a strictly proper loop, the grid that follows the delay's phase in
    // steps of 0.05/tau ends one delay period (2 pi/tau) past the tail where |L| stays below
    // 1e-2 on the 10-per-decade scan: there every phase crossover has GM > 100 (the first
    // one, on the grid, is the least of a decreasing tail), no gain crossover is left, and
    // |S| = 1/|1 + L| <= 1/0.99. Without the cut the grid ran to 10x the 1e-3 point: a PI
    // on a plant of relative degree 1 and a 300 s delay needed 5e5 frequencies per call.
    if lr.grid_delay > 0.0 && c == 0.0 {
        let tail_tol = 1e-2;
        let step = 10f64.powf(0.1);
        let mut w_tail = W_LO;
        let mut w = W_LO;
        while w < w_hi {
            if rational(w).norm() >= tail_tol {
                w_tail = w * step;
            }
            w *= step;
        }
        w_hi = w_hi.min(w_tail + 2.0 * PI / lr.grid_delay * 1.05);
    }
    // The grid and the unwrapped phase (radians, delay included).
    // The rational part is evaluated once per grid frequency (`vals`): the unwrapped phase,
    // the magnitude and the sensitivity below all read it (the delay only adds `-w tau`).
    let ratio = 10f64.powf(1.0 / 200.0);
    let mut ws = vec![W_LO];
    let v0 = rational(W_LO);
    let mut vals = vec![v0];
    let mut ph_rat = vec![near(v0, lr.low_phase)];
    let mut w = W_LO;
    while w < w_hi {
        let mut next = w * ratio;
        if lr.grid_delay > 0.0 {
            next = next.min(w + 0.05 / lr.grid_delay);
        }
        w = next;
        if ws.len() >= MAX_GRID_POINTS {
            // The delay's phase is followed in steps of 0.05 rad up to where |L| < 1e-3:
            // a long delay on a loop that rolls off slowly would need an unbounded grid.
            return Err(DesignError::Undecided {
                reason: format!(
                    "|L(jw)| stays above 1e-3 up to {w_hi:.3e} rad/s with a delay of {:.4e} s: following the delay's phase there needs more than {MAX_GRID_POINTS} frequencies; the loop must roll off faster (a strictly proper controller) or have a shorter delay",
                    lr.grid_delay
                ),
            });
        }
        ws.push(w);
        let prev = *ph_rat.last().expect("grid is not empty");
        let v = rational(w);
        vals.push(v);
        ph_rat.push(near(v, prev));
    }
    let phase = |w: f64, guess: f64| near(rational(w), guess) - w * tau;
    let ph: Vec<f64> = ws.iter().zip(&ph_rat).map(|(w, p)| p - w * tau).collect();
    let mag: Vec<f64> = vals.iter().map(|&v| fast_norm(v)).collect();
    let mut gain_crossovers = Vec::new();
    let mut phase_crossovers = Vec::new();
    let l0 = lr.static_gain;
    if l0.is_finite() && l0 < 0.0 {
        phase_crossovers.push((0.0, 1.0 / l0.abs()));
    }
    for k in 1..ws.len() {
        let (a, b) = (ws[k - 1], ws[k]);
        if (mag[k - 1] - 1.0) * (mag[k] - 1.0) < 0.0 || (mag[k] == 1.0) {
            let wc = bisect(a, b, &|w| fast_norm(rational(w)) - 1.0);
            let guess = ph_rat[k - 1] + (ph_rat[k] - ph_rat[k - 1]) * (wc - a) / (b - a);
            let p = phase(wc, guess).to_degrees() + 180.0;
            let pm = p - 360.0 * ((p - 180.0) / 360.0).ceil();
            gain_crossovers.push((wc, pm));
        }
        if mag[k - 1].max(mag[k]) < 1e-3 {
            continue;
        }
        // Levels -pi + 2 pi j crossed between the two samples.
        let (pa, pb) = (ph[k - 1], ph[k]);
        let (lo, hi) = (pa.min(pb), pa.max(pb));
        let j_lo = ((lo + PI) / (2.0 * PI)).ceil() as i64;
        let j_hi = ((hi + PI) / (2.0 * PI)).floor() as i64;
        for j in j_lo..=j_hi {
            let level = -PI + 2.0 * PI * j as f64;
            if level == pa {
                continue;
            }
            let f = |w: f64| {
                let guess = ph_rat[k - 1] + (ph_rat[k] - ph_rat[k - 1]) * (w - a) / (b - a);
                phase(w, guess) - level
            };
            let wp = bisect(a, b, &f);
            if lr.axis_poles.iter().any(|&w0| (wp - w0).abs() <= 1e-6 * w0) {
                continue;
            }
            phase_crossovers.push((wp, 1.0 / rational(wp).norm()));
        }
    }
    let pick_pm = gain_crossovers
        .iter()
        .copied()
        .min_by(|x, y| x.1.abs().total_cmp(&y.1.abs()));
    let pick_gm = phase_crossovers
        .iter()
        .copied()
        .min_by(|x, y| x.1.ln().abs().total_cmp(&y.1.ln().abs()));
    let delay_margin_s = gain_crossovers
        .iter()
        .filter(|c| c.1 > 0.0)
        .map(|c| c.1.to_radians() / c.0)
        .min_by(f64::total_cmp);
    // Sensitivity peak: the grid maximum refined by golden section.
    let sens = |w: f64| 1.0 / (Complex64::new(1.0, 0.0) + eval(w)).norm();
    let (mut kb, mut best) = (0, 0.0);
    for (k, (&w, &r)) in ws.iter().zip(&vals).enumerate() {
        let v =
            1.0 / fast_norm(Complex64::new(1.0, 0.0) + r * Complex64::from_polar(1.0, -w * tau));
        if v > best {
            best = v;
            kb = k;
        }
    }
    let (w_ms, ms) = canalid_lti::numerics::refine_max_at(&ws, kb, best, &sens, 1e-12);
    Ok(Margins {
        gain_margin: pick_gm.map(|c| c.1),
        w_pc: pick_gm.map(|c| c.0),
        phase_margin_deg: pick_pm.map(|c| c.1),
        w_gc: pick_pm.map(|c| c.0),
        delay_margin_s,
        ms,
        w_ms,
        gain_crossovers,
        phase_crossovers,
    })
}
