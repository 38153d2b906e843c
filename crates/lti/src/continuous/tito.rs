//! Two-input two-output models: a 2×2 matrix of transfer functions, and the models of paper
//! 001 (San-Millán et al., *Entropy* 2017, 19, 401) built in by name.
//!
//! `y1 = G11 u1 + G12 u2`, `y2 = G21 u1 + G22 u2`, with the paper's names: `u1` the pump
//! (Hz), `u2` the upstream gate opening (mm), `y1 = y_up` the reservoir level and
//! `y2 = y_dwe` the level of the main pool (mm), all deviations around `u10 = 19.5` Hz,
//! `u20 = 35` mm; times in seconds.
//!
//! | name | source | element form |
//! |---|---|---|
//! | `paper001-table1` | eq. (1), Table 1 | `K e^{-tau s}/((1 + T_A s)(1 + T_B s))` |
//! | `paper001-table2` | eq. (2), Table 2 | `K e^{-tau s}/(1 + T s^alpha)`, `G22 = K s^beta e^{-tau s}/(1 + T s^alpha)` |
//! | `paper001-table3-step5` | eq. (2), Table 3 (step 5) | as Table 2 |
//! | `paper001-table3-step6` | eq. (2), Table 3 (step 6) | as Table 2 |
//!
//! Reading the tables (the paper is inconsistent in places; the values are taken as printed):
//!
//! * The delay column is headed `θ_ij` while the equations write `τ_ij`; Table 1's
//!   `T_B = 0` makes `G11`, `G12`, `G21` first order.
//! * Tables 2 and 3 head the exponents `ff_ij` (the `alpha` of the denominator) and
//!   `fi_ij`/`f_ij` (the `beta` of `G22`'s numerator).
//! * Table 2's `G22 = 0.291 s^0.88/(1 + 1.5 s^1.1)` has zero static gain (the `s^0.88`
//!   differentiates), where Table 1's `G22` has gain 0.5: its step response rises and
//!   decays back to zero. Table 3's `G22`s are also high-pass, and step 6's
//!   `1.2 s/(1 + 10 s^0.9)` is even improper (its step response is infinite at `t = tau`).
//! * Eq. (10) prints `G11 G22 - G21 G22` in the numerator; the algebra of eqs. (8)-(9) (and
//!   eq. (11), which multiplies `K12 K21`) gives `G11 G22 - G21 G12`.

use super::sim::{simulate, Excitation, SimOptions};
use super::tf::{FracPoly, Tf};
use super::ModelError;

/// A 2×2 transfer-function matrix.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Tito {
    /// The built-in name, or a description.
    pub name: String,
    /// `g[i][j]` maps input `j+1` to output `i+1`.
    pub g: [[Tf; 2]; 2],
    /// Names of the inputs.
    pub inputs: [String; 2],
    /// Names of the outputs.
    pub outputs: [String; 2],
    /// The parameters of each element when it has the parametric form of [`TitoElement`]
    /// (the built-in models, and file elements given by parameters); `None` for an element
    /// given as an expression. Needed to change or fit named parameters (`K22`, `tau11`, ...).
    pub params: [[Option<TitoElement>; 2]; 2],
}

/// The element form of paper 001's eqs. (1) and (2), which covers both tables:
///
/// ```text
/// G_ij(s) = K s^beta e^{-tau s} / ((1 + T_A s^alpha)(1 + T_B s)),
/// ```
///
/// Table 1 (`alpha = 1`, `beta = 0`; `T_B = 0` for first order), Table 2 and 3 (`T_B = 0`;
/// `beta` only in `G22`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TitoElement {
    /// Gain `K`.
    pub k: f64,
    /// Time constant `T_A` (s^alpha).
    pub t_a: f64,
    /// Second time constant `T_B` (s), 0 for a first-order element.
    pub t_b: f64,
    /// Fractional order `alpha` of the `T_A` factor.
    pub alpha: f64,
    /// Order `beta` of the numerator's `s^beta` (0: none).
    pub beta: f64,
    /// Delay `tau` (s).
    pub tau: f64,
}

