//! The register map: which Modbus register holds which quantity of which pool, and how a
//! value in SI units becomes a register's raw integer and back.
//!
//! A map is a TOML file of `[[input]]` tables (input registers, function code 4: what the
//! PLC measures) and `[[holding]]` tables (holding registers, function codes 3, 6, 16: the
//! set points it is given), each with
//!
//! | key | meaning |
//! |---|---|
//! | `address` | the first register (0-based, as on the wire) |
//! | `quantity` | `level_m`, `gate_opening_m`, `gate_flow_m3s`, `offtake_flow_m3s`, `target_level_m`, `time_s` (input); `gate_setpoint_m` (holding) |
//! | `pool` | the pool, 1-based (not for `time_s`) |
//! | `scale`, `offset` | `raw = round((value - offset) * scale)`, `value = raw / scale + offset` |
//! | `type` | `u16`, `i16` (one register), `u32`, `i32` (two registers, high word first) |
//!
//! A value outside the raw type's range is not wrapped: it is written as the nearest end of
//! the range and counted ([`Encoded::saturated`]); a raw value read back is the value it
//! encodes, and the reader decides whether it is physical.
//!
//! The default map ([`RegisterMap::default_for`]) of a canal of `n` pools: pool `p`
//! (1-based) has its downstream level at input register `10 (p - 1)` (u16, millimetres above
//! `offset_m`, the lowest bed of the canal rounded down to a metre), its gate opening at
//! `+1` (u16, mm), its gate flow at `+2` (u32, litres per second, two registers), its
//! offtake flow at `+4` (u32, l/s) and its target level at `+6` (u16, mm above the same
//! offset); the simulated time is at input register 1000 (u32, seconds); pool `p`'s gate
//! set point is holding register `p - 1` (u16, mm).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What a register holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// The level at the downstream end of a pool, m.
    LevelM,
    /// The opening of a pool's (upstream) gate, m.
    GateOpeningM,
    /// The flow through a pool's gate, m3/s.
    GateFlowM3s,
    /// The flow of a pool's offtake, m3/s.
    OfftakeFlowM3s,
    /// The target level of a pool, m.
    TargetLevelM,
    /// The simulated time, s.
    TimeS,
    /// The set point of a pool's gate opening, m (holding registers).
    GateSetpointM,
}

impl Quantity {
    /// True for the quantities of holding registers (written by the client).
    pub fn is_setpoint(self) -> bool {
        matches!(self, Quantity::GateSetpointM)
    }

    /// The name in map files.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::LevelM => "level_m",
            Quantity::GateOpeningM => "gate_opening_m",
            Quantity::GateFlowM3s => "gate_flow_m3s",
            Quantity::OfftakeFlowM3s => "offtake_flow_m3s",
            Quantity::TargetLevelM => "target_level_m",
            Quantity::TimeS => "time_s",
            Quantity::GateSetpointM => "gate_setpoint_m",
        }
    }
}

/// The raw integer type of a register entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawType {
    /// One register, 0..=65535.
    U16,
    /// One register, two's complement, -32768..=32767.
    I16,
    /// Two registers (high word first), 0..=2^32-1.
    U32,
    /// Two registers (high word first), two's complement.
    I32,
}

impl RawType {
    /// Registers taken.
    pub fn width(self) -> u32 {
        match self {
            RawType::U16 | RawType::I16 => 1,
            RawType::U32 | RawType::I32 => 2,
        }
    }

    fn range(self) -> (f64, f64) {
        match self {
            RawType::U16 => (0.0, 65_535.0),
            RawType::I16 => (-32_768.0, 32_767.0),
            RawType::U32 => (0.0, 4_294_967_295.0),
            RawType::I32 => (-2_147_483_648.0, 2_147_483_647.0),
        }
    }
}

/// One quantity at one place of the register space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// The first register (0-based).
    pub address: u16,
    /// What it holds.
    pub quantity: Quantity,
    /// The pool, 1-based (absent for `time_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pool: Option<usize>,
    /// Raw units per SI unit.
    pub scale: f64,
    /// The SI value of raw 0.
    #[serde(default)]
    pub offset: f64,
    /// The raw type.
    #[serde(rename = "type")]
    pub raw: RawType,
}

