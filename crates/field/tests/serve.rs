//! The virtual PLC spoken to over Modbus TCP on the loopback interface by tokio-modbus's
//! client: what a SCADA program sees.

use canalid_field::map::{Quantity, RegisterMap};
use canalid_field::server::{bind, default_level_offset_m, ServeOptions, VirtualPlc};
use canalid_study::canal_loop::{asce_gate_heights, builtin_test, control_canal};
use canalid_study::plant::CanalPlant;
use std::time::Duration;
use tokio_modbus::prelude::*;

fn plc() -> (VirtualPlc, RegisterMap, Vec<f64>, Vec<f64>) {
    let sc = canalid_canal::scenario::builtin("asce2").unwrap();
    let heights = asce_gate_heights(&canalid_canal::asce::CORNING);
    let cc = control_canal(&sc, Some(&heights)).unwrap();
    let test = builtin_test("unscheduled", &cc.initial_demand_m3s).unwrap();
    let plant = CanalPlant::new(cc, Some(&test)).unwrap();
    let levels: Vec<f64> = (0..plant.pools()).map(|p| plant.level_m(p)).collect();
    let openings: Vec<f64> = (0..plant.pools())
        .map(|p| plant.gate_opening_m(p))
        .collect();
    let map = RegisterMap::default_for(plant.pools(), default_level_offset_m(&plant));
    (VirtualPlc::new(plant, map.clone()), map, levels, openings)
}

#[test]
fn a_client_reads_levels_writes_set_points_and_gets_exceptions() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let (plc, map, levels, openings) = plc();
        let listener = bind("127.0.0.1:0".parse().unwrap()).await.unwrap();
        let addr = listener.local_addr().unwrap();
        let opts = ServeOptions {
            speed: 600.0,
            tick: Duration::from_millis(20),
            until_s: None,
        };
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let server = plc.clone();
        let task = tokio::spawn(async move {
            let mut log = Vec::new();
            server
                .serve(
                    listener,
                    &opts,
                    async {
                        let _ = stop_rx.await;
                    },
                    |l| log.extend_from_slice(l),
                )
                .await
                .unwrap();
            log
        });
        let mut ctx = tcp::connect(addr).await.unwrap();
        // Levels of every pool, as the map encodes them (u16 mm): the plant's level within
        // the 1 mm of the resolution (and what one tick of 12 simulated seconds can move
        // it, well below that), and near the steady state the canal starts from.
        for (p, y) in levels.iter().enumerate() {
            let e = map.input_of(Quantity::LevelM, Some(p + 1)).unwrap();
            let w = ctx
                .read_input_registers(e.address, 1)
                .await
                .unwrap()
                .unwrap();
            let now = plc.with_plant(|pl| pl.level_m(p)).unwrap();
            assert!((e.decode(&w) - now).abs() <= 1.5e-3, "pool {}", p + 1);
            assert!((e.decode(&w) - y).abs() <= 0.05, "pool {}", p + 1);
        }
        // Holding registers start at the gates' openings.
        let sp = map.setpoint_of(3).unwrap();
        let w = ctx
            .read_holding_registers(sp.address, 1)
            .await
            .unwrap()
            .unwrap();
        assert!((sp.decode(&w) - openings[2]).abs() <= 1e-3);
        // A set point written moves the gate (the opening register after a tick).
        let target = (openings[2] + 0.05).min(1.0);
        let raw = sp.encode(target).words;
        ctx.write_single_register(sp.address, raw[0])
            .await
            .unwrap()
            .unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
        let e = map.input_of(Quantity::GateOpeningM, Some(3)).unwrap();
        let w = ctx
            .read_input_registers(e.address, 1)
            .await
            .unwrap()
            .unwrap();
        assert!(
            (e.decode(&w) - target).abs() <= 1e-3,
            "{} {target}",
            e.decode(&w)
        );
        // A set point beyond the gate's height: exception 3, the gate keeps its opening.
        let r = ctx.write_single_register(sp.address, 65_535).await.unwrap();
        assert_eq!(r, Err(ExceptionCode::IllegalDataValue));
        let w = ctx
            .read_holding_registers(sp.address, 1)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(w, raw);
        // Registers no entry names: exception 2, for reads and writes.
        let r = ctx.read_input_registers(5000, 2).await.unwrap();
        assert_eq!(r, Err(ExceptionCode::IllegalDataAddress));
        let r = ctx.write_single_register(4000, 1).await.unwrap();
        assert_eq!(r, Err(ExceptionCode::IllegalDataAddress));
        // The clock runs at the speed asked for: 600 simulated seconds per second.
        let t0 = plc.time_s();
        let wall = std::time::Instant::now();
        tokio::time::sleep(Duration::from_millis(500)).await;
        let rate = (plc.time_s() - t0) / wall.elapsed().as_secs_f64();
        assert!(
            (rate - 600.0).abs() < 0.1 * 600.0,
            "{rate} simulated s per s"
        );
        // And the time register says so (u32 seconds).
        let e = map.input_of(Quantity::TimeS, None).unwrap();
        let w = ctx
            .read_input_registers(e.address, 2)
            .await
            .unwrap()
            .unwrap();
        assert!((e.decode(&w) - plc.time_s()).abs() <= 60.0);
        stop_tx.send(()).unwrap();
        let log = task.await.unwrap();
        // Every write logged: one accepted, one refused (the refused unmapped write too).
        assert_eq!(log.iter().filter(|r| r.accepted).count(), 1, "{log:?}");
        assert_eq!(log.iter().filter(|r| !r.accepted).count(), 2, "{log:?}");
        assert!(log[0].outcome.contains("gate 3 set point"), "{log:?}");
    });
}

#[test]
fn serving_stops_at_the_simulated_end() {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let (plc, ..) = plc();
        let listener = bind("127.0.0.1:0".parse().unwrap()).await.unwrap();
        let opts = ServeOptions {
            speed: 20_000.0,
            tick: Duration::from_millis(10),
            until_s: Some(3600.0),
        };
        plc.serve(listener, &opts, std::future::pending(), |_| {})
            .await
            .unwrap();
        assert!((plc.time_s() - 3600.0).abs() < 1e-6);
        // A port in use is named.
        let l = bind("127.0.0.1:0".parse().unwrap()).await.unwrap();
        let e = bind(l.local_addr().unwrap()).await.unwrap_err().to_string();
        assert!(e.contains("cannot listen on 127.0.0.1:"), "{e}");
    });
}