/// The parameter names of an element, as used in `K22`, `TA11`, `tau21`, ...: the name
/// followed by the two indices. `T` is accepted for `TA`.
pub const ELEMENT_PARAMETERS: [&str; 6] = ["K", "TA", "TB", "alpha", "beta", "tau"];

impl TitoElement {
    /// The transfer function.
    pub fn tf(&self) -> Result<Tf, ModelError> {
        let num = FracPoly::monomial(self.k, self.beta);
        let a = FracPoly::new(&[(1.0, 0.0), (self.t_a, self.alpha)]);
        let den = if self.t_b != 0.0 {
            a.mul(&FracPoly::new(&[(1.0, 0.0), (self.t_b, 1.0)]))
        } else {
            a
        };
        Tf::new(num, den, self.tau)
    }

    /// The value of a parameter by its name (`K`, `TA` or `T`, `TB`, `alpha`, `beta`, `tau`).
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "K" | "k" => self.k,
            "TA" | "T" | "t_a" | "t" => self.t_a,
            "TB" | "t_b" => self.t_b,
            "alpha" => self.alpha,
            "beta" => self.beta,
            "tau" => self.tau,
            _ => return None,
        })
    }

    /// Sets a parameter by its name; false for an unknown name.
    pub fn set(&mut self, name: &str, v: f64) -> bool {
        let slot = match name {
            "K" | "k" => &mut self.k,
            "TA" | "T" | "t_a" | "t" => &mut self.t_a,
            "TB" | "t_b" => &mut self.t_b,
            "alpha" => &mut self.alpha,
            "beta" => &mut self.beta,
            "tau" => &mut self.tau,
            _ => return false,
        };
        *slot = v;
        true
    }
}

/// A parameter of a TITO model by its full name (`K22`, `TA11`, `T11`, `alpha21`, `tau12`):
/// `(row, column, element parameter)`, indices from 0.
pub fn split_parameter(full: &str) -> Option<(usize, usize, &str)> {
    let f = full.trim();
    if f.len() < 3 || !f.is_char_boundary(f.len() - 2) {
        return None;
    }
    let (name, idx) = f.split_at(f.len() - 2);
    let mut c = idx.chars();
    let i = c.next()?.to_digit(10)? as usize;
    let j = c.next()?.to_digit(10)? as usize;
    if !(1..=2).contains(&i) || !(1..=2).contains(&j) {
        return None;
    }
    let p = TitoElement {
        k: 0.0,
        t_a: 0.0,
        t_b: 0.0,
        alpha: 0.0,
        beta: 0.0,
        tau: 0.0,
    };
    p.get(name)?;
    Some((i - 1, j - 1, name))
}

/// The outputs of a two-input simulation.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TitoSimulation {
    /// Times.
    pub t: Vec<f64>,
    /// `y1`.
    pub y1: Vec<f64>,
    /// `y2`.
    pub y2: Vec<f64>,
    /// Notes of the four element simulations.
    pub notes: Vec<String>,
}

impl Tito {
    /// A model whose four elements are given by their parameters.
    pub fn from_params(name: &str, p: [[TitoElement; 2]; 2]) -> Result<Tito, ModelError> {
        let g = [
            [p[0][0].tf()?, p[0][1].tf()?],
            [p[1][0].tf()?, p[1][1].tf()?],
        ];
        Ok(Tito {
            name: name.to_string(),
            g,
            inputs: ["u1 (pump, Hz)".into(), "u2 (gate opening, mm)".into()],
            outputs: ["y1 = y_up (mm)".into(), "y2 = y_dwe (mm)".into()],
            params: [
                [Some(p[0][0]), Some(p[0][1])],
                [Some(p[1][0]), Some(p[1][1])],
            ],
        })
    }

    /// The value of a named parameter (`K22`, `tau11`, ...; see [`split_parameter`]).
    pub fn parameter(&self, full: &str) -> Result<f64, ModelError> {
        let (i, j, name) = self.locate(full)?;
        Ok(self.params[i][j]
            .as_ref()
            .and_then(|p| p.get(name))
            .expect("located"))
    }

