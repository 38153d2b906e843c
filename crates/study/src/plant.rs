//! The virtual canal as a plant stepped from outside: the canal of [`crate::canal_loop`]
//! (distant downstream control: one gate per pool, orifice offtakes) whose gate openings
//! are set by someone else, a PLC program or a SCADA loop, and which is advanced in time
//! by the caller (the Modbus server of `canalid canal serve` steps it in accelerated time).
//!
//! Offtake changes of a test ([`crate::canal_loop::TestSpec`]) take effect at their
//! simulated times, as in [`crate::canal_loop::run_closed_loop`].
//!
//! ```
//! use canalid_study::canal_loop::control_canal;
//! use canalid_study::plant::CanalPlant;
//! let sc = canalid_canal::scenario::builtin("asce2").unwrap();
//! let cc = control_canal(&sc, None).unwrap();
//! let mut plant = CanalPlant::new(cc, None).unwrap();
//! let y0 = plant.level_m(0);
//! plant.advance(600.0).unwrap();
//! // Nothing moved: the canal stays at its steady state.
//! assert!((plant.level_m(0) - y0).abs() < 1e-3);
//! ```

use crate::canal_loop::{gate_flow, offtake_flow, ControlCanal, LoopError, TestSpec};
use canalid_canal::model::Controls;
use canalid_canal::solver::Simulation;

/// A controlled canal advanced by its caller (module docs).
#[derive(Debug, Clone)]
pub struct CanalPlant {
    cc: ControlCanal,
    sim: Simulation,
    controls: Controls,
    demand_m3s: Vec<f64>,
    schedule: Vec<crate::canal_loop::Change>,
    next_change: usize,
    time_s: f64,
    step_s: f64,
    pending_s: f64,
}

/// The solver's time step of a plant unless [`CanalPlant::with_step`] says otherwise, s.
pub const DEFAULT_STEP_S: f64 = 10.0;

impl CanalPlant {
    /// The canal at its steady state (the initial demands at the targets), with the offtake
    /// changes of `test` to come.
    ///
    /// Errors: [`LoopError::Canal`] when the steady state cannot be set up.
    pub fn new(cc: ControlCanal, test: Option<&TestSpec>) -> Result<CanalPlant, LoopError> {
        let sim = Simulation::from_steady(
            cc.scenario.canal.clone(),
            cc.scenario.options,
            &cc.scenario.steady,
        )?;
        let controls = sim.controls().clone();
        let mut schedule = test.map(|t| t.schedule.clone()).unwrap_or_default();
        schedule.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        Ok(CanalPlant {
            demand_m3s: cc.initial_demand_m3s.clone(),
            cc,
            sim,
            controls,
            schedule,
            next_change: 0,
            time_s: 0.0,
            step_s: DEFAULT_STEP_S,
            pending_s: 0.0,
        })
    }

    /// The same plant with the solver stepping `step_s` seconds at a time (the implicit
    /// scheme takes any step; its accuracy in time is that of the step, so the step is fixed
    /// and does not follow how often the caller advances).
    ///
    /// Errors: [`LoopError::Tuning`] for a step that is not a positive finite number of
    /// seconds at most 3600.
    pub fn with_step(mut self, step_s: f64) -> Result<CanalPlant, LoopError> {
        if !(step_s.is_finite() && step_s > 0.0 && step_s <= 3600.0) {
            return Err(LoopError::Tuning {
                pool: 1,
                reason: format!("solver step {step_s} s: give 0 < step <= 3600 s"),
            });
        }
        self.step_s = step_s;
        Ok(self)
    }

    /// The canal as set up for control.
    pub fn canal(&self) -> &ControlCanal {
        &self.cc
    }

    /// The number of pools (and gates).
    pub fn pools(&self) -> usize {
        self.cc.pools()
    }

    /// Time asked for by [`CanalPlant::advance`] and not yet simulated (less than a step), s.
    pub fn pending_s(&self) -> f64 {
        self.pending_s
    }

    /// Simulated time since the start, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The level at the downstream end of pool `p` (0-based), metres (the controlled level).
    pub fn level_m(&self, p: usize) -> f64 {
        self.sim.downstream_level_m(p)
    }

    /// The target level of pool `p`, metres.
    pub fn target_level_m(&self, p: usize) -> f64 {
        self.cc.target_level_m[p]
    }

    /// The opening of pool `p`'s gate (its upstream gate), metres.
    pub fn gate_opening_m(&self, p: usize) -> f64 {
        self.controls.structures[p]
    }

    /// The flow through pool `p`'s gate at the present levels, m3/s.
    pub fn gate_flow_m3s(&self, p: usize) -> f64 {
        gate_flow(&self.sim, p, self.controls.structures[p])
    }

    /// The flow delivered by pool `p`'s offtake, m3/s.
    pub fn offtake_flow_m3s(&self, p: usize) -> f64 {
        offtake_flow(&self.sim, p)
    }

    /// The demand of pool `p`'s offtake, m3/s.
    pub fn demand_m3s(&self, p: usize) -> f64 {
        self.demand_m3s[p]
    }

