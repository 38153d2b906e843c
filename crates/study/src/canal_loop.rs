//! Closed loop on the virtual canal: a digital PI on every pool of a Saint-Venant canal
//! (distant downstream control), the ASCE offtake tests and their indicators.
//!
//! **Where this lives.** `canalid-canal` knows no controller (it is stepped with actuator
//! values) and `canalid-design` knows no canal; this module composes both, with the
//! identification of `canalid-ident`, in the crate that already depends on the libraries it
//! orchestrates (the dependencies stay one-way: `study -> canal, design, ident`).
//!
//! **The loop.** Pool `k` (1-based) is controlled by its *upstream* gate: gate 1 is the head
//! gate, gate `k > 1` the check gate between pools `k-1` and `k` (distant downstream
//! control: the level at the pool's downstream end moves the gate at its upstream end). Each
//! PI computes a gate *flow* in velocity form (Åström and Hägglund 2006, ch. 3), every
//! `ts_s`, with `e = y_target - y`:
//!
//! ```text
//! dQ_k = Kp (e_k - e_{k-1}) + Ki Ts e_{k-1}          (zoh/forward integral)
//! Q_k  = Q_applied,k-1 + dQ_k (+ feedforward) (+ decoupler)
//! ```
//!
//! and the gate opening that passes `Q_k` at the current levels is set (the gate law
//! inverted, [`canalid_canal::structures::Structure::control_for_flow`]), held between 0 and
//! the gate height, moved at most `rate_max_m_per_s * ts_s` per sample and not at all when
//! the move is below `min_move_m` (the minimum gate movement, a deadband). The next increment
//! starts from the flow the *applied* opening passes: nothing winds up while a gate is at a
//! limit (conditional integration of the velocity form). Feedforward: a *scheduled* offtake
//! change `dQ` at `t_c` in pool `j` adds `dQ` to the gate flow of every pool `i <= j` at
//! `t_c - sum_{m=i..j} tau_m` (each pool's delay `tau_m`), the offtake itself changing at
//! `t_c`. Decoupler (optional): pool `i`'s controller adds the flow change just commanded at
//! the gate below it (pool `i+1`'s).
//!
//! **The canal.** A scenario whose head is a flow boundary gets a head gate fed by a
//! reservoir (its level 0.3 m above the steady level at the head, the gate as wide and high
//! as gate 1): every pool then has a gate. Offtakes become gravity orifices at the
//! downstream end of their pool, sized so that the initial demand is delivered at half
//! opening at the target depth; a demand change sets the opening that delivers it *at the
//! target depth*, so a level error becomes a delivery error (IAQ). These are canalid's
//! assumptions.
//!
//! **Indicators** (Clemmens, Kacerek, Grawitz and Schuurmans 1998, "Test cases for canal
//! control algorithms", *J. Irrig. Drain. Eng.* 124(1):23-30), per pool, with
//! `e(t) = y(t) - y_target` at the pool's downstream end, `y*` the target depth, the samples
//! `t_i` every `Dt` over the test window `[0, T]`:
//!
//! ```text
//! MAE = max_i |e(t_i)| / y* * 100                       (%)
//! IAE = (Dt / T) sum_i |e(t_i)| / y* * 100              (%)
//! StE = mean over t_i >= T - 2 h of |e(t_i)| / y* * 100 (%)
//! IAW = sum_i |Q_g(t_i) - Q_g(t_i-1)| - |Q_g(T) - Q_g(0)|      (m3/s, gate flow Q_g)
//! IAQ = (Dt / T) sum_i |Q_off(t_i) - Q_demand(t_i)|     (m3/s, offtake delivery error)
//! ```
//!
//! **The built-in tests** ([`builtin_test`], canalid's schedule: the original schedules of
//! tests 1-1 to 2-2 are not available to canalid): 24 h; at 2 h the demand of the offtakes of
//! pools 1, 3, 5, 7 rises by 25 % of its initial value (scheduled: known to the feedforward);
//! at 12 h the demand of pools 2, 4, 6, 8 falls by 25 %, scheduled in `scheduled` and
//! unscheduled (unknown to the feedforward) in `unscheduled`.

// `!(x > 0.0)` is deliberate: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over pools mirror the per-pool equations.
#![allow(clippy::needless_range_loop)]

use canalid_canal::model::{OfftakeKind, Upstream};
use canalid_canal::scenario::Scenario;
use canalid_canal::solver::{steady_state, Simulation, SteadySpec};
use canalid_canal::structures::{GateLaw, Structure};
use canalid_canal::{CanalError, G};
use canalid_design::digital::{
    digital_margins, digital_pi_at_crossover, digital_stable, pi_coefficients, DiscretePlant,
    Discretization,
};
use canalid_design::plc::{limit_move, velocity_increment, MoveLimits};
use canalid_ident::{identify, IdentifyOptions, Orders, Record, Structure as ModelStructure};
use serde::{Deserialize, Serialize};

/// Version of the JSON written by `canalid canal control`.
pub const SCHEMA_VERSION: u32 = 1;

/// Extra head of the reservoir above the steady level at the head of the canal, metres,
/// when a flow boundary is replaced by a head gate.
pub const HEAD_GATE_DROP_M: f64 = 0.3;

/// The window of StE: the last 2 h of the test (Clemmens et al. 1998).
pub const STEADY_WINDOW_S: f64 = 7200.0;

