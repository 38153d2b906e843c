//! Data and identification: `read_csv`, `identify`, `search`, `read_model`, `Model`,
//! `prbs`, `demo_experiment`.

use crate::conv::{finite_vec, ident_err, input_err, positive, same_length, to_py};
use crate::InputError;
use canalid_data::{
    prepare, prepare_with_validation, CsvOptions, Dataset, Detrend, PrbsSpec, PrepareOptions,
    Prepared, Split,
};
use canalid_ident::grid::{search_space, GivenOrders};
use canalid_ident::model::MAX_ORDER;
use canalid_ident::subspace::{identify_ss, SsRecord, SsReport, SubspaceOptions};
use canalid_ident::{
    identify, IdentifyOptions, InitialCondition, ModelReport, Orders, PemOptions, PolyModel,
    RankBy, Record, SearchReport, Structure,
};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use std::ops::RangeInclusive;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDataset>()?;
    m.add_class::<Model>()?;
    m.add_class::<SearchResult>()?;
    m.add_class::<StateSpaceModel>()?;
    m.add_function(wrap_pyfunction!(read_csv, m)?)?;
    m.add_function(wrap_pyfunction!(py_identify, m)?)?;
    m.add_function(wrap_pyfunction!(py_search, m)?)?;
    m.add_function(wrap_pyfunction!(read_model, m)?)?;
    m.add_function(wrap_pyfunction!(prbs, m)?)?;
    m.add_function(wrap_pyfunction!(demo_experiment, m)?)?;
    Ok(())
}

/// An experiment record read from a CSV file: named channels at a uniform sample time.
#[pyclass(module = "canalid", name = "Dataset", frozen)]
pub struct PyDataset {
    pub(crate) inner: Dataset,
}

#[pymethods]
impl PyDataset {
    /// Channel names, in the file's order (the time column excluded).
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }
    /// Sample time, seconds.
    #[getter]
    fn sample_time_s(&self) -> f64 {
        self.inner.sample_time_s
    }
    /// Time of the first sample, seconds (since the Unix epoch for ISO 8601 time stamps).
    #[getter]
    fn start_time_s(&self) -> f64 {
        self.inner.start_time_s
    }
    /// The time of each sample from the start, seconds.
    #[getter]
    fn time_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.time_s().into_pyarray(py)
    }
    /// The samples of channel `name` as a numpy array.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self
            .inner
            .channel(name)
            .map_err(|e| pyo3::exceptions::PyKeyError::new_err(e.to_string()))?;
        Ok(v.to_vec().into_pyarray(py))
    }
    fn __len__(&self) -> usize {
        self.inner.len()
    }
    fn __contains__(&self, name: &str) -> bool {
        self.inner.channel_index(name).is_some()
    }
    /// `{name: numpy array}` of every channel.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, c) in self.inner.names.iter().zip(&self.inner.columns) {
            d.set_item(n, c.clone().into_pyarray(py))?;
        }
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!(
            "Dataset({} samples at {} s: {})",
            self.inner.len(),
            self.inner.sample_time_s,
            self.inner.names.join(", ")
        )
    }
}

/// Reads an experiment CSV (a header row of channel names) with the checks of
/// `canalid identify --data`: every defect is an `InputError` naming the file, line and
/// column.
///
/// `time` names the time column (seconds or ISO 8601, or `time_format` in strftime
/// notation); without it `ts` gives the sample time. `resample=True` interpolates gapped
/// or non-uniform time stamps onto a uniform grid. `require` lists channels that must be
/// present.
#[pyfunction]
#[pyo3(signature = (path, *, time=None, ts=None, time_format=None, resample=false, require=None))]
fn read_csv(
    path: std::path::PathBuf,
    time: Option<String>,
    ts: Option<f64>,
    time_format: Option<String>,
    resample: bool,
    require: Option<Vec<String>>,
) -> PyResult<PyDataset> {
    let opts = match (time, ts) {
        (Some(col), None) => CsvOptions::with_time_column(col).with_time_format(time_format),
        (None, Some(ts)) => CsvOptions::with_sample_time(positive("ts", ts)?),
        (Some(_), Some(_)) => {
            return Err(InputError::new_err(
                "time and ts both give the sample time: keep one",
            ))
        }
        (None, None) => {
            return Err(InputError::new_err(
                "give time=\"COLUMN\" (a time column) or ts=SECONDS (the sample time)",
            ))
        }
    }
    .require(require.unwrap_or_default())
    .with_resample(resample);
    let ds =
        canalid_data::read_csv(&path, &opts).map_err(|e| InputError::new_err(e.to_string()))?;
    Ok(PyDataset { inner: ds })
}

/// An order argument: an int, a `(lo, hi)` pair (inclusive), or the text `"lo..hi"`.
pub(crate) fn order_range(
    name: &str,
    v: Option<&Bound<'_, PyAny>>,
    allow_range: bool,
) -> PyResult<Option<RangeInclusive<usize>>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    let bad = || {
        InputError::new_err(format!(
            "{name}={v}: orders are whole numbers >= 0{}",
            if allow_range {
                ", a pair (lo, hi) or the text \"lo..hi\""
            } else {
                " (ranges are for canalid.search)"
            }
        ))
    };
    let r = if let Ok(n) = v.extract::<usize>() {
        n..=n
    } else if let Ok(s) = v.cast::<PyString>() {
        let s = s.to_cow()?;
        match s.split_once("..") {
            Some((lo, hi)) => {
                let hi = hi.strip_prefix('=').unwrap_or(hi);
                let lo: usize = lo.trim().parse().map_err(|_| bad())?;
                let hi: usize = hi.trim().parse().map_err(|_| bad())?;
                lo..=hi
            }
            None => {
                let n: usize = s.trim().parse().map_err(|_| bad())?;
                n..=n
            }
        }
    } else if let Ok((lo, hi)) = v.extract::<(usize, usize)>() {
        lo..=hi
    } else {
        return Err(bad());
    };
    if !allow_range && r.start() != r.end() {
        return Err(bad());
    }
    if r.start() > r.end() {
        return Err(InputError::new_err(format!(
            "{name}={v}: the range is empty (lo > hi)"
        )));
    }
    if *r.end() > MAX_ORDER {
        return Err(InputError::new_err(format!(
            "{name}={v}: {} is above the supported maximum order {MAX_ORDER}",
            r.end()
        )));
    }
    Ok(Some(r))
}

/// `structure`: one name, a comma-separated list, or a list of names.
fn structures(v: &Bound<'_, PyAny>) -> PyResult<Vec<Structure>> {
    let names: Vec<String> = if let Ok(s) = v.extract::<String>() {
        s.split(',').map(|x| x.trim().to_string()).collect()
    } else {
        v.extract::<Vec<String>>().map_err(|_| {
            InputError::new_err("structure: give \"armax\", \"arx,oe,armax\" or a list of names")
        })?
    };
    let mut out = Vec::new();
    for n in names {
        let s: Structure = n.parse().map_err(|e: String| input_err("structure", e))?;
        if !out.contains(&s) {
            out.push(s);
        }
    }
    Ok(out)
}

