//! # canalid-ident — identification of canal-pool models
//!
//! From a record of gate openings `u` and water levels `y`, estimate polynomial models in
//! Ljung's convention,
//!
//! ```text
//! A(q) y(t) = B(q)/F(q) u(t - nk) + C(q)/D(q) e(t),   B = b1 + b2 q^-1 + ... + b_nb q^-(nb-1),
//! ```
//!
//! validate them on data they have not seen, and search structures, orders and delays.
//! Paper 000's eq. (17) (the Bocal pool of the Aragon Imperial Canal) is ARMAX with
//! `na = nb = nc = 2`, `nk = 6` at 60 s.
//!
//! * [`estimate()`]: ARX by least squares through QR, OE/ARMAX/BJ by the prediction-error
//!   method (Gauss–Newton with Levenberg–Marquardt damping, analytic gradients, stability
//!   kept); see [`estimate`](mod@estimate) for the algorithm and stopping rules.
//! * [`identify()`]: estimate, then FIT % by simulation and k-step prediction, residual tests,
//!   information criteria, warnings; see [`validate`] for every definition.
//! * [`search()`]: all candidates of a grid in parallel, ranked; only admissible models
//!   (stable `A F`, noise model without a unit-circle root) are chosen, see [`search`](mod@search).
//! * [`subspace::identify_ss`]: state-space models of several inputs and outputs by
//!   N4SID, with the order chosen over a range and an optional prediction-error
//!   refinement ([`subspace::Refinement::Pem`]); [`feedback`](mod@feedback): the test for
//!   data recorded under control and the two-stage projection on a recorded reference.
//! * [`modelset::build`]: the model set of paper 000's eq. (20), the ranges of K, T1, T2 and
//!   the delay over the operating points.
//!
//! ```
//! use canalid_ident::{identify, IdentifyOptions, Orders, PolyModel, Record, Structure};
//! // Simulate eq. (17) of paper 000 without noise and identify it back.
//! let truth = PolyModel::from_theta(
//!     Structure::Armax,
//!     Orders { na: 2, nb: 2, nc: 2, nk: 6, ..Default::default() },
//!     60.0,
//!     &[-1.412, 0.4464, 0.01232, -0.01094, -0.9772, 0.1741],
//! );
//! let u: Vec<f64> = (0..420).map(|t| if (t / 20) % 2 == 0 { 100.0 } else { -100.0 }).collect();
//! let y = truth.simulate(&u);
//! let rec = Record { y: &y, u: &u, n_estimation: 300, sample_time_s: 60.0 };
//! let orders = Orders { na: 2, nb: 2, nk: 6, ..Default::default() };
//! let r = identify(&rec, Structure::Arx, orders, &IdentifyOptions::default()).unwrap();
//! assert!((r.a[1] + 1.412).abs() < 1e-9);
//! assert!(r.fit_percent.validation.unwrap() > 99.99);
//! ```
//!
//! ## JSON schema (version 1)
//!
//! [`ModelReport`] serialises to the object that `canalid identify --json` prints:
//!
//! | key | meaning |
//! |---|---|
//! | `schema_version` | 1 |
//! | `structure` | `"arx"`, `"oe"`, `"armax"` or `"bj"` |
//! | `sample_time_s` | sample time, s |
//! | `orders` | `{na, nb, nc, nd, nf, nk}`; unused orders are 0 |
//! | `A`, `C`, `D`, `F` | coefficients `[1, x1, ..]` (leading 1 included; `[1]` when unused) |
//! | `B` | `[b1, .., b_nb]`, without the `nk` leading zeros |
//! | `parameters` | `[{name, value, std}]`, names `a1.., b1.., c1.., d1.., f1..` in this order; `std` is `null` when not identifiable |
//! | `covariance` | parameter covariance, rows and columns in `parameters` order |
//! | `noise_variance` | innovation variance `N V/(N-d)` |
//! | `loss` | `V`, mean squared one-step prediction error on the estimation data |
//! | `static_gain`, `stable` | `B(1)/(A(1)F(1))`; whether `A F` is stable |
//! | `admissible`, `inadmissible_reason` | whether a search may choose the model (`A F` stable, no root of `C` or `D` within 1e-3 of the unit circle); why not, or `null` |
//! | `fit_percent` | `{estimation, validation, horizon: "inf", initial_condition, separate_validation, prediction: {horizon, estimation, validation}}`; `initial_condition` is the policy used for the validation FIT: `"carry"` (default: simulated from the record start, state fitted on the estimation part only), `"estimate"` (state fitted on the part; used on a separate validation record) or `"zero"` |
//! | `residual_tests` | `{data, n, max_lag, confidence, whiteness, ljung_box, independence, pass}`; each test has `lags, values, bound, family_bound, lags_outside, max_abs, pass` |
//! | `information_criteria` | `{aic, aicc, mdl, fpe, n_coefficients, n_samples}` on the loss minimised; `n_coefficients` counts the parameters and the initial-state coefficients estimated with them |
//! | `estimation` | `{method, n_samples, iterations, cost_evaluations, stop_reason, stop_description, converged, initial_loss, initial_condition, covariance, covariance_ar_order}`; `covariance` states the formula of the parameter covariance: for OE the residuals' colour is accounted for by an AR model of order `covariance_ar_order` ([`coloured`]), 0 meaning the white-noise formula |
//! | `n_estimation`, `n_validation` | sizes of the two parts |
//! | `warnings` | list of strings (the CLI puts its `--resample` warnings first) |
//! | `feedback` | the feedback test of [`feedback`](mod@feedback) on the estimation part: `{statistic, lags, confidence, threshold, p_value, ar_order, n, max_abs_correlation, max_lag, feedback_detected, input_effect, delay_overestimated}`, or `null`; a detection, or residuals that follow the input inside the model's delay (`delay_overestimated`, then no feedback is concluded), adds a warning |
//!
//! A search ([`SearchReport`]) prints `{schema_version, ranked_by, allow_unstable,
//! candidates, best_rank, warnings, best}`, where `candidates` is the ranked table (`rank,
//! structure, orders, n_params, fit_validation, fit_estimation, loss, aic, aicc, mdl,
//! rank_aic, rank_aicc, rank_mdl, converged, admissible, inadmissible_reason,
//! residual_tests_pass, error`; candidates that are not admissible follow the admissible ones
//! and have no criterion rank unless `allow_unstable`), `best` a model object as above,
//! `best_rank` its rank (not 1 when, ranked by AIC, AICc or MDL, a better-ranked candidate
//! fails the residual tests) and `warnings` what the choice passed over.