/// What can go wrong in a closed-loop run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoopError {
    /// The canal (set-up or solver).
    #[error(transparent)]
    Canal(#[from] CanalError),
    /// The canal cannot be controlled this way.
    #[error("scenario `{scenario}`: {reason}")]
    Scenario {
        /// Scenario name.
        scenario: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A controller or test file is wrong.
    #[error("`{file}`: {message}")]
    File {
        /// The file.
        file: String,
        /// What is wrong (with line and key when known) and what to do.
        message: String,
    },
    /// The tuning of one pool failed.
    #[error("pool {pool}: {reason}")]
    Tuning {
        /// Pool, 1-based.
        pool: usize,
        /// What failed and what to do.
        reason: String,
    },
    /// The solver stopped during the run; the samples done are in `run`.
    #[error("the closed loop stopped at t = {time_s} s: {source}")]
    Stopped {
        /// Time of the failing step, seconds.
        time_s: f64,
        /// The samples done.
        run: Box<RunRecord>,
        /// The solver's error.
        source: Box<CanalError>,
    },
}

/// One pool's digital PI and its actuator limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoolController {
    /// Proportional gain, m3/s of gate flow per metre of level error.
    pub kp: f64,
    /// Integral gain, m3/s per metre per second.
    pub ki: f64,
    /// Sample time, seconds.
    pub ts_s: f64,
    /// Largest opening, metres (`None`: the gate's height, or unbounded).
    pub opening_max_m: Option<f64>,
    /// Largest gate speed, metres per second (`None`: none).
    pub rate_max_m_per_s: Option<f64>,
    /// Minimum gate movement, metres: a smaller move is not made (0: none).
    pub min_move_m: f64,
    /// How the gains were obtained.
    pub source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileControllers {
    pool: Vec<FilePool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePool {
    kp: f64,
    ki: f64,
    ts_s: f64,
    opening_max_m: Option<f64>,
    rate_max_m_per_s: Option<f64>,
    min_move_m: Option<f64>,
}

/// Reads controllers from TOML: one `[[pool]]` per pool, upstream first, with `kp`, `ki`,
/// `ts_s` and optionally `opening_max_m`, `rate_max_m_per_s`, `min_move_m`.
///
/// ```
/// let c = canalid_study::canal_loop::controllers_from_toml(
///     "[[pool]]\nkp = 2.0\nki = 0.001\nts_s = 60.0\nmin_move_m = 0.005\n", "pi.toml", 1)?;
/// assert_eq!(c[0].min_move_m, 0.005);
/// # Ok::<(), canalid_study::canal_loop::LoopError>(())
/// ```
///
/// Errors: [`LoopError::File`] for bad TOML, an unknown key, a value out of range or a count
/// of pools that is not `n_pools`.
pub fn controllers_from_toml(
    text: &str,
    file: &str,
    n_pools: usize,
) -> Result<Vec<PoolController>, LoopError> {
    read_controllers(text, file, Some(n_pools))
}

/// Reads controllers from TOML as [`controllers_from_toml`], for a canal of any number of
/// pools (at least one `[[pool]]`): what `canalid controller export` reads.
///
/// Errors: [`LoopError::File`] as [`controllers_from_toml`], and for a file without
/// `[[pool]]` tables.
pub fn controllers_from_toml_any(text: &str, file: &str) -> Result<Vec<PoolController>, LoopError> {
    read_controllers(text, file, None)
}

fn read_controllers(
    text: &str,
    file: &str,
    n_pools: Option<usize>,
) -> Result<Vec<PoolController>, LoopError> {
    let bad = |message: String| LoopError::File {
        file: file.to_string(),
        message,
    };
    let f: FileControllers =
        toml::from_str(text).map_err(|e| bad(e.to_string().trim_end().replace('\n', " ")))?;
    match n_pools {
        Some(n_pools) if f.pool.len() != n_pools => {
            return Err(bad(format!(
                "{} [[pool]] tables for a canal of {n_pools} pools: give one per pool, upstream first",
                f.pool.len()
            )));
        }
        None if f.pool.is_empty() => {
            return Err(bad(
                "no [[pool]] table: give one per pool, upstream first".to_string()
            ));
        }
        _ => {}
    }
    f.pool
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let check = |name: &str, v: f64, ok: bool, want: &str| {
                if ok && v.is_finite() {
                    Ok(v)
                } else {
                    Err(bad(format!(
                        "[[pool]] {} key `{name}` = {v}: {want}",
                        k + 1
                    )))
                }
            };
            check("kp", p.kp, p.kp >= 0.0, "give a gain >= 0")?;
            check("ki", p.ki, p.ki > 0.0, "give an integral gain > 0")?;
            check("ts_s", p.ts_s, p.ts_s > 0.0, "give a sample time > 0 s")?;
            if let Some(v) = p.opening_max_m {
                check("opening_max_m", v, v > 0.0, "give an opening > 0 m")?;
            }
            if let Some(v) = p.rate_max_m_per_s {
                check("rate_max_m_per_s", v, v > 0.0, "give a speed > 0 m/s")?;
            }
            let mm = p.min_move_m.unwrap_or(0.0);
            check("min_move_m", mm, mm >= 0.0, "give a movement >= 0 m")?;
            Ok(PoolController {
                kp: p.kp,
                ki: p.ki,
                ts_s: p.ts_s,
                opening_max_m: p.opening_max_m,
                rate_max_m_per_s: p.rate_max_m_per_s,
                min_move_m: mm,
                source: format!("file {file}"),
            })
        })
        .collect()
}

/// An offtake demand change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Change {
    /// When, seconds from the start.
    pub time_s: f64,
    /// Pool of the offtake, 1-based.
    pub pool: usize,
    /// The new demand, m3/s.
    pub flow_m3s: f64,
    /// Known in advance (fed forward) or not.
    pub scheduled: bool,
}

/// A test: its length and its offtake changes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TestSpec {
    /// Name (`scheduled`, `unscheduled`, or the file's).
    pub name: String,
    /// What it is, and whose schedule it is.
    pub description: String,
    /// Length, seconds.
    pub duration_s: f64,
    /// The changes, in time order.
    pub schedule: Vec<Change>,
}

/// Names of the built-in tests.
pub const BUILTIN_TESTS: [&str; 2] = ["scheduled", "unscheduled"];

