//! Interconnections of continuous blocks with every delay kept exact: series, parallel,
//! feedback, and the models they make (a quasi-rational [`QuasiTf`]).
//!
//! A [`System`] is a block diagram: [`Tf`] blocks (fractional powers, exact delays)
//! connected in series, in parallel and in feedback loops. Nothing is approximated when a
//! diagram is built; each question is answered on the exact model:
//!
//! * **Transfer function**: [`System::quasi`] multiplies the diagram out into
//!   `N(s)/D(s)` with quasi-polynomials `N`, `D` (sums of `c s^q e^{-tau s}`). Series
//!   multiplies, parallel adds, and the loop `F` with `H` in its return path is
//!   `N_F D_H / (D_F D_H + N_F N_H)`. Denominators are multiplied, never divided, so a mode
//!   that cancels between blocks (an unstable pole under a zero) stays in `D`: the count
//!   below is the **internal** stability of the diagram.
//! * **Frequency response**: [`System::eval_jw`], by the diagram directly (no algebra):
//!   `F/(1 + F H)` from the values of `F` and `H`.
//! * **Stability**: [`System::rhp_poles`] counts the zeros of `D` in `Re s > 0` by the
//!   argument principle along the imaginary axis ([`quasi_rhp_zeros`]); this needs `D`
//!   *retarded* (its highest power of `s` in one term, with the smallest delay), or neutral
//!   with the delayed top-power terms smaller in sum than 0.9 of the principal one
//!   (formally stable: the asymptotic chains of roots then stay left of the axis).
//! * **Step response**: [`System::step`]. Every block is applied by convolution with its
//!   exact step and ramp responses (`canalid_lti::continuous::simulate`: exact for integer
//!   orders, contour inverse Laplace for fractional ones) to the first-order hold of its
//!   input on the grid `t_k = k h`, as in [`crate::closed_loop`]. A block fed by the step
//!   itself is exact (the hold of a step is the step); blocks in series are multiplied into
//!   one [`Tf`] first (exact); only signals inside a loop are held, an `O(h^2)` error. Each
//!   step `k` is solved in closed form: every block's output is affine in its present input
//!   (`y_k = a_k + w_0 x_k`, `w_0 = R(h)/h`, zero behind a delay longer than `h`), so a loop
//!   is one scalar equation. The result is computed at `h` and `h/2`; the `h/2` result is
//!   returned with `max |y_h - y_{h/2}|` as the error estimate (about 3× the true error of
//!   an `O(h^2)` scheme).
//! * **Cost.** Only loops are stepped sample by sample; a block outside every loop is
//!   applied to its whole input at once (one convolution: by FFT, or by the running sums of
//!   its kernel when the input is held over a few steps). Inside a loop the sums over the
//!   past are online convolutions ([`canalid_lti::numerics::convolution`]), so a run of `n`
//!   steps costs `O(n log^2 n)`, not `O(n^2)`: 20 100 steps of paper 001's pump loop take
//!   about 25 ms instead of 550 ms. With a [`BlockCache`] the kernels, the stability of
//!   each part and each part's output are kept, so that a fit which changes one block
//!   simulates that block and what it feeds (3 ms for the same run).
//!
//! A model that comes as text (`2/(1+3*s)*exp(-1*s) + 0.5/(1+s)*exp(-4*s)`, or
//! `feedback(G, H)`) is read by [`canalid_lti::continuous::parse_quasi`] and turned into a
//! diagram by [`System::from_quasi`]:
//!
//! ```text
//! N/D = [ sum_j N_j e^{-tau_j s} / D_0 ] * 1/(1 + sum_i D_i e^{-tau_i s} / D_0),
//! ```
//!
//! with `D_0` the delay-free part of `D` (the principal term is in it) and `D_i` the parts
//! with delay `tau_i`: every block is proper when `N/D` is, and the only hold is on the
//! signal of the inner loop.
//!
//! ```
//! use canalid_design::interconnect::System;
//! use canalid_lti::continuous::parse;
//! // Two paths with different delays, and a loop closed around them.
//! let g = System::parallel(vec![
//!     System::block(parse("2/(1+3*s)*exp(-1*s)").unwrap()),
//!     System::block(parse("-0.5/(1+s)*exp(-4*s)").unwrap()),
//! ]);
//! let c = System::block(parse("(0.4*s+0.1)/s").unwrap());
//! let loop_ = System::feedback(System::series(vec![c, g]), System::gain(1.0));
//! assert_eq!(loop_.rhp_poles().unwrap(), 0);
//! let r = loop_.step(60.0, 0.05).unwrap();
//! assert!((r.final_value - 1.0).abs() < 1e-12 && r.error_estimate < 1e-3);
//! ```

