//! The two-input model of paper 001 with the pump loop closed (eqs. 7–10), simulated with
//! every delay exact.
//!
//! `y1 = G11 u1 + G12 u2`, `y2 = G21 u1 + G22 u2`, `u1 = R (y1* - y1)` with `y1* = 0`. For a
//! unit step of the gate `u2`:
//!
//! ```text
//! Y1 = G12/(1 + G11 R) U2,     U1 = -R Y1,
//! Y2/U2 = G22 - G21 R G12/(1 + G11 R) = (G22 + (G11 G22 - G12 G21) R)/(1 + G11 R),
//! ```
//!
//! the correct form of eq. (10) (which prints `G11 G22 - G21 G22`; eq. (11) multiplies
//! `K12 K21`, so the print is a typo). The delays of the four elements differ, so `Y2/U2` is
//! a sum of differently delayed terms, not one [`Tf`]; it is never formed. Instead, with
//! `e = -y1` and `d = G12 * u2` (the exact step response of `G12`),
//!
//! ```text
//! y1 = d + (G11 R) * e,    u1 = R * e,    y2 = G22 * u2 + (G21 R) * e,
//! ```
//!
//! each `*` evaluated from the exact step and ramp responses of the product with a
//! first-order hold of `e`, as in [`crate::closed_loop`] (same weights, same `O(h^2)`
//! error, same step-halving estimate, here on `y2`). The loop `G11 R` is checked for
//! stability first, and `G12`, `G21`, `G22` must have no right-half-plane poles.
//!
//! Final values (analytic, `s -> 0`): with integral action in `R`,
//! `y1 -> 0` and `y2 -> G22(0) - G12(0) G21(0)/G11(0)`; otherwise the formulas above at
//! `s = 0`.

use crate::closed_loop::{step_and_ramp, weights};
use crate::interconnect::{BlockCache, System};
use crate::stability::{check_stable, rhp_zeros};
use crate::DesignError;
use canalid_lti::continuous::{Method, Tf, Tito};
use canalid_lti::numerics::convolution::{convolve, OnlineConvolution, OnlineKernel};
use serde::Serialize;
use std::sync::Arc;

/// Paper 001's pump PID `(K_d s^2 + K_p s + K_i)/(s (mu s + 1))` with `K_p = 0.2`,
/// `K_i = 0.08`, `K_d = 0.02`, `mu = 0.01`.
pub fn paper_pid() -> Tf {
    Tf::from_pairs(
        &[(0.08, 0.0), (0.2, 1.0), (0.02, 2.0)],
        &[(1.0, 1.0), (0.01, 2.0)],
        0.0,
    )
    .expect("the paper's PID is a valid model")
}

/// The response of the TITO model to a unit gate step with the pump loop closed.
#[derive(Clone, Debug, Serialize)]
pub struct PumpLoopStep {
    /// Times (s).
    pub t: Vec<f64>,
    /// Reservoir level `y1 = y_up`.
    pub y1: Vec<f64>,
    /// Main-pool level `y2 = y_dwe`.
    pub y2: Vec<f64>,
    /// Pump command `u1`.
    pub u1: Vec<f64>,
    /// Step of the result (s).
    pub dt: f64,
    /// `max |y2_dt - y2_dt/2|` (and the same for `y1`, the larger of the two).
    pub error_estimate: f64,
    /// Analytic final value of `y1`.
    pub final_y1: f64,
    /// Analytic final value of `y2`.
    pub final_y2: f64,
}

struct Runs {
    y1: Vec<f64>,
    y2: Vec<f64>,
    u1: Vec<f64>,
}

