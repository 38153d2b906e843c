//! Reading a model back from the JSON that `canalid identify --json` writes (the
//! [`crate::ModelReport`] schema, or a search report whose `best` is one), so that every
//! model canalid writes can be given again to `convert`, `uncertainty`, `robust` and `tune`.
//!
//! Only what defines the model is read: `structure`, `sample_time_s`, `orders`, the
//! polynomials `A`, `B`, `C`, `D`, `F` and, when present, `covariance`. Everything is checked:
//! lengths against the orders, monic polynomials, finite coefficients, and a covariance that
//! is square, of the size of the parameter vector, symmetric and with a non-negative finite
//! diagonal. A covariance that is absent or `null` gives no covariance; one that is present
//! but malformed is an error (it used to be dropped silently, a row of the wrong length, or
//! accepted with a negative variance printed as "+/- 0.00e0").

use crate::model::{Orders, PolyModel, Structure};
use nalgebra::DMatrix;

/// What is wrong with a model file; `key` names the JSON key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{file}`: key `{key}`: {message}; give the output of `canalid identify --json`")]
pub struct ModelFileError {
    /// The file (as given to [`read_model_json`]).
    pub file: String,
    /// The key at fault (`A`, `orders.nk`, `covariance`, ...); empty for the whole file.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

/// A model read back from its JSON, with its parameter covariance when the file has one.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    /// The model.
    pub model: PolyModel,
    /// Covariance of the free parameters, in the order of `PolyModel::params`.
    pub covariance: Option<DMatrix<f64>>,
}

/// Reads a model from the JSON text of `identify --json` (or of a search, whose `best` is
/// taken); `file` names the source in errors.
///
/// ```
/// use canalid_ident::model_file::read_model_json;
/// let text = r#"{"structure": "arx", "sample_time_s": 60,
///   "orders": {"na": 1, "nb": 1, "nc": 0, "nd": 0, "nf": 0, "nk": 2},
///   "A": [1, -0.9], "B": [0.1], "C": [1], "D": [1], "F": [1],
///   "covariance": [[1e-4, 0], [0, 1e-5]]}"#;
/// let m = read_model_json(text, "m.json").unwrap();
/// assert_eq!(m.model.orders.nk, 2);
/// assert!(m.covariance.is_some());
/// let bad = text.replace("[[1e-4, 0], [0, 1e-5]]", "[[-1e-4, 0], [0, 1e-5]]");
/// let e = read_model_json(&bad, "m.json").unwrap_err();
/// assert_eq!(e.key, "covariance");
/// ```
pub fn read_model_json(text: &str, file: &str) -> Result<ModelFile, ModelFileError> {
    let err = |key: &str, message: String| ModelFileError {
        file: file.to_string(),
        key: key.to_string(),
        message,
    };
    let root: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        err(
            "",
            format!(
                "not valid JSON at line {} column {} ({e})",
                e.line(),
                e.column()
            ),
        )
    })?;
    let v = if root.get("best").is_some_and(|b| b.is_object()) {
        &root["best"]
    } else {
        &root
    };
    let missing = |key: &str| err(key, "missing or malformed".into());
    let structure: Structure = v
        .get("structure")
        .and_then(|s| s.as_str())
        .ok_or_else(|| missing("structure"))?
        .parse()
        .map_err(|e: String| err("structure", e))?;
    let ts = v
        .get("sample_time_s")
        .and_then(|x| x.as_f64())
        .ok_or_else(|| missing("sample_time_s"))?;
    if !(ts.is_finite() && ts > 0.0) {
        return Err(err(
            "sample_time_s",
            format!("{ts} is not a positive number of seconds"),
        ));
    }
    let arr = |key: &str| -> Result<Vec<f64>, ModelFileError> {
        let a = v
            .get(key)
            .and_then(|a| a.as_array())
            .ok_or_else(|| missing(key))?;
        a.iter()
            .enumerate()
            .map(|(i, x)| match x.as_f64() {
                Some(c) if c.is_finite() => Ok(c),
                _ => Err(err(key, format!("entry {i} is not a finite number"))),
            })
            .collect()
    };
    let order = |key: &str| -> Result<usize, ModelFileError> {
        let k = format!("orders.{key}");
        let n = v
            .get("orders")
            .and_then(|o| o.get(key))
            .and_then(|x| x.as_u64())
            .ok_or_else(|| missing(&k))?;
        // The estimators take orders of at most a few tens; a larger one is not a model
        // canalid wrote, and would only make large allocations below.
        if n > MAX_ORDER as u64 {
            return Err(err(
                &k,
                format!("{n} is above the largest order, {MAX_ORDER}"),
            ));
        }
        Ok(n as usize)
    };
    let o = Orders {
        na: order("na")?,
        nb: order("nb")?,
        nc: order("nc")?,
        nd: order("nd")?,
        nf: order("nf")?,
        nk: order("nk")?,
    };
    let (a, b, c, d, f) = (arr("A")?, arr("B")?, arr("C")?, arr("D")?, arr("F")?);
    for (key, p, n, monic) in [
        ("A", &a, o.na + 1, true),
        ("B", &b, o.nb, false),
        ("C", &c, o.nc + 1, true),
        ("D", &d, o.nd + 1, true),
        ("F", &f, o.nf + 1, true),
    ] {
        if p.len() != n {
            return Err(err(
                key,
                format!(
                    "{} coefficients, the orders say {n}{}",
                    p.len(),
                    if monic { " (with the leading 1)" } else { "" }
                ),
            ));
        }
        if monic && p.first() != Some(&1.0) {
            return Err(err(key, "the first coefficient must be 1".into()));
        }
    }
    o.validate(structure)
        .map_err(|e| err("orders", e.to_string()))?;
    let model = PolyModel {
        structure,
        orders: o,
        sample_time_s: ts,
        a,
        b,
        c,
        d,
        f,
    };
    let covariance = match v.get("covariance") {
        None | Some(serde_json::Value::Null) => None,
        Some(c) => Some(covariance(c, o.n_params()).map_err(|m| err("covariance", m))?),
    };
    Ok(ModelFile { model, covariance })
}

