//! Figures for canalid results, written as SVG or PNG.
//!
//! This crate turns identification results (measured and simulated water
//! levels, residual correlation tests, ...) into publication-ready figures.
//! It draws with [`plotters`] and renders text with the DejaVu Sans font that
//! is embedded in the binary (crate `dejavu`), so it needs neither system
//! fonts nor native libraries: the same figure comes out on every machine.
//!
//! The output format follows the file extension: `.svg` gives a vector
//! figure, `.png` a bitmap (the extension is matched case-insensitively;
//! anything else is an [`ReportError::UnsupportedExtension`]). Figures are
//! [`DEFAULT_SIZE`] (1000 × 600 px) unless a `*_sized` variant is used.
//! Text in PNG output is rasterised by plotters itself, whose glyph placement
//! can be off by a pixel; the SVG output is exact.
//! Every figure is first rendered to a hidden temporary file beside the target
//! and then renamed over it, so a reader never sees a half-written figure and
//! a failed render leaves an existing figure untouched.
//!
//! Data are never trusted: NaN and infinite samples are skipped (a line is
//! broken at them instead of being bridged), while empty data and
//! mismatched lengths are reported as errors rather than panics.
//!
//! The figures:
//!
//! * [`line_plot`]: any number of `x`/`y` series with vertical markers, for
//!   example the split between estimation and validation data;
//! * [`stacked_line_plots`]: several such panels stacked in one figure, each
//!   with its own axes (Bode magnitude and phase, output and control signal);
//! * [`line_plot_equal_axes`]: a line plot with the same scale on both axes,
//!   for Nyquist diagrams;
//! * [`correlation_plots`]: stacked residual-correlation panels with a
//!   confidence band, samples outside the band drawn in red;
//! * [`compare_plot`]: measured against simulated outputs, with the
//!   normalised-RMSE fit ([`fit_percent`]) in the legend, as MATLAB's `compare`.
//!
//! Each of them is also a [`Figure`] value: [`render_svg`] renders it in memory (for a
//! page that inlines it, or a caller that writes files itself), [`save`] writes it.
//!
//! The HTML report ([`html`]): sections of text, tables and these figures inlined as SVG,
//! in one self-contained file.
//!
//! # Example
//!
//! ```
//! use canalid_report::{line_plot, LinePlot, Series};
//!
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("level.svg");
//! let t: Vec<f64> = (0..200).map(|k| k as f64 * 60.0).collect();
//! let level: Vec<f64> = t.iter().map(|t| 1.2 + 0.1 * (t / 1800.0).sin()).collect();
//! let plot = LinePlot {
//!     title: "Upstream water level".into(),
//!     x_label: "Time (s)".into(),
//!     y_label: "Level (m)".into(),
//!     series: vec![Series { label: "h1".into(), x: t, y: level }],
//!     vlines: vec![(6000.0, "validation".into())],
//! };
//! line_plot(&path, &plot)?;
//! let svg = std::fs::read_to_string(&path)?;
//! assert!(svg.contains("Upstream water level"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod axis;
pub mod folder;
pub mod html;

pub use axis::{TimeAxis, CLOCK_EPOCH_FROM_S};

use std::fs::{self, File};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontDesc, FontFamily, FontStyle, RGBColor};

/// Default figure size in pixels (width, height).
pub const DEFAULT_SIZE: (u32, u32) = (1000, 600);

/// Everything that can go wrong while producing a figure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// The output path does not end in `.svg` or `.png`.
    #[error("unsupported figure format for {path}: expected a .svg or .png extension")]
    UnsupportedExtension {
        /// The requested output path.
        path: PathBuf,
    },
    /// Creating, writing or renaming the output failed.
    #[error("cannot write figure {path}: {source}")]
    Io {
        /// The requested output path (the temporary file lives beside it).
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The drawing library reported an error while rendering.
    #[error("cannot draw figure {path}: {message}")]
    Draw {
        /// The requested output path.
        path: PathBuf,
        /// The drawing library's description of the failure.
        message: String,
    },
    /// There is nothing to draw: no series, an empty series, or only
    /// non-finite samples.
    #[error("nothing to plot: {what} is empty or has no finite samples")]
    EmptySeries {
        /// Which piece of data is empty.
        what: String,
    },
    /// Two vectors that must pair up element by element differ in length.
    #[error("length mismatch in {what}: expected {expected} samples, found {found}")]
    LengthMismatch {
        /// Which piece of data is inconsistent.
        what: String,
        /// The reference length (for example of the x or time vector).
        expected: usize,
        /// The length actually found.
        found: usize,
    },
    /// The embedded font could not be registered with the drawing library.
    #[error("the embedded DejaVu Sans font could not be loaded")]
    Font,
}

/// One named curve of a [`LinePlot`]; `x[i]` pairs with `y[i]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend entry (an empty label gives no legend entry).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates, as many as `x`.
    pub y: Vec<f64>,
}

/// A figure with one or more curves on common axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinePlot {
    /// Caption above the axes.
    pub title: String,
    /// Description of the horizontal axis.
    pub x_label: String,
    /// Description of the vertical axis.
    pub y_label: String,
    /// The curves, drawn in order with distinct colours.
    pub series: Vec<Series>,
    /// Vertical dashed markers `(x, label)`, e.g. the estimation/validation
    /// split. Markers outside the data's x range are not drawn.
    pub vlines: Vec<(f64, String)>,
}

/// A correlation plot: stems of r(k) against lag k with a symmetric
/// ±`bound` band drawn as dashed lines; points outside the band are red.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CorrelationPlot {
    /// Caption above the panel.
    pub title: String,
    /// Lags k, as many as `values`.
    pub lags: Vec<i64>,
    /// Correlation r(k) at each lag.
    pub values: Vec<f64>,
    /// Half-width of the confidence band. A non-finite or zero bound draws
    /// no band and marks no point as outside; a negative one is taken by
    /// magnitude.
    pub bound: f64,
}

/// Draws `plot` to `path` (`.svg` or `.png`) at [`DEFAULT_SIZE`].
///
/// # Errors
/// [`ReportError::EmptySeries`] when there is no series, a series is empty or
/// no sample is finite; [`ReportError::LengthMismatch`] when `x` and `y` of a
/// series differ in length; otherwise see [`ReportError`].
pub fn line_plot(path: &Path, plot: &LinePlot) -> Result<(), ReportError> {
    line_plot_sized(path, plot, DEFAULT_SIZE)
}

/// As [`line_plot`], with the figure size `(width, height)` in pixels.
///
/// # Errors
/// As [`line_plot`].
pub fn line_plot_sized(path: &Path, plot: &LinePlot, size: (u32, u32)) -> Result<(), ReportError> {
    let styles = (0..plot.series.len())
        .map(|i| CurveStyle {
            color: palette(i),
            width: 2,
        })
        .collect();
    let figure = LineFigure::new(plot, styles)?;
    render(path, size, &figure)
}

/// Draws `panels` stacked top to bottom in one figure at [`stacked_size`], each with its own
/// axes, caption and legend: a Bode magnitude above its phase, a closed-loop output above its
/// control signal.
///
/// # Errors
/// [`ReportError::EmptySeries`] when there is no panel, or as [`line_plot`] for any panel;
/// otherwise see [`ReportError`].
pub fn stacked_line_plots(path: &Path, panels: &[LinePlot]) -> Result<(), ReportError> {
    stacked_line_plots_sized(path, panels, stacked_size(panels.len()))
}

/// Default size of a figure with `n` stacked line panels: [`DEFAULT_SIZE`] for one panel,
/// then 400 px of height per panel (capped at 4800 px to bound the memory a PNG needs).
pub fn stacked_size(n: usize) -> (u32, u32) {
    let per_panel = 400_u32.saturating_mul(u32::try_from(n).unwrap_or(u32::MAX));
    (DEFAULT_SIZE.0, per_panel.clamp(DEFAULT_SIZE.1, 4800))
}