use crate::closed_loop::{step_and_ramp, weights};
use crate::stability::{quasi_rhp_zeros, rhp_zeros};
use crate::DesignError;
use canalid_lti::continuous::sim::{commensurate_degree, MAX_COMMENSURATE_DEGREE};
use canalid_lti::continuous::{FracPoly, Method, QuasiTf, Tf};
use canalid_lti::numerics::convolution::{convolve, OnlineConvolution, OnlineKernel};
use num_complex::Complex64;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

/// A block diagram of continuous blocks (module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum System {
    /// One transfer function.
    Block(Tf),
    /// Blocks applied one after the other (the product).
    Series(Vec<System>),
    /// Blocks fed by the same input, outputs added (the sum).
    Parallel(Vec<System>),
    /// The loop `y = F (x - H y)` (`positive`: `y = F (x + H y)`).
    Feedback {
        /// The forward path `F`.
        forward: Box<System>,
        /// The return path `H`.
        back: Box<System>,
        /// Positive feedback.
        positive: bool,
    },
    /// A model given by its transfer function, with a diagram that realises it for
    /// simulation ([`System::from_quasi`]): the transfer function, frequency response and
    /// stability are those of `model`; only the step response uses `diagram`, whose
    /// internal modes are an artefact of the decomposition.
    Model {
        /// The transfer function.
        model: QuasiTf,
        /// A diagram with the same transfer function.
        diagram: Box<System>,
    },
}

/// The step response of a [`System`].
#[derive(Clone, Debug, Serialize)]
pub struct SystemStep {
    /// Times `k h` (s).
    pub t: Vec<f64>,
    /// The output for a unit step at `t = 0`.
    pub y: Vec<f64>,
    /// The step `h` of the result (s).
    pub dt: f64,
    /// `max_k |y_{2h}(t_k) - y_h(t_k)|`, the step-halving error estimate (0 when the diagram
    /// has no loop: the response is then exact).
    pub error_estimate: f64,
    /// The analytic final value `G(0)` (infinite with an integrator, NaN when undefined).
    pub final_value: f64,
}

impl System {
    /// One block.
    pub fn block(g: Tf) -> System {
        System::Block(g)
    }

    /// The constant gain `k`.
    pub fn gain(k: f64) -> System {
        System::Block(Tf::gain(k))
    }

    /// Blocks in series (applied in the order given).
    pub fn series(blocks: Vec<System>) -> System {
        System::Series(blocks)
    }

    /// Blocks in parallel (outputs added).
    pub fn parallel(blocks: Vec<System>) -> System {
        System::Parallel(blocks)
    }

    /// The negative-feedback loop `F/(1 + F H)`.
    pub fn feedback(forward: System, back: System) -> System {
        System::Feedback {
            forward: Box::new(forward),
            back: Box::new(back),
            positive: false,
        }
    }

    /// The positive-feedback loop `F/(1 - F H)`.
    pub fn positive_feedback(forward: System, back: System) -> System {
        System::Feedback {
            forward: Box::new(forward),
            back: Box::new(back),
            positive: true,
        }
    }

    /// `-self`.
    pub fn negated(self) -> System {
        System::Series(vec![System::gain(-1.0), self])
    }

    /// The transfer function of the diagram, multiplied out (module docs).
    pub fn quasi(&self) -> Result<QuasiTf, DesignError> {
        Ok(match self {
            System::Block(g) => QuasiTf::from_tf(g),
            System::Series(v) => {
                let mut acc = QuasiTf::gain(1.0);
                for b in v {
                    acc = acc.mul(&b.quasi()?);
                }
                acc
            }
            System::Parallel(v) => {
                let mut acc = QuasiTf::gain(0.0);
                for b in v {
                    acc = acc.add(&b.quasi()?);
                }
                acc
            }
            System::Feedback {
                forward,
                back,
                positive,
            } => forward.quasi()?.feedback(&back.quasi()?, *positive)?,
            System::Model { model, .. } => model.clone(),
        })
    }

    /// `G(jw)` by the diagram, every delay exact.
    pub fn eval_jw(&self, w: f64) -> Complex64 {
        match self {
            System::Block(g) => g.eval_jw(w),
            System::Series(v) => v.iter().map(|b| b.eval_jw(w)).product(),
            System::Parallel(v) => v.iter().map(|b| b.eval_jw(w)).sum(),
            System::Feedback {
                forward,
                back,
                positive,
            } => {
                let (f, h) = (forward.eval_jw(w), back.eval_jw(w));
                let sign = if *positive { -1.0 } else { 1.0 };
                f / (1.0 + sign * f * h)
            }
            System::Model { model, .. } => model.eval_jw(w),
        }
    }

