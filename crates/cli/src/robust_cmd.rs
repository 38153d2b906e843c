//! `canalid robust`: a controller evaluated over a model set (a list of plants, a parameter
//! box of the form K e^{-tau s}/((T1 s+1)(T2 s+1)), or the `ranges` of `canalid modelset`),
//! and the model-set flags shared with `canalid tune pi --robust`.

use crate::bad_input;
use crate::output::{check_plot_path, check_writable, emit_json};
use anyhow::{Context, Result};
use canalid_design::reports::{robust_evaluation_report, robust_tune_report};
use canalid_design::robust::{box_members, evaluate, Member, RobustReport, SopdtBox};
use canalid_ident::modelset::{IdentifiedSetSummary, ModelSetFile, ModelSetFileError, SetSources};
use canalid_ident::uncertainty::EllipsoidSetReport;
use canalid_lti::continuous::{parse, Tf};
use canalid_report::{line_plot, LinePlot, Series};
use std::path::{Path, PathBuf};

/// The model set: exactly one of `--plants`, `--plants-file`, `--box`, `--modelset`,
/// `--ellipsoid`.
#[derive(clap::Args, Debug, Default)]
pub struct SetArgs {
    /// The members as expressions separated by `;`, e.g.
    /// '2.056/(1+5.041*s)*exp(-1.05*s);2.4/(1+6*s)*exp(-1.2*s)' (the first is the nominal).
    #[arg(long, value_name = "EXPR;EXPR;...")]
    pub plants: Option<String>,
    /// A file with one member expression per line (blank lines and `#` comments skipped).
    #[arg(long, value_name = "FILE")]
    pub plants_file: Option<PathBuf>,
    /// A parameter box of K e^{-tau s}/((T1 s+1)(T2 s+1)), e.g.
    /// 'K=0.01..0.1,T1=500..15000,T2=10..300,tau=300..360' (paper 000, eq. 20); T2 may be
    /// left out (first order), a single value fixes an axis. Members: the centre (nominal)
    /// and the corners, or a grid with --grid.
    #[arg(long = "box", value_name = "K=LO..HI,T1=LO..HI,T2=LO..HI,tau=LO..HI")]
    pub param_box: Option<String>,
    /// The JSON written by `canalid modelset --json`: its identified set (every operating
    /// point's identified model and the samples of its eq. (2) ellipsoid, each in continuous
    /// time with its zero and delay; the first point's model is the nominal). Members without
    /// a continuous equivalent or unstable are named on stderr and in the JSON (`modelset`).
    #[arg(long, value_name = "FILE.json")]
    pub modelset: Option<PathBuf>,
    /// With --modelset: the box of its eq. (20) `ranges` (gain, t1_s, t2_s, delay_s) of the
    /// form K e^{-tau s}/((T1 s+1)(T2 s+1)) instead of its identified models: the centre and
    /// the corners, or --grid.
    #[arg(long, requires = "modelset")]
    pub modelset_box: bool,
    /// With --box or --modelset-box: N equally spaced values per axis (ends included) instead
    /// of the corners.
    #[arg(long, value_name = "N")]
    pub grid: Option<usize>,
    /// The JSON written by `canalid identify --json` (a model with its covariance): the
    /// uncertainty ellipsoid of paper 000's eq. (2) at --confidence. Members: the identified
    /// model (`centre`) and --samples parameter vectors on the ellipsoid's boundary
    /// (`sample 1`, ...), each converted to continuous time by the exact ZOH inverse (as
    /// `canalid convert d2c`) with its delay. Samples without a continuous equivalent or
    /// unstable open-loop are listed as excluded, never dropped silently.
    #[arg(long, value_name = "REPORT.json")]
    pub ellipsoid: Option<PathBuf>,
    /// An identified model (the JSON of `canalid identify --json`, or a study's
    /// `models/NAME.json`) as the plant: its exact zero-order-hold continuous equivalent,
    /// zeros and delay kept. For `robust` and `tune pi --robust` a one-member set; for
    /// `tune pi` without --robust the plant of the tuning (instead of --plant).
    #[arg(long, value_name = "MODEL.json")]
    pub model: Option<PathBuf>,
    /// With --ellipsoid: parameter vectors drawn on the boundary (default 50).
    #[arg(long, value_name = "N", requires = "ellipsoid")]
    pub samples: Option<usize>,
    /// With --ellipsoid: seed of the sampling (default 1; the same seed gives the same set).
    #[arg(long, value_name = "S", requires = "ellipsoid")]
    pub seed: Option<u64>,
    /// With --ellipsoid: probability of the ellipsoid, in (0, 1) (default 0.95).
    #[arg(long, value_name = "P", requires = "ellipsoid")]
    pub confidence: Option<f64>,
}