/// The built-in test `name` ([`BUILTIN_TESTS`]) on a canal whose offtakes start at
/// `initial_demand_m3s` (one per pool): canalid's schedule (module docs).
pub fn builtin_test(name: &str, initial_demand_m3s: &[f64]) -> Option<TestSpec> {
    let unscheduled = match name {
        "scheduled" => false,
        "unscheduled" => true,
        _ => return None,
    };
    let mut schedule = Vec::new();
    for (k, q) in initial_demand_m3s.iter().enumerate() {
        if k % 2 == 0 {
            schedule.push(Change {
                time_s: 7200.0,
                pool: k + 1,
                flow_m3s: 1.25 * q,
                scheduled: true,
            });
        }
    }
    for (k, q) in initial_demand_m3s.iter().enumerate() {
        if k % 2 == 1 {
            schedule.push(Change {
                time_s: 43200.0,
                pool: k + 1,
                flow_m3s: 0.75 * q,
                scheduled: !unscheduled,
            });
        }
    }
    Some(TestSpec {
        name: name.to_string(),
        description: format!(
            "canalid's schedule (not the original ASCE test schedule, which canalid does not have): 24 h; at 2 h the offtakes of pools 1, 3, 5, 7 rise by 25 % (scheduled); at 12 h those of pools 2, 4, 6, 8 fall by 25 % ({})",
            if unscheduled { "unscheduled: unknown to the feedforward" } else { "scheduled" }
        ),
        duration_s: 86400.0,
        schedule,
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTest {
    name: Option<String>,
    duration_s: f64,
    #[serde(default)]
    change: Vec<Change>,
}

/// Reads a test from TOML: `duration_s`, optional `name`, and `[[change]]` tables with
/// `time_s`, `pool` (1-based), `flow_m3s` (the new demand) and `scheduled` (true or false).
///
/// Errors: [`LoopError::File`] for bad TOML, an unknown key, a pool out of range, a time
/// outside the test or a negative demand.
pub fn test_from_toml(text: &str, file: &str, n_pools: usize) -> Result<TestSpec, LoopError> {
    let bad = |message: String| LoopError::File {
        file: file.to_string(),
        message,
    };
    let f: FileTest =
        toml::from_str(text).map_err(|e| bad(e.to_string().trim_end().replace('\n', " ")))?;
    if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
        return Err(bad(format!(
            "key `duration_s` = {}: give a length > 0 s",
            f.duration_s
        )));
    }
    for (i, c) in f.change.iter().enumerate() {
        if !(c.pool >= 1 && c.pool <= n_pools) {
            return Err(bad(format!(
                "[[change]] {}: pool = {}: give a pool from 1 to {n_pools}",
                i + 1,
                c.pool
            )));
        }
        if !(c.time_s >= 0.0 && c.time_s < f.duration_s) {
            return Err(bad(format!(
                "[[change]] {}: time_s = {}: give a time from 0 to duration_s",
                i + 1,
                c.time_s
            )));
        }
        if !(c.flow_m3s.is_finite() && c.flow_m3s >= 0.0) {
            return Err(bad(format!(
                "[[change]] {}: flow_m3s = {}: give a demand >= 0 m3/s",
                i + 1,
                c.flow_m3s
            )));
        }
    }
    let mut schedule = f.change;
    schedule.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    Ok(TestSpec {
        name: f.name.unwrap_or_else(|| file.to_string()),
        description: format!("the user's test from {file}"),
        duration_s: f.duration_s,
        schedule,
    })
}

/// A canal set up for distant downstream control (module docs).
#[derive(Debug, Clone)]
pub struct ControlCanal {
    /// The scenario as controlled: head gate, orifice offtakes.
    pub scenario: Scenario,
    /// Target depth at the downstream end of each pool, metres.
    pub target_depth_m: Vec<f64>,
    /// Target level (bed + depth) at the downstream end of each pool, metres.
    pub target_level_m: Vec<f64>,
    /// Initial demand of the offtake of each pool, m3/s.
    pub initial_demand_m3s: Vec<f64>,
    /// Flow leaving the end of the canal, m3/s.
    pub end_flow_m3s: f64,
    /// Height (largest opening) of each pool's gate, metres.
    pub gate_height_m: Vec<Option<f64>>,
    /// `Cd a sqrt(2 g y*)` of each pool's offtake orifice: the flow at full opening at the
    /// target depth, m3/s.
    offtake_capacity_m3s: Vec<f64>,
}

impl ControlCanal {
    /// The number of pools.
    pub fn pools(&self) -> usize {
        self.target_depth_m.len()
    }

    /// The steady spec holding the demands `demand_m3s` at the targets.
    pub fn steady_for(&self, demand_m3s: &[f64]) -> SteadySpec {
        let mut s = self.scenario.steady.clone();
        s.offtakes = demand_m3s
            .iter()
            .zip(&self.offtake_capacity_m3s)
            .map(|(q, c)| q / c)
            .collect();
        s.inflow_m3s = demand_m3s.iter().sum::<f64>() + self.end_flow_m3s;
        s
    }

    /// The offtake opening (fraction) that delivers `demand_m3s` in pool `p` (0-based) at
    /// the target depth.
    pub(crate) fn opening_for_demand(&self, p: usize, demand_m3s: f64) -> f64 {
        demand_m3s / self.offtake_capacity_m3s[p]
    }
}

/// Sets up `scenario` for distant downstream control: one offtake per pool, a gate between
/// every two pools, a flow or reservoir head (module docs). `gate_height_m` gives the height
/// of each pool's gate (upstream first) when the scenario's gates have none.
///
/// Errors: [`LoopError::Scenario`] for a canal that cannot be controlled this way (a weir
/// between pools, a level boundary at the head, not one offtake per pool);
/// [`LoopError::Canal`] when its steady state cannot be set up.
pub fn control_canal(
    scenario: &Scenario,
    gate_height_m: Option<&[f64]>,
) -> Result<ControlCanal, LoopError> {
    let name = scenario.canal.name.clone();
    let bad = |reason: String| LoopError::Scenario {
        scenario: name.clone(),
        reason,
    };
    let canal = &scenario.canal;
    let np = canal.pools.len();
    if canal.links.iter().any(|s| !s.is_gate()) {
        return Err(bad(
            "distant downstream control moves gates; a weir between pools cannot be controlled"
                .into(),
        ));
    }
    if canal.pools.iter().any(|p| p.offtakes.len() != 1) {
        return Err(bad(
            "the ASCE tests need one offtake per pool (at its downstream end)".into(),
        ));
    }
    if !matches!(
        canal.downstream,
        canalid_canal::model::Downstream::Flow
            | canalid_canal::model::Downstream::Rating { .. }
            | canalid_canal::model::Downstream::Structure { .. }
    ) {
        return Err(bad(
            "the end of the canal must be a flow, a rating or a structure (a level boundary fixes the last pool's level)".into(),
        ));
    }
    let (state0, _) = steady_state(canal, scenario.options.dx_m, &scenario.steady)?;
    let grid = canalid_canal::solver::Grid::checked(canal, scenario.options.dx_m)?;
    let mut sc = scenario.clone();
    let mut demand = Vec::with_capacity(np);
    let imposed = canal
        .offtakes()
        .iter()
        .all(|(_, o)| matches!(o.kind, OfftakeKind::Imposed));
    if !imposed {
        return Err(bad(
            "the offtakes must be given as imposed flows (the loop sizes their orifices)".into(),
        ));
    }
    let mut capacity = Vec::with_capacity(np);
    let target_depth_m = scenario.steady.target_depths_m.clone();
    let mut target_level_m = Vec::with_capacity(np);
    for (p, pool) in sc.canal.pools.iter_mut().enumerate() {
        let q0 = scenario.steady.offtakes[p];
        demand.push(q0);
        let y = target_depth_m[p];
        let bed_end = grid.bed_m[grid.pool_last[p]];
        target_level_m.push(bed_end + y);
        let cd = 0.6;
        // Half open at the initial demand (or 0.1 m3/s for a closed offtake).
        let area = 2.0 * q0.max(0.1 * scenario.steady.inflow_m3s / np as f64)
            / (cd * (2.0 * G * y).sqrt());
        capacity.push(cd * area * (2.0 * G * y).sqrt());
        pool.offtakes[0].kind = OfftakeKind::Orifice {
            cd,
            area_m2: area,
            invert_elevation_m: bed_end,
        };
        pool.offtakes[0].position_m = pool.reach.length_m;
    }
    let n = grid.len();
    // A closed end (WM: 0 m3/s) keeps a leak of 1e-4 of the head flow: the steady profile
    // of the scheme is integrated with the flow of each cell, which must stay > 0.
    let end_flow = state0.flow_m3s[n - 1].max(1e-4 * scenario.steady.inflow_m3s);
    let mut heights: Vec<Option<f64>> = Vec::with_capacity(np);
    match canal.upstream {
        Upstream::Flow => {
            let (width, h) = match canal.links.first() {
                Some(Structure::Gate {
                    width_m, height_m, ..
                }) => (*width_m, *height_m),
                _ => (canal.pools[0].reach.section.bottom_width_m, None),
            };
            let h = gate_height_m.and_then(|g| g.first().copied()).or(h);
            sc.canal.upstream = Upstream::Reservoir {
                structure: Structure::Gate {
                    width_m: width,
                    sill_elevation_m: canal.pools[0].upstream_bed_elevation_m,
                    law: GateLaw::Orifice {
                        cd: 0.61,
                        cc: 0.611,
                    },
                    height_m: h,
                },
            };
            sc.steady.reservoir_level_m =
                Some(grid.bed_m[0] + state0.depth_m[0] + HEAD_GATE_DROP_M);
            heights.push(h);
        }
        Upstream::Reservoir { structure } => heights.push(
            structure
                .height_m()
                .or(gate_height_m.and_then(|g| g.first().copied())),
        ),
        Upstream::Level => return Err(bad(
            "the head is a level boundary: it has no gate to move; give a flow or a reservoir head"
                .into(),
        )),
    }
    for (k, s) in sc.canal.links.iter_mut().enumerate() {
        let given = gate_height_m.and_then(|g| g.get(k + 1).copied());
        if let Structure::Gate { height_m, .. } = s {
            if height_m.is_none() {
                *height_m = given;
            }
            heights.push(*height_m);
        }
    }
    let mut cc = ControlCanal {
        scenario: sc,
        target_depth_m,
        target_level_m,
        initial_demand_m3s: demand.clone(),
        end_flow_m3s: end_flow,
        gate_height_m: heights,
        offtake_capacity_m3s: capacity,
    };
    cc.scenario.steady = cc.steady_for(&demand);
    // The set-up must start.
    steady_state(
        &cc.scenario.canal,
        cc.scenario.options.dx_m,
        &cc.scenario.steady,
    )?;
    Ok(cc)
}

/// The ASCE gate heights (upstream first: the head gate as high as gate 1) of the built-in
/// `asce1` and `asce2` scenarios.
pub fn asce_gate_heights(c: &canalid_canal::asce::AsceCanal) -> Vec<f64> {
    let mut h = vec![c.pools[0].gate_m.map(|g| g.1).unwrap_or(1.0)];
    for p in &c.pools[..7] {
        h.push(p.gate_m.map(|g| g.1).unwrap_or(1.0));
    }
    h
}

/// Options of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LoopOptions {
    /// Feed the scheduled changes forward.
    pub feedforward: bool,
    /// Decouple each pool from the gate below it.
    pub decouple: bool,
}

/// The record of a run, sampled at the smallest controller sample time.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct RunRecord {
    /// Sample times, seconds.
    pub time_s: Vec<f64>,
    /// Flow through the head gate (pool 1's gate), m3/s.
    pub head_flow_m3s: Vec<f64>,
    /// Level at the downstream end of each pool (`[pool][sample]`), metres.
    pub level_m: Vec<Vec<f64>>,
    /// Target level of each pool, metres.
    pub target_m: Vec<Vec<f64>>,
    /// Opening of each pool's gate, held over `[t, t + Ts)`, metres.
    pub gate_opening_m: Vec<Vec<f64>>,
    /// Flow through each pool's gate at `t`, m3/s.
    pub gate_flow_m3s: Vec<Vec<f64>>,
    /// Flow delivered by each pool's offtake at `t`, m3/s.
    pub offtake_m3s: Vec<Vec<f64>>,
    /// Demand of each pool's offtake at `t`, m3/s.
    pub demand_m3s: Vec<Vec<f64>>,
}