    /// The largest opening of pool `p`'s gate, metres (`None`: not bounded).
    pub fn gate_height_m(&self, p: usize) -> Option<f64> {
        self.cc.gate_height_m[p]
    }

    /// Sets pool `p`'s gate opening, metres, held from now on.
    ///
    /// Errors: [`LoopError::Tuning`] naming the pool for an opening that is not a finite
    /// number in `[0, height]`: the plant refuses what a gate cannot do.
    pub fn set_gate_opening(&mut self, p: usize, opening_m: f64) -> Result<(), LoopError> {
        let height = self.cc.gate_height_m[p].unwrap_or(f64::INFINITY);
        if !(opening_m.is_finite() && opening_m >= 0.0 && opening_m <= height) {
            return Err(LoopError::Tuning {
                pool: p + 1,
                reason: format!(
                    "gate opening {opening_m} m: outside the gate's range [0, {height}] m"
                ),
            });
        }
        self.controls.structures[p] = opening_m;
        Ok(())
    }

    /// Advances the canal to exactly `t_end_s` (whole steps, then one shorter step for the
    /// rest); nothing kept for later. A time already passed does nothing.
    pub fn advance_to(&mut self, t_end_s: f64) -> Result<(), LoopError> {
        let rest = t_end_s - self.time_s;
        if rest <= 1e-9 {
            return Ok(());
        }
        self.pending_s = 0.0;
        self.run(rest)
    }

    /// Advances the canal by `dt_s` seconds with the present openings, in whole solver
    /// steps ([`CanalPlant::with_step`]): time asked for beyond the last whole step is kept
    /// for the next call, so [`CanalPlant::time_s`] moves by steps. The test's offtake
    /// changes take effect at their times (a step is split there).
    ///
    /// Errors: [`LoopError::Canal`] when the solver stops (a dry section, supercritical
    /// flow): the plant then stays where it stopped.
    pub fn advance(&mut self, dt_s: f64) -> Result<(), LoopError> {
        self.pending_s += dt_s.max(0.0);
        let whole = (self.pending_s / self.step_s + 1e-9).floor();
        if whole < 1.0 {
            return Ok(());
        }
        let span = whole * self.step_s;
        self.pending_s = (self.pending_s - span).max(0.0);
        self.run(span)
    }

    /// Simulates exactly `span` seconds in steps of at most the solver step, split at the
    /// test's offtake changes (which take effect there).
    fn run(&mut self, span: f64) -> Result<(), LoopError> {
        let end = self.time_s + span;
        while self.time_s < end - 1e-9 {
            // The next change, if it falls inside the interval.
            let mut stop = end;
            if let Some(c) = self.schedule.get(self.next_change) {
                if c.time_s <= self.time_s + 1e-9 {
                    self.demand_m3s[c.pool - 1] = c.flow_m3s;
                    self.controls.offtakes[c.pool - 1] =
                        self.cc.opening_for_demand(c.pool - 1, c.flow_m3s);
                    self.next_change += 1;
                    continue;
                }
                stop = stop.min(c.time_s);
            }
            let h = (stop - self.time_s).min(self.step_s);
            self.sim.step(h, &self.controls)?;
            self.time_s += h;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canal_loop::{builtin_test, control_canal};

    fn plant() -> CanalPlant {
        let sc = canalid_canal::scenario::builtin("asce2").unwrap();
        let cc = control_canal(&sc, None).unwrap();
        let test = builtin_test("unscheduled", &cc.initial_demand_m3s).unwrap();
        CanalPlant::new(cc, Some(&test)).unwrap()
    }

    #[test]
    fn time_moves_by_whole_steps_and_lands_on_the_end_asked() {
        let mut p = plant();
        p.advance(25.0).unwrap();
        assert_eq!((p.time_s(), p.pending_s()), (20.0, 5.0));
        p.advance(4.0).unwrap();
        assert_eq!(p.time_s(), 20.0);
        p.advance_to(37.0).unwrap();
        assert!((p.time_s() - 37.0).abs() < 1e-9 && p.pending_s() == 0.0);
        // A time already passed does nothing.
        p.advance_to(30.0).unwrap();
        assert!((p.time_s() - 37.0).abs() < 1e-9);
    }

    #[test]
    fn offtake_changes_happen_at_their_times_and_gates_stay_in_range() {
        // The unscheduled test raises pools 1, 3, 5, 7 at 2 h: the demand changes exactly
        // then, and not before.
        let mut p = plant();
        let d0 = p.demand_m3s(0);
        p.advance_to(7195.0).unwrap();
        assert_eq!(p.demand_m3s(0), d0);
        p.advance_to(7205.0).unwrap();
        assert!((p.demand_m3s(0) - 1.25 * d0).abs() < 1e-12 * d0);
        // An opening the gate cannot take is refused and changes nothing.
        let w = p.gate_opening_m(2);
        assert!(p.set_gate_opening(2, -0.1).is_err());
        assert!(p.set_gate_opening(2, f64::NAN).is_err());
        assert_eq!(p.gate_opening_m(2), w);
        assert!(p.with_step(0.0).is_err());
    }
}
