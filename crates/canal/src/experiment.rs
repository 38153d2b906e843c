//! Experiments on the virtual canal: an actuator signal, offtake changes, sensors with noise
//! and quantisation, recorded as a [`Dataset`] in the format `canalid identify` reads.

use crate::error::{non_negative, positive, CanalError};
use crate::model::Upstream;
use crate::scenario::Scenario;
use crate::solver::Simulation;
use canalid_data::rng::Rng;
use canalid_data::Dataset;

/// An offtake change at a time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OfftakeChange {
    /// When, seconds from the start.
    pub time_s: f64,
    /// Offtake index (in [`crate::model::Canal::offtakes`] order).
    pub offtake: usize,
    /// New control value (flow m3/s, or open fraction).
    pub value: f64,
}

/// What to do to the canal and how to measure it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExperimentSpec {
    /// Sample time, seconds.
    pub sample_time_s: f64,
    /// Actuator deviation from its steady value at each sample (gate opening in metres, or
    /// upstream flow in m3/s for a pump), held over the sample interval.
    pub input: Vec<f64>,
    /// Solver steps per sample (>= 1).
    pub substeps: usize,
    /// Offtake changes.
    pub offtake_changes: Vec<OfftakeChange>,
    /// Standard deviation of the level sensor's white noise, metres.
    pub noise_std_m: f64,
    /// Level sensor resolution, metres (0: none).
    pub quantisation_m: f64,
    /// Seed of the noise.
    pub seed: u64,
}

/// The result: the record and what happened.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentRecord {
    /// The record. Columns: the actuator (`gate_opening_m` or `inflow_m3s`; row `k` holds the
    /// value applied over `[k Ts, (k+1) Ts)`), `level_m` (measured level at the sensor of the
    /// sensor pool, by default its downstream end, with noise and quantisation), then
    /// noise-free `level_true_m`, `upstream_level_m`, `pool_inflow_m3s`, `pool_outflow_m3s`.
    pub data: Dataset,
    /// Regime of each structure at the end.
    pub final_regimes: Vec<String>,
    /// Regimes seen by the actuated structure over the run (distinct, in order).
    pub actuator_regimes: Vec<String>,
    /// Volume imbalance at the end, as a fraction of the stored volume.
    pub relative_imbalance: f64,
    /// Samples where the actuator was held at a limit instead of the asked value: a gate
    /// opening below 0 (closed) or above the gate height, a pump flow below 0. The recorded
    /// actuator column holds the applied (saturated) value.
    pub saturated_samples: usize,
    /// The node read by the level sensor and its distance from the upstream end of the
    /// sensor pool, metres.
    pub sensor_node: (usize, f64),
}

/// The most solver steps (samples times sub-steps) one experiment runs: 10^7 steps is more
/// than three years at 10 s steps, and keeps a mistyped duration (1e9 s) from running for
/// days.
pub const MAX_STEPS: usize = 10_000_000;

/// Runs `spec` on `scenario` from its steady state.
///
/// Errors: the set-up errors of the scenario, [`CanalError::Experiment`] for an empty input
/// or an offtake index out of range, and every solver error (dry section, non-subcritical
/// flow, Newton failure) with the simulated time.
pub fn run(scenario: &Scenario, spec: &ExperimentSpec) -> Result<ExperimentRecord, CanalError> {
    match run_recording(scenario, spec)? {
        (record, None) => Ok(record),
        (_, Some(e)) => Err(e),
    }
}

