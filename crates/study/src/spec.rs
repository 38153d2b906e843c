//! The study file: one canal's whole path, from its experiments to a controller checked on
//! the model set.
//!
//! A study is a TOML file. Paths are relative to the study file's folder. Every key is
//! checked before any data are read: an unknown key, a value of the wrong type, a missing
//! required key or an impossible value is a [`StudyError`] naming the study file, its line and
//! the key. The complete reference, with an example, is `crates/cli/STUDY.md` of the
//! canalid sources.
//!
//! ```toml
//! name = "Bocal pool"                     # required
//! description = "three flow regimes"      # optional
//!
//! [[experiment]]                          # one or more
//! name = "nominal"                        # required, unique; the first is the nominal
//! data = "nominal.csv"                    # required, relative to the study file
//! input = "gate_cm"                       # required: the input column, or a list whose
//!                                         # first is the manipulated input and the others
//!                                         # measured disturbances: inputs = ["gate_cm", "offtake"]
//! # reference = "setpoint"                # optional: data under control, two-stage method
//! output = "level"                        # required: the output column
//! time = "time_s"                         # the time column, or `ts = 60` (seconds)
//! operating_point = "Q = 3.5 m3/s"        # optional label
//! flow_m3s = 3.5                          # optional
//! resample = false                        # optional: gapped time stamps onto a grid
//! # time_format = "%d/%m/%Y %H:%M:%S"     # optional: the time column's date format
//!
//! [identify]                              # required: as `canalid identify --search`
//! structures = ["arx", "oe", "armax"]     # or "arx,oe,armax"
//! na = "1..3"                             # an order (2) or a range ("1..3")
//! nb = "1..3"
//! nc = "1..2"                             # nd, nf as in `identify` (defaults nc, na)
//! nk = "3..12"
//! split = 300                             # estimation samples, or a fraction (0.7)
//! detrend = "none"                        # offset (default), initial, mean, linear, none
//! rank_by = "fit"                         # fit (default), aic, mdl
//! max_iterations = 100                    # optional
//!
//! [uncertainty]                           # optional
//! confidence = 0.95                       # eq. (2), the step band, eq. (20)'s ranges
//! samples = 1000                          # parameter vectors of the step band
//! seed = 1
//! set_samples = 20                        # ellipsoid samples per point in the model set
//!
//! [controller]                            # optional: PI by phase margin (paper 001)
//! phase_margin_deg = 60                   # required
//! band = 0.05                             # settling band (default 0.05)
//! wc = [0.0002, 0.004]                    # required: crossover range, rad/s
//! wc_step = 0.0001                        # default (HI - LO)/100
//! robust = true                           # optional: robust PI over the model set
//! gain_margin = 2.0                       # with robust: GM on every member
//! design_pm = [60, 90]                    # with robust (default PM..PM+30)
//! design_pm_step = 5                      # with robust (default 5)
//! modelset_box = false                    # check on eq. (20)'s box, not the identified set
//! ```

use crate::error::StudyError;
use canalid_data::{Detrend, Split};
use canalid_ident::model::MAX_ORDER;
use canalid_ident::search::MAX_CANDIDATES;
use canalid_ident::{
    IdentifyOptions, InitialCondition, PemOptions, RankBy, SearchSpace, Structure,
};
use serde::Serializer;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};

type Result<T> = std::result::Result<T, StudyError>;

/// One experiment of the study.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ExperimentSpec {
    /// Its name (unique in the study).
    pub name: String,
    /// The data file as written in the study.
    pub data_text: String,
    /// The data file, resolved against the study's folder.
    pub data: PathBuf,
    /// Input column (the first of `inputs` when the study gives the list).
    pub input: String,
    /// The `inputs` list as given (empty when the study gives `input`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<String>,
    /// The loop's reference column, for data recorded under control: the input is
    /// projected on it before the search (two-stage method, [`canalid_ident::feedback`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<String>,
    /// Output column.
    pub output: String,
    /// Time column, or...
    pub time: Option<String>,
    /// ... the sample time (s).
    pub ts: Option<f64>,
    /// Free label of the operating point.
    pub operating_point: Option<String>,
    /// Flow of the operating point (m3/s).
    pub flow_m3s: Option<f64>,
    /// Interpolate gapped or non-uniform time stamps.
    pub resample: bool,
    /// The time column's date-time format (strftime), for SCADA exports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_format: Option<String>,
    /// Line of its `[[experiment]]` header.
    pub line: usize,
    /// Line of each key given.
    #[serde(skip)]
    pub key_lines: Vec<(&'static str, usize)>,
}

impl ExperimentSpec {
    /// The line of the key `key` of this experiment (of its header when absent).
    pub fn line_of(&self, key: &str) -> usize {
        self.key_lines
            .iter()
            .find(|(k, _)| *k == key)
            .map_or(self.line, |(_, l)| *l)
    }
}

/// The `[identify]` table: the search over structures, orders and delays (as `canalid
/// identify --search`), and the preparation of the data.
///
/// It serialises as the study gave it, with its defaults: `structures` as the list
/// `"arx,armax"`, each order as `"LO..HI"` (null when absent), `split`, `detrend` and
/// `rank_by` by their names.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IdentifySpec {
    /// The structures to try, without repetition.
    #[serde(serialize_with = "structure_list")]
    pub structures: Vec<Structure>,
    /// Order of A, as given.
    #[serde(serialize_with = "order_text")]
    pub na: Option<RangeInclusive<usize>>,
    /// Number of B coefficients, as given.
    #[serde(serialize_with = "order_text")]
    pub nb: Option<RangeInclusive<usize>>,
    /// Order of C, as given.
    #[serde(serialize_with = "order_text")]
    pub nc: Option<RangeInclusive<usize>>,
    /// Order of D, as given.
    #[serde(serialize_with = "order_text")]
    pub nd: Option<RangeInclusive<usize>>,
    /// Order of F, as given.
    #[serde(serialize_with = "order_text")]
    pub nf: Option<RangeInclusive<usize>>,
    /// Delay in samples, as given.
    #[serde(serialize_with = "order_text")]
    pub nk: Option<RangeInclusive<usize>>,
    /// The grid searched: the orders above with the defaults of `identify` (OE and BJ take
    /// `nf` from `na`, BJ `nd` from `nc`) and `0..=0` for the orders no structure uses.
    #[serde(skip)]
    pub space: SearchSpace,
    /// Estimation part; the rest validates.
    #[serde(serialize_with = "display")]
    pub split: Split,
    /// How the operating point is removed (on the estimation part).
    #[serde(serialize_with = "display")]
    pub detrend: Detrend,
    /// The criterion that picks the model.
    #[serde(serialize_with = "rank_name")]
    pub rank_by: RankBy,
    /// Iteration limit of the prediction-error method.
    pub max_iterations: usize,
}

