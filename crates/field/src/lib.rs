//! canalid in the field: the virtual canal behind the protocol a PLC speaks.
//!
//! * [`map`]: the register map (which Modbus register holds which quantity, in which raw
//!   integer, at which scale), read from TOML and checked, with a documented default;
//! * [`server`]: the virtual canal ([`canalid_study::plant::CanalPlant`], Saint-Venant) in
//!   accelerated time behind a Modbus TCP server: levels, openings and flows in input
//!   registers, gate set points in holding registers (`canalid canal serve`).
//!
//! ```no_run
//! use canalid_field::map::RegisterMap;
//! use canalid_field::server::{bind, ServeOptions, VirtualPlc};
//! use canalid_study::canal_loop::control_canal;
//! use canalid_study::plant::CanalPlant;
//! # async fn run() -> Result<(), Box<dyn std::error::Error>> {
//! let sc = canalid_canal::scenario::builtin("asce2").unwrap();
//! let plant = CanalPlant::new(control_canal(&sc, None)?, None)?;
//! let map = RegisterMap::default_for(plant.pools(), 0.0);
//! let plc = VirtualPlc::new(plant, map);
//! let opts = ServeOptions { speed: 60.0, tick: std::time::Duration::from_millis(50), until_s: None };
//! plc.serve(bind("127.0.0.1:5020".parse()?).await?, &opts, std::future::pending(), |_| {}).await?;
//! # Ok(()) }
//! ```

#![deny(missing_docs)]

pub mod map;
pub mod server;
