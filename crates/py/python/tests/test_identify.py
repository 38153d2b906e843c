"""Identification from Python against the command line (same numbers) and bad input."""

import threading
import time

import numpy as np
import pytest

import canalid

ARMAX = dict(structure="armax", na=2, nb=2, nc=2, nk=6, split=300, detrend="none")
ARMAX_FLAGS = ["--structure", "armax", "--na", 2, "--nb", 2, "--nc", 2, "--nk", 6,
               "--split", 300, "--detrend", "none"]


def test_demo_data_are_the_cli_demo_csv(demo_csv, demo):
    # The CSV holds shortest round-trip floats, so the samples are equal bit for bit.
    ds = canalid.read_csv(demo_csv, time="time_s")
    assert ds.names == ["gate_cm", "level"]
    assert ds.sample_time_s == 60.0
    assert len(ds) == 420
    np.testing.assert_array_equal(ds["gate_cm"], demo[0])
    np.testing.assert_array_equal(ds["level"], demo[1])


@pytest.mark.parametrize("estimation_ic", ["estimate", "zero"])
def test_demo_identification_equals_cli_json(cli, demo_csv, estimation_ic):
    ds = canalid.read_csv(demo_csv, time="time_s")
    m = canalid.identify(ds["gate_cm"], ds["level"], ds.sample_time_s,
                         estimation_ic=estimation_ic, **ARMAX)
    ref = cli("identify", "--data", demo_csv, "--input", "gate_cm", "--output", "level",
              "--time", "time_s", *ARMAX_FLAGS, "--estimation-ic", estimation_ic,
              "--json", "-")
    # The same serialisation of the same library report: equal as parsed JSON, floats
    # included (serde_json writes round-trip floats, json.loads reads them exactly).
    assert m.to_dict() == ref
    np.testing.assert_array_equal(m.A, ref["A"])
    np.testing.assert_array_equal(m.B, ref["B"])
    np.testing.assert_array_equal(m.C, ref["C"])
    np.testing.assert_array_equal(m.covariance, np.array(ref["covariance"]))
    assert m.fit == ref["fit_percent"]["validation"]
    assert [p["std"] for p in m.parameters] == list(m.std)
    assert m.parameter_names == ["a1", "a2", "b1", "b2", "c1", "c2"]
    # Paper 000's eq. (17) is recovered within 3 standard deviations.
    truth = [-1.412, 0.4464, 0.01232, -0.01094, -0.9772, 0.1741]
    assert np.all(np.abs(m.theta - truth) < 3 * m.std), (m.theta, m.std)


def test_continuous_reading_equals_cli(cli, demo_csv, demo):
    m = canalid.identify(*demo, 60.0, continuous=True, **ARMAX)
    ref = cli("identify", "--data", demo_csv, "--input", "gate_cm", "--output", "level",
              "--time", "time_s", *ARMAX_FLAGS, "--continuous", "--json", "-")
    assert m.to_dict() == ref
    assert m.continuous() == ref["continuous"]
    # Static gain is invariant under ZOH: B(1)/A(1).
    assert m.continuous()["gain"] == pytest.approx(m.B.sum() / m.A.sum(), rel=1e-9)


def test_search_equals_cli(cli, demo_csv, demo):
    r = canalid.search(*demo, 60.0, structure="arx,armax", na=(1, 2), nb=2, nc="1..2",
                       nk=(5, 7), split=300, detrend="none")
    ref = cli("identify", "--data", demo_csv, "--input", "gate_cm", "--output", "level",
              "--time", "time_s", "--structure", "arx,armax", "--na", "1..2", "--nb", 2,
              "--nc", "1..2", "--nk", "5..7", "--search", "--split", 300,
              "--detrend", "none", "--json", "-")
    assert r.to_dict() == ref
    assert len(r) == 2 * 3 + 2 * 2 * 3
    assert r.best.orders["nk"] == 6
    assert r.best.to_dict() == ref["best"]


@pytest.mark.parametrize("allow", [False, True])
def test_search_with_the_selection_rules_equals_cli(cli, demo_csv, demo, allow):
    # Default preprocessing (the output offset estimated with the model) and the selection
    # rules of issue 21; allow_free_response is --allow-free-response.
    r = canalid.search(*demo, 60.0, structure="oe,armax", na=(1, 2), nb=2, nc=1, nf=(1, 2),
                       nk=(5, 7), split=300, allow_free_response=allow)
    args = ["identify", "--data", demo_csv, "--input", "gate_cm", "--output", "level",
            "--time", "time_s", "--structure", "oe,armax", "--na", "1..2", "--nb", 2,
            "--nc", 1, "--nf", "1..2", "--nk", "5..7", "--search", "--split", 300]
    if allow:
        args.append("--allow-free-response")
    ref = cli(*args, "--json", "-")
    assert r.to_dict() == ref
    d = r.to_dict()
    assert d["best"]["preprocessing"]["detrend"] == "offset"
    assert d["selection"]["ranked_by"] == "fit_validation"
    if not allow:
        assert d["best"]["free_response_dominates"] is False