/// `split`: a fraction (0.7), a sample count (300) or `"all"`.
pub(crate) fn split_of(v: &Bound<'_, PyAny>) -> PyResult<Split> {
    let text = if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(InputError::new_err(
            "split: give a fraction (0.7), a sample count (300) or \"all\"",
        ));
    } else if let Ok(n) = v.extract::<i64>() {
        n.to_string()
    } else if let Ok(f) = v.extract::<f64>() {
        format!("{f:?}")
    } else if let Ok(s) = v.extract::<String>() {
        s
    } else {
        return Err(InputError::new_err(
            "split: give a fraction (0.7), a sample count (300) or \"all\"",
        ));
    };
    text.parse()
        .map_err(|e| input_err(&format!("split={text}"), e))
}

fn initial_condition(name: &str, v: &str, allowed: &[&str]) -> PyResult<InitialCondition> {
    if !allowed.contains(&v) {
        return Err(InputError::new_err(format!(
            "{name}=\"{v}\": give one of {}",
            allowed.join(", ")
        )));
    }
    Ok(match v {
        "zero" => InitialCondition::Zero,
        "carry" => InitialCondition::Carry,
        _ => InitialCondition::Estimate,
    })
}

/// The record, options and preparation every identification call shares.
struct Setup {
    prepared: Prepared,
    options: IdentifyOptions,
    /// What the preparation did that the report must say (the two-stage projection).
    warning: Option<String>,
    /// The detrending's name, for the report's `preprocessing`.
    detrend: &'static str,
}

impl Setup {
    /// `r` with its `preprocessing` completed, as `canalid identify` does.
    fn with_preparation(&self, r: ModelReport) -> ModelReport {
        let p = &self.prepared;
        let ne = p.n_estimation.min(p.y.len()).max(1);
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
        r.with_preparation(
            self.detrend,
            mean(&p.u_offset[..ne]),
            mean(&p.y_offset[..ne]),
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn setup(
    u: &PyArrayLike1<'_, f64, AllowTypeChange>,
    y: &PyArrayLike1<'_, f64, AllowTypeChange>,
    ts: f64,
    split: &Bound<'_, PyAny>,
    detrend: &str,
    initial_samples: Option<usize>,
    u0: Option<f64>,
    y0: Option<f64>,
    ic: &str,
    estimation_ic: &str,
    horizon: usize,
    allow_unstable: bool,
    max_iterations: usize,
    validation: Option<&Bound<'_, PyAny>>,
    reference: Option<(&PyArrayLike1<'_, f64, AllowTypeChange>, usize)>,
) -> PyResult<Setup> {
    let u = finite_vec("u", u)?;
    let y = finite_vec("y", y)?;
    same_length(("u", &u), ("y", &y))?;
    let reference = match reference {
        None => None,
        Some((r, taps)) => {
            let r = finite_vec("reference", r)?;
            same_length(("u", &u), ("reference", &r))?;
            Some((r, taps))
        }
    };
    let ts = positive("ts", ts)?;
    for (name, v) in [("u0", u0), ("y0", y0)] {
        if let Some(v) = v.filter(|v| !v.is_finite()) {
            return Err(InputError::new_err(format!(
                "{name}={v}: the operating point must be a finite number"
            )));
        }
    }
    let detrend: Detrend = detrend
        .parse()
        .map_err(|e| input_err(&format!("detrend=\"{detrend}\""), e))?;
    let (mut names, mut cols) = (vec!["u".to_string(), "y".to_string()], vec![u, y]);
    let taps = reference.as_ref().map(|(_, taps)| *taps);
    if let Some((r, _)) = reference {
        names.push("reference".into());
        cols.push(r);
    }
    let ds = Dataset::new(ts, names, cols).map_err(|e| input_err("u, y", e))?;
    let vds = match validation.filter(|v| !v.is_none()) {
        None => None,
        Some(v) => {
            let (vu, vy): (Bound<'_, PyAny>, Bound<'_, PyAny>) = v
                .extract()
                .map_err(|_| InputError::new_err("validation: give a pair (u, y) of arrays"))?;
            let vu = crate::conv::real_vec("validation u", &vu)?;
            let vy = crate::conv::real_vec("validation y", &vy)?;
            same_length(("validation u", &vu), ("validation y", &vy))?;
            Some(
                Dataset::new(ts, vec!["u".into(), "y".into()], vec![vu, vy])
                    .map_err(|e| input_err("validation", e))?,
            )
        }
    };
    let popts = PrepareOptions {
        input: "u".into(),
        output: "y".into(),
        split: if vds.is_some() {
            Split::All
        } else {
            split_of(split)?
        },
        detrend,
        u0,
        y0,
        initial_samples,
    };
    let mut prepared = match &vds {
        None => prepare(&ds, &popts),
        Some(v) => prepare_with_validation(&ds, v, &popts),
    }
    .map_err(|e| InputError::new_err(e.to_string()))?;
    // Stage 1 of the two-stage method, as `canalid identify --reference COL`: the input
    // replaced by its projection on the reference (prepared as the input is, without u0).
    let warning = match taps {
        None => None,
        Some(taps) => {
            let mut po = popts.clone();
            po.input = "reference".into();
            po.u0 = None;
            let pr = prepare(&ds, &po).map_err(|e| input_err("reference", e))?;
            let (ur, fit) = canalid_ident::feedback::project_on_reference(
                &prepared.u,
                &pr.u,
                prepared.n_estimation,
                taps,
            )
            .map_err(|e| input_err("reference", e))?;
            prepared.u = ur;
            Some(format!(
                "two-stage method (Van den Hof & Schrama 1993): the model is estimated from \
                 the input projected on the reference `reference` (causal FIR of {taps} taps \
                 fitted on the estimation part, FIT {fit:.1} % of the input); FIT and \
                 residual tests are on the projected input"
            ))
        }
    };
    let options = IdentifyOptions {
        pem: PemOptions {
            max_iterations,
            initial_condition: initial_condition(
                "estimation_ic",
                estimation_ic,
                &["estimate", "zero"],
            )?,
            estimate_offset: detrend.estimates_offset() && y0.is_none(),
            ..Default::default()
        },
        initial_condition: initial_condition("ic", ic, &["carry", "estimate", "zero"])?,
        prediction_horizon: horizon.max(1),
        max_lag: 25,
        allow_unstable,
        separate_validation: vds.is_some(),
        allow_free_response: false,
    };
    Ok(Setup {
        prepared,
        options,
        warning,
        detrend: detrend.name(),
    })
}

fn record(p: &Prepared) -> Record<'_> {
    Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    }
}

fn given_orders(
    [na, nb, nc, nd, nf, nk]: [Option<&Bound<'_, PyAny>>; 6],
    allow_range: bool,
) -> PyResult<GivenOrders> {
    Ok(GivenOrders {
        na: order_range("na", na, allow_range)?,
        nb: order_range("nb", nb, allow_range)?,
        nc: order_range("nc", nc, allow_range)?,
        nd: order_range("nd", nd, allow_range)?,
        nf: order_range("nf", nf, allow_range)?,
        nk: order_range("nk", nk, allow_range)?,
    })
}

/// With one input, `reference_inputs` has nothing to choose: an error rather than a
/// keyword silently ignored.
fn single_input_reference(reference_inputs: Option<&Vec<String>>) -> PyResult<()> {
    match reference_inputs {
        None => Ok(()),
        Some(_) => Err(InputError::new_err(
            "reference_inputs: names the inputs under control among several (u of shape (N, m)); one input is the one under control",
        )),
    }
}

/// The keywords of the two-stage method, checked as `canalid identify --reference`
/// checks its flags: the reference as a 1-D array and the FIR length, or `None`.
fn reference_args<'py>(
    reference: Option<&Bound<'py, PyAny>>,
    reference_taps: Option<usize>,
    reference_inputs: Option<&Vec<String>>,
    validation: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<(PyArrayLike1<'py, f64, AllowTypeChange>, usize)>> {
    let Some(r) = reference.filter(|r| !r.is_none()) else {
        if reference_taps.is_some() {
            return Err(InputError::new_err(
                "reference_taps: the FIR length of the two-stage method; give reference= too",
            ));
        }
        if reference_inputs.is_some() {
            return Err(InputError::new_err(
                "reference_inputs: the inputs under control of the two-stage method; give reference= too",
            ));
        }
        return Ok(None);
    };
    let r = crate::conv::real_array("reference", r, true)?;
    let r: PyArrayLike1<'py, f64, AllowTypeChange> = r.extract().map_err(|_| {
        InputError::new_err("reference: a 1-D array of the recorded reference (set point)")
    })?;
    if validation.is_some_and(|v| !v.is_none()) {
        return Err(InputError::new_err(
            "reference: not available with validation=(u, y) yet; identify without one of them",
        ));
    }
    let taps = reference_taps.unwrap_or(50);
    if taps == 0 {
        return Err(InputError::new_err(
            "reference_taps=0: the FIR needs at least 1 coefficient",
        ));
    }
    Ok(Some((r, taps)))
}

/// Identifies one polynomial model `A y = B/F u(t - nk) + C/D e` (Ljung's convention,
/// `B = b1 + b2 q^-1 + ...`) from the input `u` and output `y` sampled every `ts` seconds.
///
/// The keywords are the flags of `canalid identify` with underscores, with the same
/// defaults: `split` (fraction, sample count or "all"), `detrend` ("mean", "linear",
/// "none"), `u0`, `y0`, `ic` (simulation FIT: "carry", "estimate", "zero"),
/// `estimation_ic` ("estimate", "zero"), `horizon`, `allow_unstable`, `max_iterations`,
/// `continuous`. `validation=(u_val, y_val)` validates on a separate record (the whole of
/// `u`, `y` estimates). Returns a `Model`; `Model.to_dict()` is the JSON of
/// `canalid identify --json`. The GIL is released during the estimate.
///
/// Several inputs (`canalid identify --input a,b`): `u` of shape `(N, m)`, `m >= 2`, one
/// column per input, gives Ljung's MISO model `A y = sum_i B_i/F_i u_i(t - nk_i) + C/D e`
/// as a `MisoModel`. `nb`, `nf` and `nk` are an int for every input or a list of one per
/// input (`nb=[2, 2], nk=[6, 2]`); `na`, `nc`, `nd` are shared. `inputs=["gate", "offtake"]`
/// names the inputs (default `u1, u2, ...`). Not yet with several inputs: `u0`,
/// `validation`, `detrend="linear"`, `ic`, `estimation_ic`, `horizon`,
/// `allow_unstable`. An `(N, 1)` array is the single-input model.
///
/// Data recorded under control (`--reference COL`): `reference=r`, the recorded reference
/// (set point) of the loop, same length as `u`, runs the two-stage method (Van den Hof &
/// Schrama 1993): the input is projected on `r` by a causal FIR of `reference_taps`
/// coefficients (default 50) fitted on the estimation part, and the model is identified
/// from the projected input (the first warning says so). Every single-input model carries
/// the feedback test of its residuals (`Model.feedback`, the `feedback` key). With several
/// inputs (`canalid identify --input a,b --reference COL --reference-inputs a`), the inputs
/// named in `reference_inputs` (default the first) are projected on `r` and on the other
/// inputs, which no controller moves (a measured offtake); the others are kept.
///
/// `structure="ss"`: a state-space model by subspace identification (`nx`, `nk`,
/// `block_rows`, `weighting`); `refine="pem"` then refines it by the prediction-error method
/// (`canalid identify --structure ss --refine pem`; the `refinement` key of `to_dict()`).
#[pyfunction(name = "identify")]
#[pyo3(signature = (u, y, ts, *, structure="armax", na=None, nb=None, nc=None, nd=None, nf=None, nk=None,
    split=None, detrend="offset", initial_samples=None, u0=None, y0=None, ic="carry", estimation_ic="estimate", horizon=1,
    allow_unstable=false, max_iterations=100, continuous=false, validation=None, nx=None,
    block_rows=None, weighting=None, refine=None, reference=None, reference_taps=None, inputs=None,
    reference_inputs=None))]