fn run(m: &Tito, r: &Tf, h: f64, n: usize) -> Result<Runs, DesignError> {
    let [[g11, g12], [g21, g22]] = &m.g;
    let conv = |g: &Tf| -> Result<(Vec<f64>, Vec<f64>), DesignError> {
        let (s, ramp) = step_and_ramp(g, h, n, Method::Exact)?;
        Ok(weights(&s, &ramp, h, n))
    };
    let (d, _) = step_and_ramp(g12, h, n, Method::Exact)?;
    let (s22, _) = step_and_ramp(g22, h, n, Method::Exact)?;
    let (w0l, wl) = conv(&g11.mul(r))?;
    let (w0r, wr) = conv(r)?;
    let (w0x, wx) = conv(&g21.mul(r))?;
    let mut e = vec![0.0; n + 1];
    let mut y1 = vec![0.0; n + 1];
    // y1_k = d_k + A_k + e_k w_0, e_k = -y1_k, with A_k = e_0 w0_k + sum_{j=1}^{k-1} e_j w_{k-j}
    // by online sums (`e_0` enters through `w0`, so it is pushed as 0).
    let mut sums = OnlineConvolution::new(Arc::new(OnlineKernel::new(&wl)));
    y1[0] = d[0] / (1.0 + w0l[0]);
    e[0] = -y1[0];
    sums.push(0.0);
    for k in 1..=n {
        let a = e[0] * w0l[k] + sums.history();
        y1[k] = (d[k] + a) / (1.0 + wl[0]);
        e[k] = -y1[k];
        sums.push(e[k]);
    }
    // The held error through R and G21 R, all at once: e_0 w0_k + sum_{j=1}^{k} e_j w_{k-j}.
    let rest: Vec<f64> = (0..=n).map(|j| if j == 0 { 0.0 } else { e[j] }).collect();
    let apply = |w0: &[f64], w: &[f64]| -> Vec<f64> {
        convolve(&rest, w)
            .iter()
            .zip(w0)
            .map(|(c, a)| c + e[0] * a)
            .collect()
    };
    let u1 = apply(&w0r, &wr);
    let x = apply(&w0x, &wx);
    let y2 = (0..=n).map(|k| s22[k] + x[k]).collect();
    Ok(Runs { y1, y2, u1 })
}

/// The unit gate step (`u2`) of `model` with the pump loop closed by `controller`, over
/// `[0, t_end]` at `dt` (and `dt/2`, whose result is returned).
pub fn pump_loop_step(
    model: &Tito,
    controller: &Tf,
    t_end: f64,
    dt: f64,
) -> Result<PumpLoopStep, DesignError> {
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
    let n = (t_end / dt + 1e-9).floor() as usize;
    if n > 100_000 {
        return Err(DesignError::InvalidArgument {
            name: "t_end/dt",
            value: n as f64,
            reason: "at most 100000 steps (the scheme costs n^2); increase dt".into(),
        });
    }
    let [[g11, g12], [g21, g22]] = &model.g;
    check_stable(&g11.mul(controller))?;
    for g in [g12, g21, g22] {
        let p = rhp_zeros(&g.den)?;
        if p > 0 {
            return Err(DesignError::Unstable { rhp_poles: p });
        }
    }
    let a = run(model, controller, dt, n)?;
    let h = dt / 2.0;
    let b = run(model, controller, h, 2 * n)?;
    let error_estimate = (0..=n).fold(0.0f64, |m, k| {
        m.max((a.y2[k] - b.y2[2 * k]).abs())
            .max((a.y1[k] - b.y1[2 * k]).abs())
    });
    let (f1, f2) = final_values(model, controller);
    Ok(PumpLoopStep {
        t: (0..=2 * n).map(|k| k as f64 * h).collect(),
        y1: b.y1,
        y2: b.y2,
        u1: b.u1,
        dt: h,
        error_estimate,
        final_y1: f1,
        final_y2: f2,
    })
}

/// The gate-to-`y_dwe` transfer with the pump loop closed, as a block diagram with every
/// delay exact ([`crate::interconnect`]): `G22 + G21 (-R) G12/(1 + G11 R)`, the corrected
/// eq. (10). Its step response is that of [`pump_loop_step`] (the same holds), its
/// frequency response that of [`pump_loop_freq`]; it also gives the multiplied-out model
/// ([`System::quasi`]) and the diagram's internal stability.
pub fn pump_loop_system(model: &Tito, controller: &Tf) -> System {
    let [[g11, g12], [g21, g22]] = &model.g;
    System::parallel(vec![
        System::block(g22.clone()),
        System::series(vec![
            System::block(g12.clone()),
            System::feedback(System::gain(1.0), System::block(g11.mul(controller))),
            System::block(g21.mul(controller).neg()),
        ]),
    ])
}