/// As [`stacked_line_plots`], with the figure size `(width, height)` in pixels.
///
/// # Errors
/// As [`stacked_line_plots`].
pub fn stacked_line_plots_sized(
    path: &Path,
    panels: &[LinePlot],
    size: (u32, u32),
) -> Result<(), ReportError> {
    if panels.is_empty() {
        return Err(ReportError::EmptySeries {
            what: "the panel list".into(),
        });
    }
    let panels = panels
        .iter()
        .map(|plot| {
            let styles = (0..plot.series.len())
                .map(|i| CurveStyle {
                    color: palette(i),
                    width: 2,
                })
                .collect();
            LineFigure::new(plot, styles)
        })
        .collect::<Result<Vec<_>, _>>()?;
    render(path, size, &StackedFigure { panels })
}

/// Size of [`line_plot_equal_axes`] figures: nearly square.
pub const EQUAL_AXES_SIZE: (u32, u32) = (900, 800);

/// As [`line_plot`], with one unit spanning as many pixels on both axes (the data's ranges
/// are widened to fit), so that a circle is drawn round: a Nyquist diagram. At
/// [`EQUAL_AXES_SIZE`].
///
/// # Errors
/// As [`line_plot`].
pub fn line_plot_equal_axes(path: &Path, plot: &LinePlot) -> Result<(), ReportError> {
    line_plot_equal_axes_sized(path, plot, EQUAL_AXES_SIZE)
}

/// As [`line_plot_equal_axes`], with the figure size `(width, height)` in pixels.
///
/// # Errors
/// As [`line_plot`].
pub fn line_plot_equal_axes_sized(
    path: &Path,
    plot: &LinePlot,
    size: (u32, u32),
) -> Result<(), ReportError> {
    let styles = (0..plot.series.len())
        .map(|i| CurveStyle {
            color: palette(i),
            width: 2,
        })
        .collect();
    let mut figure = LineFigure::new(plot, styles)?;
    figure.equal_axes = true;
    render(path, size, &figure)
}

/// Draws the correlation `panels` stacked top to bottom in one figure at
/// [`correlation_size`] (1000 × 600 px for two panels), typically the residual autocorrelation above the
/// residual–input cross-correlation.
///
/// # Errors
/// [`ReportError::EmptySeries`] when there is no panel or a panel has no
/// finite value; [`ReportError::LengthMismatch`] when `lags` and `values`
/// differ in length; otherwise see [`ReportError`].
pub fn correlation_plots(path: &Path, panels: &[CorrelationPlot]) -> Result<(), ReportError> {
    correlation_plots_sized(path, panels, correlation_size(panels.len()))
}

/// Default size of a figure with `n` correlation panels: [`DEFAULT_SIZE`] for
/// one or two panels, then 300 px of height per panel so that stacked panels
/// stay legible (capped at 4800 px to bound the memory a PNG needs).
pub fn correlation_size(n: usize) -> (u32, u32) {
    let per_panel = 300_u32.saturating_mul(u32::try_from(n).unwrap_or(u32::MAX));
    (DEFAULT_SIZE.0, per_panel.clamp(DEFAULT_SIZE.1, 4800))
}

/// As [`correlation_plots`], with the figure size `(width, height)` in pixels.
///
/// # Errors
/// As [`correlation_plots`].
pub fn correlation_plots_sized(
    path: &Path,
    panels: &[CorrelationPlot],
    size: (u32, u32),
) -> Result<(), ReportError> {
    let figure = CorrelationFigure::new(panels)?;
    render(path, size, &figure)
}

/// Draws a comparison of the `measured` output with one or more `simulated`
/// outputs `(model name, samples)` against time `t_s` (seconds) at
/// [`DEFAULT_SIZE`], as MATLAB's `compare`: each model's legend entry carries
/// its fit in percent ([`fit_percent`]), or "n/a" when the fit is undefined.
///
/// # Errors
/// [`ReportError::EmptySeries`] when `t_s` is empty or nothing is finite;
/// [`ReportError::LengthMismatch`] when `measured` or a simulation does not
/// have as many samples as `t_s`; otherwise see [`ReportError`].
pub fn compare_plot(
    path: &Path,
    title: &str,
    t_s: &[f64],
    measured: &[f64],
    simulated: &[(String, Vec<f64>)],
) -> Result<(), ReportError> {
    compare_plot_sized(path, title, t_s, measured, simulated, DEFAULT_SIZE)
}

/// As [`compare_plot`], with the figure size `(width, height)` in pixels.
///
/// # Errors
/// As [`compare_plot`].
pub fn compare_plot_sized(
    path: &Path,
    title: &str,
    t_s: &[f64],
    measured: &[f64],
    simulated: &[(String, Vec<f64>)],
    size: (u32, u32),
) -> Result<(), ReportError> {
    if t_s.is_empty() {
        return Err(ReportError::EmptySeries {
            what: "compare time axis".into(),
        });
    }
    check_len("compare measured output", t_s.len(), measured.len())?;
    for (name, sim) in simulated {
        check_len(
            &format!("compare simulation '{name}'"),
            t_s.len(),
            sim.len(),
        )?;
    }

    let c = ComparePlot {
        title: title.to_string(),
        t_s: t_s.to_vec(),
        measured: measured.to_vec(),
        simulated: simulated.to_vec(),
        ..Default::default()
    };
    let (plot, styles) = compare_series(&c);
    let figure = LineFigure::new(&plot, styles)?;
    render(path, size, &figure)
}

/// The line plot of [`compare_plot`] and the styles of its curves.
fn compare_series(c: &ComparePlot) -> (LinePlot, Vec<CurveStyle>) {
    let (title, t_s, measured, simulated) = (&c.title, &c.t_s, &c.measured, &c.simulated);
    let mut series = Vec::with_capacity(simulated.len() + 1);
    let mut styles = Vec::with_capacity(simulated.len() + 1);
    series.push(Series {
        label: "Measured".into(),
        x: t_s.to_vec(),
        y: measured.to_vec(),
    });
    // Measured data in near-black so the models' colours stand out against it.
    styles.push(CurveStyle {
        color: RGBColor(40, 40, 40),
        width: 2,
    });
    for (i, (name, sim)) in simulated.iter().enumerate() {
        let fit = match fit_percent(measured, sim) {
            Some(f) => format!("{f:.2} %"),
            None => "n/a".into(),
        };
        series.push(Series {
            label: format!("{name} (fit {fit})"),
            x: t_s.to_vec(),
            y: sim.clone(),
        });
        styles.push(CurveStyle {
            color: palette(i),
            width: 2,
        });
    }
    let plot = LinePlot {
        title: title.to_string(),
        x_label: "Time (s)".into(),
        y_label: if c.y_label.is_empty() {
            "Output".into()
        } else {
            c.y_label.clone()
        },
        series,
        vlines: Vec::new(),
    };
    // Seconds, minutes or hours after the span; clock time when the record had dates.
    let axis = TimeAxis::for_record(t_s);
    (plot.with_time_axis(&axis), styles)
}

/// The measured output against simulated ones, the data of [`compare_plot`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ComparePlot {
    /// Caption above the axes.
    pub title: String,
    /// Time of each sample, s (clock times since the Unix epoch for timestamped data: the
    /// axis then reads clock time, [`TimeAxis::for_record`]).
    pub t_s: Vec<f64>,
    /// The measured output, as many samples as `t_s`.
    pub measured: Vec<f64>,
    /// `(model name, simulated output)`, each as many samples as `t_s`.
    pub simulated: Vec<(String, Vec<f64>)>,
    /// The vertical axis description (channel and unit); empty gives `Output`.
    pub y_label: String,
}

/// One frequency response of a [`BodePlot`], with an optional uncertainty band.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BodeCurve {
    /// Legend entry (the band, when there is one, is named in the caption).
    pub label: String,
    /// |G(jω)| in dB at each frequency of the plot.
    pub magnitude_db: Vec<f64>,
    /// arg G(jω) in degrees at each frequency (unwrapped by the caller).
    pub phase_deg: Vec<f64>,
    /// `(lower, upper)` magnitude in dB at each frequency: a shaded band in the curve's
    /// colour, e.g. the spread of models drawn from the parameter uncertainty.
    pub magnitude_band_db: Option<(Vec<f64>, Vec<f64>)>,
    /// `(lower, upper)` phase in degrees at each frequency.
    pub phase_band_deg: Option<(Vec<f64>, Vec<f64>)>,
}