/// An SI value as the words of its registers.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    /// The register words, high word first.
    pub words: Vec<u16>,
    /// True when the value was outside the raw range (written as its nearest end) or not a
    /// number (written as 0... of the range's nearest end to 0).
    pub saturated: bool,
}

impl Entry {
    /// `value` (SI) as register words (module docs).
    pub fn encode(&self, value: f64) -> Encoded {
        let (lo, hi) = self.raw.range();
        let x = ((value - self.offset) * self.scale).round();
        let (x, saturated) = if x.is_nan() {
            (0f64.clamp(lo, hi), true)
        } else if x < lo {
            (lo, true)
        } else if x > hi {
            (hi, true)
        } else {
            (x, false)
        };
        let words = match self.raw {
            RawType::U16 => vec![x as u16],
            RawType::I16 => vec![(x as i16) as u16],
            RawType::U32 => {
                let v = x as u32;
                vec![(v >> 16) as u16, v as u16]
            }
            RawType::I32 => {
                let v = (x as i32) as u32;
                vec![(v >> 16) as u16, v as u16]
            }
        };
        Encoded { words, saturated }
    }

    /// The SI value of the register `words` (`width` of them, high word first).
    ///
    /// # Panics
    /// If `words` is not [`RawType::width`] long (a programming error).
    pub fn decode(&self, words: &[u16]) -> f64 {
        assert_eq!(words.len(), self.raw.width() as usize, "register words");
        let raw = match self.raw {
            RawType::U16 => f64::from(words[0]),
            RawType::I16 => f64::from(words[0] as i16),
            RawType::U32 => f64::from((u32::from(words[0]) << 16) | u32::from(words[1])),
            RawType::I32 => f64::from(((u32::from(words[0]) << 16) | u32::from(words[1])) as i32),
        };
        raw / self.scale + self.offset
    }

    /// The registers taken, `address .. address + width`.
    pub fn span(&self) -> std::ops::Range<u32> {
        u32::from(self.address)..u32::from(self.address) + self.raw.width()
    }
}

/// A register map (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegisterMap {
    /// Input registers (read by the client).
    #[serde(default)]
    pub input: Vec<Entry>,
    /// Holding registers (written by the client).
    #[serde(default)]
    pub holding: Vec<Entry>,
}

/// What is wrong with a map, naming the table and key.
#[derive(Debug, Error, PartialEq)]
pub enum MapError {
    /// Not valid TOML, an unknown key or a wrong type.
    #[error("{file}: {message}")]
    Toml {
        /// The map file.
        file: String,
        /// The parser's message (with the line).
        message: String,
    },
    /// An entry that cannot be used.
    #[error("{file}: [[{table}]] {index} (address {address}), key `{key}`: {reason}")]
    Entry {
        /// The map file.
        file: String,
        /// `input` or `holding`.
        table: &'static str,
        /// The entry's position in its table, 1-based.
        index: usize,
        /// Its address.
        address: u16,
        /// The key at fault.
        key: &'static str,
        /// Why, and what to give.
        reason: String,
    },
    /// Two entries share registers.
    #[error("{file}: [[{table}]] entries {first} and {second} overlap at register {register}; give each quantity its own registers")]
    Overlap {
        /// The map file.
        file: String,
        /// `input` or `holding`.
        table: &'static str,
        /// The first entry, 1-based.
        first: usize,
        /// The second entry, 1-based.
        second: usize,
        /// The shared register.
        register: u32,
    },
}