/// The largest order (of any polynomial, and of the delay) a model file may give.
pub const MAX_ORDER: usize = 1000;

/// A `p x p` covariance: square, finite, symmetric to rounding, with a non-negative diagonal.
fn covariance(c: &serde_json::Value, p: usize) -> Result<DMatrix<f64>, String> {
    let rows = c
        .as_array()
        .ok_or("not a list of rows (give null for none)")?;
    // An empty list is how a model without free parameters writes its covariance.
    if rows.is_empty() && p == 0 {
        return Ok(DMatrix::zeros(0, 0));
    }
    if rows.len() != p {
        return Err(format!(
            "{} rows for {p} parameters (one row per parameter)",
            rows.len()
        ));
    }
    let mut m = DMatrix::<f64>::zeros(p, p);
    for (i, r) in rows.iter().enumerate() {
        let r = r.as_array().ok_or(format!("row {i} is not a list"))?;
        if r.len() != p {
            return Err(format!("row {i} has {} entries, not {p}", r.len()));
        }
        for (j, x) in r.iter().enumerate() {
            m[(i, j)] = x
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or(format!("entry ({i}, {j}) is not a finite number"))?;
        }
    }
    for i in 0..p {
        if m[(i, i)] < 0.0 {
            return Err(format!(
                "the variance of parameter {i} is negative ({:e}): a covariance has a non-negative diagonal",
                m[(i, i)]
            ));
        }
        for j in 0..i {
            let scale = (m[(i, i)] * m[(j, j)]).sqrt().max(f64::MIN_POSITIVE);
            if (m[(i, j)] - m[(j, i)]).abs() > 1e-9 * scale {
                return Err(format!(
                    "entries ({i}, {j}) and ({j}, {i}) differ ({:e} and {:e}): a covariance is symmetric",
                    m[(i, j)],
                    m[(j, i)]
                ));
            }
        }
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::paper000_eq17;
    use crate::{identify, IdentifyOptions, Record};

    /// The JSON of a real identification: the round trip gives the same model and covariance.
    fn written() -> (crate::ModelReport, String) {
        let truth = paper000_eq17();
        let u: Vec<f64> = (0..420)
            .map(|t| if (t / 10) % 3 == 0 { 100.0 } else { -100.0 })
            .collect();
        let y = truth.simulate(&u);
        let rec = Record {
            y: &y,
            u: &u,
            n_estimation: 300,
            sample_time_s: 60.0,
        };
        let r = identify(
            &rec,
            Structure::Arx,
            Orders {
                na: 2,
                nb: 2,
                nk: 6,
                ..Default::default()
            },
            &IdentifyOptions::default(),
        )
        .unwrap();
        let text = serde_json::to_string(&r).unwrap();
        (r, text)
    }

    #[test]
    fn what_identify_writes_reads_back() {
        let (r, text) = written();
        let m = read_model_json(&text, "m.json").unwrap();
        assert_eq!(m.model.a, r.a);
        assert_eq!(m.model.b, r.b);
        assert_eq!(m.model.orders, r.orders);
        let cov = m.covariance.unwrap();
        for (i, row) in r.covariance.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                assert_eq!(cov[(i, j)], *x);
            }
        }
        // Inside a search report, under `best`.
        let wrapped = format!("{{\"best\": {text}, \"candidates\": []}}");
        assert_eq!(read_model_json(&wrapped, "s.json").unwrap().model, m.model);
    }

    #[test]
    fn malformed_files_name_the_key() {
        let (r, text) = written();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let p = r.covariance.len();
        type Mutation = Box<dyn Fn(&mut serde_json::Value)>;
        let cases: Vec<(&str, Mutation)> = vec![
            (
                "covariance",
                Box::new(|v| v["covariance"][0][0] = (-1.0).into()),
            ),
            (
                "covariance",
                Box::new(|v| {
                    v["covariance"][1].as_array_mut().unwrap().pop();
                }),
            ),
            (
                "covariance",
                Box::new(|v| {
                    v["covariance"].as_array_mut().unwrap().pop();
                }),
            ),
            (
                "covariance",
                Box::new(|v| v["covariance"][0][1] = 1.0.into()),
            ),
            ("A", Box::new(|v| v["A"][0] = 2.0.into())),
            (
                "B",
                Box::new(|v| {
                    v["B"].as_array_mut().unwrap().push(1.0.into());
                }),
            ),
            ("orders.nk", Box::new(|v| v["orders"]["nk"] = 100000.into())),
            (
                "sample_time_s",
                Box::new(|v| v["sample_time_s"] = (-60.0).into()),
            ),
            ("structure", Box::new(|v| v["structure"] = "arxx".into())),
        ];
        assert!(p >= 2);
        for (key, mutate) in cases {
            let mut w = v.clone();
            mutate(&mut w);
            let e = read_model_json(&w.to_string(), "m.json").unwrap_err();
            assert_eq!(e.key, key, "{e}");
        }
        // null covariance: a model without one.
        v["covariance"] = serde_json::Value::Null;
        assert!(read_model_json(&v.to_string(), "m.json")
            .unwrap()
            .covariance
            .is_none());
    }
}