/// A Bode diagram: magnitude (dB) and phase (degrees) panels against frequency on a
/// logarithmic axis, one colour per curve, each with its optional band.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BodePlot {
    /// Caption above the magnitude panel.
    pub title: String,
    /// The frequencies, rad/s (> 0; others are skipped).
    pub w_rad_s: Vec<f64>,
    /// The responses, each with as many samples as `w_rad_s`.
    pub curves: Vec<BodeCurve>,
}

/// The two panels of a Bode plot (x = log10 ω) and their bands.
fn bode_panels(b: &BodePlot) -> Result<([LinePlot; 2], [Vec<Band>; 2]), ReportError> {
    if b.curves.is_empty() {
        return Err(ReportError::EmptySeries {
            what: format!("the curves of '{}'", b.title),
        });
    }
    let n = b.w_rad_s.len();
    let lx: Vec<f64> = b
        .w_rad_s
        .iter()
        .map(|w| if *w > 0.0 { w.log10() } else { f64::NAN })
        .collect();
    let mut mag = LinePlot {
        title: b.title.clone(),
        x_label: "Frequency (rad/s)".into(),
        y_label: "Magnitude (dB)".into(),
        ..Default::default()
    };
    let mut phase = LinePlot {
        title: "Phase".into(),
        x_label: "Frequency (rad/s)".into(),
        y_label: "Phase (deg)".into(),
        ..Default::default()
    };
    let (mut mb, mut pb) = (Vec::new(), Vec::new());
    for (i, c) in b.curves.iter().enumerate() {
        check_len(
            &format!("magnitude of '{}'", c.label),
            n,
            c.magnitude_db.len(),
        )?;
        check_len(&format!("phase of '{}'", c.label), n, c.phase_deg.len())?;
        mag.series.push(Series {
            label: c.label.clone(),
            x: lx.clone(),
            y: c.magnitude_db.clone(),
        });
        phase.series.push(Series {
            label: String::new(),
            x: lx.clone(),
            y: c.phase_deg.clone(),
        });
        for (band, out, what) in [
            (&c.magnitude_band_db, &mut mb, "magnitude band"),
            (&c.phase_band_deg, &mut pb, "phase band"),
        ] {
            if let Some((lo, hi)) = band {
                check_len(&format!("{what} of '{}'", c.label), n, lo.len())?;
                check_len(&format!("{what} of '{}'", c.label), n, hi.len())?;
                out.push(Band {
                    color: palette(i),
                    points: (0..n).map(|k| (lx[k], lo[k], hi[k])).collect(),
                });
            }
        }
    }
    Ok(([mag, phase], [mb, pb]))
}

/// A figure as data: what one of the drawing functions of this crate draws, kept so that
/// it can be rendered in memory ([`render_svg`]) or written ([`save`]) by the caller.
#[derive(Debug, Clone, PartialEq)]
pub enum Figure {
    /// As [`line_plot`].
    Line(LinePlot),
    /// As [`stacked_line_plots`].
    Stacked(Vec<LinePlot>),
    /// As [`line_plot_equal_axes`].
    EqualAxes(LinePlot),
    /// As [`correlation_plots`].
    Correlation(Vec<CorrelationPlot>),
    /// As [`compare_plot`].
    Compare(ComparePlot),
    /// A Bode diagram with uncertainty bands ([`BodePlot`]).
    Bode(BodePlot),
}

impl Figure {
    /// The size the drawing function of the variant uses, pixels.
    pub fn default_size(&self) -> (u32, u32) {
        match self {
            Figure::Line(_) | Figure::Compare(_) => DEFAULT_SIZE,
            Figure::Stacked(p) => stacked_size(p.len()),
            Figure::EqualAxes(_) => EQUAL_AXES_SIZE,
            Figure::Correlation(p) => correlation_size(p.len()),
            Figure::Bode(_) => stacked_size(2),
        }
    }
}

/// Shown as the path of a figure rendered in memory, in errors.
const IN_MEMORY: &str = "<in memory>";

/// Where a figure goes: a file, or an SVG string.
enum Output<'p> {
    File(&'p Path),
    Svg,
}

/// Draws `figure` at [`Figure::default_size`] to `out`; the SVG text when `out` is
/// [`Output::Svg`].
fn emit(figure: &Figure, out: Output<'_>) -> Result<Option<String>, ReportError> {
    let size = figure.default_size();
    macro_rules! go {
        ($drawable:expr) => {
            match out {
                Output::File(path) => render(path, size, &$drawable).map(|()| None),
                Output::Svg => render_string(size, &$drawable).map(Some),
            }
        };
    }
    let styled = |plot: &LinePlot| -> Vec<CurveStyle> {
        (0..plot.series.len())
            .map(|i| CurveStyle {
                color: palette(i),
                width: 2,
            })
            .collect()
    };
    match figure {
        Figure::Line(plot) => go!(LineFigure::new(plot, styled(plot))?),
        Figure::EqualAxes(plot) => {
            let mut f = LineFigure::new(plot, styled(plot))?;
            f.equal_axes = true;
            go!(f)
        }
        Figure::Stacked(panels) => {
            if panels.is_empty() {
                return Err(ReportError::EmptySeries {
                    what: "the panel list".into(),
                });
            }
            let panels = panels
                .iter()
                .map(|plot| LineFigure::new(plot, styled(plot)))
                .collect::<Result<Vec<_>, _>>()?;
            go!(StackedFigure { panels })
        }
        Figure::Correlation(panels) => go!(CorrelationFigure::new(panels)?),
        Figure::Bode(b) => {
            let (plots, bands) = bode_panels(b)?;
            let [mb, pb] = bands;
            let mut panels = Vec::with_capacity(2);
            for (plot, band) in plots.iter().zip([mb, pb]) {
                let mut f = LineFigure::new(plot, styled(plot))?.with_bands(band);
                f.log_x = true;
                panels.push(f);
            }
            go!(StackedFigure { panels })
        }
        Figure::Compare(c) => {
            if c.t_s.is_empty() {
                return Err(ReportError::EmptySeries {
                    what: "compare time axis".into(),
                });
            }
            check_len("compare measured output", c.t_s.len(), c.measured.len())?;
            for (name, sim) in &c.simulated {
                check_len(
                    &format!("compare simulation '{name}'"),
                    c.t_s.len(),
                    sim.len(),
                )?;
            }
            let (plot, styles) = compare_series(c);
            go!(LineFigure::new(&plot, styles)?)
        }
    }
}

/// Renders `figure` as an SVG document, in memory: the text that [`save`] writes to a
/// `.svg` file. The caller decides where it goes (a file, an HTML page).
///
/// # Errors
/// As the drawing function of the variant ([`line_plot`], [`compare_plot`], ...), without
/// the file errors.
pub fn render_svg(figure: &Figure) -> Result<String, ReportError> {
    emit(figure, Output::Svg).map(Option::unwrap_or_default)
}

/// Writes `figure` to `path` (`.svg` or `.png`, atomically) at [`Figure::default_size`].
///
/// # Errors
/// As the drawing function of the variant.
pub fn save(path: &Path, figure: &Figure) -> Result<(), ReportError> {
    emit(figure, Output::File(path)).map(|_| ())
}

/// Normalised-RMSE fit in percent, as reported by MATLAB's `compare`:
/// `100 · (1 − ‖y − ŷ‖ / ‖y − mean(y)‖)`.
///
/// Only sample pairs where both values are finite take part; the slices are
/// paired up to the shorter length. Returns `None` when no pair is finite or
/// the measured output is constant over them (the fit is then undefined).
/// 100 is a perfect fit; the value is unbounded below.
///
/// ```
/// let y = [1.0, 2.0, 3.0, 4.0];
/// assert_eq!(canalid_report::fit_percent(&y, &y), Some(100.0));
/// assert_eq!(canalid_report::fit_percent(&[1.0, 1.0], &[1.0, 2.0]), None);
/// ```
pub fn fit_percent(measured: &[f64], simulated: &[f64]) -> Option<f64> {
    let pairs = || {
        measured
            .iter()
            .zip(simulated)
            .filter(|(m, s)| m.is_finite() && s.is_finite())
    };
    let n = pairs().count();
    if n == 0 {
        return None;
    }
    let mean = pairs().map(|(m, _)| m).sum::<f64>() / n as f64;
    let err = pairs().map(|(m, s)| (m - s).powi(2)).sum::<f64>().sqrt();
    let spread = pairs().map(|(m, _)| (m - mean).powi(2)).sum::<f64>().sqrt();
    let fit = 100.0 * (1.0 - err / spread);
    (spread > 0.0 && fit.is_finite()).then_some(fit)
}

