//! The PI as it runs in a PLC: sampled at `Ts`, in incremental ("velocity") form, on a plant
//! seen through its zero-order hold, with gate limits, a rate limit and anti-windup; the
//! margins, stability and step of the **sampled** loop, and PI tuning on it.
//!
//! # The sampled loop
//!
//! The plant is a discrete transfer function in `q^{-1}` (Ljung's convention, the form of
//! an identified model): `G(q) = q^{-nk} B(q^{-1})/A(q^{-1})`, `A` monic, which for an
//! identified model *is* the plant with its hold ([`DiscretePlant`]). The PI in velocity form
//! (Åström & Hägglund, *Advanced PID Control*, 2006, ch. 3, computer implementation):
//!
//! ```text
//! du_k = Kp (e_k - e_{k-1}) + Ki Ts I_k,    u_k = u_{k-1} + du_k,
//! I_k = e_{k-1}              (zoh, forward Euler: the step-invariant equivalent of 1/s),
//! I_k = (e_k + e_{k-1})/2    (tustin),
//! ```
//!
//! that is `C(q) = (c0 + c1 q^{-1})/(1 - q^{-1})` with `c0 = Kp`, `c1 = Ki Ts - Kp` (zoh,
//! forward) or `c0 = Kp + Ki Ts/2`, `c1 = Ki Ts/2 - Kp` (tustin). For a PI the step-invariant
//! (ZOH) equivalent of `Ki/s` is `Ki Ts/(z - 1)`, the forward rule: the two names give the
//! same controller.
//!
//! * **Stability**: the closed-loop characteristic polynomial `(1 - q^{-1}) A + q^{-nk} B
//!   (c0 + c1 q^{-1})` has every root inside the unit circle (Schur–Cohn,
//!   `canalid_lti::poly::is_stable`; no frequency sweep).
//! * **Margins** ([`digital_margins`]): as [`crate::margins`] with `L(e^{j w Ts})` for
//!   `0 < w <= pi/Ts`: the phase of `B/A` and `C` followed continuously on a grid of 20 000
//!   points (logarithmic from `1e-6 pi/Ts`, then linear), the delay's `-nk w Ts` added in
//!   closed form, crossings bisected to `1e-12` relative; the integrator of `C` sets the
//!   low-frequency branch (`-90°`, `-270°` for a negative loop gain).
//! * **Step** ([`digital_step`]): the difference equations at the samples, from rest, with
//!   the limits `u_min <= u <= u_max` and `|u_k - u_{k-1}| <= rate_max Ts` when given. The
//!   anti-windup is **conditional integration** by the velocity form: the increment is
//!   applied to the *applied* (limited) previous output, so that nothing integrates while the
//!   gate is at a limit (Åström & Hägglund 2006, ch. 3, windup: the incremental algorithm).

use crate::margins::Margins;
use crate::metrics::{step_metrics, StepMetrics};
use crate::tune::{Pi, PointStatus, SweepPoint};
use crate::DesignError;
use num_complex::Complex64;
use serde::Serialize;
use std::f64::consts::PI;

/// How the integral of the PI is discretised (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Discretization {
    /// Step-invariant (zero-order hold) equivalent of `Ki/s`: `Ki Ts/(z - 1)`.
    Zoh,
    /// Trapezoidal (Tustin): `Ki Ts (z + 1)/(2 (z - 1))`.
    Tustin,
    /// Forward Euler: `Ki Ts/(z - 1)` (the same as [`Discretization::Zoh`] for a PI).
    Forward,
}

/// A discrete plant `q^{-nk} B(q^{-1})/A(q^{-1})` at the sample time `ts_s`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DiscretePlant {
    /// `B`, increasing powers of `q^{-1}` (its first coefficient multiplies `q^{-nk}`).
    pub b: Vec<f64>,
    /// `A`, monic, increasing powers of `q^{-1}`.
    pub a: Vec<f64>,
    /// The delay in samples (`nk >= 1`: no direct feedthrough).
    pub nk: usize,
    /// The sample time (s).
    pub ts_s: f64,
}

