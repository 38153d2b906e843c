//! `canalid identify --structure ss`: state-space models by N4SID, several inputs and
//! outputs.

use crate::bad_input;
use crate::identify_cmd::{ident_error, parse_range, prepare_options, IdentifyArgs};
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_data::{prepare, read_csv, resample_warnings, DataError};
use canalid_ident::subspace::{
    identify_ss, Refinement, SsRecord, SsReport, SubspaceOptions, Weighting,
};
use std::path::Path;

fn names(flag: &str, text: &str) -> Result<Vec<String>> {
    let names: Vec<String> = text.split(',').map(|s| s.trim().to_string()).collect();
    if names.iter().any(String::is_empty) {
        return Err(bad_input(format!(
            "--{flag} {text}: an empty channel name; give the columns separated by commas"
        )));
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(bad_input(format!("--{flag} {text}: `{n}` is given twice")));
        }
    }
    Ok(names)
}

/// Runs `identify --structure ss`.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    let inputs = names("input", &a.input)?;
    let outputs = names("output", &a.output)?;
    for (flag, given) in [
        ("--search", a.search),
        ("--validation-data", a.validation_data.is_some()),
        ("--plot", a.plot.is_some()),
        ("--u0", a.u0.is_some()),
        ("--y0", a.y0.is_some()),
        ("--recursive", a.recursive.is_some()),
        ("--continuous", a.continuous),
        ("--na", a.na.is_some()),
        ("--nb", a.nb.is_some()),
        ("--nc", a.nc.is_some()),
        ("--nd", a.nd.is_some()),
        ("--nf", a.nf.is_some()),
        ("--rank-by", a.rank_by != "fit"),
        ("--reference", a.reference.is_some()),
    ] {
        if given {
            return Err(bad_input(format!(
                "{flag} does not apply to --structure ss (a state-space model takes --nx, --nk \
                 and --block-rows; a range --nx LO..HI chooses the order)"
            )));
        }
    }
    if a.detrend == "linear" {
        return Err(bad_input(
            "--detrend linear is not available with --structure ss; use --detrend offset (the default), mean or none",
        ));
    }
    let nx_text = a.nx.as_deref().ok_or_else(|| {
        bad_input("--structure ss needs the state order: --nx N, or --nx LO..HI to choose it")
    })?;
    let nx = parse_range("nx", nx_text, true)?;
    if *nx.start() == 0 {
        return Err(bad_input(format!(
            "--nx {nx_text}: a state-space model has at least one state"
        )));
    }
    let nk: Vec<usize> = match a.nk.as_deref() {
        None => vec![1; inputs.len()],
        Some(t) => crate::miso_cmd::per_input("nk", t, inputs.len(), false)?
            .into_iter()
            .map(|r| *r.start())
            .collect(),
    };
    if a.block_rows == Some(0) || a.block_rows == Some(1) {
        return Err(bad_input(
            "--block-rows: the Hankel matrices need at least 2 block rows",
        ));
    }
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    let opts = crate::identify_cmd::csv_options(a)?;
    let ds =
        read_csv(&a.data, &opts).map_err(|e| crate::output::csv_error(e, a.offers_resample))?;
    let mut warnings: Vec<String> = resample_warnings(&ds)
        .into_iter()
        .map(|w| format!("--resample, {}: {w}", a.data.display()))
        .collect();
    let base = prepare_options(a)?;
    let prep = |input: &str, output: &str| {
        let mut po = base.clone();
        po.input = input.to_string();
        po.output = output.to_string();
        prepare(&ds, &po).map_err(|e| match &e {
            DataError::InvalidSplit { .. } | DataError::SplitOutOfRange { .. } => {
                bad_input(format!(
                    "--split {} on {} ({} samples): {e}",
                    a.split,
                    a.data.display(),
                    ds.len()
                ))
            }
            _ => bad_input(format!(
                "{e} (file {}, input {input}, output {output})",
                a.data.display()
            )),
        })
    };
    let mut u = Vec::new();
    let mut first = None;
    for name in &inputs {
        let p = prep(name, &outputs[0])?;
        u.push(p.u.clone());
        first.get_or_insert(p);
    }
    let p0 = first.expect("at least one input");
    let mut y = vec![p0.y.clone()];
    for name in &outputs[1..] {
        y.push(prep(&inputs[0], name)?.y);
    }
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: p0.n_estimation,
        sample_time_s: p0.sample_time_s,
    };
    let weighting = match &a.weighting {
        None => Weighting::default(),
        Some(w) => w
            .parse::<Weighting>()
            .map_err(|_| bad_input(format!("--weighting {w}: one of n4sid, moesp, cva")))?,
    };
    let refine = match &a.refine {
        None => Refinement::None,
        Some(r) => r.parse::<Refinement>().map_err(|_| {
            bad_input(format!(
                "--refine {r}: the refinement of a subspace estimate is pem (the \
                 prediction-error method)"
            ))
        })?,
    };
    let sopts = SubspaceOptions {
        nx,
        nk,
        block_rows: a.block_rows,
        weighting,
        refine,
    };
    let mut r = identify_ss(&rec, &sopts, &inputs, &outputs).map_err(|e| ident_error(e, a))?;
    warnings.append(&mut r.warnings);
    r.warnings = warnings;
    if a.json.as_deref() != Some("-") {
        crate::output::stdout(&render(&r));
    }
    if let Some(j) = &a.json {
        emit_json(j, &r)?;
    }
    Ok(())
}

