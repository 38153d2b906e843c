//! python-control interop: `control.TransferFunction` objects accepted wherever a plant or a
//! controller is, and canalid's models given back as `control.TransferFunction`.
//!
//! * **In.** A SISO `TransferFunction` with `dt = 0` (or `None`) is the continuous
//!   `N(s)/D(s)` of its coefficients (descending powers, as python-control stores them). A
//!   discrete one (`dt > 0`) is `N(z)/D(z)` with `z = q`: in `q^{-1}` it is
//!   `q^{-nk} B(q^{-1})/F(q^{-1})` with `nk = deg D - deg N` (plus any leading zeros of `N`),
//!   and it enters the loop tools through its exact continuous equivalent (the ZOH inverse
//!   canalid applies to identified models, `canalid tune pi --model`). `dt = True` (a
//!   discrete system of unknown sample time) is refused.
//! * **Out.** `Tf.to_control()` and `Model.to_control()`: integer orders only (python-control
//!   has no fractional powers); python-control has no delay either, so a delayed `Tf` needs
//!   `pade=N` (the delay replaced by its `(N, N)` Padé approximant) and says so otherwise. An
//!   identified model is discrete: its plant `q^{-nk} B/(A F)` in powers of `z`, `dt = Ts`,
//!   the delay exact as powers of `z^{-1}`.

use crate::InputError;
use canalid_ident::model::{Orders, PolyModel};
use canalid_ident::Structure;
use canalid_lti::continuous::{FracPoly, Tf};
use pyo3::prelude::*;

/// True when `v` is a python-control object (its class comes from the `control` package).
fn is_control(v: &Bound<'_, PyAny>) -> bool {
    v.get_type()
        .getattr("__module__")
        .and_then(|m| m.extract::<String>())
        .is_ok_and(|m| m == "control" || m.starts_with("control."))
}