#[allow(clippy::too_many_arguments)]
fn py_identify<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    ts: f64,
    structure: &str,
    na: Option<&Bound<'_, PyAny>>,
    nb: Option<&Bound<'_, PyAny>>,
    nc: Option<&Bound<'_, PyAny>>,
    nd: Option<&Bound<'_, PyAny>>,
    nf: Option<&Bound<'_, PyAny>>,
    nk: Option<&Bound<'_, PyAny>>,
    split: Option<&Bound<'_, PyAny>>,
    detrend: &str,
    initial_samples: Option<usize>,
    u0: Option<f64>,
    y0: Option<f64>,
    ic: &str,
    estimation_ic: &str,
    horizon: usize,
    allow_unstable: bool,
    max_iterations: usize,
    continuous: bool,
    validation: Option<&Bound<'_, PyAny>>,
    nx: Option<&Bound<'_, PyAny>>,
    block_rows: Option<usize>,
    weighting: Option<&str>,
    refine: Option<&str>,
    reference: Option<&Bound<'py, PyAny>>,
    reference_taps: Option<usize>,
    inputs: Option<Vec<String>>,
    reference_inputs: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyAny>> {
    let default_split = PyString::new(py, "0.7").into_any();
    bounded_counts(horizon, max_iterations)?;
    // Real numbers only (complex, text, dates refused by name), a one-column y (DataFrame
    // or (N, 1) array) as its column, and a DataFrame's column names as the input names.
    let frame_names = crate::conv::column_names(u)?;
    let u_arr = crate::conv::real_array("u", u, false)?;
    let y_arr = crate::conv::real_array("y", y, true)?;
    let (u, y) = (&u_arr, &y_arr);
    let inputs = inputs.or(frame_names);
    let reference = reference_args(
        reference,
        reference_taps,
        reference_inputs.as_ref(),
        validation,
    )?;
    if structure.trim().eq_ignore_ascii_case("ss") {
        for (name, given) in [
            ("reference", reference.is_some()),
            ("inputs", inputs.is_some()),
            ("na", na.is_some()),
            ("nb", nb.is_some()),
            ("nc", nc.is_some()),
            ("nd", nd.is_some()),
            ("nf", nf.is_some()),
            ("u0", u0.is_some()),
            ("y0", y0.is_some()),
            ("validation", validation.is_some()),
            ("continuous", continuous),
        ] {
            if given {
                return Err(InputError::new_err(format!(
                    "{name}: does not apply to structure=\"ss\" (a state-space model takes nx, nk and block_rows)"
                )));
            }
        }
        let m = identify_state_space(
            py,
            u,
            y,
            ts,
            nx,
            nk,
            split.unwrap_or(&default_split),
            detrend,
            block_rows,
            weighting,
            refine,
        )?;
        return Ok(Bound::new(py, m)?.into_any());
    }
    if nx.is_some() || block_rows.is_some() || weighting.is_some() || refine.is_some() {
        return Err(InputError::new_err(
            "nx, block_rows, weighting and refine are for structure=\"ss\"; polynomial models take na, nb, ...",
        ));
    }
    // Several inputs: u of shape (N, m), m >= 2 (an (N, 1) array is one input).
    let flat;
    let mut u = u;
    let mut orders = [na, nb, nc, nd, nf, nk];
    let single: [Option<Bound<'_, PyAny>>; 6];
    if let Ok(u2) = u.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>() {
        let m = u2.as_array().ncols();
        if m >= 2 {
            for (name, given) in [
                ("validation", validation.is_some()),
                ("u0", u0.is_some()),
                ("ic", ic != "carry"),
                ("estimation_ic", estimation_ic != "estimate"),
                ("horizon", horizon != 1),
                ("allow_unstable", allow_unstable),
            ] {
                if given {
                    return Err(InputError::new_err(format!(
                        "{name}: not available with several inputs (u of shape (N, {m})) yet; \
                         identify without it"
                    )));
                }
            }
            let two_stage = match reference {
                None => None,
                Some((r, taps)) => Some((finite_vec("reference", &r)?, taps, reference_inputs)),
            };
            let r = crate::miso::identify(
                py,
                crate::miso::MisoArgs {
                    u: u2,
                    y,
                    ts,
                    structure,
                    orders,
                    split: split.unwrap_or(&default_split),
                    detrend,
                    y0,
                    max_iterations,
                    continuous,
                    inputs,
                    reference: two_stage,
                },
            )?;
            return Ok(Bound::new(py, r)?.into_any());
        }
        if m == 0 {
            return Err(InputError::new_err("u: an (N, 0) array has no input"));
        }
        // One column: the single-input model, per-input lists of one entry accepted.
        flat = u2.as_array().column(0).to_vec().into_pyarray(py).into_any();
        u = &flat;
        single = orders.map(|o| {
            o.and_then(|o| match o.extract::<Vec<Bound<'_, PyAny>>>() {
                Ok(l) if l.len() == 1 && !o.is_instance_of::<PyString>() => l.into_iter().next(),
                _ => Some(o.clone()),
            })
        });
        orders = [0, 1, 2, 3, 4, 5].map(|i| single[i].as_ref());
    }
    if let Some(names) = inputs.as_ref().filter(|n| n.len() != 1) {
        return Err(InputError::new_err(format!(
            "inputs: {} names for 1 input; give one per column of u",
            names.len()
        )));
    }
    let [na, nb, nc, nd, nf, nk] = orders;
    single_input_reference(reference_inputs.as_ref())?;
    let u: PyArrayLike1<'_, f64, AllowTypeChange> = u.extract().map_err(|_| {
        InputError::new_err(
            "u: a 1-D array for a polynomial model; an (N, m) input needs structure=\"ss\" here",
        )
    })?;
    let y: PyArrayLike1<'_, f64, AllowTypeChange> = y.extract().map_err(|_| {
        InputError::new_err(
            "y: a 1-D array for a polynomial model; several outputs need structure=\"ss\"",
        )
    })?;
    let s = setup(
        &u,
        &y,
        ts,
        split.unwrap_or(&default_split),
        detrend,
        initial_samples,
        u0,
        y0,
        ic,
        estimation_ic,
        horizon,
        allow_unstable,
        max_iterations,
        validation,
        reference.as_ref().map(|(r, taps)| (r, *taps)),
    )?;
    let st: Structure = structure
        .parse()
        .map_err(|e: String| input_err("structure", e))?;
    let space = search_space(&[st], &given_orders([na, nb, nc, nd, nf, nk], false)?)
        .map_err(|e| InputError::new_err(e.to_string()))?;
    let orders = Orders {
        na: *space.na.start(),
        nb: *space.nb.start(),
        nc: *space.nc.start(),
        nd: *space.nd.start(),
        nf: *space.nf.start(),
        nk: *space.nk.start(),
    };
    let report = py
        .detach(|| {
            identify(&record(&s.prepared), st, orders, &s.options).map(|r| {
                let mut r = s.with_preparation(r);
                if let Some(w) = s.warning.clone() {
                    r.warnings.insert(0, w);
                }
                if continuous {
                    r.with_continuous_or_warning()
                } else {
                    r
                }
            })
        })
        .map_err(ident_err)?;
    Ok(Bound::new(py, Model::from_report(report))?.into_any())
}

