//! The model set of a canal pool over its flow regimes (paper 000, eq. 20).
//!
//! One model is identified per operating point (e.g. low, nominal and high flow) and read in
//! continuous time ([`ModelReport::with_continuous`]): gain `K`, pole time constants `T1`,
//! `T2` and delay `tau`. Paper 000 (eq. 20) describes the pool over all its flows by the
//! ranges of these parameters,
//!
//! ```text
//! K in [K_lo, K_hi],  T1 in [T1_lo, T1_hi],  T2 in [T2_lo, T2_hi],  tau in [tau_lo, tau_hi],
//! ```
//!
//! [`build`] computes them as the least and the largest estimate `-/+ z sd` over the points
//! (`z` the two-sided normal quantile of the confidence level, `sd` the standard deviation
//! of the continuous reading, Gauss approximation), and the delay from `(nk - 1) Ts` to
//! `nk Ts`, the bounds that a discrete delay of `nk` samples puts on the continuous one under
//! zero-order hold. [`ModelSet`] serialises to the object of `canalid modelset --json`
//! (schema version 1).
//!
//! ```
//! use canalid_ident::modelset::{build, OperatingPoint};
//! use canalid_ident::synthetic::{paper000_eq17, paper000_operating_point};
//! use canalid_ident::{identify, IdentifyOptions, Orders, Record, Structure};
//!
//! let u: Vec<f64> = (0..420).map(|t| if (t / 10) % 2 == 0 { 100.0 } else { -100.0 }).collect();
//! let orders = Orders { na: 2, nb: 2, nc: 2, nk: 6, ..Default::default() };
//! let mut points = Vec::new();
//! for (label, truth) in [("nominal", paper000_eq17()), ("slower", paper000_operating_point(1.3, 1.25, 6))] {
//!     let y = truth.simulate(&u);
//!     let rec = Record { y: &y, u: &u, n_estimation: 300, sample_time_s: 60.0 };
//!     let model = identify(&rec, Structure::Arx, orders, &IdentifyOptions::default())?
//!         .with_continuous()?;
//!     points.push(OperatingPoint { label: label.into(), data: format!("{label}.csv"), model });
//! }
//! let set = build(0.95, points)?;
//! assert_eq!(set.members.len(), 2);
//! let [lo, hi] = set.ranges.gain;
//! assert!(lo <= set.members[0].gain && set.members[1].gain <= hi);
//! assert_eq!(set.ranges.delay_s, [300.0, 360.0]);
//! # Ok::<(), canalid_ident::IdentError>(())
//! ```

use crate::error::IdentError;
use crate::identify::ModelReport;
use serde::{Deserialize, Serialize};

/// Version of the [`ModelSet`] JSON schema.
pub const SCHEMA_VERSION: u32 = 1;

/// One operating point given to [`build`]: its identified model, with its continuous
/// reading.
#[derive(Clone, Debug)]
pub struct OperatingPoint {
    /// Name of the operating point (e.g. `low`).
    pub label: String,
    /// Where its data come from (a file name), for the reader.
    pub data: String,
    /// The model identified on it, read in continuous time.
    pub model: ModelReport,
}

/// One operating point of the set, with its continuous parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Member {
    /// Name of the operating point.
    pub label: String,
    /// Where its data come from.
    pub data: String,
    /// Static gain.
    pub gain: f64,
    /// Slowest pole time constant, s.
    pub t1_s: f64,
    /// Second pole time constant, s (`None` for a first-order model).
    pub t2_s: Option<f64>,
    /// Continuous delay `(nk - 1) Ts`, s.
    pub delay_s: f64,
    /// The identified model, as `canalid identify --continuous --json` writes it.
    pub model: ModelReport,
}

/// `[low, high]` of each parameter over the set (eq. 20).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ranges {
    /// Static gain.
    pub gain: [f64; 2],
    /// Slowest pole time constant, s.
    pub t1_s: [f64; 2],
    /// Second pole time constant, s; `None` unless every member has one.
    pub t2_s: Option<[f64; 2]>,
    /// Delay, s.
    pub delay_s: [f64; 2],
}

