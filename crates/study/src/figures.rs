//! The figures of an identification, as [`Figure`] data: the measured output against the
//! simulated outputs of the chosen models on the validation data (as MATLAB's `compare`;
//! Figs. 4-6 of paper 000 in one) and the residual tests of the chosen model.

use canalid_data::Prepared;
use canalid_ident::validate::simulate_segment;
use canalid_ident::{identify, IdentifyOptions, ModelReport, Record, SearchReport, Structure};
use canalid_report::{ComparePlot, CorrelationPlot, Figure};

/// The best model of each structure in a search, for the comparison figure: the best
/// candidate of each structure, estimated again (a candidate that fails is left out).
pub fn best_per_structure(
    rec: &Record<'_>,
    structures: &[Structure],
    report: &SearchReport,
    opts: &IdentifyOptions,
) -> Vec<ModelReport> {
    let mut out = Vec::new();
    for s in structures {
        if let Some(c) = report
            .candidates
            .iter()
            .find(|c| c.structure == *s && c.error.is_none())
        {
            if let Ok(r) = identify(rec, *s, c.orders, opts) {
                out.push(r);
            }
        }
    }
    out
}

/// The comparison figure of `models` on the prepared record `p` (its validation part, or
/// the estimation part when there is none; in the measured units, the offsets added back),
/// and the residual correlations of `main` (whiteness and independence, with their 99 %
/// bounds).
pub fn comparison(
    p: &Prepared,
    rec: &Record<'_>,
    models: &[ModelReport],
    main: &ModelReport,
) -> (Figure, Figure) {
    let n = rec.y.len();
    let (seg, what) = if rec.n_estimation < n {
        (rec.n_estimation..n, "validation")
    } else {
        (0..n, "estimation")
    };
    let t: Vec<f64> = p.time_s[seg.clone()].to_vec();
    let measured: Vec<f64> = seg.clone().map(|k| rec.y[k] + p.y_offset[k]).collect();
    let mut sims = Vec::new();
    for m in models {
        let sim = simulate_segment(
            &m.model(),
            rec.y,
            rec.u,
            seg.clone(),
            m.fit_percent.initial_condition,
        );
        // The figure's legend adds the FIT of each curve.
        let label = format!(
            "{} {}",
            m.structure.name().to_uppercase(),
            m.model().orders.label(m.structure)
        );
        let shifted: Vec<f64> = sim
            .iter()
            .zip(seg.clone())
            .map(|(s, k)| s + p.y_offset[k])
            .collect();
        sims.push((label, shifted));
    }
    let compare = Figure::Compare(ComparePlot {
        title: format!("Measured and simulated output on the {what} data"),
        t_s: t,
        measured,
        simulated: sims,
    });
    let rt = &main.residual_tests;
    let residuals = Figure::Correlation(vec![
        CorrelationPlot {
            title: format!("Residual autocorrelation ({} data, 99 % bound)", rt.data),
            lags: rt.whiteness.lags.clone(),
            values: rt.whiteness.values.clone(),
            bound: rt.whiteness.bound,
        },
        CorrelationPlot {
            title: "Residual-input cross-correlation (99 % bound for coloured signals)".into(),
            lags: rt.independence.lags.clone(),
            values: rt.independence.values.clone(),
            bound: rt.independence.bound,
        },
    ]);
    (compare, residuals)
}