    /// The model with a named parameter changed (the element is rebuilt).
    pub fn with_parameter(&self, full: &str, value: f64) -> Result<Tito, ModelError> {
        let (i, j, name) = self.locate(full)?;
        let mut m = self.clone();
        let p = m.params[i][j].as_mut().expect("located");
        p.set(name, value);
        m.g[i][j] = p.tf()?;
        Ok(m)
    }

    fn locate<'a>(&self, full: &'a str) -> Result<(usize, usize, &'a str), ModelError> {
        let (i, j, name) = split_parameter(full).ok_or_else(|| ModelError::InvalidModel {
            reason: format!(
                "`{full}` is not a parameter name: write the parameter ({}) followed by the element's two indices, e.g. K22, TA11, tau21",
                ELEMENT_PARAMETERS.join(", ")
            ),
        })?;
        if self.params[i][j].is_none() {
            return Err(ModelError::InvalidModel {
                reason: format!(
                    "G{}{} of `{}` is given as an expression, so it has no parameter `{full}`; give it by its parameters (k, t, t_b, alpha, beta, tau)",
                    i + 1,
                    j + 1,
                    self.name
                ),
            });
        }
        Ok((i, j, name))
    }

    /// Simulates `y = G u` from rest for two sampled inputs (zero-order hold) over
    /// `[0, t_end]`.
    pub fn simulate(
        &self,
        u1: &[f64],
        u2: &[f64],
        t_end: f64,
        opts: &SimOptions,
    ) -> Result<TitoSimulation, ModelError> {
        let mut y = [Vec::new(), Vec::new()];
        let mut t = Vec::new();
        let mut notes = Vec::new();
        for (i, yi) in y.iter_mut().enumerate() {
            for (j, u) in [u1, u2].into_iter().enumerate() {
                let r = simulate(&self.g[i][j], Excitation::Input(u), t_end, opts)?;
                if yi.is_empty() {
                    *yi = vec![0.0; r.y.len()];
                }
                for (a, b) in yi.iter_mut().zip(&r.y) {
                    *a += b;
                }
                for n in r.notes {
                    notes.push(format!("G{}{}: {n}", i + 1, j + 1));
                }
                t = r.t;
            }
        }
        let [y1, y2] = y;
        Ok(TitoSimulation { t, y1, y2, notes })
    }

    /// The element `G_ij` by its name `G11`, `G12`, `G21` or `G22` (case-insensitive).
    pub fn element(&self, name: &str) -> Option<&Tf> {
        match name.to_ascii_lowercase().as_str() {
            "g11" => Some(&self.g[0][0]),
            "g12" => Some(&self.g[0][1]),
            "g21" => Some(&self.g[1][0]),
            "g22" => Some(&self.g[1][1]),
            _ => None,
        }
    }
}

/// The names of the built-in models.
pub fn builtin_names() -> &'static [&'static str] {
    &[
        "paper001-table1",
        "paper001-table2",
        "paper001-table3-step5",
        "paper001-table3-step6",
    ]
}

fn el(k: f64, t_a: f64, t_b: f64, alpha: f64, beta: f64, tau: f64) -> TitoElement {
    TitoElement {
        k,
        t_a,
        t_b,
        alpha,
        beta,
        tau,
    }
}

fn fo(k: f64, t: f64, alpha: f64, tau: f64) -> TitoElement {
    el(k, t, 0.0, alpha, 0.0, tau)
}