impl IdentifySpec {
    /// The options of each estimate: the defaults of `canalid identify` (initial state
    /// estimated with the parameters, validation FIT carried on from the record start, only
    /// admissible models chosen, 1-step prediction, 25 lags of residual tests) with this
    /// iteration limit.
    pub fn options(&self) -> IdentifyOptions {
        IdentifyOptions {
            pem: PemOptions {
                max_iterations: self.max_iterations,
                initial_condition: InitialCondition::Estimate,
                estimate_offset: self.detrend.estimates_offset(),
                ..Default::default()
            },
            initial_condition: InitialCondition::Carry,
            prediction_horizon: 1,
            max_lag: 25,
            allow_unstable: false,
            separate_validation: false,
            allow_free_response: false,
        }
    }

    /// The structures as the comma-separated list of `identify --structure`.
    pub fn structure_list(&self) -> String {
        join_structures(&self.structures)
    }

    /// The name of the ranking as the study and `identify --rank-by` give it.
    pub fn rank_by_name(&self) -> &'static str {
        rank_by_key(self.rank_by)
    }
}

fn join_structures(s: &[Structure]) -> String {
    s.iter().map(|s| s.name()).collect::<Vec<_>>().join(",")
}

/// `fit`, `aic` or `mdl`.
fn rank_by_key(r: RankBy) -> &'static str {
    match r {
        RankBy::FitValidation => "fit",
        RankBy::Aic => "aic",
        RankBy::Aicc => "aicc",
        RankBy::Mdl => "mdl",
    }
}

/// `LO..HI`.
pub(crate) fn range_text(r: &RangeInclusive<usize>) -> String {
    format!("{}..{}", r.start(), r.end())
}

fn structure_list<S: Serializer>(v: &[Structure], s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(&join_structures(v))
}

fn order_text<S: Serializer>(
    v: &Option<RangeInclusive<usize>>,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    match v {
        Some(r) => s.serialize_str(&range_text(r)),
        None => s.serialize_none(),
    }
}

fn display<S: Serializer, T: std::fmt::Display>(
    v: &T,
    s: S,
) -> std::result::Result<S::Ok, S::Error> {
    s.collect_str(v)
}

fn rank_name<S: Serializer>(v: &RankBy, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(rank_by_key(*v))
}

/// The `[uncertainty]` table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct UncertaintySpec {
    /// Probability of the ellipsoid of eq. (2), of the step band and of eq. (20)'s intervals.
    pub confidence: f64,
    /// Parameter vectors drawn for the step band.
    pub samples: usize,
    /// Seed of the sampling.
    pub seed: u64,
    /// Samples of each operating point's ellipsoid in the model set on which the
    /// controllers are checked and the robust PI tuned (`set_samples`, default 20; 0: the
    /// identified models only).
    pub set_samples: usize,
}

/// The `[controller]` table: PI by the phase-margin condition, optionally robust.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ControllerSpec {
    /// Phase margin (degrees): asked of the nominal plant, and with `robust` of every member.
    pub phase_margin_deg: f64,
    /// Settling band (fraction of the step).
    pub band: f64,
    /// The grid of crossovers (rad/s), zero excluded.
    #[serde(skip)]
    pub wcs: Vec<f64>,
    /// `[LO, HI]` of the grid as written.
    pub wc: [f64; 2],
    /// Its step.
    pub wc_step: f64,
    /// Robust tuning over the model set.
    pub robust: bool,
    /// With `robust`: gain margin on every member.
    pub gain_margin: Option<f64>,
    /// With `robust`: the design phase margins asked of the nominal plant.
    #[serde(skip)]
    pub design_pms_deg: Vec<f64>,
    /// `[LO, HI]` of the design phase margins.
    pub design_pm: [f64; 2],
    /// Their step.
    pub design_pm_step: f64,
    /// Check and tune on the box of eq. (20)'s ranges (centre and corners of
    /// `K e^(-tau s)/((T1 s+1)(T2 s+1))`) instead of the identified models and their
    /// ellipsoid samples (`modelset_box`, default false).
    pub modelset_box: bool,
}

/// A parsed and checked study.
#[derive(Clone, Debug)]
pub struct Study {
    /// The study file as given.
    pub file: PathBuf,
    /// Its name.
    pub name: String,
    /// Optional description.
    pub description: Option<String>,
    /// The experiments; the first is the nominal one.
    pub experiments: Vec<ExperimentSpec>,
    /// The search.
    pub identify: IdentifySpec,
    /// The uncertainty settings.
    pub uncertainty: UncertaintySpec,
    /// The controller, if asked for.
    pub controller: Option<ControllerSpec>,
    /// The closed-loop step on a virtual canal, if asked for (`[closed_loop]`).
    pub closed_loop: Option<ClosedLoopSpec>,
}

/// `[closed_loop]`: run a test on a virtual (Saint-Venant) canal with the controllers canalid
/// recommends for it ([`crate::closed_loop_step`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ClosedLoopSpec {
    /// Built-in scenario (`asce1`, `asce2`).
    pub scenario: String,
    /// Built-in test (`scheduled`, `unscheduled`).
    pub test: String,
    /// How the controllers are tuned: `identified` (default) or `idz`.
    pub tune: String,
    /// Controller sample time, seconds (default 60).
    pub ts_s: f64,
    /// Line of the table, for messages.
    pub line: usize,
}