impl DiscretePlant {
    /// Checked: `A` monic, finite coefficients, `nk >= 1`, `ts_s > 0`.
    pub fn new(b: Vec<f64>, a: Vec<f64>, nk: usize, ts_s: f64) -> Result<Self, DesignError> {
        let bad = |name: &'static str, value: f64, reason: &str| DesignError::InvalidArgument {
            name,
            value,
            reason: reason.into(),
        };
        if !(ts_s.is_finite() && ts_s > 0.0) {
            return Err(bad("sample time", ts_s, "a positive number of seconds"));
        }
        if a.first() != Some(&1.0) {
            return Err(bad(
                "A(0)",
                a.first().copied().unwrap_or(f64::NAN),
                "A must be monic",
            ));
        }
        if nk == 0 {
            return Err(bad(
                "nk",
                0.0,
                "a sampled plant has at least one sample of delay",
            ));
        }
        if let Some(v) = a.iter().chain(&b).find(|v| !v.is_finite()) {
            return Err(bad("coefficient", *v, "coefficients must be finite"));
        }
        if b.iter().all(|v| *v == 0.0) {
            return Err(bad("B", 0.0, "the plant gain is zero"));
        }
        Ok(DiscretePlant { b, a, nk, ts_s })
    }

    /// `G(e^{j theta})`, `theta = w Ts`.
    pub fn eval(&self, theta: f64) -> Complex64 {
        let q = Complex64::from_polar(1.0, -theta);
        let p = |c: &[f64]| {
            c.iter()
                .rev()
                .fold(Complex64::new(0.0, 0.0), |s, &v| s * q + v)
        };
        p(&self.b) / p(&self.a) * q.powu(self.nk as u32)
    }
}

/// The sampled PI `(c0 + c1 q^{-1})/(1 - q^{-1})` of `pi` (module docs).
pub fn pi_coefficients(pi: &Pi, ts_s: f64, method: Discretization) -> [f64; 2] {
    let i = pi.ki * ts_s;
    match method {
        Discretization::Zoh | Discretization::Forward => [pi.kp, i - pi.kp],
        Discretization::Tustin => [pi.kp + 0.5 * i, 0.5 * i - pi.kp],
    }
}

fn controller_eval(c: [f64; 2], theta: f64) -> Complex64 {
    let q = Complex64::from_polar(1.0, -theta);
    (c[0] + c[1] * q) / (1.0 - q)
}

/// The closed-loop characteristic polynomial in `q^{-1}` (module docs).
pub fn characteristic(g: &DiscretePlant, c: [f64; 2]) -> Vec<f64> {
    let den = canalid_lti::poly::mul(&g.a, &[1.0, -1.0]);
    let mut num = vec![0.0; g.nk];
    num.extend(canalid_lti::poly::mul(&g.b, &c));
    let n = den.len().max(num.len());
    (0..n)
        .map(|k| den.get(k).copied().unwrap_or(0.0) + num.get(k).copied().unwrap_or(0.0))
        .collect()
}

/// True when the sampled loop of `g` and the PI `c` is stable (Schur–Cohn).
pub fn digital_stable(g: &DiscretePlant, c: [f64; 2]) -> bool {
    canalid_lti::poly::is_stable(&characteristic(g, c))
}

