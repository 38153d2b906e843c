//! Synthetic experiments with a known truth: paper 000's Bocal model and its PRBS.
//!
//! The benchmark case of the project: eq. (17) of paper 000 (the Bocal pool of the Aragon
//! Imperial Canal),
//! `A = 1 - 1.412 q^-1 + 0.4464 q^-2`, `B = 0.01232 - 0.01094 q^-1`, `nk = 6`,
//! `C = 1 - 0.9772 q^-1 + 0.1741 q^-2`, at `Ts = 60 s`, driven by the paper's PRBS
//! (±100 cm, switching on multiples of 600 s, holds of at most 3000 s) for 7 hours
//! (420 samples), with white innovations `e ~ N(0, 0.05^2)` and zero initial conditions.

use crate::model::{Orders, PolyModel, Structure};
use canalid_data::{rng::Rng, DataError, PrbsSpec};

/// Paper 000's eq. (17) as printed: ARMAX(2, 2, 2, 6) at 60 s.
pub fn paper000_eq17() -> PolyModel {
    PolyModel::from_theta(
        Structure::Armax,
        Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        },
        60.0,
        &[-1.412, 0.4464, 0.01232, -0.01094, -0.9772, 0.1741],
    )
}

/// Paper 000's PRBS: ±100 cm, base interval 600 s, longest hold 3000 s, 7 h at 60 s.
pub fn paper000_prbs(seed: u64) -> PrbsSpec {
    PrbsSpec {
        amplitude: 100.0,
        base_interval_s: 600.0,
        max_hold_s: 3000.0,
        duration_s: 25_200.0,
        sample_time_s: 60.0,
        seed,
    }
}

/// A simulated experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    /// Input.
    pub u: Vec<f64>,
    /// Measured output (noise-free output plus noise).
    pub y: Vec<f64>,
    /// Output without noise.
    pub y_clean: Vec<f64>,
    /// The innovations `e`.
    pub e: Vec<f64>,
}

/// Simulates `model` (its full noise model `C/(A D)`) for the input `u`, with innovations of
/// standard deviation `noise_std` drawn from `Rng::new(noise_seed)`.
pub fn simulate_with_noise(
    model: &PolyModel,
    u: &[f64],
    noise_std: f64,
    noise_seed: u64,
) -> Experiment {
    let mut rng = Rng::new(noise_seed);
    let e: Vec<f64> = (0..u.len()).map(|_| noise_std * rng.normal()).collect();
    let y_clean = model.simulate(u);
    let noise = canalid_lti::filtered(&model.c, &canalid_lti::poly::mul(&model.a, &model.d), &e);
    let y = y_clean.iter().zip(&noise).map(|(a, b)| a + b).collect();
    Experiment {
        u: u.to_vec(),
        y,
        y_clean,
        e,
    }
}

/// The Bocal experiment: eq. (17) driven by the paper's PRBS (seed `seed`) with noise
/// `N(0, 0.05^2)` (noise seed derived from `seed`).
pub fn bocal_experiment(seed: u64) -> Result<Experiment, DataError> {
    let u = paper000_prbs(seed).generate()?;
    Ok(simulate_with_noise(
        &paper000_eq17(),
        &u,
        0.05,
        seed ^ 0x5EED_0000_0000_0001,
    ))
}

/// Paper 000's eq. (17) moved to another operating point, a stand-in for the flow regimes
/// of eq. (20): both pole time constants (880 s and 81 s) multiplied by `time_scale`, the
/// static gain by `gain_scale`, the delay set to `nk` samples; the zero of `B` and the
/// noise model `C` stay those of eq. (17). `(1, 1, 6)` is eq. (17) itself (to rounding).
///
/// Each pole `z = e^{-Ts/T}` of `A` becomes `z^(1/time_scale)`, and `B` is scaled so that
/// `B(1)/A(1)` is `gain_scale` times eq. (17)'s.
///
/// ```
/// use canalid_ident::synthetic::{paper000_eq17, paper000_operating_point};
/// let m = paper000_operating_point(1.5, 1.2, 7);
/// let k = |m: &canalid_ident::PolyModel| m.b.iter().sum::<f64>() / m.a.iter().sum::<f64>();
/// assert!((k(&m) / k(&paper000_eq17()) - 1.2).abs() < 1e-12);
/// assert_eq!(m.orders.nk, 7);
/// ```
///
/// # Panics
/// If `time_scale` or `gain_scale` is not a positive finite number (a programming error).
pub fn paper000_operating_point(time_scale: f64, gain_scale: f64, nk: usize) -> PolyModel {
    assert!(
        time_scale.is_finite() && time_scale > 0.0 && gain_scale.is_finite() && gain_scale > 0.0,
        "the scales must be positive"
    );
    let base = paper000_eq17();
    // A = 1 + a1 q^-1 + a2 q^-2 with real roots (a1^2 > 4 a2 for eq. 17).
    let (a1, a2) = (base.a[1], base.a[2]);
    let disc = (a1 * a1 - 4.0 * a2).sqrt();
    let (z1, z2) = ((-a1 + disc) / 2.0, (-a1 - disc) / 2.0);
    let (w1, w2) = (z1.powf(1.0 / time_scale), z2.powf(1.0 / time_scale));
    let a = [1.0, -(w1 + w2), w1 * w2];
    let gain_ratio = gain_scale * a.iter().sum::<f64>() / base.a.iter().sum::<f64>();
    let b: Vec<f64> = base.b.iter().map(|x| x * gain_ratio).collect();
    let mut theta = vec![a[1], a[2]];
    theta.extend(&b);
    theta.extend(&base.c[1..]);
    PolyModel::from_theta(
        Structure::Armax,
        Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk,
            ..Default::default()
        },
        base.sample_time_s,
        &theta,
    )
}