// ---------------------------------------------------------------------------
// Styling
// ---------------------------------------------------------------------------

/// Family name under which the embedded font is registered; plotters maps
/// `FontFamily::SansSerif` to this same name.
const FONT: &str = "sans-serif";
// Even pixel sizes only: plotters' glyph rasteriser truncates half a pixel
// size per glyph, and with odd sizes that puts dots and commas visibly
// higher than digits in PNG output.
const TITLE_SIZE: f64 = 24.0;
const PANEL_TITLE_SIZE: f64 = 20.0;
const TICK_SIZE: f64 = 16.0;
const AXIS_DESC_SIZE: f64 = 18.0;
const LEGEND_SIZE: f64 = 16.0;
/// Upper bound on tick labels per axis (plotters' own default).
const MAX_TICKS: usize = 11;
const MARGIN: u32 = 14;
const X_LABEL_AREA: u32 = 60;
const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
const MARKER_GREY: RGBColor = RGBColor(90, 90, 90);
const IN_BAND: RGBColor = RGBColor(31, 119, 180);
const OUT_BAND: RGBColor = RGBColor(214, 39, 40);

/// Colour-blind-friendly qualitative palette (Tableau 10 order), so that
/// neighbouring series are easy to tell apart on screen and in print.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn title_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, TITLE_SIZE, FontStyle::Bold)
}

fn panel_title_font() -> FontDesc<'static> {
    FontDesc::new(FontFamily::SansSerif, PANEL_TITLE_SIZE, FontStyle::Bold)
}

/// Registers DejaVu Sans with plotters exactly once per process. The outcome
/// is kept so that every later figure reports the same result instead of
/// retrying (registration of a bundled, known-good font should never fail).
fn ensure_font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        let normal =
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let bold = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
        normal.is_ok() && bold.is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font)
    }
}

// ---------------------------------------------------------------------------
// Rendering to a file
// ---------------------------------------------------------------------------

/// Anything that can draw itself on a plotters drawing area of any backend.
/// A trait (rather than a closure) because the draw code must be generic over
/// the backend, which closures cannot be.
trait Drawable {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

fn format_of(path: &Path) -> Result<Format, ReportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => Ok(Format::Svg),
        Some("png") => Ok(Format::Png),
        _ => Err(ReportError::UnsupportedExtension {
            path: path.to_path_buf(),
        }),
    }
}

/// A hidden file beside `path`. The process id and a counter keep concurrent
/// writers (threads or processes) from sharing a temporary file, and the
/// extension stays last because the PNG encoder picks its format from it.
fn temp_path(path: &Path, format: Format) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = match format {
        Format::Svg => "svg",
        Format::Png => "png",
    };
    path.with_file_name(format!(".{name}.{}-{n}.tmp.{ext}", std::process::id()))
}

fn render(path: &Path, size: (u32, u32), figure: &impl Drawable) -> Result<(), ReportError> {
    let format = format_of(path)?;
    ensure_font()?;
    let tmp = temp_path(path, format);
    let result = write_temp(path, &tmp, format, size, figure).and_then(|()| {
        fs::rename(&tmp, path).map_err(|source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        })
    });
    if result.is_err() {
        // Best effort: the original error is what the caller needs to see.
        let _ = fs::remove_file(&tmp);
    }
    result
}

fn write_temp(
    path: &Path,
    tmp: &Path,
    format: Format,
    size: (u32, u32),
    figure: &impl Drawable,
) -> Result<(), ReportError> {
    let io_err = |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let draw_err = |message: String| ReportError::Draw {
        path: path.to_path_buf(),
        message,
    };
    match format {
        Format::Svg => {
            // Render into memory first so that a drawing failure touches no file.
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                draw_and_present(&root, figure).map_err(draw_err)?;
            }
            fs::write(tmp, svg.as_bytes()).map_err(io_err)?;
        }
        Format::Png => {
            // The bitmap encoder reports I/O failures only as opaque image
            // errors; creating the file ourselves first turns the common
            // cases (missing directory, no permission) into a proper Io error.
            File::create(tmp).map_err(io_err)?;
            {
                let root = BitMapBackend::new(tmp, size).into_drawing_area();
                draw_and_present(&root, figure).map_err(draw_err)?;
            }
        }
    }
    // Flush to disk before the rename so a crash cannot leave a renamed but
    // empty figure behind.
    File::open(tmp).and_then(|f| f.sync_all()).map_err(io_err)?;
    Ok(())
}

/// Renders `figure` at `size` into an SVG document in memory.
fn render_string(size: (u32, u32), figure: &impl Drawable) -> Result<String, ReportError> {
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_and_present(&root, figure).map_err(|message| ReportError::Draw {
            path: PathBuf::from(IN_MEMORY),
            message,
        })?;
    }
    Ok(svg)
}

fn draw_and_present<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &impl Drawable,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    figure.draw(root).map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

// ---------------------------------------------------------------------------
// Data helpers
// ---------------------------------------------------------------------------

fn check_len(what: &str, expected: usize, found: usize) -> Result<(), ReportError> {
    if expected == found {
        Ok(())
    } else {
        Err(ReportError::LengthMismatch {
            what: what.to_string(),
            expected,
            found,
        })
    }
}

/// Smallest and largest finite value, or `None` if there is none.
fn finite_extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Axis range covering `[lo, hi]` with 5 % padding on each side. A constant
/// (or numerically constant) extent is widened, because plotters cannot place
/// ticks on a zero-width axis.
fn padded_range(lo: f64, hi: f64) -> Range<f64> {
    // Halves first so that extreme magnitudes do not overflow to infinity.
    let half = hi / 2.0 - lo / 2.0;
    let mid = lo / 2.0 + hi / 2.0;
    let degenerate = half <= mid.abs() * 1e-12 || half < f64::MIN_POSITIVE;
    let (lo, hi) = if degenerate {
        let d = if mid == 0.0 { 1.0 } else { mid.abs() * 0.1 };
        (mid - d, mid + d)
    } else {
        (lo, hi)
    };
    let pad = (hi / 2.0 - lo / 2.0) * 0.1;
    let (plo, phi) = (lo - pad, hi + pad);
    if plo.is_finite() && phi.is_finite() {
        plo..phi
    } else {
        lo..hi
    }
}