impl Study {
    /// Reads and checks the study `file` (no data file is read: [`Study::run`] reads them
    /// first, before the long work).
    ///
    /// Errors: [`StudyError::Read`], [`StudyError::Toml`], [`StudyError::Invalid`].
    pub fn from_toml(file: impl AsRef<Path>) -> Result<Study> {
        let file = file.as_ref();
        let text = std::fs::read_to_string(file).map_err(|source| StudyError::Read {
            file: file.display().to_string(),
            source,
        })?;
        Study::parse(&text, file)
    }

    /// Parses the study `text` of the file `file` (whose folder resolves the data paths;
    /// the file itself is not read).
    ///
    /// Errors: [`StudyError::Toml`], [`StudyError::Invalid`].
    pub fn parse(text: &str, file: impl AsRef<Path>) -> Result<Study> {
        parse(text, file.as_ref())
    }
}

/// The source text and name, for line numbers in messages.
struct Source<'a> {
    file: &'a str,
    text: &'a str,
}

impl Source<'_> {
    fn line(&self, span: std::ops::Range<usize>) -> usize {
        let end = span.start.min(self.text.len());
        self.text[..end].matches('\n').count() + 1
    }

    fn err(&self, span: std::ops::Range<usize>, what: &str, msg: impl AsRef<str>) -> StudyError {
        StudyError::Invalid {
            file: self.file.to_string(),
            line: self.line(span),
            at: what.to_string(),
            message: msg.as_ref().to_string(),
        }
    }
}

fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

fn show(v: &DeValue<'_>) -> String {
    match v {
        DeValue::String(s) => format!("\"{s}\""),
        DeValue::Integer(i) => i.to_string(),
        DeValue::Float(f) => f.to_string(),
        DeValue::Boolean(b) => b.to_string(),
        DeValue::Datetime(d) => d.to_string(),
        DeValue::Array(_) => "[...]".into(),
        DeValue::Table(_) => "{...}".into(),
    }
}

fn int_of(v: &DeValue<'_>) -> Option<i64> {
    match v {
        DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix()).ok(),
        _ => None,
    }
}

fn float_of(v: &DeValue<'_>) -> Option<f64> {
    match v {
        DeValue::Float(f) => f.as_str().parse().ok(),
        DeValue::Integer(_) => int_of(v).map(|i| i as f64),
        _ => None,
    }
}

/// One table of the study, read key by key; [`Table::finish`] rejects the keys nobody asked
/// for.
struct Table<'a, 'i> {
    src: &'a Source<'a>,
    table: &'a DeTable<'i>,
    /// `[identify]`, `[[experiment]] 2`, or `the top level`.
    path: String,
    span: std::ops::Range<usize>,
    known: Vec<&'static str>,
}

type Value<'a, 'i> = &'a toml::Spanned<DeValue<'i>>;

impl<'a, 'i> Table<'a, 'i> {
    fn new(
        src: &'a Source<'a>,
        table: &'a DeTable<'i>,
        path: String,
        span: std::ops::Range<usize>,
    ) -> Self {
        Table {
            src,
            table,
            path,
            span,
            known: Vec::new(),
        }
    }

    fn what(&self, key: &str) -> String {
        format!("{} key `{key}`", self.path)
    }

    fn get(&mut self, key: &'static str) -> Option<Value<'a, 'i>> {
        self.known.push(key);
        self.table.get(key)
    }

    fn required(&mut self, key: &'static str, example: &str) -> Result<Value<'a, 'i>> {
        self.get(key).ok_or_else(|| {
            self.src.err(
                self.span.clone(),
                &self.path,
                format!("the key `{key}` is missing; add e.g. `{key} = {example}`"),
            )
        })
    }

    fn wrong(&self, key: &str, v: Value<'_, '_>, expected: &str) -> StudyError {
        self.src.err(
            v.span(),
            &self.what(key),
            format!(
                "expected {expected}, found {} ({})",
                type_name(v.get_ref()),
                show(v.get_ref())
            ),
        )
    }

    fn bad(&self, key: &str, v: Value<'_, '_>, msg: impl AsRef<str>) -> StudyError {
        self.src.err(
            v.span(),
            &format!("{} `{key} = {}`", self.path, show(v.get_ref())),
            msg,
        )
    }

    /// [`Table::bad`] at the value of `key`, or at the table when it is absent.
    fn bad_at(&self, key: &str, msg: impl AsRef<str>) -> StudyError {
        match self.table.get(key) {
            Some(v) => self.bad(key, v, msg),
            None => self.src.err(self.span.clone(), &self.what(key), msg),
        }
    }

