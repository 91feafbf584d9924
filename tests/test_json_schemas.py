"""Every command's --json against its JSON Schema in docs/json/ (jsonschema, draft 2020-12), for
a model of every family: one spelling per quantity across families (issue 26: consensus reported
equivalence.double_vs_py_max for the single plant's c_double_vs_ref_double_max_rel).  The runs are
the shortest the commands take (--seconds 0.1-0.3, --no-variants, --no-sil)."""
from __future__ import annotations

import json
import pathlib

import pytest

from host_tools.cli import main

jsonschema = pytest.importorskip("jsonschema")

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "docs" / "json"
# one model per family: sliding mode, state feedback, model-free, projection, consensus
FAMILIES = {"sliding_mode": "dc_motor", "state_feedback": "vessel", "model_free": "dc_motor_nn",
            "projection": "puma_repetitive", "consensus": "consensus10"}
# the one-plant models with an I/O map (lnoc build takes them): sliding mode, model-free, and the
# state-feedback cart of docs/families.md (no shipped state-feedback example has an I/O map);
# dc_motor_nn's step (494 % of its 1 ms period) is built with --allow-overrun: its JSON is under test
BUILDABLE = {"dc_motor": [], "dc_motor_nn": ["--allow-overrun"], "cart.py": []}
FAMILIES_DOC = ROOT / "docs" / "families.md"


def _model_ref(name: str, tmp_path: pathlib.Path) -> str:
    """A shipped name as it is; a file of docs/families.md written to tmp_path."""
    if not name.endswith(".py"):
        return name
    from test_tutorial import steps

    (body,) = [b for kind, n, b in steps(FAMILIES_DOC.read_text()) if kind == "file" and n == name]
    (tmp_path / name).write_text(body)
    return str(tmp_path / name)


def _validator(command: str):
    schema = json.loads((SCHEMAS / f"{command}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _validate(command: str, doc: dict) -> None:
    errors = sorted(_validator(command).iter_errors(doc), key=lambda e: list(e.path))
    assert not errors, "\n".join(f"{'/'.join(map(str, e.path))}: {e.message}" for e in errors[:10])


def _json_of(capsys, argv: list[str], codes=(0,)) -> dict:
    rc = main(argv)
    out = capsys.readouterr().out
    assert rc in codes, (argv, rc)
    return json.loads(out)


def test_every_schema_is_a_valid_schema():
    files = sorted(SCHEMAS.glob("*.schema.json"))
    assert {f.name.split(".")[0] for f in files} >= {"sil", "check", "build", "pil", "report", "log"}
    for f in files:
        jsonschema.Draft202012Validator.check_schema(json.loads(f.read_text()))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_sil_json_of_every_family(family, capsys):
    name = FAMILIES[family]
    doc = _json_of(capsys, ["sil", name, "--seconds", "0.3", "--no-variants", "--json"])
    _validate("sil", doc)


def test_sil_equivalence_keys_are_the_same_for_every_family(capsys):
    """dc_motor, consensus10 and puma_repetitive: the same required equivalence keys, and the
    consensus report's deprecated spellings hold the same numbers as the new ones."""
    required = set(json.loads((SCHEMAS / "sil.schema.json").read_text())["$defs"]["equivalence"]["required"])
    keys = {}
    for name in ("dc_motor", "consensus10", "puma_repetitive"):
        eq = _json_of(capsys, ["sil", name, "--seconds", "0.2", "--no-variants", "--json"])["equivalence"]
        keys[name] = required & set(eq)
        assert keys[name] == required, (name, sorted(required - set(eq)))
        assert eq["c_double_vs_ref_double_max_rel"] <= eq["double_tolerance"] == 1e-9
        if name == "consensus10":
            assert eq["double_vs_py_max"] == eq["c_double_vs_ref_double_max_rel"]
            assert eq["float_vs_py_max"] == eq["c_float_vs_ref_double_max_rel"]
            assert eq["c_double_worst_signal"].startswith("consensus10_a")
    deprecated = {k for k, v in json.loads((SCHEMAS / "sil.schema.json").read_text())["$defs"]["equivalence"]
                  ["properties"].items() if v.get("deprecated")}
    assert deprecated == {"double_vs_py_max", "float_vs_py_max"}


@pytest.mark.parametrize("name", [*FAMILIES.values(), "example1"])
def test_check_json_of_every_family(name, capsys):
    _validate("check", _json_of(capsys, ["check", name, "--json"], codes=(0, 1)))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BUILDABLE))
def test_build_log_and_report_json(name, capsys, tmp_path):
    """lnoc build; then lnoc log --replay of frames in the build's own telemetry schema and lnoc
    report on the CSV it wrote: each against its schema."""
    from lnoc_codegen.telemetry import Schema, encode_frame

    ref = _model_ref(name, tmp_path)
    b = _json_of(capsys, ["build", ref, "--build-dir", str(tmp_path / "fw"), *BUILDABLE[name], "--json"])
    _validate("build", b)
    (schema_path,) = pathlib.Path(b["elf"]).parent.glob("gen/*_telemetry.json")
    s = Schema.load(schema_path)
    frames = []
    for k in range(40):
        raw = {f.name: 0 for f in s.fields}
        raw.update(tick=10 * k)
        frames.append(encode_frame(s, k, raw))
    (tmp_path / "run.bin").write_bytes(b"".join(frames))
    log = _json_of(capsys, ["log", "--replay", str(tmp_path / "run.bin"), "--out", str(tmp_path / "run.csv"),
                            "--schema", str(schema_path), "--json", "--quiet"])
    _validate("log", log)
    assert log["frames"] == 40
    _validate("report", _json_of(capsys, ["report", str(tmp_path / "run.csv"), "--model", ref, "--json"]))


@pytest.mark.slow
@pytest.mark.parametrize("name, seconds", [("dc_motor", "0.2"), ("puma_repetitive", "0.1"), ("consensus10", "0.1")])
def test_pil_json_of_every_board_kind(name, seconds, capsys):
    """One board, the manipulator's board with the true arm, ten boards on the network: the same
    ok, example, overruns, ... (consensus's overruns_total is deprecated, the same number)."""
    doc = _json_of(capsys, ["pil", name, "--seconds", seconds, "--no-sil", "--json"])
    _validate("pil", doc)
    assert doc["example"] == name
    if "overruns_total" in doc:
        assert doc["overruns_total"] == doc["overruns"]