impl SetArgs {
    /// True when any set flag is given.
    pub fn given(&self) -> bool {
        self.plants.is_some()
            || self.plants_file.is_some()
            || self.param_box.is_some()
            || self.modelset.is_some()
            || self.ellipsoid.is_some()
    }
}

/// A model set: its members (the first is the nominal) and, for an ellipsoid or an
/// identified set, its description (`ellipsoid` or `modelset` in the JSON).
pub struct ModelSet {
    /// The members evaluated.
    pub members: Vec<(String, Tf)>,
    /// For --ellipsoid: the sampling, every sample with its status, the excluded ones; for
    /// --modelset (identified set): its definition, the counts, the excluded members.
    pub sources: SetSources,
}

/// The members of the uncertainty ellipsoid of the identified model in `path`: the model
/// (`centre`) and `samples` parameter vectors on the boundary of eq. (2)'s ellipsoid
/// ([`canalid_ident::uncertainty::ellipsoid_boundary`], which documents the sampling).
fn ellipsoid_set(
    path: &Path,
    samples: usize,
    seed: u64,
    confidence: f64,
) -> Result<(Vec<(String, Tf)>, EllipsoidSetReport)> {
    let flag = "--ellipsoid";
    let file = path.display().to_string();
    let (m, cov) =
        crate::convert_cmd::load_model(path).map_err(|e| bad_input(format!("{flag}: {e}")))?;
    let Some(cov) = cov.filter(|c| c.iter().all(|v| v.is_finite())) else {
        return Err(bad_input(format!(
            "{flag} {file}: the model has no finite covariance (missing, or some parameters not identifiable), so no uncertainty ellipsoid; give the JSON written by `canalid identify --json`, which carries the covariance"
        )));
    };
    let set = canalid_ident::uncertainty::ellipsoid_set(&m, &cov, confidence, samples, seed, &file)
        .map_err(|e| {
            bad_input(format!(
                "{flag} {file}: {e}; the model set is degenerate (re-identify with more informative data)"
            ))
        })?;
    let centre = &set.report.members[0];
    if centre.status != "ok" {
        return Err(bad_input(format!(
            "{flag} {file}: the identified model itself cannot be evaluated: {} ({})",
            centre.reason.clone().unwrap_or_default(),
            centre.status
        )));
    }
    Ok((set.members, set.report))
}

/// A `canalid modelset --json` file ([`ModelSetFile`]), errors naming `--modelset` and the
/// file.
fn modelset_file(path: &Path) -> Result<ModelSetFile> {
    let file = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("--modelset {file}: cannot read: {e}")))?;
    ModelSetFile::from_json_str(&text).map_err(|e| modelset_error(path, e))
}

/// A model set file's error in the words of `--modelset`, with what to do.
fn modelset_error(path: &Path, e: ModelSetFileError) -> anyhow::Error {
    let file = path.display();
    bad_input(match e {
        ModelSetFileError::NotJson { reason } => format!(
            "--modelset {file}: not JSON ({reason}); give the file written by `canalid modelset --json`"
        ),
        ModelSetFileError::NotAModelSet { reason } => format!(
            "--modelset {file}: not a model set file ({reason}); give the file written by `canalid modelset --json`"
        ),
        ModelSetFileError::NoIdentifiedSet => format!(
            "--modelset {file}: no `identified` set in the file (written by hand or by an older canalid); rebuild it with `canalid modelset --json`, or add --modelset-box to check on the box of its `ranges`"
        ),
        ModelSetFileError::BadIdentifiedSet { reason } => format!(
            "--modelset {file}: `identified` is not the set `canalid modelset --json` writes ({reason}); rebuild the file"
        ),
        ModelSetFileError::BadRange { key } => format!(
            "--modelset {file}: `ranges.{key}` is not a pair [low, high]; give the file written \
             by `canalid modelset --json`"
        ),
    })
}