    /// The static gain `G(0)` (module docs of [`QuasiTf::static_gain`]).
    pub fn static_gain(&self) -> Result<f64, DesignError> {
        Ok(self.quasi()?.static_gain())
    }

    /// The number of poles of the diagram with `Re s > 0` (internal stability: every block's
    /// poles and every loop's closed-loop poles).
    pub fn rhp_poles(&self) -> Result<i64, DesignError> {
        quasi_rhp_zeros(&self.quasi()?.den)
    }

    /// `Ok(())` when [`System::rhp_poles`] is zero, [`DesignError::Unstable`] otherwise.
    pub fn check_stable(&self) -> Result<(), DesignError> {
        match self.rhp_poles()? {
            0 => Ok(()),
            n => Err(DesignError::Unstable { rhp_poles: n }),
        }
    }

    /// [`System::check_stable`] part by part, with the counts of unchanged parts from
    /// `cache`: the denominator of a series or a parallel is the product of its parts'
    /// denominators (a part with a zero numerator drops out of a parallel), so its zeros in
    /// `Re s > 0` are the parts' zeros together; a loop and a block are counted whole. A fit
    /// that changes one block then counts only that block (and the loops around it). The
    /// verdict is that of [`System::check_stable`]; the count reported for an unstable
    /// diagram is that of the whole.
    pub fn check_stable_with(&self, cache: Option<&BlockCache>) -> Result<(), DesignError> {
        if self.stable_parts(cache)? {
            Ok(())
        } else {
            self.check_stable()?;
            // The whole counts no zero where a part counts one: a cancellation between
            // parts; the part's mode is internal and unstable all the same.
            Err(DesignError::Unstable { rhp_poles: 1 })
        }
    }

