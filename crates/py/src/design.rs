//! Loops and PI tuning: `tune_pi`, `robust`, `margins`.

use crate::conv::{design_err, positive, to_py};
use crate::ident::Model;
use crate::lti::{Inner, PyTf};
use crate::InputError;
use canalid_design::closed_loop::LoopPlant;
use canalid_design::margins::{margins as tf_margins, quasi_margins, Margins};
use canalid_design::reports::tune::PlantRef;
use canalid_design::tune::{
    refine_tune_pi, tune_pi as lib_tune_pi, RefineOptions, Refinement, Tuning,
};
use canalid_lti::continuous::{QuasiTf, Tf};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PiTuning>()?;
    m.add_class::<PidTuning>()?;
    m.add_function(wrap_pyfunction!(tune_pi, m)?)?;
    m.add_function(wrap_pyfunction!(tune_pid, m)?)?;
    m.add_function(wrap_pyfunction!(robust, m)?)?;
    m.add_function(wrap_pyfunction!(margins, m)?)?;
    m.add_function(wrap_pyfunction!(loop_step, m)?)?;
    Ok(())
}

/// A plant argument: a `Tf`, a `Model` (its exact continuous equivalent, as
/// `canalid tune pi --model`), a python-control `TransferFunction` (continuous, or discrete
/// through its exact continuous equivalent: [`crate::control`]), or the text of a model.
pub(crate) fn plant_of(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Inner> {
    if let Ok(t) = v.cast::<PyTf>() {
        return Ok(t.get().inner.clone());
    }
    if let Ok(m) = v.cast::<Model>() {
        return Ok(Inner::Tf(m.get().plant_tf()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return crate::lti::PyTf::parse(&s.to_cow()?).map(|t| t.inner);
    }
    if let Some(g) = crate::control::from_control(name, v)? {
        return Ok(Inner::Tf(g));
    }
    Err(InputError::new_err(format!(
        "{name}: give a canalid.Tf, a canalid.Model, a control.TransferFunction or a model \
         expression"
    )))
}

fn proper(name: &str, i: &Inner) -> PyResult<()> {
    let excess = match i {
        Inner::Tf(g) => g.high_frequency_excess(),
        Inner::Quasi(q) => q.high_frequency_excess(),
    };
    if let Some(x) = excess.filter(|x| *x > 1e-12) {
        return Err(InputError::new_err(format!(
            "{name}: improper (grows like s^{x} at high frequency)"
        )));
    }
    Ok(())
}

/// The crossover grid of `wc=(lo, hi)` (or "lo..hi") and `wc_step` (default `(hi-lo)/100`),
/// `w_c = 0` skipped: the grid of `canalid tune pi --wc LO..HI --wc-step STEP`.
fn wc_grid(wc: &Bound<'_, PyAny>, wc_step: Option<f64>) -> PyResult<Vec<f64>> {
    let (lo, hi): (f64, f64) = if let Ok(s) = wc.extract::<String>() {
        let parsed = s
            .split_once("..")
            .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
        parsed.ok_or_else(|| {
            InputError::new_err(format!("wc=\"{s}\": give (lo, hi) or \"lo..hi\""))
        })?
    } else {
        wc.extract()
            .map_err(|_| InputError::new_err("wc: give the crossover range as (lo, hi) in rad/s"))?
    };
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        return Err(InputError::new_err(format!(
            "wc=({lo}, {hi}): need 0 <= lo < hi (rad/s)"
        )));
    }
    let step = wc_step.unwrap_or((hi - lo) / 100.0);
    if !(step.is_finite() && step > 0.0) {
        return Err(InputError::new_err(format!(
            "wc_step={step}: must be a positive number of rad/s"
        )));
    }
    let count = ((hi - lo) / step + 1e-9).floor() as usize + 1;
    if count > 100_000 {
        return Err(InputError::new_err(format!(
            "wc_step={step}: {count} points; at most 100000"
        )));
    }
    Ok((0..count)
        .map(|k| lo + k as f64 * step)
        .filter(|w| *w > 0.0)
        .collect())
}

/// The margins of the loop `C G`.
fn loop_margins(c: &Tf, g: &Inner) -> Option<Margins> {
    match g {
        Inner::Tf(t) => tf_margins(&c.mul(t)).ok(),
        Inner::Quasi(q) => quasi_margins(&QuasiTf::from_tf(c).mul(q)).ok(),
    }
}

/// Tunes a PI `Kp + Ki/s` by the phase-margin condition at the crossover `w_c` (paper 001,
/// eqs. 15-16: `|L(j w_c)| = 1`, `arg L(j w_c) = -180° + phase_margin`), swept over the grid
/// of `wc=(lo, hi)` with step `wc_step` for the least settling time of the closed-loop unit
/// step in the `band` (Fig. 10); `refine=True` searches between the grid points next to
/// the optimum (`canalid tune pi --refine`, tolerance `refine_tol` relative to w_c).
///
/// `plant` is a `Tf`, a model expression, or a `Model` (its exact ZOH continuous
/// equivalent, zeros and delay kept). Returns a `PiTuning` with the numbers of
/// `canalid tune pi --json` (`kp`, `ki`, `wc`, `settling_time_s`, `margins`, `sweep`, ...).
/// The GIL is released during the sweep.
#[pyfunction]
#[pyo3(signature = (plant, *, phase_margin=60.0, band=0.05, wc=None, wc_step=None, refine=false, refine_tol=None))]
#[allow(clippy::too_many_arguments)]
fn tune_pi(
    py: Python<'_>,
    plant: &Bound<'_, PyAny>,
    phase_margin: f64,
    band: f64,
    wc: Option<&Bound<'_, PyAny>>,
    wc_step: Option<f64>,
    refine: bool,
    refine_tol: Option<f64>,
) -> PyResult<PiTuning> {
    let g = plant_of("plant", plant)?;
    proper("plant", &g)?;
    if !(phase_margin > 0.0 && phase_margin < 180.0) {
        return Err(InputError::new_err(format!(
            "phase_margin={phase_margin}: between 0 and 180 degrees"
        )));
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(InputError::new_err(format!(
            "band={band}: a fraction of the step size in (0, 1), e.g. 0.05"
        )));
    }
    let wc = wc.ok_or_else(|| {
        InputError::new_err("wc: give the crossover range (lo, hi) in rad/s, e.g. wc=(0.2, 1.2)")
    })?;
    let wcs = wc_grid(wc, wc_step)?;
    let ropts = match (refine, refine_tol) {
        (false, Some(_)) => return Err(InputError::new_err("refine_tol applies with refine=True")),
        (false, None) => None,
        (true, tol) => {
            let r = tol.unwrap_or(1e-6);
            if !(r.is_finite() && (1e-12..=1e-2).contains(&r)) {
                return Err(InputError::new_err(format!(
                    "refine_tol={r}: a tolerance relative to the grid optimum between 1e-12 and 1e-2"
                )));
            }
            Some(RefineOptions {
                relative_tolerance: r,
                scan_intervals: 20,
            })
        }
    };
    let run = |lp: &dyn LoopPlant| -> Result<(Tuning, Option<Refinement>), PyErr> {
        let t = lib_tune_pi(lp, phase_margin, band, &wcs).map_err(|e| design_err("wc", e))?;
        let r = match &ropts {
            Some(o) => Some(
                refine_tune_pi(lp, phase_margin, band, &t, o)
                    .map_err(|e| design_err("refine", e))?,
            ),
            None => None,
        };
        Ok((t, r))
    };
    let (tuning, refinement) = py.detach(|| match &g {
        Inner::Tf(t) => run(t),
        Inner::Quasi(q) => run(q),
    })?;
    let best = refinement.as_ref().map(|r| r.best).unwrap_or(tuning.best);
    let margins = loop_margins(&best.tf(), &g);
    Ok(PiTuning {
        plant: g,
        refine_tol: ropts.as_ref().map(|o| o.relative_tolerance),
        tuning,
        refinement,
        margins,
        phase_margin_deg: phase_margin,
        band,
    })
}

/// The result of `tune_pi`.
#[pyclass(module = "canalid", frozen)]
pub struct PiTuning {
    plant: Inner,
    refine_tol: Option<f64>,
    tuning: Tuning,
    refinement: Option<Refinement>,
    margins: Option<Margins>,
    phase_margin_deg: f64,
    band: f64,
}

impl PiTuning {
    fn best(&self) -> canalid_design::tune::Pi {
        self.refinement
            .as_ref()
            .map(|r| r.best)
            .unwrap_or(self.tuning.best)
    }
    fn step_metrics(&self) -> &canalid_design::metrics::StepMetrics {
        self.refinement
            .as_ref()
            .map(|r| &r.metrics)
            .unwrap_or(&self.tuning.metrics)
    }
}

#[pymethods]
impl PiTuning {
    /// Proportional gain (the refined optimum's with `refine=True`).
    #[getter]
    fn kp(&self) -> f64 {
        self.best().kp
    }
    /// Integral gain, 1/s.
    #[getter]
    fn ki(&self) -> f64 {
        self.best().ki
    }
    /// The crossover of the optimum, rad/s.
    #[getter]
    fn wc(&self) -> f64 {
        self.best().wc
    }
    /// Settling time of the closed-loop unit step in the band, s.
    #[getter]
    fn settling_time_s(&self) -> Option<f64> {
        self.step_metrics().settling_time_s
    }
    /// Peak of the closed-loop unit step.
    #[getter]
    fn peak(&self) -> f64 {
        self.step_metrics().peak
    }
    /// Overshoot, percent of the final value.
    #[getter]
    fn overshoot_percent(&self) -> f64 {
        self.step_metrics().overshoot_percent
    }
    /// The step-halving error estimate of the optimum's response.
    #[getter]
    fn error_estimate(&self) -> f64 {
        self.refinement
            .as_ref()
            .map(|r| r.error_estimate)
            .unwrap_or(self.tuning.error_estimate)
    }
    /// The phase margin asked for, degrees.
    #[getter]
    fn phase_margin_deg(&self) -> f64 {
        self.phase_margin_deg
    }
    /// The settling band.
    #[getter]
    fn band(&self) -> f64 {
        self.band
    }
    /// The controller `(Kp s + Ki)/s` as a `Tf`.
    #[getter]
    fn controller(&self) -> PyTf {
        PyTf::from_tf(self.best().tf())
    }
    /// Margins of the tuned loop: gain margin, phase margin, crossovers, delay margin, Ms
    /// (`None` when they cannot be computed).
    #[getter]
    fn margins<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.margins)
    }
    /// The step metrics of the optimum (peak, rise, settling, IAE, ...).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.step_metrics())
    }
    /// Every grid point: `wc`, `kp`, `ki`, `status`, `settling_time_s`, `peak`.
    #[getter]
    fn sweep<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.tuning.sweep)
    }
    /// The grid optimum and the refinement (with `refine=True`; else `None`).
    #[getter]
    fn refinement<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.refinement)
    }
    /// Everything as Python objects: exactly the JSON of `canalid tune pi --json` on the same
    /// plant (`schema_version`, `kp`, `ki`, `wc`, `settling_time_s`, `peak`,
    /// `overshoot_percent`, `control_peak`, `error_estimate`, `phase_margin_deg`, `band`,
    /// `controller`, `margins`, `sweep`, and with `refine=True` `grid_optimum` and
    /// `refinement`), by the same report.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let plant = match &self.plant {
            Inner::Tf(t) => PlantRef::Tf(t),
            Inner::Quasi(q) => PlantRef::Quasi(q),
        };
        let r = canalid_design::reports::tune::tune_pi_report(
            plant,
            self.phase_margin_deg,
            self.band,
            &self.tuning,
            self.refinement.as_ref().zip(self.refine_tol),
        );
        to_py(py, &r)
    }
    /// The tuned PI as an HTML table (Jupyter's rich display).
    fn _repr_html_(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.to_dict(py)?;
        py.import("canalid._html")?
            .call_method1("pi_tuning", (d,))?
            .extract()
    }
    fn __repr__(&self) -> String {
        format!(
            "PiTuning(kp={}, ki={}, wc={}, settling_time_s={})",
            self.kp(),
            self.ki(),
            self.wc(),
            self.settling_time_s()
                .map(|v| v.to_string())
                .unwrap_or_else(|| "None".into())
        )
    }
}

