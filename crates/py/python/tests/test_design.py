"""PI tuning and loops: the command line's numbers, python-control's margins and steps."""

import numpy as np
import pytest

import canalid

control = pytest.importorskip("control")

PLANT = "2.056/(1+5.041*s)*exp(-1.05*s)"


def test_tune_pi_equals_cli(cli):
    r = canalid.tune_pi(canalid.tf(PLANT), phase_margin=60, band=0.05, wc=(0.2, 1.2),
                        wc_step=0.01)
    ref = cli("tune", "pi", "--plant", PLANT, "--phase-margin", 60, "--band", 0.05,
              "--wc", "0.2..1.2", "--wc-step", 0.01, "--json", "-")
    for k in ("kp", "ki", "wc", "settling_time_s", "peak", "overshoot_percent",
              "control_peak", "error_estimate"):
        assert getattr(r, k, None) == ref[k] or r.to_dict()[k] == ref[k], k
    d = r.to_dict()
    for k in ref["margins"]:
        assert d["margins"][k] == ref["margins"][k], k
    assert d["sweep"] == ref["sweep"]
    assert d["controller"] == ref["controller"]
    # Paper 001, eq. (17): R(s) = (1.401 s + 0.2223)/s at w_c = 0.56 rad/s.
    assert (round(r.kp, 3), round(r.ki, 4), round(r.wc, 2)) == (1.401, 0.2223, 0.56)
    assert r.margins["phase_margin_deg"] == pytest.approx(60, abs=1e-9)
    # A plant given as text is the same plant.
    r2 = canalid.tune_pi(PLANT, phase_margin=60, band=0.05, wc="0.2..1.2", wc_step=0.01)
    assert r2.to_dict() == d
    # to_dict() is the command line's JSON itself, key for key.
    assert d == ref


def test_tune_pid_equals_cli_and_python_control(cli):
    r = canalid.tune_pid(PLANT, phase_margin=60, band=0.05, wc=(0.2, 1.6), wc_step=0.02)
    ref = cli("tune", "pid", "--plant", PLANT, "--phase-margin", 60, "--band", 0.05,
              "--wc", "0.2..1.6", "--wc-step", 0.02, "--json", "-")
    d = r.to_dict()
    for k in ("kp", "ki", "kd", "tf_s", "wc", "settling_time_s", "controller", "sweep",
              "margins", "ti_over_td", "filter_n"):
        assert d[k] == ref[k], k
    assert (r.kp, r.ki, r.kd, r.tf_s) == (ref["kp"], ref["ki"], ref["kd"], ref["tf_s"])
    # The shape asked for: Ti = 4 Td, Tf = Td/10.
    assert (r.kp / r.ki) / (r.kd / r.kp) == pytest.approx(4.0, rel=1e-9)
    assert r.tf_s == pytest.approx(r.kd / r.kp / 10.0, rel=1e-12)
    # The phase-margin condition at the designed crossover, computed here with numpy on the
    # exact frequency response (no Pade): C(j wc) G(j wc) has |L| = 1 and
    # arg L = -180 + 60 degrees.
    w = r.wc
    s = 1j * w
    c = r.kp + r.ki / s + r.kd * s / (r.tf_s * s + 1)
    g = 2.056 / (1 + 5.041 * s) * np.exp(-1.05 * s)
    loop = c * g
    assert abs(loop) == pytest.approx(1.0, abs=1e-9)
    assert np.degrees(np.angle(loop)) + 180 == pytest.approx(60.0, abs=1e-6)
    # Bad shapes and a missing grid are input errors.
    with pytest.raises(canalid.InputError, match="ti_td"):
        canalid.tune_pid(PLANT, wc=(0.2, 1.6), ti_td=-1)
    with pytest.raises(canalid.InputError, match="wc"):
        canalid.tune_pid(PLANT)


def test_refined_tuning_equals_cli(cli):
    r = canalid.tune_pi(PLANT, phase_margin=60, band=0.05, wc=(0, 1), wc_step=0.01,
                        refine=True)
    ref = cli("tune", "pi", "--plant", PLANT, "--phase-margin", 60, "--band", 0.05,
              "--wc", "0..1", "--wc-step", 0.01, "--refine", "--json", "-")
    assert (r.kp, r.ki, r.wc, r.settling_time_s) == (ref["kp"], ref["ki"], ref["wc"],
                                                      ref["settling_time_s"])
    # README: refined to 0.56691 rad/s, 4.405 s.
    assert round(r.wc, 5) == 0.56691 and round(r.settling_time_s, 3) == 4.405
    assert r.to_dict() == ref