/// The text summary of a subspace model.
pub fn render(r: &SsReport) -> String {
    let mut s = format!(
        "SS nx={}  ({}, Ts = {} s, inputs {} with nk {:?}, outputs {}, {} block rows)\n",
        r.nx,
        r.method.to_uppercase(),
        r.sample_time_s,
        r.inputs.join(", "),
        r.nk,
        r.outputs.join(", "),
        r.block_rows
    );
    let sv: Vec<String> = r
        .singular_values
        .iter()
        .take(12)
        .map(|v| format!("{v:.3e}"))
        .collect();
    s.push_str(&format!("  singular values: {}\n", sv.join(" ")));
    if let Some(oc) = &r.order_choice {
        let f: Vec<String> = oc
            .orders
            .iter()
            .zip(&oc.fit_validation)
            .map(|(n, f)| match f {
                Some(f) => format!("{n}: {f:.2}"),
                None => format!("{n}: -"),
            })
            .collect();
        s.push_str(&format!(
            "  order choice: {} (validation FIT % by order {}; singular-value gap at {}; {})\n",
            oc.chosen,
            f.join(", "),
            oc.gap_order,
            oc.rule
        ));
    }
    if let Some(rf) = &r.refinement {
        let cost = |c: Option<f64>| c.map_or_else(|| "-".to_string(), |v| format!("{v:.6e}"));
        s.push_str(&format!(
            "  refinement: {} ({} iterations, V {} -> {}, {}; {})\n",
            rf.method.to_uppercase(),
            rf.iterations,
            cost(rf.cost_initial),
            cost(rf.cost_final),
            if rf.converged {
                "converged"
            } else {
                "not converged"
            },
            rf.stop_reason
        ));
    }
    let poles: Vec<String> = r
        .poles
        .iter()
        .map(|p| format!("{:.4}{:+.4}j", p[0], p[1]))
        .collect();
    s.push_str(&format!(
        "  poles: {}{}\n",
        poles.join(", "),
        if r.stable { "" } else { "  (UNSTABLE)" }
    ));
    for (o, name) in r.outputs.iter().enumerate() {
        s.push_str(&format!(
            "  {name}: FIT (simulation) estimation {:.2} %, validation {}; one-step prediction {:.2} %\n",
            r.fit_percent.estimation[o],
            r.fit_percent
                .validation
                .as_ref()
                .map(|v| format!("{:.2} %", v[o]))
                .unwrap_or_else(|| "-".into()),
            r.fit_percent.prediction[o]
        ));
    }
    for w in &r.warnings {
        s.push_str(&format!("  warning: {w}\n"));
    }
    s
}