/// A built-in TITO model by name (see the module documentation).
pub fn builtin(name: &str) -> Result<Tito, ModelError> {
    let p: [[TitoElement; 2]; 2] = match name {
        "paper001-table1" => [
            [fo(2.056, 5.041, 1.0, 1.05), fo(-0.3563, 2.572, 1.0, 0.45)],
            [
                fo(0.8653, 4.798, 1.0, 5.4),
                el(0.5, 1.86, 1.86, 1.0, 0.0, 4.05),
            ],
        ],
        "paper001-table2" => [
            [fo(2.056, 4.0, 0.91, 1.05), fo(-0.3563, 2.7, 1.03, 0.45)],
            [
                fo(0.8653, 3.7, 0.89, 5.4),
                el(0.291, 1.5, 0.0, 1.1, 0.88, 4.05),
            ],
        ],
        "paper001-table3-step5" => [
            [fo(1.9, 14.0, 1.1, 1.05), fo(-0.1, 0.1, 1.7, 0.45)],
            [fo(5.8, 22.0, 1.1, 5.4), el(3.0, 10.0, 0.0, 1.2, 1.2, 4.05)],
        ],
        "paper001-table3-step6" => [
            [fo(4.1, 6.0, 0.9, 1.05), fo(-0.3, 8.0, 0.9, 0.45)],
            [fo(2.0, 2.0, 0.9, 5.4), el(1.2, 10.0, 0.0, 0.9, 1.0, 4.05)],
        ],
        _ => {
            return Err(ModelError::UnknownModel {
                name: name.to_string(),
                available: builtin_names().join(", "),
            })
        }
    };
    Tito::from_params(name, p)
}

/// A TOML model file ([`from_toml_str`]): every key optional to serde, so that a missing
/// one is reported by the reader with the file's words; an unknown one is refused here.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileModel {
    name: Option<String>,
    inputs: Option<[String; 2]>,
    outputs: Option<[String; 2]>,
    g11: Option<toml::Spanned<FileElement>>,
    g12: Option<toml::Spanned<FileElement>>,
    g21: Option<toml::Spanned<FileElement>>,
    g22: Option<toml::Spanned<FileElement>>,
}

/// An element table: an `expression`, or the parameters of [`TitoElement`] (`t` is `T_A`).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileElement {
    expression: Option<toml::Spanned<String>>,
    k: Option<f64>,
    t: Option<f64>,
    t_b: Option<f64>,
    alpha: Option<f64>,
    beta: Option<f64>,
    tau: Option<f64>,
}

/// The 1-based line of the byte offset `at` of `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// The dotted key (`g11.alfa`, `colour`) whose key or value holds the byte offset `at`:
/// serde's errors name the field but not the table it is in, the spans of the parsed
/// document do. Tables are searched before their own span is tried, so the deepest key wins.
fn key_at(table: &toml::de::DeTable<'_>, at: usize, prefix: &str) -> Option<String> {
    for (k, v) in table.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        if let toml::de::DeValue::Table(t) = v.get_ref() {
            if let Some(p) = key_at(t, at, &path) {
                return Some(p);
            }
        }
        if k.span().contains(&at) || v.span().contains(&at) {
            return Some(path);
        }
    }
    None
}

