//! The virtual canal as a PLC: a [`CanalPlant`] stepped in accelerated time behind a Modbus
//! TCP server (tokio-modbus), its quantities in input registers and its gate set points in
//! holding registers, laid out by a [`RegisterMap`].
//!
//! * **Time.** Every `tick` of wall time the plant advances by `speed` times the wall time
//!   that actually passed (measured, so that a slow step does not slow the canal's clock),
//!   in one call ([`CanalPlant::advance`] splits it at offtake changes). Registers are read
//!   from the state at the last completed step.
//! * **Reads** (function code 4 for input registers, 3 for holding registers) of registers
//!   the map does not name answer with exception 2 (illegal data address); a read that
//!   covers only part of a 32-bit value is answered with its words as they are.
//! * **Writes** (6, 16) to a gate set point take effect at once, for the following steps.
//!   A value that is not a gate opening (negative, above the gate's height) is refused with
//!   exception 3 (illegal data value) and logged; the gate keeps its opening. Writes to
//!   unmapped registers answer exception 2; other function codes exception 1.
//! * **Log.** Every accepted or refused write is one record ([`WriteRecord`]).

use crate::map::{Entry, Quantity, RegisterMap};
use canalid_study::canal_loop::LoopError;
use canalid_study::plant::CanalPlant;
use std::collections::BTreeMap;
use std::future;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;
use tokio_modbus::prelude::{ExceptionCode, Request, Response};
use tokio_modbus::server::tcp::{accept_tcp_connection, Server};
use tokio_modbus::server::Service;

/// How the server runs.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    /// Wall time between two steps of the canal.
    pub tick: Duration,
    /// Stop after this many simulated seconds (`None`: run until stopped).
    pub until_s: Option<f64>,
}

/// One write received.
#[derive(Debug, Clone, PartialEq)]
pub struct WriteRecord {
    /// Simulated time of the write, s.
    pub time_s: f64,
    /// The client.
    pub peer: String,
    /// The first register written.
    pub address: u16,
    /// The words written.
    pub words: Vec<u16>,
    /// What it did: `"gate 3 set point 0.512 m"`, or why it was refused.
    pub outcome: String,
    /// True when accepted.
    pub accepted: bool,
}

/// Why the server stopped other than by request.
#[derive(Debug, Error)]
pub enum ServeError {
    /// The address cannot be listened on (in use, not local, no permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The canal's solver stopped (a dry section, supercritical flow).
    #[error("the canal stopped at t = {time_s:.0} s: {source}")]
    Plant {
        /// Simulated time.
        time_s: f64,
        /// The solver's error.
        source: Box<LoopError>,
    },
    /// The server failed while listening.
    #[error("the Modbus server failed: {0}")]
    Io(#[from] std::io::Error),
}

/// The state shared by the connections and the clock.
struct State {
    plant: CanalPlant,
    map: RegisterMap,
    /// Input register words of the last step.
    input: BTreeMap<u16, u16>,
    /// Holding register words (the set points as written, or the initial openings).
    holding: BTreeMap<u16, u16>,
    log: Vec<WriteRecord>,
}

impl State {
    fn value(&self, e: &Entry) -> f64 {
        let p = e.pool.map(|p| p - 1).unwrap_or(0);
        match e.quantity {
            Quantity::LevelM => self.plant.level_m(p),
            Quantity::GateOpeningM => self.plant.gate_opening_m(p),
            Quantity::GateFlowM3s => self.plant.gate_flow_m3s(p),
            Quantity::OfftakeFlowM3s => self.plant.offtake_flow_m3s(p),
            Quantity::TargetLevelM => self.plant.target_level_m(p),
            Quantity::TimeS => self.plant.time_s(),
            Quantity::GateSetpointM => self.plant.gate_opening_m(p),
        }
    }

    /// The input registers from the plant's present state.
    fn refresh_inputs(&mut self) {
        let mut words = BTreeMap::new();
        for e in &self.map.input {
            let enc = e.encode(self.value(e));
            for (k, w) in enc.words.iter().enumerate() {
                words.insert(e.address + k as u16, *w);
            }
        }
        self.input = words;
    }

