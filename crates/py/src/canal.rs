//! The virtual canal: `canalid.canal.simulate(...)`.

use crate::conv::{positive, to_py};
use crate::{AnalysisError, InputError};
use canalid_canal::experiment::{self, ExperimentSpec, OfftakeChange};
use canalid_canal::{scenario, CanalError};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::Path;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(canal_simulate, m)?)?;
    m.add("CANAL_SCENARIOS", scenario::BUILTIN.to_vec())?;
    Ok(())
}

/// A failed simulation (a dry section, Newton not converging) is an analysis error; every
/// other canal error is the user's (geometry, scenario, experiment).
fn canal_err(e: CanalError) -> PyErr {
    match e {
        CanalError::Dry { .. }
        | CanalError::NewtonNotConverged { .. }
        | CanalError::Singular { .. } => AnalysisError::new_err(e.to_string()),
        other => InputError::new_err(other.to_string()),
    }
}

/// The seed of the level sensor's noise derived from the experiment's seed: the same as
/// `canalid canal simulate --seed`, so that both give the same record.
const NOISE_SEED_MIX: u64 = 0x5EED_0000_0000_0002;

/// Runs an experiment on the virtual canal (Saint-Venant, Preissmann scheme) from its
/// steady state, as `canalid canal simulate`: the actuator deviation `input` (gate opening
/// in metres, or pump flow in m3/s) held over each sample of `ts` seconds, offtake changes
/// `(time_s, index, value)`, a level sensor with white noise `noise_std` (m) and resolution
/// `quantisation` (m).
///
/// `scenario` is a built-in name (`canalid.CANAL_SCENARIOS`: bocal, lab, asce1, asce2) or a
/// TOML scenario file; `flow` sets the flow of bocal (m3/s, default 20) and lab (m3/h,
/// default 5), or the inflow of a file's scenario. Returns a dict: `data` (`{column: numpy
/// array}`: `time_s`, the actuator, `level_m`, `level_true_m`, ...), `columns`,
/// `sample_time_s`, `actuator_regimes`, `final_regimes`, `relative_volume_imbalance`,
/// `saturated_samples`, `sensor_position_m`. The GIL is released during the run.
#[pyfunction(name = "canal_simulate")]
#[pyo3(signature = (scenario, input, *, ts=60.0, flow=None, offtake_change=None, noise_std=0.0,
    quantisation=0.0, substeps=1, sensor_position=None, seed=1))]
#[allow(clippy::too_many_arguments)]
fn canal_simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    input: &Bound<'_, PyAny>,
    ts: f64,
    flow: Option<f64>,
    offtake_change: Option<Vec<(f64, usize, f64)>>,
    noise_std: f64,
    quantisation: f64,
    substeps: usize,
    sensor_position: Option<f64>,
    seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let ts = positive("ts", ts)?;
    let input = crate::conv::real_vec("input", input)?;
    if let Some(f) = flow.filter(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(InputError::new_err(format!("flow={f}: give a flow > 0")));
    }
    let mut sc = match scenario {
        "bocal" => scenario::bocal(flow.unwrap_or(20.0)),
        "lab" => scenario::lab(flow.unwrap_or(5.0)),
        name => match scenario::builtin(name) {
            Some(s) => {
                if flow.is_some() {
                    return Err(InputError::new_err(format!(
                        "flow applies to the bocal and lab scenarios; {name} starts at its published flows"
                    )));
                }
                s
            }
            None => {
                let path = Path::new(name);
                if !path.is_file() {
                    return Err(InputError::new_err(format!(
                        "scenario=\"{name}\": not a built-in scenario ({}) nor a readable file",
                        scenario::BUILTIN.join(", ")
                    )));
                }
                let text = std::fs::read_to_string(path).map_err(|e| {
                    InputError::new_err(format!("scenario=\"{name}\": cannot read ({e})"))
                })?;
                let mut s = scenario::from_toml(&text, name).map_err(canal_err)?;
                if let Some(f) = flow {
                    s.steady.inflow_m3s = f;
                }
                s
            }
        },
    };
    if let Some(x) = sensor_position {
        let pool = &sc.canal.pools[sc.sensor_pool];
        let length = pool.reach.length_m;
        if !(x >= 0.0 && x <= length) {
            return Err(InputError::new_err(format!(
                "sensor_position={x}: give a distance from 0 to {length} m along pool `{}`",
                pool.name
            )));
        }
        sc.sensor_position_m = Some(x);
    }
    let spec = ExperimentSpec {
        sample_time_s: ts,
        input,
        substeps: substeps.max(1),
        offtake_changes: offtake_change
            .unwrap_or_default()
            .into_iter()
            .map(|(time_s, offtake, value)| OfftakeChange {
                time_s,
                offtake,
                value,
            })
            .collect(),
        noise_std_m: noise_std,
        quantisation_m: quantisation,
        seed: seed ^ NOISE_SEED_MIX,
    };
    let rec = py
        .detach(|| experiment::run(&sc, &spec))
        .map_err(canal_err)?;
    let data = PyDict::new(py);
    data.set_item("time_s", rec.data.time_s().into_pyarray(py))?;
    for (n, c) in rec.data.names.iter().zip(&rec.data.columns) {
        data.set_item(n, c.clone().into_pyarray(py))?;
    }
    let out = PyDict::new(py);
    out.set_item("scenario", &sc.canal.name)?;
    out.set_item("description", &sc.description)?;
    out.set_item("data", data)?;
    out.set_item("columns", rec.data.names.clone())?;
    out.set_item("samples", rec.data.len())?;
    out.set_item("sample_time_s", ts)?;
    out.set_item("actuator_regimes", rec.actuator_regimes.clone())?;
    out.set_item("final_regimes", rec.final_regimes.clone())?;
    out.set_item("relative_volume_imbalance", rec.relative_imbalance)?;
    out.set_item("saturated_samples", rec.saturated_samples)?;
    out.set_item("sensor_position_m", rec.sensor_node.1)?;
    out.set_item("spec", to_py(py, &spec)?)?;
    Ok(out)
}
