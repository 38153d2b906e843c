//! The model set `U_p` of paper 000's eq. (2) and what it implies for responses.
//!
//! `U_p = { theta : (theta - theta_hat)^T P^-1 (theta - theta_hat) <= rho }`, with `P` the
//! parameter covariance and `rho` the chi-square quantile with `d` degrees of freedom at the
//! chosen probability (the estimate is asymptotically normal, so `theta` lies in `U_p` with
//! that probability).
//!
//! Confidence bands on the step and frequency responses are pointwise percentiles over
//! `n` parameter vectors drawn from `N(theta_hat, P)` (samples whose model is unstable are
//! counted and dropped). Ellipses for a parameter pair are the 2-D marginal region
//! `{x : x^T P_2^-1 x <= chi2_2(p)}`.

use crate::model::PolyModel;
use canalid_data::rng::Rng;
use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// The chi-square quantile `rho` of eq. (2) for `dof` parameters at `probability`.
pub fn rho(probability: f64, dof: usize) -> f64 {
    ChiSquared::new(dof.max(1) as f64)
        .map(|c| c.inverse_cdf(probability))
        .unwrap_or(f64::NAN)
}

/// A band: nominal curve with lower and upper pointwise percentiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Abscissae (time in s, or frequency in rad/s).
    pub x: Vec<f64>,
    /// The nominal model's values.
    pub nominal: Vec<f64>,
    /// Lower percentile.
    pub lower: Vec<f64>,
    /// Upper percentile.
    pub upper: Vec<f64>,
}

/// An ellipse of a parameter pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ellipse {
    /// Parameter names.
    pub pair: [String; 2],
    /// Centre.
    pub center: [f64; 2],
    /// Boundary points.
    pub x: Vec<f64>,
    /// Boundary points.
    pub y: Vec<f64>,
}

/// Everything about the model set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UncertaintyReport {
    /// Probability of the set and of the bands.
    pub probability: f64,
    /// Free parameters.
    pub dof: usize,
    /// `rho` of eq. (2).
    pub rho: f64,
    /// Parameter vectors drawn.
    pub samples: usize,
    /// Of which unstable (dropped from the bands).
    pub unstable_samples: usize,
    /// Step response (per unit step of the input) with its band.
    pub step: Band,
    /// Magnitude of the frequency response, dB.
    pub magnitude_db: Band,
    /// Phase, degrees (delay included, unwrapped).
    pub phase_deg: Band,
    /// Ellipses of the requested pairs.
    pub ellipses: Vec<Ellipse>,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let i = pos.floor() as usize;
    let f = pos - i as f64;
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

fn freq_response(m: &PolyModel, w: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let num = m.b_delayed();
    let den = m.g_denominator();
    let mut mags = Vec::with_capacity(w.len());
    let mut phases = Vec::with_capacity(w.len());
    let mut prev = 0.0;
    for (k, &wi) in w.iter().enumerate() {
        let z1 = Complex64::from_polar(1.0, -wi * m.sample_time_s); // q^-1 on the unit circle
        let ev = |p: &[f64]| {
            p.iter()
                .rev()
                .fold(Complex64::new(0.0, 0.0), |acc, &c| acc * z1 + c)
        };
        let g = ev(&num) / ev(&den);
        mags.push(20.0 * g.norm().log10());
        let mut ph = g.arg().to_degrees();
        if k > 0 {
            while ph - prev > 180.0 {
                ph -= 360.0;
            }
            while ph - prev < -180.0 {
                ph += 360.0;
            }
        }
        prev = ph;
        phases.push(ph);
    }
    (mags, phases)
}