/// Splits a series into runs of consecutive finite points, so a gap in the
/// data shows as a gap in the line instead of a misleading straight bridge.
fn finite_runs(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut current = Vec::new();
    for (&xi, &yi) in x.iter().zip(y) {
        if xi.is_finite() && yi.is_finite() {
            current.push((xi, yi));
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Text style for labels: the embedded font at `size` in dark grey.
fn text_style(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT, size)).color(&RGBColor(30, 30, 30))
}

// ---------------------------------------------------------------------------
// Axis layout shared by all figures
// ---------------------------------------------------------------------------

/// How the tick labels of one axis are printed. It is chosen from the very
/// tick values plotters will draw, so that every label carries the same number
/// of decimals (no "2.3" next to "2.35", no "5000.0") and exactly zero never
/// prints as "-0".
#[derive(Debug, Clone, Copy, PartialEq)]
struct TickFormat {
    decimals: usize,
    scientific: bool,
    /// Ticks this close to zero are zero up to rounding in plotters.
    zero_tol: f64,
}

impl TickFormat {
    const MAX_DECIMALS: usize = 10;

    fn for_ticks(ticks: &[f64]) -> Self {
        let max_abs = ticks.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let scientific = max_abs >= 1e7 || (max_abs > 0.0 && max_abs < 1e-4);
        let step = ticks
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .filter(|d| *d > 0.0)
            .fold(f64::INFINITY, f64::min);
        let tolerance = if step.is_finite() {
            step * 1e-6
        } else {
            max_abs.max(1.0) * 1e-9
        };
        (0..=Self::MAX_DECIMALS)
            .map(|decimals| Self {
                decimals,
                scientific,
                zero_tol: tolerance,
            })
            .find(|fmt| {
                ticks.iter().all(|&v| {
                    fmt.raw(v)
                        .parse::<f64>()
                        .is_ok_and(|p| (p - v).abs() <= tolerance)
                })
            })
            .unwrap_or(Self {
                decimals: Self::MAX_DECIMALS,
                scientific,
                zero_tol: tolerance,
            })
    }

    fn raw(&self, v: f64) -> String {
        if self.scientific {
            format!("{:.*e}", self.decimals, v)
        } else {
            format!("{:.*}", self.decimals, v)
        }
    }

    fn format(&self, v: f64) -> String {
        if v.abs() <= self.zero_tol {
            // Also keeps "-0" and "0e0" off the axis.
            return if self.scientific {
                "0".into()
            } else {
                format!("{:.*}", self.decimals, 0.0)
            };
        }
        self.raw(v)
    }
}

/// Tick positions plotters will use for `range` with at most `max` labels.
fn ticks(range: &Range<f64>, max: usize) -> Vec<f64> {
    use plotters::coord::ranged1d::{BoldPoints, Ranged};
    RangedCoordf64::from(range.clone()).key_points(BoldPoints(max))
}

/// Sizes of the axis decorations of one chart, measured with the real font
/// so that long tick labels never run into the axis description and the last
/// x label is never clipped at the right edge.
struct AxesLayout {
    x_fmt: TickFormat,
    y_fmt: TickFormat,
    x_ticks: usize,
    y_ticks: usize,
    y_area: u32,
    right_margin: u32,
    /// The x values are log10 of the quantity: ticks are labelled with 10^x.
    log_x: bool,
}

impl AxesLayout {
    /// `max_x_ticks` caps the x tick count (fewer are used when the labels
    /// would crowd); `caption` is the caption's font size.
    fn measure<DB: DrawingBackend>(
        area: &DrawingArea<DB, Shift>,
        x_range: &Range<f64>,
        y_range: &Range<f64>,
        max_x_ticks: usize,
        caption: f64,
    ) -> Result<Self, DrawingAreaErrorKind<DB::ErrorType>> {
        let style = text_style(TICK_SIZE);
        let widest = |fmt: TickFormat, values: &[f64]| {
            values.iter().try_fold(0_u32, |w, &v| {
                area.estimate_text_size(&fmt.format(v), &style)
                    .map(|(tw, _)| w.max(tw))
            })
        };
        let (area_w, area_h) = area.dim_in_pixel();

        // Vertical room decides the y tick count: about 30 px per label keeps
        // them legible in short (stacked) panels.
        let plot_h = Self::plot_height(area_h, caption);
        let y_ticks = ((plot_h / 30.0) as usize).clamp(2, MAX_TICKS);
        let yt = ticks(y_range, y_ticks);
        let y_fmt = TickFormat::for_ticks(&yt);
        let y_w = widest(y_fmt, &yt)?;
        // Tick labels, tick marks and gap, then the rotated description.
        let y_area = y_w + 16 + AXIS_DESC_SIZE as u32 + 14;

        // Then the x tick count: as many as fit side by side with a gap.
        let mut x_ticks = max_x_ticks.max(2);
        loop {
            let xt = ticks(x_range, x_ticks);
            let x_fmt = TickFormat::for_ticks(&xt);
            let x_w = widest(x_fmt, &xt)?;
            // plotters centres the last x label on its tick, which may sit on
            // the right edge of the plotting area: leave half its width.
            let right_margin = (x_w / 2 + 12).max(24);
            let plot_w = area_w as f64 - (MARGIN + y_area + right_margin) as f64;
            let fits = (xt.len() as f64) * (x_w as f64 + 24.0) <= plot_w;
            if fits || x_ticks <= 2 {
                return Ok(Self {
                    x_fmt,
                    y_fmt,
                    x_ticks,
                    y_ticks,
                    y_area,
                    right_margin,
                    log_x: false,
                });
            }
            x_ticks -= 1;
        }
    }

    fn plot_height(area_h: u32, caption: f64) -> f64 {
        (area_h as f64 - (2 * MARGIN + X_LABEL_AREA) as f64 - caption * 1.6).max(1.0)
    }

    /// Approximate size in pixels of the plotting area inside `area`.
    fn plot_size(&self, area_size: (u32, u32), caption: f64) -> (f64, f64) {
        let w = area_size.0 as f64 - (MARGIN + self.y_area + self.right_margin) as f64;
        (w.max(1.0), Self::plot_height(area_size.1, caption))
    }
}

/// Something the legend should not cover: the vertical segment from `y0` to
/// `y1` at `x` (a data point when `y0 == y1`), counted `weight` times.
struct Obstacle {
    x: f64,
    y0: f64,
    y1: f64,
    weight: usize,
}

/// Picks the corner of the plotting area where a legend box of
/// `legend_px` covers the least data, preferring the upper right on ties.
fn legend_position(
    obstacles: &[Obstacle],
    x_range: &Range<f64>,
    y_range: &Range<f64>,
    plot_px: (f64, f64),
    legend_px: (f64, f64),
) -> SeriesLabelPosition {
    let fw = (legend_px.0 / plot_px.0).clamp(0.0, 1.0);
    let fh = (legend_px.1 / plot_px.1).clamp(0.0, 1.0);
    let x_span = x_range.end - x_range.start;
    let y_span = y_range.end - y_range.start;
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let cost = |right: bool, upper: bool| -> usize {
        let (bx0, bx1) = if right { (1.0 - fw, 1.0) } else { (0.0, fw) };
        let (by0, by1) = if upper { (1.0 - fh, 1.0) } else { (0.0, fh) };
        obstacles
            .iter()
            .filter(|o| {
                let x = (o.x - x_range.start) / x_span;
                let ya = (o.y0.min(o.y1) - y_range.start) / y_span;
                let yb = (o.y0.max(o.y1) - y_range.start) / y_span;
                x >= bx0 && x <= bx1 && yb >= by0 && ya <= by1
            })
            .map(|o| o.weight)
            .sum()
    };
    corners
        .into_iter()
        .min_by_key(|&(_, right, upper)| cost(right, upper))
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

/// Approximate pixel size of a legend listing `labels`.
fn legend_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &[&str],
) -> Result<(f64, f64), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = text_style(LEGEND_SIZE);
    let mut w = 0_u32;
    for l in labels {
        w = w.max(area.estimate_text_size(l, &style)?.0);
    }
    // Marker, paddings and the legend's margin to the frame.
    let width = w as f64 + 22.0 + 30.0 + LEGEND_MARGIN as f64;
    let height = labels.len() as f64 * (LEGEND_SIZE + 6.0) + 20.0 + LEGEND_MARGIN as f64;
    Ok((width, height))
}

const LEGEND_MARGIN: u32 = 12;

fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    position: SeriesLabelPosition,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart
        .configure_series_labels()
        .position(position)
        .margin(LEGEND_MARGIN)
        .label_font(text_style(LEGEND_SIZE))
        .background_style(WHITE.filled())
        .border_style(BLACK.mix(0.4))
        .draw()
}

/// The chart type of every figure: f64 on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Builds a chart with the house style: caption, measured label areas, grid.
#[allow(clippy::too_many_arguments)]
fn styled_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    caption_font: FontDesc<'_>,
    layout: &AxesLayout,
    x_range: &Range<f64>,
    y_range: &Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, caption_font)
        .margin(MARGIN)
        .margin_right(layout.right_margin)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(layout.y_area)
        .build_cartesian_2d(x_range.clone(), y_range.clone())?;
    let (x_fmt, y_fmt, log_x) = (layout.x_fmt, layout.y_fmt, layout.log_x);
    let x_label = move |v: &f64| {
        if log_x {
            pow10_label(*v)
        } else {
            x_fmt.format(*v)
        }
    };
    let y_label = move |v: &f64| y_fmt.format(*v);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(layout.x_ticks)
        .y_labels(layout.y_ticks)
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .label_style(text_style(TICK_SIZE))
        .axis_desc_style(text_style(AXIS_DESC_SIZE))
        .bold_line_style(GRID_BOLD)
        .light_line_style(GRID_LIGHT)
        .axis_style(BLACK.mix(0.8))
        .draw()?;
    Ok(chart)
}

