//! `canalid identify --input a,b`: several inputs (MISO).

use crate::bad_input;
use crate::identify_cmd::{ident_error, parse_range, prepare_options, IdentifyArgs};
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_data::{prepare, read_csv, resample_warnings, DataError};
use canalid_ident::miso::{
    identify_miso, search_miso, Inputs, MisoOrders, MisoRecord, MisoReport, MisoSearchReport,
    MisoSearchSpace,
};
use canalid_ident::Structure;
use std::ops::RangeInclusive;
use std::path::Path;

/// Per-input ranges of `--flag`: `2`, `2,3` or (with --search) `1..3,2`; one entry applies
/// to every input.
pub(crate) fn per_input(
    flag: &str,
    text: &str,
    m: usize,
    search: bool,
) -> Result<Vec<RangeInclusive<usize>>> {
    let parts: Vec<&str> = text.split(',').collect();
    let ranges: Vec<RangeInclusive<usize>> = parts
        .iter()
        .map(|p| parse_range(flag, p.trim(), search))
        .collect::<Result<_>>()?;
    match ranges.len() {
        1 => Ok(vec![ranges[0].clone(); m]),
        k if k == m => Ok(ranges),
        k => Err(bad_input(format!(
            "--{flag} {text}: {k} values for {m} inputs; give one value per input of --input, \
             or one value for all"
        ))),
    }
}

fn single(
    flag: &str,
    text: &Option<String>,
    search: bool,
) -> Result<Option<RangeInclusive<usize>>> {
    text.as_deref()
        .map(|t| {
            if t.contains(',') {
                Err(bad_input(format!(
                    "--{flag} {t}: {flag} is one order for all inputs (only nb, nf and nk are per input)"
                )))
            } else {
                parse_range(flag, t, search)
            }
        })
        .transpose()
}