/// A TITO model from the text of a TOML model file; `origin` names the file in errors.
///
/// ```toml
/// name = "lab canal, step 7"         # optional
/// inputs = ["pump (Hz)", "gate (mm)"] # optional
/// outputs = ["y_up (mm)", "y_dwe (mm)"]
/// [g11]                              # by parameters (TitoElement):
/// k = 2.056                          #   K s^beta e^(-tau s)/((1 + t s^alpha)(1 + t_b s))
/// t = 4.0
/// alpha = 0.91                       # default 1; beta, t_b, tau default 0
/// tau = 1.05
/// [g12]
/// expression = "-0.3563/(1+2.7*s^1.03)*exp(-0.45*s)"   # or any model expression
/// [g21]
/// k = 0.8653
/// t = 3.7
/// alpha = 0.89
/// tau = 5.4
/// [g22]
/// k = 0.291
/// t = 1.5
/// alpha = 1.1
/// beta = 0.88
/// tau = 4.05
/// ```
///
/// Every key is checked: an unknown or missing one, a value of the wrong type, an element
/// that mixes `expression` with parameters, is a [`ModelError::InvalidModel`] naming the
/// file, the line and the key, e.g.
/// ``bad.toml, line 4, key `g11.alfa`: unknown field `alfa`, expected one of ...``.
pub fn from_toml_str(text: &str, origin: &str) -> Result<Tito, ModelError> {
    let bad = |reason: String| ModelError::InvalidModel {
        reason: format!("{origin}: {reason}"),
    };
    let at_line = |at: usize, what: &str, reason: String| ModelError::InvalidModel {
        reason: format!("{origin}, line {}, {what}: {reason}", line_of(text, at)),
    };
    let doc: FileModel = toml::from_str(text).map_err(|e| {
        let message = e.message().trim_end().replace('\n', " ");
        let Some(span) = e.span() else {
            return bad(format!("not a model file: {message}"));
        };
        match toml::de::DeTable::parse(text) {
            Err(_) => at_line(span.start, "not valid TOML", message),
            Ok(d) => match key_at(d.get_ref(), span.start, "") {
                Some(key) => at_line(span.start, &format!("key `{key}`"), message),
                None => at_line(span.start, "the top level", message),
            },
        }
    })?;
    let name = doc.name.unwrap_or_else(|| origin.to_string());
    let pair = |p: Option<[String; 2]>, default: [&str; 2]| {
        p.unwrap_or_else(|| default.map(str::to_string))
    };
    let inputs = pair(doc.inputs, ["u1 (pump)", "u2 (gate)"]);
    let outputs = pair(doc.outputs, ["y1 = y_up", "y2 = y_dwe"]);
    let mut g: Vec<Tf> = Vec::new();
    let mut params: Vec<Option<TitoElement>> = Vec::new();
    for (key, e) in [
        ("g11", doc.g11),
        ("g12", doc.g12),
        ("g21", doc.g21),
        ("g22", doc.g22),
    ] {
        let Some(e) = e else {
            return Err(bad(format!(
                "missing table [{key}]; give all four elements g11, g12, g21, g22"
            )));
        };
        let table = e.span().start;
        let e = e.into_inner();
        let given = [e.k, e.t, e.t_b, e.alpha, e.beta, e.tau];
        if let Some(x) = e.expression {
            if given.iter().any(Option::is_some) {
                return Err(at_line(
                    table,
                    &format!("[{key}]"),
                    "gives both `expression` and parameters; give one or the other".into(),
                ));
            }
            let m = super::parse::parse(x.get_ref()).map_err(|err| {
                at_line(
                    x.span().start,
                    &format!("key `{key}.expression`"),
                    err.to_string(),
                )
            })?;
            g.push(m);
            params.push(None);
            continue;
        }
        let need = |v: Option<f64>, k: &str| {
            v.ok_or_else(|| {
                at_line(
                    table,
                    &format!("[{key}]"),
                    format!("missing key `{key}.{k}` (an element is k, t, alpha, beta, tau, t_b, or expression)"),
                )
            })
        };
        let p = TitoElement {
            k: need(e.k, "k")?,
            t_a: need(e.t, "t")?,
            t_b: e.t_b.unwrap_or(0.0),
            alpha: e.alpha.unwrap_or(1.0),
            beta: e.beta.unwrap_or(0.0),
            tau: e.tau.unwrap_or(0.0),
        };
        let m = p
            .tf()
            .map_err(|err| at_line(table, &format!("[{key}]"), err.to_string()))?;
        g.push(m);
        params.push(Some(p));
    }
    let g: [Tf; 4] = g.try_into().expect("four elements");
    let [g11, g12, g21, g22] = g;
    Ok(Tito {
        name,
        g: [[g11, g12], [g21, g22]],
        inputs,
        outputs,
        params: [[params[0], params[1]], [params[2], params[3]]],
    })
}

