"""The batched C replay (host_tools/sil/creplay.py) and its number formatter (fastfmt.h):
exact text, the same rows as the Python replay, refusals and bad lines as before."""
from __future__ import annotations

import csv
import math
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.sil.build import generate
from host_tools.sil import creplay
from host_tools.sil.creplay import Compiled, cache_key, compiled, formatter, replay_csv, run_pass
from host_tools.sil.run import replay, run_closed_loop
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load


@pytest.fixture(scope="module")
def dc_gen():
    return generate(load("dc_motor"))


@pytest.fixture(scope="module")
def fmt(dc_gen):
    return formatter(dc_gen, "double")


def _values():
    rng = np.random.default_rng(7)
    vals = list(rng.standard_normal(20000) * 10.0 ** rng.integers(-12, 12, 20000))
    vals += [float(np.float32(v)) for v in rng.uniform(-50, 50, 20000)]          # the float build's outputs
    vals += list(np.frombuffer(rng.integers(0, 2**63, 20000, dtype=np.int64).tobytes(), dtype=np.float64))
    # every power of two and its neighbours: below 2^k the gap between doubles halves, the case
    # a one-sided tolerance gets wrong (2^-24 once printed as ...062e-08, which is not 2^-24)
    vals += [2.0 ** k for k in range(-1000, 1001)] + [math.nextafter(2.0 ** k, 0) for k in range(-1000, 1001)]
    vals += [0.1, 0.2, 0.3, 0.1 + 0.2, 1 / 3, 2 / 3, 1e16, 9999999999999998.0, 1e-4, 9.999999999999999e-05, 1e-5,
             123456789012345680.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1.0, 3.5, -2.5e-07,
             0.001, 100.0, 1e22, 1e23, 4.35, 0.1 * 3, 2.0 ** -30, 2.0 ** 60, 255.0 / 12.0]
    return [float(v) for v in vals if math.isfinite(v)]


def test_formatter_round_trips_every_double_exactly(fmt):
    # mutations caught: the 0.49-ulp margin (0.98 half-ulp) raised to 1.2 half-ulp; the upper
    # half-gap used below a power of two (a shorter, wrong text is written)
    bad = [(v, fmt(v)) for v in _values() if float(fmt(v)) != v or struct.pack("<d", float(fmt(v))) != struct.pack("<d", v)]
    assert not bad, bad[:5]


@pytest.fixture(scope="module")
def fmt32(dc_gen):
    return formatter(dc_gen, "float")


def test_float32_formatter_is_numpys_shortest_text(fmt32):
    # mutation caught: the search continuing past the first failing digit count (a text that
    # reads back as another float), or the tolerance (1 - 1e-6) half-ulp raised to 1.2
    rng = np.random.default_rng(11)
    vals = np.concatenate([rng.standard_normal(20000).astype(np.float32) * np.float32(10.0) ** rng.integers(-30, 30, 20000).astype(np.float32),
                           np.frombuffer(rng.integers(0, 2**31, 20000, dtype=np.int32).tobytes(), dtype=np.float32),
                           np.array([2.0 ** k for k in range(-126, 128)], dtype=np.float32),
                           np.array([0.1, 3.5, 1e-4, 9.9999997e-05, 16777216.0, 3.4028235e38, 1.1754944e-38, 1e-45, 7.0,
                                     255.0 / 12.0, 0.3, 1e16, 1e17], dtype=np.float32)])
    vals = vals[np.isfinite(vals)]
    wrong = [(v, fmt32(float(v))) for v in vals if np.float32(float(fmt32(float(v)))) != v]
    assert not wrong, wrong[:5]
    # numpy's float32 str is the shortest round-trip text: ours is the same decimal (in repr's
    # layout, which switches to an exponent elsewhere) but for rare double-rounding misses
    # (a digit longer, still exact)
    same = sum(float(fmt32(float(v))) == float(str(v)) for v in vals)
    assert same / len(vals) > 0.99, same / len(vals)
    assert fmt32(0.1) == "0.1" and fmt32(3.5) == "3.5" and fmt32(float(np.float32(0.3))) == "0.3"


def test_formatter_is_reprs_text_on_most_values(fmt):
    vals = _values()
    same = sum(fmt(v) == repr(v) for v in vals)
    # repr's text where it has <= 16 digits and lies within 0.49 ulp: nearly always
    assert same / len(vals) > 0.97
    for v in (0.001, 3.5, 0.1 + 0.2, 1e16, 1e-05, 0.0001, -2.5e-07, 100.0, 1e22):
        assert fmt(v) == repr(v)
    assert fmt(float("nan")) == "nan" and fmt(float("inf")) == "inf" and fmt(-float("inf")) == "-inf"
    assert fmt(-0.0) == "-0.0" and fmt(0.0) == "0.0"


