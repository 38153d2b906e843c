//! `canalid uncertainty`: the model set U_p of paper 000's eq. (2), confidence bands on the
//! step and frequency responses, and ellipses of parameter pairs.

use crate::bad_input;
use crate::output::{check_plot_path, check_writable, emit_json};
use anyhow::{Context, Result};
use canalid_ident::uncertainty::{uncertainty, Band};
use canalid_report::{line_plot, LinePlot, Series};
use std::path::{Path, PathBuf};

/// Arguments of `canalid uncertainty`.
#[derive(clap::Args, Debug)]
pub struct UncertaintyArgs {
    /// A model with its covariance (identify JSON, or a search's `best`).
    #[arg(long, value_name = "MODEL.json")]
    pub model: PathBuf,
    /// Probability of the set and of the bands.
    #[arg(long, default_value_t = 0.95)]
    pub probability: f64,
    /// Parameter vectors drawn for the bands.
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Step-response horizon, s (default: 1.5 times the model's 2 % settling time, at least
    /// 20 samples).
    #[arg(long)]
    pub horizon: Option<f64>,
    /// Parameter pairs for ellipses, e.g. `a1,a2` (repeat the flag).
    #[arg(long, value_name = "P1,P2")]
    pub pair: Vec<String>,
    /// Seed of the sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the result as JSON to FILE or `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the step response with its band (.svg/.png).
    #[arg(long, value_name = "FILE")]
    pub plot_step: Option<PathBuf>,
    /// Figure of the magnitude response with its band (.svg/.png).
    #[arg(long, value_name = "FILE")]
    pub plot_bode: Option<PathBuf>,
    /// Figure of the parameter ellipses (.svg/.png).
    #[arg(long, value_name = "FILE")]
    pub plot_ellipses: Option<PathBuf>,
}

fn band_series(b: &Band, x: &[f64], what: &str) -> Vec<Series> {
    vec![
        Series {
            label: format!("nominal {what}"),
            x: x.to_vec(),
            y: b.nominal.clone(),
        },
        Series {
            label: "lower bound".into(),
            x: x.to_vec(),
            y: b.lower.clone(),
        },
        Series {
            label: "upper bound".into(),
            x: x.to_vec(),
            y: b.upper.clone(),
        },
    ]
}

pub fn run(a: UncertaintyArgs) -> Result<()> {
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    for p in [&a.plot_step, &a.plot_bode, &a.plot_ellipses]
        .into_iter()
        .flatten()
    {
        check_plot_path(p)?;
    }
    if !(a.probability > 0.0 && a.probability < 1.0) {
        return Err(bad_input(format!(
            "--probability {}: give a probability strictly between 0 and 1",
            a.probability
        )));
    }
    if a.samples > 100_000 {
        // The sd of an estimated 2.5 % quantile's probability with 1e5 draws is 0.05 %:
        // more draws change nothing a band shows, and cost time without bound.
        return Err(bad_input(format!(
            "--samples {}: percentiles need at most 100000 samples (the 2.5 % quantile is then within 0.05 % of its probability)",
            a.samples
        )));
    }
    if a.samples < 20 {
        return Err(bad_input(format!(
            "--samples {}: percentiles need at least 20 samples",
            a.samples
        )));
    }
    let (m, cov) = crate::convert_cmd::load_model(&a.model)?;
    let Some(cov) = cov.filter(|c| c.iter().all(|v| v.is_finite())) else {
        return Err(bad_input(format!(
            "{}: the model has no finite covariance (missing, or some parameters not identifiable), so no model set",
            a.model.display()
        )));
    };
    if !m.is_stable() {
        // Its step grows without bound (4.9e60 over the horizon) and the bands of its samples
        // are not defined: an analysis that cannot be done, not numbers.
        return Err(anyhow::anyhow!(
            "{}: the model is unstable (a root of A F lies on or outside the unit circle): its step response has no final value, so the model set has no step or gain bands; identify a stable model (see `canalid identify --search`)",
            a.model.display()
        ));
    }
    let names = m.parameter_names();
    let mut pairs = Vec::new();
    for p in &a.pair {
        let parts: Vec<&str> = p.split(',').map(str::trim).collect();
        let idx = |n: &str| names.iter().position(|x| x == n);
        match parts.as_slice() {
            [x, y] => match (idx(x), idx(y)) {
                (Some(i), Some(j)) if i != j => pairs.push((i, j)),
                _ => {
                    return Err(bad_input(format!(
                        "--pair {p}: name two different parameters of the model ({})",
                        names.join(", ")
                    )))
                }
            },
            _ => {
                return Err(bad_input(format!(
                    "--pair {p}: give two names separated by a comma, e.g. a1,a2"
                )))
            }
        }
    }
    let horizon = a.horizon.unwrap_or_else(|| m.step_horizon_s());
    if !(horizon.is_finite() && horizon > 0.0) {
        return Err(bad_input(format!(
            "--horizon {horizon}: the step-response horizon must be a positive number of seconds"
        )));
    }
    // The band holds every sample's step response over the horizon.
    crate::limits::check(
        if a.horizon.is_some() {
            "--samples, --horizon"
        } else {
            "--samples"
        },
        "the step band (samples x horizon steps)",
        a.samples as f64 * (horizon / m.sample_time_s + 1.0),
        crate::limits::MAX_VALUES,
        "values",
    )?;
    let r = uncertainty(&m, &cov, a.probability, a.samples, horizon, &pairs, a.seed).ok_or_else(
        || {
            bad_input(format!(
                "{}: the covariance is not positive definite",
                a.model.display()
            ))
        },
    )?;
    if a.json.as_deref() != Some("-") {
        let last = r.step.x.len() - 1;
        say!(
            "Model set U_p: {} parameters, probability {}, rho = {:.4} (chi-square quantile)",
            r.dof,
            r.probability,
            r.rho
        );
        say!(
            "Step response at {:.0} s: {:.5} in [{:.5}, {:.5}] ({} of {} samples unstable, dropped)",
            r.step.x[last],
            r.step.nominal[last],
            r.step.lower[last],
            r.step.upper[last],
            r.unstable_samples,
            r.samples
        );
    }
    if let Some(j) = &a.json {
        emit_json(j, &r)?;
    }
    let pct = (100.0 * a.probability).round();
    if let Some(p) = &a.plot_step {
        line_plot(
            p,
            &LinePlot {
                title: format!("Unit step response with its {pct} % band"),
                x_label: "Time (s)".into(),
                y_label: "Output per unit input".into(),
                series: band_series(&r.step, &r.step.x, "step"),
                vlines: vec![],
            }
            .with_auto_time_axis(),
        )
        .with_context(|| format!("cannot draw {}", p.display()))?;
    }
    if let Some(p) = &a.plot_bode {
        let lw: Vec<f64> = r.magnitude_db.x.iter().map(|w| w.log10()).collect();
        line_plot(
            p,
            &LinePlot {
                title: format!("Magnitude response with its {pct} % band"),
                x_label: "log10 frequency (rad/s)".into(),
                y_label: "Magnitude (dB)".into(),
                series: band_series(&r.magnitude_db, &lw, "|G|"),
                vlines: vec![],
            },
        )
        .with_context(|| format!("cannot draw {}", p.display()))?;
    }
    if let Some(p) = &a.plot_ellipses {
        if r.ellipses.is_empty() {
            return Err(bad_input("--plot-ellipses needs at least one --pair"));
        }
        for e in &r.ellipses {
            let path = if r.ellipses.len() == 1 {
                p.clone()
            } else {
                crate::output::sibling(p, &format!("{}-{}", e.pair[0], e.pair[1]))
            };
            line_plot(
                &path,
                &LinePlot {
                    title: format!(
                        "{pct} % confidence ellipse of ({}, {})",
                        e.pair[0], e.pair[1]
                    ),
                    x_label: e.pair[0].clone(),
                    y_label: e.pair[1].clone(),
                    series: vec![
                        Series {
                            label: "ellipse".into(),
                            x: e.x.clone(),
                            y: e.y.clone(),
                        },
                        {
                            // A small cross at the estimate (a one-point line would not show).
                            let span = |v: &[f64]| {
                                v.iter().fold(f64::NEG_INFINITY, |m: f64, x| m.max(*x))
                                    - v.iter().fold(f64::INFINITY, |m: f64, x| m.min(*x))
                            };
                            let (dx, dy) = (0.04 * span(&e.x), 0.04 * span(&e.y));
                            let (cx, cy) = (e.center[0], e.center[1]);
                            Series {
                                label: "estimate".into(),
                                x: vec![cx - dx, cx + dx, f64::NAN, cx, cx],
                                y: vec![cy, cy, f64::NAN, cy - dy, cy + dy],
                            }
                        },
                    ],
                    vlines: vec![],
                },
            )
            .with_context(|| format!("cannot draw {}", path.display()))?;
        }
    }
    Ok(())
}