impl RunRecord {
    fn new(np: usize) -> RunRecord {
        RunRecord {
            level_m: vec![vec![]; np],
            target_m: vec![vec![]; np],
            gate_opening_m: vec![vec![]; np],
            gate_flow_m3s: vec![vec![]; np],
            offtake_m3s: vec![vec![]; np],
            demand_m3s: vec![vec![]; np],
            ..Default::default()
        }
    }

    /// The CSV columns: `time_s`, `head_flow_m3s`, then per pool `k`: `level_<k>_m`,
    /// `target_<k>_m`, `gate_<k>_opening_m`, `gate_<k>_flow_m3s`, `offtake_<k>_m3s`.
    pub fn columns(&self) -> (Vec<String>, Vec<Vec<f64>>) {
        let mut names = vec!["head_flow_m3s".to_string()];
        let mut cols = vec![self.head_flow_m3s.clone()];
        for k in 0..self.level_m.len() {
            let i = k + 1;
            names.push(format!("level_{i}_m"));
            cols.push(self.level_m[k].clone());
            names.push(format!("target_{i}_m"));
            cols.push(self.target_m[k].clone());
            names.push(format!("gate_{i}_opening_m"));
            cols.push(self.gate_opening_m[k].clone());
            names.push(format!("gate_{i}_flow_m3s"));
            cols.push(self.gate_flow_m3s[k].clone());
            names.push(format!("offtake_{i}_m3s"));
            cols.push(self.offtake_m3s[k].clone());
        }
        (names, cols)
    }
}

/// The indicators of one pool (module docs for the formulas).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoolIndicators {
    /// Pool, 1-based.
    pub pool: usize,
    /// Maximum absolute error, % of the target depth.
    pub mae_percent: f64,
    /// Integrated absolute error, % of the target depth.
    pub iae_percent: f64,
    /// Steady-state error over the last 2 h, % of the target depth.
    pub ste_percent: f64,
    /// Integrated absolute gate-flow change less the net change, m3/s.
    pub iaw: f64,
    /// Mean absolute offtake delivery error, m3/s.
    pub iaq: f64,
}

/// Max or mean over pools.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// MAE, %.
    pub mae_percent: f64,
    /// IAE, %.
    pub iae_percent: f64,
    /// StE, %.
    pub ste_percent: f64,
    /// IAW, m3/s.
    pub iaw: f64,
    /// IAQ, m3/s.
    pub iaq: f64,
}

/// The indicators per pool and over pools.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Indicators {
    /// Per pool.
    pub pools: Vec<PoolIndicators>,
    /// The largest over pools.
    pub max: Summary,
    /// The mean over pools.
    pub mean: Summary,
}

/// The indicators of `run` for the target depths `target_depth_m` (module docs).
pub fn indicators(run: &RunRecord, target_depth_m: &[f64]) -> Indicators {
    let n = run.time_s.len();
    let t_end = run.time_s.last().copied().unwrap_or(0.0);
    let dt = if n > 1 {
        run.time_s[1] - run.time_s[0]
    } else {
        0.0
    };
    let span = (n as f64 * dt).max(f64::MIN_POSITIVE);
    let mut pools = Vec::new();
    for (p, ystar) in target_depth_m.iter().enumerate() {
        let e: Vec<f64> = (0..n)
            .map(|i| (run.level_m[p][i] - run.target_m[p][i]).abs() / ystar * 100.0)
            .collect();
        let mae = e.iter().fold(0.0f64, |m, v| m.max(*v));
        let iae = dt / span * e.iter().sum::<f64>();
        let last: Vec<f64> = (0..n)
            .filter(|&i| run.time_s[i] >= t_end + dt - STEADY_WINDOW_S - 1e-9)
            .map(|i| e[i])
            .collect();
        let ste = last.iter().sum::<f64>() / last.len().max(1) as f64;
        let q = &run.gate_flow_m3s[p];
        let iaw = if n > 1 {
            q.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() - (q[n - 1] - q[0]).abs()
        } else {
            0.0
        };
        let iaq = dt / span
            * (0..n)
                .map(|i| (run.offtake_m3s[p][i] - run.demand_m3s[p][i]).abs())
                .sum::<f64>();
        pools.push(PoolIndicators {
            pool: p + 1,
            mae_percent: mae,
            iae_percent: iae,
            ste_percent: ste,
            iaw,
            iaq,
        });
    }
    let over = |f: &dyn Fn(&PoolIndicators) -> f64, mean: bool| {
        let v: Vec<f64> = pools.iter().map(f).collect();
        if mean {
            v.iter().sum::<f64>() / v.len().max(1) as f64
        } else {
            v.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x))
        }
    };
    let summary = |mean: bool| Summary {
        mae_percent: over(&|p| p.mae_percent, mean),
        iae_percent: over(&|p| p.iae_percent, mean),
        ste_percent: over(&|p| p.ste_percent, mean),
        iaw: over(&|p| p.iaw, mean),
        iaq: over(&|p| p.iaq, mean),
    };
    Indicators {
        max: summary(false),
        mean: summary(true),
        pools,
    }
}

/// The volume balance of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunBalance {
    /// Stored volume at the start, m3.
    pub initial_volume_m3: f64,
    /// Stored volume at the end, m3.
    pub final_volume_m3: f64,
    /// Inflow less outflow less offtakes over the run, m3.
    pub net_inflow_m3: f64,
    /// `(V_end - V_start - net inflow) / V_end`.
    pub relative_imbalance: f64,
}

/// The result of [`run_closed_loop`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopResult {
    /// The record.
    pub run: RunRecord,
    /// The indicators.
    pub indicators: Indicators,
    /// The mass balance.
    pub balance: RunBalance,
    /// Time each pool's gate spent at a limit (closed, at its height, or rate-limited),
    /// seconds.
    pub saturation_s: Vec<f64>,
}