/// The prediction horizon and the iteration limit in their ranges (as the command line's
/// `--horizon` and `--max-iterations`).
fn bounded_counts(horizon: usize, max_iterations: usize) -> PyResult<()> {
    if !(1..=1_000_000).contains(&horizon) {
        return Err(InputError::new_err(format!(
            "horizon={horizon}: the k of the k-step prediction FIT, 1 to 10^6 samples (1: \
             one step ahead)"
        )));
    }
    if !(1..=100_000).contains(&max_iterations) {
        return Err(InputError::new_err(format!(
            "max_iterations={max_iterations}: the iteration limit of the prediction-error \
             method, 1 to 100000"
        )));
    }
    Ok(())
}

/// The columns of a 1-D `(N,)` or 2-D `(N, k)` array, finite.
fn columns(name: &str, a: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<f64>>> {
    let a = &crate::conv::real_array(name, a, false)?;
    let cols: Vec<Vec<f64>> = if let Ok(a2) = a.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>()
    {
        let v = a2.as_array();
        (0..v.ncols()).map(|j| v.column(j).to_vec()).collect()
    } else if let Ok(a1) = a.extract::<PyArrayLike1<'_, f64, AllowTypeChange>>() {
        vec![a1.as_array().to_vec()]
    } else {
        return Err(InputError::new_err(format!(
            "{name}: give a 1-D array (N,) or a 2-D array (N, channels) of numbers"
        )));
    };
    if cols.is_empty() || cols[0].is_empty() {
        return Err(InputError::new_err(format!("{name}: the array is empty")));
    }
    for (j, c) in cols.iter().enumerate() {
        let limit = canalid_data::csvio::MAX_DATA_MAGNITUDE;
        if let Some(t) = c.iter().position(|v| v.is_finite() && v.abs() > limit) {
            return Err(InputError::new_err(format!(
                "{name}[{t}, {j}] = {:e}: beyond +-1e100, where the estimators' sums of squares \
                 overflow; give the signal in units where its values are ordinary numbers",
                c[t]
            )));
        }
        if let Some(t) = c.iter().position(|v| !v.is_finite()) {
            return Err(InputError::new_err(format!(
                "{name}[{t}, {j}] = {}: the data must be finite numbers",
                c[t]
            )));
        }
    }
    Ok(cols)
}