    fn string(&mut self, key: &'static str) -> Result<Option<String>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => match v.get_ref() {
                DeValue::String(s) if !s.trim().is_empty() => Ok(Some(s.to_string())),
                DeValue::String(_) => Err(self.bad(key, v, "must not be empty")),
                _ => Err(self.wrong(key, v, "a string")),
            },
        }
    }

    fn required_string(&mut self, key: &'static str, example: &str) -> Result<String> {
        self.required(key, example)?;
        Ok(self.string(key)?.unwrap_or_default())
    }

    /// A non-empty list of non-empty strings.
    fn strings(&mut self, key: &'static str) -> Result<Option<Vec<String>>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let DeValue::Array(a) = v.get_ref() else {
            return Err(self.wrong(key, v, "a list of column names, e.g. [\"gate_cm\"]"));
        };
        let mut out = Vec::new();
        for item in a {
            match item.get_ref() {
                DeValue::String(s) if !s.trim().is_empty() => out.push(s.to_string()),
                _ => return Err(self.wrong(key, v, "a list of column names, e.g. [\"gate_cm\"]")),
            }
        }
        if out.is_empty() {
            return Err(self.bad(key, v, "must name at least one column"));
        }
        Ok(Some(out))
    }

    fn boolean(&mut self, key: &'static str) -> Result<Option<bool>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => match v.get_ref() {
                DeValue::Boolean(b) => Ok(Some(*b)),
                _ => Err(self.wrong(key, v, "true or false")),
            },
        }
    }

    /// A number; `check` returns why it is out of range.
    fn number(
        &mut self,
        key: &'static str,
        check: impl Fn(f64) -> Option<&'static str>,
    ) -> Result<Option<f64>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => {
                let x = float_of(v.get_ref()).ok_or_else(|| self.wrong(key, v, "a number"))?;
                match check(x) {
                    None => Ok(Some(x)),
                    Some(why) => Err(self.bad(key, v, why)),
                }
            }
        }
    }

    fn count(&mut self, key: &'static str, min: i64, max: i64) -> Result<Option<i64>> {
        match self.get(key) {
            None => Ok(None),
            Some(v) => {
                let x = int_of(v.get_ref()).ok_or_else(|| self.wrong(key, v, "a whole number"))?;
                if x < min || x > max {
                    return Err(self.bad(
                        key,
                        v,
                        format!("give a whole number from {min} to {max}"),
                    ));
                }
                Ok(Some(x))
            }
        }
    }

    /// A `[LO, HI]` pair of numbers, or the string `"LO..HI"`.
    fn interval(&mut self, key: &'static str) -> Result<Option<[f64; 2]>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let expected = "a range [LO, HI] or \"LO..HI\"";
        let pair = match v.get_ref() {
            DeValue::Array(a) if a.len() == 2 => {
                let lo = float_of(a[0].get_ref());
                let hi = float_of(a[1].get_ref());
                lo.zip(hi).map(|(l, h)| [l, h])
            }
            DeValue::String(s) => s
                .split_once("..")
                .and_then(|(l, h)| Some([l.trim().parse().ok()?, h.trim().parse().ok()?])),
            _ => None,
        };
        let p = pair.ok_or_else(|| self.wrong(key, v, expected))?;
        if !(p[0].is_finite() && p[1].is_finite() && p[0] <= p[1]) {
            return Err(self.bad(key, v, "need finite LO <= HI"));
        }
        Ok(Some(p))
    }

    /// An order (`2`) or a range of orders (`"1..3"`), as `identify --search` takes them.
    fn order(&mut self, key: &'static str) -> Result<Option<(RangeInclusive<usize>, String)>> {
        let Some(v) = self.get(key) else {
            return Ok(None);
        };
        let help = format!(
            "orders are whole numbers from 0 to {MAX_ORDER}: give `{key} = 2` or a range `{key} = \"1..3\"`"
        );
        let num = |s: &str| -> Option<usize> {
            s.trim().parse::<usize>().ok().filter(|n| *n <= MAX_ORDER)
        };
        let range = match v.get_ref() {
            DeValue::Integer(_) => int_of(v.get_ref())
                .and_then(|i| usize::try_from(i).ok())
                .filter(|n| *n <= MAX_ORDER)
                .map(|n| n..=n),
            DeValue::String(s) => match s.split_once("..") {
                Some((lo, hi)) => {
                    let hi = hi.strip_prefix('=').unwrap_or(hi);
                    num(lo).zip(num(hi)).map(|(l, h)| l..=h)
                }
                None => num(s).map(|n| n..=n),
            },
            _ => return Err(self.wrong(key, v, "an order (2) or a range (\"1..3\")")),
        };
        let r = range.ok_or_else(|| self.bad(key, v, &help))?;
        if r.start() > r.end() {
            return Err(self.bad(key, v, "the range is empty (LO > HI)"));
        }
        let text = format!("{}..{}", r.start(), r.end());
        Ok(Some((r, text)))
    }

    fn subtable(&mut self, key: &'static str) -> Result<Option<Table<'a, 'i>>> {
        let src = self.src;
        match self.get(key) {
            None => Ok(None),
            Some(v) => match v.get_ref() {
                DeValue::Table(t) => Ok(Some(Table::new(src, t, format!("[{key}]"), v.span()))),
                _ => Err(self.wrong(key, v, &format!("a table `[{key}]`"))),
            },
        }
    }

    /// Rejects the keys that are not in `keys` (the table's whole vocabulary), before any
    /// value is read: a misspelt key is named as such rather than reported missing.
    fn only(&mut self, keys: &[&'static str]) -> Result<()> {
        self.known = keys.to_vec();
        self.unknown()?;
        self.known.clear();
        Ok(())
    }

    fn unknown(&self) -> Result<()> {
        for (k, v) in self.table.iter() {
            let name: &str = k.get_ref();
            if !self.known.contains(&name) {
                let close = self
                    .known
                    .iter()
                    .filter(|c| edit_distance(c, name) <= 2)
                    .min_by_key(|c| edit_distance(c, name));
                return Err(self.src.err(
                    k.span(),
                    &self.path,
                    format!(
                        "unknown key `{name}`{}{}; the keys here are {}",
                        match v.get_ref() {
                            DeValue::Table(_) => " (a table)",
                            _ => "",
                        },
                        close
                            .map(|c| format!(" (did you mean `{c}`?)"))
                            .unwrap_or_default(),
                        self.known.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The keys nobody asked for are errors (a safety net behind [`Table::only`]).
    fn finish(self) -> Result<()> {
        self.unknown()
    }
}

/// Levenshtein distance, for the suggestion of a misspelt key.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Parses the study text of `file` (whose folder resolves the data paths).
fn parse(text: &str, file: &Path) -> Result<Study> {
    let shown = file.display().to_string();
    let doc = DeTable::parse(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        StudyError::Toml {
            file: shown.clone(),
            line,
            message: e.message().to_string(),
        }
    })?;
    let src = Source { file: &shown, text };
    let mut top = Table::new(&src, doc.get_ref(), "the top level".into(), 0..0);
    top.only(&[
        "name",
        "description",
        "experiment",
        "identify",
        "uncertainty",
        "controller",
        "closed_loop",
    ])?;
    let name = top.required_string("name", "\"Bocal pool\"")?;
    let description = top.string("description")?;
    // Data paths are relative to the study's folder (none: the current folder).
    let dir = file.parent().filter(|p| !p.as_os_str().is_empty());

    let experiments = match top.get("experiment") {
        None => {
            return Err(src.err(
                0..0,
                "the top level",
                "no `[[experiment]]`: give at least one, with name, data, input, output and time (or ts)",
            ))
        }
        Some(v) => match v.get_ref() {
            DeValue::Array(items) if !items.is_empty() => {
                let mut out: Vec<ExperimentSpec> = Vec::new();
                for (i, item) in items.iter().enumerate() {
                    let DeValue::Table(t) = item.get_ref() else {
                        return Err(top.wrong("experiment", item, "a table `[[experiment]]`"));
                    };
                    let e = experiment(&src, t, item.span(), i + 1, dir)?;
                    if let Some(prev) = out.iter().find(|p| p.name == e.name) {
                        return Err(src.err(
                            item.span(),
                            &format!("[[experiment]] {}", i + 1),
                            format!(
                                "the name `{}` is already used by the experiment of line {}; give every experiment its own name",
                                e.name, prev.line
                            ),
                        ));
                    }
                    out.push(e);
                }
                out
            }
            _ => {
                return Err(top.wrong(
                    "experiment",
                    v,
                    "one or more tables `[[experiment]]` (double brackets)",
                ))
            }
        },
    };

    let identify = match top.subtable("identify")? {
        Some(t) => identify(t)?,
        None => {
            return Err(src.err(
                0..0,
                "the top level",
                "no `[identify]` table: give at least structures, nb and nk (and na, nc as the structures need)",
            ))
        }
    };
    let uncertainty = match top.subtable("uncertainty")? {
        Some(mut t) => {
            t.only(&["confidence", "samples", "seed", "set_samples"])?;
            let confidence = t
                .number("confidence", |p| {
                    (!(p > 0.0 && p < 1.0))
                        .then_some("a probability strictly between 0 and 1, e.g. 0.95")
                })?
                .unwrap_or(0.95);
            let samples = t.count("samples", 20, 100_000)?.unwrap_or(1000) as usize;
            let seed = t.count("seed", 0, i64::MAX)?.unwrap_or(1) as u64;
            let set_samples = t.count("set_samples", 0, 5000)?.unwrap_or(20) as usize;
            t.finish()?;
            UncertaintySpec {
                confidence,
                samples,
                seed,
                set_samples,
            }
        }
        None => UncertaintySpec {
            confidence: 0.95,
            samples: 1000,
            seed: 1,
            set_samples: 20,
        },
    };
    let controller = match top.subtable("controller")? {
        Some(t) => Some(controller(
            t,
            experiments.len() * (1 + uncertainty.set_samples),
        )?),
        None => None,
    };
    let closed_loop = match top.subtable("closed_loop")? {
        Some(t) => Some(closed_loop(&src, t)?),
        None => None,
    };
    top.finish()?;
    Ok(Study {
        closed_loop,
        file: file.to_path_buf(),
        name,
        description,
        experiments,
        identify,
        uncertainty,
        controller,
    })
}

fn experiment(
    src: &Source<'_>,
    t: &DeTable<'_>,
    span: std::ops::Range<usize>,
    index: usize,
    dir: Option<&Path>,
) -> Result<ExperimentSpec> {
    let line = src.line(span.clone());
    const KEYS: [&str; 12] = [
        "name",
        "data",
        "input",
        "inputs",
        "reference",
        "output",
        "time",
        "ts",
        "operating_point",
        "flow_m3s",
        "resample",
        "time_format",
    ];
    let mut t = Table::new(src, t, format!("[[experiment]] {index}"), span);
    t.only(&KEYS)?;
    // Errors found later, in the data file, point at the key's own line.
    let key_lines = KEYS
        .iter()
        .filter_map(|k| {
            t.table
                .get_key_value(*k)
                .map(|(key, _)| (*k, src.line(key.span())))
        })
        .collect();
    let name = t.required_string("name", "\"nominal\"")?;
    if name.contains(['/', '\\']) || name.trim() != name {
        return Err(t.bad_at(
            "name",
            "names the report's figures: no slashes, no leading or trailing spaces",
        ));
    }
    t.path = format!("[[experiment]] `{name}`");
    let data_text = t.required_string("data", "\"nominal.csv\"")?;
    let inputs = t.strings("inputs")?.unwrap_or_default();
    let input = match (t.table.contains_key("input"), inputs.first()) {
        (true, Some(_)) => {
            return Err(t.bad_at(
                "inputs",
                "give either `input` (one column) or `inputs` (a list), not both",
            ))
        }
        (false, Some(first)) => first.clone(),
        _ => t.required_string("input", "\"gate_cm\"")?,
    };
    for (i, name) in inputs.iter().enumerate() {
        if inputs[..i].contains(name) {
            return Err(t.bad_at("inputs", format!("`{name}` is listed twice")));
        }
    }
    let output = t.required_string("output", "\"level\"")?;
    if inputs.iter().skip(1).any(|i| *i == output) {
        return Err(t.bad_at(
            "inputs",
            "the output is also listed as an input; a model needs the output apart",
        ));
    }
    let reference = t.string("reference")?;
    if reference
        .as_ref()
        .is_some_and(|r| *r == input || *r == output || inputs.contains(r))
    {
        return Err(t.bad_at(
            "reference",
            "the reference must be a column other than the input and the output",
        ));
    }
    if input == output {
        return Err(t.bad_at(
            "output",
            "the input and the output are the same column; a model needs two channels",
        ));
    }
    let time = t.string("time")?;
    let ts = t.number("ts", |x| {
        (!(x.is_finite() && x > 0.0))
            .then_some("the sample time must be a positive number of seconds")
    })?;
    match (&time, ts) {
        (Some(_), Some(_)) => {
            return Err(t.bad_at(
                "ts",
                "give either `time` (the time column) or `ts` (the sample time), not both",
            ));
        }
        (None, None) => {
            return Err(src.err(
                t.span.clone(),
                &t.path,
                "give the time column (`time = \"time_s\"`) or the sample time (`ts = 60`)",
            ))
        }
        _ => {}
    }
    let operating_point = t.string("operating_point")?;
    let flow_m3s = t.number("flow_m3s", |x| {
        (!x.is_finite()).then_some("a finite number of m3/s")
    })?;
    let resample = t.boolean("resample")?.unwrap_or(false);
    let time_format = t.string("time_format")?;
    if time_format.is_some() && time.is_none() {
        return Err(t.bad_at(
            "time_format",
            "a time format reads the time column: give `time` too",
        ));
    }
    t.finish()?;
    let data = match dir {
        Some(d) => d.join(&data_text),
        None => PathBuf::from(&data_text),
    };
    Ok(ExperimentSpec {
        name,
        data_text,
        data,
        input,
        inputs,
        reference,
        output,
        time,
        ts,
        operating_point,
        flow_m3s,
        resample,
        time_format,
        line,
        key_lines,
    })
}

fn identify(mut t: Table<'_, '_>) -> Result<IdentifySpec> {
    t.only(&[
        "structures",
        "na",
        "nb",
        "nc",
        "nd",
        "nf",
        "nk",
        "split",
        "detrend",
        "rank_by",
        "max_iterations",
    ])?;
    let v = t.required("structures", "[\"arx\", \"oe\", \"armax\"]")?;
    let names: Vec<String> = match v.get_ref() {
        DeValue::String(s) => s.split(',').map(|x| x.trim().to_string()).collect(),
        DeValue::Array(a) => {
            let mut out = Vec::new();
            for x in a.iter() {
                match x.get_ref() {
                    DeValue::String(s) => out.push(s.trim().to_string()),
                    _ => return Err(t.wrong("structures", x, "structure names (strings)")),
                }
            }
            out
        }
        _ => {
            return Err(t.wrong(
                "structures",
                v,
                "a list of structures, e.g. [\"arx\", \"armax\"]",
            ))
        }
    };
    let mut structures: Vec<Structure> = Vec::new();
    for n in &names {
        let s: Structure = n.parse().map_err(|e: String| t.bad("structures", v, e))?;
        if !structures.contains(&s) {
            structures.push(s);
        }
    }
    if structures.is_empty() {
        return Err(t.bad("structures", v, "give at least one structure"));
    }
    let list = structures
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(",");
    let na = t.order("na")?;
    let nb = t.order("nb")?;
    let nc = t.order("nc")?;
    let nd = t.order("nd")?;
    let nf = t.order("nf")?;
    let nk = t.order("nk")?;
    // The same defaults as `identify`: OE and BJ take nf from na, BJ nd from nc.
    let nf_eff = nf.clone().or_else(|| na.clone());
    let nd_eff = nd.clone().or_else(|| nc.clone());
    let uses = |i: usize| structures.iter().any(|s| s.uses()[i]);
    let need = |key: &str, r: &Option<(RangeInclusive<usize>, String)>, used: bool| {
        if used && r.is_none() {
            Err(t.src.err(
                t.span.clone(),
                &t.path,
                format!("the key `{key}` is required for the structures {list}; add e.g. `{key} = \"1..3\"`"),
            ))
        } else {
            Ok(())
        }
    };
    need("na", &na, uses(0))?;
    need("nb", &nb, true)?;
    need("nc", &nc, uses(2))?;
    need("nd (or nc)", &nd_eff, uses(3))?;
    need("nf (or na)", &nf_eff, uses(4))?;
    need("nk", &nk, true)?;
    let range = |r: &Option<(RangeInclusive<usize>, String)>, used: bool| match (r, used) {
        (Some((r, _)), true) => r.clone(),
        _ => 0..=0,
    };
    let space = SearchSpace {
        structures: structures.clone(),
        na: range(&na, uses(0)),
        nb: range(&nb, true),
        nc: range(&nc, uses(2)),
        nd: range(&nd_eff, uses(3)),
        nf: range(&nf_eff, uses(4)),
        nk: range(&nk, true),
    };
    let bound = space.size_bound();
    if bound > MAX_CANDIDATES as u128 {
        return Err(t.src.err(
            t.span.clone(),
            &t.path,
            format!("the order ranges give up to {bound} candidates, more than the {MAX_CANDIDATES} a search takes; narrow them"),
        ));
    }
    if space.candidates().is_empty() {
        return Err(t.src.err(
            t.span.clone(),
            &t.path,
            "the order ranges give no valid model (check nb >= 1 and, for ARMAX, nc >= 1)",
        ));
    }
    let split = match t.get("split") {
        None => Split::Fraction(0.7),
        Some(v) => {
            let text = match v.get_ref() {
                DeValue::String(s) => s.to_string(),
                DeValue::Integer(i) => i.to_string(),
                DeValue::Float(f) => f.to_string(),
                _ => return Err(t.wrong("split", v, "a sample count (300) or a fraction (0.7)")),
            };
            text.parse::<Split>()
                .map_err(|e| t.bad("split", v, e.to_string()))?
        }
    };
    let choice = |t: &mut Table<'_, '_>, key: &'static str, allowed: &[&str], default: &str| match t
        .get(key)
    {
        None => Ok(default.to_string()),
        Some(v) => match v.get_ref() {
            DeValue::String(s) if allowed.contains(&s.as_ref()) => Ok(s.to_string()),
            DeValue::String(_) => {
                Err(t.bad(key, v, format!("choose one of {}", allowed.join(", "))))
            }
            _ => Err(t.wrong(key, v, &format!("one of {}", allowed.join(", ")))),
        },
    };
    let detrend: Detrend = choice(
        &mut t,
        "detrend",
        &["offset", "initial", "mean", "linear", "none"],
        "offset",
    )?
    .parse()
    .unwrap_or_default();
    let rank_by = match choice(&mut t, "rank_by", &["fit", "aic", "aicc", "mdl"], "fit")?.as_str() {
        "aic" => RankBy::Aic,
        "aicc" => RankBy::Aicc,
        "mdl" => RankBy::Mdl,
        _ => RankBy::FitValidation,
    };
    let max_iterations = t.count("max_iterations", 1, 100_000)?.unwrap_or(100) as usize;
    t.finish()?;
    let given = |r: Option<(RangeInclusive<usize>, String)>| r.map(|(r, _)| r);
    Ok(IdentifySpec {
        structures,
        na: given(na),
        nb: given(nb),
        nc: given(nc),
        nd: given(nd),
        nf: given(nf),
        nk: given(nk),
        space,
        split,
        detrend,
        rank_by,
        max_iterations,
    })
}

fn closed_loop(src: &Source<'_>, mut t: Table<'_, '_>) -> Result<ClosedLoopSpec> {
    t.only(&["scenario", "test", "tune", "ts_s"])?;
    let line = src.line(t.span.clone());
    let scenario = t.required_string("scenario", "\"asce2\"")?;
    if !matches!(scenario.as_str(), "asce1" | "asce2") {
        return Err(t.bad_at(
            "scenario",
            format!("`{scenario}`: the closed-loop step runs the ASCE test canals, \"asce1\" or \"asce2\""),
        ));
    }
    let test = t.required_string("test", "\"unscheduled\"")?;
    if !crate::canal_loop::BUILTIN_TESTS.contains(&test.as_str()) {
        return Err(t.bad_at(
            "test",
            format!("`{test}`: give \"scheduled\" or \"unscheduled\""),
        ));
    }
    let tune = t.string("tune")?.unwrap_or_else(|| "identified".into());
    if !matches!(tune.as_str(), "identified" | "idz") {
        return Err(t.bad_at("tune", format!("`{tune}`: give \"identified\" or \"idz\"")));
    }
    let ts_s = t
        .number("ts_s", |x| {
            (!(x > 0.0 && x <= 3600.0)).then_some("a sample time from 0 to 3600 s")
        })?
        .unwrap_or(60.0);
    t.finish()?;
    Ok(ClosedLoopSpec {
        scenario,
        test,
        tune,
        ts_s,
        line,
    })
}

/// `[controller]`; `identified_members` is the size of the identified set (every
/// experiment's model and its `set_samples` ellipsoid samples), for the limit of the robust
/// tuning's work.
fn controller(mut t: Table<'_, '_>, identified_members: usize) -> Result<ControllerSpec> {
    t.only(&[
        "phase_margin_deg",
        "band",
        "wc",
        "wc_step",
        "robust",
        "gain_margin",
        "design_pm",
        "design_pm_step",
        "modelset_box",
    ])?;
    t.required("phase_margin_deg", "60")?;
    let phase_margin_deg = t
        .number("phase_margin_deg", |x| {
            (!(x > 0.0 && x < 180.0)).then_some("between 0 and 180 degrees")
        })?
        .unwrap_or(60.0);
    let band = t
        .number("band", |x| {
            (!(x > 0.0 && x < 1.0)).then_some("a fraction of the step size in (0, 1), e.g. 0.05")
        })?
        .unwrap_or(0.05);
    t.required("wc", "[0.0002, 0.004]")?;
    let wc = t.interval("wc")?.unwrap_or([0.0, 0.0]);
    if !(wc[0] >= 0.0 && wc[1] > wc[0]) {
        return Err(t.bad_at("wc", "need 0 <= LO < HI (rad/s)"));
    }
    let wc_step = t
        .number("wc_step", |x| {
            (!(x.is_finite() && x > 0.0)).then_some("a positive number of rad/s")
        })?
        .unwrap_or((wc[1] - wc[0]) / 100.0);
    let count = ((wc[1] - wc[0]) / wc_step + 1e-9).floor() as usize + 1;
    if count > 100_000 {
        return Err(t.bad_at("wc_step", format!("{count} crossovers; at most 100000")));
    }
    // The grid of `tune pi --wc LO..HI --wc-step STEP`.
    let wcs: Vec<f64> = (0..count)
        .map(|k| wc[0] + k as f64 * wc_step)
        .filter(|w| *w > 0.0)
        .collect();
    let robust = t.boolean("robust")?.unwrap_or(false);
    let modelset_box = t.boolean("modelset_box")?.unwrap_or(false);
    let gain_margin = t.number("gain_margin", |x| {
        (!(x.is_finite() && x > 1.0)).then_some("a ratio greater than 1, e.g. 2")
    })?;
    let design_pm_given = t.interval("design_pm")?;
    let design_pm_step = t.number("design_pm_step", |x| {
        (!(x.is_finite() && x > 0.0)).then_some("a positive number of degrees")
    })?;
    if !robust {
        for key in ["gain_margin", "design_pm", "design_pm_step"] {
            if let Some(v) = t.table.get(key) {
                return Err(t.bad(
                    key,
                    v,
                    "applies to the robust tuning only: add `robust = true` or remove it",
                ));
            }
        }
    }
    let pm = phase_margin_deg;
    let design_pm = design_pm_given.unwrap_or([pm, (pm + 30.0).min(179.0)]);
    if !(design_pm[0] >= pm && design_pm[1] < 180.0) {
        return Err(t.bad_at(
            "design_pm",
            format!("need phase_margin_deg {pm} <= LO <= HI < 180 degrees (asking the nominal plant for less than the required margin cannot help)"),
        ));
    }
    let design_pm_step = design_pm_step.unwrap_or(5.0);
    let n = ((design_pm[1] - design_pm[0]) / design_pm_step + 1e-9).floor() as usize + 1;
    let design_pms_deg: Vec<f64> = (0..n)
        .map(|k| design_pm[0] + k as f64 * design_pm_step)
        .collect();
    // The limit of `tune pi --robust`: with the box, its largest (17 members: centre and
    // corners); else the identified set.
    let members = if modelset_box {
        17
    } else {
        identified_members.max(1)
    };
    if robust && design_pms_deg.len() * wcs.len() * members > 200_000 {
        return Err(t.src.err(
            t.span.clone(),
            &t.path,
            format!(
                "{} design margins x {} crossovers x {members} members is too many; coarsen wc_step or design_pm_step{}",
                design_pms_deg.len(),
                wcs.len(),
                if modelset_box { "" } else { ", or lower [uncertainty] set_samples" }
            ),
        ));
    }
    if wcs.is_empty() {
        return Err(t.bad_at("wc", "the grid has no positive crossover"));
    }
    t.finish()?;
    Ok(ControllerSpec {
        phase_margin_deg,
        band,
        wcs,
        wc,
        wc_step,
        robust,
        gain_margin,
        design_pms_deg,
        design_pm,
        design_pm_step,
        modelset_box,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "test"
[[experiment]]
name = "a"
data = "a.csv"
input = "u"
output = "y"
ts = 60
[identify]
structures = ["arx", "armax"]
na = "1..2"
nb = 2
nc = 1
nk = "5..6"
split = 300
[controller]
phase_margin_deg = 60
wc = "0.001..0.002"
wc_step = 0.0005
"#;

    fn err(text: &str) -> String {
        Study::parse(text, "s/study.toml").unwrap_err().to_string()
    }

    #[test]
    fn a_good_study_reads_with_defaults() {
        let s = Study::parse(GOOD, "s/study.toml").unwrap();
        assert_eq!(s.experiments[0].data, Path::new("s/a.csv"));
        assert_eq!(s.identify.structure_list(), "arx,armax");
        assert_eq!(s.identify.nb, Some(2..=2));
        assert_eq!(s.identify.space.nk, 5..=6);
        assert_eq!(s.identify.split, Split::Count(300));
        assert_eq!(s.identify.detrend, Detrend::Offset);
        let json = serde_json::to_value(&s.identify).unwrap();
        assert_eq!(json["structures"], "arx,armax");
        assert_eq!(json["na"], "1..2");
        assert_eq!(json["nd"], serde_json::Value::Null);
        assert_eq!(json["split"], "300");
        assert_eq!(json["detrend"], "offset");
        assert_eq!(json["rank_by"], "fit");
        let c = s.controller.unwrap();
        assert_eq!(c.wcs, vec![0.001, 0.0015, 0.002]);
        assert!((s.uncertainty.confidence - 0.95).abs() < 1e-15);
    }

    #[test]
    fn every_mistake_names_the_file_the_line_and_the_key() {
        let e = err(&GOOD.replace("nb = 2", "nb = 2\nnx = 3"));
        assert!(
            e.contains("s/study.toml line 13") && e.contains("unknown key `nx`"),
            "{e}"
        );
        let e = err(&GOOD.replace("ts = 60", "ts = \"60\""));
        assert!(
            e.contains("line 8") && e.contains("`ts`") && e.contains("a number"),
            "{e}"
        );
        let e = err(&GOOD.replace("na = \"1..2\"", "na = \"3..2\""));
        assert!(e.contains("na = \"3..2\"") && e.contains("empty"), "{e}");
        let e = err(&GOOD.replace("input = \"u\"\n", ""));
        assert!(e.contains("`input` is missing"), "{e}");
        let e = err(&GOOD.replace(
            "phase_margin_deg = 60",
            "phase_margin_deg = 60\ngain_margin = 2",
        ));
        assert!(
            e.contains("gain_margin") && e.contains("robust = true"),
            "{e}"
        );
        let e = err(&GOOD.replace("[identify]", "[identfy]"));
        assert!(
            e.contains("unknown key `identfy` (a table) (did you mean `identify`?)"),
            "{e}"
        );
        let e = err(&GOOD.replace("input = \"u\"", "inptu = \"u\""));
        assert!(
            e.contains("unknown key `inptu` (did you mean `input`?)"),
            "{e}"
        );
        let e = err(&GOOD.replace("nc = 1\n", ""));
        assert!(e.contains("`nc` is required"), "{e}");
        let e = err("name = [");
        assert!(e.contains("s/study.toml line 1: not valid TOML"), "{e}");
    }

    #[test]
    fn the_example_of_study_md_reads() {
        let md = include_str!("../../cli/STUDY.md");
        let block = &md[md.find("## A complete example").expect("the section")..];
        let start = block.find("```toml\n").expect("a TOML block") + "```toml\n".len();
        let len = block[start..].find("```").expect("its end");
        let s = Study::parse(&block[start..start + len], "study.toml").unwrap();
        assert_eq!(s.experiments.len(), 3);
        assert_eq!(s.experiments[2].ts, Some(60.0));
        assert_eq!(s.identify.rank_by, RankBy::Mdl);
        assert!(s.controller.unwrap().robust);
    }

    #[test]
    fn inputs_and_reference_keys() {
        let s = Study::parse(
            &GOOD.replace("input = \"u\"", "inputs = [\"u\"]\nreference = \"r\""),
            "s/study.toml",
        )
        .unwrap();
        assert_eq!(s.experiments[0].input, "u");
        assert_eq!(s.experiments[0].inputs, ["u"]);
        assert_eq!(s.experiments[0].reference.as_deref(), Some("r"));
        let e = err(&GOOD.replace("input = \"u\"", "input = \"u\"\ninputs = [\"u\"]"));
        assert!(e.contains("`inputs = [") && e.contains("not both"), "{e}");
        let s = Study::parse(
            &GOOD.replace("input = \"u\"", "inputs = [\"u\", \"q\"]"),
            "s/study.toml",
        )
        .unwrap();
        assert_eq!(s.experiments[0].input, "u");
        assert_eq!(s.experiments[0].inputs, ["u", "q"]);
        let e = err(&GOOD.replace("input = \"u\"", "inputs = [\"u\", \"u\"]"));
        assert!(e.contains("line 6") && e.contains("listed twice"), "{e}");
        let e = err(&GOOD.replace("input = \"u\"", "inputs = [\"u\", \"y\"]"));
        assert!(e.contains("also listed as an input"), "{e}");
        let e = err(&GOOD.replace(
            "input = \"u\"",
            "inputs = [\"u\", \"q\"]\nreference = \"q\"",
        ));
        assert!(e.contains("other than the input"), "{e}");
        let e = err(&GOOD.replace("input = \"u\"", "inputs = []"));
        assert!(e.contains("at least one column"), "{e}");
        let e = err(&GOOD.replace("input = \"u\"", "inputs = \"u\""));
        assert!(e.contains("a list of column names"), "{e}");
        let e = err(&GOOD.replace("input = \"u\"", "input = \"u\"\nreference = \"y\""));
        assert!(e.contains("other than the input and the output"), "{e}");
        // Unknown keys are still rejected by name.
        let e = err(&GOOD.replace("input = \"u\"", "input = \"u\"\nrefrence = \"r\""));
        assert!(e.contains("unknown key `refrence`"), "{e}");
    }
}