/// A model by built-in name or TOML file path ([`from_toml_str`]).
pub fn load(name_or_path: &str) -> Result<Tito, ModelError> {
    let t = name_or_path.trim();
    if builtin_names().contains(&t) {
        return builtin(t);
    }
    let path = std::path::Path::new(t);
    if path.exists() {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::InvalidModel {
            reason: format!("{t}: cannot read the model file: {e}"),
        })?;
        return from_toml_str(&text, t);
    }
    if t.ends_with(".toml") || t.contains('/') || t.contains('\\') {
        return Err(ModelError::InvalidModel {
            reason: format!(
                "{t}: no such model file (a model is a built-in name, {}, or a TOML file)",
                builtin_names().join(", ")
            ),
        });
    }
    Err(ModelError::UnknownModel {
        name: t.to_string(),
        available: format!(
            "{} (or the path of a TOML model file with tables g11, g12, g21, g22)",
            builtin_names().join(", ")
        ),
    })
}

/// The model as a TOML model file ([`from_toml_str`] reads it back).
pub fn to_toml_string(m: &Tito) -> String {
    let q = |s: &str| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""));
    let mut out = format!(
        "name = {}\ninputs = [{}, {}]\noutputs = [{}, {}]\n",
        q(&m.name),
        q(&m.inputs[0]),
        q(&m.inputs[1]),
        q(&m.outputs[0]),
        q(&m.outputs[1])
    );
    for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        out.push_str(&format!("\n[g{}{}]\n", i + 1, j + 1));
        match &m.params[i][j] {
            Some(p) => {
                out.push_str(&format!(
                    "k = {:?}\nt = {:?}\nt_b = {:?}\nalpha = {:?}\nbeta = {:?}\ntau = {:?}\n",
                    p.k, p.t_a, p.t_b, p.alpha, p.beta, p.tau
                ));
            }
            None => out.push_str(&format!("expression = {}\n", q(&m.g[i][j].to_expression()))),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::sim::Method;

    #[test]
    fn built_ins_and_superposition() {
        for name in builtin_names() {
            let m = builtin(name).unwrap();
            assert_eq!(m.name, *name);
        }
        assert!(matches!(
            builtin("paper001-table9"),
            Err(ModelError::UnknownModel { .. })
        ));
        let m = builtin("paper001-table2").unwrap();
        assert_eq!(
            m.element("G11").unwrap().to_expression(),
            "(2.056)/(1 + 4*s^0.91)*exp(-1.05*s)"
        );
        let opts = SimOptions {
            dt: 0.05,
            method: Method::Exact,
        };
        let n = 801;
        let u1: Vec<f64> = vec![1.0; n];
        let u2: Vec<f64> = (0..n).map(|k| if k >= 100 { 2.0 } else { 0.0 }).collect();
        let r = m.simulate(&u1, &u2, 40.0, &opts).unwrap();
        // y1 = G11 * step + G12 * (2 step delayed 5 s)
        let s11 = simulate(m.element("g11").unwrap(), Excitation::Step, 40.0, &opts).unwrap();
        let s12 = simulate(m.element("g12").unwrap(), Excitation::Step, 40.0, &opts).unwrap();
        for k in 0..n {
            let e = s11.y[k] + if k >= 100 { 2.0 * s12.y[k - 100] } else { 0.0 };
            assert!((r.y1[k] - e).abs() < 1e-12);
        }
        // Table 1's G11 reaches its gain 2.056; Table 2's G22 returns to zero (zero gain).
        let t1 = builtin("paper001-table1").unwrap();
        let long = SimOptions {
            dt: 1.0,
            method: Method::Exact,
        };
        let y = simulate(&t1.g[0][0], Excitation::Step, 200.0, &long)
            .unwrap()
            .y;
        assert!((y[200] - 2.056).abs() < 1e-9);
        let y = simulate(&m.g[1][1], Excitation::Step, 2000.0, &long)
            .unwrap()
            .y;
        let peak = y.iter().cloned().fold(0.0, f64::max);
        assert!(
            peak > 0.1 && y[2000].abs() < 0.05 * peak,
            "peak {peak}, end {}",
            y[2000]
        );
        // Every built-in simulates.
        for name in builtin_names() {
            let m = builtin(name).unwrap();
            let r = m.simulate(&u1, &u2, 40.0, &opts).unwrap();
            assert!(r.y1.iter().chain(&r.y2).all(|v| v.is_finite()), "{name}");
        }
    }

    #[test]
    fn model_files_round_trip_and_name_their_errors() {
        let m = builtin("paper001-table2").unwrap();
        let text = to_toml_string(&m);
        let back = from_toml_str(&text, "m.toml").unwrap();
        assert_eq!(back.g, m.g);
        assert_eq!(back.params, m.params);
        // Parameters by name: K22 changes G22 only.
        assert_eq!(m.parameter("K22").unwrap(), 0.291);
        assert_eq!(m.parameter("T11").unwrap(), 4.0);
        let c = m.with_parameter("K22", 0.5).unwrap();
        assert_eq!(c.g[1][1].num.terms()[0].coef, 0.5);
        assert_eq!(c.g[0][0], m.g[0][0]);
        assert!(m.parameter("Q22").is_err() && m.parameter("K33").is_err());
        // An expression element; defaults.
        let text = "[g11]\nk = 2\nt = 5\ntau = 1\n[g12]\nexpression = \"-0.3/(1+2*s)*exp(-0.4*s)\"\n[g21]\nk = 1\nt = 1\n[g22]\nk = 0.5\nt = 2\nt_b = 1\n";
        let f = from_toml_str(text, "f.toml").unwrap();
        assert_eq!(f.g[0][0], Tf::fopdt(2.0, 5.0, 1.0).unwrap());
        assert!(f.params[0][1].is_none());
        assert!(f
            .parameter("K12")
            .unwrap_err()
            .to_string()
            .contains("expression"));
        assert_eq!(f.g[1][1], Tf::sopdt(0.5, 2.0, 1.0, 0.0).unwrap());
        for (bad, key) in [
            ("[g11]\nk = 2\n", "g11.t"),
            ("colour = 1\n", "colour"),
            ("[g11]\nk = 2\nt = 1\ngain = 3\n", "g11.gain"),
            ("[g11]\nk = \"x\"\nt = 1\n", "g11.k"),
            (
                "[g11]\nk = 2\nt = 1\n[g12]\nk = 2\nt = 1\n[g21]\nk = 2\nt = 1\n",
                "g22",
            ),
            ("[g11]\nexpression = \"2/(1+s\"\n", "g11.expression"),
            // An order no model has: refused by name, not allocated (it panicked).
            ("[g11]\nk = 2\nt = 1\nalpha = 9.2e18\n", "g11"),
            ("[g11]\nexpression = \"1/(1+s^5000)\"\n", "g11.expression"),
        ] {
            let e = from_toml_str(bad, "bad.toml").unwrap_err().to_string();
            assert!(e.contains("bad.toml") && e.contains(key), "{bad}: {e}");
        }
        // The line of the mistake, from the spans of the file.
        for (bad, key, line) in [
            ("[g11]\nk = 2\nt = 1\nalfa = 0.9\n", "`g11.alfa`", 4),
            ("name = \"x\"\n\n[g21]\nk = \"x\"\n", "`g21.k`", 4),
            ("inputs = [\"pump\"]\n", "`inputs`", 1),
            ("name = 3\n", "`name`", 1),
            (
                "[g11]\nk = 1\nt = 1\n[g12]\nexpression = \"2\"\nk = 1\n",
                "[g12]",
                4,
            ),
            ("[g11]\nk = 1\n[g12]\nk = 1\n", "`g11.t`", 1),
            ("[g11]\nexpression = \"2/(1+s\"\n", "`g11.expression`", 2),
            ("[g11\nk = 1\n", "not valid TOML", 1),
        ] {
            let e = from_toml_str(bad, "bad.toml").unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("bad.toml, line {line}, ")) && e.contains(key),
                "{bad}: {e}"
            );
        }
        assert!(matches!(
            load("nonesuch"),
            Err(ModelError::UnknownModel { .. })
        ));
        assert_eq!(load("paper001-table1").unwrap().name, "paper001-table1");
    }
}
