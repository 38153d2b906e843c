//! `canalid canal serve`: the virtual canal as a Modbus TCP PLC, from the command line.

mod common;

use common::canalid;

#[test]
fn the_default_map_prints_and_reads_back() {
    let out = canalid()
        .args(["canal", "serve", "--scenario", "asce2", "--print-map"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    // Eight pools: five input entries each, one holding entry each, and the time.
    assert_eq!(text.matches("[[input]]").count(), 41, "{text}");
    assert_eq!(text.matches("[[holding]]").count(), 8, "{text}");
    // The printed map is a valid --map.
    let d = tempfile::tempdir().unwrap();
    let map = d.path().join("map.toml");
    std::fs::write(&map, &text).unwrap();
    let out = canalid()
        .args([
            "canal",
            "serve",
            "--scenario",
            "asce2",
            "--print-map",
            "--map",
        ])
        .arg(&map)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(String::from_utf8(out.stdout).unwrap(), text);
}

#[test]
fn a_run_to_a_simulated_end_writes_its_log_and_exits_0() {
    let d = tempfile::tempdir().unwrap();
    let log = d.path().join("writes.csv");
    let out = canalid()
        .args([
            "canal",
            "serve",
            "--scenario",
            "asce2",
            "--test",
            "unscheduled",
            "--modbus",
            "127.0.0.1:0",
            "--speed",
            "50000",
            "--until",
            "7205",
            "--log",
        ])
        .arg(&log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("stopped at t = 7205 s"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&log).unwrap(),
        "time_s,peer,address,words,accepted,outcome\n"
    );
}

#[test]
fn bad_maps_ports_and_speeds_are_named_before_serving() {
    let d = tempfile::tempdir().unwrap();
    let map = d.path().join("map.toml");
    std::fs::write(
        &map,
        "[[holding]]\naddress = 0\nquantity = \"gate_setpoint_m\"\npool = 12\nscale = 1000.0\ntype = \"u16\"\n",
    )
    .unwrap();
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy_addr = busy.local_addr().unwrap().to_string();
    let map_arg = map.to_str().unwrap().to_string();
    for (args, needles) in [
        (
            vec!["--modbus", "127.0.0.1:0", "--map", map_arg.as_str()],
            vec!["map.toml", "[[holding]] 1", "`pool`", "1 to 8"],
        ),
        (
            vec!["--modbus", busy_addr.as_str(), "--until", "60"],
            vec!["--modbus", "cannot listen on", busy_addr.as_str()],
        ),
        (
            vec!["--modbus", "localhost:5020"],
            vec!["--modbus", "numeric host"],
        ),
        (
            vec!["--modbus", "127.0.0.1:0", "--speed", "0"],
            vec!["--speed"],
        ),
        (
            vec!["--modbus", "127.0.0.1:0", "--until=-5"],
            vec!["--until"],
        ),
        (
            vec!["--modbus", "127.0.0.1:0", "--test", "nope"],
            vec!["--test nope", "not a built-in test"],
        ),
    ] {
        let out = canalid()
            .args(["canal", "serve", "--scenario", "asce2"])
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n}: {err}");
        }
    }
    drop(busy);
}