/// Runs `identify` with several inputs.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    let names: Vec<String> = a.input.split(',').map(|s| s.trim().to_string()).collect();
    let m = names.len();
    if names.iter().any(String::is_empty) {
        return Err(bad_input(format!(
            "--input {}: an empty channel name; give the columns separated by commas, e.g. --input gate_up,offtake_down",
            a.input
        )));
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(bad_input(format!(
                "--input {}: `{n}` is given twice",
                a.input
            )));
        }
    }
    for (flag, given) in [
        ("--validation-data", a.validation_data.is_some()),
        ("--plot", a.plot.is_some()),
        ("--u0", a.u0.is_some()),
        ("--rank-by", a.rank_by != "fit"),
        ("--allow-free-response", a.allow_free_response),
    ] {
        if given {
            return Err(bad_input(format!(
                "{flag} is not available with several inputs (--input {}) yet; identify without it",
                a.input
            )));
        }
    }
    if a.detrend == "linear" {
        return Err(bad_input(
            "--detrend linear is not available with several inputs yet; use --detrend offset (the default), mean or none",
        ));
    }
    let mut structures = Vec::new();
    for s in a.structure.split(',') {
        let st: Structure = s
            .parse()
            .map_err(|e: String| bad_input(format!("--structure: {e}")))?;
        if !structures.contains(&st) {
            structures.push(st);
        }
    }
    if structures.len() > 1 && !a.search {
        return Err(bad_input(
            "--structure: a list of structures needs --search",
        ));
    }
    let uses = |i: usize| structures.iter().any(|s| s.uses()[i]);
    let need = |flag: &str, v: Option<RangeInclusive<usize>>| {
        v.ok_or_else(|| bad_input(format!("--{flag} is required for {}", a.structure)))
    };
    let na = single("na", &a.na, a.search)?;
    let nc = single("nc", &a.nc, a.search)?;
    let nd = single("nd", &a.nd, a.search)?.or_else(|| nc.clone());
    let nb_text =
        a.nb.as_deref()
            .ok_or_else(|| bad_input(format!("--nb is required for {}", a.structure)))?;
    let nk_text =
        a.nk.as_deref()
            .ok_or_else(|| bad_input(format!("--nk is required for {}", a.structure)))?;
    let nb = per_input("nb", nb_text, m, a.search)?;
    let nk = per_input("nk", nk_text, m, a.search)?;
    let nf = if uses(4) {
        match (&a.nf, &a.na) {
            (Some(t), _) | (None, Some(t)) => per_input("nf", t, m, a.search)?,
            (None, None) => return Err(bad_input("--nf (or --na) is required for oe and bj")),
        }
    } else {
        vec![0..=0; m]
    };
    let space = MisoSearchSpace {
        structures: structures.clone(),
        na: if uses(0) { need("na", na)? } else { 0..=0 },
        nb,
        nc: if uses(2) { need("nc", nc)? } else { 0..=0 },
        nd: if uses(3) {
            need("nd (or --nc)", nd)?
        } else {
            0..=0
        },
        nf,
        nk,
    };
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    // Read and prepare every input with the output.
    let opts = crate::identify_cmd::csv_options(a)?;
    let ds =
        read_csv(&a.data, &opts).map_err(|e| crate::output::csv_error(e, a.offers_resample))?;
    let mut warnings: Vec<String> = resample_warnings(&ds)
        .into_iter()
        .map(|w| format!("--resample, {}: {w}", a.data.display()))
        .collect();
    let base = prepare_options(a)?;
    let mut columns = Vec::with_capacity(m);
    let mut prepared = None;
    for name in &names {
        let mut po = base.clone();
        po.input = name.clone();
        let p = prepare(&ds, &po).map_err(|e| match &e {
            DataError::InvalidSplit { .. } | DataError::SplitOutOfRange { .. } => {
                bad_input(format!(
                    "--split {} on {} ({} samples): {e}",
                    a.split,
                    a.data.display(),
                    ds.len()
                ))
            }
            _ => bad_input(format!("{e} (file {}, input {name})", a.data.display())),
        })?;
        columns.push(p.u.clone());
        prepared.get_or_insert(p);
    }
    let p = prepared.expect("at least one input");
    if let Some(rcol) = &a.reference {
        let w = two_stage(a, &ds, &base, rcol, &names, &mut columns, p.n_estimation)?;
        warnings.push(w);
    }
    let u = Inputs::from_columns(columns).map_err(|e| ident_error(e, a))?;
    let rec = MisoRecord {
        y: &p.y,
        u: &u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let quiet = a.json.as_deref() == Some("-");
    if a.search {
        let mut r = search_miso(&rec, &space, &names, 25, a.max_iterations)
            .map_err(|e| ident_error(e, a))?;
        r.best.warnings.splice(0..0, warnings);
        if a.continuous {
            r.best = r.best.with_continuous();
        }
        if !quiet {
            crate::output::stdout(&render_search(&r, 15));
        }
        if let Some(j) = &a.json {
            emit_json(j, &r)?;
        }
    } else {
        let o = MisoOrders {
            na: *space.na.start(),
            nb: space.nb.iter().map(|r| *r.start()).collect(),
            nc: *space.nc.start(),
            nd: *space.nd.start(),
            nf: space.nf.iter().map(|r| *r.start()).collect(),
            nk: space.nk.iter().map(|r| *r.start()).collect(),
        };
        let mut r = identify_miso(&rec, structures[0], &o, &names, 25, a.max_iterations)
            .map_err(|e| ident_error(e, a))?;
        warnings.append(&mut r.warnings);
        r.warnings = warnings;
        if a.continuous {
            r = r.with_continuous();
        }
        if !quiet {
            crate::output::stdout(&render_model(&r));
        }
        if let Some(j) = &a.json {
            emit_json(j, &r)?;
        }
    }
    Ok(())
}

