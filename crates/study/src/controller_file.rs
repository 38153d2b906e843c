//! A tuned controller read for export to a PLC (`canalid controller export`): from a
//! study's `report.json` (its `controller.recommended`), a `canalid tune ... --json` result,
//! or a controllers TOML of `canalid canal control` (`[[pool]]` tables), the parameters of
//! the block of [`canalid_design::plc`] and the design they come from.
//!
//! **What the output is.** A study's or a tune's PI acts on the gate value of the
//! identified model (its input units); the block's output is that value. A canal
//! controller's PI computes a gate *flow* (`canal control`): the block outputs the flow set
//! point, held at or above 0 (a gate passes no negative flow: the canal loop closes the gate
//! for a flow <= 0), and the opening limits of the file (height, speed, minimum movement)
//! are for the gate opening that passes it, as the canal loop applies them after inverting
//! the gate law; the flow the applied opening passes is the block's read-back
//! (`u_applied`, `track_applied`), the canal loop's anti-windup.

// `!(x >= 0.0)` is deliberate: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::canal_loop::{controllers_from_toml_any, LoopError};
use canalid_design::plc::{Design, ExportedPi, PiParams, PlcError};
use serde_json::Value;

/// What can be wrong with a controller file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerFileError {
    /// The file is none of the three kinds.
    #[error("`{file}`: {reason}")]
    Kind {
        /// The file.
        file: String,
        /// What it is and what was expected.
        reason: String,
    },
    /// A key is missing or wrong.
    #[error("`{file}`: key `{key}`: {reason}")]
    Key {
        /// The file.
        file: String,
        /// The key, as a path (`controller.nominal_pi.kp`).
        key: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A controllers TOML is wrong.
    #[error(transparent)]
    Controllers(#[from] LoopError),
    /// A parameter (after the overrides) is out of range.
    #[error("`{file}`: {source}")]
    Parameters {
        /// The file.
        file: String,
        /// The parameter.
        #[source]
        source: PlcError,
    },
}

/// Values given besides the file (the command line's flags); each replaces the file's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Sample time, s (required when the file has none; refused when it differs from the
    /// file's).
    pub ts_s: Option<f64>,
    /// Lowest output.
    pub u_min: Option<f64>,
    /// Highest output.
    pub u_max: Option<f64>,
    /// Largest output speed, per second.
    pub rate_max_per_s: Option<f64>,
    /// Minimum movement of the output.
    pub min_move: Option<f64>,
}

/// The kind of a controller file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceKind {
    /// A study's `report.json`.
    StudyReport,
    /// A `canalid tune ... --json` result.
    TuneResult,
    /// A controllers TOML of `canalid canal control`.
    CanalControllers,
}

impl SourceKind {
    /// In words.
    pub fn label(self) -> &'static str {
        match self {
            SourceKind::StudyReport => "study report",
            SourceKind::TuneResult => "tune result",
            SourceKind::CanalControllers => "canal controllers",
        }
    }
}

/// What [`read_controllers`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadControllers {
    /// The kind of the file.
    pub kind: SourceKind,
    /// The controllers, checked ([`PiParams::check`]).
    pub controllers: Vec<ExportedPi>,
}

const KINDS: &str = "a study's report.json (with `controller.recommended`), a `canalid tune ... --json` result (with `kp` and `ki`), or a controllers TOML of `canalid canal control` (`[[pool]]` tables)";

/// Reads the controllers of `text` (the content of `file`, named in the errors), with the
/// `overrides` (module docs for what the output is).
///
/// Errors: [`ControllerFileError::Kind`] for a file of none of the three kinds,
/// [`ControllerFileError::Key`] for a missing or bad key (a report without a recommended
/// controller, a non-finite or negative gain, no sample time),
/// [`ControllerFileError::Controllers`] for a bad controllers TOML,
/// [`ControllerFileError::Parameters`] for a parameter out of range after the overrides.
pub fn read_controllers(
    text: &str,
    file: &str,
    overrides: &Overrides,
) -> Result<ReadControllers, ControllerFileError> {
    let r = if text.trim_start().starts_with('{') {
        let v: Value = serde_json::from_str(text).map_err(|e| ControllerFileError::Kind {
            file: file.into(),
            reason: format!("not valid JSON ({e}); expected {KINDS}"),
        })?;
        let j = Json { v: &v, file };
        // A tune result's `controller` is the expression of the PI; a report's an object.
        if v.get("controller").is_some_and(Value::is_object) {
            j.report(overrides)?
        } else if v.get("kp").is_some() || v.get("ki").is_some() {
            j.tune(overrides)?
        } else {
            return Err(ControllerFileError::Kind {
                file: file.into(),
                reason: format!(
                    "a JSON object without `controller`, `kp` or `ki`; expected {KINDS}"
                ),
            });
        }
    } else {
        let is_pools = text.lines().any(|l| l.trim_start().starts_with("[[pool]]"))
            || text
                .parse::<toml::Table>()
                .is_ok_and(|t| t.contains_key("pool"));
        if !is_pools {
            return Err(ControllerFileError::Kind {
                file: file.into(),
                reason: format!("neither JSON nor a TOML with [[pool]] tables; expected {KINDS}"),
            });
        }
        canal(text, file, overrides)?
    };
    for c in &r.controllers {
        c.params
            .check(&c.name)
            .map_err(|source| ControllerFileError::Parameters {
                file: file.into(),
                source,
            })?;
    }
    Ok(r)
}