/// Tunes a PID with a filtered derivative, `Kp + Ki/s + Kd s/(Tf s + 1)`, with
/// `Ti = ti_td Td` and `Tf = Td/filter_n` (`canalid tune pid`): the phase-margin condition at
/// each crossover of the grid `wc=(lo, hi)`, `wc_step`, solved for the least derivative
/// action, and the crossover of least settling time of the closed-loop unit step in `band`.
///
/// `plant` is a `Tf`, a model expression or a `Model` (one transfer function: a
/// quasi-rational block diagram is refused). Returns a `PidTuning` with the numbers of
/// `canalid tune pid --json`. The GIL is released during the sweep.
#[pyfunction]
#[pyo3(signature = (plant, *, phase_margin=60.0, band=0.05, wc=None, wc_step=None, ti_td=4.0, filter_n=10.0))]
#[allow(clippy::too_many_arguments)]
fn tune_pid(
    py: Python<'_>,
    plant: &Bound<'_, PyAny>,
    phase_margin: f64,
    band: f64,
    wc: Option<&Bound<'_, PyAny>>,
    wc_step: Option<f64>,
    ti_td: f64,
    filter_n: f64,
) -> PyResult<PidTuning> {
    use canalid_design::pid::{tune_pid as lib_tune_pid, PidShape};
    let g = match plant_of("plant", plant)? {
        Inner::Tf(t) => t,
        Inner::Quasi(_) => {
            return Err(InputError::new_err(
                "plant: tune_pid takes one transfer function or Model, not a block diagram",
            ))
        }
    };
    proper("plant", &Inner::Tf(g.clone()))?;
    if !(phase_margin > 0.0 && phase_margin < 180.0) {
        return Err(InputError::new_err(format!(
            "phase_margin={phase_margin}: between 0 and 180 degrees"
        )));
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(InputError::new_err(format!(
            "band={band}: a fraction of the step size in (0, 1), e.g. 0.05"
        )));
    }
    for (name, v) in [("ti_td", ti_td), ("filter_n", filter_n)] {
        if !(v.is_finite() && v > 0.0 && v <= 1e6) {
            return Err(InputError::new_err(format!(
                "{name}={v}: a positive ratio of at most 1e6"
            )));
        }
    }
    let wc = wc.ok_or_else(|| {
        InputError::new_err("wc: give the crossover range (lo, hi) in rad/s, e.g. wc=(0.2, 1.2)")
    })?;
    let wcs = wc_grid(wc, wc_step)?;
    let shape = PidShape {
        ti_over_td: ti_td,
        filter_n,
    };
    let report = py.detach(|| {
        let t = lib_tune_pid(&g, phase_margin, band, &wcs, &shape)?;
        canalid_design::reports::tune::tune_pid_report(&g, &shape, phase_margin, band, &t)
    });
    let report = report.map_err(|e| design_err("wc", e))?;
    Ok(PidTuning { report })
}

