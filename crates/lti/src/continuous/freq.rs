//! Frequency response: magnitude, and phase with the delay, unwrapped.

use super::quasi::QuasiTf;
use super::tf::Tf;
use super::ModelError;
use serde::Serialize;

/// The frequency response on a grid.
#[derive(Clone, Debug, Serialize)]
pub struct FreqResponse {
    /// Angular frequencies (rad/s), increasing.
    pub w: Vec<f64>,
    /// `|G(jw)|`.
    pub magnitude: Vec<f64>,
    /// `20 log10 |G(jw)|`.
    pub magnitude_db: Vec<f64>,
    /// `arg G(jw)` in degrees, delay `-w tau` included, continuous in `w`.
    pub phase_deg: Vec<f64>,
}

/// `points` angular frequencies spaced logarithmically from `w_min` to `w_max`.
pub fn log_grid(w_min: f64, w_max: f64, points: usize) -> Result<Vec<f64>, ModelError> {
    if !(w_min.is_finite() && w_max.is_finite() && w_min > 0.0 && w_max > w_min) {
        return Err(ModelError::InvalidArgument {
            name: "frequency range",
            value: w_min,
            reason: format!("need 0 < w_min < w_max (got {w_min} and {w_max} rad/s)"),
        });
    }
    if points < 2 {
        return Err(ModelError::InvalidArgument {
            name: "points",
            value: points as f64,
            reason: "at least 2 frequencies".into(),
        });
    }
    let (a, b) = (w_min.ln(), w_max.ln());
    Ok((0..points)
        .map(|k| (a + (b - a) * k as f64 / (points - 1) as f64).exp())
        .collect())
}

/// The frequency response of `g` at the (increasing, positive) frequencies `w`.
///
/// The phase is computed without the delay, unwrapped along `w` (a jump of more than 180°
/// between neighbours is taken as a wrap) and anchored at low frequency on the asymptote
/// `arg G(jw) -> arg(c_n/c_d) + 90° (q_n - q_d)` of the lowest terms `c_n s^{q_n}`,
/// `c_d s^{q_d}`; the delay's `-w tau` (in degrees) is then added exactly, so it never wraps.
/// The grid must resolve the phase: two neighbours more than 180° apart (a lightly damped
/// resonance between two points) cannot be unwrapped from samples.
pub fn freq_response(g: &Tf, w: &[f64]) -> Result<FreqResponse, ModelError> {
    if w.is_empty()
        || w.iter().any(|x| !(x.is_finite() && *x > 0.0))
        || w.windows(2).any(|p| p[1] <= p[0])
    {
        return Err(ModelError::InvalidArgument {
            name: "frequencies",
            value: f64::NAN,
            reason: "frequencies must be positive, finite and increasing".into(),
        });
    }
    let rational = g.without_delay();
    let vals: Vec<_> = w.iter().map(|&x| rational.eval_jw(x)).collect();
    let magnitude: Vec<f64> = vals.iter().map(|v| v.norm()).collect();
    let magnitude_db = magnitude.iter().map(|m| 20.0 * m.log10()).collect();
    let mut phase = Vec::with_capacity(w.len());
    let mut prev = 0.0;
    for (k, v) in vals.iter().enumerate() {
        let raw = v.arg().to_degrees();
        let p = if k == 0 {
            // Anchor: the branch nearest the low-frequency asymptote.
            let anchor = low_frequency_phase(g);
            raw + 360.0 * ((anchor - raw) / 360.0).round()
        } else {
            raw + 360.0 * ((prev - raw) / 360.0).round()
        };
        phase.push(p);
        prev = p;
    }
    let phase_deg = phase
        .iter()
        .zip(w)
        .map(|(p, x)| p - (x * g.delay).to_degrees())
        .collect();
    Ok(FreqResponse {
        w: w.to_vec(),
        magnitude,
        magnitude_db,
        phase_deg,
    })
}

/// The phase (degrees) of `G(jw)` without delay as `w -> 0`.
fn low_frequency_phase(g: &Tf) -> f64 {
    match (g.num.lowest(), g.den.lowest()) {
        (Some(n), Some(d)) => {
            let sign = if n.coef / d.coef < 0.0 { -180.0 } else { 0.0 };
            sign + 90.0 * (n.power - d.power)
        }
        _ => 0.0,
    }
}