def _write_inputs(path, ts, rows, names):
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *names])
        for t, r in zip(ts, rows):
            w.writerow([repr(float(t)), *[repr(float(r[n])) for n in names]])


@pytest.mark.parametrize("real", ["float", "double"])
def test_batched_replay_equals_the_python_path(tmp_path, dc_gen, real):
    model = load("dc_motor")
    traj = run_closed_loop(model, seconds=1.5, controller="double", gen=dc_gen)
    rows = [dict(r) for r in traj.inputs]
    rows[700]["theta"] = float("nan")        # a refused step in the middle
    names = [i.name for i in dc_gen.program.inputs]
    inp = tmp_path / "in.csv"
    _write_inputs(inp, traj.t, rows, names)
    out = tmp_path / "out.csv"
    st = replay_csv(model, inp, out, real=real, gen=dc_gen)
    assert st.rows == len(rows) and st.nonfinite_rows == 1 and st.first_nonfinite == 700 and st.refused == 1
    outs, states, status = replay(dc_gen, rows, real, status=True)
    with out.open() as f:
        got = list(csv.DictReader(f))
    assert len(got) == len(rows)
    for name, arr in {**outs, **states}.items():
        col = np.array([float(g[name]) for g in got])
        if real == "float":   # the float build's values are float32s: their text reads back as them
            col, arr = col.astype(np.float32), np.asarray(arr, dtype=np.float32)
        np.testing.assert_array_equal(col, arr, err_msg=name)   # bit for bit: same step, exact text
    np.testing.assert_array_equal([int(g["status"]) for g in got], status)
    np.testing.assert_array_equal([float(g["t"]) for g in got], traj.t)


