//! # canalid-canal — the virtual canal
//!
//! Canal pools to try an identification procedure on before touching a real gate, and the
//! physical low-order models to compare identified models with.
//!
//! - [`section`]: trapezoidal and rectangular sections, [`Reach`] (length, slope, Manning n),
//!   normal and critical depth.
//! - [`steady`]: the steady backwater profile (gradually varied flow).
//! - [`idz`]: Integrator-Delay and Integrator-Delay-Zero parameters from geometry and flow
//!   (Litrico and Fromion 2004).
//! - [`asce`]: the two ASCE test canals.
//! - [`model`], [`structures`], [`solver`]: the canal (pools, gates, weirs, offtakes,
//!   boundaries) and the Preissmann solver; [`scenario`]: the built-in canals and TOML
//!   files; [`experiment`]: PRBS and step experiments recorded for `canalid identify`.
//!
//! ## Calibration of the Bocal-like pool (paper 000)
//!
//! Paper 000 identifies, from a 7 h PRBS on the ten head gates, eq. (17) (ARMAX at 60 s,
//! `nk = 6`), read as eq. (18) `K e^(-360 s)/((880.79 s + 1)(81.27 s + 1))`, and over
//! 12-30 m3/s the ranges (20): `300 <= tau <= 360 s`, `500 <= T1 <= 15000 s`. What the
//! physics allows, and what [`scenario::BocalDesign::CALIBRATED`] reaches:
//!
//! - **A 360 s delay is not a travel time to the downstream end.** 8 km in 360 s is 22 m/s;
//!   a wave runs at `c + v`, 5-6.5 m/s in a canal 3.1-3.7 m deep and 15-30 m wide at
//!   12-30 m3/s: at least 1219 s over 8 km (rectangular 15 m, 3.7 m, 30 m3/s, the fastest
//!   corner of the paper's ranges). No geometry within those ranges gets closer. Nor can
//!   the ID reading (delay of the uniform part only, Schuurmans et al. 1999 and
//!   Litrico and Fromion 2004, sec. 3) rescue it: a
//!   uniform part of 2 km needs the depth to rise 0.6 m over the 6 km of backwater, which
//!   with a normal depth of 3.1 m at 20 m3/s needs a bed slope ~1.5e-4 and Manning
//!   n ~ 0.065 (a weed-choked channel). The calibrated pool is
//!   under backwater over its whole length (ID delay 0 s, IDZ delay 1467-1551 s), and at
//!   its downstream end the identified delay is 1380-1440 s, the IDZ delay less the few
//!   samples by which the scheme smears the front.
//! - **The paper's model is that of a level about 2 km from the gates.** Read 2 km below
//!   the gates (the default sensor of the built-in `bocal`), the same pool gives, at
//!   20 m3/s, OE(2,2) with `nk = 6` (the paper's), poles of 898 s and 128 s, a zero of
//!   501 s and a gain of 0.313 m per metre of equivalent opening, FIT 88 %. Eq. (17) read
//!   by the same exact ZOH conversion gives poles of 880 s and 81 s, a zero of 504 s (its
//!   `b2/b1 = -0.888`, which eq. (18) leaves out) and a gain of 0.040 per cm of total
//!   opening (eq. (18) states 0.03375), i.e. 0.40 (0.34) m per metre of equivalent
//!   opening. At 12 and 30 m3/s the delay stays 300-420 s and T1 876-1125 s, inside (20).
//! - **T1 ~ 880 s needs strong self-regulation.** The submerged check gate at the end passes
//!   20 m3/s with a 3 cm drop, the head gate with 0.29 m. Weaker self-regulation lengthens
//!   T1 (measured at 2 km, nominal flow: drops of 3, 4, 5 cm give 906, 1065, 1261 s). The geometry is 15 m wide at the bed, side slope 2 (28-29 m at the
//!   surface), bed slope 5e-5, n = 0.025, 3.5 m deep at the end (3.1-3.5 m over the pool
//!   and the flows).
//!
//! These figures are measured by `tests/bocal_identification.rs` (which fails if they move
//! beyond its stated tolerances) and printed by
//! `cargo test -p canalid-canal --test bocal_identification -- --nocapture`.
//!
//! SI units throughout; names carry their unit (`flow_m3s`, `depth_m`, `delay_s`). Every
//! physically impossible state is a [`CanalError`].
//!
//! ```
//! use canalid_canal::{idz::idz, steady::backwater, Reach, Section};
//! // A Corning-like pool: 7 km, 7 m wide, side slope 1.5, n = 0.02, S_b = 1e-4.
//! let pool = Reach::new(7000.0, Section::trapezoid(7.0, 1.5)?, 1e-4, 0.02)?;
//! let profile = backwater(&pool, 11.0, 2.1, 100.0)?;
//! assert_eq!(profile.x_m.len(), 71);
//! let model = idz(&pool, 11.0, 2.1)?;
//! // The ID delay is shorter than the IDZ delay: only the uniform part counts.
//! assert!(model.id.delay_s < model.delay_s);
//! # Ok::<(), canalid_canal::CanalError>(())
//! ```
#![deny(missing_docs)]
// `!(x > 0.0)` is deliberate: it also rejects NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the discrete equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod asce;
pub mod band;
pub mod error;
pub mod experiment;
pub mod idz;
pub mod model;
pub mod roots;
pub mod scenario;
pub mod section;
pub mod solver;
pub mod steady;
pub mod structures;

pub use error::CanalError;
pub use section::{Reach, Section, G};
