"""`canalid controller export --format st` read by an independent IEC 61131-3 parser.

blark (a Lark grammar of IEC 61131-3 Structured Text, TwinCAT's dialect) parses the
generated text; the function block declares every field of the block's description (the
`fields` of the JSON export) in the section of its kind.
"""

import json

import pytest

blark_parse = pytest.importorskip("blark.parse", reason="blark is pinned in scripts/test-all")

POOLS = """[[pool]]
kp = 2.0
ki = 0.001
ts_s = 60.0
opening_max_m = 1.5
rate_max_m_per_s = 0.002
min_move_m = 0.005

[[pool]]
kp = 1.2
ki = 0.0004
ts_s = 120.0
"""

SECTION = {"param": "VAR_INPUT", "input": "VAR_INPUT", "output": "VAR_OUTPUT", "state": "VAR"}


@pytest.mark.parametrize("kind", ["pools", "tune"])
def test_the_structured_text_parses_and_declares_every_field(cli, tmp_path, kind):
    if kind == "pools":
        src = tmp_path / "pi.toml"
        src.write_text(POOLS)
        extra = []
    else:
        src = tmp_path / "tuned.json"
        src.write_text(json.dumps({"kp": 1.5, "ki": 0.01, "wc": 0.1}))
        extra = ["--ts-s", "10", "--u-min", "-1e-3", "--u-max", "80", "--rate-max", "0.5"]
    for fmt in ("st", "json"):
        cli("controller", "export", "--controller", src, "--format", fmt,
            "--out", tmp_path / "plc", *extra, json_out=False)
    text = (tmp_path / "plc" / "canalid_pi.st").read_text()
    result = blark_parse.parse_source_code(text, fn="canalid_pi.st")
    assert result.exception is None, result.exception
    fields = json.loads((tmp_path / "plc" / "canalid_pi.json").read_text())["fields"]
    assert len(fields) > 20
    body = text[text.index("FUNCTION_BLOCK CANALID_PI"):]
    for f in fields:
        section = SECTION[f["kind"]]
        start = body.index(f"\n{section}\n")
        end = body.index("END_VAR", start)
        ty = "LREAL" if f["type"] == "real" else "BOOL"
        assert f"    {f['name'].upper()} : {ty};" in body[start:end], f
