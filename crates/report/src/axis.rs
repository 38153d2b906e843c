//! Time axes a reader can take in at a glance: seconds for a lab canal that settles in a
//! minute, minutes for a pool that answers in half an hour, hours for a day-long record,
//! and the clock time of the first sample when the data carried timestamps.

use crate::{LinePlot, Series};

/// Sample times from this value on (s since the Unix epoch: 1980-01-01 00:00 UTC) are
/// clock times of timestamped data, not times from a record's start.
pub const CLOCK_EPOCH_FROM_S: f64 = 315_532_800.0;

/// Up to this span the axis is in seconds (a lab canal, a fast loop).
const SECONDS_UP_TO_S: f64 = 600.0;
/// Up to this span the axis is in minutes; above, in hours.
const MINUTES_UP_TO_S: f64 = 3.0 * 3600.0;

/// The unit and origin of a time axis: a plotted abscissa is `(t_s - origin_s) / unit_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeAxis {
    /// Seconds per axis unit (1, 60 or 3600).
    pub unit_s: f64,
    /// Time subtracted before scaling, s (the first sample for clock-time axes, else 0).
    pub origin_s: f64,
    /// The axis description, e.g. `Time (h)` or `Time (h from 2024-05-01 08:00 UTC)`.
    pub label: String,
}

impl TimeAxis {
    /// The axis for a record spanning `span_s` seconds, times measured from its start:
    /// seconds up to 10 min, minutes up to 3 h, hours beyond. A non-finite or negative
    /// span gives seconds.
    ///
    /// ```
    /// use canalid_report::TimeAxis;
    /// assert_eq!(TimeAxis::for_span(60.0).label, "Time (s)");
    /// assert_eq!(TimeAxis::for_span(1800.0).label, "Time (min)");
    /// assert_eq!(TimeAxis::for_span(7.0 * 3600.0).label, "Time (h)");
    /// ```
    pub fn for_span(span_s: f64) -> Self {
        let (unit_s, name) = unit_for(span_s);
        TimeAxis {
            unit_s,
            origin_s: 0.0,
            label: format!("Time ({name})"),
        }
    }

    /// The axis for samples at `t_s` (s): [`TimeAxis::for_span`] of their span.
    pub fn for_times(t_s: &[f64]) -> Self {
        Self::for_span(span(t_s))
    }

    /// The axis for the sample times `t_s` of a record: when they are clock times (seconds
    /// since the Unix epoch after 1980-01-01, as canalid reads ISO timestamps) the axis
    /// starts at the first of them and says its date ([`TimeAxis::clock`]); otherwise
    /// [`TimeAxis::for_times`].
    ///
    /// ```
    /// use canalid_report::TimeAxis;
    /// let t: Vec<f64> = (0..421).map(|k| 1_714_550_400.0 + 60.0 * k as f64).collect();
    /// let a = TimeAxis::for_record(&t);
    /// assert_eq!(a.label, "Time (h from 2024-05-01 08:00 UTC)");
    /// assert_eq!(a.scale(t[420]), 7.0);
    /// assert_eq!(TimeAxis::for_record(&[0.0, 60.0]).label, "Time (s)");
    /// ```
    pub fn for_record(t_s: &[f64]) -> Self {
        match t_s.iter().copied().find(|t| t.is_finite()) {
            Some(first) if first >= CLOCK_EPOCH_FROM_S => Self::clock(first, span(t_s)),
            _ => Self::for_times(t_s),
        }
    }

    /// A clock-time axis: times `t_s` are seconds since the Unix epoch (data with ISO
    /// timestamps), plotted from `start_epoch_s` in the unit of [`TimeAxis::for_span`],
    /// the origin written in the label in UTC. A start that is not a representable date
    /// gives the plain axis.
    ///
    /// ```
    /// use canalid_report::TimeAxis;
    /// // 2024-05-01 08:00:00 UTC.
    /// let a = TimeAxis::clock(1_714_550_400.0, 7.0 * 3600.0);
    /// assert_eq!(a.label, "Time (h from 2024-05-01 08:00 UTC)");
    /// assert_eq!(a.scale(1_714_550_400.0 + 5400.0), 1.5);
    /// ```
    pub fn clock(start_epoch_s: f64, span_s: f64) -> Self {
        let (unit_s, name) = unit_for(span_s);
        match clock_text(start_epoch_s) {
            Some(text) => TimeAxis {
                unit_s,
                origin_s: start_epoch_s,
                label: format!("Time ({name} from {text} UTC)"),
            },
            None => Self::for_span(span_s),
        }
    }

    /// The abscissa of time `t_s`.
    pub fn scale(&self, t_s: f64) -> f64 {
        (t_s - self.origin_s) / self.unit_s
    }