/// The model set's bands and ellipses.
///
/// `pairs` are index pairs into the parameter vector. `horizon_s` is the step horizon.
///
/// # Panics
/// If `covariance` is not `d x d` for the model's `d` parameters (a programming error).
pub fn uncertainty(
    model: &PolyModel,
    covariance: &DMatrix<f64>,
    probability: f64,
    samples: usize,
    horizon_s: f64,
    pairs: &[(usize, usize)],
    seed: u64,
) -> Option<UncertaintyReport> {
    let theta = model.theta();
    let d = theta.len();
    assert_eq!(covariance.nrows(), d);
    let chol = covariance.clone().cholesky()?;
    let l = chol.l();
    let ts = model.sample_time_s;
    let n_steps = ((horizon_s / ts).ceil() as usize).max(2);
    let u = vec![1.0; n_steps];
    let t: Vec<f64> = (0..n_steps).map(|k| k as f64 * ts).collect();
    let nyq = std::f64::consts::PI / ts;
    let w: Vec<f64> = (0..200)
        .map(|k| nyq * 1e-4 * (1e4f64).powf(k as f64 / 199.0))
        .collect();
    let nominal_step = model.simulate(&u);
    let (nom_mag, nom_ph) = freq_response(model, &w);
    let mut rng = Rng::new(seed);
    let mut steps: Vec<Vec<f64>> = Vec::with_capacity(samples);
    let mut mags: Vec<Vec<f64>> = Vec::with_capacity(samples);
    let mut phs: Vec<Vec<f64>> = Vec::with_capacity(samples);
    let mut unstable = 0;
    for _ in 0..samples {
        let z = nalgebra::DVector::from_iterator(d, (0..d).map(|_| rng.normal()));
        let dt = &l * z;
        let th: Vec<f64> = theta.iter().zip(dt.iter()).map(|(a, b)| a + b).collect();
        let m = PolyModel::from_theta(model.structure, model.orders, ts, &th);
        if !m.is_stable() {
            unstable += 1;
            continue;
        }
        steps.push(m.simulate(&u));
        let (mg, ph) = freq_response(&m, &w);
        // Keep each sample's phase on the nominal branch at the lowest frequency.
        let shift = ((nom_ph[0] - ph[0]) / 360.0).round() * 360.0;
        mags.push(mg);
        phs.push(ph.iter().map(|p| p + shift).collect());
    }
    let (qlo, qhi) = ((1.0 - probability) / 2.0, (1.0 + probability) / 2.0);
    let band = |x: Vec<f64>, nominal: Vec<f64>, curves: &[Vec<f64>]| {
        let mut lower = Vec::with_capacity(x.len());
        let mut upper = Vec::with_capacity(x.len());
        for k in 0..x.len() {
            let mut col: Vec<f64> = curves
                .iter()
                .map(|c| c[k])
                .filter(|v| v.is_finite())
                .collect();
            col.sort_by(f64::total_cmp);
            lower.push(percentile(&col, qlo));
            upper.push(percentile(&col, qhi));
        }
        Band {
            x,
            nominal,
            lower,
            upper,
        }
    };
    let names = model.parameter_names();
    let r2 = rho(probability, 2);
    let ellipses = pairs
        .iter()
        .filter(|(i, j)| *i < d && *j < d && i != j)
        .map(|&(i, j)| {
            let (a, b, c) = (covariance[(i, i)], covariance[(i, j)], covariance[(j, j)]);
            // x = center + sqrt(r2) L2 [cos t, sin t] with L2 the Cholesky factor of P_2.
            let l11 = a.max(0.0).sqrt();
            let l21 = if l11 > 0.0 { b / l11 } else { 0.0 };
            let l22 = (c - l21 * l21).max(0.0).sqrt();
            let k = r2.sqrt();
            let (mut xs, mut ys) = (Vec::new(), Vec::new());
            for s in 0..=128 {
                let ang = 2.0 * std::f64::consts::PI * s as f64 / 128.0;
                let (co, si) = (ang.cos(), ang.sin());
                xs.push(theta[i] + k * l11 * co);
                ys.push(theta[j] + k * (l21 * co + l22 * si));
            }
            Ellipse {
                pair: [names[i].clone(), names[j].clone()],
                center: [theta[i], theta[j]],
                x: xs,
                y: ys,
            }
        })
        .collect();
    Some(UncertaintyReport {
        probability,
        dof: d,
        rho: rho(probability, d),
        samples,
        unstable_samples: unstable,
        step: band(t, nominal_step, &steps),
        magnitude_db: band(w.clone(), nom_mag, &mags),
        phase_deg: band(w, nom_ph, &phs),
        ellipses,
    })
}

/// One parameter vector of [`ellipsoid_boundary`].
#[derive(Clone, Debug, PartialEq)]
pub struct BoundarySample {
    /// The parameter vector, in [`PolyModel::theta`] order.
    pub theta: Vec<f64>,
    /// `(theta - theta0)' P^-1 (theta - theta0)`, `rho` up to rounding (`None` when the full
    /// covariance is not positive definite).
    pub quadratic_form: Option<f64>,
    /// The model of `theta`.
    pub model: PolyModel,
}

/// Samples of the boundary of eq. (2)'s ellipsoid, and how they were drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct EllipsoidBoundary {
    /// `rho` of eq. (2): the chi-square quantile with `dof` degrees of freedom.
    pub rho: f64,
    /// Free parameters `d`.
    pub dof: usize,
    /// Indices (into `theta`) of the plant parameters (`a`, `b`, `f`).
    pub plant_parameters: Vec<usize>,
    /// The samples, in the order drawn.
    pub samples: Vec<BoundarySample>,
}

