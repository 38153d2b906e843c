//! The figures of a study, as [`Figure`] data (the caller draws them): the measured output
//! against the simulated outputs of the chosen models on the validation data (as MATLAB's
//! `compare`; Figs. 4-6 of paper 000 in one), the residual tests of the chosen model, the raw
//! data, the Bode bands, the overlaid steps, and a loop's Bode and Nyquist diagrams.

use canalid_data::Prepared;
use canalid_design::frequency::{LoopFrequency, OpenLoop};
use canalid_design::margins::Margins;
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

/// Markers closer than 4 % of the axis span share one label (the first's), so that the
/// labels do not print over each other.
pub fn merge_close_labels(mut v: Vec<(f64, String)>, span: f64) -> Vec<(f64, String)> {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut last: Option<usize> = None;
    for k in 0..v.len() {
        if v[k].1.is_empty() {
            continue;
        }
        match last {
            Some(j) if v[k].0 - v[j].0 < 0.04 * span => {
                let name = std::mem::take(&mut v[k].1);
                v[j].1 = format!("{}, {name}", v[j].1);
            }
            _ => last = Some(k),
        }
    }
    v
}

fn series(label: &str, x: &[f64], y: &[f64]) -> Series {
    Series {
        label: label.into(),
        x: x.to_vec(),
        y: y.to_vec(),
    }
}

/// The loop's Bode diagram (`canalid loop --bode`): `|L|`, `|S|`, `|T|` in dB over the log10
/// of the frequency with the crossovers and the bandwidth marked, and the phase of `L`
/// (delay included) against -180°.
pub fn loop_bode_figure(controller: &str, f: &LoopFrequency, mg: Option<&Margins>) -> Figure {
    let lw: Vec<f64> = f.w.iter().map(|x| x.log10()).collect();
    let mut vlines = Vec::new();
    if let Some(m) = mg {
        for (k, c) in m.gain_crossovers.iter().enumerate() {
            let label = if k == 0 { "w_gc" } else { "" };
            vlines.push((c.0.log10(), label.to_string()));
        }
        if let Some(w) = m.w_pc.filter(|w| *w > 0.0) {
            vlines.push((w.log10(), "w_pc".into()));
        }
    }
    if let Some(b) = f.bandwidth_rad_s {
        vlines.push((b.log10(), "w_b".into()));
    }
    let span = match (lw.first(), lw.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 1.0,
    };
    let vlines = merge_close_labels(vlines, span);
    let ends = [
        lw.first().copied().unwrap_or(0.0),
        lw.last().copied().unwrap_or(0.0),
    ];
    let x_label = "log10 of the angular frequency (rad/s)".to_string();
    let mag = LinePlot {
        title: format!("(a) |L|, |S|, |T| (dB), C = {controller}"),
        x_label: x_label.clone(),
        y_label: "Magnitude (dB)".into(),
        series: vec![
            series("|L|", &lw, &f.open_loop.magnitude_db),
            series("|S|", &lw, &f.sensitivity.magnitude_db),
            series("|T|", &lw, &f.complementary_sensitivity.magnitude_db),
        ],
        vlines: vlines.clone(),
    };
    let phase = LinePlot {
        title: "(b) phase of L (delay included)".into(),
        x_label,
        y_label: "Phase (degrees)".into(),
        series: vec![
            series("arg L", &lw, &f.open_loop.phase_deg),
            series("-180°", &ends, &[-180.0, -180.0]),
        ],
        vlines,
    };
    Figure::Stacked(vec![mag, phase])
}

/// The Nyquist figure shows `|L| <= NYQUIST_RADIUS` (at least), so that `-1` stays readable
/// when an integrator sends `L` to infinity at low frequency.
pub const NYQUIST_RADIUS: f64 = 3.0;