/// The margins of the sampled loop `C(e^{jwTs}) G(e^{jwTs})` (module docs); frequencies in
/// rad/s, delay margin in s.
pub fn digital_margins(g: &DiscretePlant, c: [f64; 2]) -> Margins {
    let ts = g.ts_s;
    let nk = g.nk as f64;
    // The rational part (no q^{-nk}) of L.
    let rat = |th: f64| {
        let q = Complex64::from_polar(1.0, -th);
        let p = |v: &[f64]| {
            v.iter()
                .rev()
                .fold(Complex64::new(0.0, 0.0), |s, &x| s * q + x)
        };
        p(&g.b) / p(&g.a) * controller_eval(c, th)
    };
    let n_log = 10_000usize;
    let th_lo = 1e-6 * PI;
    let th_sw = 1e-2 * PI;
    let mut th: Vec<f64> = (0..n_log)
        .map(|k| th_lo * (th_sw / th_lo).powf(k as f64 / n_log as f64))
        .collect();
    th.extend((0..=n_log).map(|k| th_sw + (PI - th_sw) * k as f64 / n_log as f64));
    let near = |v: Complex64, prev: f64| {
        let a = v.arg();
        a + 2.0 * PI * ((prev - a) / (2.0 * PI)).round()
    };
    // Low-frequency branch: -90° for a positive loop gain, -270° for a negative one.
    let k0 = (c[0] + c[1]) * g.b.iter().sum::<f64>() / g.a.iter().sum::<f64>();
    let anchor = if k0 >= 0.0 { -PI / 2.0 } else { -1.5 * PI };
    let mut ph_rat = Vec::with_capacity(th.len());
    let mut prev = anchor;
    for &t in &th {
        prev = near(rat(t), prev);
        ph_rat.push(prev);
    }
    let phase = |t: f64, guess: f64| near(rat(t), guess) - nk * t;
    let ph: Vec<f64> = th.iter().zip(&ph_rat).map(|(t, p)| p - nk * t).collect();
    let mag: Vec<f64> = th.iter().map(|&t| rat(t).norm()).collect();
    let bisect = crate::margins::bisect;
    let mut gain_crossovers = Vec::new();
    let mut phase_crossovers = Vec::new();
    for k in 1..th.len() {
        let (a, b) = (th[k - 1], th[k]);
        let guess_at = |t: f64| ph_rat[k - 1] + (ph_rat[k] - ph_rat[k - 1]) * (t - a) / (b - a);
        if (mag[k - 1] - 1.0) * (mag[k] - 1.0) < 0.0 {
            let t = bisect(a, b, &|t| rat(t).norm().ln());
            let p = phase(t, guess_at(t)).to_degrees() + 180.0;
            let pm = p - 360.0 * ((p - 180.0) / 360.0).ceil();
            gain_crossovers.push((t / ts, pm));
        }
        let (pa, pb) = (ph[k - 1], ph[k]);
        let (lo, hi) = (pa.min(pb), pa.max(pb));
        let j_lo = ((lo + PI) / (2.0 * PI)).ceil() as i64;
        let j_hi = ((hi + PI) / (2.0 * PI)).floor() as i64;
        for j in j_lo..=j_hi {
            let level = -PI + 2.0 * PI * j as f64;
            if level == pa {
                continue;
            }
            let t = bisect(a, b, &|t| phase(t, guess_at(t)) - level);
            phase_crossovers.push((t / ts, 1.0 / rat(t).norm()));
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
    let sens = |t: f64| 1.0 / (1.0 + rat(t) * Complex64::from_polar(1.0, -nk * t)).norm();
    let (t_ms, ms) = canalid_lti::numerics::refine_grid_max(&th, &sens, 1e-12);
    Margins {
        gain_margin: pick_gm.map(|c| c.1),
        w_pc: pick_gm.map(|c| c.0),
        phase_margin_deg: pick_pm.map(|c| c.1),
        w_gc: pick_pm.map(|c| c.0),
        delay_margin_s,
        ms,
        w_ms: t_ms / ts,
        gain_crossovers,
        phase_crossovers,
    }
}

/// Limits of the gate and of its speed (input units, and input units per second).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
pub struct Limits {
    /// Lowest control value.
    pub u_min: Option<f64>,
    /// Highest control value.
    pub u_max: Option<f64>,
    /// Largest `|du/dt|` (input units per second), applied as `rate_max_per_s Ts` per sample.
    pub rate_max_per_s: Option<f64>,
}

/// The name of the anti-windup of [`digital_step`].
pub const ANTI_WINDUP: &str = "conditional integration (velocity form: the increment is added to the applied, limited previous output; Astrom & Hagglund 2006, ch. 3, windup)";

/// A sampled closed-loop response.
#[derive(Clone, Debug, Serialize)]
pub struct DigitalStep {
    /// Sample times `k Ts` (s).
    pub t: Vec<f64>,
    /// Output at the samples.
    pub y: Vec<f64>,
    /// Applied control (after the limits), held over each sample.
    pub u: Vec<f64>,
    /// Samples at which a limit was active.
    pub limited_samples: usize,
}

/// The unit reference step of the sampled loop over `n` samples, from rest, with `limits`
/// (module docs).
pub fn digital_step(
    g: &DiscretePlant,
    c: [f64; 2],
    n: usize,
    limits: &Limits,
) -> Result<DigitalStep, DesignError> {
    for (name, v) in [("u_min", limits.u_min), ("u_max", limits.u_max)] {
        if let Some(v) = v.filter(|v| !v.is_finite()) {
            return Err(DesignError::InvalidArgument {
                name,
                value: v,
                reason: "a gate limit must be a finite number".into(),
            });
        }
    }
    if let (Some(lo), Some(hi)) = (limits.u_min, limits.u_max) {
        if lo >= hi {
            return Err(DesignError::InvalidArgument {
                name: "u_min",
                value: lo,
                reason: format!("the lower limit must be below the upper one ({hi})"),
            });
        }
    }
    if let Some(r) = limits.rate_max_per_s {
        if !(r.is_finite() && r > 0.0) {
            return Err(DesignError::InvalidArgument {
                name: "rate_max_per_s",
                value: r,
                reason: "a positive rate in input units per second".into(),
            });
        }
    }
    let (mut y, mut u, mut e) = (vec![0.0; n + 1], vec![0.0; n + 1], vec![0.0; n + 1]);
    let mut limited = 0;
    for k in 0..=n {
        // y_k from the past inputs (nk >= 1) and outputs.
        let mut v = 0.0;
        for (j, bj) in g.b.iter().enumerate() {
            if k >= g.nk + j {
                v += bj * u[k - g.nk - j];
            }
        }
        for (j, aj) in g.a.iter().enumerate().skip(1) {
            if k >= j {
                v -= aj * y[k - j];
            }
        }
        y[k] = v;
        e[k] = 1.0 - y[k];
        let (e1, u1) = if k == 0 {
            (0.0, 0.0)
        } else {
            (e[k - 1], u[k - 1])
        };
        let mut next = u1 + c[0] * e[k] + c[1] * e1;
        let raw = next;
        if let Some(r) = limits.rate_max_per_s {
            let d = r * g.ts_s;
            next = next.clamp(u1 - d, u1 + d);
        }
        if let Some(hi) = limits.u_max {
            next = next.min(hi);
        }
        if let Some(lo) = limits.u_min {
            next = next.max(lo);
        }
        if next != raw {
            limited += 1;
        }
        u[k] = next;
    }
    Ok(DigitalStep {
        t: (0..=n).map(|k| k as f64 * g.ts_s).collect(),
        y,
        u,
        limited_samples: limited,
    })
}

/// The PI of the phase-margin condition on the sampled loop at `wc` (rad/s, below the
/// Nyquist frequency): `C(e^{j wc Ts}) G(e^{j wc Ts}) = e^{j(-pi + PM)}`, linear in
/// `(Kp, Ki)` for both discretisations and solved in closed form.
pub fn digital_pi_at_crossover(
    g: &DiscretePlant,
    wc: f64,
    phase_margin_deg: f64,
    method: Discretization,
) -> Result<Pi, DesignError> {
    let th = wc * g.ts_s;
    if !(th > 0.0 && th < PI) {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: format!(
                "the crossover must lie in (0, pi/Ts) = (0, {:.6}) rad/s",
                PI / g.ts_s
            ),
        });
    }
    let target = Complex64::from_polar(1.0, -PI + phase_margin_deg.to_radians());
    let c = target / g.eval(th);
    // C = Kp + Ki X with X from the unit PI (Kp = 0, Ki = 1).
    let unit = pi_coefficients(
        &Pi {
            kp: 0.0,
            ki: 1.0,
            wc,
        },
        g.ts_s,
        method,
    );
    let x = controller_eval(unit, th);
    let ki = c.im / x.im;
    let kp = c.re - ki * x.re;
    if !(kp.is_finite() && ki.is_finite()) || kp < 0.0 || ki <= 0.0 {
        return Err(DesignError::InfeasiblePi {
            wc,
            phase_margin_deg,
            kp,
            ki,
        });
    }
    Ok(Pi { kp, ki, wc })
}