def test_read_model_round_trip(tmp_path, demo):
    m = canalid.identify(*demo, 60.0, **ARMAX)
    p = tmp_path / "model.json"
    p.write_text(m.to_json())
    back = canalid.read_model(p)
    assert back.to_dict() == m.to_dict()
    np.testing.assert_array_equal(back.covariance, m.covariance)


def test_model_simulate_and_predict_match_the_difference_equation(demo):
    m = canalid.identify(*demo, 60.0, **ARMAX)
    u, y = demo
    # A y = B q^-6 u written out: y_t = -a1 y_{t-1} - a2 y_{t-2} + b1 u_{t-6} + b2 u_{t-7}.
    a, b = m.A, m.B
    ys = np.zeros_like(u)
    for t in range(len(u)):
        acc = 0.0
        for i in (1, 2):
            if t - i >= 0:
                acc -= a[i] * ys[t - i]
        for j in (0, 1):
            if t - 6 - j >= 0:
                acc += b[j] * u[t - 6 - j]
        ys[t] = acc
    np.testing.assert_allclose(m.simulate(u), ys, rtol=0, atol=1e-12)
    assert m.predict(y, u, k=1).shape == y.shape


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_sample_is_input_error(demo, bad):
    u, y = demo[0].copy(), demo[1].copy()
    y[17] = bad
    with pytest.raises(canalid.InputError, match=r"y\[17\]"):
        canalid.identify(u, y, 60.0, **ARMAX)
    with pytest.raises(ValueError):  # InputError is a ValueError
        canalid.search(u, y, 60.0, structure="arx", na=2, nb=2, nk=6)


def test_wrong_length_is_input_error(demo):
    u, y = demo
    with pytest.raises(canalid.InputError, match="419 samples"):
        canalid.identify(u[:-1], y, 60.0, **ARMAX)
    m = canalid.identify(u, y, 60.0, **ARMAX)
    with pytest.raises(canalid.InputError):
        m.predict(y, u[:10])


@pytest.mark.parametrize("kwargs,match", [
    (dict(detrend="quadratic"), "detrend"),
    (dict(structure="nope"), "structure"),
    (dict(split=2.5), "split"),
    (dict(split=5000), "split"),
    (dict(ic="later"), "ic"),
    (dict(nc=None), "nc"),
    (dict(nk="5..7"), "nk"),
])
def test_bad_keywords_are_input_errors(demo, kwargs, match):
    args = {**ARMAX, **kwargs}
    args = {k: v for k, v in args.items() if v is not None}
    with pytest.raises(canalid.InputError, match=match):
        canalid.identify(*demo, 60.0, **args)


@pytest.mark.parametrize("kind,make,match", [
    ("complex", lambda y: y + 1e-3j, "complex"),
    ("text", lambda y: y.astype(str), "text"),
    ("objects", lambda y: np.array([*y[:-1], None], dtype=object), "not all numbers"),
    ("dates", lambda y: np.arange(len(y)).astype("datetime64[s]"), "dates"),
])
def test_arrays_that_are_not_real_numbers_are_refused(demo, kind, make, match):
    # Converting these to floats would drop the imaginary part or guess at the text: each
    # is an InputError naming the argument, for identify and search alike.
    u, y = demo
    bad = make(y.copy())
    with pytest.raises(canalid.InputError, match=rf"y: .*{match}"):
        canalid.identify(u, bad, 60.0, **ARMAX)
    with pytest.raises(canalid.InputError, match=rf"u: .*{match}"):
        canalid.search(make(u.copy()), y, 60.0, structure="arx", na=2, nb=2, nk=6)


@pytest.mark.parametrize("kwargs,match", [
    (dict(horizon=0), "horizon=0"),
    (dict(max_iterations=0), "max_iterations=0"),
])
def test_counts_of_zero_are_refused(demo, kwargs, match):
    with pytest.raises(canalid.InputError, match=match):
        canalid.identify(*demo, 60.0, **{**ARMAX, **kwargs})
    with pytest.raises(canalid.InputError, match=match):
        canalid.search(*demo, 60.0, structure="arx", na=2, nb=2, nk=6, **kwargs)