    fn stable_parts(&self, cache: Option<&BlockCache>) -> Result<bool, DesignError> {
        let count = |s: &System,
                     den: &dyn Fn() -> Result<canalid_lti::continuous::QuasiPoly, DesignError>|
         -> Result<bool, DesignError> {
            match cache {
                Some(c) => c.stable(&format!("{s:?}"), || Ok(quasi_rhp_zeros(&den()?)? == 0)),
                None => Ok(quasi_rhp_zeros(&den()?)? == 0),
            }
        };
        match self {
            System::Block(g) => count(self, &|| Ok(QuasiTf::from_tf(g).den)),
            System::Series(v) => {
                for b in v {
                    if !b.stable_parts(cache)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            System::Parallel(v) => {
                for b in v {
                    if !b.quasi()?.num.is_zero() && !b.stable_parts(cache)? {
                        return Ok(false);
                    }
                }
                Ok(true)
            }
            System::Feedback { .. } | System::Model { .. } => {
                count(self, &|| Ok(self.quasi()?.den))
            }
        }
    }

    /// True when the diagram has a loop (its step response then carries a hold error).
    pub fn has_loop(&self) -> bool {
        match self {
            System::Block(_) => false,
            System::Series(v) | System::Parallel(v) => v.iter().any(System::has_loop),
            System::Feedback { .. } => true,
            System::Model { diagram, .. } => diagram.has_loop(),
        }
    }

    /// A diagram realising a quasi-rational model (module docs), wrapped as
    /// [`System::Model`] so that the model's own denominator decides stability:
    ///
    /// ```text
    /// N/D = [sum_j N_j e^{-tau_j s} / P] * 1/(1 + (D - P)/P),
    /// ```
    ///
    /// the numerator's delayed parts in parallel over `P`, in series with a loop over the
    /// parts of `D - P` (the `D_i e^{-tau_i s}`, and `D_0 - P`). `P` is the delay-free part
    /// `D_0` of `D` when its zeros are all in the left half-plane, else `D` with every
    /// delay set to zero (the loop without its delays, often stable when the delayed one
    /// is), else `D_0` anyway: an unstable `P` gives blocks with growing kernels whose
    /// growth the loop cancels, which costs accuracy on long horizons ([`System::step`]
    /// refuses a result whose error estimate shows it).
    pub fn from_quasi(q: &QuasiTf) -> Result<System, DesignError> {
        if !q.is_causal() {
            return Err(DesignError::InvalidArgument {
                name: "model",
                value: f64::NAN,
                reason: "the model predicts its input (a negative delay)".into(),
            });
        }
        if let Some(g) = q.to_tf() {
            return Ok(System::Block(g));
        }
        let delays = q.den.delays();
        let d0 = q.den.at_delay(delays[0]);
        let top = q.den.max_power().unwrap_or(0.0);
        if d0.leading().map(|t| t.power) != Some(top) {
            return Err(DesignError::Undecided {
                reason: "the denominator's highest power of s carries a delay (an advanced \
                    quasi-polynomial): the model cannot be simulated causally"
                    .into(),
            });
        }
        let stable = |p: &FracPoly| rhp_zeros(p).is_ok_and(|z| z == 0);
        let undelayed = delays.iter().fold(FracPoly::default(), |acc, &tau| {
            acc.add(&q.den.at_delay(tau))
        });
        let p = if stable(&d0) {
            d0.clone()
        } else if undelayed.leading().map(|t| t.power) == Some(top) && stable(&undelayed) {
            undelayed
        } else {
            d0.clone()
        };
        let block = |n: FracPoly, tau: f64| -> Result<System, DesignError> {
            Ok(System::Block(Tf::new(n, p.clone(), tau - delays[0])?))
        };
        let one = |mut v: Vec<System>| {
            if v.len() == 1 {
                v.pop().expect("one block")
            } else {
                System::Parallel(v)
            }
        };
        let mut forward = Vec::new();
        for tau in q.num.delays() {
            forward.push(block(q.num.at_delay(tau), tau)?);
        }
        let forward = one(forward);
        let mut back = Vec::new();
        let rest0 = d0.add(&p.scale(-1.0));
        if !rest0.is_zero() {
            back.push(block(rest0, delays[0])?);
        }
        for &tau in &delays[1..] {
            back.push(block(q.den.at_delay(tau), tau)?);
        }
        let diagram = if back.is_empty() {
            forward
        } else {
            System::Series(vec![
                forward,
                System::feedback(System::gain(1.0), one(back)),
            ])
        };
        Ok(System::Model {
            model: q.clone(),
            diagram: Box::new(diagram),
        })
    }

    /// The unit step response over `[0, t_end]` at the step `dt` (computed at `dt/2` too,
    /// whose result is returned; module docs). The diagram is checked for stability first:
    /// an unstable one is [`DesignError::Unstable`], never a response.
    pub fn step(&self, t_end: f64, dt: f64) -> Result<SystemStep, DesignError> {
        if !(t_end.is_finite() && t_end > 0.0) {
            return Err(DesignError::InvalidArgument {
                name: "t_end",
                value: t_end,
                reason: "the horizon must be a positive number of seconds".into(),
            });
        }
        if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
            return Err(DesignError::InvalidArgument {
                name: "dt",
                value: dt,
                reason: format!("the time step must be positive and at most t_end = {t_end} s"),
            });
        }
        let n = ((t_end / dt + 1e-9).floor() as usize).max(1);
        if n > 100_000 {
            return Err(DesignError::InvalidArgument {
                name: "t_end/dt",
                value: n as f64,
                reason: "at most 100000 steps (the work arrays of every block); increase dt".into(),
            });
        }
        self.check_stable()?;
        let final_value = self.static_gain()?;
        let h = dt / 2.0;
        let fine = self.run(h, 2 * n)?;
        let error_estimate = if self.has_loop() {
            let coarse = self.run(dt, n)?;
            (0..=n).fold(0.0f64, |m, k| m.max((coarse[k] - fine[2 * k]).abs()))
        } else {
            0.0
        };
        let scale = fine.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if fine.iter().any(|v| !v.is_finite()) || error_estimate > 1e-2 * scale.max(1e-300) {
            return Err(DesignError::Undecided {
                reason: format!(
                    "the simulation lost its accuracy (step-halving difference {error_estimate:.3e} \
                     against a response of size {scale:.3e}): a block with a growing response \
                     inside a loop, or too coarse a step; use a smaller dt or a shorter horizon"
                ),
            });
        }
        Ok(SystemStep {
            t: (0..=2 * n).map(|k| k as f64 * h).collect(),
            y: fine,
            dt: h,
            error_estimate,
            final_value,
        })
    }

    /// One run of the scheme at the step `h` (no stability check, no step halving, no error
    /// estimate): the unit step response at `k h`, `k = 0..=n`. For repeated simulations
    /// (fits) whose accuracy was checked once with [`System::step`]; `cache` keeps the
    /// blocks' step and ramp responses between calls, so that only the blocks whose
    /// parameters change are simulated again.
    pub fn step_once(
        &self,
        h: f64,
        n: usize,
        cache: Option<&BlockCache>,
    ) -> Result<Vec<f64>, DesignError> {
        if !(h.is_finite() && h > 0.0) || n > 200_000 {
            return Err(DesignError::InvalidArgument {
                name: "dt",
                value: h,
                reason: "a positive step and at most 200000 steps".into(),
            });
        }
        self.run_cached(h, n, cache)
    }

    fn run(&self, h: f64, n: usize) -> Result<Vec<f64>, DesignError> {
        self.run_cached(h, n, None)
    }

    /// The response (from rest) to a sampled input `u` held between samples `dt` apart: the
    /// superposition `y_k = sum_j (u_j - u_{j-1}) s_{k-j}` of the unit step `s`, computed at
    /// `dt/2` and taken at the samples (exact for the held input; the only error is the
    /// hold inside loops, `O(dt^2)`). The diagram is checked for stability first; `cache` as
    /// in [`System::step_once`].
    pub fn input_response(
        &self,
        u: &[f64],
        dt: f64,
        cache: Option<&BlockCache>,
    ) -> Result<Vec<f64>, DesignError> {
        if u.is_empty() || !(dt.is_finite() && dt > 0.0) {
            return Err(DesignError::InvalidArgument {
                name: "dt",
                value: dt,
                reason: "a positive sample time and at least one input sample".into(),
            });
        }
        if let Some(k) = u.iter().position(|v| !v.is_finite()) {
            return Err(DesignError::InvalidArgument {
                name: "input",
                value: u[k],
                reason: format!("input sample {} is not a finite number", k + 1),
            });
        }
        let n = u.len() - 1;
        self.check_stable_with(cache)?;
        let fine = self.step_once(dt / 2.0, 2 * n.max(1), cache)?;
        let step: Vec<f64> = (0..=n).map(|k| fine[2 * k]).collect();
        let du: Vec<f64> = (0..=n)
            .map(|j| u[j] - if j == 0 { 0.0 } else { u[j - 1] })
            .collect();
        Ok(convolve(&du, &step))
    }

    fn run_cached(
        &self,
        h: f64,
        n: usize,
        cache: Option<&BlockCache>,
    ) -> Result<Vec<f64>, DesignError> {
        let key = format!("unit step|{:x}|{n}", h.to_bits());
        let (y, _) = signal(
            &merge(self),
            &Arc::new(vec![1.0; n + 1]),
            Some(&key),
            h,
            n,
            cache,
        )?;
        Ok(Arc::try_unwrap(y).unwrap_or_else(|y| (*y).clone()))
    }
}

/// Consecutive blocks of a series multiplied into one (exact), nested series flattened, and
/// constant gains and pure delays moved onto a block (they commute with everything in a
/// series): their output, a delayed jump, would otherwise be held and smeared over one
/// step (an `O(h)` error), where inside a block's kernel the delay is exact.
fn merge(s: &System) -> System {
    match s {
        System::Block(g) => System::Block(g.clone()),
        System::Series(v) => {
            let mut flat: Vec<System> = Vec::new();
            for b in v {
                match merge(b) {
                    System::Series(inner) => flat.extend(inner),
                    other => flat.push(other),
                }
            }
            let mut factor: Option<Tf> = None;
            let mut rest: Vec<System> = Vec::new();
            for b in flat {
                match b {
                    System::Block(g) if is_gain_delay(&g) => {
                        factor = Some(match factor {
                            Some(f) => f.mul(&g),
                            None => g,
                        })
                    }
                    other => rest.push(other),
                }
            }
            let mut out: Vec<System> = Vec::new();
            for b in rest {
                match (out.last_mut(), b) {
                    // Multiplied only while the product can still be simulated exactly: a
                    // product of fractional blocks can exceed the commensurate degree the
                    // fractional simulation handles, and is then kept as a series (its
                    // blocks fed one by the other, one more hold).
                    (Some(System::Block(a)), System::Block(g)) if simulable(&a.mul(&g)) => {
                        *a = a.mul(&g)
                    }
                    (_, b) => out.push(b),
                }
            }
            if let Some(f) = factor {
                if let Some(System::Block(a)) =
                    out.iter_mut().find(|b| matches!(b, System::Block(_)))
                {
                    *a = a.mul(&f);
                } else if let Some(i) = out.iter().position(|b| matches!(b, System::Parallel(_))) {
                    let System::Parallel(paths) = &out[i] else {
                        unreachable!("found a parallel")
                    };
                    out[i] = merge(&System::Parallel(
                        paths
                            .iter()
                            .map(|p| System::Series(vec![System::Block(f.clone()), p.clone()]))
                            .collect(),
                    ));
                } else {
                    out.insert(0, System::Block(f));
                }
            }
            if out.len() == 1 {
                out.pop().expect("one block")
            } else {
                System::Series(out)
            }
        }
        System::Parallel(v) => System::Parallel(v.iter().map(merge).collect()),
        // Only the simulation looks inside: the diagram is what is stepped.
        System::Model { diagram, .. } => merge(diagram),
        System::Feedback {
            forward,
            back,
            positive,
        } => System::Feedback {
            forward: Box::new(merge(forward)),
            back: Box::new(merge(back)),
            positive: *positive,
        },
    }
}

/// A constant gain with or without a delay.
fn is_gain_delay(g: &Tf) -> bool {
    g.num.terms().iter().all(|t| t.power == 0.0) && g.den.terms().iter().all(|t| t.power == 0.0)
}

/// True when the exact simulation takes `g`'s denominator: integer orders always,
/// fractional ones up to the commensurate degree of `canalid_lti::continuous::sim`.
fn simulable(g: &Tf) -> bool {
    g.den.is_integer()
        || commensurate_degree(g.den.terms()).is_some_and(|(_, d)| d <= MAX_COMMENSURATE_DEGREE)
}

/// A diagram ready to step: each block's output at step `k` is `a_k + g x_k` in its
/// present input `x_k` ([`Op::prepare`] computes `(a_k, g)` from the past inputs,
/// [`Op::commit`] records `x_k` and returns the output).
enum Op {
    Gain(f64),
    Conv {
        /// The weights of the first sample `x_0` (the jump of the hold at `t = 0`).
        w0: Arc<Vec<f64>>,
        /// `x_0`, and the sums of `x_j w_{k-j}` over `j >= 1` (with `x_0` entered as 0).
        x0: f64,
        sums: OnlineConvolution,
        a: f64,
        g: f64,
    },
    Series(Vec<Op>),
    Parallel(Vec<Op>),
    Feedback {
        f: Box<Op>,
        h: Box<Op>,
        sign: f64,
        a: f64,
        g: f64,
        ah: f64,
        gh: f64,
    },
}

/// The hold weights `w0`, `w` of a block (see [`crate::closed_loop`]), and `w` split for
/// the online sums once the block is met inside a loop.
#[derive(Debug)]
struct HoldWeights {
    w0: Arc<Vec<f64>>,
    w: Vec<f64>,
    online: std::sync::OnceLock<Arc<OnlineKernel>>,
}

impl HoldWeights {
    fn online(&self) -> Arc<OnlineKernel> {
        self.online
            .get_or_init(|| Arc::new(OnlineKernel::new(&self.w)))
            .clone()
    }