/// The identified set of a `canalid modelset --json` file (its `identified`): every
/// operating point's identified model and the samples of its ellipsoid, in continuous time,
/// and a description for the JSON (`modelset`).
fn identified_members(path: &Path) -> Result<(Vec<(String, Tf)>, IdentifiedSetSummary)> {
    let set = modelset_file(path)?
        .identified()
        .map_err(|e| modelset_error(path, e))?;
    let file = path.display().to_string();
    let (members, info) = set.plants(&file);
    if members.is_empty() {
        return Err(bad_input(format!(
            "--modelset {file}: no member of the identified set can be evaluated ({}); re-identify the operating points",
            info.excluded_members.join("; ")
        )));
    }
    Ok((members, info))
}

/// A proper model from `text`, errors naming `flag`.
pub fn model(flag: &str, text: &str) -> Result<Tf> {
    let g = parse(text).map_err(|e| bad_input(format!("{flag} `{text}`: {e}")))?;
    if let Some(x) = g.high_frequency_excess().filter(|x| *x > 1e-12) {
        return Err(bad_input(format!(
            "{flag} {text}: improper (grows like s^{x} at high frequency); a PID needs a \
             derivative filter, e.g. (Kd*s^2+Kp*s+Ki)/(s*(0.01*s+1))"
        )));
    }
    Ok(g)
}

fn parse_interval(flag: &str, key: &str, text: &str) -> Result<[f64; 2]> {
    let num = |s: &str| -> Result<f64> {
        s.trim().parse::<f64>().map_err(|_| {
            bad_input(format!(
                "{flag}: {key}={text}: `{s}` is not a number (give {key}=LO..HI or {key}=VALUE)"
            ))
        })
    };
    let r = match text.split_once("..") {
        Some((lo, hi)) => [num(lo)?, num(hi)?],
        None => {
            let v = num(text)?;
            [v, v]
        }
    };
    if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]) {
        return Err(bad_input(format!(
            "{flag}: {key}={text}: need finite LO <= HI"
        )));
    }
    Ok(r)
}

/// `K=LO..HI,T1=LO..HI[,T2=LO..HI],tau=LO..HI`.
pub fn parse_box(text: &str) -> Result<SopdtBox> {
    let flag = "--box";
    let (mut k, mut t1, mut t2, mut tau) = (None, None, None, None);
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (key, val) = part.split_once('=').ok_or_else(|| {
            bad_input(format!(
                "{flag}: `{part}` is not KEY=LO..HI (keys K, T1, T2, tau), e.g. \
                 K=0.01..0.1,T1=500..15000,T2=10..300,tau=300..360"
            ))
        })?;
        let key = key.trim();
        let slot = match key.to_ascii_lowercase().as_str() {
            "k" => &mut k,
            "t1" => &mut t1,
            "t2" => &mut t2,
            "tau" | "delay" => &mut tau,
            _ => {
                return Err(bad_input(format!(
                    "{flag}: unknown key `{key}`; the keys are K, T1, T2, tau"
                )))
            }
        };
        if slot.is_some() {
            return Err(bad_input(format!("{flag}: `{key}` is given twice")));
        }
        *slot = Some(parse_interval(flag, key, val.trim())?);
    }
    let need = |v: Option<[f64; 2]>, key: &str| {
        v.ok_or_else(|| {
            bad_input(format!(
                "{flag}: `{key}` is missing; give K, T1, tau (and T2 for second order), e.g. \
                 K=0.01..0.1,T1=500..15000,T2=10..300,tau=300..360"
            ))
        })
    };
    Ok(SopdtBox {
        gain: need(k, "K")?,
        t1: need(t1, "T1")?,
        t2,
        delay: need(tau, "tau")?,
    })
}

/// The box of the `ranges` of a `canalid modelset --json` file (eq. 20 of paper 000).
fn modelset_box(path: &Path) -> Result<SopdtBox> {
    let r = modelset_file(path)?
        .ranges()
        .map_err(|e| modelset_error(path, e))?;
    Ok(SopdtBox {
        gain: r.gain,
        t1: r.t1_s,
        t2: r.t2_s,
        delay: r.delay_s,
    })
}