#[allow(clippy::too_many_arguments)]
fn identify_state_space(
    py: Python<'_>,
    u: &Bound<'_, PyAny>,
    y: &Bound<'_, PyAny>,
    ts: f64,
    nx: Option<&Bound<'_, PyAny>>,
    nk: Option<&Bound<'_, PyAny>>,
    split: &Bound<'_, PyAny>,
    detrend: &str,
    block_rows: Option<usize>,
    weighting: Option<&str>,
    refine: Option<&str>,
) -> PyResult<StateSpaceModel> {
    let refine = match refine {
        None => canalid_ident::subspace::Refinement::None,
        Some(r) => r.parse().map_err(|_| {
            InputError::new_err(format!(
                "refine={r:?}: the refinement of a subspace estimate is \"pem\" (or None)"
            ))
        })?,
    };
    let weighting = match weighting {
        None => canalid_ident::subspace::Weighting::default(),
        Some(w) => w.parse().map_err(|_| {
            InputError::new_err(format!(
                "weighting={w:?}: one of \"n4sid\", \"moesp\", \"cva\""
            ))
        })?,
    };
    let ts = positive("ts", ts)?;
    let mut uc = columns("u", u)?;
    let mut yc = columns("y", y)?;
    let n = uc[0].len();
    if yc[0].len() != n {
        return Err(InputError::new_err(format!(
            "u has {n} samples but y has {}; give arrays of equal length",
            yc[0].len()
        )));
    }
    let nx = order_range("nx", nx, true)?.ok_or_else(|| {
        InputError::new_err("nx: structure=\"ss\" needs the state order, an int or (lo, hi)")
    })?;
    let m = uc.len();
    let nk: Vec<usize> = match nk.filter(|v| !v.is_none()) {
        None => vec![1; m],
        Some(v) => {
            if let Ok(k) = v.extract::<usize>() {
                vec![k; m]
            } else if let Ok(ks) = v.extract::<Vec<usize>>() {
                if ks.len() != m {
                    return Err(InputError::new_err(format!(
                        "nk: {} delays for {m} inputs; give one per input or one for all",
                        ks.len()
                    )));
                }
                ks
            } else {
                return Err(InputError::new_err(
                    "nk: a whole number >= 0, or a list of one per input",
                ));
            }
        }
    };
    let ne = canalid_data::split_index(n, split_of(split)?)
        .map_err(|e| InputError::new_err(format!("split: {e}")))?;
    match detrend {
        "offset" => {
            // As `canalid identify --structure ss`: the inputs' means, and each output's
            // constant estimated beside the first input's response (a FIR).
            for c in uc.iter_mut() {
                let mean = c[..ne].iter().sum::<f64>() / ne as f64;
                c.iter_mut().for_each(|v| *v -= mean);
            }
            for c in yc.iter_mut() {
                let off = canalid_data::joint_output_offset(&c[..ne], &uc[0][..ne]);
                c.iter_mut().for_each(|v| *v -= off);
            }
        }
        "mean" => {
            for c in uc.iter_mut().chain(yc.iter_mut()) {
                let mean = c[..ne].iter().sum::<f64>() / ne as f64;
                c.iter_mut().for_each(|v| *v -= mean);
            }
        }
        "none" => {}
        other => {
            return Err(InputError::new_err(format!(
                "detrend={other:?}: structure=\"ss\" takes \"offset\", \"mean\" or \"none\""
            )))
        }
    }
    let in_names: Vec<String> = (1..=m).map(|i| format!("u{i}")).collect();
    let out_names: Vec<String> = (1..=yc.len()).map(|i| format!("y{i}")).collect();
    let opts = SubspaceOptions {
        nx,
        nk,
        block_rows,
        weighting,
        refine,
    };
    let report = py
        .detach(|| {
            let rec = SsRecord {
                y: &yc,
                u: &uc,
                n_estimation: ne,
                sample_time_s: ts,
            };
            identify_ss(&rec, &opts, &in_names, &out_names)
        })
        .map_err(ident_err)?;
    Ok(StateSpaceModel { report })
}

/// A state-space model in innovation form `x+ = A x + B u + K e`, `y = C x + D u + e`
/// (`identify(u, y, ts, structure="ss", nx=...)`, N4SID).
#[pyclass(module = "canalid", frozen)]
pub struct StateSpaceModel {
    report: SsReport,
}

fn matrix<'py>(
    py: Python<'py>,
    name: &str,
    rows: &[Vec<f64>],
    ncols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, ncols], false));
    }
    PyArray2::from_vec2(py, rows).map_err(|e| input_err(name, e))
}

#[pymethods]
impl StateSpaceModel {
    /// The result of its JSON text (`to_json()`, or the command line's `--json`).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<StateSpaceModel> {
        crate::conv::from_json_text(
            text,
            "a state-space model (canalid identify --structure ss --json)",
        )
        .map(|report| StateSpaceModel { report })
    }
    /// The result of its `to_dict()`.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<StateSpaceModel> {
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
    /// State matrix (nx, nx).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, "A", &self.report.ss.A, self.report.nx)
    }
    /// Input matrix (nx, m).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, "B", &self.report.ss.B, self.report.inputs.len())
    }
    /// Output matrix (l, nx).
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, "C", &self.report.ss.C, self.report.nx)
    }
    /// Direct term (l, m).
    #[getter(D)]
    fn d<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, "D", &self.report.ss.D, self.report.inputs.len())
    }
    /// Innovation gain (nx, l).
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, "K", &self.report.ss.K, self.report.outputs.len())
    }
    /// Initial state (nx,).
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.report.ss.x0.clone().into_pyarray(py)
    }
    /// State order.
    #[getter]
    fn nx(&self) -> usize {
        self.report.nx
    }
    /// Simulation FIT % per output: on the validation part, else on the estimation part.
    #[getter]
    fn fit(&self) -> Vec<f64> {
        self.report
            .fit_percent
            .validation
            .clone()
            .unwrap_or_else(|| self.report.fit_percent.estimation.clone())
    }
    /// The frequency response at `w` (rad/s): a complex array of shape (len(w), l, m).
    fn frequency_response<'py>(
        &self,
        py: Python<'py>,
        w: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<num_complex::Complex64>>> {
        let w = crate::conv::real_vec("w", w)?;
        let m = self.report.model();
        let (l, mi) = (m.n_outputs(), m.n_inputs());
        let mut out = Vec::with_capacity(w.len() * l * mi);
        for wk in &w {
            let g = m.frequency_response(*wk);
            for o in 0..l {
                for i in 0..mi {
                    out.push(g[(o, i)]);
                }
            }
        }
        numpy::ndarray::Array3::from_shape_vec((w.len(), l, mi), out)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| crate::conv::analysis_err("frequency_response", e))
    }
    /// The JSON of `canalid identify --structure ss --json`, as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    fn __repr__(&self) -> String {
        format!(
            "StateSpaceModel(nx={}, inputs={}, outputs={}, fit={:?})",
            self.report.nx,
            self.report.inputs.len(),
            self.report.outputs.len(),
            self.fit()
        )
    }
}