    /// The block's output for the whole held input `x` (outside loops):
    /// `y_k = x_0 w0_k + sum_{j=1}^{k} x_j w_{k-j}`.
    fn apply(&self, x: &[f64]) -> Vec<f64> {
        let x0 = x[0];
        let mut rest = x.to_vec();
        rest[0] = 0.0;
        let mut y = convolve(&rest, &self.w);
        for (v, a) in y.iter_mut().zip(self.w0.iter()) {
            *v += x0 * a;
        }
        y
    }
}

/// The hold weights of blocks already simulated, by block, step and length: a fit that
/// changes a few parameters simulates only the blocks they enter. Bounded (cleared past
/// [`BlockCache::CAPACITY`] entries); safe to share between threads.
#[derive(Debug, Default)]
pub struct BlockCache {
    map: std::sync::Mutex<HashMap<String, Arc<HoldWeights>>>,
    stability: std::sync::Mutex<HashMap<String, bool>>,
    signals: std::sync::Mutex<KeptSignals>,
}

/// Parts' outputs by key, with their total count of samples.
type KeptSignals = (usize, HashMap<String, Arc<Vec<f64>>>);

impl BlockCache {
    /// Entries kept before the cache is cleared.
    pub const CAPACITY: usize = 64;

    /// An empty cache.
    pub fn new() -> BlockCache {
        BlockCache::default()
    }