/// The members of the set (the first is the nominal), or `None` when no set flag is given.
pub fn load_set(a: &SetArgs) -> Result<Option<ModelSet>> {
    let given = [
        a.plants.is_some(),
        a.plants_file.is_some(),
        a.param_box.is_some(),
        a.modelset.is_some(),
        a.ellipsoid.is_some(),
        a.model.is_some(),
    ]
    .iter()
    .filter(|g| **g)
    .count();
    if given > 1 {
        return Err(bad_input(
            "give one model set: --plants, --plants-file, --box, --modelset, --ellipsoid or --model",
        ));
    }
    if let Some(path) = &a.ellipsoid {
        if a.grid.is_some() {
            return Err(bad_input("--grid applies to --box or --modelset-box only"));
        }
        let samples = a.samples.unwrap_or(50);
        if !(1..=5000).contains(&samples) {
            return Err(bad_input(format!(
                "--samples {samples}: give between 1 and 5000 parameter vectors (default 50)"
            )));
        }
        let confidence = a.confidence.unwrap_or(0.95);
        if !(confidence > 0.0 && confidence < 1.0) {
            return Err(bad_input(format!(
                "--confidence {confidence}: give a probability strictly between 0 and 1, e.g. 0.95"
            )));
        }
        let (members, info) = ellipsoid_set(path, samples, a.seed.unwrap_or(1), confidence)?;
        return Ok(Some(ModelSet {
            members,
            sources: SetSources {
                ellipsoid: Some(info),
                modelset: None,
            },
        }));
    }
    if let Some(path) = &a.model {
        if a.grid.is_some() {
            return Err(bad_input("--grid applies to --box or --modelset-box only"));
        }
        let p = crate::design_loop_cmd::identified_plant(path)?;
        return Ok(Some(ModelSet {
            members: vec![(format!("identified model {}", p.file), p.tf)],
            sources: SetSources::default(),
        }));
    }
    if a.grid.is_some() && a.param_box.is_none() && !a.modelset_box {
        return Err(bad_input("--grid applies to --box or --modelset-box only"));
    }
    if let Some(g) = a.grid {
        // At most N values on each of the box's four axes (K, T1, T2, tau).
        crate::limits::check(
            "--grid",
            "the box's grid (N^4 members at most)",
            (g as f64).powi(4),
            crate::limits::MAX_MEMBERS,
            "members",
        )?;
    }
    if let Some(m) = a.modelset.as_ref().filter(|_| !a.modelset_box) {
        let (members, info) = identified_members(m)?;
        return Ok(Some(ModelSet {
            members,
            sources: SetSources {
                ellipsoid: None,
                modelset: Some(info),
            },
        }));
    }
    let from_exprs = |flag: &str, items: Vec<&str>| -> Result<Vec<(String, Tf)>> {
        let v: Vec<(String, Tf)> = items
            .into_iter()
            .map(|e| Ok((e.to_string(), model(flag, e)?)))
            .collect::<Result<_>>()?;
        if v.is_empty() {
            return Err(bad_input(format!("{flag}: no plant expressions")));
        }
        Ok(v)
    };
    let boxed = |b: SopdtBox, flag: &str| -> Result<Vec<(String, Tf)>> {
        box_members(&b, a.grid).map_err(|e| match e {
            canalid_design::DesignError::InvalidArgument { name: "grid", .. } => {
                bad_input(format!("--grid: {e}"))
            }
            _ => bad_input(format!("{flag}: {e}")),
        })
    };
    let members = if let Some(p) = &a.plants {
        from_exprs(
            "--plants",
            p.split(';')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .collect(),
        )?
    } else if let Some(f) = &a.plants_file {
        let text = std::fs::read_to_string(f)
            .map_err(|e| bad_input(format!("--plants-file {}: cannot read: {e}", f.display())))?;
        from_exprs(
            "--plants-file",
            text.lines()
                .map(|l| l.split('#').next().unwrap_or("").trim())
                .filter(|l| !l.is_empty())
                .collect(),
        )?
    } else if let Some(b) = &a.param_box {
        boxed(parse_box(b)?, "--box")?
    } else if let Some(m) = &a.modelset {
        boxed(modelset_box(m)?, "--modelset-box")?
    } else {
        return Ok(None);
    };
    Ok(Some(ModelSet {
        members,
        sources: SetSources::default(),
    }))
}