/// The loop's Nyquist diagram (`canalid loop --nyquist`): `L(jw)` for `w > 0` and its mirror,
/// clipped to a disc of radius `max(NYQUIST_RADIUS, 1 + 1.5/Ms)` about the origin, the point
/// `-1` and, with `ms`, the circle `|1 + L| = 1/Ms` that the curve touches.
pub fn nyquist_figure(controller: &str, ol: &OpenLoop, ms: Option<f64>) -> Figure {
    let radius = ms
        .map(|m| NYQUIST_RADIUS.max(1.0 + 1.5 / m))
        .unwrap_or(NYQUIST_RADIUS);
    let clip = |k: usize, mirror: bool| {
        let (x, y) = (ol.re[k], if mirror { -ol.im[k] } else { ol.im[k] });
        if x.hypot(y) <= radius {
            (x, y)
        } else {
            (f64::NAN, f64::NAN)
        }
    };
    let n = ol.re.len().min(ol.im.len());
    let (px, py): (Vec<f64>, Vec<f64>) = (0..n).map(|k| clip(k, false)).unzip();
    let (mx, my): (Vec<f64>, Vec<f64>) = (0..n).map(|k| clip(k, true)).unzip();
    let d = 0.06 * radius;
    let mut s = vec![
        series("L(jw), w > 0", &px, &py),
        series("mirror, w < 0", &mx, &my),
        series(
            "-1",
            &[-1.0 - d, -1.0 + d, f64::NAN, -1.0, -1.0],
            &[0.0, 0.0, f64::NAN, -d, d],
        ),
    ];
    if let Some(ms) = ms {
        let r = 1.0 / ms;
        let (cx, cy): (Vec<f64>, Vec<f64>) = (0..=200)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / 200.0;
                (-1.0 + r * t.cos(), r * t.sin())
            })
            .unzip();
        s.push(series(&format!("|1 + L| = 1/Ms = {r:.3}"), &cx, &cy));
    }
    Figure::EqualAxes(LinePlot {
        title: format!("Nyquist diagram of L, C = {controller} (|L| <= {radius:.2} shown)"),
        x_label: "Re L(jw)".into(),
        y_label: "Im L(jw)".into(),
        series: s,
        vlines: vec![],
    })
}

/// Points of the frequency grid of a study's loop figures (as `canalid loop`'s default).
const LOOP_POINTS: usize = 2000;

/// The figures of a controller `c` on the plants `plants` (name, continuous model; the first
/// is the nominal one): the control signal `u(t)` after a unit reference step on every plant
/// (unstable loops left out and counted in the title), and the Bode and Nyquist diagrams of
/// the loop on the nominal plant over its default range
/// ([`canalid_design::frequency::default_range`]).
///
/// Errors: the reason, in words, when the nominal loop has no margins or frequency response
/// (an unstable nominal loop gets the Nyquist figure alone).
pub fn controller_figures(
    cname: &str,
    c: &canalid_lti::continuous::Tf,
    plants: &[(String, canalid_lti::continuous::Tf)],
    t_end_s: f64,
) -> Result<(Figure, Option<Figure>, Figure), String> {
    use canalid_design::closed_loop::closed_loop_step;
    use canalid_design::frequency::{default_range, loop_frequency, open_loop_response};
    let (_, g0) = plants.first().ok_or("no plant")?;
    let mut series_u = Vec::new();
    let mut unstable = 0;
    for (name, g) in plants {
        match closed_loop_step(g, c, t_end_s, t_end_s / 1000.0) {
            Ok(r) => series_u.push(Series {
                label: name.clone(),
                x: r.t,
                y: r.u,
            }),
            Err(_) => unstable += 1,
        }
    }
    let control = Figure::Line(
        LinePlot {
            title: format!(
                "control signal u(t) of the {cname} after a unit reference step{}",
                if unstable > 0 {
                    format!(" ({unstable} unstable loop(s) not drawn)")
                } else {
                    String::new()
                }
            ),
            y_label: "u (input units per unit of output)".into(),
            series: series_u,
            ..Default::default()
        }
        .with_auto_time_axis(),
    );
    let l = c.mul(g0);
    let expr = c.to_expression();
    let (lo, hi) = default_range(&l).map_err(|e| e.to_string())?;
    let w = canalid_lti::continuous::log_grid(lo, hi, LOOP_POINTS).map_err(|e| e.to_string())?;
    let mg = canalid_design::margins::margins(&l).ok();
    let ol = open_loop_response(&l, &w).map_err(|e| e.to_string())?;
    let nyquist = nyquist_figure(&expr, &ol, mg.as_ref().map(|m| m.ms));
    let bode = loop_frequency(g0, c, &w)
        .ok()
        .map(|f| loop_bode_figure(&expr, &f, mg.as_ref()));
    Ok((control, bode, nyquist))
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