/// The result of `tune_pid`.
#[pyclass(module = "canalid", frozen)]
pub struct PidTuning {
    report: canalid_design::reports::tune::TunePidReport,
}

#[pymethods]
impl PidTuning {
    /// Proportional gain.
    #[getter]
    fn kp(&self) -> f64 {
        self.report.kp
    }
    /// Integral gain, 1/s.
    #[getter]
    fn ki(&self) -> f64 {
        self.report.ki
    }
    /// Derivative gain, s.
    #[getter]
    fn kd(&self) -> f64 {
        self.report.kd
    }
    /// Time constant of the derivative filter, s.
    #[getter]
    fn tf_s(&self) -> f64 {
        self.report.tf_s
    }
    /// The crossover of the optimum, rad/s.
    #[getter]
    fn wc(&self) -> f64 {
        self.report.wc
    }
    /// Settling time of the closed-loop unit step in the band, s.
    #[getter]
    fn settling_time_s(&self) -> Option<f64> {
        self.report.settling_time_s
    }
    /// The controller as a `Tf`.
    #[getter]
    fn controller(&self) -> PyResult<PyTf> {
        crate::lti::PyTf::parse(&self.report.controller)
    }
    /// Margins of the tuned loop (`None` when they cannot be computed).
    #[getter]
    fn margins<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.margins)
    }
    /// Every grid point.
    #[getter]
    fn sweep<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.sweep)
    }
    /// Everything as Python objects: the keys of `canalid tune pid --json`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    fn __repr__(&self) -> String {
        format!(
            "PidTuning(kp={}, ki={}, kd={}, tf_s={}, wc={})",
            self.report.kp, self.report.ki, self.report.kd, self.report.tf_s, self.report.wc
        )
    }
}

