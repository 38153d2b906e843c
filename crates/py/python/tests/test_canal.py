"""The virtual canal from Python against `canalid canal simulate`."""

import numpy as np
import pytest

import canalid


def test_canal_simulate_equals_cli(cli, tmp_path):
    args = dict(amplitude=0.10, base_interval=600, max_hold=3000, duration=7200, ts=60)
    u = canalid.prbs(**args, seed=3)
    run = canalid.canal.simulate("bocal", u, ts=60, noise_std=0.002, quantisation=0.001,
                                 seed=3)
    out = tmp_path / "c.csv"
    cli("canal", "simulate", "--scenario", "bocal", "--prbs", 0.10, "--base-interval", 600,
        "--max-hold", 3000, "--duration", 7200, "--ts", 60, "--noise-std", 0.002,
        "--quantisation", 0.001, "--seed", 3, "--out", out, json_out=False)
    ds = canalid.read_csv(out, time="time_s")
    assert ds.names == run["columns"]
    for name in ds.names:
        np.testing.assert_array_equal(run["data"][name], ds[name], err_msg=name)
    assert run["samples"] == len(u) == 120
    assert run["saturated_samples"] == 0
    # The gate column holds the applied opening: the steady one plus the PRBS.
    gate = run["data"]["gate_opening_m"]
    np.testing.assert_allclose(gate - gate[0] + u[0], u, rtol=0, atol=1e-12)


def test_canal_bad_input():
    with pytest.raises(canalid.InputError, match="scenario"):
        canalid.canal.simulate("atlantis", [0.0, 0.1])
    with pytest.raises(canalid.InputError, match=r"input\[1\]"):
        canalid.canal.simulate("bocal", [0.0, np.nan])
    assert "bocal" in canalid.canal.SCENARIOS