/// Searches structures, orders and delays (`canalid identify --search`): every candidate
/// of the grid estimated and validated in parallel, ranked by `rank_by` ("fit", "aic",
/// "aicc", "mdl"); only admissible models are chosen unless `allow_unstable`, and never one
/// whose validation FIT comes from its fitted initial state rather than the input
/// (`free_response_dominates`) unless `allow_free_response`.
///
/// Orders are ints, `(lo, hi)` pairs or "lo..hi" texts; `structure` is a list or a
/// comma-separated text ("arx,oe,armax"). Other keywords as `identify`. Returns a
/// `SearchResult` (`best`, `candidates`, `to_dict()` = the JSON of
/// `canalid identify --search --json`). The GIL is released during the search;
/// `progress(done, total)`, if given, is called after each candidate (from the worker
/// threads, with the GIL), and an exception it raises is raised when the search ends.
///
/// Several inputs: `u` of shape `(N, m)`, `m >= 2`, searches the MISO structures over
/// per-input orders and delays (`canalid identify --input a,b --search`): `nb`, `nf`, `nk`
/// are one order or range for all inputs, or a list of one per input (`nk=[(3, 8), (1, 4)]`);
/// `na`, `nc`, `nd` are shared; `inputs` names the columns. Returns a `MisoSearchResult`.
///
/// `reference=r` (with `reference_taps`, and `reference_inputs` for several inputs) runs the
/// two-stage method before the search, as `identify` does (`--search --reference COL`).
#[pyfunction(name = "search")]
#[pyo3(signature = (u, y, ts, *, structure=None, na=None, nb=None, nc=None, nd=None, nf=None, nk=None,
    split=None, detrend="offset", initial_samples=None, u0=None, y0=None, ic="carry", estimation_ic="estimate", horizon=1,
    allow_unstable=false, max_iterations=100, continuous=false, rank_by="fit", validation=None,
    inputs=None, reference=None, reference_taps=None, reference_inputs=None,
    allow_free_response=false, progress=None))]
#[allow(clippy::too_many_arguments)]
fn py_search<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    ts: f64,
    structure: Option<&Bound<'_, PyAny>>,
    na: Option<&Bound<'_, PyAny>>,
    nb: Option<&Bound<'_, PyAny>>,
    nc: Option<&Bound<'_, PyAny>>,
    nd: Option<&Bound<'_, PyAny>>,
    nf: Option<&Bound<'_, PyAny>>,
    nk: Option<&Bound<'_, PyAny>>,
    split: Option<&Bound<'_, PyAny>>,
    detrend: &str,
    initial_samples: Option<usize>,
    u0: Option<f64>,
    y0: Option<f64>,
    ic: &str,
    estimation_ic: &str,
    horizon: usize,
    allow_unstable: bool,
    max_iterations: usize,
    continuous: bool,
    rank_by: &str,
    validation: Option<&Bound<'_, PyAny>>,
    inputs: Option<Vec<String>>,
    reference: Option<&Bound<'py, PyAny>>,
    reference_taps: Option<usize>,
    reference_inputs: Option<Vec<String>>,
    allow_free_response: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let default_split = PyString::new(py, "0.7").into_any();
    bounded_counts(horizon, max_iterations)?;
    // Real numbers only (complex, text, dates refused by name), a one-column y (DataFrame
    // or (N, 1) array) as its column, and a DataFrame's column names as the input names.
    let frame_names = crate::conv::column_names(u)?;
    let u_arr = crate::conv::real_array("u", u, false)?;
    let y_arr = crate::conv::real_array("y", y, true)?;
    let (u, y) = (&u_arr, &y_arr);
    let inputs = inputs.or(frame_names);
    let default_structures = PyString::new(py, "arx,oe,armax").into_any();
    let reference = reference_args(
        reference,
        reference_taps,
        reference_inputs.as_ref(),
        validation,
    )?;
    // Several inputs: u of shape (N, m), m >= 2 (as `identify`).
    if let Ok(u2) = u.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>() {
        let m = u2.as_array().ncols();
        if m >= 2 {
            for (name, given) in [
                ("validation", validation.is_some()),
                ("u0", u0.is_some()),
                ("ic", ic != "carry"),
                ("estimation_ic", estimation_ic != "estimate"),
                ("horizon", horizon != 1),
                ("allow_unstable", allow_unstable),
                ("rank_by", rank_by != "fit"),
                ("allow_free_response", allow_free_response),
                ("progress", progress.is_some()),
            ] {
                if given {
                    return Err(InputError::new_err(format!(
                        "{name}: not available with several inputs (u of shape (N, {m})) yet; \
                         search without it"
                    )));
                }
            }
            let list = structures(structure.unwrap_or(&default_structures))?;
            let r = crate::miso::search(
                py,
                crate::miso::MisoArgs {
                    u: u2,
                    y,
                    ts,
                    structure: "",
                    orders: [na, nb, nc, nd, nf, nk],
                    split: split.unwrap_or(&default_split),
                    detrend,
                    y0,
                    max_iterations,
                    continuous,
                    inputs,
                    reference: match reference {
                        None => None,
                        Some((r, taps)) => {
                            Some((finite_vec("reference", &r)?, taps, reference_inputs))
                        }
                    },
                },
                list,
            )?;
            return Ok(Bound::new(py, r)?.into_any());
        }
    }
    if inputs.as_ref().is_some_and(|n| n.len() != 1) {
        return Err(InputError::new_err(
            "inputs: names of the columns of u; one input takes one name (or none)",
        ));
    }
    let u: PyArrayLike1<'_, f64, AllowTypeChange> =
        match u.extract::<PyArrayLike2<'_, f64, AllowTypeChange>>() {
            Ok(u2) if u2.as_array().ncols() == 1 => u2
                .as_array()
                .column(0)
                .to_vec()
                .into_pyarray(py)
                .into_any()
                .extract()?,
            _ => u
                .extract()
                .map_err(|_| InputError::new_err("u: a 1-D array, or (N, m) for several inputs"))?,
        };
    let y: PyArrayLike1<'_, f64, AllowTypeChange> = y
        .extract()
        .map_err(|_| InputError::new_err("y: a 1-D array"))?;
    let s = setup(
        &u,
        &y,
        ts,
        split.unwrap_or(&default_split),
        detrend,
        initial_samples,
        u0,
        y0,
        ic,
        estimation_ic,
        horizon,
        allow_unstable,
        max_iterations,
        validation,
        reference.as_ref().map(|(r, taps)| (r, *taps)),
    )?;
    let mut s = s;
    s.options.allow_free_response = allow_free_response;
    single_input_reference(reference_inputs.as_ref())?;
    let list = structures(structure.unwrap_or(&default_structures))?;
    let space = search_space(&list, &given_orders([na, nb, nc, nd, nf, nk], true)?)
        .map_err(|e| InputError::new_err(e.to_string()))?;
    let rank = match rank_by {
        "fit" => RankBy::FitValidation,
        "aic" => RankBy::Aic,
        "aicc" => RankBy::Aicc,
        "mdl" => RankBy::Mdl,
        other => {
            return Err(InputError::new_err(format!(
                "rank_by=\"{other}\": give one of fit, aic, aicc, mdl"
            )))
        }
    };
    // The progress callback runs on the search's worker threads, each call taking the GIL
    // back; its first exception is raised when the search is over.
    let callback_error: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
    let observe = |done: usize, total: usize| {
        if let Some(cb) = &progress {
            let failed = callback_error.lock().map(|e| e.is_some()).unwrap_or(true);
            if !failed {
                if let Err(e) = Python::attach(|py| cb.call1(py, (done, total)).map(|_| ())) {
                    if let Ok(mut slot) = callback_error.lock() {
                        slot.get_or_insert(e);
                    }
                }
            }
        }
    };
    let result = py.detach(|| {
        canalid_ident::search_observed(&record(&s.prepared), &space, &s.options, rank, &observe)
    });
    if let Some(e) = callback_error.into_inner().ok().flatten() {
        return Err(e);
    }
    let mut report = result.map_err(ident_err)?;
    // As `canalid identify --search --reference`: the note first among the warnings.
    if let Some(w) = s.warning.clone() {
        report.warnings.insert(0, w);
    }
    report.best = s.with_preparation(report.best);
    if continuous {
        report.best = report.best.with_continuous_or_warning();
    }
    Ok(Bound::new(py, SearchResult { report })?.into_any())
}

