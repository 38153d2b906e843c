//! Conversions shared by the bindings: arrays in (checked), JSON values out, errors.

use crate::{AnalysisError, InputError};
use numpy::{AllowTypeChange, PyArrayLike1};
use pyo3::prelude::*;

/// An input error naming the argument `what`.
pub fn input_err(what: &str, e: impl std::fmt::Display) -> PyErr {
    InputError::new_err(format!("{what}: {e}"))
}

/// An analysis error, with what was being done in front.
pub fn analysis_err(what: &str, e: impl std::fmt::Display) -> PyErr {
    AnalysisError::new_err(format!("{what}: {e}"))
}

/// A one-dimensional array of floats (a numpy array, a list, anything numpy converts)
/// copied out, every value finite: a NaN or an infinity is an [`InputError`] naming the
/// argument and the index.
pub fn finite_vec(name: &str, a: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(InputError::new_err(format!(
            "{name}[{k}] is {x}: every sample must be a finite number; remove or interpolate \
             the missing samples first"
        )));
    }
    let limit = canalid_data::csvio::MAX_DATA_MAGNITUDE;
    if let Some((k, x)) = v.iter().enumerate().find(|(_, x)| x.abs() > limit) {
        return Err(InputError::new_err(format!(
            "{name}[{k}] is {x:e}: beyond +-1e100, where the estimators' sums of squares \
             overflow; give the signal in units where its values are ordinary numbers"
        )));
    }
    Ok(v)
}

/// `v` as numpy sees it (`numpy.asarray`, no copy for an array), refused unless its values
/// are real numbers: complex values (whose imaginary part a conversion to float would drop),
/// text, dates or mixed objects are an [`InputError`] naming the argument and the fix. A
/// 2-D `(N, 1)` array (a one-column DataFrame) is returned as its column when `squeeze`.
pub fn real_array<'py>(
    name: &str,
    v: &Bound<'py, PyAny>,
    squeeze: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let np = v.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (v,))
        .map_err(|e| InputError::new_err(format!("{name}: not an array of numbers ({e})")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    let why = match kind.as_str() {
        "f" | "i" | "u" | "b" => None,
        "c" => Some(
            "complex values; give the real signal (numpy.real when the imaginary part is zero)",
        ),
        "U" | "S" => Some(
            "text; convert the column to numbers first (e.g. pandas.to_numeric, or float())",
        ),
        "M" | "m" => Some(
            "dates or durations; give the samples here, and the sample time in seconds as ts",
        ),
        _ => Some(
            "values that are not all numbers (text, None or objects mixed in); convert the              column to floats first",
        ),
    };
    if let Some(why) = why {
        return Err(InputError::new_err(format!("{name}: {why}")));
    }
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if squeeze && ndim == 2 {
        let shape: (usize, usize) = arr.getattr("shape")?.extract()?;
        if shape.1 == 1 {
            return arr.call_method0("ravel");
        }
    }
    Ok(arr)
}

/// A one-dimensional array of real numbers (an array, a list, a Series, a one-column
/// DataFrame), copied out, every value finite: [`real_array`]'s check of the kind, then
/// [`finite_vec`]'s of the values.
pub fn real_vec(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let a = real_array(name, v, true)?;
    let a: PyArrayLike1<'_, f64, AllowTypeChange> = a
        .extract()
        .map_err(|_| InputError::new_err(format!("{name}: give a 1-D array of numbers")))?;
    finite_vec(name, &a)
}

/// The column names of a pandas DataFrame (or anything with `columns`), as text; `None`
/// for arrays and lists.
pub fn column_names(v: &Bound<'_, PyAny>) -> PyResult<Option<Vec<String>>> {
    if !v.hasattr("columns")? || v.hasattr("ndim").is_ok_and(|h| !h) {
        return Ok(None);
    }
    let cols = v.getattr("columns")?;
    let mut out = Vec::new();
    for c in cols.try_iter()? {
        out.push(c?.str()?.to_string());
    }
    Ok(Some(out))
}

/// Two arrays of the same length, or an [`InputError`] that gives both lengths.
pub fn same_length(a: (&str, &[f64]), b: (&str, &[f64])) -> PyResult<()> {
    if a.1.len() != b.1.len() {
        return Err(InputError::new_err(format!(
            "{} has {} samples but {} has {}: give arrays of the same length",
            a.0,
            a.1.len(),
            b.0,
            b.1.len()
        )));
    }
    Ok(())
}

/// A serialisable value as Python objects (dicts, lists, floats, `None`) through its JSON
/// text, parsed by Python's `json` module: exactly what `json.loads` of the command line's
/// `--json` output gives.
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| AnalysisError::new_err(format!("cannot serialise the result: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A positive finite number of seconds, or an [`InputError`] naming `name`.
pub fn positive(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(InputError::new_err(format!(
            "{name}={v}: must be a positive finite number"
        )))
    }
}

/// `IdentError` as a Python exception: the user's data or orders are [`InputError`]s (as the
/// command line's exit code 2), the rest [`AnalysisError`]s.
pub fn ident_err(e: canalid_ident::IdentError) -> PyErr {
    use canalid_ident::IdentError as E;
    match e {
        E::TooFewSamples { .. } => input_err("split", e),
        E::ValidationTooShort { .. } => InputError::new_err(format!(
            "split: {e}. Give a smaller split, a separate validation record, or split=\"all\""
        )),
        E::InvalidOrders { .. }
        | E::LengthMismatch { .. }
        | E::NonFiniteData { .. }
        | E::RankDeficient { .. }
        | E::NoExcitation { .. }
        | E::DegenerateHankel { .. }
        | E::OrderNotSupported { .. }
        | E::SingularWeighting { .. }
        | E::ConstantReference => InputError::new_err(e.to_string()),
        E::NoAdmissibleCandidate { .. } => InputError::new_err(format!(
            "{e}. Widen the orders, or give allow_unstable=True to rank unstable and \
             integrating models too"
        )),
        other => analysis_err("identification failed", other),
    }
}

/// `DesignError` as a Python exception: bad arguments and models are [`InputError`]s.
pub fn design_err(what: &str, e: canalid_design::DesignError) -> PyErr {
    use canalid_design::DesignError as E;
    match e {
        E::InvalidArgument { .. } | E::Model(_) => input_err(what, e),
        other => analysis_err(what, other),
    }
}

/// A result rebuilt from its JSON `text` (what `to_json()` or the command line's `--json`
/// writes); an [`InputError`] naming `what` for text that is not one.
pub fn from_json_text<T: serde::de::DeserializeOwned>(text: &str, what: &str) -> PyResult<T> {
    serde_json::from_str(text)
        .map_err(|e| InputError::new_err(format!("from_json: not the JSON of {what}: {e}")))
}

/// The JSON text of a `to_dict()` value (Python's `json.dumps`, floats round-trip).
pub fn dict_text(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?.call_method1("dumps", (d,))?.extract()
}

/// The compact JSON of a result, for pickling.
pub fn json_text<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| analysis_err("pickle", e))
}