/// Evaluates `controller` on every plant of `plants` (`canalid robust`): for each, the
/// stability of the loop (Nyquist count), its margins and its closed-loop unit step over
/// `t_end` seconds (settling in `band`); and the worst case over the set.
///
/// `plants` is a list of plants (`Tf`, `Model`, expressions) or a dict `{name: plant}`;
/// `controller` a `Tf` or an expression. Returns `{"members": [...], "worst": {...}}`. The
/// GIL is released during the evaluation.
#[pyfunction]
#[pyo3(signature = (controller, plants, *, t_end, band=0.05))]
fn robust<'py>(
    py: Python<'py>,
    controller: &Bound<'py, PyAny>,
    plants: &Bound<'py, PyAny>,
    t_end: f64,
    band: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let Inner::Tf(c) = plant_of("controller", controller)? else {
        return Err(InputError::new_err(
            "controller: give one transfer function N(s)/D(s)",
        ));
    };
    let t_end = positive("t_end", t_end)?;
    if !(band > 0.0 && band < 1.0) {
        return Err(InputError::new_err(format!(
            "band={band}: a fraction of the step size in (0, 1), e.g. 0.05"
        )));
    }
    let mut set: Vec<(String, Tf)> = Vec::new();
    let mut push = |name: String, v: &Bound<'py, PyAny>| -> PyResult<()> {
        match plant_of(&format!("plants[{name}]"), v)? {
            Inner::Tf(t) => {
                set.push((name, t));
                Ok(())
            }
            Inner::Quasi(_) => Err(InputError::new_err(format!(
                "plants[{name}]: give one transfer function N(s)/D(s) e^(-tau s) per member"
            ))),
        }
    };
    if let Ok(d) = plants.cast::<PyDict>() {
        for (k, v) in d.iter() {
            push(k.str()?.to_string(), &v)?;
        }
    } else {
        for (i, v) in plants.try_iter()?.enumerate() {
            let v = v?;
            // Named as `canalid robust --plants` names them: by the expression.
            let name = if let Ok(t) = v.cast::<PyTf>() {
                t.get().expression()
            } else if let Ok(s) = v.extract::<String>() {
                s
            } else {
                format!("G{}", i + 1)
            };
            push(name, &v)?;
        }
    }
    let r = py
        .detach(|| canalid_design::robust::evaluate(&c, &set, t_end, band))
        .map_err(|e| design_err("robust", e))?;
    to_py(py, &r)
}

