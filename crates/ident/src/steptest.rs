//! Step-test analysis (paper 000, sec. 3.1): from one step of the gates, the delay and
//! continuous first-order, second-order-plus-delay and integrator-delay models, fitted by
//! output error with their covariance. They give the initial order and delay of the PRBS
//! design and of the structure search.
//!
//! The step is found in the input record (its largest jump; the input must be constant, to
//! within 1 % of the jump, before and after). With the step of size `du` at `t0` and the
//! output level `y0` before it, the models are, for `s = t - t0 - tau > 0`,
//!
//! ```text
//! FOPDT  y = y0 + K du (1 - exp(-s/T))
//! SOPDT  y = y0 + K du (1 - (T1 exp(-s/T1) - T2 exp(-s/T2)) / (T1 - T2))
//! IPDT   y = y0 + K du s                      (K in output units per input unit per second)
//! ```
//!
//! and `y = y0` before. Every parameter, `y0` and the delay included (a continuous
//! parameter, not rounded to the grid), is fitted by Levenberg–Marquardt; the covariance is
//! `sigma^2 (J^T J)^-1` with `sigma^2 = SSE/(N - p)`.
//!
//! The delay estimate before fitting is the first time the output leaves a band of four
//! noise standard deviations around `y0` (noise from the first differences before the step),
//! minus one sample.

use crate::error::IdentError;
use canalid_lti::numerics::levenberg_marquardt;
use serde::{Deserialize, Serialize};

/// A continuous step-response model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepModel {
    /// First order plus delay.
    Fopdt,
    /// Second order plus delay (two real poles).
    Sopdt,
    /// Integrator plus delay.
    Ipdt,
}

/// One fitted model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepFit {
    /// Which model.
    pub model: StepModel,
    /// K.
    pub gain: f64,
    /// Time constants, s (largest first; empty for IPDT).
    pub time_constants_s: Vec<f64>,
    /// Delay, s.
    pub delay_s: f64,
    /// Output level before the step.
    pub initial_level: f64,
    /// Standard deviations in the same order: gain, time constants.., delay, level.
    pub std: Vec<f64>,
    /// Names of `std`'s entries.
    pub std_names: Vec<String>,
    /// Root-mean-square residual.
    pub rms_residual: f64,
    /// FIT % of the fitted response.
    pub fit_percent: f64,
    /// Normalised AIC `ln(SSE/N) + 2p/N`.
    pub aic: f64,
    /// Whether the fit converged.
    pub converged: bool,
}

/// The analysis of a step test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepAnalysis {
    /// Time of the step, s.
    pub step_time_s: f64,
    /// Size of the step (input units).
    pub step_size: f64,
    /// Delay estimated from the noise band, s.
    pub delay_estimate_s: f64,
    /// Noise standard deviation before the step.
    pub noise_std: f64,
    /// The fits.
    pub fits: Vec<StepFit>,
    /// The model with the lowest AIC.
    pub recommended: StepModel,
    /// Delay in samples for the discrete search, `floor(tau / Ts) + 1`.
    pub recommended_nk: usize,
}

fn response(model: StepModel, x: &[f64], t0: f64, du: f64, t: f64) -> f64 {
    // x = [K, (T..), tau, y0]
    let n = x.len();
    let (k, tau, y0) = (x[0], x[n - 2], x[n - 1]);
    let s = t - t0 - tau;
    if s <= 0.0 {
        return y0;
    }
    y0 + k
        * du
        * match model {
            StepModel::Fopdt => 1.0 - (-s / x[1]).exp(),
            StepModel::Sopdt => crate::continuous::sopdt_step(1.0, x[1], x[2], 0.0, s),
            StepModel::Ipdt => s,
        }
}

impl StepFit {
    /// The fitted response at time `t` to the step `du` at `t0` (see the module docs).
    pub fn response(&self, t0: f64, du: f64, t: f64) -> f64 {
        let mut x = vec![self.gain];
        x.extend_from_slice(&self.time_constants_s);
        x.push(self.delay_s);
        x.push(self.initial_level);
        response(self.model, &x, t0, du, t)
    }
}

