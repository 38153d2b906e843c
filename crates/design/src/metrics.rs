//! Step metrics of a sampled response.
//!
//! # Definitions
//!
//! The response `y(t_k)` to a step applied at `t = 0` starts from the value `y_0` it had
//! before the step (0 for a model at rest; `y(0+)` may differ, e.g. `(1 - s)/(1 + s)` jumps to
//! `-1`). `y_f` is the final value, given by the caller **analytically**
//! (`y_f = G(0) * step` for an open-loop response, `L(0)/(1 + L(0))`, or 1 with integral
//! action, for a unity-feedback loop): the last sample is wrong for a slow fractional tail.
//! With the step size `Delta = y_f - y_0` and `sigma = sign(Delta)`:
//!
//! * **peak**: the sample of largest `sigma (y - y_0)` and its time (first such sample);
//! * **overshoot** `= 100 max(0, sigma (y_peak - y_f)) / |Delta|` (percent);
//! * **undershoot** `= 100 max(0, -min_k sigma (y_k - y_0)) / |Delta|` (percent);
//! * **rise time**: from the first time `sigma (y - y_0) >= 0.1 |Delta|` to the first time
//!   `>= 0.9 |Delta|`, both crossing times interpolated linearly between samples;
//! * **settling time** for the band `p` (0.05 in paper 001): the last time
//!   `|y - y_f| > p |Delta|`, measured from the step, interpolated linearly to the band edge
//!   (0 if the response is never outside); `None` when the last sample is still outside
//!   (the horizon is too short), never the end of the record;
//! * **IAE** `= int |y_f - y|`, **ISE** `= int (y_f - y)^2` over the record (trapezoidal rule;
//!   the error of the reference-following loop);
//! * **control peak** `= max |u|` of the control signal, when one is given.
//!
//! With `y_0 = 0` the settling and rise times equal python-control's `step_info`
//! (`SettlingTimeThreshold = p`); MATLAB's `stepinfo` scales the band by the peak error
//! instead (MATLAB Control System Toolbox documentation, `stepinfo`, `SettlingTimeThreshold`).

use crate::DesignError;
use serde::Serialize;

/// Step metrics (see the module docs for each definition).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepMetrics {
    /// The value before the step.
    pub initial_value: f64,
    /// The final value (analytic, given by the caller).
    pub final_value: f64,
    /// The peak value (extreme in the direction of the step).
    pub peak: f64,
    /// Time of the peak (s).
    pub peak_time_s: f64,
    /// Overshoot in percent of the step size.
    pub overshoot_percent: f64,
    /// Undershoot (initial move against the step) in percent of the step size.
    pub undershoot_percent: f64,
    /// 10–90 % rise time (s); `None` if the response never reaches 90 %.
    pub rise_time_s: Option<f64>,
    /// Settling time for the band (s); `None` if still outside at the end of the record.
    pub settling_time_s: Option<f64>,
    /// The band, a fraction of the step size.
    pub band: f64,
    /// Integral of the absolute error `|y_f - y|`.
    pub iae: f64,
    /// Integral of the squared error `(y_f - y)^2`.
    pub ise: f64,
    /// `max |u|` of the control signal, when given.
    pub control_peak: Option<f64>,
}