def pade_plant(order=10):
    num, den = control.pade(1.05, order)
    return control.tf([2.056], [5.041, 1]) * control.tf(num, den)


def test_margins_agree_with_python_control():
    r = canalid.tune_pi(PLANT, phase_margin=60, band=0.05, wc=(0.2, 1.2), wc_step=0.01)
    loop = control.tf([r.kp, r.ki], [1, 0]) * pade_plant()
    gm, pm, wpc, wgc = control.margin(loop)
    m = r.margins
    # Pade (10,10) of e^{-1.05 s} is exact to ~1e-12 in phase below 2 rad/s, where both
    # crossovers are; control.margin interpolates its crossovers to ~1e-6.
    assert m["gain_margin"] == pytest.approx(gm, rel=1e-5)
    assert m["phase_margin_deg"] == pytest.approx(pm, rel=1e-5)
    assert m["w_pc"] == pytest.approx(wpc, rel=1e-5)
    assert m["w_gc"] == pytest.approx(wgc, rel=1e-5)


def test_closed_loop_step_agrees_with_python_control(cli):
    c = "(1.40149*s+0.222325)/s"
    s = canalid.loop_step(PLANT, c, t_end=40.0, band=0.05)
    ref = cli("step", "--plant", PLANT, "--controller", c, "--t-end", 40, "--band", 0.05,
              "--json", "-")
    assert s["metrics"]["settling_time_s"] == ref["settling_time_s"]
    assert s["metrics"]["peak"] == ref["peak"]
    loop = control.feedback(control.tf([1.40149, 0.222325], [1, 0]) * pade_plant(), 1)
    r = control.step_response(loop, T=s["t"])
    # The exact delay against its Pade (10,10) approximation: the Pade step starts with an
    # all-pass wiggle of ~1e-2 within the first delays (t < 3 s); after it they agree to
    # 1e-4 (the Pade phase error at the loop's frequencies is ~1e-12, the rest is the
    # wiggle's decaying tail).
    y, yp, t = s["y"], np.asarray(r.outputs), s["t"]
    np.testing.assert_allclose(y, yp, rtol=0, atol=1e-2)
    np.testing.assert_allclose(y[t >= 3], yp[t >= 3], rtol=0, atol=1e-4)


def test_tune_pi_on_an_identified_model_equals_cli(cli, tmp_path, demo):
    m = canalid.identify(*demo, 60.0, structure="armax", na=2, nb=2, nc=2, nk=6,
                         split=300, detrend="none")
    p = tmp_path / "m.json"
    p.write_text(m.to_json())
    r = canalid.tune_pi(m, phase_margin=45, band=0.05, wc=(0.0001, 0.004), wc_step=0.0001)
    ref = cli("tune", "pi", "--model", p, "--phase-margin", 45, "--band", 0.05,
              "--wc", "0.0001..0.004", "--wc-step", 0.0001, "--json", "-")
    assert (r.kp, r.ki, r.wc, r.settling_time_s) == (ref["kp"], ref["ki"], ref["wc"],
                                                      ref["settling_time_s"])
    assert m.tf().expression == ref["model"]["plant"]


def test_robust_equals_cli(cli):
    plants = [PLANT, "2.3/(1+6*s)*exp(-1.2*s)", "1.8/(1+4.5*s)*exp(-0.9*s)"]
    c = "(1.401*s+0.2223)/s"
    r = canalid.robust(c, plants, t_end=40.0, band=0.05)
    ref = cli("robust", "--plants", ";".join(plants), "--controller", c, "--t-end", 40,
              "--band", 0.05, "--json", "-")
    # The command line adds `stable` to each member (its own key); every library key is equal.
    assert len(r["members"]) == len(ref["members"]) == 3
    for mine, theirs in zip(r["members"], ref["members"]):
        assert mine == {k: v for k, v in theirs.items() if k != "stable"}
        assert theirs["stable"] == (mine["rhp_poles"] == 0)
    assert r["worst"] == ref["worst"]
    # The worst case is the extreme over the members.
    assert r["worst"]["phase_margin_deg"] == min(x["phase_margin_deg"] for x in r["members"])


def test_bad_design_input():
    with pytest.raises(canalid.InputError, match="phase_margin"):
        canalid.tune_pi(PLANT, phase_margin=200, wc=(0.2, 1.2))
    with pytest.raises(canalid.InputError, match="wc"):
        canalid.tune_pi(PLANT, wc=(1.2, 0.2))
    with pytest.raises(canalid.InputError, match="plant"):
        canalid.tune_pi(42, wc=(0.2, 1.2))
    with pytest.raises(canalid.AnalysisError):
        canalid.loop_step("1/(s-1)", "0.1", t_end=10.0)