/// `samples` parameter vectors on the boundary of the ellipsoid of eq. (2) of paper 000,
/// `(theta - theta0)' P^-1 (theta - theta0) <= rho`, `rho` the chi-square quantile with
/// `d = dim theta` degrees of freedom at `probability`.
///
/// The plant `B/(A F)` depends only on the `a`, `b`, `f` parameters: the plants of the set
/// are those of the ellipsoid's projection on them, `dp' P_pp^-1 dp <= rho` (same `rho`),
/// and the worst cases sit on its boundary. Each sample is `dp = sqrt(rho) L_pp z/|z|`
/// (`L_pp` the Cholesky factor of `P_pp`, `z` standard normal from [`Rng::new`]`(seed)`:
/// directions uniform in the coordinates where the ellipsoid is a sphere), with the noise
/// parameters (`c`, `d`) at their conditional mean `P_np P_pp^-1 dp`: that point of the full
/// ellipsoid's boundary (quadratic form exactly `rho`) is the one whose plant is `dp` (for
/// ARX and OE every parameter is a plant parameter). The same seed gives the same samples.
///
/// Errors: [`crate::IdentError::NoEllipsoid`] (named `label`) when `covariance` is not
/// finite, not `d x d`, or not positive definite on the plant parameters.
pub fn ellipsoid_boundary(
    model: &PolyModel,
    covariance: &DMatrix<f64>,
    probability: f64,
    samples: usize,
    seed: u64,
    label: &str,
) -> Result<EllipsoidBoundary, crate::IdentError> {
    use nalgebra::DVector;
    let no = |message: &str| crate::IdentError::NoEllipsoid {
        label: label.to_string(),
        message: message.to_string(),
    };
    let theta0 = model.theta();
    let d = theta0.len();
    if covariance.nrows() != d || covariance.ncols() != d {
        return Err(no("its size is not the number of parameters"));
    }
    if !covariance.iter().all(|v| v.is_finite()) {
        return Err(no("some parameters are not identifiable"));
    }
    let names = model.parameter_names();
    let (plant_idx, noise_idx): (Vec<usize>, Vec<usize>) =
        (0..d).partition(|&i| matches!(names[i].chars().next(), Some('a' | 'b' | 'f')));
    let np = plant_idx.len();
    let ppp = DMatrix::from_fn(np, np, |i, j| covariance[(plant_idx[i], plant_idx[j])]);
    let pnp = DMatrix::from_fn(noise_idx.len(), np, |i, j| {
        covariance[(noise_idx[i], plant_idx[j])]
    });
    let chol = ppp
        .cholesky()
        .ok_or_else(|| no("not positive definite on the plant parameters"))?;
    let l = chol.l();
    let full = covariance.clone().cholesky();
    let rho = rho(probability, d);
    let mut rng = Rng::new(seed);
    let mut out = Vec::with_capacity(samples);
    for _ in 0..samples {
        let z = loop {
            let z = DVector::from_fn(np, |_, _| rng.normal());
            if z.norm() > 0.0 {
                break z;
            }
        };
        let dp = &l * &z * (rho.sqrt() / z.norm());
        let dn = &pnp * chol.solve(&dp);
        let mut theta = theta0.clone();
        for (i, &j) in plant_idx.iter().enumerate() {
            theta[j] += dp[i];
        }
        for (i, &j) in noise_idx.iter().enumerate() {
            theta[j] += dn[i];
        }
        let dx = DVector::from_fn(d, |i, _| theta[i] - theta0[i]);
        let quadratic_form = full.as_ref().map(|c| dx.dot(&c.solve(&dx)));
        let m = PolyModel::from_theta(model.structure, model.orders, model.sample_time_s, &theta);
        out.push(BoundarySample {
            theta,
            quadratic_form,
            model: m,
        });
    }
    Ok(EllipsoidBoundary {
        rho,
        dof: d,
        plant_parameters: plant_idx,
        samples: out,
    })
}

/// One member of an [`EllipsoidSet`]: the centre or a boundary sample, with whether it
/// could be evaluated.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EllipsoidMemberReport {
    /// `centre` or `sample k`.
    pub name: String,
    /// `ok`, `no-continuous-equivalent` or `open-loop-unstable`.
    pub status: &'static str,
    /// Why it is not `ok`.
    pub reason: Option<String>,
    /// The parameter vector, in [`PolyModel::theta`] order.
    pub theta: Vec<f64>,
    /// Its quadratic form (`rho` on the boundary, 0 at the centre).
    pub quadratic_form: Option<f64>,
    /// Its exact ZOH continuous equivalent, when there is one.
    pub continuous: Option<crate::continuous::ContinuousTf>,
    /// The member's plant as an expression (`ok` members).
    pub plant: Option<String>,
}