/// The gate flow of pool `p`'s gate (structure `p`) at the levels of `sim` and `opening`.
pub(crate) fn gate_flow(sim: &Simulation, p: usize, opening: f64) -> f64 {
    let (s, _) = sim.canal().structures()[p];
    let zu = if p == 0 {
        sim.controls().upstream
    } else {
        sim.downstream_level_m(p - 1)
    };
    s.flow(zu, sim.upstream_level_m(p), opening).0
}

/// The opening of pool `p`'s gate that passes `flow_m3s` at the levels of `sim`, held in
/// `[0, height]`; the bool says whether a limit held it.
fn opening_for(sim: &Simulation, p: usize, flow_m3s: f64, height: Option<f64>) -> (f64, bool) {
    let (s, _) = sim.canal().structures()[p];
    let zu = if p == 0 {
        sim.controls().upstream
    } else {
        sim.downstream_level_m(p - 1)
    };
    let zd = sim.upstream_level_m(p);
    let hmax = height.unwrap_or(f64::INFINITY);
    if !(flow_m3s > 0.0) {
        return (0.0, true);
    }
    let w = match s.control_for_flow("gate", zu, zd, flow_m3s) {
        Ok(w) => w,
        Err(_) => return (hmax.min(zu - sill(s)).max(0.0), true),
    };
    if w > hmax {
        (hmax, true)
    } else {
        (w, false)
    }
}

fn sill(s: &Structure) -> f64 {
    match *s {
        Structure::Gate {
            sill_elevation_m, ..
        } => sill_elevation_m,
        Structure::Weir { .. } => 0.0,
    }
}

/// The delay of each pool, seconds: the IDZ delay at the initial flows.
pub fn pool_delays_s(cc: &ControlCanal) -> Result<Vec<f64>, LoopError> {
    let models = idz_models(cc, &cc.initial_demand_m3s)?;
    Ok(models.iter().map(|m| m.delay_s).collect())
}

fn idz_models(
    cc: &ControlCanal,
    demand: &[f64],
) -> Result<Vec<canalid_canal::idz::IdzModel>, LoopError> {
    let spec = cc.steady_for(demand);
    let (state, _) = steady_state(&cc.scenario.canal, cc.scenario.options.dx_m, &spec)?;
    let grid = canalid_canal::solver::Grid::checked(&cc.scenario.canal, cc.scenario.options.dx_m)?;
    (0..cc.pools())
        .map(|p| {
            canalid_canal::idz::idz(
                &cc.scenario.canal.pools[p].reach,
                state.flow_m3s[grid.pool_first[p]],
                cc.target_depth_m[p],
            )
            .map_err(LoopError::from)
        })
        .collect()
}