def test_bad_line_leaves_no_output_and_names_the_line(tmp_path, capsys):
    inp = tmp_path / "in.csv"
    inp.write_text("t,theta\n0,0.1\n0.001,0.2\n0.002,abc\n")
    out = tmp_path / "out.csv"
    assert main(["replay", "dc_motor", "--inputs", str(inp), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "line 4" in err and "--inputs" in err and "Fix" in err
    assert not out.exists() and not list(tmp_path.glob("out.csv.*"))


def test_short_line_is_a_bad_line(tmp_path, capsys):
    inp = tmp_path / "in.csv"
    inp.write_text("t,x,theta\n0,1,0.1\n0.001,2\n")
    assert main(["replay", "dc_motor", "--inputs", str(inp), "--out", str(tmp_path / "o.csv")]) == 2
    assert "line 3" in capsys.readouterr().err


# -- two threads: the same bytes as one ----------------------------------------------


@pytest.fixture(scope="module")
def long_inputs(tmp_path_factory, dc_gen):
    """200,000 rows of dc_motor's closed-loop inputs (49 blocks of the C pass), a NaN in the middle."""
    traj = run_closed_loop(load("dc_motor"), seconds=2.0, controller="double", gen=dc_gen)
    base = [r["theta"] for r in traj.inputs]
    path = tmp_path_factory.mktemp("long") / "in.csv"
    with path.open("w") as f:
        f.write("t,theta\n")
        for k in range(200_000):
            f.write(f"{k * 0.001!r},{'nan' if k == 123_457 else repr(base[k % len(base)])}\n")
    return path


@pytest.mark.parametrize("real", ["float", "double"])
def test_two_threads_write_the_bytes_one_thread_writes(tmp_path, dc_gen, long_inputs, real):
    # mutation caught: cr_work writing the next block before it is formatted
    # (`b->state == CR_FORMATTED` -> `b->state != CR_FREE`)
    comp = compiled(dc_gen, real)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    st1 = run_pass(comp, long_inputs, one, two_threads=False)
    st2 = run_pass(comp, long_inputs, two, two_threads=True)
    assert one.read_bytes() == two.read_bytes()
    assert st1 == st2 and st2.rows == 200_000 and st2.first_nonfinite == 123_457 and st2.refused == 1
    assert one.read_bytes().count(b"\n") == 200_001


def test_a_late_bad_line_stops_both_threads_and_leaves_nothing(tmp_path, dc_gen, long_inputs):
    # mutation caught: the reader not failing the run on a bad line (`rc = -1;` dropped: the
    # file is renamed into place)
    lines = long_inputs.read_text().splitlines(keepends=True)
    lines[150_001] = "150.0,1e-3x\n"
    inp = tmp_path / "bad.csv"
    inp.write_text("".join(lines))
    out = tmp_path / "out.csv"
    with pytest.raises(ModelError, match="line 150002 of .* is not numeric"):
        run_pass(compiled(dc_gen, "float"), inp, out)
    assert not out.exists() and not list(tmp_path.glob("out.csv.*"))


# -- the generation cache of `lnoc replay` -------------------------------------------


def test_only_shipped_examples_and_model_files_are_looked_up(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("")
    assert cache_key("dc_motor", 0, [], "float") != cache_key("dc_motor", 1, [], "float")
    assert cache_key("dc_motor", 0, [], "float") != cache_key("dc_motor", 0, ["law.T=0.01"], "float")
    assert cache_key("dc_motor", 0, [], "float") != cache_key("dc_motor", 0, [], "double")
    assert cache_key(str(f), 0, [], "float") != cache_key(f"{f}:other", 0, [], "float")
    assert cache_key("lnoc_codegen.examples.dc_motor:build", 0, [], "float") is None
    assert cache_key(str(tmp_path / "missing.py"), 0, [], "float") is None


def test_a_record_is_used_only_while_its_files_are_unchanged(tmp_path, monkeypatch):
    # mutation caught: _fingerprints not refusing a file changed after the process started
    # (the `st.st_mtime_ns >= start_ns` test removed), or _reused not re-hashing the files
    monkeypatch.chdir(tmp_path)
    so, data = tmp_path / "lib.so", tmp_path / "data.txt"
    so.write_bytes(b"x")
    with creplay._recording() as (read, written):
        data.write_text("1")
        data.read_text()
        (tmp_path / "other.txt").write_text("")
    assert data in map(Path, read) and Path(tmp_path / "other.txt") in map(Path, written)
    started = time.time_ns() - 10**9
    assert creplay._fingerprints([str(data)], started) is None     # written after the start
    old = time.time() - 3600
    os.utime(data, (old, old))
    files = creplay._fingerprints([str(data)], started)
    comp = Compiled(so, ["theta"], ["t", "u"], 4)
    creplay._write_record("k", comp, files)
    assert creplay._reused("k") == comp
    data.write_text("2")
    os.utime(data, (old, old))                          # same size and time, other bytes
    assert creplay._reused("k") is None


MODEL = """from lnoc_codegen.examples.dc_motor_thesis import build as _base
from lnoc_codegen.loader import apply_sets
import helper


def build(seed=0, **overrides):
    return apply_sets(_base(seed=seed, **overrides), helper.SETS + {sets!r})
"""


def _lnoc_replay(cwd):
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "replay", "m.py", "--inputs", "in.csv",
                           "--out", "out.csv"], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return (cwd / "out.csv").read_bytes(), "the earlier generation" in proc.stderr


def _write_past(path, text):
    path.write_text(text)
    old = time.time() - 60                              # before the next process starts
    os.utime(path, (old, old))


def test_replay_reuses_a_generation_until_the_model_or_its_helper_changes(tmp_path):
    # mutation caught: _reused not checking the recorded files (the `any(_fingerprint(...) != digest ...)`
    # test replaced by False: the edited model's old generation is reused)
    _write_past(tmp_path / "m.py", MODEL.format(sets=[]))
    _write_past(tmp_path / "helper.py", "SETS = []\n")
    (tmp_path / "in.csv").write_text("t,theta\n" + "".join(f"{k * 0.001!r},{0.01 * k!r}\n" for k in range(300)))
    first, reused = _lnoc_replay(tmp_path)
    assert not reused
    again, reused = _lnoc_replay(tmp_path)
    assert reused and again == first
    _write_past(tmp_path / "m.py", MODEL.format(sets=["law.T=0.01"]))
    edited, reused = _lnoc_replay(tmp_path)
    assert not reused and edited != first
    _write_past(tmp_path / "helper.py", "SETS = ['aux.K1=[4, 5]']\n")
    helped, reused = _lnoc_replay(tmp_path)
    assert not reused and helped not in (first, edited)
    _write_past(tmp_path / "m.py", MODEL.format(sets=[]))
    _write_past(tmp_path / "helper.py", "SETS = []\n")
    back, _ = _lnoc_replay(tmp_path)
    assert back == first
