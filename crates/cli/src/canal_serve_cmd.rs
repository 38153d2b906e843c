//! `canalid canal serve`: the virtual canal as a PLC on Modbus TCP, in accelerated time
//! (`canalid_field`).

use crate::bad_input;
use crate::canal_control_cmd::{load, loop_error, test_named};
use crate::output::{check_writable, write_atomic};
use anyhow::{Context, Result};
use canalid_field::map::RegisterMap;
use canalid_field::server::{bind, default_level_offset_m, ServeOptions, VirtualPlc, WriteRecord};
use canalid_study::canal_loop;
use canalid_study::plant::CanalPlant;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Arguments of `canalid canal serve`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example (ASCE canal 2 at 60x, canalid's unscheduled test, the default map):\n  \
canalid canal serve --scenario asce2 --test unscheduled --modbus 127.0.0.1:5020 --speed 60\n\
The default map (`--print-map` writes it): pool p (1-based) has its downstream level at input \
register 10(p-1) (u16, mm above the offset printed), gate opening at +1 (u16, mm), gate flow at \
+2 and offtake flow at +4 (u32, l/s, high word first), target level at +6; the simulated time at \
input register 1000 (u32, s); pool p's gate set point (opening, u16, mm) at holding register p-1."
)]
pub struct ServeArgs {
    /// Built-in scenario (asce1, asce2, ...) or a TOML scenario file.
    #[arg(long, value_name = "NAME|FILE.toml")]
    pub scenario: String,
    /// Address to listen on (HOST:PORT; 127.0.0.1 keeps it on this machine).
    #[arg(long, value_name = "HOST:PORT", required_unless_present = "print_map")]
    pub modbus: Option<String>,
    /// Simulated seconds per wall-clock second.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub speed: f64,
    /// Register map (TOML: [[input]] and [[holding]] tables); the default map without it.
    #[arg(long, value_name = "MAP.toml")]
    pub map: Option<PathBuf>,
    /// Offtake changes at their simulated times: a built-in test (scheduled, unscheduled)
    /// or a TOML test file.
    #[arg(long, value_name = "NAME|FILE.toml")]
    pub test: Option<String>,
    /// Write the map in use as TOML to stdout and exit.
    #[arg(long)]
    pub print_map: bool,
    /// Log of the writes received (CSV: time_s, peer, address, words, accepted, outcome).
    #[arg(long, value_name = "FILE.csv")]
    pub log: Option<PathBuf>,
    /// Stop after this many simulated seconds (default: run until Ctrl-C).
    #[arg(long, value_name = "SECONDS")]
    pub until: Option<f64>,
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `canalid canal serve`.
pub fn run(a: ServeArgs) -> Result<()> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1e6) {
        return Err(bad_input(format!(
            "--speed {}: simulated seconds per second, more than 0 and at most 10^6",
            a.speed
        )));
    }
    if let Some(u) = a
        .until
        .filter(|u| !(u.is_finite() && *u > 0.0 && *u <= 1e9))
    {
        return Err(bad_input(format!(
            "--until {u}: a simulated duration in seconds, more than 0 and at most 10^9"
        )));
    }
    if let Some(l) = &a.log {
        check_writable(l, "--log")?;
    }
    let (sc, heights) = load(&a.scenario)?;
    let cc = canal_loop::control_canal(&sc, heights.as_deref())
        .map_err(|e| loop_error(e, "--scenario"))?;
    let test = match &a.test {
        Some(t) => Some(test_named(t, &a.scenario, &cc)?),
        None => None,
    };
    let plant = CanalPlant::new(cc, test.as_ref()).map_err(|e| loop_error(e, "--scenario"))?;
    let map = match &a.map {
        None => RegisterMap::default_for(plant.pools(), default_level_offset_m(&plant)),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input(format!("--map {}: cannot read ({e})", path.display())))?;
            RegisterMap::from_toml(&text, &path.display().to_string(), plant.pools())
                .map_err(|e| bad_input(e.to_string()))?
        }
    };
    if a.print_map {
        crate::output::stdout(&map.to_toml());
        return Ok(());
    }
    let addr_text = a.modbus.as_deref().unwrap_or_default();
    let addr: SocketAddr = addr_text.parse().map_err(|_| {
        bad_input(format!(
            "--modbus {addr_text}: give HOST:PORT with a numeric host, e.g. 127.0.0.1:5020"
        ))
    })?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the server's runtime")?;
    let plc = VirtualPlc::new(plant, map);
    let opts = ServeOptions {
        speed: a.speed,
        tick: Duration::from_millis(20),
        until_s: a.until,
    };
    let mut log_rows = String::from("time_s,peer,address,words,accepted,outcome\n");
    let mut refused = 0usize;
    let mut on_log = |records: &[WriteRecord]| {
        for r in records {
            if !r.accepted {
                refused += 1;
                eprintln!("t = {:.0} s, {}: {}", r.time_s, r.peer, r.outcome);
            }
            let words: Vec<String> = r.words.iter().map(u16::to_string).collect();
            log_rows.push_str(&format!(
                "{},{},{},{},{},{}\n",
                r.time_s,
                csv_field(&r.peer),
                r.address,
                words.join(" "),
                r.accepted,
                csv_field(&r.outcome)
            ));
        }
    };
    let result = rt.block_on(async {
        let listener = bind(addr).await?;
        eprintln!(
            "serving {} on {} at {}x (Ctrl-C stops)",
            a.scenario,
            listener
                .local_addr()
                .map(|a| a.to_string())
                .unwrap_or_default(),
            a.speed
        );
        let _ = std::io::stderr().flush();
        let stop = async {
            let _ = tokio::signal::ctrl_c().await;
        };
        plc.serve(listener, &opts, stop, &mut on_log).await
    });
    if let Some(l) = &a.log {
        write_atomic(l, log_rows.as_bytes())?;
    }
    eprintln!(
        "stopped at t = {:.0} s; {refused} write(s) refused",
        plc.time_s()
    );
    result.map_err(|e| match e {
        canalid_field::server::ServeError::Bind { .. } => bad_input(format!("--modbus: {e}")),
        other => anyhow::Error::new(other),
    })
}