/// Runs `test` on `cc` with `controllers` (one per pool) from the steady state at the
/// initial demands. `progress` is called with the fraction done.
///
/// Errors: [`LoopError::Tuning`] for controllers that do not fit (count, sample times that
/// are not whole multiples of the smallest); [`LoopError::Stopped`] (with the samples done)
/// when the solver stops; [`LoopError::Canal`] for the set-up.
pub fn run_closed_loop(
    cc: &ControlCanal,
    controllers: &[PoolController],
    test: &TestSpec,
    options: LoopOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<LoopResult, LoopError> {
    let np = cc.pools();
    if controllers.len() != np {
        return Err(LoopError::Tuning {
            pool: controllers.len().min(np) + 1,
            reason: format!("{} controllers for {np} pools", controllers.len()),
        });
    }
    let base = controllers
        .iter()
        .map(|c| c.ts_s)
        .fold(f64::INFINITY, f64::min);
    let every: Vec<usize> = controllers
        .iter()
        .enumerate()
        .map(|(p, c)| {
            let m = (c.ts_s / base).round();
            if (m * base - c.ts_s).abs() > 1e-9 * c.ts_s {
                Err(LoopError::Tuning {
                    pool: p + 1,
                    reason: format!(
                        "sample time {} s is not a whole multiple of the smallest, {base} s",
                        c.ts_s
                    ),
                })
            } else {
                Ok(m as usize)
            }
        })
        .collect::<Result<_, _>>()?;
    let steps = (test.duration_s / base).round() as usize;
    if steps == 0 || steps > canalid_canal::experiment::MAX_STEPS {
        return Err(LoopError::Tuning {
            pool: 1,
            reason: format!(
                "{steps} control steps of {base} s: give a test of 1 to {} steps",
                canalid_canal::experiment::MAX_STEPS
            ),
        });
    }
    let mut sim = Simulation::from_steady(
        cc.scenario.canal.clone(),
        cc.scenario.options,
        &cc.scenario.steady,
    )?;
    let tau = pool_delays_s(cc)?;
    // Feedforward events (time, pool, dQ).
    let mut ff: Vec<(f64, usize, f64)> = Vec::new();
    if options.feedforward {
        let mut demand = cc.initial_demand_m3s.clone();
        for c in &test.schedule {
            let j = c.pool - 1;
            let dq = c.flow_m3s - demand[j];
            demand[j] = c.flow_m3s;
            if c.scheduled {
                for i in 0..=j {
                    let lead: f64 = tau[i..=j].iter().sum();
                    ff.push(((c.time_s - lead).max(0.0), i, dq));
                }
            }
        }
    }
    let mut controls = sim.controls().clone();
    let mut demand = cc.initial_demand_m3s.clone();
    let mut q_applied: Vec<f64> = (0..np)
        .map(|p| gate_flow(&sim, p, controls.structures[p]))
        .collect();
    let mut e_prev = vec![0.0; np];
    let mut saturation = vec![0.0; np];
    let mut rec = RunRecord::new(np);
    let grid = sim.grid().clone();
    let mut next_change = 0;
    let mut next_ff = 0;
    ff.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut cmd_change = vec![0.0; np];
    for k in 0..steps {
        let t = k as f64 * base;
        while next_change < test.schedule.len() && test.schedule[next_change].time_s <= t + 1e-9 {
            let c = test.schedule[next_change];
            demand[c.pool - 1] = c.flow_m3s;
            controls.offtakes[c.pool - 1] = cc.opening_for_demand(c.pool - 1, c.flow_m3s);
            next_change += 1;
        }
        let mut ff_now = vec![0.0; np];
        while next_ff < ff.len() && ff[next_ff].0 <= t + 1e-9 {
            ff_now[ff[next_ff].1] += ff[next_ff].2;
            next_ff += 1;
        }
        // Downstream first, so that the decoupler sees the change just commanded below.
        for p in (0..np).rev() {
            cmd_change[p] = 0.0;
            if k % every[p] != 0 && ff_now[p] == 0.0 {
                continue;
            }
            let c = &controllers[p];
            let mut q = q_applied[p] + ff_now[p];
            if k % every[p] == 0 {
                let e = cc.target_level_m[p] - sim.downstream_level_m(p);
                q += velocity_increment(c.kp, c.ki, c.ts_s, false, e, e_prev[p]);
                e_prev[p] = e;
            }
            if options.decouple && p + 1 < np {
                q += cmd_change[p + 1];
            }
            let height = c.opening_max_m.or(cc.gate_height_m[p]);
            let (w, mut held) = opening_for(&sim, p, q, height);
            let old = controls.structures[p];
            // The block's limiter on the opening (already in [0, height]: the range holds
            // nothing here): the speed, then the minimum movement.
            let limits = MoveLimits {
                lo: 0.0,
                hi: height.unwrap_or(f64::INFINITY),
                step_max: c.rate_max_m_per_s.map(|r| r * c.ts_s),
                min_move: c.min_move_m,
            };
            let (w, moved) = limit_move(old, w, &limits);
            held |= moved.rate;
            if held {
                saturation[p] += base * every[p] as f64;
            }
            controls.structures[p] = w;
            let applied = gate_flow(&sim, p, w);
            // The feedforward is routed to every pool upstream already: the decoupler passes
            // on the rest of the change.
            cmd_change[p] = applied - q_applied[p] - ff_now[p];
            q_applied[p] = applied;
        }
        // Record the sample at t with the openings held over [t, t + Ts).
        rec.time_s.push(t);
        rec.head_flow_m3s
            .push(sim.state().flow_m3s[grid.pool_first[0]]);
        for p in 0..np {
            rec.level_m[p].push(sim.downstream_level_m(p));
            rec.target_m[p].push(cc.target_level_m[p]);
            rec.gate_opening_m[p].push(controls.structures[p]);
            rec.gate_flow_m3s[p].push(sim.state().flow_m3s[grid.pool_first[p]]);
            rec.offtake_m3s[p].push(offtake_flow(&sim, p));
            rec.demand_m3s[p].push(demand[p]);
        }
        if let Err(e) = sim.step(base, &controls) {
            return Err(LoopError::Stopped {
                time_s: t,
                run: Box::new(rec),
                source: Box::new(e),
            });
        }
        if k % 64 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    let b = sim.balance();
    let v = sim.volume_m3();
    let net = b.inflow_m3 - b.outflow_m3 - b.offtake_m3;
    let balance = RunBalance {
        initial_volume_m3: b.initial_volume_m3,
        final_volume_m3: v,
        net_inflow_m3: net,
        relative_imbalance: (v - b.initial_volume_m3 - net) / v,
    };
    let indicators = indicators(&rec, &cc.target_depth_m);
    Ok(LoopResult {
        run: rec,
        indicators,
        balance,
        saturation_s: saturation,
    })
}

/// The flow of pool `p`'s offtake at the current level (the orifice law of the solver).
pub(crate) fn offtake_flow(sim: &Simulation, p: usize) -> f64 {
    let offtakes = sim.canal().offtakes();
    let f = sim.controls().offtakes[p];
    match offtakes[p].1.kind {
        OfftakeKind::Imposed => f,
        OfftakeKind::Orifice {
            cd,
            area_m2,
            invert_elevation_m,
        } => {
            let head = sim.downstream_level_m(p) - invert_elevation_m;
            if head > 0.0 {
                f * cd * area_m2 * (2.0 * G).sqrt() * canalid_canal::structures::regular_sqrt(head)
            } else {
                0.0
            }
        }
    }
}

/// The flows of the test's two extreme states: the demands before, between and after its
/// changes with the least and the most head flow.
pub fn low_high_demands(cc: &ControlCanal, test: &TestSpec) -> (Vec<f64>, Vec<f64>) {
    let mut d = cc.initial_demand_m3s.clone();
    let mut states = vec![d.clone()];
    for c in &test.schedule {
        d[c.pool - 1] = c.flow_m3s;
        states.push(d.clone());
    }
    let sum = |v: &Vec<f64>| v.iter().sum::<f64>();
    let lo = states
        .iter()
        .min_by(|a, b| sum(a).total_cmp(&sum(b)))
        .cloned()
        .unwrap_or_default();
    let hi = states
        .iter()
        .max_by(|a, b| sum(a).total_cmp(&sum(b)))
        .cloned()
        .unwrap_or_default();
    (lo, hi)
}

/// Phase margin of the designs, degrees.
pub const PHASE_MARGIN_DEG: f64 = 45.0;
/// Largest sensitivity peak accepted on every plant of the set.
pub const MS_MAX: f64 = 1.6;

/// `M_s = max |1/(1 + C G)|` of the sampled loop on 600 frequencies `theta = w Ts`
/// logarithmic from `1e-4 pi` to `pi` (a grid, where
/// [`canalid_design::digital::digital_margins`] follows the phase on 20 000 points: the
/// tuning screens many candidates; the chosen one is checked with the full margins).
fn sensitivity_peak(g: &DiscretePlant, c: [f64; 2]) -> f64 {
    let n = 600;
    let mut ms = 0.0f64;
    for i in 0..n {
        let th = std::f64::consts::PI * 1e-4f64.powf(1.0 - i as f64 / (n - 1) as f64);
        let z1 = num_complex::Complex64::from_polar(1.0, -th);
        let ctrl = (c[0] + c[1] * z1) / (1.0 - z1);
        let l = ctrl * g.eval(th);
        ms = ms.max(1.0 / (1.0 + l).norm());
    }
    ms
}

/// Integrated absolute level error of the sampled loop after a unit step of flow at the
/// plant input (an offtake change), by the difference equations
/// `A(q) y = B(q) q^-nk (u + 1)`, `u_k = u_k-1 + c0 e_k + c1 e_k-1`, `e = -y`, over `n`
/// samples, times `Ts`.
fn load_iae(g: &DiscretePlant, c: [f64; 2], n: usize) -> f64 {
    let (na, nb) = (g.a.len(), g.b.len());
    let mut y = vec![0.0; n];
    let mut u = vec![0.0; n];
    let mut iae = 0.0;
    for k in 0..n {
        let mut v = 0.0;
        for i in 1..na {
            if k >= i {
                v -= g.a[i] * y[k - i];
            }
        }
        for (j, b) in g.b.iter().enumerate() {
            let lag = g.nk + j;
            if k >= lag {
                v += b * (u[k - lag] + 1.0);
            }
        }
        let _ = nb;
        y[k] = v;
        let e = -y[k];
        let e1 = if k > 0 { -y[k - 1] } else { 0.0 };
        u[k] = if k > 0 { u[k - 1] } else { 0.0 } + c[0] * e + c[1] * e1;
        iae += y[k].abs() * g.ts_s;
    }
    iae
}

/// The PI of a grid of crossovers that rejects an offtake step best on the worst plant of
/// `plants`: at each `w_c` (60 points, logarithmic from `1.5/tau` down to `0.01/tau`, `tau`
/// the longest delay), the design of [`digital_pi_at_crossover`] (phase margin
/// [`PHASE_MARGIN_DEG`]) on each plant in turn; kept when the sampled loop is stable with
/// `M_s <= `[`MS_MAX`] on *every* plant; the one with the least worst-case
/// [`load_iae`] (horizon 40 delays plus 10 periods of the crossover) is chosen.
fn robust_pi(plants: &[DiscretePlant], pool: usize) -> Result<(f64, f64, f64), LoopError> {
    let ts = plants[0].ts_s;
    let delay = plants
        .iter()
        .map(|g| g.nk as f64 * ts)
        .fold(0.0f64, f64::max)
        .max(ts);
    let hi = (1.5 / delay).min(0.9 * std::f64::consts::PI / ts);
    let lo = 0.01 / delay;
    let n = 60;
    let mut best: Option<(f64, f64, f64, f64)> = None;
    for i in 0..n {
        let wc = hi * (lo / hi).powf(i as f64 / (n - 1) as f64);
        for g in plants {
            let Ok(pi) = digital_pi_at_crossover(g, wc, PHASE_MARGIN_DEG, Discretization::Zoh)
            else {
                continue;
            };
            let c = pi_coefficients(&pi, ts, Discretization::Zoh);
            if !plants
                .iter()
                .all(|h| digital_stable(h, c) && sensitivity_peak(h, c) <= MS_MAX)
            {
                continue;
            }
            let horizon = ((40.0 * delay + 20.0 * std::f64::consts::PI / wc) / ts).ceil() as usize;
            let cost = plants
                .iter()
                .map(|h| load_iae(h, c, horizon.min(20_000)))
                .fold(0.0f64, f64::max);
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, pi.kp, pi.ki, wc));
            }
        }
    }
    if let Some(b) = best {
        // The full margins of the chosen one on every plant.
        let c = pi_coefficients(
            &canalid_design::tune::Pi {
                kp: b.1,
                ki: b.2,
                wc: b.3,
            },
            ts,
            Discretization::Zoh,
        );
        if plants
            .iter()
            .all(|h| digital_margins(h, c).ms <= MS_MAX * 1.02)
        {
            return Ok((b.1, b.2, b.3));
        }
    }
    Err(LoopError::Tuning {
        pool: pool + 1,
        reason: format!(
            "no PI of phase margin {PHASE_MARGIN_DEG} deg keeps M_s <= {MS_MAX} on the low- and high-flow models ({})",
            plants
                .iter()
                .map(|g| format!("nk {}, B {:?}, A {:?}", g.nk, g.b, g.a))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    })
}

