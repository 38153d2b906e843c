//! Continuous and fractional models with exact delays: `tf(...)` and its responses.

use crate::conv::{design_err, input_err, positive, to_py};
use crate::InputError;
use canalid_design::interconnect::System;
use canalid_lti::continuous::{
    freq_response, parse, parse_quasi, quasi_freq_response, simulate, Excitation, FreqResponse,
    Method, QuasiTf, SimOptions, Tf,
};
use num_complex::Complex64;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTf>()?;
    m.add_function(wrap_pyfunction!(tf, m)?)?;
    Ok(())
}

/// One `N(s)/D(s) e^{-tau s}` (powers of s may be fractional), or an interconnection of such
/// blocks with their delays kept exact (a sum of differently delayed terms, `feedback(G, H)`).
#[derive(Clone)]
pub(crate) enum Inner {
    /// One transfer function.
    Tf(Tf),
    /// An interconnection of delayed blocks.
    Quasi(QuasiTf),
}

/// A continuous-time model: `canalid.tf("2.056/(1+4*s^0.91)*exp(-1.05*s)")`.
#[pyclass(module = "canalid", name = "Tf", frozen)]
#[derive(Clone)]
pub struct PyTf {
    pub(crate) inner: Inner,
}

impl PyTf {
    pub(crate) fn from_tf(g: Tf) -> PyTf {
        PyTf {
            inner: Inner::Tf(g),
        }
    }
}

/// A model from its text, as `canalid simulate --model` reads it: e.g.
/// `"2.056/(1+4*s^0.91)*exp(-1.05*s)"`, `"0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)"`,
/// `"(1.051*s+0.3175)/s"`, `"2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)"`,
/// `"feedback(G, 1)"`. A bad expression is an `InputError` with a caret under the fault.
#[pyfunction]
fn tf(expr: &str) -> PyResult<PyTf> {
    PyTf::parse(expr)
}

impl PyTf {
    /// The model of `expr` (see [`tf`]).
    pub(crate) fn parse(expr: &str) -> PyResult<PyTf> {
        match parse(expr) {
            Ok(g) => Ok(PyTf::from_tf(g)),
            // Not one N/D e^{-tau s}: an interconnection when the wider grammar reads it (its
            // error is then the relevant one).
            Err(_) => parse_quasi(expr)
                .map(|q| PyTf {
                    inner: Inner::Quasi(q),
                })
                .map_err(|e| input_err("tf", e)),
        }
    }
}

fn freq_dict<'py>(py: Python<'py>, f: FreqResponse) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("w", f.w.into_pyarray(py))?;
    d.set_item("magnitude", f.magnitude.into_pyarray(py))?;
    d.set_item("magnitude_db", f.magnitude_db.into_pyarray(py))?;
    d.set_item("phase_deg", f.phase_deg.into_pyarray(py))?;
    Ok(d)
}

fn time_step(t_end: f64, dt: Option<f64>) -> PyResult<f64> {
    positive("t_end", t_end)?;
    let dt = dt.unwrap_or(t_end / 1000.0);
    if !(dt.is_finite() && dt > 0.0 && dt <= t_end) {
        return Err(InputError::new_err(format!(
            "dt={dt}: must be positive and at most t_end"
        )));
    }
    Ok(dt)
}