/// The largest magnitude of a sample the step analysis accepts: beyond it (about the square
/// root of the largest double divided by the number of samples) sums of squares overflow.
pub const MAX_MAGNITUDE: f64 = 1e150;

/// Analyses a step test given times `t_s`, input `u` and output `y`.
pub fn analyse_step(t_s: &[f64], u: &[f64], y: &[f64]) -> Result<StepAnalysis, IdentError> {
    let n = y.len();
    let bad = |message: String| IdentError::NotAStep { message };
    if u.len() != n || t_s.len() != n {
        return Err(IdentError::LengthMismatch {
            input: u.len(),
            output: n,
        });
    }
    if n < 10 {
        return Err(bad(format!("{n} samples: a step test needs at least 10")));
    }
    let (mut kstep, mut jump) = (0, 0.0f64);
    for k in 1..n {
        let d = u[k] - u[k - 1];
        if d.abs() > jump.abs() {
            jump = d;
            kstep = k;
        }
    }
    if jump == 0.0 {
        return Err(bad(
            "the input never changes: there is no step to analyse".into()
        ));
    }
    let tol = 0.01 * jump.abs();
    let before = &u[..kstep];
    let after = &u[kstep..];
    let spread = |x: &[f64]| {
        x.iter().fold(f64::NEG_INFINITY, |a: f64, v| a.max(*v))
            - x.iter().fold(f64::INFINITY, |a: f64, v| a.min(*v))
    };
    if spread(before) > tol || spread(after) > tol {
        return Err(bad(format!(
            "the input is not one step: it varies by more than 1 % of its largest jump ({jump:.4}) before or after sample {}; analyse a record with a single step",
            kstep + 1
        )));
    }
    if kstep < 2 {
        return Err(bad("the step is at the first samples: record at least 2 samples before the step, to know the initial level".into()));
    }
    let du = after.iter().sum::<f64>() / after.len() as f64
        - before.iter().sum::<f64>() / before.len() as f64;
    let t0 = t_s[kstep];
    let ts = (t_s[n - 1] - t_s[0]) / (n - 1) as f64;
    let y0 = y[..kstep].iter().sum::<f64>() / kstep as f64;
    // Noise from first differences before the step (robust to a slow drift).
    let noise_std = if kstep >= 3 {
        let d: Vec<f64> = y[..kstep].windows(2).map(|w| w[1] - w[0]).collect();
        (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64 / 2.0).sqrt()
    } else {
        0.0
    };
    // Values whose squares overflow make every least-squares number meaningless (K = -inf).
    for (name, x) in [("input", u), ("output", y)] {
        if let Some(v) = x.iter().find(|v| !v.is_finite() || v.abs() > MAX_MAGNITUDE) {
            return Err(bad(format!(
                "the {name} reaches {v:e}; values beyond {MAX_MAGNITUDE:e} overflow the sums of squares: rescale the {name} (e.g. to metres or to a deviation from its mean)"
            )));
        }
    }
    let tail = (n - kstep).clamp(1, 5);
    let y_end = y[n - tail..].iter().sum::<f64>() / tail as f64;
    // An output that does not move (constant, or changing by rounding only) has no step
    // response: its "fit" would be 100 % with a gain of 1e-18 and infinite deviations.
    let scale = y0.abs().max(y_end.abs());
    let change = (y_end - y0).abs();
    if !(change > noise_std && change > 1e-9 * scale) {
        return Err(bad(format!(
            "the output does not respond to the step: it changes by {change:.3e} from {y0:.6e}, within its noise (sd {noise_std:.3e}) or its rounding; check that the output column is the level that the input moves"
        )));
    }
    let band = (4.0 * noise_std).max(0.02 * (y_end - y0).abs());
    let first_out = (kstep..n)
        .find(|&k| (y[k] - y0).abs() > band)
        .unwrap_or(kstep);
    let delay_estimate_s = (t_s[first_out] - t0 - ts).max(0.0);
    let duration = t_s[n - 1] - t0;
    let k0 = (y_end - y0) / du;
    // 63 % time for the time-constant start.
    let target = y0 + 0.632 * (y_end - y0);
    let k63 = (first_out..n)
        .find(|&k| (y[k] - y0).abs() >= (target - y0).abs())
        .unwrap_or(n - 1);
    let tau63 = (t_s[k63] - t0 - delay_estimate_s).max(ts);
    let mut fits = Vec::new();
    for model in [StepModel::Fopdt, StepModel::Sopdt, StepModel::Ipdt] {
        let (x0, lo, hi): (Vec<f64>, Vec<f64>, Vec<f64>) = match model {
            StepModel::Fopdt => (
                vec![k0, tau63, delay_estimate_s, y0],
                vec![f64::NEG_INFINITY, 1e-3 * ts, 0.0, f64::NEG_INFINITY],
                vec![f64::INFINITY, 100.0 * duration, duration, f64::INFINITY],
            ),
            StepModel::Sopdt => (
                vec![
                    k0,
                    0.8 * tau63,
                    0.2 * tau63,
                    (delay_estimate_s - 0.2 * tau63).max(0.0),
                    y0,
                ],
                vec![
                    f64::NEG_INFINITY,
                    1e-3 * ts,
                    1e-3 * ts,
                    0.0,
                    f64::NEG_INFINITY,
                ],
                vec![
                    f64::INFINITY,
                    100.0 * duration,
                    100.0 * duration,
                    duration,
                    f64::INFINITY,
                ],
            ),
            StepModel::Ipdt => {
                let slope = (y_end - y0) / du / (duration - delay_estimate_s).max(ts);
                (
                    vec![slope, delay_estimate_s, y0],
                    vec![f64::NEG_INFINITY, 0.0, f64::NEG_INFINITY],
                    vec![f64::INFINITY, duration, f64::INFINITY],
                )
            }
        };
        let f = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|k| response(model, x, t0, du, t_s[k]) - y[k])
                .collect()
        };
        let r = levenberg_marquardt(&f, &x0, &lo, &hi);
        let mut x = r.x.clone();
        let p = x.len();
        let sigma2 = r.cost / (n - p).max(1) as f64;
        let jtj = r.jacobian.transpose() * &r.jacobian;
        let cov = jtj.clone().try_inverse().map(|m| m * sigma2);
        let mut std: Vec<f64> = (0..p)
            .map(|i| {
                cov.as_ref()
                    .map_or(f64::INFINITY, |c| c[(i, i)].max(0.0).sqrt())
            })
            .collect();
        if model == StepModel::Sopdt && x[2] > x[1] {
            x.swap(1, 2);
            std.swap(1, 2);
        }
        let fitted: Vec<f64> = (0..n)
            .map(|k| response(model, &x, t0, du, t_s[k]))
            .collect();
        let fit_percent = crate::validate::fit_percent(y, &fitted);
        let tcs = match model {
            StepModel::Fopdt => vec![x[1]],
            StepModel::Sopdt => vec![x[1], x[2]],
            StepModel::Ipdt => vec![],
        };
        let mut names = vec!["gain".to_string()];
        for i in 0..tcs.len() {
            names.push(format!("T{}", i + 1));
        }
        names.push("delay_s".into());
        names.push("initial_level".into());
        fits.push(StepFit {
            model,
            gain: x[0],
            time_constants_s: tcs,
            delay_s: x[p - 2],
            initial_level: x[p - 1],
            std,
            std_names: names,
            rms_residual: (r.cost / n as f64).sqrt(),
            fit_percent,
            aic: (r.cost / n as f64).max(1e-300).ln() + 2.0 * p as f64 / n as f64,
            converged: r.converged,
        });
    }
    let best = fits
        .iter()
        .min_by(|a, b| a.aic.total_cmp(&b.aic))
        .map(|f| (f.model, f.delay_s))
        .unwrap_or((StepModel::Fopdt, delay_estimate_s));
    Ok(StepAnalysis {
        step_time_s: t0,
        step_size: du,
        delay_estimate_s,
        noise_std,
        recommended: best.0,
        recommended_nk: (best.1 / ts).floor() as usize + 1,
        fits,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_data::rng::Rng;

    #[test]
    fn an_output_that_does_not_move_or_overflows_is_refused() {
        let n = 200;
        let t: Vec<f64> = (0..n).map(|k| 60.0 * k as f64).collect();
        let u: Vec<f64> = (0..n).map(|k| if k < 20 { 0.0 } else { 10.0 }).collect();
        // Constant, and constant up to rounding (0.1 + 0.2 is not 0.3).
        for y in [
            vec![1.0; n],
            (0..n)
                .map(|k| if k % 2 == 0 { 0.3 } else { 0.1 + 0.2 })
                .collect(),
        ] {
            let e = analyse_step(&t, &u, &y).unwrap_err().to_string();
            assert!(e.contains("does not respond"), "{e}");
        }
        let y: Vec<f64> = (0..n)
            .map(|k| if k % 2 == 0 { 1e308 } else { -1e308 })
            .collect();
        let e = analyse_step(&t, &u, &y).unwrap_err().to_string();
        assert!(e.contains("rescale the output"), "{e}");
        // A small but clean response (1e-6 on a level of 100) is still a step.
        let y: Vec<f64> = (0..n)
            .map(|k| {
                100.0
                    + if k < 20 {
                        0.0
                    } else {
                        1e-6 * (1.0 - (-((k - 20) as f64) / 10.0).exp())
                    }
            })
            .collect();
        assert!(analyse_step(&t, &u, &y).is_ok());
    }

    /// A simulated SOPDT step test with the Bocal's dynamics (K = 0.04 per cm, T1 = 880 s,
    /// T2 = 81 s, tau = 330 s — a delay off the 60-s grid), a 100-cm step at 600 s, 4 h at
    /// 60 s, white noise of 0.02 (0.5 % of the 4-unit response). Tolerances: every estimate
    /// within 3.5 of its reported standard deviations, and within stated fractions.
    #[test]
    fn recovers_a_simulated_sopdt() {
        let (k, t1, t2, tau) = (0.04, 880.0, 81.0, 330.0);
        let n = 240;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 60.0).collect();
        let u: Vec<f64> = t
            .iter()
            .map(|&ti| if ti >= 600.0 { 100.0 } else { 0.0 })
            .collect();
        let mut rng = Rng::new(7);
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| {
                2.0 + response(StepModel::Sopdt, &[k, t1, t2, tau, 0.0], 600.0, 100.0, ti)
                    + 0.02 * rng.normal()
            })
            .collect();
        let a = analyse_step(&t, &u, &y).unwrap();
        assert_eq!(a.step_time_s, 600.0);
        assert!((a.step_size - 100.0).abs() < 1e-12);
        let s = a.fits.iter().find(|f| f.model == StepModel::Sopdt).unwrap();
        assert!(s.converged);
        let truth = [k, t1, t2, tau, 2.0];
        let est = [
            s.gain,
            s.time_constants_s[0],
            s.time_constants_s[1],
            s.delay_s,
            s.initial_level,
        ];
        let frac = [0.02, 0.10, 0.5, 0.15, 0.01];
        for i in 0..5 {
            assert!(
                (est[i] - truth[i]).abs() < 3.5 * s.std[i],
                "{}: {} vs {} (sd {})",
                s.std_names[i],
                est[i],
                truth[i],
                s.std[i]
            );
            assert!(
                (est[i] - truth[i]).abs() < frac[i] * truth[i].abs(),
                "{}: {} vs {}",
                s.std_names[i],
                est[i],
                truth[i]
            );
        }
        assert_eq!(a.recommended, StepModel::Sopdt);
        assert_eq!(a.recommended_nk, 6);
        // FOPDT fits worse; IPDT much worse on a self-regulating pool.
        let f = a.fits.iter().find(|f| f.model == StepModel::Fopdt).unwrap();
        let i = a.fits.iter().find(|f| f.model == StepModel::Ipdt).unwrap();
        assert!(f.aic > s.aic && i.aic > f.aic);
    }

    #[test]
    fn not_a_step() {
        let t: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let u: Vec<f64> = t.iter().map(|x| (x / 5.0).sin()).collect();
        let y = u.clone();
        assert!(matches!(
            analyse_step(&t, &u, &y),
            Err(IdentError::NotAStep { .. })
        ));
        let u = vec![1.0; 50];
        assert!(analyse_step(&t, &u, &y).is_err());
    }
}