//! ## Conventions
//!
//! * ARX minimises over the rows `t >= max(na, nk+nb-1)`; OE/ARMAX/BJ minimise over all
//!   samples with filters started at rest. These are the costs pysib 0.2.5 minimises too
//!   (checked by the gradient of each candidate cost at its optimum, `bench/peers/`).
//! * FIT is by simulation carried on from the record start (the initial state fitted on
//!   the estimation part only), or with the state estimated on a separate validation
//!   record; the horizon and policy are part of the JSON.
#![deny(missing_docs)]
// Index loops mirror the difference equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod coloured;
pub mod continuous;
pub mod error;
pub mod estimate;
pub mod feedback;
pub mod fit;
pub mod grid;
pub mod identify;
pub mod lsq;
pub mod miso;
pub mod model;
pub mod model_file;
pub mod modelset;
pub mod parsimony;
pub mod recursive;
pub mod search;
pub mod steptest;
pub mod subspace;
pub mod synthetic;
pub mod uncertainty;
pub mod validate;

pub use error::IdentError;
pub use estimate::{estimate, Estimate, OutputOffset, PemOptions, StopReason};
pub use identify::{identify, IdentifyOptions, ModelReport, Record};
pub use model::{Orders, PolyModel, Structure};
pub use search::{search, search_observed, search_ranked, RankBy, SearchReport, SearchSpace};
pub use validate::InitialCondition;