/// The frequency response of a quasi-rational model (an interconnection of delayed blocks).
///
/// The delays cannot be taken out as one `-w tau`, so the phase is unwrapped along `w` by
/// continuity: between two grid points it is followed on sub-steps short enough that no
/// delay turns by more than 0.5 rad (`tau_max dw <= 0.5`), and anchored at the first point
/// on the low-frequency asymptote of the lowest terms (every `e^{-tau s}` is 1 at `s = 0`).
/// At most 100000 sub-steps per interval (a coarser grid is an error).
pub fn quasi_freq_response(g: &QuasiTf, w: &[f64]) -> Result<FreqResponse, ModelError> {
    if w.is_empty()
        || w.iter().any(|x| !(x.is_finite() && *x > 0.0))
        || w.windows(2).any(|p| p[1] <= p[0])
    {
        return Err(ModelError::InvalidArgument {
            name: "frequencies",
            value: f64::NAN,
            reason: "frequencies must be positive, finite and increasing".into(),
        });
    }
    let tau_max = g.max_delay();
    let anchor = g.low_frequency_phase().to_degrees();
    let mut magnitude = Vec::with_capacity(w.len());
    let mut phase_deg = Vec::with_capacity(w.len());
    let unwrap = |raw: f64, prev: f64| raw + 360.0 * ((prev - raw) / 360.0).round();
    let mut prev = 0.0;
    for (k, &x) in w.iter().enumerate() {
        if k == 0 {
            prev = unwrap(g.eval_jw(x).arg().to_degrees(), anchor);
        } else {
            let a = w[k - 1];
            let sub = ((tau_max * (x - a) / 0.5).ceil() as usize).max(1);
            if sub > 100_000 {
                return Err(ModelError::InvalidArgument {
                    name: "frequencies",
                    value: x - a,
                    reason: format!(
                        "the grid is too coarse to follow the phase of delays up to {tau_max} s; use more points"
                    ),
                });
            }
            for j in 1..=sub {
                let wj = a + (x - a) * j as f64 / sub as f64;
                prev = unwrap(g.eval_jw(wj).arg().to_degrees(), prev);
            }
        }
        magnitude.push(g.eval_jw(x).norm());
        phase_deg.push(prev);
    }
    let magnitude_db = magnitude.iter().map(|m| 20.0 * m.log10()).collect();
    Ok(FreqResponse {
        w: w.to_vec(),
        magnitude,
        magnitude_db,
        phase_deg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::parse;

    #[test]
    fn first_order_with_delay_against_closed_form() {
        // K/(1+Ts) e^{-tau s}: |G| = K/sqrt(1+w^2T^2), phase = -atan(wT) - w tau.
        let g = parse("2/(1+5s)e^{-3s}").unwrap();
        let w = log_grid(1e-3, 1e2, 400).unwrap();
        let f = freq_response(&g, &w).unwrap();
        for (k, x) in w.iter().enumerate() {
            let m = 2.0 / (1.0 + x * x * 25.0).sqrt();
            let p = -(x * 5.0).atan().to_degrees() - (x * 3.0).to_degrees();
            assert!((f.magnitude[k] - m).abs() < 1e-13, "w={x}");
            assert!(
                (f.phase_deg[k] - p).abs() < 1e-9,
                "w={x}: {} vs {p}",
                f.phase_deg[k]
            );
        }
        // The delay makes the phase go far past -180° without a jump.
        assert!(f.phase_deg.last().unwrap() < &-10000.0);
    }

    #[test]
    fn fractional_and_integrator_asymptotes() {
        // 1/(1+T s^alpha): at low frequency phase -> 0, at high -> -90 alpha.
        let g = parse("1/(1+4s^0.91)").unwrap();
        let f = freq_response(&g, &[1e-6, 1e6]).unwrap();
        assert!(f.phase_deg[0].abs() < 1e-3);
        assert!((f.phase_deg[1] + 81.9).abs() < 1e-3);
        // Exact value at w = 1: 1/(1 + 4 e^{i 0.91 pi/2}).
        let v = 1.0
            / (num_complex::Complex64::new(1.0, 0.0)
                + 4.0
                    * num_complex::Complex64::from_polar(1.0, 0.91 * std::f64::consts::FRAC_PI_2));
        let f1 = freq_response(&g, &[1.0]).unwrap();
        assert!((f1.magnitude[0] - v.norm()).abs() < 1e-14);
        assert!((f1.phase_deg[0] - v.arg().to_degrees()).abs() < 1e-12);
        // PI controller (1.051 s + 0.3175)/s: -90° at low frequency, 0° at high.
        let pi = parse("(1.051*s+0.3175)/s").unwrap();
        let f = freq_response(&pi, &log_grid(1e-5, 1e5, 50).unwrap()).unwrap();
        assert!((f.phase_deg[0] + 90.0).abs() < 1e-2);
        assert!(f.phase_deg[49].abs() < 1e-2);
        // A negative gain starts at -180°, and a double lag ends at -360°.
        let g = parse("-0.3563/(1+2.7s^1.03)").unwrap();
        let f = freq_response(&g, &log_grid(1e-4, 1e4, 200).unwrap()).unwrap();
        // At 1e-4 rad/s the lag is still 2.7 w^1.03 sin(1.03 pi/2) rad = 0.0117°.
        assert!(
            (f.phase_deg[0] + 180.0 + 0.0117).abs() < 1e-3,
            "{:?}",
            &f.phase_deg[..3]
        );
        assert!((f.phase_deg[199] + 180.0 + 92.7).abs() < 1e-2);
        assert!(log_grid(1.0, 1.0, 3).is_err());
    }

    #[test]
    fn quasi_response_of_a_single_block_equals_the_tf_one() {
        // A Tf read as a quasi-rational model: same magnitude and the same unwrapped phase
        // (here the delay is followed by continuity instead of added analytically).
        let g = parse("-0.3563/(1+2.7s^1.03)*exp(-5.4*s)").unwrap();
        let w = log_grid(1e-3, 30.0, 300).unwrap();
        let a = freq_response(&g, &w).unwrap();
        let b = quasi_freq_response(&QuasiTf::from_tf(&g), &w).unwrap();
        for k in 0..w.len() {
            assert!((a.magnitude[k] - b.magnitude[k]).abs() < 1e-13 * a.magnitude[k]);
            assert!((a.phase_deg[k] - b.phase_deg[k]).abs() < 1e-9, "w {}", w[k]);
        }
        // Two delayed paths: the phase is continuous (no jump above 180° between samples).
        let q =
            crate::continuous::parse_quasi("2/(1+3*s)*exp(-1*s) + 0.5/(1+s)*exp(-4*s)").unwrap();
        let f = quasi_freq_response(&q, &w).unwrap();
        assert!(f.phase_deg[0].abs() < 1.0);
        assert!(f.phase_deg.windows(2).all(|p| (p[1] - p[0]).abs() < 180.0));
    }
}