/// Tells on stderr which members of an identified set were left out, and why.
fn note_identified(info: &Option<IdentifiedSetSummary>) {
    let Some(info) = info else { return };
    for w in &info.warnings {
        eprintln!("note: {w}");
    }
    if info.excluded == 0 {
        return;
    }
    eprintln!(
        "note: {} of {} models of the identified set excluded from the evaluation (`modelset.excluded_members` in the JSON): {}",
        info.excluded,
        info.models,
        info.excluded_members.join("; ")
    );
}

fn print_identified(info: &Option<IdentifiedSetSummary>) {
    if let Some(e) = info {
        say!(
            "identified set of {}: {} models, {} evaluated, {} excluded ({})",
            e.source,
            e.models,
            e.evaluated,
            e.excluded,
            e.definition
        );
    }
}

/// Tells on stderr which ellipsoid samples were left out of the set, and why.
fn note_excluded(info: &Option<EllipsoidSetReport>) {
    let Some(info) = info else { return };
    if info.excluded == 0 {
        return;
    }
    let list: Vec<String> = info
        .members
        .iter()
        .filter(|m| m.status != "ok")
        .map(|m| format!("{} ({})", m.name, m.status))
        .collect();
    eprintln!(
        "note: {} of {} ellipsoid members excluded from the evaluation (no continuous equivalent, or unstable open-loop; `ellipsoid.members` in the JSON): {}",
        info.excluded,
        info.samples + 1,
        list.join(", ")
    );
}

/// Arguments of `canalid robust`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "For every member G_i of the set: the closed-loop stability of C G_i \
(Nyquist count on the exact L(jw)); if stable, the gain, phase and delay margins and Ms, and the \
unit step (delays exact) with its settling time and peak. An unstable member is reported as \
unstable, with no numbers. Worst case: least margins, largest Ms, settling time and peak (the \
last two only when every member is stable and settled).\n\nWith --ellipsoid REPORT.json (from \
`canalid identify --json`): the identified model and --samples parameter vectors on the boundary \
of its uncertainty ellipsoid (paper 000, eq. 2, at --confidence; directions uniform in the \
coordinates where the ellipsoid is a sphere, noise parameters at their conditional mean), each \
converted to continuous time by the exact ZOH inverse with its delay; samples without a \
continuous equivalent or unstable open-loop are listed under `ellipsoid` as excluded.\n\nExample \
(paper 000, eq. 20):\n  \
canalid robust --controller '(8*s+0.004)/s' --box \
'K=0.01..0.1,T1=500..15000,T2=10..300,tau=300..360' --t-end 40000 --band 0.05"
)]
pub struct RobustArgs {
    /// The controller C, e.g. '(1.401*s+0.2223)/s'.
    #[arg(long, value_name = "EXPR")]
    pub controller: String,
    /// The model set.
    #[command(flatten)]
    pub set: SetArgs,
    /// End of each simulation (s); the step is t_end/2000 (and its half, for the error
    /// estimate).
    #[arg(long, value_name = "SECONDS")]
    pub t_end: f64,
    /// Settling band, a fraction of the step size.
    #[arg(long, value_name = "FRACTION")]
    pub band: f64,
    /// Write the report as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the settling time per member (.svg or .png; unstable members marked).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "inf".into())
}

/// Prints the member table and the worst case.
pub fn print_report(r: &RobustReport) {
    say!(
        "{:<44} {:>10} {:>8} {:>9} {:>10} {:>7} {:>12} {:>8}",
        "member",
        "stability",
        "GM",
        "PM (deg)",
        "DM (s)",
        "Ms",
        "settling (s)",
        "peak"
    );
    for m in &r.members {
        say!("{}", member_row(m));
    }
    let w = &r.worst;
    say!(
        "worst case: {}; GM {}, PM {} deg, DM {} s, Ms {}, settling {}, peak {}",
        if w.all_stable {
            "every member stable".to_string()
        } else {
            format!(
                "UNSTABLE on {} member(s)",
                r.members.iter().filter(|m| m.rhp_poles != 0).count()
            )
        },
        opt(w.gain_margin, 3),
        opt(w.phase_margin_deg, 2),
        opt(w.delay_margin_s, 4),
        opt(w.ms, 3),
        w.settling_time_s
            .map(|v| format!("{v:.4} s"))
            .unwrap_or_else(|| "none (a member is unstable or not settled)".into()),
        w.peak
            .map(|v| format!("{v:.5}"))
            .unwrap_or_else(|| "none".into())
    );
}