    fn read(table: &BTreeMap<u16, u16>, addr: u16, qty: u16) -> Result<Vec<u16>, ExceptionCode> {
        if qty == 0 || qty > 125 || u32::from(addr) + u32::from(qty) > 65_536 {
            return Err(ExceptionCode::IllegalDataValue);
        }
        (addr..addr + qty)
            .map(|a| {
                table
                    .get(&a)
                    .copied()
                    .ok_or(ExceptionCode::IllegalDataAddress)
            })
            .collect()
    }

    fn write(&mut self, peer: &str, addr: u16, words: &[u16]) -> Result<(), ExceptionCode> {
        let t = self.plant.time_s();
        let record = |outcome: String, accepted: bool, log: &mut Vec<WriteRecord>| {
            log.push(WriteRecord {
                time_s: t,
                peer: peer.to_string(),
                address: addr,
                words: words.to_vec(),
                outcome,
                accepted,
            })
        };
        if words.is_empty() || u32::from(addr) + words.len() as u32 > 65_536 {
            record(
                "refused: no register or past 65535".into(),
                false,
                &mut self.log,
            );
            return Err(ExceptionCode::IllegalDataValue);
        }
        // Every register written must belong to a set point.
        let span = u32::from(addr)..u32::from(addr) + words.len() as u32;
        if span
            .clone()
            .any(|r| !self.map.holding.iter().any(|e| e.span().contains(&r)))
        {
            record(
                "refused: a register that is no set point".into(),
                false,
                &mut self.log,
            );
            return Err(ExceptionCode::IllegalDataAddress);
        }
        // The set points touched, decoded from the words as they will be.
        let mut next = self.holding.clone();
        for (k, w) in words.iter().enumerate() {
            next.insert(addr + k as u16, *w);
        }
        let touched: Vec<Entry> = self
            .map
            .holding
            .iter()
            .filter(|e| e.span().start < span.end && span.start < e.span().end)
            .copied()
            .collect();
        let mut changes = Vec::new();
        for e in &touched {
            let w: Vec<u16> = e.span().map(|r| next[&(r as u16)]).collect();
            let v = e.decode(&w);
            let p = e.pool.unwrap_or(1) - 1;
            let height = self.plant.gate_height_m(p).unwrap_or(f64::INFINITY);
            if !(v.is_finite() && v >= 0.0 && v <= height) {
                record(
                    format!(
                        "refused: gate {} set point {v} m outside [0, {height}] m",
                        p + 1
                    ),
                    false,
                    &mut self.log,
                );
                return Err(ExceptionCode::IllegalDataValue);
            }
            changes.push((p, v));
        }
        for (p, v) in &changes {
            // In range by the check above: the plant accepts it.
            let _ = self.plant.set_gate_opening(*p, *v);
        }
        self.holding = next;
        let what = changes
            .iter()
            .map(|(p, v)| format!("gate {} set point {v} m", p + 1))
            .collect::<Vec<_>>()
            .join(", ");
        record(what, true, &mut self.log);
        Ok(())
    }
}

/// One connection's view of the shared state.
struct Connection {
    state: Arc<Mutex<State>>,
    peer: String,
}

impl Service for Connection {
    type Request = Request<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = future::Ready<Result<Response, ExceptionCode>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let Ok(mut s) = self.state.lock() else {
            return future::ready(Err(ExceptionCode::ServerDeviceFailure));
        };
        let r = match req {
            Request::ReadInputRegisters(a, q) => {
                State::read(&s.input, a, q).map(Response::ReadInputRegisters)
            }
            Request::ReadHoldingRegisters(a, q) => {
                State::read(&s.holding, a, q).map(Response::ReadHoldingRegisters)
            }
            Request::WriteSingleRegister(a, w) => s
                .write(&self.peer, a, &[w])
                .map(|()| Response::WriteSingleRegister(a, w)),
            Request::WriteMultipleRegisters(a, ws) => {
                let n = ws.len() as u16;
                s.write(&self.peer, a, &ws)
                    .map(|()| Response::WriteMultipleRegisters(a, n))
            }
            _ => Err(ExceptionCode::IllegalFunction),
        };
        future::ready(r)
    }
}

/// A running virtual PLC: the shared state, for the caller to inspect (tests, the log).
#[derive(Clone)]
pub struct VirtualPlc {
    state: Arc<Mutex<State>>,
}

