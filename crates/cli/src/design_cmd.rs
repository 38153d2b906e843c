//! `canalid design`: experiment signals (paper 000's PRBS, maximum-length PRBS, steps) and
//! their spectrum against the bandwidth of a target model.

use crate::bad_input;
use crate::output::{check_writable, emit_json};
use anyhow::{Context, Result};
use canalid_data::{
    excitation_spectrum, power_fraction_below, prbs_holds, step_signal, switch_count, write_csv,
    DataError, Dataset, ExcitationSpectrum, Prbs, PrbsSpec, StepSpec,
};
use canalid_ident::continuous::bandwidth_3db_rad_s;
use canalid_ident::IdentError;
use std::path::{Path, PathBuf};

/// Arguments of `canalid design`.
#[derive(clap::Args, Debug)]
pub struct DesignArgs {
    #[command(subcommand)]
    pub kind: Kind,
}

/// Options shared by every signal.
#[derive(clap::Args, Debug)]
pub struct Common {
    /// Sample time, s.
    #[arg(long, value_name = "SECONDS")]
    pub ts: f64,
    /// Operating point added to the signal (e.g. the gate opening the experiment starts from).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub offset: f64,
    /// CSV file to write (columns time_s and the signal).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Name of the signal column.
    #[arg(long, default_value = "u")]
    pub column: String,
    /// A model (identify JSON) whose bandwidth the spectrum is compared with.
    #[arg(long, value_name = "MODEL.json")]
    pub target_model: Option<PathBuf>,
    /// Write the design summary (holds, spectrum, bandwidth) as JSON to FILE or `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

/// The signals.
#[derive(clap::Subcommand, Debug)]
pub enum Kind {
    /// Paper 000's PRBS: +-amplitude, switching only on multiples of the base interval, each
    /// hold a multiple of it of at most --max-hold.
    Prbs {
        /// Level, input units (paper 000: 100 cm).
        #[arg(long)]
        amplitude: f64,
        /// Base interval, s (paper 000: 600).
        #[arg(long)]
        base_interval: f64,
        /// Longest hold, s (paper 000: 3000).
        #[arg(long)]
        max_hold: f64,
        /// Duration, s (paper 000: 25200, 7 h).
        #[arg(long)]
        duration: f64,
        /// Seed of the hold lengths.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[command(flatten)]
        common: Common,
    },
    /// Maximum-length shift-register PRBS (period 2^bits - 1 clocks; the clock period sets the
    /// band: -3 dB at 0.443/T_clock Hz, first null at 1/T_clock).
    Mls {
        /// Register length, 2..=31.
        #[arg(long)]
        bits: u32,
        /// Clock period in samples.
        #[arg(long)]
        clock: usize,
        /// Level, input units.
        #[arg(long)]
        amplitude: f64,
        /// Number of samples.
        #[arg(long)]
        samples: usize,
        #[command(flatten)]
        common: Common,
    },
    /// A step of --amplitude at --step-time.
    Step {
        /// Step size, input units.
        #[arg(long, allow_hyphen_values = true)]
        amplitude: f64,
        /// Time of the step, s.
        #[arg(long)]
        step_time: f64,
        /// Duration, s.
        #[arg(long)]
        duration: f64,
        #[command(flatten)]
        common: Common,
    },
}

#[derive(serde::Serialize)]
struct Target {
    model: String,
    bandwidth_rad_s: f64,
    power_fraction_below_bandwidth: f64,
}

#[derive(serde::Serialize)]
struct DesignOutput {
    schema_version: u32,
    kind: String,
    samples: usize,
    sample_time_s: f64,
    switches: usize,
    holds_s: Option<Vec<f64>>,
    clock_period_s: Option<f64>,
    period_s: Option<f64>,
    band_3db_rad_s: Option<f64>,
    spectrum: ExcitationSpectrum,
    target: Option<Target>,
}

/// The -3 dB bandwidth of the model in `path` (rad/s), with the file named in the errors.
fn bandwidth(path: &Path) -> Result<f64> {
    let (m, _) = crate::convert_cmd::load_model(path)?;
    bandwidth_3db_rad_s(&m).map_err(|e| match e {
        IdentError::NoBandwidth { .. } => bad_input(format!(
            "{}: the model has no finite static gain, so no -3 dB bandwidth",
            path.display()
        )),
        e => bad_input(format!("{}: {e}", path.display())),
    })
}

pub fn run(a: DesignArgs) -> Result<()> {
    let common = match &a.kind {
        Kind::Prbs { common, .. } | Kind::Mls { common, .. } | Kind::Step { common, .. } => common,
    };
    if !(common.ts.is_finite() && common.ts > 0.0) {
        return Err(bad_input(format!(
            "--ts {}: the sample time must be a positive number of seconds",
            common.ts
        )));
    }
    // Every number of the signal finite where it is read (a NaN offset was written out).
    let mut numbers = vec![("--offset", common.offset)];
    match &a.kind {
        Kind::Prbs {
            amplitude,
            base_interval,
            max_hold,
            duration,
            ..
        } => numbers.extend([
            ("--amplitude", *amplitude),
            ("--base-interval", *base_interval),
            ("--max-hold", *max_hold),
            ("--duration", *duration),
        ]),
        Kind::Mls { amplitude, .. } => numbers.push(("--amplitude", *amplitude)),
        Kind::Step {
            amplitude,
            step_time,
            duration,
            ..
        } => numbers.extend([
            ("--amplitude", *amplitude),
            ("--step-time", *step_time),
            ("--duration", *duration),
        ]),
    }
    for (flag, v) in numbers {
        if !v.is_finite() {
            return Err(bad_input(format!("{flag} {v}: give a finite number")));
        }
    }
    // The signal's length, checked before it is generated.
    let (flag, n, fix) = match &a.kind {
        Kind::Prbs { duration, .. } | Kind::Step { duration, .. } => (
            "--duration, --ts",
            duration / common.ts,
            "lower --duration or raise --ts",
        ),
        Kind::Mls { samples, .. } => ("--samples", *samples as f64, "lower --samples"),
    };
    crate::limits::check_with_fix(
        flag,
        "the signal",
        n,
        crate::limits::MAX_SAMPLES,
        "samples",
        fix,
    )?;
    // Its time column finite and exact to the second: at most 1e12 s (31 700 years).
    if n * common.ts > 1e12 {
        return Err(bad_input(format!(
            "--ts {}: the signal would last {:.3e} s, past the 1e12 s that a time column holds; give the sample time in seconds",
            crate::output::num(common.ts),
            n * common.ts
        )));
    }
    check_writable(&common.out, "--out")?;
    if let Some(j) = common.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    let ts = common.ts;
    let mut holds = None;
    let mut clock_period_s = None;
    let mut period_s = None;
    let mut band = None;
    let (kind, signal) = match &a.kind {
        Kind::Prbs {
            amplitude,
            base_interval,
            max_hold,
            duration,
            seed,
            ..
        } => {
            let spec = PrbsSpec {
                amplitude: *amplitude,
                base_interval_s: *base_interval,
                max_hold_s: *max_hold,
                duration_s: *duration,
                sample_time_s: ts,
                seed: *seed,
            };
            holds = Some(prbs_holds(&spec).map_err(|e| bad_input(e.to_string()))?);
            (
                "prbs",
                spec.generate().map_err(|e| bad_input(e.to_string()))?,
            )
        }
        Kind::Mls {
            bits,
            clock,
            amplitude,
            samples,
            ..
        } => {
            let p = Prbs {
                register_bits: *bits,
                clock_period_samples: *clock,
                amplitude: *amplitude,
            };
            let x = p
                .try_sequence(*samples)
                .map_err(|e| bad_input(e.to_string()))?;
            clock_period_s = Some(p.clock_period_s(ts));
            period_s = Some(p.period_s(ts));
            band = Some(p.band_3db_rad_s(ts));
            ("mls", x)
        }
        Kind::Step {
            amplitude,
            step_time,
            duration,
            ..
        } => {
            let spec = StepSpec {
                amplitude: *amplitude,
                step_time_s: *step_time,
                duration_s: *duration,
                sample_time_s: ts,
            };
            let x = step_signal(&spec).map_err(|e| match e {
                DataError::InvalidStepTiming { .. } => bad_input(format!(
                    "--step-time {step_time} --duration {duration}: the step must fall inside the experiment (0 <= step time < duration)"
                )),
                DataError::InvalidStep {
                    parameter, reason, ..
                } => {
                    let flag = match parameter {
                        "amplitude" => format!("--amplitude {amplitude}"),
                        "duration_s" => format!("--duration {duration}"),
                        _ => format!("--ts {ts}"),
                    };
                    bad_input(format!("{flag}: {reason}"))
                }
                e => bad_input(e.to_string()),
            })?;
            ("step", x)
        }
    };
    let n = signal.len();
    let switches = switch_count(&signal);
    let spectrum = excitation_spectrum(&signal, ts).map_err(|e| bad_input(e.to_string()))?;
    let target = match &common.target_model {
        Some(p) => {
            let wb = bandwidth(p)?;
            Some(Target {
                model: p.display().to_string(),
                bandwidth_rad_s: wb,
                power_fraction_below_bandwidth: power_fraction_below(&signal, ts, wb)
                    .map_err(|e| bad_input(e.to_string()))?,
            })
        }
        None => None,
    };
    let values: Vec<f64> = signal.iter().map(|v| v + common.offset).collect();
    let ds = Dataset::new(ts, vec![common.column.clone()], vec![values])
        .map_err(|e| bad_input(e.to_string()))?;
    write_csv(&common.out, &ds, Some("time_s")).context("cannot write the signal")?;
    let out = DesignOutput {
        schema_version: 1,
        kind: kind.into(),
        samples: n,
        sample_time_s: ts,
        switches,
        holds_s: holds,
        clock_period_s,
        period_s,
        band_3db_rad_s: band,
        spectrum,
        target,
    };
    if common.json.as_deref() != Some("-") {
        say!(
            "{} signal: {} samples at {} s, {} switches, written to {}",
            kind,
            n,
            ts,
            switches,
            common.out.display()
        );
        if let Some(t) = &out.target {
            say!(
                "target model bandwidth {:.4e} rad/s; {:.1} % of the signal power lies below it",
                t.bandwidth_rad_s,
                100.0 * t.power_fraction_below_bandwidth
            );
        }
    }
    if let Some(j) = &common.json {
        emit_json(j, &out)?;
    }
    Ok(())
}