/// The step metrics of `y` sampled at `t` (increasing), from `y0` towards the analytic
/// final value `y_final`, for the settling `band` (a fraction of the step size, in (0, 1)).
pub fn step_metrics(
    t: &[f64],
    y: &[f64],
    y0: f64,
    y_final: f64,
    band: f64,
    u: Option<&[f64]>,
) -> Result<StepMetrics, DesignError> {
    if t.len() != y.len() || t.len() < 2 {
        return Err(DesignError::InvalidArgument {
            name: "samples",
            value: t.len() as f64,
            reason: format!(
                "need at least 2 samples with as many times as values (got {} and {})",
                t.len(),
                y.len()
            ),
        });
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(DesignError::InvalidArgument {
            name: "band",
            value: band,
            reason: "the settling band is a fraction of the step size in (0, 1), e.g. 0.05".into(),
        });
    }
    if !y_final.is_finite() {
        return Err(DesignError::NoFinalValue {
            static_gain: y_final,
        });
    }
    let delta = y_final - y0;
    if delta == 0.0 {
        return Err(DesignError::InvalidArgument {
            name: "final value",
            value: y_final,
            reason: "the step size y_final - y0 is zero: no relative metrics exist".into(),
        });
    }
    let sigma = delta.signum();
    let size = delta.abs();
    let rel: Vec<f64> = y.iter().map(|v| sigma * (v - y0)).collect();
    let (mut kp, mut best) = (0, f64::NEG_INFINITY);
    let mut lowest = f64::INFINITY;
    for (k, &r) in rel.iter().enumerate() {
        if r > best {
            best = r;
            kp = k;
        }
        lowest = lowest.min(r);
    }
    let overshoot = 100.0 * (best - size).max(0.0) / size;
    let undershoot = 100.0 * (-lowest).max(0.0) / size;
    let first_cross = |level: f64| -> Option<f64> {
        if rel[0] >= level {
            return Some(t[0]);
        }
        (1..rel.len()).find(|&k| rel[k] >= level).map(|k| {
            let (a, b) = (rel[k - 1], rel[k]);
            t[k - 1] + (t[k] - t[k - 1]) * (level - a) / (b - a)
        })
    };
    let rise = match (first_cross(0.1 * size), first_cross(0.9 * size)) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let tol = band * size;
    let out = |k: usize| (y[k] - y_final).abs() > tol;
    let n = y.len();
    let settling = if out(n - 1) {
        None
    } else {
        match (0..n).rev().find(|&k| out(k)) {
            None => Some(0.0),
            Some(k) => {
                // Interpolate where |y - y_f| meets the band between k (outside) and k+1.
                let (ea, eb) = ((y[k] - y_final).abs(), (y[k + 1] - y_final).abs());
                let frac = if ea > eb { (ea - tol) / (ea - eb) } else { 1.0 };
                Some(t[k] + (t[k + 1] - t[k]) * frac.clamp(0.0, 1.0))
            }
        }
    };
    let (mut iae, mut ise) = (0.0, 0.0);
    for k in 1..n {
        let h = t[k] - t[k - 1];
        let (a, b) = (y_final - y[k - 1], y_final - y[k]);
        iae += 0.5 * h * (a.abs() + b.abs());
        ise += 0.5 * h * (a * a + b * b);
    }
    Ok(StepMetrics {
        initial_value: y0,
        final_value: y_final,
        peak: y[kp],
        peak_time_s: t[kp],
        overshoot_percent: overshoot,
        undershoot_percent: undershoot,
        rise_time_s: rise,
        settling_time_s: settling,
        band,
        iae,
        ise,
        control_peak: u.map(|u| u.iter().fold(0.0f64, |m, v| m.max(v.abs()))),
    })
}

/// Metrics of a response that returns to its final value (a rejected disturbance).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DisturbanceMetrics {
    /// The final value (analytic, given by the caller).
    pub final_value: f64,
    /// The value of largest deviation `|y - y_f|`.
    pub peak: f64,
    /// Its time (s).
    pub peak_time_s: f64,
    /// Last time `|y - y_f| > band |y_peak - y_f|` (s), interpolated; `None` if the last
    /// sample is outside.
    pub settling_time_s: Option<f64>,
    /// The band, a fraction of the peak deviation.
    pub band: f64,
    /// `int |y - y_f|`.
    pub iae: f64,
    /// `int (y - y_f)^2`.
    pub ise: f64,
}

