//! Several inputs: `identify(u, y, ...)` with `u` of shape `(N, m)`, `m >= 2`, and the
//! `MisoModel` it returns (the library's [`canalid_ident::miso`], as
//! `canalid identify --input a,b`).

use crate::conv::{ident_err, input_err, positive, to_py};
use crate::InputError;
use canalid_data::{prepare, Dataset, Detrend, PrepareOptions, Prepared};
use canalid_ident::miso::{
    identify_miso, search_miso, Inputs, MisoOrders, MisoRecord, MisoReport, MisoSearchReport,
    MisoSearchSpace,
};
use canalid_ident::model::MAX_ORDER;
use canalid_ident::Structure;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString, PyTuple};
use std::ops::RangeInclusive;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MisoModel>()?;
    m.add_class::<MisoSearchResult>()
}

/// The ranked candidates of a search with several inputs and the chosen model
/// (`search(u, y, ...)` with `u` of shape `(N, m)`).
#[pyclass(module = "canalid", frozen)]
pub struct MisoSearchResult {
    report: MisoSearchReport,
}

#[pymethods]
impl MisoSearchResult {
    /// The result of its JSON text (`to_json()`, or the command line's `--json`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<MisoSearchResult> {
        crate::conv::from_json_text(
            text,
            "a MISO search (canalid identify --search --json with several inputs)",
        )
        .map(|report| MisoSearchResult { report })
    }
    /// The result of its `to_dict()`.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<MisoSearchResult> {
        Self::from_json(&crate::conv::dict_text(py, d)?)
    }
    /// Pickling (multiprocessing, joblib): the result travels as its JSON.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = crate::conv::json_text(&slf.get().report)?;
        Ok((slf.get_type().getattr("from_json")?, (text,)))
    }
    /// Immutable: the copy is itself.
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }
    /// Immutable: the deep copy is itself.
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }
    /// The best admissible candidate, estimated.
    #[getter]
    fn best(&self) -> MisoModel {
        MisoModel {
            report: self.report.best.clone(),
        }
    }
    /// `"fit"` (validation FIT) or `"aic"` (no validation part).
    #[getter]
    fn ranked_by(&self) -> &str {
        &self.report.ranked_by
    }
    /// The ranked table, one dict per candidate (as the JSON's `candidates`).
    #[getter]
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.candidates)
    }
    fn __len__(&self) -> usize {
        self.report.candidates.len()
    }
    /// The JSON of `canalid identify --input a,b --search --json`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    fn __repr__(&self) -> String {
        format!(
            "MisoSearchResult({} candidates, best {})",
            self.report.candidates.len(),
            self.report.best.structure.name()
        )
    }
}

/// Lags of the residual tests, as the command line.
const MAX_LAG: usize = 25;

/// `nb`, `nf`, `nk`: one whole number for every input, or a list of one per input.
fn per_input(name: &str, v: Option<&Bound<'_, PyAny>>, m: usize) -> PyResult<Option<Vec<usize>>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    let bad = || {
        InputError::new_err(format!(
            "{name}={v}: give a whole number >= 0 for all inputs, or a list of {m} (one per \
             column of u)"
        ))
    };
    let list: Vec<usize> = if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad());
    } else if let Ok(n) = v.extract::<usize>() {
        vec![n; m]
    } else if v.is_instance_of::<PyString>() {
        return Err(bad());
    } else if let Ok(l) = v.extract::<Vec<usize>>() {
        if l.len() != m {
            return Err(InputError::new_err(format!(
                "{name}={v}: {} values for {m} inputs (the columns of u); give one per input, \
                 or one whole number for all",
                l.len()
            )));
        }
        l
    } else {
        return Err(bad());
    };
    if let Some(x) = list.iter().find(|x| **x > MAX_ORDER) {
        return Err(InputError::new_err(format!(
            "{name}={v}: {x} is above the supported maximum order {MAX_ORDER}"
        )));
    }
    Ok(Some(list))
}

