"""SIPPY's times on the cases of issue 15's benchmarks (crates/ident/benches/issue15.rs).

    python bench/peers/sippy_peer.py            # with SIPPY installed (pip install sippy_unipi)

SIPPY is the Systems Identification Package for Python of the University of Pisa (PyPI
`sippy_unipi`, 1.0.1 measured). The cases have the shape of canalid's benchmarks; the data
are generated here with numpy's generator (the timings do not depend on the draw):

* N4SID of order 4 on 10^4 samples, two inputs and two outputs, 10 block rows (`SS_f=10`);
* MISO ARMAX(2, [2, 2], 2, [6, 2]) on 420 samples (SIPPY's ILLS, its default ARMAX method;
  SIPPY's delay `theta` is nk - 1, its regressor starting at u(t - 1 - theta));
* recursive ARX(2, 2, 6) (SIPPY's RLLS) on 10^5 samples (10^6 takes minutes in Python;
  the time per sample is printed).

Prints one line per case: the median and the fastest of the repetitions, in milliseconds.
"""

import statistics
import sys
import time

import numpy as np

try:
    from sippy_unipi import system_identification
except ImportError:  # pragma: no cover - the peer is optional
    sys.exit("sippy_peer.py: SIPPY is not installed (pip install sippy_unipi==1.0.1)")


def timed(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) * 1e3, min(ts) * 1e3


def mimo_record(n=10_000, seed=3):
    """The 4th-order 2x2 system of the Rust benchmark (two rotations of radius 0.95, 0.85)."""
    r1, t1, r2, t2 = 0.95, 0.15, 0.85, 0.6
    a = np.zeros((4, 4))
    a[0, 0], a[0, 1], a[1, 0], a[1, 1] = (r1 * np.cos(t1), -r1 * np.sin(t1),
                                          r1 * np.sin(t1), r1 * np.cos(t1))
    a[2, 2], a[2, 3], a[3, 2], a[3, 3] = (r2 * np.cos(t2), -r2 * np.sin(t2),
                                          r2 * np.sin(t2), r2 * np.cos(t2))
    b = np.array([[0.1, 0.05], [0.02, -0.04], [0.3, 0.2], [-0.1, 0.25]])
    c = np.array([[1.0, 0.3, 0.5, -0.2], [0.4, -0.6, 1.0, 0.3]])
    g = np.random.default_rng(seed)
    u = np.where(g.uniform(size=(2, n)) < 0.5, -1.0, 1.0)
    x = np.zeros(4)
    y = np.zeros((2, n))
    for k in range(n):
        y[:, k] = c @ x
        x = a @ x + b @ u[:, k]
    return y + 0.02 * g.normal(size=y.shape), u


def two_input_record(n=420, seed=5):
    g = np.random.default_rng(seed)
    u = np.where(g.uniform(size=(2, n)) < 0.5, -1.0, 1.0)
    y = np.zeros(n)
    e = 0.05 * g.normal(size=n)
    for t in range(8, n):
        y[t] = (1.5 * y[t - 1] - 0.7 * y[t - 2] + 0.04 * u[0, t - 6] + 0.03 * u[0, t - 7]
                + 0.1 * u[1, t - 2] - 0.05 * u[1, t - 3] + e[t] - 0.3 * e[t - 1])
    return y.reshape(1, -1), u


def main():
    y, u = mimo_record()
    med, fast = timed(lambda: system_identification(y, u, "N4SID", SS_fixed_order=4, SS_f=10),
                      10)
    print(f"sippy N4SID order 4, 2x2, 1e4 samples, f=10: median {med:.1f} ms (fastest {fast:.1f})")

    y2, u2 = two_input_record()
    # SIPPY wants four lists for a MISO ARMAX: [[na]], [[nb_1, nb_2]], [[nc]], [[theta_i]].
    orders = [[2], [[2, 2]], [2], [[5, 1]]]
    med, fast = timed(lambda: system_identification(y2, u2, "ARMAX", ARMAX_orders=orders), 20)
    print(f"sippy MISO ARMAX(2,[2,2],2,[6,2]) ILLS, 420 samples: median {med:.2f} ms "
          f"(fastest {fast:.2f})")

    n = 100_000
    g = np.random.default_rng(7)
    ur = np.where(g.uniform(size=(1, n)) < 0.5, -1.0, 1.0)
    yr = np.zeros(n)
    for t in range(8, n):
        yr[t] = 1.5 * yr[t - 1] - 0.7 * yr[t - 2] + 0.04 * ur[0, t - 6] + 0.03 * ur[0, t - 7]
    yr = (yr + 0.05 * g.normal(size=n)).reshape(1, -1)
    med, fast = timed(lambda: system_identification(yr, ur, "ARX", ARX_orders=[2, 2, 5],
                                                    ARX_mod="RLLS"), 3)
    print(f"sippy RLLS ARX(2,2,6), 1e5 samples: median {med:.0f} ms (fastest {fast:.0f}); "
          f"{med / n * 1e3:.2f} us per sample")


if __name__ == "__main__":
    main()