/// The coefficient array `attr[0][0]` of a SISO python-control transfer function.
fn coefficients(name: &str, v: &Bound<'_, PyAny>, attr: &str) -> PyResult<Vec<f64>> {
    let bad = |why: String| InputError::new_err(format!("{name}: {why}"));
    let c = v
        .getattr(attr)
        .and_then(|a| a.get_item(0))
        .and_then(|a| a.get_item(0))
        .map_err(|e| bad(format!("cannot read its `{attr}` coefficients ({e})")))?;
    let np = v.py().import("numpy")?;
    let arr = np.call_method1("asarray", (c,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(bad(format!(
            "its `{attr}` coefficients are not real numbers (numpy kind {kind:?})"
        )));
    }
    let out: Vec<f64> = arr
        .call_method1("astype", ("float64",))?
        .call_method0("ravel")?
        .call_method0("tolist")?
        .extract()?;
    if let Some(x) = out.iter().find(|x| !x.is_finite()) {
        return Err(bad(format!("a coefficient of `{attr}` is {x}")));
    }
    Ok(out)
}

/// Leading zeros removed (python-control keeps them in some results).
fn trimmed(mut c: Vec<f64>) -> Vec<f64> {
    while c.len() > 1 && c[0] == 0.0 {
        c.remove(0);
    }
    c
}

/// `Some(plant)` when `v` is a python-control `TransferFunction` (module docs), `None` when
/// it is not a python-control object; an `InputError` for a python-control object that is
/// not a SISO transfer function, or one that cannot be taken.
pub(crate) fn from_control(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Option<Tf>> {
    if !is_control(v) {
        return Ok(None);
    }
    let class: String = v.get_type().name()?.extract()?;
    if class != "TransferFunction" {
        return Err(InputError::new_err(format!(
            "{name}: a control.{class}; give a control.TransferFunction (control.ss2tf \
             converts a state-space model) or a canalid.Tf"
        )));
    }
    let (ni, no): (usize, usize) = (
        v.getattr("ninputs")?.extract()?,
        v.getattr("noutputs")?.extract()?,
    );
    if (ni, no) != (1, 1) {
        return Err(InputError::new_err(format!(
            "{name}: a {no}x{ni} control.TransferFunction; give one input and one output \
             (index it, e.g. G[0, 0])"
        )));
    }
    let num = trimmed(coefficients(name, v, "num")?);
    let den = trimmed(coefficients(name, v, "den")?);
    if den.iter().all(|c| *c == 0.0) {
        return Err(InputError::new_err(format!(
            "{name}: the denominator is zero"
        )));
    }
    let dt = v.getattr("dt")?;
    let ts: f64 = if dt.is_none() {
        0.0
    } else if dt.is_instance_of::<pyo3::types::PyBool>() {
        if dt.extract::<bool>()? {
            return Err(InputError::new_err(format!(
                "{name}: a discrete control.TransferFunction with dt=True (no sample time); \
                 give dt in seconds"
            )));
        }
        0.0
    } else {
        dt.extract()
            .map_err(|_| InputError::new_err(format!("{name}: its dt is not a number")))?
    };
    if !(ts.is_finite() && ts >= 0.0) {
        return Err(InputError::new_err(format!(
            "{name}: dt = {ts}: give 0 (continuous) or a sample time in seconds"
        )));
    }
    let poly = |c: &[f64]| {
        let n = c.len() - 1;
        FracPoly::new(
            &c.iter()
                .enumerate()
                .map(|(i, v)| (*v, (n - i) as f64))
                .collect::<Vec<_>>(),
        )
    };
    if ts == 0.0 {
        return Tf::new(poly(&num), poly(&den), 0.0)
            .map(Some)
            .map_err(|e| InputError::new_err(format!("{name}: {e}")));
    }
    // Discrete: N(z)/D(z) = q^{-nk} B(q^{-1})/F(q^{-1}), F monic.
    let (deg_n, deg_d) = (num.len() - 1, den.len() - 1);
    if num.iter().all(|c| *c == 0.0) {
        return Err(InputError::new_err(format!(
            "{name}: the numerator is zero"
        )));
    }
    if deg_n > deg_d {
        return Err(InputError::new_err(format!(
            "{name}: not causal (numerator of degree {deg_n} over a denominator of degree \
             {deg_d} in z)"
        )));
    }
    let nk = deg_d - deg_n;
    if nk == 0 {
        return Err(InputError::new_err(format!(
            "{name}: a discrete model with direct feedthrough (equal degrees in z); the \
             loop tools take a sampled plant with at least one sample of delay, as an \
             identified model is (nk >= 1)"
        )));
    }
    let lead = den[0];
    let b: Vec<f64> = num.iter().map(|c| c / lead).collect();
    // Poles at z = 0 (trailing zeros of D, how python-control writes a delay) are part of
    // `q^{-nk}`, not of `F`.
    let mut f: Vec<f64> = den[1..].iter().map(|c| c / lead).collect();
    while f.last() == Some(&0.0) {
        f.pop();
    }
    let orders = Orders {
        nb: b.len(),
        nf: f.len(),
        nk,
        ..Default::default()
    };
    let theta: Vec<f64> = b.iter().chain(&f).copied().collect();
    let model = PolyModel::from_theta(Structure::Oe, orders, ts, &theta);
    let c = canalid_ident::continuous::d2c_plant(&model).map_err(|e| {
        InputError::new_err(format!(
            "{name}: a discrete control.TransferFunction (dt = {ts} s) enters the loop tools \
             by its continuous equivalent, which failed: {e}"
        ))
    })?;
    c.to_tf()
        .map(Some)
        .map_err(|e| InputError::new_err(format!("{name}: {e}")))
}

/// The descending integer-power coefficients of `p` (`None` for fractional powers).
fn descending(p: &FracPoly) -> Option<Vec<f64>> {
    if !p.is_integer() {
        return None;
    }
    let top = p.leading().map(|t| t.power.round() as i64).unwrap_or(0);
    let low = p.lowest().map(|t| t.power.round() as i64).unwrap_or(0);
    if low < 0 {
        return None;
    }
    let mut c = vec![0.0; top as usize + 1];
    for t in p.terms() {
        c[top as usize - t.power.round() as usize] += t.coef;
    }
    Some(c)
}

/// The python-control module, or an `InputError` that says how to get it.
fn control_module(py: Python<'_>) -> PyResult<Bound<'_, PyModule>> {
    py.import("control").map_err(|_| {
        InputError::new_err(
            "python-control is not installed: pip install control (to_control builds a \
             control.TransferFunction)",
        )
    })
}

/// `g` as a continuous `control.TransferFunction` (module docs).
pub(crate) fn tf_to_control<'py>(
    py: Python<'py>,
    g: &Tf,
    pade: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let g = if g.delay > 0.0 {
        let Some(order) = pade else {
            return Err(InputError::new_err(format!(
                "the model has a delay of {} s, which a control.TransferFunction cannot hold: \
                 give pade=N for its (N, N) Pade approximant, or keep the model in canalid, \
                 whose loop tools keep the delay exact",
                g.delay
            )));
        };
        canalid_design::pade::with_pade(g, order)
            .map_err(|e| InputError::new_err(format!("pade={order}: {e}")))?
    } else {
        g.clone()
    };
    let (Some(num), Some(den)) = (descending(&g.num), descending(&g.den)) else {
        return Err(InputError::new_err(
            "the model has fractional powers of s, which python-control cannot represent; \
             approximate them first (for example canalid simulate --method oustaloup) or keep \
             the model in canalid",
        ));
    };
    control_module(py)?.call_method1("tf", (num, den))
}

/// A discrete plant `q^{-nk} B(q^{-1})/(A F)(q^{-1})` as a `control.TransferFunction` in `z`
/// with `dt = ts` (module docs).
pub(crate) fn discrete_to_control<'py>(
    py: Python<'py>,
    b: &[f64],
    nk: usize,
    a: &[f64],
    f: &[f64],
    ts: f64,
) -> PyResult<Bound<'py, PyAny>> {
    // Numerator in q^{-1}: nk zeros then B; denominator A F.
    let mut nq = vec![0.0; nk];
    nq.extend_from_slice(b);
    let mut dq = vec![0.0; a.len() + f.len() - 1];
    for (i, ai) in a.iter().enumerate() {
        for (j, fj) in f.iter().enumerate() {
            dq[i + j] += ai * fj;
        }
    }
    // Multiplied by z^L, L the larger length - 1: descending powers of z.
    let l = nq.len().max(dq.len());
    nq.resize(l, 0.0);
    dq.resize(l, 0.0);
    control_module(py)?.call_method1("tf", (nq, dq, ts))
}