fn member_row(m: &Member) -> String {
    let name: String = m.name.chars().take(44).collect();
    if m.rhp_poles != 0 {
        return format!(
            "{name:<44} {:>10}",
            format!("unstable ({} RHP pole(s))", m.rhp_poles)
        );
    }
    format!(
        "{name:<44} {:>10} {:>8} {:>9} {:>10} {:>7} {:>12} {:>8}",
        "stable",
        opt(m.gain_margin, 3),
        opt(m.phase_margin_deg, 2),
        opt(m.delay_margin_s, 4),
        opt(m.ms, 3),
        m.settling_time_s
            .map(|v| format!("{v:.4}"))
            .unwrap_or_else(|| "not settled".into()),
        m.peak.map(|v| format!("{v:.5}")).unwrap_or_default()
    )
}

/// Settling time per member: a short horizontal segment at member `i` (0 = nominal);
/// unstable or unsettled members have none (NaN breaks the line), unstable ones a marker.
pub fn member_plot(p: &Path, r: &RobustReport, title: String) -> Result<()> {
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (i, m) in r.members.iter().enumerate() {
        if let Some(ts) = m.settling_time_s {
            let c = i as f64;
            x.extend([c - 0.35, c + 0.35, c + 0.5]);
            y.extend([ts, ts, f64::NAN]);
        }
    }
    let pts: Vec<(f64, f64)> = x.iter().copied().zip(y.iter().copied()).collect();
    let plot = LinePlot {
        title,
        x_label: "member index (0 = nominal; unstable or unsettled members have no bar)".into(),
        y_label: "settling time (s)".into(),
        series: vec![Series {
            label: "settling time".into(),
            x: pts.iter().map(|p| p.0).collect(),
            y: pts.iter().map(|p| p.1).collect(),
        }],
        vlines: r
            .members
            .iter()
            .enumerate()
            .filter(|(_, m)| m.rhp_poles != 0)
            .enumerate()
            .map(|(k, (i, _))| {
                let label = if k == 0 { "unstable" } else { "" };
                (i as f64, label.to_string())
            })
            .collect(),
    };
    line_plot(p, &plot).with_context(|| format!("cannot draw {}", p.display()))?;
    eprintln!("wrote {}", p.display());
    Ok(())
}

fn print_ellipsoid(info: &Option<EllipsoidSetReport>) {
    if let Some(e) = info {
        say!(
            "ellipsoid of {} ({}, confidence {}, rho = {:.4} with {} parameters): centre and {} boundary samples (seed {}); {} evaluated, {} excluded",
            e.source,
            serde_json::to_value(e.structure)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_else(|| "?".into()),
            e.confidence,
            e.rho,
            e.dof,
            e.samples,
            e.seed,
            e.evaluated,
            e.excluded
        );
    }
}