/// The margins of the loop `controller * plant`: gain margin and its phase crossover,
/// phase margin and its gain crossover, delay margin, Ms and its frequency, every
/// crossover (the `margins` of `canalid loop --json`).
#[pyfunction]
fn margins<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let g = plant_of("plant", plant)?;
    let Inner::Tf(c) = plant_of("controller", controller)? else {
        return Err(InputError::new_err(
            "controller: give one transfer function N(s)/D(s)",
        ));
    };
    let m = match &g {
        Inner::Tf(t) => tf_margins(&c.mul(t)),
        Inner::Quasi(q) => quasi_margins(&QuasiTf::from_tf(&c).mul(q)),
    }
    .map_err(|e| design_err("margins", e))?;
    to_py(py, &m)
}

/// The unit set-point step of the unity-feedback loop `u = C (r - y)`, `y = G u` with every
/// delay exact (`canalid step --plant G --controller C`): over `[0, t_end]` at the step
/// `dt` (default `t_end/1000`), with its metrics in the settling `band`. Returns `{"t",
/// "y", "u"}` (numpy), `dt`, `error_estimate` (step halving), `final_value`, `metrics`
/// (peak, overshoot, rise and settling times, IAE, ...) and `margins`. An unstable loop is
/// an `AnalysisError`.
#[pyfunction]
#[pyo3(signature = (plant, controller, *, t_end, band=0.05, dt=None))]
fn loop_step<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
    t_end: f64,
    band: f64,
    dt: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use numpy::IntoPyArray;
    let Inner::Tf(g) = plant_of("plant", plant)? else {
        return Err(InputError::new_err(
            "plant: loop_step takes one N(s)/D(s) e^(-tau s); simulate an interconnection with \
             canalid.tf(\"feedback(C*G, 1)\").step(t_end)",
        ));
    };
    proper("plant", &Inner::Tf(g.clone()))?;
    let Inner::Tf(c) = plant_of("controller", controller)? else {
        return Err(InputError::new_err(
            "controller: give one transfer function N(s)/D(s)",
        ));
    };
    proper("controller", &Inner::Tf(c.clone()))?;
    let t_end = positive("t_end", t_end)?;
    let dt = dt.unwrap_or(t_end / 1000.0);
    if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
        return Err(InputError::new_err(format!(
            "dt={dt}: must be positive and at most t_end"
        )));
    }
    if !(band > 0.0 && band < 1.0) {
        return Err(InputError::new_err(format!(
            "band={band}: a fraction of the step size in (0, 1), e.g. 0.05"
        )));
    }
    let (r, m) = py
        .detach(|| canalid_design::closed_loop::closed_loop_metrics(&g, &c, t_end, dt, band))
        .map_err(|e| design_err("loop_step", e))?;
    let mg = tf_margins(&c.mul(&g)).ok();
    let d = PyDict::new(py);
    d.set_item("t", r.t.into_pyarray(py))?;
    d.set_item("y", r.y.into_pyarray(py))?;
    d.set_item("u", r.u.into_pyarray(py))?;
    d.set_item("dt", r.dt)?;
    d.set_item("error_estimate", r.error_estimate)?;
    d.set_item("final_value", r.final_value)?;
    d.set_item("metrics", to_py(py, &m)?)?;
    d.set_item("margins", to_py(py, &mg)?)?;
    d.set_item("loop", c.mul(&g).to_expression())?;
    Ok(d)
}
