"""Paper 000's Bocal pool from Python, notebook style: the demo experiment identified, read
in continuous time, a PI tuned on it and checked. Plots with matplotlib if it is installed.

    python crates/py/python/examples/bocal.py            # after scripts/test-all or a wheel install
"""

import numpy as np

import canalid

# %% The experiment of `canalid demo`: eq. (17) of paper 000 (ARMAX(2,2,2,6) at 60 s)
# driven by the paper's PRBS (+-100 cm, 7 h), innovations N(0, 0.05^2).
u, y = canalid.demo_experiment(seed=1)
ts = 60.0
print(f"{len(u)} samples at {ts} s")

# %% The paper's search: ARX/OE/ARMAX, orders 1..3, delays 3..12, estimate on 300 samples.
result = canalid.search(u, y, ts, structure="arx,oe,armax", na=(1, 3), nb=(1, 3),
                        nc=(1, 2), nk=(3, 12), split=300, detrend="none")
print(result)
for c in result.candidates[:5]:
    print(f"  {c['rank']:>3} {c['structure']:<6} {c['orders']} FIT {c['fit_validation']:.2f} %")

# %% The model of eq. (17) itself, with its uncertainty and continuous reading.
m = canalid.identify(u, y, ts, structure="armax", na=2, nb=2, nc=2, nk=6, split=300,
                     detrend="none")
for p in m.parameters:
    print(f"  {p['name']:<3} = {p['value']:+.5f} +/- {p['std']:.5f}")
print(f"validation FIT {m.fit:.2f} %, residuals white: {m.residual_tests['whiteness']['pass']}")
c = m.continuous()
print(f"gain {c['gain']:.4f}, time constants {np.round(c['pole_time_constants_s'], 1)} s, "
      f"delay {c['delay_s']:.0f} s")

# %% A PI on the exact continuous equivalent (paper 001's rule), checked in closed loop.
pi = canalid.tune_pi(m, phase_margin=45, band=0.05, wc=(0.0001, 0.004), wc_step=0.0001)
print(pi, pi.margins["gain_margin"])
step = canalid.loop_step(m, pi.controller, t_end=6000.0, band=0.05)

# %% Figures.
try:
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figures")
else:
    t = np.arange(len(u)) * ts
    fig, ax = plt.subplots(3, 1, figsize=(8, 9))
    ax[0].plot(t / 3600, y, label="measured")
    ax[0].plot(t / 3600, m.simulate(u), label=f"ARMAX(2,2,2,6), FIT {m.fit:.1f} %")
    ax[0].axvline(300 * ts / 3600, color="k", lw=0.5)
    ax[0].set(xlabel="time (h)", ylabel="level (deviation)")
    ax[0].legend()
    f = m.tf().freq(np.logspace(-5, -1.5, 300))
    ax[1].semilogx(f["w"], f["magnitude_db"])
    ax[1].set(xlabel="w (rad/s)", ylabel="|G| (dB)")
    ax[2].plot(step["t"], step["y"])
    ax[2].set(xlabel="time (s)", ylabel="closed-loop step",
              title=f"PI {pi.kp:.2f} + {pi.ki:.4f}/s, settling {pi.settling_time_s:.0f} s")
    fig.tight_layout()
    fig.savefig("bocal.png", dpi=100)
    print("wrote bocal.png")