/// `canalid robust`.
pub fn run(a: RobustArgs) -> Result<()> {
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    let c = model("--controller", &a.controller)?;
    if !(a.band > 0.0 && a.band < 1.0) {
        return Err(bad_input(format!(
            "--band {}: a fraction of the step size in (0, 1), e.g. 0.05",
            a.band
        )));
    }
    if !(a.t_end.is_finite() && a.t_end > 0.0) {
        return Err(bad_input(format!(
            "--t-end {}: must be a positive number of seconds",
            a.t_end
        )));
    }
    let ms = load_set(&a.set)?.ok_or_else(|| {
        bad_input("give the model set: --plants, --plants-file, --box, --modelset or --ellipsoid")
    })?;
    let set = ms.members;
    let r = evaluate(&c, &set, a.t_end, a.band).map_err(anyhow::Error::new)?;
    let out = robust_evaluation_report(&c, &set, a.t_end, a.band, &r, &ms.sources);
    match a.json.as_deref() {
        Some(t) => emit_json(t, &out)?,
        None => {
            print_report(&r);
            print_ellipsoid(&ms.sources.ellipsoid);
            print_identified(&ms.sources.modelset);
        }
    }
    note_excluded(&ms.sources.ellipsoid);
    note_identified(&ms.sources.modelset);
    if !r.worst.all_stable {
        eprintln!("note: the controller does not stabilise every member of the set");
    } else if !r.worst.all_settled {
        // The simulation's step is t_end/2000: a horizon far longer than the loop's time
        // scale samples it too coarsely to see it settle, and a longer one makes it worse.
        let w_gc = set
            .iter()
            .filter_map(|(_, g)| canalid_design::margins::margins(&c.mul(g)).ok()?.w_gc)
            .fold(0.0f64, f64::max);
        let dt = a.t_end / 2000.0;
        if w_gc > 0.0 && dt > 0.2 / w_gc {
            eprintln!(
                "note: some member has not settled by --t-end {} s, but its time step (t_end/2000 = {} s) is coarser than the loops' fastest time scale (1/w_gc = {} s at the crossover {} rad/s); give a --t-end of at most {} s",
                crate::output::num(a.t_end),
                crate::output::num(dt),
                crate::output::num(1.0 / w_gc),
                crate::output::num(w_gc),
                crate::output::num(400.0 / w_gc)
            );
        } else {
            eprintln!(
                "note: some member has not settled by --t-end {} s; give a longer --t-end",
                crate::output::num(a.t_end)
            );
        }
    }
    if let Some(p) = &a.plot {
        if r.members.iter().any(|m| m.settling_time_s.is_some()) {
            member_plot(
                p,
                &r,
                format!(
                    "settling time ({} % band) per member, {} members",
                    100.0 * a.band,
                    set.len()
                ),
            )?;
        } else {
            // The evaluation stands; a figure of no settled member has nothing to show.
            eprintln!(
                "note: no figure written to {}: no member settled within --t-end",
                p.display()
            );
        }
    }
    Ok(())
}