/// The model set and its members (the JSON of `canalid modelset`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelSet {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Confidence level of the intervals that widen the ranges.
    pub confidence: f64,
    /// How the ranges are built, in words.
    pub definition: String,
    /// The operating points, in the order given.
    pub members: Vec<Member>,
    /// The ranges of eq. (20).
    pub ranges: Ranges,
    /// What the ranges had to be told: an interval of a time constant cut at its floor, a
    /// gain range that contains zero.
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// The model set of eq. (20) from one identified model per operating point: the ranges are
/// the least and largest estimate -/+ z sd over the points (z the two-sided normal quantile
/// of `confidence`), the delay from (nk - 1) Ts to nk Ts.
///
/// Errors: [`IdentError::InvalidConfidence`] unless `0 < confidence < 1`;
/// [`IdentError::EmptyModelSet`] without any point; [`IdentError::NoContinuousReading`] for
/// a point whose model has no continuous reading (see [`ModelReport::with_continuous`]).
pub fn build(confidence: f64, points: Vec<OperatingPoint>) -> Result<ModelSet, IdentError> {
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(IdentError::InvalidConfidence { value: confidence });
    }
    if points.is_empty() {
        return Err(IdentError::EmptyModelSet);
    }
    let z = normal_quantile_two_sided(confidence);
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let mut has_t2 = true;
    let mut out = Vec::new();
    let mut warnings = Vec::new();
    for OperatingPoint { label, data, model } in points {
        let Some(c) = model.continuous.clone() else {
            return Err(IdentError::NoContinuousReading { label });
        };
        let sd = c.std.clone();
        let t1 = c.pole_time_constants_s.first().copied().unwrap_or(f64::NAN);
        let t2 = c.pole_time_constants_s.get(1).copied();
        has_t2 &= t2.is_some();
        let sds = [
            sd.as_ref().map_or(0.0, |s| s.gain),
            sd.as_ref()
                .and_then(|s| s.pole_time_constants_s.first().copied())
                .unwrap_or(0.0),
            sd.as_ref()
                .and_then(|s| s.pole_time_constants_s.get(1).copied())
                .unwrap_or(0.0),
        ];
        let vals = [c.gain, t1, t2.unwrap_or(f64::NAN)];
        let names = ["gain", "T1", "T2"];
        for i in 0..3 {
            if i == 2 && t2.is_none() {
                continue;
            }
            // A NaN would be skipped by min/max and the set would silently lose a member.
            for (what, v) in [
                (names[i].to_string(), vals[i]),
                (format!("sd of {}", names[i]), sds[i]),
            ] {
                if !v.is_finite() {
                    return Err(IdentError::NonFiniteReading {
                        label,
                        parameter: what,
                        value: v,
                    });
                }
            }
            let (mut a, b) = (vals[i] - z * sds[i], vals[i] + z * sds[i]);
            if i > 0 {
                // A time constant is positive: an interval reaching below zero says that the
                // estimate is not significant, not that the pool has a negative time
                // constant. It is cut at Ts/100 (below that the samples do not resolve it),
                // or at the estimate itself when that is smaller.
                let floor = (0.01 * model.sample_time_s).min(vals[i]);
                if a < floor {
                    warnings.push(format!(
                        "{}: the {:.0} % interval of {} reaches {a:.4} s; cut at {floor:.4} s (the estimate {:.4} +/- {:.4} s is not significant)",
                        label,
                        100.0 * confidence,
                        names[i],
                        vals[i],
                        sds[i]
                    ));
                    a = floor;
                }
            }
            lo[i] = lo[i].min(a);
            hi[i] = hi[i].max(b);
        }
        if !c.delay_s.is_finite() {
            return Err(IdentError::NonFiniteReading {
                label,
                parameter: "delay".into(),
                value: c.delay_s,
            });
        }
        // The discrete delay nk Ts bounds the continuous one: between (nk-1) Ts and nk Ts.
        lo[3] = lo[3].min(c.delay_s);
        hi[3] = hi[3].max(c.delay_s + model.sample_time_s);
        out.push(Member {
            label,
            data,
            gain: c.gain,
            t1_s: t1,
            t2_s: t2,
            delay_s: c.delay_s,
            model,
        });
    }
    Ok(ModelSet {
        schema_version: SCHEMA_VERSION,
        confidence,
        definition: format!(
            "ranges: min and max over the operating points of estimate -/+ {z:.3} sd (gain, T1, T2); delay from (nk-1) Ts to nk Ts"
        ),
        ranges: Ranges {
            gain: [lo[0], hi[0]],
            t1_s: [lo[1], hi[1]],
            t2_s: has_t2.then_some([lo[2], hi[2]]),
            delay_s: [lo[3], hi[3]],
        },
        members: out,
        warnings: {
            if lo[0] <= 0.0 && hi[0] >= 0.0 {
                warnings.push(format!(
                    "the gain range [{:.4e}, {:.4e}] contains 0: the sign of the plant is not known over the set, and no controller can be checked on it",
                    lo[0], hi[0]
                ));
            }
            warnings
        },
    })
}