impl RegisterMap {
    /// The default map of a canal of `pools` pools whose levels are given in millimetres
    /// above `offset_m` (module docs).
    pub fn default_for(pools: usize, offset_m: f64) -> RegisterMap {
        let mut input = Vec::new();
        let mut holding = Vec::new();
        for p in 0..pools {
            let base = (10 * p) as u16;
            let e = |off: u16, quantity, scale, offset, raw| Entry {
                address: base + off,
                quantity,
                pool: Some(p + 1),
                scale,
                offset,
                raw,
            };
            input.push(e(0, Quantity::LevelM, 1000.0, offset_m, RawType::U16));
            input.push(e(1, Quantity::GateOpeningM, 1000.0, 0.0, RawType::U16));
            input.push(e(2, Quantity::GateFlowM3s, 1000.0, 0.0, RawType::U32));
            input.push(e(4, Quantity::OfftakeFlowM3s, 1000.0, 0.0, RawType::U32));
            input.push(e(6, Quantity::TargetLevelM, 1000.0, offset_m, RawType::U16));
            holding.push(Entry {
                address: p as u16,
                quantity: Quantity::GateSetpointM,
                pool: Some(p + 1),
                scale: 1000.0,
                offset: 0.0,
                raw: RawType::U16,
            });
        }
        input.push(Entry {
            address: 1000,
            quantity: Quantity::TimeS,
            pool: None,
            scale: 1.0,
            offset: 0.0,
            raw: RawType::U32,
        });
        RegisterMap { input, holding }
    }