#[pymethods]
impl PyTf {
    /// Response to a unit step at t = 0 over `[0, t_end]` with step `dt` (default
    /// `t_end/1000`), exact (fractional powers by an inverse Laplace transform on a contour):
    /// the numbers of `canalid simulate --step`. Returns `(t, y)` numpy arrays.
    #[pyo3(signature = (t_end, dt=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        t_end: f64,
        dt: Option<f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let dt = time_step(t_end, dt)?;
        let (t, y) = match &self.inner {
            Inner::Tf(g) => {
                let opts = SimOptions {
                    dt,
                    method: Method::Exact,
                };
                let r = py
                    .detach(|| simulate(g, Excitation::Step, t_end, &opts))
                    .map_err(|e| input_err("step", e))?;
                (r.t, r.y)
            }
            Inner::Quasi(q) => {
                let sys = System::from_quasi(q).map_err(|e| design_err("tf", e))?;
                let r = py
                    .detach(|| sys.step(t_end, dt))
                    .map_err(|e| design_err("step", e))?;
                // Returned at dt/2 with its error estimate; reported at dt like a block
                // (as `canalid simulate --step`).
                (
                    r.t.iter().step_by(2).copied().collect(),
                    r.y.iter().step_by(2).copied().collect(),
                )
            }
        };
        PyTuple::new(py, [t.into_pyarray(py), y.into_pyarray(py)])
    }

    /// Response to a unit impulse at t = 0 (the impulse response), as `step`.
    #[pyo3(signature = (t_end, dt=None))]
    fn impulse<'py>(
        &self,
        py: Python<'py>,
        t_end: f64,
        dt: Option<f64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let dt = time_step(t_end, dt)?;
        let Inner::Tf(g) = &self.inner else {
            return Err(InputError::new_err(
                "impulse: the impulse response of an interconnection of delayed blocks is not \
                 computed; use step or response",
            ));
        };
        let opts = SimOptions {
            dt,
            method: Method::Exact,
        };
        let r = py
            .detach(|| simulate(g, Excitation::Impulse, t_end, &opts))
            .map_err(|e| input_err("impulse", e))?;
        PyTuple::new(py, [r.t.into_pyarray(py), r.y.into_pyarray(py)])
    }

    /// Response to the input samples `u` (held between samples, every `dt` seconds) from
    /// rest. Returns `(t, y)`.
    fn response<'py>(
        &self,
        py: Python<'py>,
        u: &Bound<'_, PyAny>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let u = crate::conv::real_vec("u", u)?;
        if u.is_empty() {
            return Err(InputError::new_err("u: give at least one sample"));
        }
        let dt = positive("dt", dt)?;
        let y = match &self.inner {
            Inner::Tf(g) => {
                let opts = SimOptions {
                    dt,
                    method: Method::Exact,
                };
                let t_end = (u.len() - 1) as f64 * dt;
                py.detach(|| simulate(g, Excitation::Input(&u), t_end, &opts))
                    .map_err(|e| input_err("response", e))?
                    .y
            }
            Inner::Quasi(q) => {
                let sys = System::from_quasi(q).map_err(|e| design_err("tf", e))?;
                py.detach(|| sys.input_response(&u, dt, None))
                    .map_err(|e| design_err("response", e))?
            }
        };
        let t: Vec<f64> = (0..y.len()).map(|k| k as f64 * dt).collect();
        PyTuple::new(py, [t.into_pyarray(py), y.into_pyarray(py)])
    }

    /// Frequency response at the angular frequencies `w` (rad/s, positive, increasing):
    /// `{"w", "magnitude", "magnitude_db", "phase_deg"}` as numpy arrays, the phase
    /// unwrapped with the delay's `-w tau` exact (as `canalid freq`).
    fn freq<'py>(&self, py: Python<'py>, w: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let w = crate::conv::real_vec("w", w)?;
        let f = match &self.inner {
            Inner::Tf(g) => freq_response(g, &w),
            Inner::Quasi(q) => quasi_freq_response(q, &w),
        }
        .map_err(|e| input_err("freq", e))?;
        freq_dict(py, f)
    }

    /// `G(s)` at the complex `s`.
    fn __call__(&self, s: Complex64) -> Complex64 {
        match &self.inner {
            Inner::Tf(g) => g.eval(s),
            Inner::Quasi(q) => q.eval(s),
        }
    }

    /// Static gain `G(0)`.
    #[getter]
    fn static_gain(&self) -> f64 {
        match &self.inner {
            Inner::Tf(g) => g.static_gain(),
            Inner::Quasi(q) => q.static_gain(),
        }
    }

    /// The input delay (s) of one transfer function; the largest delay of an
    /// interconnection.
    #[getter]
    fn delay_s(&self) -> f64 {
        match &self.inner {
            Inner::Tf(g) => g.delay,
            Inner::Quasi(q) => q.max_delay(),
        }
    }

    /// The model as text that `canalid.tf` reads back.
    #[getter]
    pub(crate) fn expression(&self) -> String {
        match &self.inner {
            Inner::Tf(g) => g.to_expression(),
            Inner::Quasi(q) => q.to_expression(),
        }
    }

    /// The series connection `self * other` (a `Tf`, or a number).
    fn __mul__(&self, other: &Bound<'_, PyAny>) -> PyResult<PyTf> {
        let o = as_tf(other)?;
        Ok(match (&self.inner, &o.inner) {
            (Inner::Tf(a), Inner::Tf(b)) => PyTf::from_tf(a.mul(b)),
            (a, b) => PyTf {
                inner: Inner::Quasi(quasi(a).mul(&quasi(b))),
            },
        })
    }

    fn __rmul__(&self, other: &Bound<'_, PyAny>) -> PyResult<PyTf> {
        self.__mul__(other)
    }

    /// `{"expression", "static_gain", "delay_s"}`.
    /// This model as a continuous `control.TransferFunction` (python-control). Integer
    /// orders only; a delay needs `pade=N`, its `(N, N)` Padé approximant (python-control
    /// has no delays), and is refused without it.
    #[pyo3(signature = (pade=None))]
    fn to_control<'py>(&self, py: Python<'py>, pade: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        match &self.inner {
            Inner::Tf(g) => crate::control::tf_to_control(py, g, pade),
            Inner::Quasi(_) => Err(InputError::new_err(
                "an interconnection of delayed blocks has no control.TransferFunction;                  convert one N(s)/D(s) e^(-tau s) at a time",
            )),
        }
    }

    /// Pickling (multiprocessing, joblib): the model travels as its expression, which reads
    /// back to the same coefficients (shortest round-trip decimals).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((
            py.import("canalid._canalid")?.getattr("tf")?,
            (self.expression(),),
        ))
    }
    /// Immutable: the copy is itself.
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }
    /// Immutable: the deep copy is itself.
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(
            py,
            &serde_json::json!({
                "expression": self.expression(),
                "static_gain": self.static_gain(),
                "delay_s": self.delay_s(),
            }),
        )
    }

    fn __repr__(&self) -> String {
        format!("tf(\"{}\")", self.expression())
    }
}

fn quasi(i: &Inner) -> QuasiTf {
    match i {
        Inner::Tf(g) => QuasiTf::from_tf(g),
        Inner::Quasi(q) => q.clone(),
    }
}

/// A `Tf` or a number as a model.
fn as_tf(v: &Bound<'_, PyAny>) -> PyResult<PyTf> {
    if let Ok(t) = v.cast::<PyTf>() {
        return Ok(t.get().clone());
    }
    if let Ok(k) = v.extract::<f64>() {
        return tf(&format!("{k:?}"));
    }
    if let Some(g) = crate::control::from_control("operand", v)? {
        return Ok(PyTf::from_tf(g));
    }
    Err(InputError::new_err(format!(
        "{v}: give a canalid.Tf or a number"
    )))
}
