//! The rendering of a [`StudyReport`]: the HTML page ([`render`]: one self-contained file,
//! style and SVG figures inline) and a text summary ([`summary`]), both functions of the
//! report alone (compute and render are separate).

use crate::report::{ControllerResult, Evaluation, ExperimentResult, Outcome, StudyReport};
use canalid_report::html::{render as render_html, Block, Cell, Document, Section, Table, Tone};

/// A number with four significant digits (scientific outside 1e-3..1e6).
fn num(x: f64) -> String {
    if !x.is_finite() {
        // report.json holds null here (JSON has no infinity): the page says "none", never
        // "inf" or "NaN".
        return "none".into();
    }
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e6).contains(&a) {
        let decimals = (3 - a.log10().floor() as i64).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// `C(s) = Kp + Ki/s` with four significant digits.
pub fn pi_text(kp: f64, ki: f64) -> String {
    format!("C(s) = {} + {}/s", num(kp), num(ki))
}

fn opt(x: Option<f64>, none: &str) -> String {
    x.map(num).unwrap_or_else(|| none.into())
}

fn pm(x: f64, sd: Option<f64>) -> String {
    match sd {
        Some(s) if s.is_finite() => format!("{} ± {}", num(x), num(s)),
        _ => num(x),
    }
}

fn pass(ok: bool) -> Cell {
    if ok {
        Cell::toned("pass", Tone::Good)
    } else {
        Cell::toned("FAIL", Tone::Bad)
    }
}

fn failed_note<T>(what: &str, o: &Outcome<T>) -> Option<Block> {
    match o {
        Outcome::Ok(_) => None,
        Outcome::Failed { reason } => {
            Some(Block::Note(Tone::Bad, format!("{what} failed: {reason}")))
        }
        Outcome::Skipped { reason } => Some(Block::Note(
            Tone::Warning,
            format!("{what} was not done: {reason}"),
        )),
    }
}

/// The figure `file` of the report, inlined; `None` when the run did not draw it.
fn figure(r: &StudyReport, file: &Option<String>, caption: String) -> Option<Block> {
    let f = file.as_ref()?;
    let svg = r.figure_svg(f)?.to_string();
    Some(Block::Figure {
        svg,
        caption: format!("{caption} ({f})"),
    })
}

fn model_label(e: &ExperimentResult) -> String {
    match &e.model {
        Some(m) => format!(
            "{} {}",
            m.structure.name().to_uppercase(),
            m.orders.label(m.structure)
        ),
        None => "no model".into(),
    }
}

/// The HTML page of the report, with its figures inlined.
pub fn render(r: &StudyReport) -> String {
    let mut sections: Vec<Section> = crate::verdict::verdict_section(r).into_iter().collect();
    sections.extend([
        summary_section(r),
        experiments_section(r),
        search_section(r),
        models_section(r),
        continuous_section(r),
        uncertainty_section(r),
        model_set_section(r),
        controller_section(r),
        crate::closed_loop_step::section(&r.closed_loop, r),
        commands_section(r),
        files_section(r),
    ]);
    render_html(&Document {
        title: format!("Study: {}", r.study.name),
        subtitle: Some(format!(
            "{}{} — {} experiment(s); canalid {}",
            r.study.file,
            r.study
                .description
                .as_ref()
                .map(|d| format!(": {d}"))
                .unwrap_or_default(),
            r.experiments.len(),
            r.canalid_version
        )),
        sections,
        footer: Some(format!(
            "Written by canalid {} (report.json schema {}: every number of this page, keys in crates/cli/STUDY.md). FIT % = 100 (1 - |y - ŷ| / |y - mean y|) on the validation data by simulation, initial state estimated; settling time: the last time outside the band.",
            r.canalid_version, r.schema_version
        )),
    })
}

fn summary_section(r: &StudyReport) -> Section {
    let mut b = Vec::new();
    // Never a green banner over a controller that misses its specification: with a
    // controller step, green needs a recommendation.
    let unrecommended = r.controller.ok().is_some_and(|c| c.recommended.is_none());
    if r.failures.is_empty() && !unrecommended {
        b.push(Block::Note(
            Tone::Good,
            "Every step gave its result.".into(),
        ));
    } else {
        b.push(Block::Note(
            Tone::Bad,
            format!(
                "{} step(s) failed; they are marked below and give no numbers.",
                r.failures.len()
            ),
        ));
        b.push(Block::List(r.failures.clone()));
    }
    let mut rows = Vec::new();
    for e in &r.experiments {
        let fit = e
            .model
            .as_ref()
            .and_then(|m| m.fit_percent.validation)
            .map(|f| format!("{f:.2} %"))
            .unwrap_or_else(|| "-".into());
        let cont = e
            .model
            .as_ref()
            .and_then(|m| m.continuous.as_ref())
            .map(|c| {
                format!(
                    "K = {}, T = {} s, delay {} s",
                    num(c.gain),
                    c.pole_time_constants_s
                        .iter()
                        .map(|t| num(*t))
                        .collect::<Vec<_>>()
                        .join(", "),
                    num(c.delay_s)
                )
            });
        rows.push(vec![
            Cell::new(e.name.clone()),
            Cell::new(e.operating_point.clone().unwrap_or_default()),
            match &e.model {
                Some(_) => Cell::new(model_label(e)),
                None => Cell::toned("search failed", Tone::Bad),
            },
            Cell::new(fit),
            match cont {
                Some(c) => Cell::new(c),
                None => Cell::toned("no continuous reading", Tone::Bad),
            },
        ]);
    }
    b.push(Block::Table(Table {
        caption: Some("Chosen model per experiment".into()),
        header: vec![
            "experiment".into(),
            "operating point".into(),
            "model".into(),
            "FIT val".into(),
            "continuous".into(),
        ],
        rows,
    }));
    if let Some(c) = r.controller.ok() {
        let mut items = Vec::new();
        if let Some(p) = c.nominal_pi.ok() {
            items.push(format!(
                "Nominal PI: {} (w_c = {} rad/s), settling {} s on the nominal identified model",
                pi_text(p.kp, p.ki),
                num(p.wc),
                opt(p.settling_time_s, "-")
            ));
        }
        if let Some(p) = c.robust_pi.ok() {
            items.push(format!(
                "Robust PI: {}, worst-case settling {} s over the model set",
                pi_text(p.kp, p.ki),
                num(p.worst_settling_time_s)
            ));
        }
        b.push(Block::List(items));
    }
    if !r.warnings.is_empty() {
        b.push(Block::Heading(format!("Warnings ({})", r.warnings.len())));
        b.push(Block::List(r.warnings.clone()));
    }
    Section {
        id: "summary".into(),
        title: "Summary".into(),
        blocks: b,
    }
}

fn experiments_section(r: &StudyReport) -> Section {
    let rows = r
        .experiments
        .iter()
        .map(|e| {
            let s = &e.summary;
            vec![
                Cell::new(e.name.clone()),
                Cell::new(
                    [
                        e.operating_point.clone(),
                        e.flow_m3s.map(|q| format!("{} m3/s", num(q))),
                    ]
                    .into_iter()
                    .flatten()
                    .collect::<Vec<_>>()
                    .join(", "),
                ),
                Cell::new(e.data.clone()),
                Cell::new(s.samples.to_string()),
                Cell::new(num(s.sample_time_s)),
                Cell::new(num(s.duration_s)),
                Cell::new(format!("{} / {}", s.n_estimation, s.n_validation)),
                Cell::new(format!(
                    "{}: [{}, {}], mean {}",
                    e.input,
                    num(s.input.min),
                    num(s.input.max),
                    num(s.input.mean)
                )),
                Cell::new(format!(
                    "{}: [{}, {}], mean {}",
                    e.output,
                    num(s.output.min),
                    num(s.output.max),
                    num(s.output.mean)
                )),
                Cell::new(format!(
                    "{} (u0 {}, y0 {})",
                    s.detrend,
                    num(s.input_offset),
                    num(s.output_offset)
                )),
            ]
        })
        .collect();
    let mut blocks = vec![
        Block::Paragraph("The data of each experiment as read, and its split into an estimation and a validation part. The detrending is computed on the estimation part (u0, y0: means of what was removed).".into()),
        Block::Table(Table {
            caption: None,
            header: ["experiment", "operating point", "data", "samples", "Ts (s)", "duration (s)", "estimation / validation", "input", "output", "detrend"]
                .map(String::from)
                .to_vec(),
            rows,
        }),
    ];
    for e in &r.experiments {
        blocks.extend(figure(
            r,
            &e.figures.data,
            format!(
                "{}: the raw data, input {} and output {} as read, the validation part after the dashed line",
                e.name, e.input, e.output
            ),
        ));
    }
    Section {
        id: "experiments".into(),
        title: "Experiments".into(),
        blocks,
    }
}

fn search_section(r: &StudyReport) -> Section {
    let mut b = vec![Block::Paragraph(
        "The search of `canalid identify --search` on each experiment: every structure, order and delay of the grid, estimated on the estimation part and ranked (the ten best shown; the full table is in report.json).".into(),
    )];
    for e in &r.experiments {
        b.push(Block::Heading(e.name.clone()));
        if let Some(d) = &e.disturbances {
            b.push(Block::Paragraph(format!(
                "Measured disturbances: the inputs {} were first identified jointly by the search of `canalid identify --input {} --search` ({} candidates, chosen {}, delays {:?} samples, static gains {}, validation FIT {}). The simulated responses of {} were subtracted from the output; the search below is of {} on what remains.",
                d.inputs.join(", "),
                d.inputs.join(","),
                d.n_candidates,
                d.label,
                d.nk,
                d.static_gains
                    .iter()
                    .map(|g| num(*g))
                    .collect::<Vec<_>>()
                    .join(", "),
                d.fit_validation.map_or("-".to_string(), |f| format!("{f:.1} %")),
                d.inputs[1..].join(", "),
                e.input
            )));
        }
        match &e.search {
            Outcome::Ok(s) => {
                b.push(Block::Paragraph(format!(
                    "{} candidates ranked by {}{}.",
                    s.n_candidates,
                    s.ranked_by,
                    if s.n_failed > 0 {
                        format!(
                            "; {} could not be estimated (listed in report.json with their error)",
                            s.n_failed
                        )
                    } else {
                        String::new()
                    }
                )));
                let rows = s
                    .candidates
                    .iter()
                    .take(10)
                    .map(|c| {
                        vec![
                            Cell::new(c.rank.to_string()),
                            Cell::new(c.structure.name()),
                            Cell::new(c.orders.label(c.structure)),
                            Cell::new(c.n_params.to_string()),
                            Cell::new(opt(c.fit_validation, "-")),
                            Cell::new(opt(c.fit_estimation, "-")),
                            Cell::new(
                                c.rank_aic
                                    .map(|v| v.to_string())
                                    .unwrap_or_else(|| "-".into()),
                            ),
                            Cell::new(
                                c.rank_mdl
                                    .map(|v| v.to_string())
                                    .unwrap_or_else(|| "-".into()),
                            ),
                            match (&c.error, c.residual_tests_pass) {
                                (Some(err), _) => Cell::toned(format!("failed: {err}"), Tone::Bad),
                                (None, Some(true)) => Cell::toned("pass", Tone::Good),
                                (None, Some(false)) => Cell::toned("fail", Tone::Warning),
                                _ => Cell::new("-"),
                            },
                            if c.converged {
                                Cell::new("yes")
                            } else {
                                Cell::toned("no", Tone::Warning)
                            },
                        ]
                    })
                    .collect();
                b.push(Block::Table(Table {
                    caption: None,
                    header: [
                        "rank",
                        "structure",
                        "orders",
                        "np",
                        "FIT val %",
                        "FIT est %",
                        "AIC rank",
                        "MDL rank",
                        "residuals",
                        "converged",
                    ]
                    .map(String::from)
                    .to_vec(),
                    rows,
                }));
            }
            o => b.extend(failed_note("The search", o)),
        }
    }
    Section {
        id: "search".into(),
        title: "Identification: the search".into(),
        blocks: b,
    }
}

fn models_section(r: &StudyReport) -> Section {
    let mut b = Vec::new();
    for e in &r.experiments {
        b.push(Block::Heading(format!("{}: {}", e.name, model_label(e))));
        let Some(m) = &e.model else {
            b.extend(failed_note("The search", &e.search));
            continue;
        };
        let f = &m.fit_percent;
        b.push(Block::Paragraph(format!(
            "Ts = {} s, delay nk = {} samples ({} s). FIT by simulation (initial state {}): estimation {:.2} %, validation {}. FIT of the {}-step prediction: estimation {:.2} %, validation {}.",
            num(m.sample_time_s),
            m.orders.nk,
            num(m.orders.nk as f64 * m.sample_time_s),
            f.initial_condition.name(),
            f.estimation,
            f.validation.map(|v| format!("{v:.2} %")).unwrap_or_else(|| "-".into()),
            f.prediction.horizon,
            f.prediction.estimation,
            f.prediction.validation.map(|v| format!("{v:.2} %")).unwrap_or_else(|| "-".into()),
        )));
        if m.estimation.converged {
            b.push(Block::Note(
                Tone::Good,
                format!(
                    "Estimate: {} ({}, {} iterations).",
                    m.estimation.method, m.estimation.stop_description, m.estimation.iterations
                ),
            ));
        } else {
            b.push(Block::Note(
                Tone::Bad,
                format!("The estimate did not converge: {} ({} iterations); its numbers are those of the last iterate.", m.estimation.stop_description, m.estimation.iterations),
            ));
        }
        b.push(Block::Table(Table {
            caption: Some("Parameters (standard deviations from the covariance)".into()),
            header: vec!["parameter".into(), "value".into(), "std".into()],
            rows: m
                .parameters
                .iter()
                .map(|p| {
                    vec![
                        Cell::new(p.name.clone()),
                        Cell::new(format!("{:.6e}", p.value)),
                        if p.std.is_finite() {
                            Cell::new(format!("{:.2e}", p.std))
                        } else {
                            Cell::toned("not identifiable", Tone::Bad)
                        },
                    ]
                })
                .collect(),
        }));
        let rt = &m.residual_tests;
        b.push(Block::Table(Table {
            caption: Some(format!(
                "Residual tests ({} data, {} residuals, {} lags, {:.0} %)",
                rt.data,
                rt.n,
                rt.max_lag,
                100.0 * rt.confidence
            )),
            header: vec!["test".into(), "statistic".into(), "verdict".into()],
            rows: vec![
                vec![
                    Cell::new("whiteness (autocorrelation)"),
                    Cell::new(format!(
                        "{} lags outside ±{:.3}",
                        rt.whiteness.lags_outside.len(),
                        rt.whiteness.bound
                    )),
                    pass(rt.whiteness.pass),
                ],
                vec![
                    Cell::new("Ljung-Box"),
                    Cell::new(format!("p = {:.3}", rt.ljung_box.p_value)),
                    Cell::new(""),
                ],
                vec![
                    Cell::new("independence (residual-input)"),
                    Cell::new(format!(
                        "{} lags outside ±{:.3}",
                        rt.independence.lags_outside.len(),
                        rt.independence.bound
                    )),
                    pass(rt.independence.pass),
                ],
                vec![Cell::new("overall"), Cell::new(""), pass(rt.pass)],
            ],
        }));
        b.push(Block::Paragraph(format!(
            "Loss {:.4e}, noise variance {:.4e}, static gain {}, AIC {:.3}, MDL {:.4e}.",
            m.loss,
            m.noise_variance,
            num(m.static_gain),
            m.information_criteria.aic,
            m.information_criteria.mdl
        )));
        for w in &m.warnings {
            b.push(Block::Note(Tone::Warning, w.clone()));
        }
        b.extend(figure(r, &e.figures.compare, format!("{}: measured and simulated output on the validation data (best model of each structure)", e.name)));
        b.extend(figure(
            r,
            &e.figures.residuals,
            format!(
                "{}: residual correlations of the chosen model, 99 % bounds",
                e.name
            ),
        ));
    }
    Section {
        id: "models".into(),
        title: "Chosen models and validation".into(),
        blocks: b,
    }
}

fn continuous_section(r: &StudyReport) -> Section {
    let mut b = vec![Block::Paragraph(
        "The exact zero-order-hold equivalent of each chosen model (as `identify --continuous` and `convert d2c`): static gain, pole and zero time constants with standard deviations (Gauss approximation from the covariance), delay (nk - 1) Ts, and the closest second-order-plus-delay model (eq. 18 form).".into(),
    )];
    let mut rows = Vec::new();
    for e in &r.experiments {
        let c = e.model.as_ref().and_then(|m| m.continuous.as_ref());
        let Some(c) = c else {
            rows.push(vec![
                Cell::new(e.name.clone()),
                Cell::toned(
                    format!(
                        "no continuous reading: {}",
                        e.continuous.reason().unwrap_or("-")
                    ),
                    Tone::Bad,
                ),
            ]);
            continue;
        };
        let sd = c.std.as_ref();
        let list = |v: &[f64], s: Option<&Vec<f64>>| {
            v.iter()
                .enumerate()
                .map(|(i, x)| pm(*x, s.and_then(|s| s.get(i).copied())))
                .collect::<Vec<_>>()
                .join(", ")
        };
        rows.push(vec![
            Cell::new(e.name.clone()),
            Cell::new(pm(c.gain, sd.map(|s| s.gain))),
            Cell::new(list(
                &c.pole_time_constants_s,
                sd.map(|s| &s.pole_time_constants_s),
            )),
            Cell::new(list(
                &c.zero_time_constants_s,
                sd.map(|s| &s.zero_time_constants_s),
            )),
            Cell::new(num(c.delay_s)),
            match &c.sopdt {
                Some(s) => Cell::new(format!(
                    "{} e^(-{} s)/(({} s+1)({} s+1)), error {:.2} %",
                    num(s.gain),
                    num(s.delay_s),
                    num(s.time_constants_s[0]),
                    num(s.time_constants_s[1]),
                    100.0 * s.fit_error
                )),
                None => Cell::toned("none (not stable with real dominant poles)", Tone::Warning),
            },
        ]);
    }
    b.push(Block::Table(Table {
        caption: None,
        header: [
            "experiment",
            "gain",
            "pole time constants (s)",
            "zero time constants (s)",
            "delay (s)",
            "closest SOPDT",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }));
    Section {
        id: "continuous".into(),
        title: "Continuous-time parameters".into(),
        blocks: b,
    }
}

fn uncertainty_section(r: &StudyReport) -> Section {
    let mut b = vec![Block::Paragraph(format!(
        "The model set U_p of paper 000's eq. (2): (θ - θ̂)' P⁻¹ (θ - θ̂) <= ρ, ρ the chi-square quantile at probability {}; the band on the unit step holds the pointwise percentiles of {} parameter vectors drawn from N(θ̂, P) (seed {}).",
        r.study.uncertainty.confidence, r.study.uncertainty.samples, r.study.uncertainty.seed
    ))];
    let mut rows = Vec::new();
    for e in &r.experiments {
        match &e.uncertainty {
            Outcome::Ok(u) => {
                let last = u.step.x.len().saturating_sub(1);
                rows.push(vec![
                    Cell::new(e.name.clone()),
                    Cell::new(u.dof.to_string()),
                    Cell::new(num(u.rho)),
                    Cell::new(format!(
                        "{} in [{}, {}] at {} s",
                        num(u.step.nominal[last]),
                        num(u.step.lower[last]),
                        num(u.step.upper[last]),
                        num(u.step.x[last])
                    )),
                    if u.unstable_samples > 0 {
                        Cell::toned(
                            format!("{} of {}", u.unstable_samples, u.samples),
                            Tone::Warning,
                        )
                    } else {
                        Cell::new(format!("0 of {}", u.samples))
                    },
                ]);
            }
            o => rows.push(vec![
                Cell::new(e.name.clone()),
                Cell::toned(o.reason().unwrap_or("-").to_string(), Tone::Bad),
            ]),
        }
    }
    b.push(Block::Table(Table {
        caption: None,
        header: [
            "experiment",
            "parameters",
            "ρ",
            "unit step at the horizon",
            "unstable samples (dropped)",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    }));
    b.extend(figure(
        r,
        &r.steps_figure,
        "The unit step responses of the experiments' models overlaid: how the pool's dynamics move with the operating point".into(),
    ));
    for e in &r.experiments {
        b.extend(figure(
            r,
            &e.figures.step_band,
            format!("{}: unit step response with its band", e.name),
        ));
        b.extend(figure(
            r,
            &e.figures.bode_band,
            format!(
                "{}: frequency response of the discrete model (up to the Nyquist frequency) with the band of the same parameter samples",
                e.name
            ),
        ));
    }
    Section {
        id: "uncertainty".into(),
        title: "Uncertainty".into(),
        blocks: b,
    }
}

fn model_set_section(r: &StudyReport) -> Section {
    let mut b = Vec::new();
    match &r.model_set {
        Outcome::Ok(s) => {
            b.push(Block::Paragraph(format!(
                "The model set of paper 000's eq. (20) over the experiments, as `canalid modelset` computes it ({}); written to {} for `canalid robust --modelset`.",
                s.definition, s.file
            )));
            b.push(Block::Table(Table {
                caption: Some("Operating points".into()),
                header: [
                    "experiment",
                    "operating point",
                    "K",
                    "T1 (s)",
                    "T2 (s)",
                    "delay (s)",
                ]
                .map(String::from)
                .to_vec(),
                rows: s
                    .members
                    .iter()
                    .map(|m| {
                        vec![
                            Cell::new(m.experiment.clone()),
                            Cell::new(
                                [
                                    m.operating_point.clone(),
                                    m.flow_m3s.map(|q| format!("{} m3/s", num(q))),
                                ]
                                .into_iter()
                                .flatten()
                                .collect::<Vec<_>>()
                                .join(", "),
                            ),
                            Cell::new(pm(m.gain, m.gain_std)),
                            Cell::new(pm(m.t1_s, m.t1_std_s)),
                            Cell::new(
                                m.t2_s
                                    .map(|t| pm(t, m.t2_std_s))
                                    .unwrap_or_else(|| "-".into()),
                            ),
                            Cell::new(num(m.delay_s)),
                        ]
                    })
                    .collect(),
            }));
            let g = &s.ranges;
            let range = |x: [f64; 2]| format!("{} ≤ · ≤ {}", num(x[0]), num(x[1]));
            b.push(Block::Table(Table {
                caption: Some(format!("Ranges ({:.0} % intervals)", 100.0 * s.confidence)),
                header: vec!["parameter".into(), "range".into()],
                rows: vec![
                    vec![Cell::new("K"), Cell::new(range(g.gain))],
                    vec![Cell::new("T1 (s)"), Cell::new(range(g.t1_s))],
                    vec![
                        Cell::new("T2 (s)"),
                        Cell::new(g.t2_s.map(range).unwrap_or_else(|| "first order".into())),
                    ],
                    vec![Cell::new("delay (s)"), Cell::new(range(g.delay_s))],
                ],
            }));
        }
        o => b.extend(failed_note("The model set", o)),
    }
    Section {
        id: "model-set".into(),
        title: "Model set over the operating points".into(),
        blocks: b,
    }
}

fn evaluation_table(ev: &Evaluation) -> Vec<Block> {
    let title = format!(
        "{} {} on the {} (horizon {} s, {} % band)",
        ev.controller_name,
        pi_text(ev.kp, ev.ki),
        ev.set,
        num(ev.t_end_s),
        100.0 * ev.band
    );
    let Outcome::Ok(res) = &ev.result else {
        return vec![
            Block::Heading(title),
            failed_note("The evaluation", &ev.result).unwrap_or(Block::Paragraph(String::new())),
        ];
    };
    let mut rows: Vec<Vec<Cell>> = res
        .members
        .iter()
        .map(|m| {
            let m = &m.member;
            if m.rhp_poles != 0 {
                return vec![
                    Cell::new(m.name.clone()),
                    Cell::toned(format!("UNSTABLE ({} RHP pole(s))", m.rhp_poles), Tone::Bad),
                ];
            }
            vec![
                Cell::new(m.name.clone()),
                Cell::toned("stable", Tone::Good),
                Cell::new(opt(m.gain_margin, "inf")),
                Cell::new(opt(m.phase_margin_deg, "inf")),
                Cell::new(opt(m.delay_margin_s, "inf")),
                Cell::new(opt(m.ms, "-")),
                match m.settling_time_s {
                    Some(t) => Cell::new(num(t)),
                    None => Cell::toned("not settled", Tone::Warning),
                },
                Cell::new(opt(m.peak, "-")),
            ]
        })
        .collect();
    let w = &res.worst;
    rows.push(vec![
        Cell::new("worst case"),
        if w.all_stable {
            Cell::toned("all stable", Tone::Good)
        } else {
            Cell::toned(format!("{} unstable", res.n_unstable), Tone::Bad)
        },
        Cell::new(opt(w.gain_margin, "inf")),
        Cell::new(opt(w.phase_margin_deg, "inf")),
        Cell::new(opt(w.delay_margin_s, "inf")),
        Cell::new(opt(w.ms, "-")),
        match w.settling_time_s {
            Some(t) => Cell::new(num(t)),
            None => Cell::toned("none (a member is unstable or not settled)", Tone::Bad),
        },
        match w.peak {
            Some(p) => Cell::new(num(p)),
            None => Cell::toned("none", Tone::Bad),
        },
    ]);
    vec![Block::Table(Table {
        caption: Some(title),
        header: [
            "member",
            "stability",
            "GM",
            "PM (deg)",
            "DM (s)",
            "Ms",
            "settling (s)",
            "peak",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    })]
}

fn controller_section(r: &StudyReport) -> Section {
    let mut b = Vec::new();
    let c: &ControllerResult = match &r.controller {
        Outcome::Ok(c) => c,
        o => {
            b.extend(failed_note("The controller design", o));
            return Section {
                id: "controller".into(),
                title: "Controller".into(),
                blocks: b,
            };
        }
    };
    let p = &c.nominal_plant;
    b.push(Block::Paragraph(format!(
        "PI C(s) = Kp + Ki/s by the phase-margin condition of paper 001 (eqs. 15-16) at each crossover of {}..{} rad/s (step {}), phase margin {}°, the least settling time ({} % band) winning. Nominal plant: the identified {} of the experiment `{}` itself, {} (gain {}, delay {} s): G0(s) = {}.",
        num(c.wc[0]), num(c.wc[1]), num(c.wc_step), c.phase_margin_deg, 100.0 * c.band, p.model, p.experiment,
        p.kind, num(p.gain), num(p.delay_s), p.expression
    )));
    if let Some(s) = &p.closest_sopdt {
        let text = format!(
            "Its closest SOPDT, a reading only: K = {}, T1 = {} s, T2 = {} s, tau = {} s (RMS step error {:.2} % of the gain){}.",
            num(s.gain), num(s.time_constants_s[0]), num(s.time_constants_s[1]), num(s.delay_s), 100.0 * s.fit_error,
            s.why_degenerate.as_ref().map(|w| format!("; degenerate: {w}")).unwrap_or_default()
        );
        b.push(if s.degenerate {
            Block::Note(Tone::Warning, text)
        } else {
            Block::Paragraph(text)
        });
    }
    match &c.nominal_pi {
        Outcome::Ok(pi) => {
            let m = pi.margins.as_ref();
            b.push(Block::Table(Table {
                caption: Some("Nominal PI (`canalid tune pi`)".into()),
                header: [
                    "Kp",
                    "Ki (1/s)",
                    "w_c (rad/s)",
                    "settling (s)",
                    "peak",
                    "overshoot %",
                    "GM",
                    "PM (deg)",
                    "DM (s)",
                    "Ms",
                ]
                .map(String::from)
                .to_vec(),
                rows: vec![vec![
                    Cell::new(num(pi.kp)),
                    Cell::new(num(pi.ki)),
                    Cell::new(num(pi.wc)),
                    Cell::new(opt(pi.settling_time_s, "not settled")),
                    Cell::new(num(pi.peak)),
                    Cell::new(num(pi.overshoot_percent)),
                    Cell::new(opt(m.and_then(|m| m.gain_margin), "inf")),
                    Cell::new(opt(m.and_then(|m| m.phase_margin_deg), "inf")),
                    Cell::new(opt(m.and_then(|m| m.delay_margin_s), "inf")),
                    Cell::new(opt(m.map(|m| m.ms).filter(|v| v.is_finite()), "-")),
                ]],
            }));
        }
        o => b.extend(failed_note("The nominal PI", o)),
    }
    match &c.robust_pi {
        Outcome::Ok(pi) => {
            b.push(Block::Table(Table {
                caption: Some("Robust PI over the model set (`canalid tune pi --robust`)".into()),
                header: [
                    "Kp",
                    "Ki (1/s)",
                    "w_c (rad/s)",
                    "design PM (deg)",
                    "worst settling (s)",
                    "worst peak",
                    "GM required",
                    "feasible candidates",
                ]
                .map(String::from)
                .to_vec(),
                rows: vec![vec![
                    Cell::new(num(pi.kp)),
                    Cell::new(num(pi.ki)),
                    Cell::new(num(pi.wc)),
                    Cell::new(num(pi.design_pm_deg)),
                    Cell::new(num(pi.worst_settling_time_s)),
                    Cell::new(opt(pi.peak, "-")),
                    Cell::new(opt(pi.gain_margin, "-")),
                    Cell::new(format!("{} of {}", pi.n_feasible, pi.n_candidates)),
                ]],
            }));
        }
        o => b.extend(failed_note("The robust PI", o)),
    }
    b.push(Block::Heading("Robustness".into()));
    b.push(Block::Paragraph(format!("Each controller on every member of the model set ({}: {}; {} of {} models evaluated) and on the exact continuous model of each experiment: closed-loop stability (Nyquist count), gain, phase and delay margins, Ms, the unit step's settling time and peak (delays exact). An unstable member has no numbers.", c.check_set.kind, c.check_set.definition, c.check_set.n_evaluated, c.check_set.n_models)));
    for ev in &c.evaluations {
        b.extend(evaluation_table(ev));
    }
    for f in &c.figures {
        let caption = if f.ends_with("closed-loop.svg") {
            "Closed-loop unit steps over the model set and the operating points"
        } else if f.ends_with("control.svg") {
            "Control signal u(t) (the gate's move) after a unit reference step, on each experiment's identified model"
        } else if f.ends_with("loop-bode.svg") {
            "Bode diagram of the loop on the nominal identified model: |L|, |S|, |T| and the phase of L"
        } else if f.ends_with("loop-nyquist.svg") {
            "Nyquist diagram of the loop on the nominal identified model, with the circle 1/Ms about -1"
        } else {
            "Settling time of the nominal loop against the design crossover (paper 001, Fig. 10)"
        };
        b.extend(figure(r, &Some(f.clone()), caption.into()));
    }
    Section {
        id: "controller".into(),
        title: "Controller and robustness".into(),
        blocks: b,
    }
}

fn commands_section(r: &StudyReport) -> Section {
    let text = r
        .commands
        .iter()
        .map(|c| format!("# {}\n{}", c.step, c.command))
        .collect::<Vec<_>>()
        .join("\n\n");
    Section {
        id: "commands".into(),
        title: "Each step as a subcommand".into(),
        blocks: vec![
            Block::Paragraph("The same steps, one subcommand each, on the same files (add --json FILE to any of them): their numbers are those of this report.".into()),
            Block::Code(text),
        ],
    }
}

/// Links to the files of the run beside the page: report.json, the model files (as
/// `canalid identify --json` writes them), the model set and the figures.
fn files_section(r: &StudyReport) -> Section {
    let f = &r.files;
    let mut links = vec![(
        f.report_json.clone(),
        format!("{}: every number of this page", f.report_json),
    )];
    for e in &r.experiments {
        if let Some(m) = &e.model_file {
            links.push((m.clone(), format!("{}: model of experiment {}", m, e.name)));
        }
        if let Some(m) = e.disturbances.as_ref().and_then(|d| d.model_file.as_ref()) {
            links.push((
                m.clone(),
                format!(
                    "{}: joint model of experiment {} with its measured disturbances",
                    m, e.name
                ),
            ));
        }
    }
    if let Outcome::Ok(s) = &r.model_set {
        links.push((s.file.clone(), format!("{}: the model set", s.file)));
    }
    for fig in &f.figures {
        links.push((fig.clone(), fig.clone()));
    }
    Section {
        id: "files".into(),
        title: "Files".into(),
        blocks: vec![
            Block::Paragraph("The files of this run, in the report's folder: each model file is read back by `canalid tune pi --model`, `canalid uncertainty --model` and `canalid convert`.".into()),
            Block::Links(links),
        ],
    }
}

/// The text printed at the end of `canalid run`.
pub fn summary(r: &StudyReport) -> String {
    let mut s = format!(
        "Study \"{}\" ({}): {} experiment(s)\n",
        r.study.name,
        r.study.file,
        r.experiments.len()
    );
    for e in &r.experiments {
        let fit = e
            .model
            .as_ref()
            .and_then(|m| m.fit_percent.validation)
            .map(|f| format!("FIT val {f:.2} %"))
            .unwrap_or_default();
        let cont = match e.model.as_ref().and_then(|m| m.continuous.as_ref()) {
            Some(c) => format!(
                "K = {}, T = {} s, delay {} s",
                num(c.gain),
                c.pole_time_constants_s
                    .iter()
                    .map(|t| num(*t))
                    .collect::<Vec<_>>()
                    .join(", "),
                num(c.delay_s)
            ),
            None => "no continuous reading".into(),
        };
        s.push_str(&format!(
            "  {:<12} {:<28} {:<16} {cont}\n",
            e.name,
            model_label(e),
            fit
        ));
    }
    match &r.model_set {
        Outcome::Ok(m) => {
            let g = &m.ranges;
            s.push_str(&format!(
                "Model set ({:.0} %): {} <= K <= {}; {} <= T1 <= {} s; {}{} <= tau <= {} s\n",
                100.0 * m.confidence,
                num(g.gain[0]),
                num(g.gain[1]),
                num(g.t1_s[0]),
                num(g.t1_s[1]),
                g.t2_s
                    .map(|t| format!("{} <= T2 <= {} s; ", num(t[0]), num(t[1])))
                    .unwrap_or_default(),
                num(g.delay_s[0]),
                num(g.delay_s[1])
            ));
        }
        o => s.push_str(&format!("Model set: {}\n", o.reason().unwrap_or("-"))),
    }
    match &r.controller {
        Outcome::Ok(c) => {
            s.push_str(&format!("Verdict: {}\n", c.verdict.summary));
            match &c.nominal_pi {
                Outcome::Ok(p) => s.push_str(&format!(
                    "Nominal PI: {} at w_c = {} rad/s, settling {} s on the identified model {}\n",
                    pi_text(p.kp, p.ki),
                    num(p.wc),
                    opt(p.settling_time_s, "-"),
                    c.nominal_plant.expression
                )),
                o => s.push_str(&format!("Nominal PI: {}\n", o.reason().unwrap_or("-"))),
            }
            match &c.robust_pi {
                Outcome::Ok(p) => s.push_str(&format!(
                    "Robust PI: {}, worst-case settling {} s ({} of {} candidates feasible)\n",
                    pi_text(p.kp, p.ki),
                    num(p.worst_settling_time_s),
                    p.n_feasible,
                    p.n_candidates
                )),
                Outcome::Skipped { .. } => {}
                o => s.push_str(&format!("Robust PI: {}\n", o.reason().unwrap_or("-"))),
            }
            for ev in &c.evaluations {
                if let Outcome::Ok(res) = &ev.result {
                    s.push_str(&format!(
                        "  {} on the {} ({} members): {}, worst settling {}\n",
                        ev.controller_name,
                        ev.set,
                        res.members.len(),
                        if res.n_unstable == 0 {
                            "all stable".to_string()
                        } else {
                            format!("UNSTABLE on {}", res.n_unstable)
                        },
                        opt(res.worst.settling_time_s, "none").to_string()
                            + if res.worst.settling_time_s.is_some() {
                                " s"
                            } else {
                                ""
                            }
                    ));
                }
            }
        }
        o => s.push_str(&format!("Controller: {}\n", o.reason().unwrap_or("-"))),
    }
    if !r.warnings.is_empty() {
        s.push_str(&format!(
            "{} warning(s), listed in the report\n",
            r.warnings.len()
        ));
    }
    for f in &r.failures {
        s.push_str(&format!("FAILED: {f}\n"));
    }
    s
}