/// The sampled IDZ plant `(p21 + (Ts/A_d - p21) q^-1)/(1 - q^-1) q^-nk`, with
/// `nk = max(1, round(tau/Ts))`: the zero-order-hold equivalent of `(1/(A_d s) + p21) e^{-tau s}` with the delay
/// rounded to whole samples.
pub fn idz_plant(m: &canalid_canal::idz::IdzModel, ts_s: f64) -> Result<DiscretePlant, LoopError> {
    let nk = ((m.delay_s / ts_s).round() as usize).max(1);
    DiscretePlant::new(
        vec![m.p21, ts_s / m.area_m2 - m.p21],
        vec![1.0, -1.0],
        nk,
        ts_s,
    )
    .map_err(|e| LoopError::Tuning {
        pool: 0,
        reason: e.to_string(),
    })
}

/// PI of every pool tuned on its IDZ models at the low and high flows of `test`
/// ([`robust_pi`]).
pub fn tune_idz(
    cc: &ControlCanal,
    test: &TestSpec,
    ts_s: f64,
) -> Result<Vec<PoolController>, LoopError> {
    let (lo, hi) = low_high_demands(cc, test);
    let ml = idz_models(cc, &lo)?;
    let mh = idz_models(cc, &hi)?;
    (0..cc.pools())
        .map(|p| {
            let plants = [idz_plant(&ml[p], ts_s)?, idz_plant(&mh[p], ts_s)?];
            let (kp, ki, wc) = robust_pi(&plants, p)?;
            Ok(PoolController {
                kp,
                ki,
                ts_s,
                opening_max_m: None,
                rate_max_m_per_s: None,
                min_move_m: 0.0,
                source: format!(
                    "tuned on the IDZ models (Litrico and Fromion 2004) at the test's low and high flows ({:.3} and {:.3} m3/s into the pool): delay {:.0}/{:.0} s, A_d {:.0}/{:.0} m2; phase margin {PHASE_MARGIN_DEG} deg at {wc:.3e} rad/s, M_s <= {MS_MAX} on both, least offtake-step IAE",
                    flow_into(cc, &lo, p), flow_into(cc, &hi, p), ml[p].delay_s, mh[p].delay_s, ml[p].area_m2, mh[p].area_m2
                ),
            })
        })
        .collect()
}

fn flow_into(cc: &ControlCanal, demand: &[f64], p: usize) -> f64 {
    demand[p..].iter().sum::<f64>() + cc.end_flow_m3s
}

/// Number of B coefficients of the identified level-rate model.
pub const NB: usize = 4;

/// What the virtual experiment and identification of one pool at one flow gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdentifiedPool {
    /// Pool, 1-based.
    pub pool: usize,
    /// Flow into the pool, m3/s.
    pub flow_m3s: f64,
    /// The chosen delay, samples.
    pub nk: usize,

    /// B of the level-rate model.
    pub b: Vec<f64>,
    /// Validation FIT of the level-rate model, %.
    pub fit_percent: f64,
    /// The identified storage area `Ts / sum(b)`, m2 (the integrator's gain).
    pub storage_area_m2: f64,
}

/// The virtual PRBS experiment on pool `p` at `demand` and its identification.
///
/// Experiment: from the steady state, the flow through pool `p`'s gate follows
/// `Q0 + PRBS` (amplitude 10 % of the pool's flow, base interval the IDZ delay rounded to
/// samples, longest hold 4 base intervals, seed 100 + p, noise-free level), every other gate
/// holding its steady flow (its opening reset every sample to pass it at the current levels):
/// the pool's level integrates its inflow against a constant outflow. Identification (as
/// `canalid identify`): ARX(0, [`NB`], nk) (a FIR: least squares, unbiased on this
/// noise-free record whatever the unmodelled wave dynamics, where ARX(1, 2) was found to trade
/// the integrator's gain for a pole-zero pair on the short pools) from the gate flow to the
/// level *rate* `dy_k = y_k+1 - y_k` on the first 70 % of the record, validated by
/// simulation on the rest; `nk` searched from half to 1.5 times the IDZ delay (in samples)
/// for the best validation FIT. The plant for design is `B q^-nk / (1 - q^-1)`.
pub fn identify_pool(
    cc: &ControlCanal,
    p: usize,
    demand: &[f64],
    ts_s: f64,
) -> Result<(IdentifiedPool, DiscretePlant), LoopError> {
    let spec = cc.steady_for(demand);
    let models = idz_models(cc, demand)?;
    let tau = models[p].delay_s;
    let mut sim = Simulation::from_steady(cc.scenario.canal.clone(), cc.scenario.options, &spec)?;
    let np = cc.pools();
    let q0: Vec<f64> = (0..np)
        .map(|i| gate_flow(&sim, i, sim.controls().structures[i]))
        .collect();
    let base_n = ((tau / ts_s).round() as usize).max(1);
    let duration = (40.0 * tau).clamp(6.0 * 3600.0, 24.0 * 3600.0);
    let u = canalid_data::PrbsSpec {
        amplitude: 0.1 * q0[p],
        base_interval_s: base_n as f64 * ts_s,
        max_hold_s: 4.0 * base_n as f64 * ts_s,
        duration_s: duration,
        sample_time_s: ts_s,
        seed: 100 + p as u64,
    }
    .generate()
    .map_err(|e| LoopError::Tuning {
        pool: p + 1,
        reason: format!("the PRBS of the virtual experiment: {e}"),
    })?;
    let mut controls = sim.controls().clone();
    let mut y = Vec::with_capacity(u.len() + 1);
    let mut applied = Vec::with_capacity(u.len());
    for uk in &u {
        y.push(sim.downstream_level_m(p));
        for i in 0..np {
            let q = if i == p { q0[i] + uk } else { q0[i] };
            controls.structures[i] = opening_for(&sim, i, q, None).0;
        }
        applied.push(gate_flow(&sim, p, controls.structures[p]) - q0[p]);
        sim.step(ts_s, &controls)?;
    }
    y.push(sim.downstream_level_m(p));
    let dy: Vec<f64> = y.windows(2).map(|w| w[1] - w[0]).collect();
    let n_est = dy.len() * 7 / 10;
    let rec = Record {
        y: &dy,
        u: &applied,
        n_estimation: n_est,
        sample_time_s: ts_s,
    };
    let lo = (base_n / 2).max(1);
    let hi = (base_n * 3 / 2 + 2).max(lo + 2);
    let mut best: Option<(f64, canalid_ident::ModelReport)> = None;
    for nk in lo..=hi {
        let orders = Orders {
            na: 0,
            nb: NB,
            nc: 0,
            nd: 0,
            nf: 0,
            nk,
        };
        let Ok(r) = identify(
            &rec,
            ModelStructure::Arx,
            orders,
            &IdentifyOptions::default(),
        ) else {
            continue;
        };
        let fit = r.fit_percent.validation.unwrap_or(f64::NEG_INFINITY);
        if best.as_ref().is_none_or(|b| fit > b.0) {
            best = Some((fit, r));
        }
    }
    let (fit, report) = best.ok_or_else(|| LoopError::Tuning {
        pool: p + 1,
        reason: "no ARX model could be estimated from the virtual experiment".into(),
    })?;
    let m = report.model();
    let nk = m.orders.nk;
    let a_int = vec![1.0, -1.0];
    let plant =
        DiscretePlant::new(m.b.clone(), a_int, nk, ts_s).map_err(|e| LoopError::Tuning {
            pool: p + 1,
            reason: format!("the identified model: {e}"),
        })?;
    let gain: f64 = m.b.iter().sum();
    Ok((
        IdentifiedPool {
            pool: p + 1,
            flow_m3s: q0[p],
            nk,
            b: m.b.clone(),
            fit_percent: fit,
            storage_area_m2: ts_s / gain,
        },
        plant,
    ))
}