/// `na`, `nc`, `nd`: one order shared by every input.
fn shared(name: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return Err(InputError::new_err(format!(
            "{name}={v}: {name} is one order for all inputs (only nb, nf and nk are per input)"
        )));
    }
    let n = match v.extract::<usize>() {
        Ok(n) if !v.is_instance_of::<pyo3::types::PyBool>() => n,
        _ => {
            return Err(InputError::new_err(format!(
                "{name}={v}: orders are whole numbers >= 0"
            )))
        }
    };
    if n > MAX_ORDER {
        return Err(InputError::new_err(format!(
            "{name}={v}: {n} is above the supported maximum order {MAX_ORDER}"
        )));
    }
    Ok(Some(n))
}

/// What `identify` passes on for several inputs.
pub(crate) struct MisoArgs<'a, 'py> {
    pub u: PyArrayLike2<'py, f64, AllowTypeChange>,
    pub y: &'a Bound<'py, PyAny>,
    pub ts: f64,
    pub structure: &'a str,
    pub orders: [Option<&'a Bound<'py, PyAny>>; 6],
    pub split: &'a Bound<'py, PyAny>,
    pub detrend: &'a str,
    pub y0: Option<f64>,
    pub max_iterations: usize,
    pub continuous: bool,
    pub inputs: Option<Vec<String>>,
    /// The two-stage method: the recorded reference, the FIR length and the inputs under
    /// control (names of `inputs`; the first input when `None`).
    pub reference: Option<(Vec<f64>, usize, Option<Vec<String>>)>,
}

/// `identify` with `u` of shape `(N, m)`, `m >= 2`: the data prepared input by input as
/// `canalid identify --input a,b` does (the same split, detrending and excitation check),
/// then [`identify_miso`].
pub(crate) fn identify(py: Python<'_>, a: MisoArgs<'_, '_>) -> PyResult<MisoModel> {
    let MisoData {
        p,
        u,
        names,
        m,
        notes,
    } = prepared(&a)?;
    let st: Structure = a
        .structure
        .parse()
        .map_err(|e: String| input_err("structure", e))?;
    let [na, nb, nc, nd, nf, nk] = a.orders;
    let uses = st.uses();
    let need = |name: &str| InputError::new_err(format!("{name} is required for {}", st.name()));
    let na = shared("na", na)?;
    let nc = shared("nc", nc)?;
    let nd = shared("nd", nd)?.or(nc);
    let nb = per_input("nb", nb, m)?.ok_or_else(|| need("nb"))?;
    let nk = per_input("nk", nk, m)?.ok_or_else(|| need("nk"))?;
    // As the command line: OE and BJ take nf from nf, or from na when nf is absent.
    let nf = if uses[4] {
        match per_input("nf", nf, m)? {
            Some(f) => f,
            None => per_input("na", a.orders[0], m)?.ok_or_else(|| need("nf (or na)"))?,
        }
    } else {
        vec![0; m]
    };
    let orders = MisoOrders {
        na: if uses[0] {
            na.ok_or_else(|| need("na"))?
        } else {
            0
        },
        nb,
        nc: if uses[2] {
            nc.ok_or_else(|| need("nc"))?
        } else {
            0
        },
        nd: if uses[3] {
            nd.ok_or_else(|| need("nd (or nc)"))?
        } else {
            0
        },
        nf,
        nk,
    };
    let report = py
        .detach(|| {
            let rec = record(&p, &u);
            identify_miso(&rec, st, &orders, &names, MAX_LAG, a.max_iterations).map(|r| {
                if a.continuous {
                    r.with_continuous()
                } else {
                    r
                }
            })
        })
        .map_err(ident_err)?;
    let mut report = report;
    report.warnings.splice(0..0, notes);
    Ok(MisoModel { report })
}