    /// Samples of parts' outputs kept before the kept outputs are cleared (32 MB).
    pub const SIGNAL_CAPACITY: usize = 1 << 22;

    /// The output kept under `key`.
    fn signal(&self, key: &str) -> Result<Option<Arc<Vec<f64>>>, DesignError> {
        Ok(self
            .signals
            .lock()
            .map_err(|_| poisoned())?
            .1
            .get(key)
            .cloned())
    }

    /// Keeps an output under `key` (bounded by [`BlockCache::SIGNAL_CAPACITY`] samples).
    fn keep_signal(&self, key: &str, y: Arc<Vec<f64>>) -> Result<(), DesignError> {
        let mut m = self.signals.lock().map_err(|_| poisoned())?;
        if y.len() > Self::SIGNAL_CAPACITY {
            return Ok(());
        }
        if m.0 + y.len() > Self::SIGNAL_CAPACITY {
            m.1.clear();
            m.0 = 0;
        }
        m.0 += y.len();
        m.1.insert(key.to_string(), y);
        Ok(())
    }

    /// The stability verdict of the part with the key `key`, from the cache or `decide`.
    fn stable(
        &self,
        key: &str,
        decide: impl FnOnce() -> Result<bool, DesignError>,
    ) -> Result<bool, DesignError> {
        if let Some(v) = self.stability.lock().map_err(|_| poisoned())?.get(key) {
            return Ok(*v);
        }
        let v = decide()?;
        let mut m = self.stability.lock().map_err(|_| poisoned())?;
        if m.len() >= Self::CAPACITY {
            m.clear();
        }
        m.insert(key.to_string(), v);
        Ok(v)
    }

