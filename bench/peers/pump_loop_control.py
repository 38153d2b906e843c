"""Paper 001's pump loop (Table 1, integer TITO model, the paper's PID) with python-control.

The peer of canalid's `pump_loop_diagram_step_table1_60s` (crates/design/benches/loops.rs): the
gate-to-y_dwe transfer with the pump loop closed, G22 - G21 R G12/(1 + G11 R) (eq. 10
corrected), every delay replaced by its Pade approximant of order --pade (python-control has
no exact delays), a unit gate step over 60 s on a 0.03 s grid, and step_info with a 5 %
settling threshold.

Usage: bench/peers/.venv/bin/python bench/peers/pump_loop_control.py [--pade 5] [--repeat 10]
Prints one JSON object: the final value, settling time and peak, and the median time of one
build + step + step_info.
"""
import argparse
import json
import time

import numpy as np
import control as ct


def element(k, ta, tb, tau, order):
    den = np.polymul([ta, 1.0], [tb, 1.0]) if tb > 0 else [ta, 1.0]
    num, dd = ct.pade(tau, order)
    return ct.tf([k], den) * ct.tf(num, dd)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pade", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=10)
    a = ap.parse_args()
    t = np.linspace(0, 60, 2001)

    def one():
        g11 = element(2.056, 5.041, 0.0, 1.05, a.pade)
        g12 = element(-0.3563, 2.572, 0.0, 0.45, a.pade)
        g21 = element(0.8653, 4.798, 0.0, 5.4, a.pade)
        g22 = element(0.5, 1.86, 1.86, 4.05, a.pade)
        r = ct.tf([0.02, 0.2, 0.08], [0.01, 1.0, 0.0])
        h = g22 - g21 * r * g12 * ct.feedback(1, g11 * r)
        resp = ct.step_response(h, T=t)
        info = ct.step_info(resp.outputs, T=resp.time, SettlingTimeThreshold=0.05)
        return resp.outputs[-1], info["SettlingTime"], info["Peak"]

    y_end, ts, pk = one()
    times = []
    for _ in range(a.repeat):
        s = time.perf_counter()
        one()
        times.append((time.perf_counter() - s) * 1e3)
    print(json.dumps({
        "peer": "python-control " + ct.__version__,
        "pade_order": a.pade,
        "final_value": float(y_end),
        "settling_time_s": float(ts),
        "peak": float(pk),
        "median_ms": float(np.median(times)),
    }))


if __name__ == "__main__":
    main()