/// `nb`, `nf`, `nk` of a search: one order or range for every input (an int, a tuple
/// `(lo, hi)` or a text `"lo..hi"`), or a list of one per input.
fn per_input_ranges(
    name: &str,
    v: Option<&Bound<'_, PyAny>>,
    m: usize,
) -> PyResult<Option<Vec<RangeInclusive<usize>>>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    if v.is_instance_of::<PyList>() {
        let items: Vec<Bound<'_, PyAny>> = v.extract()?;
        if items.len() != m {
            return Err(InputError::new_err(format!(
                "{name}={v}: {} entries for {m} inputs (the columns of u); give one per input, \
                 or one order or range (lo, hi) for all",
                items.len()
            )));
        }
        let mut out = Vec::with_capacity(m);
        for (i, it) in items.iter().enumerate() {
            let r = crate::ident::order_range(&format!("{name}[{i}]"), Some(it), true)?
                .expect("not None");
            out.push(r);
        }
        return Ok(Some(out));
    }
    let r = crate::ident::order_range(name, Some(v), true)?.expect("not None");
    Ok(Some(vec![r; m]))
}

/// `na`, `nc`, `nd` of a search: one order or range shared by every input.
fn shared_range(
    name: &str,
    v: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<RangeInclusive<usize>>> {
    if let Some(v) = v.filter(|v| v.is_instance_of::<PyList>()) {
        return Err(InputError::new_err(format!(
            "{name}={v}: {name} is one order or range for all inputs (only nb, nf and nk are \
             per input)"
        )));
    }
    crate::ident::order_range(name, v, true)
}

/// `search` with `u` of shape `(N, m)`, `m >= 2`: the data prepared as [`identify`] does,
/// then [`search_miso`] over the structures and the per-input orders and delays (as
/// `canalid identify --input a,b --search`).
pub(crate) fn search(
    py: Python<'_>,
    a: MisoArgs<'_, '_>,
    structures: Vec<Structure>,
) -> PyResult<MisoSearchResult> {
    let MisoData {
        p,
        u,
        names,
        m,
        notes,
    } = prepared(&a)?;
    let [na, nb, nc, nd, nf, nk] = a.orders;
    let uses = |i: usize| structures.iter().any(|s| s.uses()[i]);
    let label = structures
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(",");
    let need = |name: &str| InputError::new_err(format!("{name} is required for {label}"));
    let na = shared_range("na", na)?;
    let nc = shared_range("nc", nc)?;
    let nd = shared_range("nd", nd)?.or_else(|| nc.clone());
    let nb = per_input_ranges("nb", nb, m)?.ok_or_else(|| need("nb"))?;
    let nk = per_input_ranges("nk", nk, m)?.ok_or_else(|| need("nk"))?;
    let nf = if uses(4) {
        match per_input_ranges("nf", nf, m)? {
            Some(f) => f,
            None => per_input_ranges("na", a.orders[0], m)?.ok_or_else(|| need("nf (or na)"))?,
        }
    } else {
        vec![0..=0; m]
    };
    let space = MisoSearchSpace {
        structures: structures.clone(),
        na: if uses(0) {
            na.ok_or_else(|| need("na"))?
        } else {
            0..=0
        },
        nb,
        nc: if uses(2) {
            nc.ok_or_else(|| need("nc"))?
        } else {
            0..=0
        },
        nd: if uses(3) {
            nd.ok_or_else(|| need("nd (or nc)"))?
        } else {
            0..=0
        },
        nf,
        nk,
    };
    let report = py
        .detach(|| {
            let rec = record(&p, &u);
            search_miso(&rec, &space, &names, MAX_LAG, a.max_iterations).map(|mut r| {
                if a.continuous {
                    r.best = r.best.with_continuous();
                }
                r.best.warnings.splice(0..0, notes);
                r
            })
        })
        .map_err(ident_err)?;
    Ok(MisoSearchResult { report })
}

/// The record of [`prepared`]: the prepared output (and first input), the inputs, their
/// names, their number, and the notes of the two-stage method (the first warnings).
struct MisoData {
    p: Prepared,
    u: Inputs,
    names: Vec<String>,
    m: usize,
    notes: Vec<String>,
}

/// The estimation record of a prepared output and its inputs.
fn record<'a>(p: &'a Prepared, u: &'a Inputs) -> MisoRecord<'a> {
    MisoRecord {
        y: &p.y,
        u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    }
}

/// The record of `a` prepared input by input, and stage 1 of the two-stage method when
/// `a.reference` is given.
fn prepared(a: &MisoArgs<'_, '_>) -> PyResult<MisoData> {
    let v = a.u.as_array();
    let (n, m) = (v.nrows(), v.ncols());
    let mut cols: Vec<Vec<f64>> = (0..m).map(|j| v.column(j).to_vec()).collect();
    for (j, c) in cols.iter().enumerate() {
        if let Some(t) = c.iter().position(|x| !x.is_finite()) {
            return Err(InputError::new_err(format!(
                "u[{t}, {j}] is {}: every sample must be a finite number; remove or \
                 interpolate the missing samples first",
                c[t]
            )));
        }
    }
    let y: numpy::PyArrayLike1<'_, f64, AllowTypeChange> = a.y.extract().map_err(|_| {
        InputError::new_err(
            "y: a 1-D array for a polynomial model; several outputs need structure=\"ss\"",
        )
    })?;
    let y = crate::conv::finite_vec("y", &y)?;
    if y.len() != n {
        return Err(InputError::new_err(format!(
            "u has {n} samples (rows) but y has {}: give arrays of the same length",
            y.len()
        )));
    }
    let ts = positive("ts", a.ts)?;
    if let Some(v) = a.y0.filter(|v| !v.is_finite()) {
        return Err(InputError::new_err(format!(
            "y0={v}: the operating point must be a finite number"
        )));
    }
    let names: Vec<String> = match a.inputs.clone() {
        None => (1..=m).map(|i| format!("u{i}")).collect(),
        Some(names) => {
            if names.len() != m {
                return Err(InputError::new_err(format!(
                    "inputs: {} names for {m} inputs (the columns of u); give one per column",
                    names.len()
                )));
            }
            for (i, nm) in names.iter().enumerate() {
                if nm.trim().is_empty() {
                    return Err(InputError::new_err(format!("inputs[{i}]: an empty name")));
                }
                if names[..i].contains(nm) {
                    return Err(InputError::new_err(format!(
                        "inputs: `{nm}` is given twice"
                    )));
                }
            }
            names
        }
    };
    let detrend: Detrend = match a.detrend {
        "linear" => {
            return Err(InputError::new_err(
                "detrend=\"linear\" is not available with several inputs yet; give \"mean\" or \"none\"",
            ))
        }
        d => d
            .parse()
            .map_err(|e| input_err(&format!("detrend=\"{d}\""), e))?,
    };
    // The columns are named by their place in u, so that a data error names it.
    let col_names: Vec<String> = (0..m).map(|j| format!("u[:, {j}]")).collect();
    let mut ds_names = col_names.clone();
    ds_names.push("y".into());
    cols.push(y);
    if let Some((r, _, _)) = &a.reference {
        if r.len() != n {
            return Err(InputError::new_err(format!(
                "u has {n} samples (rows) but reference has {}: give arrays of the same length",
                r.len()
            )));
        }
        ds_names.push("reference".into());
        cols.push(r.clone());
    }
    let ds = Dataset::new(ts, ds_names, cols).map_err(|e| input_err("u, y", e))?;
    let base = PrepareOptions {
        input: String::new(),
        output: "y".into(),
        split: crate::ident::split_of(a.split)?,
        detrend,
        u0: None,
        y0: a.y0,
        initial_samples: None,
    };
    let mut columns = Vec::with_capacity(m);
    let mut first = None;
    for c in &col_names {
        let mut po = base.clone();
        po.input = c.clone();
        let p = prepare(&ds, &po).map_err(|e| InputError::new_err(e.to_string()))?;
        columns.push(p.u.clone());
        first.get_or_insert(p);
    }
    let p = first.expect("m >= 2 inputs");
    let mut notes = Vec::new();
    if let Some((_, taps, under)) = &a.reference {
        // Stage 1 of the two-stage method, as `canalid identify --input a,b --reference COL
        // --reference-inputs ...`: the reference prepared as the inputs are (without u0).
        let mut po = base.clone();
        po.input = "reference".into();
        let pr = prepare(&ds, &po).map_err(|e| input_err("reference", e))?;
        let looped: Vec<usize> = match under {
            None => vec![0],
            Some(list) if list.is_empty() => {
                return Err(InputError::new_err(
                    "reference_inputs=[]: name at least one input under control",
                ))
            }
            Some(list) => {
                let mut out = Vec::new();
                for nm in list {
                    let i = names.iter().position(|x| x == nm).ok_or_else(|| {
                        InputError::new_err(format!(
                            "reference_inputs: `{nm}` is not one of the inputs ({})",
                            names.join(", ")
                        ))
                    })?;
                    if !out.contains(&i) {
                        out.push(i);
                    }
                }
                out
            }
        };
        let ts2 = canalid_ident::feedback::two_stage_inputs(
            &columns,
            &names,
            &pr.u,
            "reference",
            &looped,
            p.n_estimation,
            *taps,
        )
        .map_err(|e| input_err("reference", e))?;
        columns = ts2.columns;
        notes.push(ts2.note);
    }
    let u = Inputs::from_columns(columns).map_err(ident_err)?;
    Ok(MisoData {
        p,
        u,
        names,
        m,
        notes,
    })
}