    /// The axis unit's short name: `s`, `min` or `h`.
    pub fn unit_name(&self) -> &'static str {
        if self.unit_s == 3600.0 {
            "h"
        } else if self.unit_s == 60.0 {
            "min"
        } else {
            "s"
        }
    }
}

fn span(t_s: &[f64]) -> f64 {
    let finite = t_s.iter().copied().filter(|t| t.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

fn unit_for(span_s: f64) -> (f64, &'static str) {
    if !(span_s.is_finite() && span_s > SECONDS_UP_TO_S) {
        (1.0, "s")
    } else if span_s <= MINUTES_UP_TO_S {
        (60.0, "min")
    } else {
        (3600.0, "h")
    }
}

/// `YYYY-MM-DD HH:MM` (with seconds when not on a minute) of an epoch time.
fn clock_text(epoch_s: f64) -> Option<String> {
    if !epoch_s.is_finite() || epoch_s.abs() > 1e13 {
        return None;
    }
    let secs = epoch_s.floor() as i64;
    let dt = chrono::DateTime::from_timestamp(secs, 0)?;
    Some(if secs % 60 == 0 {
        dt.format("%Y-%m-%d %H:%M").to_string()
    } else {
        dt.format("%Y-%m-%d %H:%M:%S").to_string()
    })
}

impl LinePlot {
    /// The plot with every series' abscissae and every vertical marker, times in seconds,
    /// put on `axis` (which also gives the x label).
    pub fn with_time_axis(mut self, axis: &TimeAxis) -> Self {
        for s in &mut self.series {
            rescale(s, axis);
        }
        for v in &mut self.vlines {
            v.0 = axis.scale(v.0);
        }
        self.x_label = axis.label.clone();
        self
    }
}

impl LinePlot {
    /// The plot with its abscissae, times in seconds, put on the axis that suits their span
    /// ([`TimeAxis::for_record`] of every series' times together).
    ///
    /// ```
    /// use canalid_report::{LinePlot, Series};
    /// let p = LinePlot {
    ///     series: vec![Series { label: "y".into(), x: vec![0.0, 1800.0, 3600.0], y: vec![0.0; 3] }],
    ///     ..Default::default()
    /// }
    /// .with_auto_time_axis();
    /// assert_eq!((p.x_label.as_str(), p.series[0].x[2]), ("Time (min)", 60.0));
    /// ```
    pub fn with_auto_time_axis(self) -> Self {
        let t: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| [s.x.first(), s.x.last()])
            .flatten()
            .copied()
            .collect();
        let first = self
            .series
            .iter()
            .find_map(|s| s.x.iter().copied().find(|x| x.is_finite()));
        // The first sample's time decides clock or not; the span covers every series.
        let mut ordered = Vec::with_capacity(t.len() + 1);
        ordered.extend(first);
        ordered.extend(t);
        let axis = TimeAxis::for_record(&ordered);
        self.with_time_axis(&axis)
    }
}

fn rescale(s: &mut Series, axis: &TimeAxis) {
    for x in &mut s.x {
        *x = axis.scale(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_boundaries() {
        assert_eq!(TimeAxis::for_span(600.0).unit_s, 1.0);
        assert_eq!(TimeAxis::for_span(600.1).unit_s, 60.0);
        assert_eq!(TimeAxis::for_span(10_800.0).unit_s, 60.0);
        assert_eq!(TimeAxis::for_span(10_800.1).unit_s, 3600.0);
        assert_eq!(TimeAxis::for_span(f64::NAN).unit_s, 1.0);
        assert_eq!(
            TimeAxis::for_times(&[0.0, 60.0, f64::NAN, 25_200.0]).label,
            "Time (h)"
        );
        assert_eq!(TimeAxis::for_times(&[]).label, "Time (s)");
    }

    #[test]
    fn clock_axis_and_rescaled_plot() {
        // 1970-01-02 00:00:30 UTC: seconds are shown when not on a minute.
        let a = TimeAxis::clock(86_430.0, 120.0);
        assert_eq!(a.label, "Time (s from 1970-01-02 00:00:30 UTC)");
        assert_eq!(a.scale(86_460.0), 30.0);
        // Not a date: the plain axis.
        assert_eq!(TimeAxis::clock(f64::INFINITY, 120.0).label, "Time (s)");
        let p = LinePlot {
            series: vec![Series {
                label: "y".into(),
                x: vec![0.0, 3600.0, 7200.0],
                y: vec![1.0, 2.0, 3.0],
            }],
            vlines: vec![(5400.0, "split".into())],
            ..Default::default()
        }
        .with_time_axis(&TimeAxis::for_span(7200.0));
        assert_eq!(p.series[0].x, vec![0.0, 60.0, 120.0]);
        assert_eq!(p.vlines[0].0, 90.0);
        assert_eq!(p.x_label, "Time (min)");
    }
}