/// The response of `y_dwe` (deviation) with the pump loop closed to a sampled gate input
/// `du` (deviations, held between samples, `dt` apart): the superposition
/// `y_k = sum_j (du_j - du_{j-1}) s_{k-j}` of the diagram's unit step `s` ([`pump_loop_system`]),
/// computed at `dt/2` and taken at the samples (exact for the held input; the only error is
/// the hold inside the loop, `O(dt^2)`). The diagram is checked for stability first.
/// `cache` keeps the elements' responses between calls (fits: see
/// [`crate::interconnect::BlockCache`]).
pub fn pump_loop_response(
    model: &Tito,
    controller: &Tf,
    du: &[f64],
    dt: f64,
    cache: Option<&BlockCache>,
) -> Result<Vec<f64>, DesignError> {
    pump_loop_system(model, controller).input_response(du, dt, cache)
}

/// Paper 001's eq. (14): the gate-to-`y_dwe` transfer with `tau_22` factored out and kept
/// exact, and the two remaining delays `tau_11` and `tau_12 + tau_21 - tau_22` replaced by
/// their `(order, order)` Padé approximants (eq. 13 is order 1):
///
/// ```text
/// e^{-tau22 s} [G22' + (G11' G22' P_11 - G12' G21' P_x) R] / (1 + G11' R P_11)
///   = e^{-tau22 s} (G22' - G12' G21' R P_x / (1 + G11' R P_11)),
/// ```
///
/// primes for the elements without their delays, as a diagram (the rational parts as
/// blocks, `e^{-tau22 s}` exact in series): one [`Tf`] of the whole would be a fractional
/// polynomial of too high a degree to simulate for the fractional models. Compare with
/// [`pump_loop_system`] for the error the approximation introduces. Needs
/// `tau_12 + tau_21 >= tau_22` (the paper's models: 0.45 + 5.4 - 4.05 = 1.8 s).
pub fn pump_loop_pade(model: &Tito, controller: &Tf, order: usize) -> Result<System, DesignError> {
    let [[g11, g12], [g21, g22]] = &model.g;
    let tx = g12.delay + g21.delay - g22.delay;
    if tx < 0.0 {
        return Err(DesignError::InvalidArgument {
            name: "tau12 + tau21 - tau22",
            value: tx,
            reason: "eq. (14) factors e^(-tau22 s) out, which needs tau12 + tau21 >= tau22".into(),
        });
    }
    let delay = |tau: f64| Tf::from_pairs(&[(1.0, 0.0)], &[(1.0, 0.0)], tau);
    let p11 = crate::pade::with_pade(&delay(g11.delay)?, order)?;
    let px = crate::pade::with_pade(&delay(tx)?, order)?;
    // Blocks, not products: the diagram multiplies them as far as the fractional simulation
    // takes them (a product of all would have too high a commensurate degree).
    let b = |g: Tf| System::block(g);
    let l = System::series(vec![b(g11.without_delay()), b(controller.clone()), b(p11)]);
    let cross = System::series(vec![
        b(g12.without_delay().neg()),
        b(g21.without_delay()),
        b(controller.clone()),
        b(px),
    ]);
    Ok(System::series(vec![
        b(delay(g22.delay)?),
        System::parallel(vec![
            b(g22.without_delay()),
            System::series(vec![System::feedback(System::gain(1.0), l), cross]),
        ]),
    ]))
}

/// The analytic final values `(y1, y2)` of the unit gate step with the loop closed.
pub fn final_values(model: &Tito, controller: &Tf) -> (f64, f64) {
    let [[g11, g12], [g21, g22]] = &model.g;
    let (k11, k12, k21, k22) = (
        g11.static_gain(),
        g12.static_gain(),
        g21.static_gain(),
        g22.static_gain(),
    );
    let r0 = controller.static_gain();
    if r0.is_infinite() {
        (0.0, k22 - k12 * k21 / k11)
    } else {
        let y1 = k12 / (1.0 + k11 * r0);
        (y1, k22 - k21 * r0 * y1)
    }
}

