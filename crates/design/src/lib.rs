//! # canalid-design — loops and controller design with exact delays
//!
//! Built on the continuous, fractional-order models of `canalid_lti::continuous` (a [`Tf`]
//! `N(s)/D(s) e^{-tau s}` with real exponents and an exact delay):
//!
//! * [`stability`]: the closed loop of `L(s) = C(s) G(s)` under unity feedback is stable or
//!   not, by the argument principle on the exact `L(jw)` (no Padé).
//! * [`closed_loop`]: the step response `y` and control signal `u` of that loop, by the
//!   Volterra equation `y = l * (r - y)` solved with the exact step and ramp responses of `L`
//!   and a first-order hold of the error, with a step-halving error estimate.
//! * [`metrics`]: step metrics (final value, peak, overshoot, rise and settling times, IAE,
//!   ISE, control peak) with the definitions stated there.
//! * [`margins`]: gain, phase and delay margins, crossover frequencies and the sensitivity
//!   peak `M_s` from the exact frequency response.
//! * [`frequency`]: loop analysis in the frequency domain: `L`, `S`, `T`, `CS` on a grid with
//!   unwrapped phases (delay exact), the closed-loop bandwidth, `M_t`, a default frequency
//!   range, and the Nyquist count from the sampled curve.
//! * [`tune`]: PI tuning by the phase-margin condition at a crossover `w_c` (paper 001,
//!   eqs. 15–16), the sweep of `w_c` for the least settling time (Fig. 10), and its
//!   refinement between grid points (the jump of the settling time located by bisection).
//! * [`interconnect`]: block diagrams (series, parallel, feedback) of delayed blocks, with
//!   their exact transfer function (a ratio of quasi-polynomials), frequency response,
//!   internal stability and step response.
//! * [`tito`]: paper 001's two-input model with the pump loop closed (eqs. 7–10), a gate
//!   step simulated with every delay exact, the loop as a diagram, its response to a sampled
//!   gate input (for fits), and eq. (14)'s Padé approximation.
//! * [`robust`]: a controller over a set of plants (operating points, or the centre and
//!   corners of a box of `K e^{-tau s}/((T_1 s + 1)(T_2 s + 1))`): every member's margins,
//!   settling time and peak, and the worst case; robust PI tuning (least worst-case settling
//!   time with phase and gain margins on every member), refined inside the grid cell.
//! * [`digital`]: the PI as it runs in a PLC: sampled, velocity form, gate and rate limits
//!   with anti-windup, the margins and step of the sampled loop, tuning on it.
//! * [`plc`]: the sampled PI as PLC code: one description of the block (parameters, inputs,
//!   outputs, state), its reference step, and C99, IEC 61131-3 Structured Text and JSON
//!   generated from it.
//! * [`reports`]: the results as serialisable reports (what the command line prints).
//! * [`pade`]: the `(m, n)` Padé approximation of `e^{-T s}`, an explicit option only.
//!
//! ```
//! use canalid_lti::continuous::parse;
//! use canalid_design::tune::pi_at_crossover;
//! // Paper 001, eq. (17): the integer G11 with a 60° phase margin at w_c = 0.56 rad/s.
//! let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
//! let pi = pi_at_crossover(&g, 0.56, 60.0).unwrap();
//! assert!((pi.kp - 1.401).abs() < 1e-3 && (pi.ki - 0.2223).abs() < 1e-4);
//! ```
#![deny(missing_docs)]
#![allow(clippy::needless_range_loop)]

pub mod closed_loop;
pub mod digital;
pub mod frequency;
pub mod interconnect;
pub mod margins;
pub mod metrics;
pub mod pade;
pub mod pid;
pub mod plc;
pub mod reports;
pub mod robust;
pub mod stability;
pub mod tito;
pub mod tune;

pub use canalid_lti::continuous::{ModelError, Tf};

/// Everything that can go wrong in loop analysis and design.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DesignError {
    /// The closed loop has poles in the right half-plane: no step metrics exist.
    #[error("the closed loop is unstable: {rhp_poles} closed-loop pole(s) in the right half-plane (Nyquist count); there is no settling time, peak or final value")]
    Unstable {
        /// Number of closed-loop poles with positive real part.
        rhp_poles: i64,
    },
    /// The stability of the loop cannot be decided by this method.
    #[error("cannot decide the stability of the loop: {reason}")]
    Undecided {
        /// Why.
        reason: String,
    },
    /// A model operation failed (improper model, bad time step, ...).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// An argument is out of range.
    #[error("{name} = {value}: {reason}")]
    InvalidArgument {
        /// The argument.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        reason: String,
    },
    /// No candidate of a robust tuning's grid keeps every member of the set stable with the
    /// required margins and a settled step.
    #[error(
        "none of the {candidates} candidates of the grid keeps every member stable with PM >= {phase_margin_deg}°{} and settles{}; widen the crossover or design-margin grid, or relax the margins",
        gain_margin.map(|g| format!(", GM >= {g}")).unwrap_or_default(),
        robust::describe_blocking(blocking, *candidates)
    )]
    NoRobustCandidate {
        /// Candidates tried (crossovers x design margins).
        candidates: usize,
        /// The phase margin required on every member, degrees.
        phase_margin_deg: f64,
        /// The gain margin required on every member, when one is.
        gain_margin: Option<f64>,
        /// The members that reject the most candidates, most first (at most 3).
        blocking: Vec<robust::BlockingMember>,
    },
    /// The response has no finite final value (an open integrator, or an unstable model).
    #[error(
        "the response has no finite final value (G(0) = {static_gain}); step metrics need one"
    )]
    NoFinalValue {
        /// The static gain found.
        static_gain: f64,
    },
    /// The phase-margin condition has no PI solution with `Kp >= 0`, `Ki > 0` at this `w_c`.
    #[error("no PI controller with Kp >= 0 and Ki > 0 gives a {phase_margin_deg}° phase margin at w_c = {wc} rad/s (Kp = {kp}, Ki = {ki})")]
    InfeasiblePi {
        /// The crossover asked for.
        wc: f64,
        /// The phase margin asked for.
        phase_margin_deg: f64,
        /// The proportional gain the condition gives.
        kp: f64,
        /// The integral gain the condition gives.
        ki: f64,
    },
}
