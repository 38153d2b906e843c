//! `canalid demo`: the embedded example of paper 000.

use crate::bad_input;
use crate::identify_cmd::{figures, render_search};
use crate::output::{check_writable, emit_json};
use anyhow::{Context, Result};
use canalid_data::write_csv;
use canalid_data::Prepared;
use canalid_ident::synthetic::{bocal_experiment, paper000_eq17};
use canalid_ident::{search, IdentifyOptions, Record, SearchSpace, Structure};
use canalid_study::figures::best_per_structure;
use std::path::PathBuf;

/// Arguments of `canalid demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Folder for the data, the JSON result and the figures (created if missing).
    #[arg(long, default_value = "canalid-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Seed of the PRBS and of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after the paper-000 search and its figures: do not write and run the embedded
    /// study (report.html). For scripts and tests that only need the data.
    #[arg(long)]
    pub no_study: bool,
    /// Write into an --out folder that holds files the demo did not write, or that were
    /// edited since (an edited study.toml): without it such a folder is refused.
    #[arg(long)]
    pub force: bool,
}

/// The files the demo writes itself (the study's report adds its own).
const DEMO_FILES: [&str; 9] = [
    "bocal-prbs.csv",
    "search.json",
    "compare.svg",
    "compare.png",
    "compare-residuals.svg",
    "compare-residuals.png",
    "study.toml",
    "bocal-slower.csv",
    "bocal-faster.csv",
];

pub fn run(a: DemoArgs) -> Result<()> {
    let mut own: Vec<&str> = DEMO_FILES.to_vec();
    own.extend(canalid_study::report::REPORT_NAMES);
    crate::run_cmd::check_folder(&a.out, &own, a.force, "--out")?;
    std::fs::create_dir_all(&a.out).map_err(|e| {
        bad_input(format!(
            "--out {}: cannot create the folder ({e})",
            a.out.display()
        ))
    })?;
    let data_path = a.out.join("bocal-prbs.csv");
    check_writable(&data_path, "--out")?;
    let truth = paper000_eq17();
    let exp = bocal_experiment(a.seed).context("cannot generate the PRBS")?;
    say!(
        "Paper 000, eq. (17): ARMAX(2,2,2,6) at 60 s, true A = {:?}, B = {:?}, C = {:?}",
        truth.a,
        truth.b,
        truth.c
    );
    say!(
        "Experiment: PRBS +-100 cm on multiples of 600 s (holds <= 3000 s), 7 h at 60 s ({} samples), innovations N(0, 0.05^2), seed {}",
        exp.u.len(),
        a.seed
    );
    let ds = canalid_study::demo::nominal_dataset(a.seed)?;
    write_csv(&data_path, &ds, Some("time_s")).context("cannot write the data")?;
    say!("Data written to {}", data_path.display());
    say!(
        "The same analysis from the command line:\n  canalid identify --data {} --input gate_cm --output level --time time_s --structure arx,oe,armax --na 1..3 --nb 1..3 --nc 1..2 --nk 3..12 --search --split 300 --detrend none\n",
        data_path.display()
    );

    // The data are generated in deviation variables: no offset to remove.
    let n_est = 300;
    let rec = Record {
        y: &exp.y,
        u: &exp.u,
        n_estimation: n_est,
        sample_time_s: 60.0,
    };
    let structures = vec![Structure::Arx, Structure::Oe, Structure::Armax];
    let space = SearchSpace {
        structures: structures.clone(),
        na: 1..=3,
        nb: 1..=3,
        nc: 1..=2,
        nd: 0..=0,
        nf: 1..=3,
        nk: 3..=12,
    };
    let opts = IdentifyOptions::default();
    let t0 = std::time::Instant::now();
    let report = search(&rec, &space, &opts).context("the search failed")?;
    let elapsed = t0.elapsed();
    crate::output::stdout(&render_search(&report, 15));
    say!(
        "\nSearch of {} candidates took {:.1} ms on {} threads.",
        report.candidates.len(),
        elapsed.as_secs_f64() * 1e3,
        rayon::current_num_threads()
    );
    let b = &report.best;
    say!(
        "Chosen delay: nk = {} samples ({} s); the paper's is 360 s.",
        b.orders.nk,
        b.orders.nk as f64 * 60.0
    );
    // The paper's structure, read in continuous time (eq. 18 of paper 000).
    let paper_orders = canalid_ident::Orders {
        na: 2,
        nb: 2,
        nc: 2,
        nk: 6,
        ..Default::default()
    };
    if let Ok(m) = canalid_ident::identify(&rec, Structure::Armax, paper_orders, &opts)
        .and_then(|m| m.with_continuous())
    {
        say!("\nThe paper's structure, ARMAX(2,2,2,6), on these data:");
        crate::output::stdout(&crate::identify_cmd::render_model(&m));
        say!(
            "Paper 000 prints K = 0.03375, T1 = 880.79 s, T2 = 81.27 s, tau = 360 s (eq. 18). From its own eq. (17) the\n\
             exact ZOH reading gives K = 0.0401, T1 = 880.3 s, T2 = 81.26 s, a zero with T = 504 s and a delay of 300 s:\n\
             the printed gain does not follow from eq. (17), and eq. (18) drops the zero (see canalid-ident::continuous)."
        );
    }
    emit_json(
        a.out.join("search.json").to_string_lossy().as_ref(),
        &report,
    )?;
    let prepared = Prepared {
        time_s: ds.time_s(),
        y: exp.y.clone(),
        u: exp.u.clone(),
        n_estimation: n_est,
        sample_time_s: 60.0,
        y_offset: vec![0.0; exp.y.len()],
        u_offset: vec![0.0; exp.u.len()],
    };
    let per = best_per_structure(&rec, &structures, &report, &opts);
    for ext in ["svg", "png"] {
        figures(
            &a.out.join(format!("compare.{ext}")),
            &prepared,
            &rec,
            &per,
            b,
        )?;
    }
    say!(
        "Results in {}: bocal-prbs.csv, search.json, compare.svg/png, compare-residuals.svg/png",
        a.out.display()
    );
    if a.no_study {
        // The manifest of what was written (the report of an earlier full demo, which no
        // longer matches these data, is removed).
        canalid_report::folder::write_folder(&a.out, &[], &DEMO_FILES[..6], 0)?;
        return Ok(());
    }
    study(&a)
}

/// The embedded study: the demo's experiment and two synthetic operating points, eq. (17)'s
/// structure with its delay searched, the model set and a PI checked on it
/// ([`canalid_study::demo`]); `canalid run` on it.
fn study(a: &DemoArgs) -> Result<()> {
    let study_file = canalid_study::demo::write_operating_points_and_study(&a.out, a.seed)?;
    say!(
        "\nThe embedded study ({}): the nominal experiment and two synthetic operating points,\neq. (17)'s structure with its delay searched on each, the model set (eq. 20), a PI tuned on the\nnominal SOPDT and a robust PI checked on the set. The same from the command line:\n  canalid run {} --out {}\n",
        study_file.display(),
        study_file.display(),
        a.out.display()
    );
    let report = crate::run_cmd::run_study(&study_file, &a.out, None, false, &DEMO_FILES)?;
    crate::run_cmd::finish(&report, &a.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_manifest_names_every_data_file_of_the_study() {
        for f in canalid_study::demo::FILES {
            assert!(DEMO_FILES.contains(&f), "{f}");
        }
    }
}