/// The frequency response of the gate-to-`y_dwe` transfer with the pump loop closed,
/// `(G22 + (G11 G22 - G12 G21) R)/(1 + G11 R)` at `s = j w`, every delay exact (paper 001,
/// eq. 12 and Fig. 14). Returns `(magnitude, phase in degrees)`, the phase unwrapped along
/// `w` (increasing; the grid must resolve the delays, `tau_22 dw < pi`).
pub fn pump_loop_freq(
    model: &Tito,
    controller: &Tf,
    w: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), DesignError> {
    if w.is_empty()
        || w.iter().any(|x| !(x.is_finite() && *x > 0.0))
        || w.windows(2).any(|p| p[1] <= p[0])
    {
        return Err(DesignError::InvalidArgument {
            name: "frequencies",
            value: f64::NAN,
            reason: "positive, finite and increasing".into(),
        });
    }
    let [[g11, g12], [g21, g22]] = &model.g;
    let (mut mag, mut ph) = (Vec::with_capacity(w.len()), Vec::with_capacity(w.len()));
    let mut prev: Option<f64> = None;
    for &x in w {
        let (a, b, c, d, r) = (
            g11.eval_jw(x),
            g12.eval_jw(x),
            g21.eval_jw(x),
            g22.eval_jw(x),
            controller.eval_jw(x),
        );
        let h = (d + (a * d - b * c) * r) / (1.0 + a * r);
        let raw = h.arg().to_degrees();
        let p = match prev {
            None => raw,
            Some(q) => raw + 360.0 * ((q - raw) / 360.0).round(),
        };
        prev = Some(p);
        mag.push(h.norm());
        ph.push(p);
    }
    Ok((mag, ph))
}

/// The gate-to-`y_dwe` frequency response with the pump loop closed ([`pump_loop_frequency`]).
#[derive(Clone, Debug, PartialEq)]
pub enum PumpLoopFrequency {
    /// The pump loop `G11 R` is stable: `H(j w)` is the response of the level to a sinusoidal
    /// gate.
    Stable {
        /// `|H(j w)|` on the grid.
        magnitude: Vec<f64>,
        /// `arg H(j w)` in degrees, unwrapped along the grid ([`pump_loop_freq`]).
        phase_deg: Vec<f64>,
        /// The first fall of `|H|` below `|H(0)|/sqrt(2)` up to the top of the grid
        /// ([`crate::frequency::pump_loop_bandwidth`]); `None` when it stays above, or
        /// `H(0) = 0`.
        bandwidth_rad_s: Option<f64>,
    },
    /// The pump loop is unstable: `H(j w)` is a number, but no response (the levels diverge
    /// whatever the gate does).
    Unstable {
        /// Closed-loop poles of `G11 R` in the right half-plane (Nyquist count).
        rhp_poles: i64,
    },
}