/// A model with several inputs, `A y = sum_i B_i/F_i u_i(t - nk_i) + C/D e` (Ljung's MISO
/// form), with its estimate's report: `identify(u, y, ...)` with `u` of shape `(N, m)`.
#[pyclass(module = "canalid", frozen)]
pub struct MisoModel {
    report: MisoReport,
}

fn arr<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    v.to_vec().into_pyarray(py)
}

#[pymethods]
#[allow(non_snake_case)]
impl MisoModel {
    /// The result of its JSON text (`to_json()`, or the command line's `--json`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<MisoModel> {
        crate::conv::from_json_text(
            text,
            "a MISO model (canalid identify --json with several inputs)",
        )
        .map(|report| MisoModel { report })
    }
    /// The result of its `to_dict()`.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<MisoModel> {
        Self::from_json(&crate::conv::dict_text(py, d)?)
    }
    /// Pickling (multiprocessing, joblib): the result travels as its JSON.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = crate::conv::json_text(&slf.get().report)?;
        Ok((slf.get_type().getattr("from_json")?, (text,)))
    }
    /// Immutable: the copy is itself.
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }
    /// Immutable: the deep copy is itself.
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }
    /// "arx", "oe", "armax" or "bj".
    #[getter]
    fn structure(&self) -> &'static str {
        self.report.structure.name()
    }
    /// Names of the inputs, in the order of the columns of `u`.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.report.inputs.clone()
    }
    /// Sample time, seconds.
    #[getter]
    fn sample_time_s(&self) -> f64 {
        self.report.sample_time_s
    }
    /// `{"na", "nb", "nc", "nd", "nf", "nk"}`; `nb`, `nf`, `nk` are lists, one per input.
    #[getter]
    fn orders<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.orders)
    }
    /// `[1, a1, ..., a_na]`.
    #[getter]
    fn A<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.report.a)
    }
    /// `[b_i1, ..., b_i,nb_i]` of each input (without the delay's leading zeros).
    #[getter]
    fn B<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        self.report.b.iter().map(|b| arr(py, b)).collect()
    }
    /// `[1, c1, ...]`.
    #[getter]
    fn C<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.report.c)
    }
    /// `[1, d1, ...]`.
    #[getter]
    fn D<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.report.d)
    }
    /// `[1, f_i1, ...]` of each input.
    #[getter]
    fn F<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        self.report.f.iter().map(|f| arr(py, f)).collect()
    }
    /// Names of the free parameters (`a1`, `b1_u2`, ...), in the order of `theta`.
    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.report
            .parameters
            .iter()
            .map(|p| p.name.clone())
            .collect()
    }
    /// The free parameters as a vector.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.report.parameters.iter().map(|p| p.value).collect();
        v.into_pyarray(py)
    }
    /// Standard deviations of `theta`.
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.report.parameters.iter().map(|p| p.std).collect();
        v.into_pyarray(py)
    }
    /// `[{"name", "value", "std"}, ...]`.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.parameters)
    }
    /// Covariance of `theta` (a square numpy array).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let d = self.report.parameters.len();
        if d == 0 {
            return Ok(PyArray2::zeros(py, [0, 0], false));
        }
        PyArray2::from_vec2(py, &self.report.covariance).map_err(|e| input_err("covariance", e))
    }
    /// FIT % by simulation on the validation part (`None` without one).
    #[getter]
    fn fit(&self) -> Option<f64> {
        self.report.fit_percent.validation
    }
    /// Every FIT % (`fit_percent` of the JSON).
    #[getter]
    fn fit_percent<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.fit_percent)
    }
    /// Residual whiteness and independence from each input (`residual_tests` of the JSON).
    #[getter]
    fn residual_tests<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.residual_tests)
    }
    /// AIC, AICc, MDL, FPE.
    #[getter]
    fn information_criteria<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.information_criteria)
    }
    /// Innovation variance.
    #[getter]
    fn noise_variance(&self) -> f64 {
        self.report.noise_variance
    }
    /// Loss on the estimation data.
    #[getter]
    fn loss(&self) -> f64 {
        self.report.loss
    }
    /// Static gain of each input's channel, `B_i(1)/(A(1) F_i(1))`.
    #[getter]
    fn static_gain(&self) -> Vec<f64> {
        self.report.static_gain.clone()
    }
    /// Whether every channel's `A F_i` is stable and the noise model has no root at the
    /// unit circle.
    #[getter]
    fn admissible(&self) -> bool {
        self.report.admissible
    }
    /// What a user should know before trusting the model.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.report.warnings.clone()
    }
    /// The continuous reading of each channel (`continuous` of
    /// `canalid identify --continuous --json`), `None` unless `continuous=True`.
    #[getter]
    fn continuous<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.continuous)
    }
    /// The noise-free output for the inputs `u` (shape `(N, m)`) from rest.
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        u: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = u.as_array();
        let m = self.report.inputs.len();
        if v.ncols() != m {
            return Err(InputError::new_err(format!(
                "u: {} columns for a model of {m} inputs; give an array of shape (N, {m})",
                v.ncols()
            )));
        }
        let cols: Vec<Vec<f64>> = (0..m).map(|j| v.column(j).to_vec()).collect();
        if let Some((j, t)) = cols
            .iter()
            .enumerate()
            .find_map(|(j, c)| c.iter().position(|x| !x.is_finite()).map(|t| (j, t)))
        {
            return Err(InputError::new_err(format!(
                "u[{t}, {j}] is {}: every sample must be a finite number",
                cols[j][t]
            )));
        }
        let inputs = Inputs::from_columns(cols).map_err(ident_err)?;
        Ok(self.report.model().simulate(&inputs).into_pyarray(py))
    }
    /// The JSON of `canalid identify --input a,b --json` as Python objects (the same
    /// serialisation).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    /// The same as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.report)
            .map_err(|e| crate::conv::analysis_err("to_json", e))
    }
    fn __repr__(&self) -> String {
        let r = &self.report;
        let fit = r
            .fit_percent
            .validation
            .map(|f| format!(", validation FIT {f:.2} %"))
            .unwrap_or_default();
        format!(
            "MisoModel({} {}, inputs {}, Ts = {} s{fit})",
            r.structure.name().to_uppercase(),
            r.model().orders.label(r.structure),
            r.inputs.join(", "),
            r.sample_time_s
        )
    }
}