/// A model read from the JSON of `canalid identify --json` (or of a search: its `best`),
/// every key checked, for `tune_pi`, `robust` or a look at its numbers.
#[pyfunction]
fn read_model(path: std::path::PathBuf) -> PyResult<Model> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(&path)
        .map_err(|e| InputError::new_err(format!("cannot read `{name}`: {e}; check the path")))?;
    model_from_text(&text, &name)
}

/// A model from the JSON of `canalid identify --json` (or a search's, its best), or a model
/// file; `name` names the source in errors.
fn model_from_text(text: &str, name: &str) -> PyResult<Model> {
    let file = canalid_ident::model_file::read_model_json(text, name)
        .map_err(|e| InputError::new_err(e.to_string()))?;
    // The full report when the file is one (identify --json, or a search's best).
    let report = serde_json::from_str::<ModelReport>(text).ok().or_else(|| {
        serde_json::from_str::<SearchReport>(text)
            .ok()
            .map(|s| s.best)
    });
    Ok(match report {
        Some(r) if r.model() == file.model => Model::from_report(r),
        _ => Model {
            model: file.model,
            covariance: file.covariance,
            report: None,
        },
    })
}

/// Paper 000's PRBS: levels `±amplitude` switching only at multiples of `base_interval`
/// seconds, holds of at most `max_hold` seconds, `duration` seconds at `ts` (as
/// `canalid design prbs`).
#[pyfunction]
#[pyo3(signature = (*, amplitude, base_interval, max_hold, duration, ts, seed=1))]
fn prbs<'py>(
    py: Python<'py>,
    amplitude: f64,
    base_interval: f64,
    max_hold: f64,
    duration: f64,
    ts: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let spec = PrbsSpec {
        amplitude,
        base_interval_s: base_interval,
        max_hold_s: max_hold,
        duration_s: duration,
        sample_time_s: ts,
        seed,
    };
    let u = spec
        .generate()
        .map_err(|e| InputError::new_err(e.to_string()))?;
    Ok(u.into_pyarray(py))
}

/// The experiment of `canalid demo`: paper 000's eq. (17) (ARMAX(2,2,2,6) at 60 s) driven by
/// its PRBS (±100 cm, 600 s base interval, holds <= 3000 s, 7 h: 420 samples) with white
/// innovations N(0, 0.05²), seed `seed`. Returns `(u, y)`; the sample time is 60 s, and
/// `canalid demo --seed SEED` writes the same samples to `bocal-prbs.csv`.
#[pyfunction]
#[pyo3(signature = (seed=1))]
fn demo_experiment<'py>(py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyTuple>> {
    let e = canalid_ident::synthetic::bocal_experiment(seed)
        .map_err(|e| InputError::new_err(e.to_string()))?;
    PyTuple::new(py, [e.u.into_pyarray(py), e.y.into_pyarray(py)])
}

/// An identified polynomial model `A y = B/F u(t - nk) + C/D e` with its estimate's report.
#[pyclass(module = "canalid", frozen)]
pub struct Model {
    pub(crate) model: PolyModel,
    pub(crate) covariance: Option<nalgebra::DMatrix<f64>>,
    pub(crate) report: Option<ModelReport>,
}

impl Model {
    pub(crate) fn from_report(r: ModelReport) -> Model {
        let cov = r.covariance_matrix();
        let ok = cov.nrows() == r.parameters.len() && cov.iter().all(|v| v.is_finite());
        Model {
            model: r.model(),
            covariance: ok.then_some(cov),
            report: Some(r),
        }
    }

    fn report(&self) -> PyResult<&ModelReport> {
        self.report.as_ref().ok_or_else(|| {
            InputError::new_err(
                "this model was read from a file without its estimate's report (FIT, residual \
                 tests); only the model and its covariance are known",
            )
        })
    }

    /// The exact zero-order-hold continuous equivalent (zeros and delay kept), proper: the
    /// plant of the loop tools, as `canalid tune pi --model` takes it.
    pub(crate) fn plant_tf(&self) -> PyResult<canalid_lti::continuous::Tf> {
        let r = canalid_ident::continuous::continuous_report_with(
            &self.model,
            self.covariance.as_ref(),
            false,
        )
        .map_err(|e| {
            InputError::new_err(format!(
                "model: {e}; the loop tools need the model's continuous equivalent"
            ))
        })?;
        let tf = r
            .transfer_function
            .to_tf()
            .map_err(|e| input_err("model", e))?;
        if let Some(x) = tf.high_frequency_excess().filter(|x| *x > 1e-12) {
            return Err(InputError::new_err(format!(
                "model: its continuous equivalent is improper (s^{x} at high frequency)"
            )));
        }
        Ok(tf)
    }
}

fn arr<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    v.to_vec().into_pyarray(py)
}