/// The description of an [`EllipsoidSet`]: the sampling and every member with its status.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EllipsoidSetReport {
    /// The model's file, as given.
    pub source: String,
    /// The model structure.
    pub structure: crate::model::Structure,
    /// The parameter names, in `theta` order.
    pub parameters: Vec<String>,
    /// The names of the plant parameters.
    pub plant_parameters: Vec<String>,
    /// The probability of the ellipsoid.
    pub confidence: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// `rho` of eq. (2).
    pub rho: f64,
    /// Boundary samples drawn.
    pub samples: usize,
    /// The seed of the sampling.
    pub seed: u64,
    /// How the members were drawn.
    pub sampling: &'static str,
    /// Members evaluated.
    pub evaluated: usize,
    /// Samples excluded.
    pub excluded: usize,
    /// The names of the excluded samples.
    pub excluded_members: Vec<String>,
    /// Every member, the centre first.
    pub members: Vec<EllipsoidMemberReport>,
}

/// The model set of an uncertainty ellipsoid: the identified model (`centre`) and samples
/// of its boundary ([`ellipsoid_boundary`]), each as its exact ZOH continuous equivalent.
#[derive(Clone, Debug)]
pub struct EllipsoidSet {
    /// The members that can be evaluated, `(name, plant)`, the centre first when it can.
    pub members: Vec<(String, canalid_lti::continuous::Tf)>,
    /// The description of the set.
    pub report: EllipsoidSetReport,
}

