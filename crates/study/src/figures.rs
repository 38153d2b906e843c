//! The figures of an identification, as [`Figure`] data: the measured output against the
//! simulated outputs of the chosen models on the validation data (as MATLAB's `compare`;
//! Figs. 4-6 of paper 000 in one) and the residual tests of the chosen model.

use canalid_data::Prepared;
use canalid_ident::identify::scored_simulation;
use canalid_ident::model::MAX_STEP_SAMPLES;
use canalid_ident::uncertainty::UncertaintyReport;
use canalid_ident::{
    identify, IdentifyOptions, ModelReport, PolyModel, Record, SearchReport, Structure,
};
use canalid_report::{
    BodeCurve, BodePlot, ComparePlot, CorrelationPlot, Figure, LinePlot, Series, TimeAxis,
};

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
        y_label: String::new(),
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

/// The raw experiment: the input and the output as read (in the file's units), stacked,
/// with the estimation/validation split marked.
pub fn data_figure(
    name: &str,
    time_s: &[f64],
    (input_name, input): (&str, &[f64]),
    (output_name, output): (&str, &[f64]),
    split_s: Option<f64>,
) -> Figure {
    let axis = TimeAxis::for_record(time_s);
    let vlines: Vec<(f64, String)> = split_s
        .map(|t| vec![(t, "validation".to_string())])
        .unwrap_or_default();
    let panel = |title: String, label: &str, y: &[f64], vl: Vec<(f64, String)>| {
        LinePlot {
            title,
            x_label: String::new(),
            y_label: label.to_string(),
            series: vec![Series {
                label: String::new(),
                x: time_s.to_vec(),
                y: y.to_vec(),
            }],
            vlines: vl,
        }
        .with_time_axis(&axis)
    };
    Figure::Stacked(vec![
        panel(
            format!("{name}: input {input_name} as measured"),
            input_name,
            input,
            vlines.clone(),
        ),
        panel(
            format!("{name}: output {output_name} as measured"),
            output_name,
            output,
            vlines,
        ),
    ])
}

/// The frequency response of a model with its band from the parameter ellipsoid
/// (`canalid uncertainty`'s magnitude and phase percentiles).
pub fn bode_band_figure(r: &UncertaintyReport, name: &str) -> Figure {
    let pct = (100.0 * r.probability).round();
    Figure::Bode(BodePlot {
        title: format!("{name}: frequency response with its {pct} % band"),
        w_rad_s: r.magnitude_db.x.clone(),
        curves: vec![BodeCurve {
            label: format!("{name} (band: {pct} % of {} samples)", r.samples),
            magnitude_db: r.magnitude_db.nominal.clone(),
            phase_deg: r.phase_deg.nominal.clone(),
            magnitude_band_db: Some((r.magnitude_db.lower.clone(), r.magnitude_db.upper.clone())),
            phase_band_deg: Some((r.phase_deg.lower.clone(), r.phase_deg.upper.clone())),
        }],
    })
}

/// The step responses of the experiments' models overlaid (per unit of input, from rest),
/// on one time axis long enough for the slowest of them ([`PolyModel::step_horizon_s`]); `models` are
/// `(experiment, model)`.
pub fn steps_figure(models: &[(String, PolyModel)]) -> Option<Figure> {
    let horizon = models
        .iter()
        .map(|(_, m)| m.step_horizon_s())
        .fold(0.0, f64::max);
    if models.is_empty() || horizon <= 0.0 {
        return None;
    }
    let series = models
        .iter()
        .map(|(name, m)| {
            let n = ((horizon / m.sample_time_s).ceil() as usize).clamp(2, MAX_STEP_SAMPLES);
            let y = m.simulate(&vec![1.0; n]);
            Series {
                label: name.clone(),
                x: (0..n).map(|k| k as f64 * m.sample_time_s).collect(),
                y,
            }
        })
        .collect();
    let plot = LinePlot {
        title: "Unit step responses of the identified models, overlaid".into(),
        x_label: String::new(),
        y_label: "Output per unit input (from rest)".into(),
        series,
        vlines: vec![],
    };
    Some(Figure::Line(
        plot.with_time_axis(&TimeAxis::for_span(horizon)),
    ))
}

/// Names the output channel on the comparison figure's vertical axis.
pub fn label_compare(figure: &mut Figure, output: &str) {
    if let Figure::Compare(c) = figure {
        c.y_label = output.to_string();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_figure_reads_clock_time_for_timestamped_records() {
        let t: Vec<f64> = (0..100)
            .map(|k| 1_714_550_400.0 + 600.0 * k as f64)
            .collect();
        let y: Vec<f64> = (0..100).map(|k| k as f64).collect();
        let Figure::Stacked(p) = data_figure("e", &t, ("u", &y), ("y", &y), Some(t[70])) else {
            panic!("stacked");
        };
        assert_eq!(p[0].x_label, "Time (h from 2024-05-01 08:00 UTC)");
        assert_eq!(p[1].series[0].x[6], 1.0);
        assert!((p[1].vlines[0].0 - 70.0 * 600.0 / 3600.0).abs() < 1e-9);
        assert_eq!(p[0].y_label, "u");
    }
}
