//! The figures of an identification, as [`Figure`] data: the measured output against the
//! simulated outputs of the chosen models on the validation data (as MATLAB's `compare`;
//! Figs. 4-6 of paper 000 in one) and the residual tests of the chosen model.

use canalid_data::Prepared;
use canalid_ident::identify::scored_simulation;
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
        if let Some(c) = report.candidates.iter().find(|c| {
            c.structure == *s
                && c.error.is_none()
                && (report.allow_unstable || c.admissible == Some(true))
        }) {
            if let Ok(r) = identify(rec, *s, c.orders, opts) {
                out.push(r);
            }
        }
    }
    out
}

/// The comparison figure of `models` on the prepared record `p` (its validation part, or
/// the estimation part when there is none; in the measured units with a constant offset
/// added back, in deviations when a trend was removed; each curve the simulation that its
/// reported FIT scores, [`scored_simulation`]),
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
    // The curves are the simulations the reported FIT scores (issue 10): drawn in the data's
    // units when a constant was removed (FIT is the same), in deviations from the removed
    // trend otherwise (adding a line back would change the FIT the legend shows).
    let offset = &p.y_offset[seg.clone()];
    let constant = offset.iter().all(|o| *o == offset[0]);
    let back = |k: usize| if constant { p.y_offset[k] } else { 0.0 };
    let t: Vec<f64> = p.time_s[seg.clone()].to_vec();
    let measured: Vec<f64> = seg.clone().map(|k| rec.y[k] + back(k)).collect();
    let mut sims = Vec::new();
    for m in models {
        let opts = IdentifyOptions {
            initial_condition: m.fit_percent.initial_condition,
            separate_validation: m.fit_percent.separate_validation,
            ..Default::default()
        };
        let (_, sim) = scored_simulation(&m.model(), rec, &opts);
        // The figure's legend adds the FIT of each curve.
        let label = format!(
            "{} {}",
            m.structure.name().to_uppercase(),
            m.model().orders.label(m.structure)
        );
        let shifted: Vec<f64> = sim
            .iter()
            .zip(seg.clone())
            .map(|(s, k)| s + back(k))
            .collect();
        sims.push((label, shifted));
    }
    let title = if constant {
        format!("Measured and simulated output on the {what} data")
    } else {
        format!("Measured and simulated output on the {what} data (trend removed)")
    };
    let compare = Figure::Compare(ComparePlot {
        title,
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