/// The label of a tick at `v` on a log10 axis: `10^v` in plain decimals for whole decades
/// from 0.001 to 1000, with two significant digits otherwise.
fn pow10_label(v: f64) -> String {
    let r = v.round();
    if (v - r).abs() < 1e-9 && (-3.0..=3.0).contains(&r) {
        let x = 10f64.powi(r as i32);
        if r < 0.0 {
            format!("{x:.*}", (-r) as usize)
        } else {
            format!("{x:.0}")
        }
    } else if (v - r).abs() < 1e-9 {
        format!("1e{r:.0}")
    } else {
        format!("{:.1e}", 10f64.powf(v))
    }
}

// ---------------------------------------------------------------------------
// Line plots (also used by the compare figure)
// ---------------------------------------------------------------------------

/// A shaded band between two curves `(x, lower, upper)`, drawn under the lines.
#[derive(Debug, Clone)]
struct Band {
    color: RGBColor,
    points: Vec<(f64, f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct CurveStyle {
    color: RGBColor,
    width: u32,
}

struct LineFigure<'a> {
    plot: &'a LinePlot,
    styles: Vec<CurveStyle>,
    /// One unit spans as many pixels on both axes (a circle stays round).
    equal_axes: bool,
    runs: Vec<Vec<Vec<(f64, f64)>>>,
    x_range: Range<f64>,
    y_range: Range<f64>,
    /// Shaded bands drawn under the curves (the y range covers them).
    bands: Vec<Band>,
    /// The abscissae are log10 values (tick labels 10^x).
    log_x: bool,
}

impl<'a> LineFigure<'a> {
    /// Validates the data and precomputes ranges, before any file is touched.
    fn new(plot: &'a LinePlot, styles: Vec<CurveStyle>) -> Result<Self, ReportError> {
        if plot.series.is_empty() {
            return Err(ReportError::EmptySeries {
                what: format!("the series list of '{}'", plot.title),
            });
        }
        for s in &plot.series {
            if s.x.is_empty() {
                return Err(ReportError::EmptySeries {
                    what: format!("series '{}'", s.label),
                });
            }
            check_len(&format!("series '{}'", s.label), s.x.len(), s.y.len())?;
        }
        let runs: Vec<_> = plot
            .series
            .iter()
            .map(|s| finite_runs(&s.x, &s.y))
            .collect();
        let points = || runs.iter().flatten().flatten();
        let (Some((x0, x1)), Some((y0, y1))) = (
            finite_extent(points().map(|p| p.0)),
            finite_extent(points().map(|p| p.1)),
        ) else {
            return Err(ReportError::EmptySeries {
                what: format!("every series of '{}'", plot.title),
            });
        };
        Ok(Self {
            plot,
            styles,
            equal_axes: false,
            runs,
            x_range: padded_range(x0, x1),
            y_range: padded_range(y0, y1),
            bands: Vec::new(),
            log_x: false,
        })
    }

    /// Adds shaded bands (finite points only) and widens the y range to cover them.
    fn with_bands(mut self, bands: Vec<Band>) -> Self {
        let mut bands = bands;
        for b in &mut bands {
            b.points
                .retain(|(x, lo, hi)| x.is_finite() && lo.is_finite() && hi.is_finite());
        }
        let ext = finite_extent(
            bands
                .iter()
                .flat_map(|b| b.points.iter().flat_map(|p| [p.1, p.2])),
        );
        if let Some((lo, hi)) = ext {
            let (y0, y1) = (self.y_range.start, self.y_range.end);
            // Undo the padding of the curves' range before widening.
            let pad = (y1 - y0) / 12.0;
            self.y_range = padded_range((y0 + pad).min(lo), (y1 - pad).max(hi));
        }
        self.bands = bands;
        self
    }

    /// Markers that fall inside the x range; others would be drawn off-chart.
    fn visible_vlines(&self) -> impl Iterator<Item = &(f64, String)> {
        self.plot
            .vlines
            .iter()
            .filter(|(x, _)| x.is_finite() && self.x_range.contains(x))
    }
}

impl Drawable for LineFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        self.draw_panel(root, TITLE_SIZE, title_font())
    }
}

/// The x and y ranges of a chart.
type Ranges = (Range<f64>, Range<f64>);

impl LineFigure<'_> {
    /// Ranges widened so that one unit spans as many pixels on both axes.
    fn equal_ranges<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        caption: f64,
    ) -> Result<Ranges, DrawingAreaErrorKind<DB::ErrorType>> {
        let (mut xr, mut yr) = (self.x_range.clone(), self.y_range.clone());
        let (xs, ys) = (
            self.x_range.end - self.x_range.start,
            self.y_range.end - self.y_range.start,
        );
        let (xm, ym) = (
            self.x_range.start / 2.0 + self.x_range.end / 2.0,
            self.y_range.start / 2.0 + self.y_range.end / 2.0,
        );
        // Twice: the tick labels of the widened ranges can change the plotting area a little.
        for _ in 0..2 {
            let layout = AxesLayout::measure(area, &xr, &yr, MAX_TICKS, caption)?;
            let (pw, ph) = layout.plot_size(area.dim_in_pixel(), caption);
            let per_px = (xs / pw).max(ys / ph);
            let (hx, hy) = (per_px * pw / 2.0, per_px * ph / 2.0);
            if hx.is_finite() && hy.is_finite() && hx > 0.0 && hy > 0.0 {
                xr = (xm - hx)..(xm + hx);
                yr = (ym - hy)..(ym + hy);
            }
        }
        Ok((xr, yr))
    }

    /// Draws the figure in `area` with a caption of `caption` px in `font`.
    fn draw_panel<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        caption: f64,
        font: FontDesc<'_>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let plot = self.plot;
        let (x_range, y_range) = if self.equal_axes {
            self.equal_ranges(root, caption)?
        } else {
            (self.x_range.clone(), self.y_range.clone())
        };
        let mut layout = AxesLayout::measure(root, &x_range, &y_range, MAX_TICKS, caption)?;
        layout.log_x = self.log_x;
        let mut chart = styled_chart(
            root,
            &plot.title,
            font,
            &layout,
            &x_range,
            &y_range,
            &plot.x_label,
            &plot.y_label,
        )?;

        for band in &self.bands {
            if band.points.len() < 2 {
                continue;
            }
            let outline: Vec<(f64, f64)> = band
                .points
                .iter()
                .map(|p| (p.0, p.2))
                .chain(band.points.iter().rev().map(|p| (p.0, p.1)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                outline,
                band.color.mix(0.22).filled(),
            )))?;
        }

        let mut labels = Vec::new();
        for (i, (series, runs)) in plot.series.iter().zip(&self.runs).enumerate() {
            let style = self.styles.get(i).copied().unwrap_or(CurveStyle {
                color: palette(i),
                width: 2,
            });
            let shape = style.color.stroke_width(style.width);
            // An all-NaN series still gets its (empty) legend entry, so the
            // legend always lists what was asked for.
            let first = runs.first().cloned().unwrap_or_default();
            let anno = chart.draw_series(LineSeries::new(first, shape))?;
            if !series.label.is_empty() {
                labels.push(series.label.as_str());
                anno.label(series.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], shape));
            }
            for run in runs.iter().skip(1) {
                chart.draw_series(LineSeries::new(run.iter().copied(), shape))?;
            }
        }

        let (y_lo, y_hi) = (y_range.start, y_range.end);
        let x_mid = x_range.start / 2.0 + x_range.end / 2.0;
        for (x, label) in self.visible_vlines() {
            chart.draw_series(DashedLineSeries::new(
                [(*x, y_lo), (*x, y_hi)],
                8,
                5,
                MARKER_GREY.stroke_width(2),
            ))?;
            if !label.is_empty() {
                // Put the label on the side of the marker with more room so it
                // stays inside the plotting area.
                let (dx, h) = if *x < x_mid {
                    (6, HPos::Left)
                } else {
                    (-6, HPos::Right)
                };
                let style = text_style(LEGEND_SIZE)
                    .color(&MARKER_GREY)
                    .pos(Pos::new(h, VPos::Top));
                chart.draw_series(std::iter::once(
                    EmptyElement::at((*x, y_hi)) + Text::new(label.clone(), (dx, 6), style),
                ))?;
            }
        }

        if !labels.is_empty() {
            let n_points: usize = self.runs.iter().flatten().map(Vec::len).sum();
            // A marker and its label matter more than any single sample.
            let marker_weight = (n_points / 20).max(1);
            let obstacles: Vec<Obstacle> = self
                .runs
                .iter()
                .flatten()
                .flatten()
                .map(|&(x, y)| Obstacle {
                    x,
                    y0: y,
                    y1: y,
                    weight: 1,
                })
                .chain(self.visible_vlines().map(|&(x, _)| Obstacle {
                    x,
                    y0: y_lo,
                    y1: y_hi,
                    weight: marker_weight,
                }))
                .collect();
            let position = legend_position(
                &obstacles,
                &x_range,
                &y_range,
                layout.plot_size(root.dim_in_pixel(), caption),
                legend_size(root, &labels)?,
            );
            draw_legend(&mut chart, position)?;
        }
        Ok(())
    }
}