/// The result of [`tune_digital_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct DigitalTuning {
    /// The optimum: least settling time at the samples.
    pub best: Pi,
    /// Its step metrics (at the samples).
    pub metrics: StepMetrics,
    /// Its margins on the sampled loop.
    pub margins: Margins,
    /// Every grid point.
    pub sweep: Vec<SweepPoint>,
}

/// The sweep of `wcs` on the sampled loop (the discrete analogue of [`crate::tune::tune_pi`]):
/// at each `w_c` the PI of [`digital_pi_at_crossover`], its stability (Schur–Cohn) and the
/// settling time of its sampled unit step (horizon `3 (nk Ts + 2 pi/w_c)`, doubled up to 3
/// times); optionally only points with `M_s <= ms_max`.
pub fn tune_digital_pi(
    g: &DiscretePlant,
    phase_margin_deg: f64,
    band: f64,
    wcs: &[f64],
    method: Discretization,
    ms_max: Option<f64>,
) -> Result<DigitalTuning, DesignError> {
    let mut sweep = Vec::new();
    let mut best: Option<(f64, Pi, StepMetrics)> = None;
    for &wc in wcs {
        let pi = match digital_pi_at_crossover(g, wc, phase_margin_deg, method) {
            Ok(p) => p,
            Err(DesignError::InfeasiblePi { .. } | DesignError::InvalidArgument { .. }) => {
                sweep.push(SweepPoint::infeasible(wc));
                continue;
            }
            Err(e) => return Err(e),
        };
        let c = pi_coefficients(&pi, g.ts_s, method);
        let ms_ok = ms_max.is_none_or(|m| digital_margins(g, c).ms <= m);
        let (status, m) = if !digital_stable(g, c) || !ms_ok {
            (PointStatus::Unstable, None)
        } else {
            let mut horizon = 3.0 * (g.nk as f64 * g.ts_s + 2.0 * PI / wc);
            let mut res = (PointStatus::NotSettled, None);
            for _ in 0..4 {
                let n = (horizon / g.ts_s).ceil() as usize;
                let r = digital_step(g, c, n, &Limits::default())?;
                let m = step_metrics(&r.t, &r.y, 0.0, 1.0, band, Some(&r.u))?;
                if m.settling_time_s.is_some() {
                    res = (PointStatus::Ok, Some(m));
                    break;
                }
                horizon *= 2.0;
            }
            res
        };
        let ts = m.as_ref().and_then(|m| m.settling_time_s);
        if let (Some(v), Some(m)) = (ts, &m) {
            if best.as_ref().is_none_or(|b| v < b.0) {
                best = Some((v, pi, m.clone()));
            }
        }
        sweep.push(SweepPoint {
            wc,
            kp: pi.kp,
            ki: pi.ki,
            status,
            settling_time_s: ts,
            peak: m.as_ref().map(|m| m.peak),
            refined: false,
        });
    }
    let (_, pi, metrics) = best.ok_or(DesignError::InvalidArgument {
        name: "wc grid",
        value: wcs.len() as f64,
        reason: "no crossover of the grid gives a stable sampled loop that settles".into(),
    })?;
    let margins = digital_margins(g, pi_coefficients(&pi, g.ts_s, method));
    Ok(DigitalTuning {
        best: pi,
        metrics,
        margins,
        sweep,
    })
}