/// Metrics of a disturbance response: the deviation from `y_final` and its settling into
/// `band` times the **peak deviation** (there is no step size when `y_f = y_0`).
pub fn disturbance_metrics(
    t: &[f64],
    y: &[f64],
    y_final: f64,
    band: f64,
) -> Result<DisturbanceMetrics, DesignError> {
    if t.len() != y.len() || t.len() < 2 {
        return Err(DesignError::InvalidArgument {
            name: "samples",
            value: t.len() as f64,
            reason: "need at least 2 samples with as many times as values".into(),
        });
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(DesignError::InvalidArgument {
            name: "band",
            value: band,
            reason: "a fraction of the peak deviation in (0, 1), e.g. 0.05".into(),
        });
    }
    let dev: Vec<f64> = y.iter().map(|v| (v - y_final).abs()).collect();
    let (mut kp, mut best) = (0, -1.0);
    for (k, &d) in dev.iter().enumerate() {
        if d > best {
            best = d;
            kp = k;
        }
    }
    let tol = band * best;
    let n = y.len();
    let settling = if dev[n - 1] > tol {
        None
    } else {
        match (0..n).rev().find(|&k| dev[k] > tol) {
            None => Some(0.0),
            Some(k) => {
                let (ea, eb) = (dev[k], dev[k + 1]);
                let frac = if ea > eb { (ea - tol) / (ea - eb) } else { 1.0 };
                Some(t[k] + (t[k + 1] - t[k]) * frac.clamp(0.0, 1.0))
            }
        }
    };
    let (mut iae, mut ise) = (0.0, 0.0);
    for k in 1..n {
        let h = t[k] - t[k - 1];
        iae += 0.5 * h * (dev[k - 1] + dev[k]);
        ise += 0.5 * h * (dev[k - 1] * dev[k - 1] + dev[k] * dev[k]);
    }
    Ok(DisturbanceMetrics {
        final_value: y_final,
        peak: y[kp],
        peak_time_s: t[kp],
        settling_time_s: settling,
        band,
        iae,
        ise,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_closed_forms() {
        // y = 1 - e^{-t}: rise ln 9 = 2.1972, 5 % settling ln 20 = 2.9957, IAE 1, ISE 1/2.
        let t: Vec<f64> = (0..=20000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|x| 1.0 - (-x).exp()).collect();
        let m = step_metrics(&t, &y, 0.0, 1.0, 0.05, None).unwrap();
        assert!((m.rise_time_s.unwrap() - 9f64.ln()).abs() < 1e-6);
        assert!((m.settling_time_s.unwrap() - 20f64.ln()).abs() < 1e-6);
        assert!((m.iae - 1.0).abs() < 1e-6 && (m.ise - 0.5).abs() < 1e-6);
        assert_eq!(m.overshoot_percent, 0.0);
        // Too short a record: not settled, never the end of the record.
        let m = step_metrics(&t[..2000], &y[..2000], 0.0, 1.0, 0.05, None).unwrap();
        assert_eq!(m.settling_time_s, None);
        assert!(step_metrics(&t, &y, 0.0, 1.0, 1.5, None).is_err());
        assert!(step_metrics(&t, &y, 0.0, f64::INFINITY, 0.05, None).is_err());
        // A disturbance t e^{-t}: peak 1/e at t = 1, 5 % of it reached at the last root of
        // t e^{-t} = 0.05/e, IAE 1.
        let d: Vec<f64> = t.iter().map(|x| x * (-x).exp()).collect();
        let m = disturbance_metrics(&t, &d, 0.0, 0.05).unwrap();
        assert!((m.peak - (-1f64).exp()).abs() < 1e-6 && (m.peak_time_s - 1.0).abs() < 1e-9);
        let ts = m.settling_time_s.unwrap();
        assert!((ts * (-ts).exp() - 0.05 * (-1f64).exp()).abs() < 1e-7 && ts > 1.0);
        assert!((m.iae - 1.0).abs() < 1e-6);
    }
}
