"""A study run from Python against `canalid run` (the same report.json)."""

import json

import pytest

import canalid

STUDY = """
name = "Bocal pool"
[[experiment]]
name = "nominal"
data = "bocal.csv"
input = "gate_cm"
output = "level"
time = "time_s"
[[experiment]]
name = "again"
data = "bocal.csv"
input = "gate_cm"
output = "level"
time = "time_s"
[identify]
structures = ["armax"]
na = 2
nb = 2
nc = 2
nk = "5..7"
split = 300
detrend = "none"
[controller]
phase_margin_deg = 45
band = 0.05
wc = "0.0001..0.004"
wc_step = 0.0001
"""


@pytest.fixture
def study_dir(tmp_path, demo_csv):
    (tmp_path / "bocal.csv").write_bytes(demo_csv.read_bytes())
    (tmp_path / "study.toml").write_text(STUDY)
    return tmp_path


def test_study_run_equals_cli(cli, study_dir):
    out = study_dir / "report"
    study = canalid.Study.from_toml(study_dir / "study.toml")
    lines = []
    report = study.run(out_dir=out, progress=lines.append)
    # The only failure is the verdict's: a nominal PI tuned to exactly PM 45° on the
    # nominal model keeps less on some ellipsoid samples, so it is not recommended
    # (no robust PI is asked for here).
    assert len(report.failures) == 1, report.failures
    assert report.failures[0].startswith("controller: no recommendation"), report.failures
    assert report.to_dict()["controller"]["recommended"] is None
    assert lines[0].endswith("2 experiment(s) read and checked")
    # `canalid run` exits 1 on a report with failures, as here.
    r = cli(
        "run",
        study_dir / "study.toml",
        "--out",
        study_dir / "cli-report",
        json_out=False,
        exit_codes=(1,),
    )
    assert "no recommendation" in r.stderr + r.stdout
    ref = json.loads((study_dir / "cli-report" / "report.json").read_text())
    mine = report.to_dict()
    # The report names its folder (and the commands that redo each step name files in it);
    # everything else is the same numbers.
    text = json.dumps(ref).replace(str(study_dir / "cli-report"), str(out))
    assert mine == json.loads(text)
    nominal = mine["experiments"][0]["model"]
    assert nominal["orders"]["nk"] == 6
    # The study's PI is the PI tune_pi gives on the study's nominal SOPDT with its
    # specification (paper 001's rule on the first experiment's closest SOPDT).
    c = mine["controller"]
    assert c["status"] == "ok" and c["nominal_pi"]["status"] == "ok"
    pi = canalid.tune_pi(c["nominal_plant"]["expression"], phase_margin=45, band=0.05,
                         wc=(0.0001, 0.004), wc_step=0.0001)
    assert (pi.kp, pi.ki, pi.wc) == (c["nominal_pi"]["kp"], c["nominal_pi"]["ki"],
                                     c["nominal_pi"]["wc"])
    # Written, it is the folder `canalid run` writes.
    report.write()
    assert (out / "report.html").is_file()
    assert json.loads((out / "report.json").read_text()) == mine
    assert report.figure_svg("figures/compare-nominal.svg").startswith("<svg")


def test_study_file_errors_name_the_key(tmp_path):
    p = tmp_path / "study.toml"
    p.write_text(STUDY.replace('wc_step = 0.0001', 'wc_step = "x"'))
    with pytest.raises(canalid.InputError, match="wc_step"):
        canalid.Study.from_toml(p)
    with pytest.raises(canalid.InputError):
        canalid.Study.from_toml(tmp_path / "missing.toml")


def test_progress_errors_propagate(study_dir):
    study = canalid.Study.from_toml(study_dir / "study.toml")

    def boom(line):
        raise KeyError("stop")

    with pytest.raises(KeyError):
        study.run(progress=boom)