    /// Reads and checks a map for a canal of `pools` pools ([`RegisterMap::check`]).
    pub fn from_toml(text: &str, file: &str, pools: usize) -> Result<RegisterMap, MapError> {
        let m: RegisterMap = toml::from_str(text).map_err(|e| MapError::Toml {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        m.check(file, pools)?;
        Ok(m)
    }

    /// The map as TOML (what `--print-map` writes).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks every entry: a finite nonzero scale, a finite offset, a pool in `1..=pools`
    /// (none for `time_s`), the quantity in the right table, registers within the 65536 of
    /// the address space, and no two entries of a table sharing a register.
    pub fn check(&self, file: &str, pools: usize) -> Result<(), MapError> {
        for (table, entries, setpoints) in [
            ("input", &self.input, false),
            ("holding", &self.holding, true),
        ] {
            for (i, e) in entries.iter().enumerate() {
                let bad = |key: &'static str, reason: String| MapError::Entry {
                    file: file.to_string(),
                    table,
                    index: i + 1,
                    address: e.address,
                    key,
                    reason,
                };
                if !(e.scale.is_finite() && e.scale != 0.0) {
                    return Err(bad(
                        "scale",
                        format!(
                            "{}: give the raw units per SI unit, a nonzero number (1000 for mm)",
                            e.scale
                        ),
                    ));
                }
                if !e.offset.is_finite() {
                    return Err(bad("offset", format!("{}: give a finite number", e.offset)));
                }
                if e.quantity.is_setpoint() != setpoints {
                    return Err(bad(
                        "quantity",
                        format!(
                            "`{}` belongs in [[{}]]",
                            e.quantity.name(),
                            if setpoints { "input" } else { "holding" }
                        ),
                    ));
                }
                match (e.quantity, e.pool) {
                    (Quantity::TimeS, None) => {}
                    (Quantity::TimeS, Some(_)) => {
                        return Err(bad(
                            "pool",
                            "time_s belongs to no pool: remove the key".into(),
                        ))
                    }
                    (_, None) => return Err(bad("pool", format!("give the pool, 1 to {pools}"))),
                    (_, Some(p)) if p == 0 || p > pools => {
                        return Err(bad(
                            "pool",
                            format!("{p}: the canal has pools 1 to {pools}"),
                        ))
                    }
                    _ => {}
                }
                if e.span().end > 65_536 {
                    return Err(bad(
                        "address",
                        format!(
                            "a {}-register value at {} runs past the last register, 65535",
                            e.raw.width(),
                            e.address
                        ),
                    ));
                }
            }
            for (i, a) in entries.iter().enumerate() {
                for (j, b) in entries.iter().enumerate().skip(i + 1) {
                    let start = a.span().start.max(b.span().start);
                    if start < a.span().end.min(b.span().end) {
                        return Err(MapError::Overlap {
                            file: file.to_string(),
                            table,
                            first: i + 1,
                            second: j + 1,
                            register: start,
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// The holding entry of pool `p`'s gate set point (1-based pool), if mapped.
    pub fn setpoint_of(&self, pool: usize) -> Option<&Entry> {
        self.holding
            .iter()
            .find(|e| e.quantity == Quantity::GateSetpointM && e.pool == Some(pool))
    }

    /// The input entry of `quantity` of `pool` (1-based; `None` for `time_s`), if mapped.
    pub fn input_of(&self, quantity: Quantity, pool: Option<usize>) -> Option<&Entry> {
        self.input
            .iter()
            .find(|e| e.quantity == quantity && e.pool == pool)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_through_every_raw_type() {
        for raw in [RawType::U16, RawType::I16, RawType::U32, RawType::I32] {
            let e = Entry {
                address: 0,
                quantity: Quantity::LevelM,
                pool: Some(1),
                scale: 1000.0,
                offset: -2.0,
                raw,
            };
            for v in [-2.0, 0.0, 1.234, 5.5] {
                let enc = e.encode(v);
                assert_eq!(enc.words.len(), raw.width() as usize);
                let signed = matches!(raw, RawType::I16 | RawType::I32);
                if !enc.saturated {
                    // Within half a raw unit (1 mm at scale 1000 is the resolution).
                    assert!((e.decode(&enc.words) - v).abs() <= 0.5e-3, "{raw:?} {v}");
                } else {
                    assert!(signed || !(-2.0..=63.0).contains(&v), "{raw:?} {v}");
                }
            }
            // Out of range: the nearest end, flagged, never wrapped.
            let enc = e.encode(1e12);
            assert!(enc.saturated);
            assert!(e.decode(&enc.words) > 1.0);
            assert!(e.encode(f64::NAN).saturated);
        }
        // Two's complement and word order by hand: -1 in i32 is ffff ffff, 65537 in u32 is
        // 0001 0001 (high word first).
        let e = |raw| Entry {
            address: 0,
            quantity: Quantity::TimeS,
            pool: None,
            scale: 1.0,
            offset: 0.0,
            raw,
        };
        assert_eq!(e(RawType::I32).encode(-1.0).words, vec![0xffff, 0xffff]);
        assert_eq!(e(RawType::U32).encode(65_537.0).words, vec![1, 1]);
        assert_eq!(e(RawType::I16).decode(&[0x8000]), -32_768.0);
    }

    #[test]
    fn the_default_map_checks_and_round_trips_as_toml() {
        let m = RegisterMap::default_for(8, 0.0);
        m.check("default", 8).unwrap();
        let back = RegisterMap::from_toml(&m.to_toml(), "printed", 8).unwrap();
        assert_eq!(back, m);
        assert_eq!(m.setpoint_of(3).unwrap().address, 2);
        assert_eq!(m.input_of(Quantity::LevelM, Some(2)).unwrap().address, 10);
    }

    #[test]
    fn bad_maps_name_the_table_entry_and_key() {
        let head = "[[input]]\naddress = 0\nquantity = \"level_m\"\npool = 1\nscale = 1000.0\ntype = \"u16\"\n";
        for (text, needles) in [
            (
                head.replace("1000.0", "0.0"),
                vec!["[[input]] 1", "`scale`"],
            ),
            (
                head.replace("pool = 1", "pool = 9"),
                vec!["`pool`", "1 to 2"],
            ),
            (head.replace("pool = 1\n", ""), vec!["`pool`"]),
            (head.replace("\"u16\"", "\"u64\""), vec!["u64"]),
            (
                head.replace("\"level_m\"", "\"gate_setpoint_m\""),
                vec!["`quantity`", "[[holding]]"],
            ),
            (
                head.replace("address = 0", "address = 65535")
                    .replace("u16", "u32"),
                vec!["`address`", "65535"],
            ),
            (
                format!("{head}{}", head.replace("level_m", "gate_opening_m")),
                vec!["overlap", "register 0"],
            ),
            (format!("{head}colour = 1\n"), vec!["colour"]),
        ] {
            let e = RegisterMap::from_toml(&text, "map.toml", 2)
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("map.toml"), "{e}");
            for n in needles {
                assert!(e.contains(n), "{n}: {e}");
            }
        }
    }
}