/// `canalid tune pi --robust`.
pub fn run_tune_robust(a: crate::design_loop_cmd::TunePiArgs) -> Result<()> {
    use crate::design_loop_cmd::{band_arg, design_error, wc_grid};
    use canalid_design::robust::{
        refine_robust_pi, robust_tune_pi, CandidateStatus, RobustTuneOptions,
    };
    let band = band_arg(a.band)?;
    let wcs = wc_grid(&a)?;
    let ms = load_set(&a.set)?.ok_or_else(|| {
        bad_input(
            "--robust: give the model set with --plants, --plants-file, --box, --modelset or              --ellipsoid",
        )
    })?;
    let set = ms.members;
    let nominal = match a.plant.as_deref() {
        Some(p) => model("--plant", p)?,
        None => set[0].1.clone(),
    };
    if let Some(gm) = a.gain_margin {
        if !(gm.is_finite() && gm > 1.0) {
            return Err(bad_input(format!(
                "--gain-margin {gm}: a ratio greater than 1, e.g. 2"
            )));
        }
    }
    let pm = a.phase_margin;
    let (plo, phi) = match a.design_pm.as_deref() {
        Some(t) => {
            let r = parse_interval("--design-pm", "PM", t)?;
            (r[0], r[1])
        }
        None => (pm, (pm + 30.0).min(179.0)),
    };
    if !(plo >= pm && phi < 180.0) {
        return Err(bad_input(format!(
            "--design-pm {plo}..{phi}: need --phase-margin {pm} <= LO <= HI < 180 degrees \
             (asking the nominal plant for less than the required margin cannot help)"
        )));
    }
    let step = a.design_pm_step.unwrap_or(5.0);
    if !(step.is_finite() && step > 0.0) {
        return Err(bad_input(format!(
            "--design-pm-step {step}: a positive number of degrees"
        )));
    }
    let n = ((phi - plo) / step + 1e-9).floor() as usize + 1;
    let design_pms_deg: Vec<f64> = (0..n).map(|k| plo + k as f64 * step).collect();
    if design_pms_deg.len() * wcs.len() * set.len() > 200_000 {
        return Err(bad_input(format!(
            "{} design margins x {} crossovers x {} members is too many; coarsen --wc-step, \
             --design-pm-step or the set",
            design_pms_deg.len(),
            wcs.len(),
            set.len()
        )));
    }
    let opts = RobustTuneOptions {
        phase_margin_deg: pm,
        gain_margin: a.gain_margin,
        band,
        wcs,
        design_pms_deg,
    };
    let ropts = if a.refine {
        Some(crate::design_loop_cmd::refine_options(&a, 10)?)
    } else {
        None
    };
    let t = robust_tune_pi(&nominal, &set, &opts).map_err(|e| match e {
        // The library names no flag: the hint of which flags widen the grid is ours.
        e @ canalid_design::DesignError::NoRobustCandidate { .. } => bad_input(format!(
            "{e} (--wc, --wc-step, --design-pm, --design-pm-step; --phase-margin, --gain-margin)"
        )),
        e => design_error("--wc", e),
    })?;
    let refined = match &ropts {
        Some(o) => Some(
            refine_robust_pi(&nominal, &set, &opts, &t, o)
                .map_err(|e| design_error("--refine", e))?,
        ),
        None => None,
    };
    // The top-level keys describe the answer: the refined optimum with --refine.
    let out = robust_tune_report(
        &nominal,
        &opts,
        &t,
        refined
            .as_ref()
            .zip(ropts.as_ref().map(|o| o.relative_tolerance)),
        &ms.sources,
    );
    let (best, worst_ts, report) = match &refined {
        Some(r) => (r.best, r.worst_settling_time_s, &r.report),
        None => (t.best, t.worst_settling_time_s, &t.report),
    };
    match a.json.as_deref() {
        Some(target) => emit_json(target, &out)?,
        None => {
            print_report(report);
            print_ellipsoid(&ms.sources.ellipsoid);
            print_identified(&ms.sources.modelset);
            let feasible = t
                .candidates
                .iter()
                .filter(|c| c.status == CandidateStatus::Ok)
                .count();
            say!(
                "robust {}optimum: R(s) = ({:.6} s + {:.6})/s, designed on the nominal at w_c = {} rad/s \
                 with PM {} deg; worst-case settling {:.4} s; {feasible} of {} candidates feasible",
                if refined.is_some() { "grid " } else { "" },
                t.best.kp,
                t.best.ki,
                t.best.wc,
                t.design_pm_deg,
                t.worst_settling_time_s,
                t.candidates.len()
            );
            if let Some(r) = &refined {
                say!(
                    "refined optimum: R(s) = ({:.6} s + {:.6})/s, designed at w_c = {} rad/s with \
                     PM {} deg; worst-case settling {:.4} s ({} points x {} members, {} passes, \
                     {} ridge steps{})",
                    r.best.kp,
                    r.best.ki,
                    r.best.wc,
                    r.design_pm_deg,
                    r.worst_settling_time_s,
                    r.evaluations,
                    set.len(),
                    r.passes,
                    r.ridge_steps,
                    if r.improved { "" } else { "; no better point" }
                );
            }
        }
    }
    note_excluded(&ms.sources.ellipsoid);
    note_identified(&ms.sources.modelset);
    if let Some(p) = &a.plot {
        // The unit steps of every member under the chosen PI; the nominal and the slowest
        // member are named in the legend.
        use canalid_design::closed_loop::closed_loop_step;
        let t_end = 1.5 * worst_ts;
        let slowest = report
            .members
            .iter()
            .enumerate()
            .max_by(|x, y| {
                x.1.settling_time_s
                    .partial_cmp(&y.1.settling_time_s)
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .map(|(i, _)| i)
            .unwrap_or(0);
        let c = best.tf();
        let mut series = Vec::new();
        for (i, (name, g)) in set.iter().enumerate() {
            let r = closed_loop_step(g, &c, t_end, t_end / 1000.0)
                .map_err(|e| design_error("--plot", e))?;
            let label = if i == slowest {
                format!("slowest: {name}")
            } else if i == 0 {
                format!("nominal: {name}")
            } else {
                String::new()
            };
            series.push(Series {
                label,
                x: r.t,
                y: r.y,
            });
        }
        let plot = LinePlot {
            title: format!(
                "robust PI ({:.4} s + {:.4e})/s on {} members, PM >= {pm}°",
                best.kp,
                best.ki,
                set.len()
            ),
            x_label: "t (s)".into(),
            y_label: "y (unit reference step)".into(),
            series,
            vlines: vec![(worst_ts, "worst-case settling".into())],
        };
        line_plot(p, &plot).with_context(|| format!("cannot draw {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