/// Line figures stacked top to bottom, each with its own axes.
struct StackedFigure<'a> {
    panels: Vec<LineFigure<'a>>,
}

impl Drawable for StackedFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let areas = root.split_evenly((self.panels.len(), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            panel.draw_panel(area, PANEL_TITLE_SIZE, panel_title_font())?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------
// Correlation plots
// ---------------------------------------------------------------------------

struct CorrelationPanel<'a> {
    plot: &'a CorrelationPlot,
    /// Half-width of the band, `None` when the bound is not usable.
    bound: Option<f64>,
    points: Vec<(f64, f64)>,
    x_range: Range<f64>,
    y_range: Range<f64>,
    /// At most this many x ticks, so that ticks never fall between lags.
    x_ticks: usize,
}

struct CorrelationFigure<'a> {
    panels: Vec<CorrelationPanel<'a>>,
}

impl<'a> CorrelationFigure<'a> {
    fn new(plots: &'a [CorrelationPlot]) -> Result<Self, ReportError> {
        if plots.is_empty() {
            return Err(ReportError::EmptySeries {
                what: "the correlation panel list".into(),
            });
        }
        let mut panels = Vec::with_capacity(plots.len());
        for plot in plots {
            let what = format!("correlation panel '{}'", plot.title);
            check_len(&what, plot.lags.len(), plot.values.len())?;
            let points: Vec<(f64, f64)> = plot
                .lags
                .iter()
                .zip(&plot.values)
                .filter(|(_, v)| v.is_finite())
                .map(|(&k, &v)| (k as f64, v))
                .collect();
            let bound = Some(plot.bound.abs()).filter(|b| b.is_finite() && *b > 0.0);
            let Some((k0, k1)) = finite_extent(points.iter().map(|p| p.0)) else {
                return Err(ReportError::EmptySeries { what });
            };
            // The band and the zero line belong in view even when every
            // value is on one side of them.
            let ys = points
                .iter()
                .map(|p| p.1)
                .chain([0.0])
                .chain(bound.into_iter().flat_map(|b| [-b, b]));
            let (y0, y1) = finite_extent(ys).unwrap_or((-1.0, 1.0));
            // At least half a lag of room so the outermost stems do not sit
            // on the frame.
            let x_range = padded_range(k0, k1);
            let x_range = x_range.start.min(k0 - 0.5)..x_range.end.max(k1 + 0.5);
            // With fewer ticks than lags + 2, plotters never needs a step
            // below one lag.
            let span = (k1 - k0).clamp(0.0, MAX_TICKS as f64) as usize;
            panels.push(CorrelationPanel {
                plot,
                bound,
                points,
                x_range,
                y_range: padded_range(y0, y1),
                x_ticks: (span + 2).min(MAX_TICKS),
            });
        }
        Ok(Self { panels })
    }
}

impl Drawable for CorrelationFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let areas = root.split_evenly((self.panels.len(), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_correlation_panel(panel, area)?;
        }
        Ok(())
    }
}