impl VirtualPlc {
    /// The canal with `map` checked against it; the holding registers start at the gates'
    /// openings.
    pub fn new(plant: CanalPlant, map: RegisterMap) -> VirtualPlc {
        let mut s = State {
            plant,
            map,
            input: BTreeMap::new(),
            holding: BTreeMap::new(),
            log: Vec::new(),
        };
        for e in s.map.holding.clone() {
            let v = s.value(&e);
            for (k, w) in e.encode(v).words.iter().enumerate() {
                s.holding.insert(e.address + k as u16, *w);
            }
        }
        s.refresh_inputs();
        VirtualPlc {
            state: Arc::new(Mutex::new(s)),
        }
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.state
            .lock()
            .map(|s| s.plant.time_s())
            .unwrap_or(f64::NAN)
    }

    /// `f` of the plant as it is now (for inspection; `None` if a connection panicked).
    pub fn with_plant<R>(&self, f: impl FnOnce(&CanalPlant) -> R) -> Option<R> {
        self.state.lock().ok().map(|s| f(&s.plant))
    }

    /// The writes received since the last call (taken out of the log).
    pub fn take_log(&self) -> Vec<WriteRecord> {
        self.state
            .lock()
            .map(|mut s| std::mem::take(&mut s.log))
            .unwrap_or_default()
    }

    /// Advances the canal by `dt_s` simulated seconds (in whole solver steps, the rest kept
    /// for the next call; exactly to `until_s` when that comes first) and refreshes the
    /// input registers.
    pub fn advance(&self, dt_s: f64, until_s: Option<f64>) -> Result<(), ServeError> {
        let mut s = self.state.lock().map_err(|_| {
            ServeError::Io(std::io::Error::other(
                "a connection panicked holding the state",
            ))
        })?;
        let t = s.plant.time_s();
        let r = match until_s {
            Some(end) if t + s.plant.pending_s() + dt_s >= end - 1e-9 => s.plant.advance_to(end),
            _ => s.plant.advance(dt_s),
        };
        r.map_err(|e| ServeError::Plant {
            time_s: t,
            source: Box::new(e),
        })?;
        s.refresh_inputs();
        Ok(())
    }

    /// Serves on `listener` until `stop` resolves, `until_s` is reached, or the canal
    /// stops; `on_log` receives the writes as they are logged (at each tick).
    pub async fn serve(
        &self,
        listener: tokio::net::TcpListener,
        options: &ServeOptions,
        stop: impl std::future::Future<Output = ()>,
        mut on_log: impl FnMut(&[WriteRecord]),
    ) -> Result<(), ServeError> {
        let state = self.state.clone();
        let new_service = move |peer: SocketAddr| {
            Ok(Some(Connection {
                state: state.clone(),
                peer: peer.to_string(),
            }))
        };
        let on_connected = move |stream, peer| {
            let new_service = new_service.clone();
            async move { accept_tcp_connection(stream, peer, new_service) }
        };
        let server = Server::new(listener);
        let serving = server.serve(&on_connected, |_err| {});
        tokio::pin!(serving);
        tokio::pin!(stop);
        let mut ticker = tokio::time::interval(options.tick);
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut last = Instant::now();
        loop {
            tokio::select! {
                r = &mut serving => return r.map_err(ServeError::Io),
                () = &mut stop => return Ok(()),
                _ = ticker.tick() => {
                    let now = Instant::now();
                    let wall = now.duration_since(last).as_secs_f64();
                    last = now;
                    self.advance(wall * options.speed, options.until_s)?;
                    let log = self.take_log();
                    if !log.is_empty() {
                        on_log(&log);
                    }
                    if options.until_s.is_some_and(|end| self.time_s() >= end - 1e-9) {
                        return Ok(());
                    }
                }
            }
        }
    }
}

/// The level offset of the default map for `plant`: the lowest bed at the pools'
/// downstream ends, rounded down to a whole metre (so that every level fits a u16 of
/// millimetres for canals whose levels vary by less than 65 m).
pub fn default_level_offset_m(plant: &CanalPlant) -> f64 {
    let cc = plant.canal();
    (0..plant.pools())
        .map(|p| cc.target_level_m[p] - cc.target_depth_m[p])
        .fold(f64::INFINITY, f64::min)
        .floor()
}

/// Binds `addr` (an error naming it when it is in use).
pub async fn bind(addr: SocketAddr) -> Result<tokio::net::TcpListener, ServeError> {
    tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| ServeError::Bind { addr, source })
}