struct Json<'a> {
    v: &'a Value,
    file: &'a str,
}

impl Json<'_> {
    fn key(&self, key: &str, reason: impl Into<String>) -> ControllerFileError {
        ControllerFileError::Key {
            file: self.file.into(),
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The value at `path` (dot-separated), `None` when missing or null.
    fn at(&self, path: &str) -> Option<&Value> {
        path.split('.')
            .try_fold(self.v, |v, k| v.get(k))
            .filter(|v| !v.is_null())
    }

    /// A number at `path`, `None` when missing or null.
    fn num(&self, path: &str) -> Result<Option<f64>, ControllerFileError> {
        match self.at(path) {
            None => Ok(None),
            Some(v) => v
                .as_f64()
                .map(Some)
                .ok_or_else(|| self.key(path, format!("{v} is not a number"))),
        }
    }

    /// A gain at `path`: present, finite, `>= 0`.
    fn gain(&self, path: &str) -> Result<f64, ControllerFileError> {
        match self.num(path)? {
            None => Err(self.key(
                path,
                "missing (or null: a gain that was not finite); nothing to export",
            )),
            Some(g) if !(g.is_finite() && g >= 0.0) => Err(self.key(
                path,
                format!("{g}: a gain must be finite and >= 0 (canalid exports a direct-acting PI)"),
            )),
            Some(g) => Ok(g),
        }
    }

    fn text(&self, path: &str) -> Option<String> {
        self.at(path).and_then(Value::as_str).map(str::to_string)
    }

    fn status_ok(&self, path: &str) -> Result<(), ControllerFileError> {
        let s = self.text(&format!("{path}.status"));
        if s.as_deref() == Some("ok") {
            return Ok(());
        }
        let reason = self
            .text(&format!("{path}.reason"))
            .unwrap_or_else(|| "no reason given".into());
        Err(self.key(
            &format!("{path}.status"),
            format!(
                "`{}`, not `ok` ({reason}); there is no controller to export",
                s.unwrap_or_else(|| "missing".into())
            ),
        ))
    }

    fn sample_time(
        &self,
        in_file: Option<(&str, f64)>,
        o: &Overrides,
        what: &str,
    ) -> Result<f64, ControllerFileError> {
        match (in_file, o.ts_s) {
            (Some((key, t)), Some(g)) if (t - g).abs() > 1e-9 * t.abs() => Err(self.key(
                key,
                format!("{t} s, but --ts-s {g} was given: the PI was tuned at {t} s; leave --ts-s out"),
            )),
            (Some((_, t)), _) => Ok(t),
            (None, Some(g)) => Ok(g),
            (None, None) => Err(self.key(
                "ts_s",
                format!("missing: {what} has no sample time; give the PLC's sample time with --ts-s SECONDS"),
            )),
        }
    }

    fn margins(&self, path: &str, d: &mut Design) -> Result<(), ControllerFileError> {
        d.phase_margin_deg = self.num(&format!("{path}.phase_margin_deg"))?;
        d.gain_margin = self.num(&format!("{path}.gain_margin"))?;
        d.delay_margin_s = self.num(&format!("{path}.delay_margin_s"))?;
        d.ms = self.num(&format!("{path}.ms"))?;
        Ok(())
    }

    fn report(&self, o: &Overrides) -> Result<ReadControllers, ControllerFileError> {
        self.status_ok("controller")?;
        let key = self.text("controller.recommended").ok_or_else(|| {
            self.key(
                "controller.recommended",
                "null: no PI of the study meets its specification (see `controller.verdict`); there is no recommended controller to export",
            )
        })?;
        let pi = format!("controller.{key}");
        self.status_ok(&pi)?;
        let kp = self.gain(&format!("{pi}.kp"))?;
        let ki = self.gain(&format!("{pi}.ki"))?;
        let ts_s = self.sample_time(None, o, "a study's PI (continuous)")?;
        let input = self
            .at("experiments")
            .and_then(|e| e.get(0))
            .and_then(|e| e.get("input"))
            .and_then(Value::as_str)
            .map(|i| format!("`{i}`"))
            .unwrap_or_else(|| "the experiments'".into());
        let mut d = Design {
            source: format!(
                "the recommended PI of study `{}` (`{pi}`), continuous design run at ts_s {ts_s} s",
                self.text("study.name").unwrap_or_default()
            ),
            output: format!("the gate value, in the units of the experiments' input {input}"),
            plant: self.text("controller.nominal_plant.expression"),
            wc_rad_s: self.num(&format!("{pi}.wc"))?,
            ..Design::default()
        };
        if key == "robust_pi" {
            d.phase_margin_deg = self.num(&format!("{pi}.design_pm_deg"))?;
            d.gain_margin = self.num(&format!("{pi}.gain_margin"))?;
            d.notes.push(
                "robust PI: the phase margin is the one designed for on the nominal plant; the gain margin the one required of every member".into(),
            );
        } else {
            self.margins(&format!("{pi}.margins"), &mut d)?;
        }
        d.notes.push(
            "the margins are those of the continuous loop; sampling at ts_s adds a lag of about wc ts_s/2 rad".into(),
        );
        Ok(ReadControllers {
            kind: SourceKind::StudyReport,
            controllers: vec![ExportedPi {
                name: "controller".into(),
                params: limits(
                    PiParams {
                        kp,
                        ki,
                        ts_s,
                        tustin: false,
                        u_min: None,
                        u_max: None,
                        rate_max_per_s: None,
                        min_move: 0.0,
                    },
                    o,
                ),
                design: d,
            }],
        })
    }

    fn tune(&self, o: &Overrides) -> Result<ReadControllers, ControllerFileError> {
        let kp = self.gain("kp")?;
        let ki = self.gain("ki")?;
        if let Some(kd) = self.num("kd")?.filter(|kd| *kd != 0.0) {
            return Err(self.key(
                "kd",
                format!("{kd}: a PID (`tune pid`); the exported block is the PI canalid simulates: export a `tune pi` result"),
            ));
        }
        let discrete = self.at("discrete").is_some();
        let file_ts = match self.num("discrete.ts_s")? {
            Some(t) if !(t.is_finite() && t > 0.0) => {
                return Err(self.key("discrete.ts_s", format!("{t}: a sample time > 0 s")))
            }
            Some(t) => Some(("discrete.ts_s", t)),
            None if discrete => {
                return Err(self.key("discrete.ts_s", "missing: a sampled PI has a sample time"))
            }
            None => None,
        };
        let ts_s = self.sample_time(file_ts, o, "a continuous tune result")?;
        let tustin = self.text("discrete.discretize").as_deref() == Some("tustin");
        let mut d = Design {
            source: if discrete {
                format!("canalid tune pi --discrete (sampled PI, ts_s {ts_s} s)")
            } else {
                format!("canalid tune (continuous design, run at ts_s {ts_s} s)")
            },
            output: "the plant input (the gate value, in the units of the tuning's plant input)"
                .into(),
            plant: self.text("model.plant"),
            wc_rad_s: self.num("wc")?,
            ..Design::default()
        };
        self.margins("margins", &mut d)?;
        if !discrete {
            d.notes.push(
                "the margins are those of the continuous loop; sampling at ts_s adds a lag of about wc ts_s/2 rad".into(),
            );
        }
        let p = PiParams {
            kp,
            ki,
            ts_s,
            tustin,
            u_min: self.num("limited_step.u_min")?,
            u_max: self.num("limited_step.u_max")?,
            rate_max_per_s: self.num("limited_step.rate_max_per_s")?,
            min_move: 0.0,
        };
        Ok(ReadControllers {
            kind: SourceKind::TuneResult,
            controllers: vec![ExportedPi {
                name: "controller".into(),
                params: limits(p, o),
                design: d,
            }],
        })
    }
}

fn limits(mut p: PiParams, o: &Overrides) -> PiParams {
    if o.u_min.is_some() {
        p.u_min = o.u_min;
    }
    if o.u_max.is_some() {
        p.u_max = o.u_max;
    }
    if o.rate_max_per_s.is_some() {
        p.rate_max_per_s = o.rate_max_per_s;
    }
    if let Some(m) = o.min_move {
        p.min_move = m;
    }
    p
}

fn canal(text: &str, file: &str, o: &Overrides) -> Result<ReadControllers, ControllerFileError> {
    let pools = controllers_from_toml_any(text, file)?;
    let controllers = pools
        .iter()
        .enumerate()
        .map(|(k, c)| {
            if let Some(g) = o.ts_s.filter(|g| (g - c.ts_s).abs() > 1e-9 * c.ts_s) {
                return Err(ControllerFileError::Key {
                    file: file.into(),
                    key: format!("[[pool]] {} ts_s", k + 1),
                    reason: format!(
                        "{} s, but --ts-s {g} was given: the file's sample time is used; leave --ts-s out",
                        c.ts_s
                    ),
                });
            }
            let gate = format!(
                "gate stage (canal control's limits on the opening that passes u, after the gate law inversion; canalid_pi_limit in C): opening in [0, {}], speed {}, minimum movement {} m",
                c.opening_max_m
                    .map(|h| format!("{h} m"))
                    .unwrap_or_else(|| "the gate's height".into()),
                c.rate_max_m_per_s
                    .map(|r| format!("{r} m/s"))
                    .unwrap_or_else(|| "unlimited".into()),
                c.min_move_m
            );
            Ok(ExportedPi {
                name: format!("pool {}", k + 1),
                params: limits(
                    PiParams {
                        kp: c.kp,
                        ki: c.ki,
                        ts_s: c.ts_s,
                        tustin: false,
                        u_min: Some(0.0),
                        u_max: None,
                        rate_max_per_s: None,
                        min_move: 0.0,
                    },
                    o,
                ),
                design: Design {
                    source: format!("canal control controllers, {}", c.source),
                    output: format!(
                        "the flow set point of pool {}'s upstream gate (m3/s); the level error in m",
                        k + 1
                    ),
                    notes: vec![
                        gate,
                        "read-back: give u_applied = the flow the applied opening passes, track_applied = 1 (the canal loop's anti-windup)".into(),
                        "feedforward: a scheduled offtake change dQ in pool j enters ff of every pool i <= j once, at its time minus the delays of pools i..j".into(),
                    ],
                    ..Design::default()
                },
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(ReadControllers {
        kind: SourceKind::CanalControllers,
        controllers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_three_kinds_and_their_errors() {
        let o = Overrides {
            ts_s: Some(60.0),
            ..Overrides::default()
        };
        let r = read_controllers("{\"kp\": 1.5, \"ki\": 0.01, \"wc\": 0.1}", "t.json", &o).unwrap();
        assert_eq!(r.kind, SourceKind::TuneResult);
        assert_eq!(r.controllers[0].params.ts_s, 60.0);
        let e = read_controllers(
            "{\"kp\": 1.5, \"ki\": 0.01}",
            "t.json",
            &Overrides::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("t.json") && e.contains("ts_s"), "{e}");
        let e = read_controllers("{\"kp\": -1, \"ki\": 0.01}", "t.json", &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`kp`"), "{e}");
        let e = read_controllers("{\"kp\": 1, \"ki\": 0.1, \"kd\": 2}", "pid.json", &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("pid.json") && e.contains("`kd`"), "{e}");
        let rep = "{\"controller\": {\"status\": \"ok\", \"recommended\": null}}";
        let e = read_controllers(rep, "r.json", &o).unwrap_err().to_string();
        assert!(e.contains("controller.recommended"), "{e}");
        let toml = "[[pool]]\nkp = 2.0\nki = 0.001\nts_s = 60.0\n[[pool]]\nkp = 1.0\nki = 0.002\nts_s = 120.0\nmin_move_m = 0.01\n";
        let r = read_controllers(toml, "c.toml", &Overrides::default()).unwrap();
        assert_eq!(r.kind, SourceKind::CanalControllers);
        assert_eq!(r.controllers.len(), 2);
        assert_eq!(r.controllers[1].params.ts_s, 120.0);
        assert_eq!(r.controllers[1].params.u_min, Some(0.0));
        let e = read_controllers("name = 1\n", "x.toml", &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("[[pool]]"), "{e}");
    }
}