/// The frequency response of the gate-to-`y_dwe` transfer of paper 001 (eq. 12 corrected,
/// Fig. 14) with the pump loop closed by `controller`, on the increasing grid `w`:
///
/// ```text
/// H(j w) = (G22 + (G11 G22 - G12 G21) R)/(1 + G11 R)   at s = j w,
/// ```
///
/// every delay exact, with its bandwidth searched up to the last frequency of the grid. The
/// pump loop is checked first (the argument principle on the exact `G11 R`,
/// [`crate::stability::closed_loop_rhp_poles`]): an unstable one gives
/// [`PumpLoopFrequency::Unstable`] with its pole count and no numbers, since the response of
/// an unstable loop does not exist.
///
/// Errors: those of the stability count (an undecidable loop); an invalid grid
/// ([`DesignError::InvalidArgument`] named `frequencies`, from [`pump_loop_freq`]); the
/// bandwidth search ([`DesignError::InvalidArgument`] named `w_max`, or a delay too long to
/// scan).
pub fn pump_loop_frequency(
    model: &Tito,
    controller: &Tf,
    w: &[f64],
) -> Result<PumpLoopFrequency, DesignError> {
    let rhp_poles = crate::stability::closed_loop_rhp_poles(&model.g[0][0].mul(controller))?;
    if rhp_poles != 0 {
        return Ok(PumpLoopFrequency::Unstable { rhp_poles });
    }
    let (magnitude, phase_deg) = pump_loop_freq(model, controller, w)?;
    // pump_loop_freq refuses an empty grid, so the last point exists.
    let bandwidth_rad_s = crate::frequency::pump_loop_bandwidth(model, controller, w[w.len() - 1])?;
    Ok(PumpLoopFrequency::Stable {
        magnitude,
        phase_deg,
        bandwidth_rad_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_lti::continuous::{builtin, parse};

    #[test]
    fn final_values_of_the_paper_models() {
        // Table 1: 0.5 + 0.3563 * 0.8653/2.056; Table 2's G22 has zero gain.
        let r = paper_pid();
        let (a, b) = final_values(&builtin("paper001-table1").unwrap(), &r);
        assert_eq!(a, 0.0);
        assert!((b - (0.5 + 0.3563 * 0.8653 / 2.056)).abs() < 1e-12);
        let (_, b) = final_values(&builtin("paper001-table2").unwrap(), &r);
        assert!((b - 0.3563 * 0.8653 / 2.056).abs() < 1e-12);
        assert!(parse("1").is_ok());
    }

    #[test]
    fn pump_loop_frequency_in_closed_form_and_unstable_pump_loops() {
        // G12 = 0: H = (G22 + G11 G22 R)/(1 + G11 R) = G22 = e^{-0.5 s}/(2 s + 1), so
        // |H| = 1/sqrt(1 + 4 w^2), arg H = -atan(2 w) - 0.5 w, bandwidth 1/2 rad/s.
        let zero = Tf::from_pairs(&[], &[(1.0, 0.0)], 0.0).unwrap();
        let g11 = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
        let m = Tito {
            g: [
                [g11.clone(), zero],
                [g11.clone(), parse("1/(2*s+1)*exp(-0.5*s)").unwrap()],
            ],
            ..builtin("paper001-table2").unwrap()
        };
        let r = parse("(1.051*s+0.3175)/s").unwrap();
        let w = [0.01, 0.1, 0.5, 1.0, 3.0];
        let PumpLoopFrequency::Stable {
            magnitude,
            phase_deg,
            bandwidth_rad_s,
        } = pump_loop_frequency(&m, &r, &w).unwrap()
        else {
            panic!("the pump loop of eq. (18) is stable");
        };
        for (k, x) in w.iter().enumerate() {
            let mag = 1.0 / (1.0 + 4.0 * x * x).sqrt();
            let ph = (-(2.0 * x).atan() - 0.5 * x).to_degrees();
            assert!((magnitude[k] - mag).abs() < 1e-12, "{x}: {}", magnitude[k]);
            assert!((phase_deg[k] - ph).abs() < 1e-9, "{x}: {}", phase_deg[k]);
        }
        let b = bandwidth_rad_s.unwrap();
        assert!((b - 0.5).abs() < 1e-10, "{b}");
        // Searched only up to the grid's top: none below 0.5 rad/s.
        let low = pump_loop_frequency(&m, &r, &[0.01, 0.4]).unwrap();
        assert!(matches!(
            low,
            PumpLoopFrequency::Stable {
                bandwidth_rad_s: None,
                ..
            }
        ));
        // A gain of 10 on G11 (|G11| = 2.056 at low frequency, 1.05 s of delay) is unstable:
        // the count of the pump loop itself, and no numbers.
        let hot = Tf::gain(10.0);
        let z = crate::stability::closed_loop_rhp_poles(&g11.mul(&hot)).unwrap();
        assert!(z > 0);
        assert_eq!(
            pump_loop_frequency(&m, &hot, &w).unwrap(),
            PumpLoopFrequency::Unstable { rhp_poles: z }
        );
        // A grid that does not increase is refused by name.
        assert!(matches!(
            pump_loop_frequency(&m, &r, &[1.0, 0.5]),
            Err(DesignError::InvalidArgument {
                name: "frequencies",
                ..
            })
        ));
    }
}