/// [`run`], keeping what was recorded when the solver stops: the record of the samples done
/// (up to and including the one whose step failed) and the solver's error, so that a caller
/// can write the record before reporting the failure.
///
/// Errors (`Err`): only the set-up errors of [`run`] (nothing was simulated).
pub fn run_recording(
    scenario: &Scenario,
    spec: &ExperimentSpec,
) -> Result<(ExperimentRecord, Option<CanalError>), CanalError> {
    positive("sample_time_s", spec.sample_time_s)?;
    non_negative("noise_std_m", spec.noise_std_m)?;
    non_negative("quantisation_m", spec.quantisation_m)?;
    if spec.input.is_empty() {
        return Err(CanalError::Experiment("the input signal is empty".into()));
    }
    if spec.substeps == 0 {
        return Err(CanalError::Experiment("substeps must be >= 1".into()));
    }
    let steps = spec.input.len().saturating_mul(spec.substeps);
    if steps > MAX_STEPS {
        return Err(CanalError::Experiment(format!(
            "{} samples of {} solver steps each make {steps} steps; at most {MAX_STEPS} are run: shorten the experiment or lengthen the sample time",
            spec.input.len(),
            spec.substeps
        )));
    }
    let n_off = scenario.canal.offtakes().len();
    if let Some(c) = spec.offtake_changes.iter().find(|c| c.offtake >= n_off) {
        return Err(CanalError::Experiment(format!(
            "offtake change at {} s names offtake {} but the canal has {n_off} (0-based)",
            c.time_s, c.offtake
        )));
    }
    let mut sim =
        Simulation::from_steady(scenario.canal.clone(), scenario.options, &scenario.steady)?;
    let base = sim.controls().clone();
    let pump = scenario.actuator.is_none() && matches!(scenario.canal.upstream, Upstream::Flow);
    let p = scenario.sensor_pool;
    let grid = sim.grid().clone();
    let first = grid.pool_first[p];
    let last = grid.pool_last[p];
    let sensor = match scenario.sensor_position_m {
        None => last,
        Some(x) => {
            let length = scenario.canal.pools[p].reach.length_m;
            if !(x >= 0.0 && x <= length) {
                return Err(CanalError::Experiment(format!(
                    "the level sensor at {x} m lies outside pool `{}` (0 to {length} m)",
                    scenario.canal.pools[p].name
                )));
            }
            (first..=last)
                .min_by(|&a, &b| {
                    (grid.node_x_m[a] - x)
                        .abs()
                        .total_cmp(&(grid.node_x_m[b] - x).abs())
                })
                .expect("a pool has nodes")
        }
    };
    let height = scenario
        .actuator
        .and_then(|a| sim.canal().structures()[a].0.height_m());
    let mut saturated = 0;
    let mut rng = Rng::new(spec.seed);
    let n = spec.input.len();
    let mut cols: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(n)).collect();
    let mut controls = base.clone();
    let names = sim.canal().structure_names();
    let mut actuator_regimes: Vec<String> = Vec::new();
    let dt = spec.sample_time_s / spec.substeps as f64;
    let mut failure = None;
    for k in 0..n {
        let t = k as f64 * spec.sample_time_s;
        // Record the sample at t, then hold the input over [t, t + Ts).
        let z = sim.level_m(sensor);
        let mut y = z;
        if spec.noise_std_m > 0.0 {
            y += spec.noise_std_m * rng.normal();
        }
        if spec.quantisation_m > 0.0 {
            y = (y / spec.quantisation_m).round() * spec.quantisation_m;
        }
        cols[1].push(y);
        cols[2].push(z);
        cols[3].push(sim.upstream_level_m(p));
        cols[4].push(sim.state().flow_m3s[first]);
        cols[5].push(sim.state().flow_m3s[last]);
        if let Some(a) = scenario.actuator {
            let r = sim.regimes()[a].name().to_string();
            if actuator_regimes.last() != Some(&r) {
                actuator_regimes.push(r);
            }
        }
        // A gate cannot open below 0 nor above its height, a pump cannot run backwards: the
        // applied value is the asked one held at the limit, and the sample is counted.
        let (asked, lo, hi) = match scenario.actuator {
            Some(a) if sim.canal().structures()[a].0.is_gate() => (
                base.structures[a] + spec.input[k],
                0.0,
                height.unwrap_or(f64::INFINITY),
            ),
            Some(a) => (
                base.structures[a] + spec.input[k],
                f64::NEG_INFINITY,
                f64::INFINITY,
            ),
            None if pump => (base.upstream + spec.input[k], 0.0, f64::INFINITY),
            None => (
                base.upstream + spec.input[k],
                f64::NEG_INFINITY,
                f64::INFINITY,
            ),
        };
        let applied = asked.clamp(lo, hi);
        if applied != asked {
            saturated += 1;
        }
        // Logged as a SCADA logs a gate: the position at t, i.e. the value held over
        // [t, t + Ts) (the zero-order-hold convention `identify` assumes).
        cols[0].push(applied);
        match scenario.actuator {
            Some(a) => controls.structures[a] = applied,
            None => controls.upstream = applied,
        }
        for s in 0..spec.substeps {
            let ts = t + s as f64 * dt;
            for c in &spec.offtake_changes {
                if c.time_s <= ts + 1e-9 && c.time_s > ts - dt + 1e-9 {
                    controls.offtakes[c.offtake] = c.value;
                }
            }
            if let Err(e) = sim.step(dt, &controls) {
                failure = Some(e);
                break;
            }
        }
        if failure.is_some() {
            break;
        }
    }
    let b = sim.balance();
    let v = sim.volume_m3();
    let imbalance = (v - b.initial_volume_m3 - (b.inflow_m3 - b.outflow_m3 - b.offtake_m3)) / v;
    let actuator_name = match scenario.actuator {
        Some(a) if sim.canal().structures()[a].0.is_gate() => "gate_opening_m",
        Some(_) => "crest_elevation_m",
        None => "inflow_m3s",
    };
    let data = Dataset::new(
        spec.sample_time_s,
        vec![
            actuator_name.to_string(),
            "level_m".into(),
            "level_true_m".into(),
            "upstream_level_m".into(),
            "pool_inflow_m3s".into(),
            "pool_outflow_m3s".into(),
        ],
        cols,
    )?;
    let record = ExperimentRecord {
        data,
        final_regimes: sim
            .regimes()
            .iter()
            .zip(&names)
            .map(|(r, n)| format!("{n}: {}", r.name()))
            .collect(),
        actuator_regimes,
        relative_imbalance: imbalance,
        saturated_samples: saturated,
        sensor_node: (sensor, grid.node_x_m[sensor]),
    };
    Ok((record, failure))
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_data::PrbsSpec;

    #[test]
    fn a_bocal_prbs_experiment_is_recorded_and_reads_back() {
        let s = crate::scenario::bocal(20.0);
        let u = PrbsSpec {
            amplitude: 0.05,
            base_interval_s: 600.0,
            max_hold_s: 3000.0,
            duration_s: 7.0 * 3600.0,
            sample_time_s: 60.0,
            seed: 1,
        }
        .generate()
        .unwrap();
        let spec = ExperimentSpec {
            sample_time_s: 60.0,
            input: u,
            substeps: 1,
            offtake_changes: vec![OfftakeChange {
                time_s: 3600.0,
                offtake: 0,
                value: 1.0,
            }],
            noise_std_m: 0.002,
            quantisation_m: 0.001,
            seed: 3,
        };
        let r = run(&s, &spec).unwrap();
        assert_eq!(r.data.len(), 420);
        assert!(r.relative_imbalance.abs() < 1e-9);
        let y = r.data.channel("level_m").unwrap();
        // Quantised to the millimetre.
        assert!(y
            .iter()
            .all(|v| ((v * 1000.0).round() - v * 1000.0).abs() < 1e-6));
        // The level responds to the gate: several centimetres of range.
        let (lo, hi) = y
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        assert!(hi - lo > 0.02, "{lo} {hi}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.csv");
        canalid_data::write_csv(&path, &r.data, Some("time_s")).unwrap();
        let back =
            canalid_data::read_csv(&path, &canalid_data::CsvOptions::with_time_column("time_s"))
                .unwrap();
        assert_eq!(back.sample_time_s, 60.0);
        assert_eq!(back.len(), 420);
    }

    #[test]
    fn the_gate_height_saturates_an_experiment_and_rejects_a_step_or_a_steady_state() {
        use crate::scenario::BocalDesign;
        // A head gate 0.5 m high: the nominal opening (0.46 m) + 0.10 m exceeds it.
        let low = BocalDesign {
            head_gate_height_m: 0.5,
            ..BocalDesign::CALIBRATED
        };
        let s = low.scenario(20.0);
        let input: Vec<f64> = (0..60).map(|k| if k < 30 { 0.10 } else { -0.10 }).collect();
        let spec = ExperimentSpec {
            sample_time_s: 60.0,
            input,
            substeps: 1,
            offtake_changes: vec![],
            noise_std_m: 0.0,
            quantisation_m: 0.0,
            seed: 1,
        };
        let r = run(&s, &spec).unwrap();
        assert_eq!(r.saturated_samples, 30);
        let u = r.data.channel("gate_opening_m").unwrap();
        assert_eq!(u[0], 0.5);
        assert!(u[30] < 0.5 - 0.05);
        // With the built-in height (1.5 m) nothing saturates.
        assert_eq!(
            run(&BocalDesign::CALIBRATED.scenario(20.0), &spec)
                .unwrap()
                .saturated_samples,
            0
        );
        // A step straight to 0.6 m is an error that names the gate and both values.
        let mut sim = Simulation::from_steady(s.canal.clone(), s.options, &s.steady).unwrap();
        let mut c = sim.controls().clone();
        c.structures[0] = 0.6;
        let e = sim.step(60.0, &c).unwrap_err();
        match &e {
            CanalError::OpeningAboveGateHeight {
                structure,
                opening_m,
                height_m,
                ..
            } => {
                assert_eq!(structure, "head gate");
                assert_eq!((*opening_m, *height_m), (0.6, 0.5));
            }
            other => panic!("{other}"),
        }
        assert!(e.to_string().contains("height_m"), "{e}");
        // A steady state that needs more than the height is an error too.
        let tiny = BocalDesign {
            head_gate_height_m: 0.3,
            ..BocalDesign::CALIBRATED
        }
        .scenario(20.0);
        let e =
            Simulation::from_steady(tiny.canal.clone(), tiny.options, &tiny.steady).unwrap_err();
        assert!(
            matches!(e, CanalError::OpeningAboveGateHeight { height_m, opening_m, .. }
                if height_m == 0.3 && opening_m > 0.4),
            "{e}"
        );
    }
}