def test_dataframes_give_their_columns_and_names(demo):
    pd = pytest.importorskip("pandas")
    u, y = demo
    # One-column DataFrames for u and y: the same model as the arrays.
    a = canalid.identify(u, y, 60.0, **ARMAX)
    b = canalid.identify(pd.DataFrame({"gate_cm": u}), pd.DataFrame({"level_m": y}), 60.0,
                         **ARMAX)
    assert b.to_dict()["parameters"] == a.to_dict()["parameters"]
    # Two input columns: the DataFrame's names are the input names of the MISO model.
    rng = np.random.default_rng(3)
    u2 = np.repeat(rng.choice([-1.0, 1.0], size=70), 6)
    y2 = y + 0.01 * np.convolve(u2, [0, 0, 0.5, 0.3], mode="full")[: len(y)]
    frame = pd.DataFrame({"gate_cm": u, "pump_hz": u2})
    m = canalid.identify(frame, y2, 60.0, structure="arx", na=2, nb=2, nk=[6, 2],
                         split=300, detrend="none")
    assert m.to_dict()["inputs"] == ["gate_cm", "pump_hz"]


def test_errors_are_value_and_runtime_errors():
    assert issubclass(canalid.InputError, ValueError)
    assert issubclass(canalid.AnalysisError, RuntimeError)


def test_read_csv_defect_names_file_and_line(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("time_s,u,y\n0,1,2\n60,1,x\n120,2,3\n")
    with pytest.raises(canalid.InputError, match=r"bad.csv.*line 3|line 3.*bad.csv"):
        canalid.read_csv(p, time="time_s")
    with pytest.raises(canalid.InputError, match="time"):
        canalid.read_csv(p)


def test_lists_are_accepted_like_arrays(demo):
    u, y = demo
    a = canalid.identify(list(u), list(y), 60.0, **ARMAX)
    b = canalid.identify(u, y, 60.0, **ARMAX)
    assert a.to_dict() == b.to_dict()


def test_search_releases_the_gil(demo):
    # While a search runs in a thread, the main thread keeps running Python code: with the
    # GIL held through the call it could not count at all until the search returned.
    u, y = demo
    done = threading.Event()

    def work():
        for _ in range(3):
            canalid.search(u, y, 60.0, structure="arx,oe,armax", na=(1, 3), nb=(1, 3),
                           nc=(1, 2), nk=(3, 12), split=300, detrend="none")
        done.set()

    t = threading.Thread(target=work)
    t0 = time.perf_counter()
    t.start()
    count = 0
    while not done.is_set():
        count += 1
    t.join()
    elapsed = time.perf_counter() - t0
    # A pure-Python loop runs millions of iterations per second; 10^4 in the search's
    # time is far below what it does when the GIL is free, far above zero.
    assert elapsed > 0.05, elapsed
    assert count > 10_000, (count, elapsed)


def test_example_script_runs(tmp_path, monkeypatch):
    # python/examples/bocal.py as a user runs it (its figure, if matplotlib is there, goes
    # to the working directory).
    import pathlib
    import runpy
    monkeypatch.chdir(tmp_path)
    script = pathlib.Path(__file__).resolve().parents[1] / "examples" / "bocal.py"
    ns = runpy.run_path(str(script))
    assert ns["m"].orders["nk"] == 6
    # README's PI on this model: (22.14 s + 0.1011)/s.
    assert (round(ns["pi"].kp, 2), round(ns["pi"].ki, 4)) == (22.14, 0.1011)


def test_search_reports_its_progress(demo):
    calls = []
    s = canalid.search(*demo, 60.0, structure="arx,oe", na=(1, 2), nb=(1, 2), nf=(1, 2),
                       nk=(5, 6), split=300, detrend="none",
                       progress=lambda done, total: calls.append((done, total)))
    total = len(s)
    assert sorted(d for d, _ in calls) == list(range(1, total + 1))
    assert {t for _, t in calls} == {total}

    def fail(done, total):
        raise KeyError("stop")

    with pytest.raises(KeyError, match="stop"):
        canalid.search(*demo, 60.0, structure="arx", na=(1, 2), nb=(1, 2), nk=(5, 6),
                       split=300, detrend="none", progress=fail)


def test_every_array_argument_refuses_complex_and_text(demo):
    # Not only identify and search: the methods and the loop tools too.
    u, y = demo
    m = canalid.identify(u, y, 60.0, **ARMAX)
    g = canalid.tf("1/(1+10*s)")
    for call in [
        lambda: m.simulate(u + 0j + 1e-9j),
        lambda: m.predict(y.astype(str), u),
        lambda: g.response(u + 1e-9j, 60.0),
        lambda: g.freq(np.array([0.1, 1.0]) + 0.5j),
        lambda: canalid.identify(u, y, 60.0, validation=(u.astype(str), y), **ARMAX),
    ]:
        with pytest.raises(canalid.InputError, match="complex|text"):
            call()


def test_samples_beyond_1e100_are_a_unit_error(demo):
    u, y = demo
    with pytest.raises(canalid.InputError, match=r"y\[0\].*1e\+?100|beyond"):
        canalid.identify(u, y * 1e300, 60.0, **ARMAX)
    with pytest.raises(canalid.InputError, match="beyond"):
        canalid.identify(u, y * 1e300, 60.0, structure="ss", nx=2)
