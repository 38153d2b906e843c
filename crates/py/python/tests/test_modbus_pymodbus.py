"""`canalid canal serve` against an independent Modbus implementation: pymodbus's client
reads the virtual canal's registers and writes its set points, over TCP on the loopback."""

import socket
import subprocess
import time

import pytest

from conftest import _binary

pymodbus_client = pytest.importorskip("pymodbus.client")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def served(tmp_path):
    """canal serve on ASCE canal 2 at 60x with the default map, its printed map parsed."""
    exe = str(_binary())
    text = subprocess.run([exe, "canal", "serve", "--scenario", "asce2", "--print-map"],
                          capture_output=True, text=True, check=True).stdout
    import tomllib
    mp = tomllib.loads(text)
    port = _free_port()
    log = tmp_path / "writes.csv"
    proc = subprocess.Popen([exe, "canal", "serve", "--scenario", "asce2", "--modbus",
                             f"127.0.0.1:{port}", "--speed", "60", "--until", "36000",
                             "--log", str(log)],
                            stderr=subprocess.PIPE, text=True)
    client = pymodbus_client.ModbusTcpClient("127.0.0.1", port=port, timeout=5)
    for _ in range(100):
        if client.connect():
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("canal serve did not accept connections")
    yield client, mp, proc, log
    client.close()
    proc.terminate()
    proc.wait(timeout=10)


def _entry(mp, table, quantity, pool=None):
    return next(e for e in mp[table] if e["quantity"] == quantity and e.get("pool") == pool)


def test_pymodbus_reads_levels_and_moves_a_gate(served):
    client, mp, proc, log = served
    # Every pool's level: a u16 of millimetres above the map's offset, within a metre or
    # two of the pool's target (the canal starts at its steady state).
    for p in range(1, 9):
        lv = _entry(mp, "input", "level_m", p)
        tg = _entry(mp, "input", "target_level_m", p)
        r = client.read_input_registers(lv["address"], count=1)
        t = client.read_input_registers(tg["address"], count=1)
        assert not r.isError() and not t.isError()
        level = r.registers[0] / lv["scale"] + lv["offset"]
        target = t.registers[0] / tg["scale"] + tg["offset"]
        assert abs(level - target) < 0.5, (p, level, target)
    # A u32 read as two registers, high word first: the gate flow of pool 1 in l/s.
    gf = _entry(mp, "input", "gate_flow_m3s", 1)
    r = client.read_input_registers(gf["address"], count=2)
    flow = ((r.registers[0] << 16) | r.registers[1]) / gf["scale"]
    assert 0.1 < flow < 20.0, flow
    # Write gate 4's set point 2 cm wider; the opening register follows.
    sp = _entry(mp, "holding", "gate_setpoint_m", 4)
    op = _entry(mp, "input", "gate_opening_m", 4)
    w0 = client.read_holding_registers(sp["address"], count=1).registers[0]
    assert not client.write_register(sp["address"], w0 + 20).isError()
    deadline = time.time() + 5
    while time.time() < deadline:
        if client.read_input_registers(op["address"], count=1).registers[0] == w0 + 20:
            break
        time.sleep(0.05)
    else:
        pytest.fail("the opening register did not follow the set point")
    # Exceptions an independent client understands: 3 for a set point beyond the gate,
    # 2 for an unmapped register, 1 for a function the PLC does not have (coils).
    r = client.write_register(sp["address"], 65535)
    assert r.isError() and r.exception_code == 3
    r = client.read_input_registers(5000, count=1)
    assert r.isError() and r.exception_code == 2
    r = client.read_coils(0, count=1)
    assert r.isError() and r.exception_code == 1
    # The simulated clock runs: two reads of the time register 1 s apart, about 60 s.
    tm = _entry(mp, "input", "time_s")
    a = client.read_input_registers(tm["address"], count=2).registers
    time.sleep(1.0)
    b = client.read_input_registers(tm["address"], count=2).registers
    dt = ((b[0] << 16) | b[1]) - ((a[0] << 16) | a[1])
    assert 30 <= dt <= 90, dt
    # Ctrl-C (SIGINT) stops it cleanly: exit 0, the log written with both writes.
    import signal
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0, proc.stderr.read()
    rows = log.read_text().splitlines()
    assert rows[0] == "time_s,peer,address,words,accepted,outcome"
    assert sum(",true," in r for r in rows) == 1 and sum(",false," in r for r in rows) >= 1