/// Two-sided normal quantile of a confidence level in (0, 1).
fn normal_quantile_two_sided(confidence: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(0.5 + confidence / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{paper000_eq17, paper000_operating_point};
    use crate::{identify, IdentifyOptions, Orders, Record, Structure};

    fn point(label: &str, time_scale: f64, gain_scale: f64, nk: usize) -> OperatingPoint {
        let truth = if label == "nominal" {
            paper000_eq17()
        } else {
            paper000_operating_point(time_scale, gain_scale, nk)
        };
        let u: Vec<f64> = (0..420)
            .map(|t| if (t / 10) % 2 == 0 { 100.0 } else { -100.0 })
            .collect();
        let y = truth.simulate(&u);
        let rec = Record {
            y: &y,
            u: &u,
            n_estimation: 300,
            sample_time_s: 60.0,
        };
        let orders = Orders {
            na: 2,
            nb: 2,
            nk,
            ..Default::default()
        };
        let model = identify(&rec, Structure::Arx, orders, &IdentifyOptions::default())
            .unwrap()
            .with_continuous()
            .unwrap();
        OperatingPoint {
            label: label.into(),
            data: format!("{label}.csv"),
            model,
        }
    }

    #[test]
    fn ranges_cover_every_member_and_the_delays() {
        let set = build(
            0.95,
            vec![point("nominal", 1.0, 1.0, 6), point("faster", 0.8, 0.8, 5)],
        )
        .unwrap();
        assert_eq!(set.schema_version, 1);
        let r = set.ranges;
        for m in &set.members {
            assert!(r.gain[0] <= m.gain && m.gain <= r.gain[1]);
            assert!(r.t1_s[0] <= m.t1_s && m.t1_s <= r.t1_s[1]);
            let t2 = m.t2_s.unwrap();
            let [lo, hi] = r.t2_s.unwrap();
            assert!(lo <= t2 && t2 <= hi);
        }
        // nk = 5 and 6 at 60 s: from 4 Ts to 6 Ts.
        assert_eq!(r.delay_s, [240.0, 360.0]);
        assert!(set.definition.contains("1.960 sd"), "{}", set.definition);
    }

    #[test]
    fn time_constant_intervals_stay_positive_and_nan_members_are_errors() {
        // T2 with an sd larger than itself: the interval is cut at Ts/100, with a warning,
        // so that `robust --modelset` can read the set it is given.
        let mut p = point("nominal", 1.0, 1.0, 6);
        let c = p.model.continuous.as_mut().unwrap();
        let t2 = c.pole_time_constants_s[1];
        c.std.as_mut().unwrap().pole_time_constants_s[1] = 2.0 * t2;
        let set = build(0.95, vec![p]).unwrap();
        let [lo, hi] = set.ranges.t2_s.unwrap();
        assert_eq!(lo, 0.6, "cut at Ts/100 = 0.6 s");
        assert!((hi - (t2 + 1.959964 * 2.0 * t2)).abs() < 1e-3 * hi);
        assert_eq!(set.warnings.len(), 1);
        assert!(set.warnings[0].contains("T2"), "{}", set.warnings[0]);
        // A NaN gain would be skipped by min/max: an error naming the point.
        let mut p = point("nominal", 1.0, 1.0, 6);
        p.model.continuous.as_mut().unwrap().gain = f64::NAN;
        let e = build(0.95, vec![p, point("faster", 0.8, 0.8, 5)]).unwrap_err();
        assert!(
            matches!(&e, IdentError::NonFiniteReading { label, parameter, .. } if label == "nominal" && parameter == "gain"),
            "{e}"
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(matches!(
            build(1.0, vec![point("nominal", 1.0, 1.0, 6)]),
            Err(IdentError::InvalidConfidence { .. })
        ));
        assert!(matches!(build(0.9, vec![]), Err(IdentError::EmptyModelSet)));
        let mut p = point("nominal", 1.0, 1.0, 6);
        p.model.continuous = None;
        let e = build(0.9, vec![p]).unwrap_err();
        assert!(
            matches!(&e, IdentError::NoContinuousReading { label } if label == "nominal"),
            "{e}"
        );
    }
}