fn draw_correlation_panel<DB: DrawingBackend>(
    panel: &CorrelationPanel<'_>,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let layout = AxesLayout::measure(
        area,
        &panel.x_range,
        &panel.y_range,
        panel.x_ticks,
        PANEL_TITLE_SIZE,
    )?;
    let mut chart = styled_chart(
        area,
        &panel.plot.title,
        panel_title_font(),
        &layout,
        &panel.x_range,
        &panel.y_range,
        "Lag k (samples)",
        "Correlation",
    )?;

    let (x_lo, x_hi) = (panel.x_range.start, panel.x_range.end);
    let mut labels = Vec::new();
    let bound_label = panel.bound.map(|b| format!("±{b:.3} bound"));
    if let Some(b) = panel.bound {
        // A faint fill makes the band readable at a glance; the dashed edges
        // carry the exact bound.
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x_lo, -b), (x_hi, b)],
            IN_BAND.mix(0.07).filled(),
        )))?;
    }
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(x_lo, 0.0), (x_hi, 0.0)],
        BLACK.mix(0.6).stroke_width(1),
    )))?;
    if let (Some(b), Some(label)) = (panel.bound, &bound_label) {
        let dash = OUT_BAND.mix(0.85).stroke_width(2);
        labels.push(label.as_str());
        chart
            .draw_series(DashedLineSeries::new([(x_lo, b), (x_hi, b)], 8, 5, dash))?
            .label(label.as_str())
            .legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 22, y)], 6, 4, dash));
        chart.draw_series(DashedLineSeries::new([(x_lo, -b), (x_hi, -b)], 8, 5, dash))?;
    }

    let outside = |v: f64| panel.bound.is_some_and(|b| v.abs() > b);
    let (out, inside): (Vec<_>, Vec<_>) = panel.points.iter().partition(|p| outside(p.1));
    // With a band, the legend explains only the band and the red outliers:
    // two rows keep it clear of the stems in a half-height panel, and blue
    // stems need no explanation beyond the axis title.
    let inside_label = panel.bound.is_none().then_some("r(k)");
    for (points, color, label) in [
        (inside, IN_BAND, inside_label),
        (out, OUT_BAND, Some("outside bound")),
    ] {
        if points.is_empty() {
            continue;
        }
        let stem = color.stroke_width(2);
        let anno = chart.draw_series(
            points
                .iter()
                .map(|&&(k, v)| PathElement::new(vec![(k, 0.0), (k, v)], stem)),
        )?;
        if let Some(label) = label {
            labels.push(label);
            anno.label(label)
                .legend(move |(x, y)| Circle::new((x + 11, y), 4, color.filled()));
        }
        chart.draw_series(
            points
                .iter()
                .map(|&&(k, v)| Circle::new((k, v), 4, color.filled())),
        )?;
    }

    if labels.is_empty() {
        return Ok(());
    }
    let obstacles: Vec<Obstacle> = panel
        .points
        .iter()
        .map(|&(k, v)| Obstacle {
            x: k,
            y0: 0.0,
            y1: v,
            weight: 1,
        })
        .collect();
    let position = legend_position(
        &obstacles,
        &panel.x_range,
        &panel.y_range,
        layout.plot_size(area.dim_in_pixel(), PANEL_TITLE_SIZE),
        legend_size(area, &labels)?,
    );
    draw_legend(&mut chart, position)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_axes_give_the_same_scale_on_both_axes() {
        let plot = LinePlot {
            title: "circle".into(),
            x_label: "Re".into(),
            y_label: "Im".into(),
            series: vec![Series {
                label: "wide".into(),
                x: vec![-4.0, 4.0],
                y: vec![-0.5, 0.5],
            }],
            vlines: vec![],
        };
        ensure_font().unwrap();
        let mut figure = LineFigure::new(&plot, vec![]).unwrap();
        figure.equal_axes = true;
        let mut svg = String::new();
        let root = SVGBackend::with_string(&mut svg, EQUAL_AXES_SIZE).into_drawing_area();
        let (xr, yr) = figure.equal_ranges(&root, TITLE_SIZE).unwrap();
        let layout = AxesLayout::measure(&root, &xr, &yr, MAX_TICKS, TITLE_SIZE).unwrap();
        let (pw, ph) = layout.plot_size(root.dim_in_pixel(), TITLE_SIZE);
        let (ux, uy) = ((xr.end - xr.start) / pw, (yr.end - yr.start) / ph);
        // The layout is re-measured once after widening; tick labels may still shift the
        // plotting area by a few pixels out of ~700.
        assert!((ux / uy - 1.0).abs() < 0.02, "{ux} vs {uy}");
        // The data stay inside.
        assert!(xr.start <= -4.0 && xr.end >= 4.0 && yr.start <= -0.5 && yr.end >= 0.5);
    }

    #[test]
    fn log_tick_labels() {
        assert_eq!(pow10_label(-3.0), "0.001");
        assert_eq!(pow10_label(0.0), "1");
        assert_eq!(pow10_label(2.0), "100");
        assert_eq!(pow10_label(-5.0), "1e-5");
        assert_eq!(pow10_label(-3.5), "3.2e-4");
    }

    #[test]
    fn bode_with_band_renders_and_checks_lengths() {
        let w: Vec<f64> = (0..50)
            .map(|k| 10f64.powf(-4.0 + k as f64 * 0.06))
            .collect();
        let mag: Vec<f64> = w
            .iter()
            .map(|w| -10.0 * (1.0 + (100.0 * w).powi(2)).log10())
            .collect();
        let ph: Vec<f64> = w.iter().map(|w| -(100.0 * w).atan().to_degrees()).collect();
        let lo: Vec<f64> = mag.iter().map(|m| m - 3.0).collect();
        let hi: Vec<f64> = mag.iter().map(|m| m + 3.0).collect();
        let fig = Figure::Bode(BodePlot {
            title: "G".into(),
            w_rad_s: w.clone(),
            curves: vec![BodeCurve {
                label: "model".into(),
                magnitude_db: mag.clone(),
                phase_deg: ph.clone(),
                magnitude_band_db: Some((lo.clone(), hi.clone())),
                phase_band_deg: None,
            }],
        });
        let svg = render_svg(&fig).unwrap();
        // The band is a filled polygon; the log axis labels whole decades in decimals.
        assert!(svg.contains("<polygon"), "no band drawn");
        let text: String = svg.split_whitespace().collect();
        assert!(
            text.contains(">0.001<") && text.contains(">0.01<"),
            "decade labels"
        );
        let bad = Figure::Bode(BodePlot {
            title: "G".into(),
            w_rad_s: w,
            curves: vec![BodeCurve {
                label: "model".into(),
                magnitude_db: mag,
                phase_deg: ph,
                magnitude_band_db: Some((lo, vec![0.0])),
                phase_band_deg: None,
            }],
        });
        assert!(matches!(
            render_svg(&bad),
            Err(ReportError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn render_svg_is_the_text_save_writes() {
        let dir = tempfile::tempdir().unwrap();
        let fig = Figure::Compare(ComparePlot {
            title: "level".into(),
            t_s: vec![0.0, 60.0, 120.0],
            measured: vec![1.0, 2.0, 1.5],
            simulated: vec![("ARX".into(), vec![1.1, 1.9, 1.4])],
            ..Default::default()
        });
        let svg = render_svg(&fig).unwrap();
        assert!(svg.contains("<svg") && svg.contains("level"), "{svg}");
        let path = dir.path().join("c.svg");
        save(&path, &fig).unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), svg);
        assert!(matches!(
            render_svg(&Figure::Stacked(vec![])),
            Err(ReportError::EmptySeries { .. })
        ));
    }

    #[test]
    fn stacked_panels_are_all_drawn() {
        let dir = tempfile::tempdir().unwrap();
        let panel = |title: &str| LinePlot {
            title: title.into(),
            x_label: "t".into(),
            y_label: "y".into(),
            series: vec![Series {
                label: "a".into(),
                x: vec![0.0, 1.0, 2.0],
                y: vec![0.0, 1.0, 0.5],
            }],
            vlines: vec![(1.0, "marker".into())],
        };
        let path = dir.path().join("two.svg");
        stacked_line_plots(&path, &[panel("upper panel"), panel("lower panel")]).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("upper panel") && svg.contains("lower panel"));
        assert_eq!(stacked_size(2), (1000, 800));
        let png = dir.path().join("two.png");
        stacked_line_plots(&png, &[panel("p")]).unwrap();
        assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
        assert!(matches!(
            stacked_line_plots(&path, &[]),
            Err(ReportError::EmptySeries { .. })
        ));
    }

    #[test]
    fn padded_range_of_constant_is_nonzero() {
        let r = padded_range(3.0, 3.0);
        assert!(r.start < 3.0 && r.end > 3.0);
        let r = padded_range(0.0, 0.0);
        assert!(r.start < 0.0 && r.end > 0.0);
    }

    #[test]
    fn padded_range_pads_five_percent() {
        let r = padded_range(0.0, 10.0);
        assert!((r.start + 0.5).abs() < 1e-12 && (r.end - 10.5).abs() < 1e-12);
    }

    #[test]
    fn padded_range_survives_extremes() {
        let r = padded_range(-f64::MAX, f64::MAX);
        assert!(r.start.is_finite() && r.end.is_finite() && r.start < r.end);
    }

    #[test]
    fn tick_format_uses_common_decimals() {
        let fmt = TickFormat::for_ticks(&[0.0, 5000.0, 10000.0]);
        assert_eq!(fmt.format(5000.0), "5000");
        let fmt = TickFormat::for_ticks(&[2.25, 2.3, 2.35]);
        assert_eq!(fmt.format(2.3), "2.30");
        let fmt = TickFormat::for_ticks(&[-0.05, 0.0, 0.05]);
        assert_eq!(fmt.format(-1e-17), "0.00");
        let fmt = TickFormat::for_ticks(&[0.0, 2e7, 4e7]);
        assert_eq!(fmt.format(2e7), "2e7");
        assert_eq!(fmt.format(0.0), "0");
        let fmt = TickFormat::for_ticks(&[-1e-6, 0.0, 1e-6]);
        assert_eq!(fmt.format(1e-6), "1e-6");
        assert_eq!(fmt.format(-1e-22), "0");
        assert_eq!(TickFormat::for_ticks(&[]).format(1.0), "1");
    }

    #[test]
    fn ticks_match_plotters() {
        let t = ticks(&(-0.5..3.5), 5);
        assert_eq!(t, vec![0.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn legend_avoids_data() {
        // Data only in the upper right quarter: the legend goes elsewhere.
        let obstacles: Vec<Obstacle> = (0..50)
            .map(|i| Obstacle {
                x: 0.8 + i as f64 * 0.004,
                y0: 0.9,
                y1: 0.9,
                weight: 1,
            })
            .collect();
        let pos = legend_position(
            &obstacles,
            &(0.0..1.0),
            &(0.0..1.0),
            (800.0, 400.0),
            (200.0, 80.0),
        );
        assert!(matches!(pos, SeriesLabelPosition::UpperLeft));
    }

    #[test]
    fn runs_break_at_nan() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0];
        let y = [1.0, f64::NAN, 2.0, 3.0, f64::INFINITY];
        assert_eq!(
            finite_runs(&x, &y),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
    }

    #[test]
    fn extension_is_case_insensitive() {
        assert_eq!(format_of(Path::new("a.SVG")).unwrap(), Format::Svg);
        assert_eq!(format_of(Path::new("a.Png")).unwrap(), Format::Png);
        assert!(format_of(Path::new("a.pdf")).is_err());
        assert!(format_of(Path::new("noext")).is_err());
    }

    #[test]
    fn fit_ignores_nan_and_handles_constant() {
        let y = [1.0, 2.0, f64::NAN, 4.0];
        let s = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(fit_percent(&y, &s), Some(100.0));
        let mean = [7.0 / 3.0; 4];
        assert!(fit_percent(&y, &mean).unwrap().abs() < 1e-12);
        assert_eq!(fit_percent(&[2.0, 2.0], &[2.0, 2.0]), None);
        assert_eq!(fit_percent(&[], &[]), None);
    }
}