/// The ellipsoid set of `model` with `covariance` at `confidence` with `samples` boundary
/// samples from `seed` (see [`ellipsoid_boundary`], `source` names the model). Samples
/// without a continuous equivalent or with an unstable plant are described as excluded,
/// never dropped silently; the centre's own status is `report.members[0].status`.
pub fn ellipsoid_set(
    model: &PolyModel,
    covariance: &DMatrix<f64>,
    confidence: f64,
    samples: usize,
    seed: u64,
    source: &str,
) -> Result<EllipsoidSet, crate::IdentError> {
    use crate::continuous::d2c_plant;
    let names = model.parameter_names();
    let b = ellipsoid_boundary(model, covariance, confidence, samples, seed, source)?;
    let full = covariance.clone().cholesky();
    let centre = BoundarySample {
        theta: model.theta(),
        quadratic_form: full.as_ref().map(|_| 0.0),
        model: model.clone(),
    };
    let mut members = Vec::with_capacity(samples + 1);
    let mut described = Vec::with_capacity(samples + 1);
    let mut excluded = Vec::new();
    for (k, s) in std::iter::once(&centre).chain(&b.samples).enumerate() {
        let name = if k == 0 {
            "centre".to_string()
        } else {
            format!("sample {k}")
        };
        let d2c = d2c_plant(&s.model);
        let (status, reason, tf) = match &d2c {
            Err(e) => ("no-continuous-equivalent", Some(e.to_string()), None),
            Ok(_) if !s.model.is_stable() => (
                "open-loop-unstable",
                Some("A F has a root outside the unit circle: the plant is unstable".to_string()),
                None,
            ),
            Ok(c) => match c.to_tf() {
                Ok(tf) => ("ok", None, Some(tf)),
                Err(e) => (
                    "no-continuous-equivalent",
                    Some(format!(
                        "the continuous model is not a valid transfer function: {e}"
                    )),
                    None,
                ),
            },
        };
        described.push(EllipsoidMemberReport {
            name: name.clone(),
            status,
            reason,
            theta: s.theta.clone(),
            quadratic_form: s.quadratic_form,
            continuous: d2c.ok(),
            plant: tf.as_ref().map(|t| t.to_expression()),
        });
        match tf {
            Some(tf) => members.push((name, tf)),
            None if k == 0 => {}
            None => excluded.push(name),
        }
    }
    let report = EllipsoidSetReport {
        source: source.to_string(),
        structure: model.structure,
        plant_parameters: b.plant_parameters.iter().map(|&i| names[i].clone()).collect(),
        parameters: names,
        confidence,
        dof: b.dof,
        rho: b.rho,
        samples,
        seed,
        sampling: "centre, then samples on the boundary of eq. (2)'s ellipsoid: plant parameters theta0 + sqrt(rho) L z/|z| (L the Cholesky factor of their covariance, z standard normal), noise parameters at their conditional mean, so that the quadratic form is rho; each converted by the exact ZOH inverse (d2c) with its delay",
        evaluated: members.len(),
        excluded: excluded.len(),
        excluded_members: excluded,
        members: described,
    };
    Ok(EllipsoidSet { members, report })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::{estimate, PemOptions};
    use crate::model::{Orders, Structure};
    use crate::synthetic::bocal_experiment;

    #[test]
    fn ellipsoid_set_describes_every_member() {
        let e = bocal_experiment(1).unwrap();
        let o = Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        };
        let est = estimate(
            Structure::Armax,
            o,
            60.0,
            &e.y,
            &e.u,
            &PemOptions::default(),
        )
        .unwrap();
        let s = ellipsoid_set(&est.model, &est.covariance, 0.95, 12, 3, "m.json").unwrap();
        let r = &s.report;
        assert_eq!(r.members.len(), 13);
        assert_eq!(r.evaluated + r.excluded, 13);
        assert_eq!(r.evaluated, s.members.len());
        // rho is the chi-square quantile with dof degrees of freedom.
        assert!((r.rho - rho(0.95, r.dof)).abs() < 1e-12);
        assert_eq!(r.members[0].quadratic_form, Some(0.0));
        // The centre's plant has the discrete model's static gain B(1)/A(1) (ZOH-invariant).
        let (b1, a1): (f64, f64) = (est.model.b.iter().sum(), est.model.a.iter().sum());
        let (name, g) = &s.members[0];
        assert_eq!(name, "centre");
        assert!((g.static_gain() / (b1 / a1) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn rho_is_the_chi_square_quantile() {
        // chi2_3(0.99) = 11.344866730144 and chi2_1(0.95) = 3.841458820694: 11.3449 and 3.84146
        // in Abramowitz & Stegun, Handbook of Mathematical Functions, Table 26.8; the further
        // digits from the inverse of the regularised incomplete gamma function.
        assert!((rho(0.99, 3) - 11.344866730144).abs() < 1e-8);
        assert!((rho(0.95, 1) - 3.841458820694).abs() < 1e-8);
    }

    #[test]
    fn bands_contain_the_nominal_and_narrow_with_confidence() {
        let e = bocal_experiment(1).unwrap();
        let o = Orders {
            na: 2,
            nb: 2,
            nc: 2,
            nk: 6,
            ..Default::default()
        };
        let est = estimate(
            Structure::Armax,
            o,
            60.0,
            &e.y,
            &e.u,
            &PemOptions::default(),
        )
        .unwrap();
        let r = uncertainty(&est.model, &est.covariance, 0.95, 500, 7200.0, &[(0, 1)], 3).unwrap();
        let r50 = uncertainty(&est.model, &est.covariance, 0.5, 500, 7200.0, &[(0, 1)], 3).unwrap();
        let last = r.step.x.len() - 1;
        assert!(
            r.step.lower[last] < r.step.nominal[last] && r.step.nominal[last] < r.step.upper[last]
        );
        assert!(
            r50.step.upper[last] - r50.step.lower[last] < r.step.upper[last] - r.step.lower[last]
        );
        // The final step value is the static gain: its band width matches 2 z sd(K) of the
        // Jacobian propagation to within 15 % (Monte Carlo with 500 samples: ~6 % noise).
        let c = crate::continuous::continuous_report_with(&est.model, Some(&est.covariance), false)
            .unwrap();
        let width = r.step.upper[last] - r.step.lower[last];
        let expected = 2.0 * 1.959964 * c.std.unwrap().gain;
        assert!(
            (width / expected - 1.0).abs() < 0.15,
            "{width} vs {expected}"
        );
        // The ellipse passes through points at Mahalanobis distance sqrt(chi2_2(0.95)).
        let el = &r.ellipses[0];
        let p2 = nalgebra::Matrix2::new(
            est.covariance[(0, 0)],
            est.covariance[(0, 1)],
            est.covariance[(1, 0)],
            est.covariance[(1, 1)],
        );
        let inv = p2.try_inverse().unwrap();
        for (x, y) in el.x.iter().zip(&el.y) {
            let v = nalgebra::Vector2::new(x - el.center[0], y - el.center[1]);
            let m = (v.transpose() * inv * v)[(0, 0)];
            assert!((m - rho(0.95, 2)).abs() < 1e-8 * m, "{m}");
        }
    }
}
