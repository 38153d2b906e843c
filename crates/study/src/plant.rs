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
}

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
        })
    }

    /// The canal as set up for control.
    pub fn canal(&self) -> &ControlCanal {
        &self.cc
    }

    /// The number of pools (and gates).
    pub fn pools(&self) -> usize {
        self.cc.pools()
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

    /// Advances the canal by `dt_s` seconds with the present openings; the test's offtake
    /// changes due by the end of the interval take effect at their times (the interval is
    /// split there).
    ///
    /// Errors: [`LoopError::Canal`] when the solver stops (a dry section, supercritical
    /// flow): the plant then stays where it stopped.
    pub fn advance(&mut self, dt_s: f64) -> Result<(), LoopError> {
        let end = self.time_s + dt_s;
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
            let h = stop - self.time_s;
            self.sim.step(h, &self.controls)?;
            self.time_s = stop;
        }
        Ok(())
    }
}