    fn weights(&self, g: &Tf, h: f64, n: usize) -> Result<Arc<HoldWeights>, DesignError> {
        // The exact bits of every number: equal keys are the same simulation.
        let key = format!("{:?}|{:x}|{n}", g, h.to_bits());
        if let Some(w) = self.map.lock().map_err(|_| poisoned())?.get(&key) {
            return Ok(w.clone());
        }
        let w = Arc::new(block_weights(g, h, n)?);
        let mut m = self.map.lock().map_err(|_| poisoned())?;
        if m.len() >= Self::CAPACITY {
            m.clear();
        }
        m.insert(key, w.clone());
        Ok(w)
    }
}

fn poisoned() -> DesignError {
    DesignError::Undecided {
        reason: "a simulation thread panicked while holding the block cache".into(),
    }
}

fn block_weights(g: &Tf, h: f64, n: usize) -> Result<HoldWeights, DesignError> {
    let (sr, rr) = step_and_ramp(g, h, n, Method::Exact)?;
    let (w0, w) = weights(&sr, &rr, h, n);
    Ok(HoldWeights {
        w0: Arc::new(w0),
        w,
        online: std::sync::OnceLock::new(),
    })
}

/// The hold weights of `g`, from `cache` when given.
fn hold_weights(
    g: &Tf,
    h: f64,
    n: usize,
    cache: Option<&BlockCache>,
) -> Result<Arc<HoldWeights>, DesignError> {
    match cache {
        Some(c) => c.weights(g, h, n),
        None => Ok(Arc::new(block_weights(g, h, n)?)),
    }
}

/// A block that is a constant gain (no dynamics, no delay).
fn constant_gain(g: &Tf) -> Option<f64> {
    let constant = g.delay == 0.0
        && g.num.terms().iter().all(|t| t.power == 0.0)
        && g.den.terms().iter().all(|t| t.power == 0.0);
    constant.then(|| g.static_gain())
}

/// The output of the (merged) diagram `s` for the held input `x_0..x_n`: blocks outside
/// loops by whole-signal convolution (FFT for long signals), series and parallels
/// composed, and only loops stepped sample by sample ([`Op`]). The numbers are those of
/// stepping the whole diagram (the same sums, in another order).
///
/// With a cache and a key `x_key` naming the input (how it was made), each part's output is
/// kept under the part and its input's key: a fit that changes one block recomputes only
/// the parts that block feeds.
fn signal(
    s: &System,
    x: &Arc<Vec<f64>>,
    x_key: Option<&str>,
    h: f64,
    n: usize,
    cache: Option<&BlockCache>,
) -> Result<(Arc<Vec<f64>>, Option<String>), DesignError> {
    let key = match (cache, x_key) {
        (Some(_), Some(k)) => Some(format!("{s:?}<-[{k}]")),
        _ => None,
    };
    if let (Some(c), Some(k)) = (cache, key.as_deref()) {
        if let Some(y) = c.signal(k)? {
            return Ok((y, key));
        }
    }
    let y: Arc<Vec<f64>> = match s {
        System::Model { diagram, .. } => signal(diagram, x, x_key, h, n, cache)?.0,
        System::Block(g) => Arc::new(match constant_gain(g) {
            Some(c) => x.iter().map(|v| c * v).collect(),
            None => hold_weights(g, h, n, cache)?.apply(x),
        }),
        System::Series(v) => {
            let mut y = x.clone();
            let mut y_key = x_key.map(str::to_string);
            for b in v {
                let (next, next_key) = signal(b, &y, y_key.as_deref(), h, n, cache)?;
                y = next;
                y_key = next_key;
            }
            y
        }
        System::Parallel(v) => {
            let mut y = vec![0.0; x.len()];
            for b in v {
                for (a, c) in y.iter_mut().zip(signal(b, x, x_key, h, n, cache)?.0.iter()) {
                    *a += c;
                }
            }
            Arc::new(y)
        }
        System::Feedback { .. } => {
            let mut op = compile(s, h, n, cache)?;
            let mut y = Vec::with_capacity(x.len());
            for (k, xk) in x.iter().enumerate() {
                op.prepare(k)?;
                y.push(op.commit(*xk));
            }
            Arc::new(y)
        }
    };
    if let (Some(c), Some(k)) = (cache, key.as_deref()) {
        c.keep_signal(k, y.clone())?;
    }
    Ok((y, key))
}

fn compile(s: &System, h: f64, n: usize, cache: Option<&BlockCache>) -> Result<Op, DesignError> {
    Ok(match s {
        System::Model { diagram, .. } => compile(diagram, h, n, cache)?,
        System::Block(g) => match constant_gain(g) {
            Some(c) => Op::Gain(c),
            None => {
                let hw = hold_weights(g, h, n, cache)?;
                Op::Conv {
                    w0: hw.w0.clone(),
                    x0: 0.0,
                    sums: OnlineConvolution::new(hw.online()),
                    a: 0.0,
                    g: 0.0,
                }
            }
        },
        System::Series(v) => Op::Series(
            v.iter()
                .map(|b| compile(b, h, n, cache))
                .collect::<Result<_, _>>()?,
        ),
        System::Parallel(v) => Op::Parallel(
            v.iter()
                .map(|b| compile(b, h, n, cache))
                .collect::<Result<_, _>>()?,
        ),
        System::Feedback {
            forward,
            back,
            positive,
        } => Op::Feedback {
            f: Box::new(compile(forward, h, n, cache)?),
            h: Box::new(compile(back, h, n, cache)?),
            sign: if *positive { 1.0 } else { -1.0 },
            a: 0.0,
            g: 0.0,
            ah: 0.0,
            gh: 0.0,
        },
    })
}

impl Op {
    /// `(a_k, g)` of the output `a_k + g x_k` at step `k` (the past inputs recorded).
    fn prepare(&mut self, k: usize) -> Result<(f64, f64), DesignError> {
        Ok(match self {
            Op::Gain(c) => (0.0, *c),
            Op::Conv { w0, x0, sums, a, g } => {
                if k == 0 {
                    *a = 0.0;
                    *g = w0[0];
                } else {
                    // x_0 w0_k + sum_{j=1}^{k-1} x_j w_{k-j}.
                    *a = *x0 * w0[k] + sums.history();
                    *g = sums.weights()[0];
                }
                (*a, *g)
            }
            Op::Series(v) => {
                let (mut a, mut g) = (0.0, 1.0);
                for b in v.iter_mut() {
                    let (ab, gb) = b.prepare(k)?;
                    a = ab + gb * a;
                    g *= gb;
                }
                (a, g)
            }
            Op::Parallel(v) => {
                let (mut a, mut g) = (0.0, 0.0);
                for b in v.iter_mut() {
                    let (ab, gb) = b.prepare(k)?;
                    a += ab;
                    g += gb;
                }
                (a, g)
            }
            Op::Feedback {
                f,
                h,
                sign,
                a,
                g,
                ah,
                gh,
            } => {
                // y = aF + gF (x + sign (aH + gH y)), solved for y.
                let (af, gf) = f.prepare(k)?;
                let (bh, ch) = h.prepare(k)?;
                let den = 1.0 - *sign * gf * ch;
                if den.abs() < 1e-12 {
                    return Err(DesignError::Undecided {
                        reason: "the loop has an instantaneous gain of -1 (an algebraic loop \
                            with no solution); the interconnection is ill-posed"
                            .into(),
                    });
                }
                *a = (af + *sign * gf * bh) / den;
                *g = gf / den;
                *ah = bh;
                *gh = ch;
                (*a, *g)
            }
        })
    }

    /// Records the present input `x_k` and returns the output (after [`Op::prepare`]).
    fn commit(&mut self, xk: f64) -> f64 {
        match self {
            Op::Gain(c) => *c * xk,
            Op::Conv { x0, sums, a, g, .. } => {
                if sums.is_empty() {
                    *x0 = xk;
                    sums.push(0.0);
                } else {
                    sums.push(xk);
                }
                *a + *g * xk
            }
            Op::Series(v) => {
                let mut s = xk;
                for b in v.iter_mut() {
                    s = b.commit(s);
                }
                s
            }
            Op::Parallel(v) => v.iter_mut().map(|b| b.commit(xk)).sum(),
            Op::Feedback {
                f,
                h,
                sign,
                a,
                g,
                ah,
                gh,
            } => {
                let y = *a + *g * xk;
                let e = xk + *sign * (*ah + *gh * y);
                f.commit(e);
                h.commit(y);
                y
            }
        }
    }
}