/// The text summary of a MISO model.
pub fn render_model(r: &MisoReport) -> String {
    let m = r.model();
    let mut s = format!(
        "{} {}  (Ts = {} s, inputs {})\n",
        r.structure.name().to_uppercase(),
        m.orders.label(r.structure),
        r.sample_time_s,
        r.inputs.join(", ")
    );
    for p in &r.parameters {
        s.push_str(&format!(
            "  {:<7} = {:>13.6e}  +/- {:.2e}\n",
            p.name, p.value, p.std
        ));
    }
    for (i, g) in r.static_gain.iter().enumerate() {
        s.push_str(&format!(
            "  {}: delay {} s, static gain {:.6e}\n",
            r.inputs[i],
            m.orders.nk[i] as f64 * r.sample_time_s,
            g
        ));
    }
    s.push_str(&format!(
        "  FIT (simulation): estimation {:.2} %, validation {}\n",
        r.fit_percent.estimation,
        r.fit_percent
            .validation
            .map(|v| format!("{v:.2} %"))
            .unwrap_or_else(|| "-".into())
    ));
    let rt = &r.residual_tests;
    s.push_str(&format!(
        "  residuals ({} data): whiteness {}, independence {}\n",
        rt.data,
        if rt.whiteness.pass { "pass" } else { "FAIL" },
        rt.independence
            .iter()
            .zip(&r.inputs)
            .map(|(t, n)| format!("{n} {}", if t.pass { "pass" } else { "FAIL" }))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    if r.estimation.covariance_ar_order > 0 {
        s.push_str(&format!("  covariance: {}\n", r.estimation.covariance));
    }
    for w in &r.warnings {
        s.push_str(&format!("  warning: {w}\n"));
    }
    s
}

/// The text table of a MISO search.
pub fn render_search(r: &MisoSearchReport, rows: usize) -> String {
    let mut s = format!(
        " rank  structure  orders                                  np  FIT val %  ({} candidates, ranked by {})\n",
        r.candidates.len(),
        r.ranked_by
    );
    for c in r.candidates.iter().take(rows) {
        let o = &c.orders;
        let label = MisoOrders {
            na: o.na,
            nb: o.nb.clone(),
            nc: o.nc,
            nd: o.nd,
            nf: o.nf.clone(),
            nk: o.nk.clone(),
        }
        .label(c.structure);
        s.push_str(&format!(
            " {:>4}  {:<9}  {:<38}  {:>2}  {:>9}  {}\n",
            c.rank,
            c.structure.name(),
            label,
            c.n_params,
            c.fit_validation
                .map(|v| format!("{v:.2}"))
                .unwrap_or_else(|| "-".into()),
            if c.admissible { "" } else { "not admissible" }
        ));
    }
    s.push_str("best:\n");
    s.push_str(&render_model(&r.best));
    s
}

/// Stage 1 of the two-stage method with several inputs: the inputs under control
/// (`--reference-inputs`, default the first) replaced by their projections on the reference
/// and the other inputs ([`canalid_ident::feedback::project_on_signals`]); the warning that
/// says so.
fn two_stage(
    a: &IdentifyArgs,
    ds: &canalid_data::Dataset,
    base: &canalid_data::PrepareOptions,
    rcol: &str,
    names: &[String],
    columns: &mut [Vec<f64>],
    n_estimation: usize,
) -> Result<String> {
    let mut po = base.clone();
    po.input = rcol.to_string();
    po.u0 = None;
    let pr = prepare(ds, &po).map_err(|e| {
        bad_input(format!(
            "--reference {rcol}: {e} (file {})",
            a.data.display()
        ))
    })?;
    let looped: Vec<usize> = match &a.reference_inputs {
        None => vec![0],
        Some(list) => {
            let mut out = Vec::new();
            for n in list.split(',').map(str::trim) {
                let i = names.iter().position(|x| x == n).ok_or_else(|| {
                    bad_input(format!(
                        "--reference-inputs {list}: `{n}` is not one of --input {}",
                        a.input
                    ))
                })?;
                if !out.contains(&i) {
                    out.push(i);
                }
            }
            out
        }
    };
    let ts = canalid_ident::feedback::two_stage_inputs(
        columns,
        names,
        &pr.u,
        rcol,
        &looped,
        n_estimation,
        a.reference_taps,
    )
    .map_err(|e| bad_input(format!("--reference {rcol}: {e}")))?;
    columns.clone_from_slice(&ts.columns);
    Ok(ts.note)
}