#[pymethods]
#[allow(non_snake_case)]
impl Model {
    /// `[1, a1, ..., a_na]`.
    #[getter]
    fn A<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.model.a)
    }
    /// `[b1, ..., b_nb]` (without the nk leading zeros).
    #[getter]
    fn B<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.model.b)
    }
    /// `[1, c1, ...]`.
    #[getter]
    fn C<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.model.c)
    }
    /// `[1, d1, ...]`.
    #[getter]
    fn D<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.model.d)
    }
    /// `[1, f1, ...]`.
    #[getter]
    fn F<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, &self.model.f)
    }
    /// "arx", "oe", "armax" or "bj".
    #[getter]
    fn structure(&self) -> &'static str {
        self.model.structure.name()
    }
    /// Sample time, seconds.
    #[getter]
    fn sample_time_s(&self) -> f64 {
        self.model.sample_time_s
    }
    /// `{"na", "nb", "nc", "nd", "nf", "nk"}`.
    #[getter]
    fn orders<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.model.orders)
    }
    /// Names of the free parameters, in the order of `theta`, `std` and `covariance`.
    #[getter]
    fn parameter_names(&self) -> Vec<String> {
        self.model.parameter_names()
    }
    /// The free parameters as a vector.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.model.theta().into_pyarray(py)
    }
    /// Standard deviations of `theta` (NaN where not identifiable).
    #[getter]
    fn std<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self
            .report()?
            .parameters
            .iter()
            .map(|p| p.std)
            .collect::<Vec<_>>()
            .into_pyarray(py))
    }
    /// `[{"name", "value", "std"}, ...]`.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report()?.parameters)
    }
    /// Covariance of `theta` (a square numpy array), `None` when unknown.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some(c) = &self.covariance else {
            return Ok(None);
        };
        let rows: Vec<Vec<f64>> = (0..c.nrows())
            .map(|i| (0..c.ncols()).map(|j| c[(i, j)]).collect())
            .collect();
        Ok(Some(
            PyArray2::from_vec2(py, &rows).map_err(|e| input_err("covariance", e))?,
        ))
    }
    /// FIT % by simulation on the validation part (`None` without validation data).
    #[getter]
    fn fit(&self) -> PyResult<Option<f64>> {
        Ok(self.report()?.fit_percent.validation)
    }
    /// Every FIT % with its conventions (`fit_percent` of the JSON).
    #[getter]
    fn fit_percent<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report()?.fit_percent)
    }
    /// Residual whiteness and independence tests (`residual_tests` of the JSON).
    #[getter]
    fn residual_tests<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report()?.residual_tests)
    }
    /// AIC, AICc, MDL, FPE.
    #[getter]
    fn information_criteria<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report()?.information_criteria)
    }
    /// Innovation variance.
    #[getter]
    fn noise_variance(&self) -> PyResult<f64> {
        Ok(self.report()?.noise_variance)
    }
    /// Loss on the estimation data.
    #[getter]
    fn loss(&self) -> PyResult<f64> {
        Ok(self.report()?.loss)
    }
    /// Static gain `B(1)/(A(1) F(1))`.
    #[getter]
    fn static_gain(&self) -> f64 {
        self.model.static_gain()
    }
    /// Whether `A F` is stable and the noise model has no root at the unit circle.
    #[getter]
    fn admissible(&self) -> bool {
        self.model.inadmissible_reason().is_none()
    }
    /// What a user should know before trusting the model.
    #[getter]
    fn warnings(&self) -> PyResult<Vec<String>> {
        Ok(self.report()?.warnings.clone())
    }
    /// The feedback test on the estimation part (`feedback` of the JSON): whether past
    /// residuals predict the input, as in data recorded under control; `None` when the part
    /// is too short to test. A detection also adds a warning.
    #[getter]
    fn feedback<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report()?.feedback)
    }
    /// The continuous-time reading (exact ZOH equivalent, gain, time constants, delay,
    /// closest SOPDT, with standard deviations when the covariance is known): the
    /// `continuous` object of `canalid identify --continuous --json`.
    fn continuous<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let r = canalid_ident::continuous::continuous_report(&self.model, self.covariance.as_ref())
            .map_err(ident_err)?;
        to_py(py, &r)
    }
    /// The exact continuous equivalent as a `Tf` (for `step`, `freq`, `tune_pi`).
    fn tf(&self) -> PyResult<crate::lti::PyTf> {
        Ok(crate::lti::PyTf::from_tf(self.plant_tf()?))
    }
    /// The identified plant `q^{-nk} B/(A F)` as a discrete `control.TransferFunction` in
    /// `z` with `dt` the sample time (python-control; the delay exact, as powers of `z`).
    /// `tf().to_control(pade=N)` gives the continuous equivalent instead.
    fn to_control<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m = &self.model;
        crate::control::discrete_to_control(py, &m.b, m.orders.nk, &m.a, &m.f, m.sample_time_s)
    }
    /// The noise-free output for the input `u` from rest.
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        u: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = crate::conv::real_vec("u", u)?;
        Ok(self.model.simulate(&u).into_pyarray(py))
    }
    /// The k-step-ahead prediction of `y` from `y` and `u` (zero initial conditions).
    #[pyo3(signature = (y, u, k=1))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'_, PyAny>,
        u: &Bound<'_, PyAny>,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let y = crate::conv::real_vec("y", y)?;
        let u = crate::conv::real_vec("u", u)?;
        same_length(("u", &u), ("y", &y))?;
        Ok(self.model.predict(&y, &u, k.max(1)).into_pyarray(py))
    }
    /// The JSON of `canalid identify --json` as Python objects (the same serialisation).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, self.report()?)
    }
    /// The same as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(self.report()?)
            .map_err(|e| crate::conv::analysis_err("to_json", e))
    }
    /// The model of a `to_json()` text (the JSON of `canalid identify --json`, exactly the
    /// same model back: floats are written to round trip).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Model> {
        model_from_text(text, "from_json")
    }
    /// The model of a `to_dict()` (the parsed JSON of `canalid identify --json`).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Model> {
        let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
        model_from_text(&text, "from_dict")
    }
    /// Pickling (multiprocessing, joblib): the model travels as its JSON.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = slf.get().to_json()?;
        Ok((slf.get_type().getattr("from_json")?, (text,)))
    }
    /// The model as an HTML table (Jupyter's rich display).
    fn _repr_html_(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.to_dict(py)?;
        py.import("canalid._html")?
            .call_method1("model", (d,))?
            .extract()
    }
    /// A model is immutable: its copy is itself.
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }
    /// A model is immutable: its deep copy is itself.
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }
    fn __repr__(&self) -> String {
        let m = &self.model;
        let fit = self
            .report
            .as_ref()
            .and_then(|r| r.fit_percent.validation)
            .map(|f| format!(", validation FIT {f:.2} %"))
            .unwrap_or_default();
        format!(
            "Model({} {}, Ts = {} s{fit})",
            m.structure.name().to_uppercase(),
            m.orders.label(m.structure),
            m.sample_time_s
        )
    }
}

/// The result of `canalid.search`: the ranked candidates and the chosen model.
#[pyclass(module = "canalid", frozen)]
pub struct SearchResult {
    report: SearchReport,
}

#[pymethods]
impl SearchResult {
    /// The chosen model.
    #[getter]
    fn best(&self) -> Model {
        Model::from_report(self.report.best.clone())
    }
    /// Its rank (1 unless a better-ranked model failed the residual tests).
    #[getter]
    fn best_rank(&self) -> usize {
        self.report.best_rank
    }
    /// The criterion that ranked the search.
    #[getter]
    fn ranked_by(&self) -> String {
        self.report.ranked_by.to_string()
    }
    /// Every candidate, ranked (`candidates` of the JSON).
    #[getter]
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report.candidates)
    }
    /// Warnings of the search.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.report.warnings.clone()
    }
    /// The search of a `to_dict()` (the parsed JSON of `canalid identify --search --json`).
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<SearchResult> {
        Self::from_json(&crate::conv::dict_text(py, d)?)
    }
    /// The search of its JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<SearchResult> {
        crate::conv::from_json_text(text, "a search (canalid identify --search --json)")
            .map(|report| SearchResult { report })
    }
    /// Pickling (multiprocessing, joblib): the search travels as its JSON.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let text = crate::conv::json_text(&slf.get().report)?;
        Ok((slf.get_type().getattr("from_json")?, (text,)))
    }
    /// The ranked candidates as an HTML table (Jupyter's rich display).
    fn _repr_html_(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.to_dict(py)?;
        py.import("canalid._html")?
            .call_method1("search", (d,))?
            .extract()
    }
    /// Immutable: the copy is itself.
    fn __copy__(slf: Bound<'_, Self>) -> Bound<'_, Self> {
        slf
    }
    /// Immutable: the deep copy is itself.
    fn __deepcopy__<'py>(slf: Bound<'py, Self>, _memo: &Bound<'py, PyAny>) -> Bound<'py, Self> {
        slf
    }
    fn __len__(&self) -> usize {
        self.report.candidates.len()
    }
    /// The JSON of `canalid identify --search --json` as Python objects.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    fn __repr__(&self) -> String {
        format!(
            "SearchResult({} candidates ranked by {}, best {})",
            self.report.candidates.len(),
            self.report.ranked_by,
            Model::from_report(self.report.best.clone()).__repr__()
        )
    }
}