/// PI of every pool from virtual experiments: [`identify_pool`] at the low and high flows of
/// `test`, then [`robust_pi`] on the two identified models. Returns the controllers and the
/// identified models (low then high flow for each pool).
pub fn tune_identified(
    cc: &ControlCanal,
    test: &TestSpec,
    ts_s: f64,
    progress: &mut dyn FnMut(f64),
) -> Result<(Vec<PoolController>, Vec<IdentifiedPool>), LoopError> {
    let (lo, hi) = low_high_demands(cc, test);
    let np = cc.pools();
    let jobs: Vec<(usize, bool)> = (0..np).flat_map(|p| [(p, false), (p, true)]).collect();
    let results: Vec<Result<(IdentifiedPool, DiscretePlant), LoopError>> = {
        use rayon::prelude::*;
        jobs.par_iter()
            .map(|&(p, high)| identify_pool(cc, p, if high { &hi } else { &lo }, ts_s))
            .collect()
    };
    progress(0.9);
    let mut controllers = Vec::new();
    let mut models = Vec::new();
    let mut it = results.into_iter();
    for p in 0..np {
        let (ml, gl) = it.next().expect("two per pool")?;
        let (mh, gh) = it.next().expect("two per pool")?;
        let (kp, ki, wc) = robust_pi(&[gl, gh], p)?;
        controllers.push(PoolController {
            kp,
            ki,
            ts_s,
            opening_max_m: None,
            rate_max_m_per_s: None,
            min_move_m: 0.0,
            source: format!(
                "identified: virtual PRBS experiments at {:.3} and {:.3} m3/s, ARX(0,{NB},nk) on the level rate (nk {} / {}, validation FIT {:.1} / {:.1} %, storage {:.0} / {:.0} m2); phase margin {PHASE_MARGIN_DEG} deg at {wc:.3e} rad/s, M_s <= {MS_MAX} on both models, least offtake-step IAE",
                ml.flow_m3s, mh.flow_m3s, ml.nk, mh.nk, ml.fit_percent, mh.fit_percent, ml.storage_area_m2, mh.storage_area_m2
            ),
        });
        models.push(ml);
        models.push(mh);
    }
    progress(1.0);
    Ok((controllers, models))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The indicators of a 4-sample record written out by hand (Dt = 3600 s, T = 4 h, target
    /// depth 2 m): errors 0, +0.02, -0.04, +0.01 m; gate flows 1, 2, 1.5, 1.5 m3/s; offtake
    /// 0.5 against a demand of 0.5, 0.5, 0.6, 0.6 m3/s.
    #[test]
    fn indicators_by_hand() {
        let rec = RunRecord {
            time_s: vec![0.0, 3600.0, 7200.0, 10800.0],
            head_flow_m3s: vec![1.0; 4],
            level_m: vec![vec![10.0, 10.02, 9.96, 10.01]],
            target_m: vec![vec![10.0; 4]],
            gate_opening_m: vec![vec![0.5; 4]],
            gate_flow_m3s: vec![vec![1.0, 2.0, 1.5, 1.5]],
            offtake_m3s: vec![vec![0.5; 4]],
            demand_m3s: vec![vec![0.5, 0.5, 0.6, 0.6]],
        };
        let i = indicators(&rec, &[2.0]);
        let p = i.pools[0];
        // MAE = 0.04 / 2 = 2 %.
        assert!((p.mae_percent - 2.0).abs() < 1e-9);
        // IAE = (3600 / 14400) (0 + 1 + 2 + 0.5) % = 0.875 %.
        assert!((p.iae_percent - 0.875).abs() < 1e-9);
        // StE over the last 2 h (samples at 7200 and 10800 s): (2 + 0.5)/2 = 1.25 %.
        assert!((p.ste_percent - 1.25).abs() < 1e-9);
        // IAW = |1| + |0.5| + 0 - |0.5| = 1 m3/s.
        assert!((p.iaw - 1.0).abs() < 1e-12);
        // IAQ = (3600 / 14400) (0 + 0 + 0.1 + 0.1) = 0.05 m3/s.
        assert!((p.iaq - 0.05).abs() < 1e-12);
        assert_eq!(i.max.mae_percent, p.mae_percent);
        assert_eq!(i.mean.iaw, p.iaw);
    }

    #[test]
    fn the_builtin_schedule_is_canalids_and_complete() {
        let d = [1.7, 1.8, 2.7, 0.3, 0.2, 0.8, 1.2, 2.3];
        let t = builtin_test("unscheduled", &d).unwrap();
        assert_eq!(t.schedule.len(), 8);
        assert!(t.description.contains("canalid's schedule"));
        assert_eq!(t.schedule[0].flow_m3s, 1.25 * 1.7);
        assert!(t.schedule[..4]
            .iter()
            .all(|c| c.scheduled && c.time_s == 7200.0));
        assert!(t.schedule[4..]
            .iter()
            .all(|c| !c.scheduled && c.time_s == 43200.0));
        let s = builtin_test("scheduled", &d).unwrap();
        assert!(s.schedule.iter().all(|c| c.scheduled));
        assert!(builtin_test("2-2", &d).is_none());
    }

    /// The sampled IDZ plant is the ZOH of `1/(A s) + p21`: its unit-step response after the
    /// delay is `p21 + k Ts / A` at sample `nk + k` (integrator ramp plus the direct term).
    #[test]
    fn idz_plant_step_by_hand() {
        let reach = canalid_canal::Reach::new(
            7000.0,
            canalid_canal::Section::trapezoid(7.0, 1.5).unwrap(),
            1e-4,
            0.02,
        )
        .unwrap();
        let m = canalid_canal::idz::idz(&reach, 2.7, 2.1).unwrap();
        let g = idz_plant(&m, 60.0).unwrap();
        assert_eq!(g.nk, (m.delay_s / 60.0).round() as usize);
        // y_k = y_k-1 + b0 u_k-nk + b1 u_k-nk-1 with u = 1.
        let mut y = 0.0;
        for k in 0..(g.nk + 5) {
            let mut v = y;
            if k >= g.nk {
                v += g.b[0];
            }
            if k > g.nk {
                v += g.b[1];
            }
            y = v;
            if k >= g.nk {
                let j = (k - g.nk) as f64;
                let want = m.p21 + j * 60.0 / m.area_m2;
                assert!((y - want).abs() < 1e-12 * want.abs().max(1.0), "{k}");
            }
        }
    }
}
