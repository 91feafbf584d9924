"""lnoc report on synthetic logs with known answers."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from host_tools.report import load_run, measures, performance_index, report
from host_tools.cli import main

HEADER = ("t [s],seq [1],tick [ticks],theta [rad],theta_d [rad],omega_e [rad/s],u [V],W1_0_0 [1],cycles_last [cycles],"
          "cycles_max [cycles],overruns [1],dropped_frames [1],"
          "flags [bits:saturated|fault_nonfinite|watchdog_reset|motor_enabled|encoder_fault]")


def write_run(path, n=801, dt=0.01, amp=1.0, skip=()):
    """e = theta_d - theta = amp sin(2 pi t) over 8 s; u saturated on 10 % of the samples, the
    saturated flag on another 5 %; a non-finite fault latched from t = 5 s; 3 overruns."""
    rows = [HEADER]
    for k in range(n):
        if k in skip:
            continue
        t = k * dt
        theta_d = 2 * math.sin(4 * math.pi * t) + 1
        e = amp * math.sin(2 * math.pi * t)
        u = 7.0 if k % 10 == 0 else (-7.0 if k % 20 == 5 else 1.0)
        flags = 8 | (1 if k % 20 == 15 else 0) | (2 if k >= 500 else 0)
        overruns = min(k // 200, 3)
        rows.append(f"{t!r},{k % 65536},{10 * k},{theta_d - e!r},{theta_d!r},0.5,{u},{0.1 * k},3000,4100,"
                    f"{overruns},0,{flags}")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_table_measures_of_a_sine_error(tmp_path):
    m = measures(load_run(write_run(tmp_path / "sine.csv")))
    assert m["samples"] == 801 and m["duration_s"] == pytest.approx(8.0)
    assert m["mean_abs_error"] == pytest.approx(2 / math.pi, abs=2e-3)
    assert m["mean_error"] == pytest.approx(0.0, abs=1e-9)
    assert m["std_error"] == pytest.approx(1 / math.sqrt(2), abs=2e-3)
    assert m["max_abs_error"] == pytest.approx(1.0, abs=1e-3)
    assert m["min_abs_error"] == pytest.approx(0.0, abs=1e-9)
    # 80 + 40 samples at |u| = 7 (k % 10 == 0 or k % 20 == 5), 40 more with only the flag
    assert m["saturation_fraction"] == pytest.approx((81 + 40 + 40) / 801)
    assert m["overruns"] == 3 and m["log_dropped_frames"] == 0
    assert m["faults"]["fault_nonfinite"] == {"samples": 301, "first_t": pytest.approx(5.0)}
    assert m["faults"]["watchdog_reset"]["samples"] == 0


def brute_J(t, e, T, Q):
    dt = np.append(np.diff(t), np.median(np.diff(t)))
    out = np.zeros(len(t))
    for k in range(len(t)):
        for j in range(k, len(t)):
            if t[j] >= t[k] + T:
                break
            out[k] += Q * e[j] ** 2 * min(dt[j], t[k] + T - t[j])
    return out


@pytest.mark.parametrize("T", [0.001, 0.05, 0.3333])
def test_performance_index_matches_brute_force_and_the_integral(T):
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.005, 0.015, 400))     # non-uniform: frames lost
    e = np.sin(2 * np.pi * t)
    J = performance_index(t, e, T, 1000.0)
    np.testing.assert_allclose(J, brute_J(t, e, T, 1000.0), rtol=1e-12, atol=1e-12)


def test_J_short_window_is_Q_e2_T():
    t = np.arange(0, 8, 0.01)
    e = np.sin(2 * np.pi * t)
    np.testing.assert_allclose(performance_index(t, e, 0.001, 1000.0), 1000 * e ** 2 * 0.001, rtol=1e-12)


def test_J_long_window_approaches_the_integral():
    t = np.arange(0, 2, 1e-4)
    e = np.ones_like(t) * 0.5
    J = performance_index(t, e, 0.1, 1000.0)
    assert J[0] == pytest.approx(1000 * 0.25 * 0.1, rel=1e-9)


def test_gaps_in_the_log_are_counted(tmp_path):
    m = measures(load_run(write_run(tmp_path / "gaps.csv", skip={10, 11, 12, 300})))
    assert m["log_dropped_frames"] == 4


def test_compare_two_runs_side_by_side_with_plot(tmp_path, capsys):
    a = write_run(tmp_path / "lnoc.csv")
    b = write_run(tmp_path / "pid.csv", amp=2.0)
    png = tmp_path / "cmp.png"
    assert main(["report", str(a), str(b), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0]
    assert "lnoc" in header and "pid" in header
    row = [line for line in out.splitlines() if line.startswith("average |e|")][0]
    got = [float(x) for x in row.split()[-2:]]
    assert got == pytest.approx([2 / math.pi, 4 / math.pi], abs=4e-3)   # 100 samples per period
    assert "signed" in out and "ddof = 0" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_json_and_options(tmp_path, capsys):
    a = write_run(tmp_path / "a.csv")
    assert main(["report", str(a), "--json", "--T", "0.05", "--Q", "10"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["T"] == 0.05 and r["Q"] == 10 and "mean_abs_error" in r["conventions"]
    m = r["runs"][0]["measures"]
    assert m["J_max"] == pytest.approx(10 * 0.05, rel=0.05)   # e^2 <= 1 over a 0.05 s window


def test_report_bad_input_names_the_column(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],theta [rad]\n0,1\n")
    assert main(["report", str(bad)]) == 2
    assert "columns: no output and reference pair" in capsys.readouterr().err
    empty = tmp_path / "empty.csv"
    empty.write_text(HEADER + "\n")
    assert main(["report", str(empty)]) == 2
    assert "no data rows" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["report", str(bad), "--T", "0"])


def test_same_report_on_a_logger_csv(tmp_path):
    """A CSV written by the logger (no t rounding surprises, bits from the header)."""
    from host_tools.logger import replay
    from lnoc_codegen.telemetry import FLAG_BITS, dc_motor_schema, encode_frame

    s = dc_motor_schema()
    nonfinite = 1 << FLAG_BITS.index("fault_nonfinite")      # the firmware's bit (bit 2 since the one source)
    frames = []
    for k in range(100):
        raw = {f.name: 0 for f in s.fields}
        raw.update(tick=10 * k, theta=0.0, theta_d=0.5, u=7.0 if k < 25 else 0.0, flags=nonfinite if k == 99 else 0)
        frames.append(encode_frame(s, k, raw))
    (tmp_path / "r.bin").write_bytes(b"".join(frames))
    replay(tmp_path / "r.bin", tmp_path / "r.csv", s)
    r = report([tmp_path / "r.csv"])
    m = r["runs"][0]["measures"]
    assert m["mean_abs_error"] == pytest.approx(0.5) and m["saturation_fraction"] == pytest.approx(0.25)
    assert m["faults"]["fault_nonfinite"]["samples"] == 1 and m["sample_period_s"] == pytest.approx(0.01)


# --- logs whose numbers cannot be right: refused in one line, or a named warning with the count ----
def _rows(n=400, dt=0.01):
    """seq, t and e = 0.012 sin(2 pi t): a 3.99 s log of 400 rows at 100 Hz."""
    return [[repr(round(k * dt, 9)), str(k), repr(0.5 - 0.012 * math.sin(2 * math.pi * k * dt)), "0.5", "1.0", "8000",
             "1"] for k in range(n)]


LOG = "t [s],seq [1],theta [rad],theta_d [rad],u [V],cycles_max [cycles],flags [bits:running|saturated|fault_nonfinite]"


def _write(path, rows, header=LOG):
    path.write_text(header + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    return path


def _refused(capsys, path, *words):
    code = main(["report", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)


def test_a_duplicate_column_is_refused(tmp_path, capsys):
    # before: the last `theta` silently won: mean |e| 0.2 instead of 0.0076
    rows = [r[:4] + ["0.3"] + r[5:] for r in _rows()]
    _refused(capsys, _write(tmp_path / "dup.csv", rows, LOG.replace("u [V]", "theta [rad]")),
             "column 'theta'", "appears twice (columns 3 and 5)")


def test_a_time_that_does_not_advance_or_goes_back_is_refused(tmp_path, capsys):
    _refused(capsys, _write(tmp_path / "c.csv", [["1.0"] + r[1:] for r in _rows()]),   # before: J and duration 0
             "column t", "every one of its 400 rows has t = 1 s")
    back = _rows()
    for r in back[250:]:
        r[0] = repr(round(float(r[0]) - 1.5, 9))                  # before: duration 2.49 s instead of 3.99 s
    _refused(capsys, _write(tmp_path / "b.csv", back), "goes back at line 252 (from 2.49 to 1 s) while seq goes on")
    nan_t = _rows()
    nan_t[7][0] = "nan"
    _refused(capsys, _write(tmp_path / "n.csv", nan_t), "line 9, column t", "is not a finite number")


def test_shuffled_rows_are_refused(tmp_path, capsys):
    import random

    rows = _rows()
    random.Random(3).shuffle(rows)                                 # before: 26,846 frames "missing" of 400
    _refused(capsys, _write(tmp_path / "s.csv", rows), "the rows are not in the order they were logged")


def test_values_that_are_not_finite_are_counted_and_named(tmp_path, capsys):
    rows = _rows()
    rows[100][4], rows[101][4] = "inf", "-inf"                     # before: "0 non-finite samples"
    rows[10][6] = "nan"                                            # before: counted as "no fault"
    rows[5][5] = "inf"                                             # before: an OverflowError traceback
    assert main(["report", str(_write(tmp_path / "x.csv", rows)), "--json"]) == 0
    cap = capsys.readouterr()
    m = json.loads(cap.out)["runs"][0]["measures"]
    assert m["nonfinite_samples"] == 4 and m["nonfinite_by_column"] == {"u": 2, "cycles_max": 1, "flags": 1}
    assert m["max_abs_u"] == 1.0 and m["cycles_max"] == 8000
    assert m["faults"]["fault_nonfinite"] == {"samples": 0, "first_t": None, "unknown": 1}
    assert m["mean_abs_error"] == pytest.approx(0.012 * 2 / math.pi, rel=1e-3)      # e itself is finite
    text = "\n".join(m["warnings"])
    assert "u: 2 samples are not finite" in text and "flags: 1 samples" in text and "cycles_max: 1 samples" in text
    assert "lnoc report: warning: x: u: 2 samples are not finite" in cap.err
    assert main(["report", str(tmp_path / "x.csv")]) == 0
    out = capsys.readouterr().out
    assert "0 (1 unknown)" in out and "warning: x: flags: 1 samples" in out


def test_plot_paths_are_checked_before_the_log_is_read(tmp_path, capsys):
    log = _write(tmp_path / "r.csv", _rows())
    for plot, words in ((tmp_path / "x.txt", "does not end in .png"), (tmp_path, "is a directory"),
                        (tmp_path / "no" / "x.png", "does not exist")):
        code = main(["report", str(log), "--plot", str(plot)])      # before: a matplotlib traceback; DIR.png
        err = capsys.readouterr().err.strip()
        assert code == 2 and "--plot" in err and words in err and len(err.splitlines()) == 1, err
    assert not list(tmp_path.glob("*.png"))


def test_damaged_lines_name_the_line(tmp_path, capsys):
    rows = _rows(20)
    text = LOG + "\n" + "\n".join(",".join(r) for r in rows) + "\n"
    lines = text.splitlines()
    (tmp_path / "short.csv").write_text("\n".join(lines[:5] + [lines[5][:20]] + lines[6:]) + "\n")
    _refused(capsys, tmp_path / "short.csv", "line 6", "cells, the header 7")
    (tmp_path / "nul.csv").write_text("\n".join(lines[:3] + [lines[3].replace("0.5,1.0", "0.5\x00,1.0")] + lines[4:]))
    _refused(capsys, tmp_path / "nul.csv", "line 4", "NUL byte")
    (tmp_path / "word.csv").write_text("\n".join(lines[:8] + [lines[8].replace(",1.0,", ",abc,")] + lines[9:]))
    _refused(capsys, tmp_path / "word.csv", "line 9, column u", "'abc' is not a number")
    # a last line cut short (a logger stopped while writing it) is left out, not refused
    (tmp_path / "cut.csv").write_text(text + lines[-1][:15])
    assert main(["report", str(tmp_path / "cut.csv"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"][0]["measures"]["samples"] == 20


def test_streaming_measures_equal_the_whole_log_in_memory(tmp_path, monkeypatch):
    """The measures of a log read 300 bytes at a time (every block boundary inside segments,
    revisions and J windows) equal those of the whole log in memory, to 1e-12: restarts, a gap,
    e that is not finite, a parameter revision, the saturated flag, faults."""
    from host_tools.report import load as load_mod
    from host_tools.report import measures_of_file

    head = LOG.replace("flags [", "param_rev [1],overruns [1],flags [")
    rows = []
    for k in range(900):
        j = k if k < 500 else k - 500                              # a restart at row 500
        if k in (120, 121, 122):
            continue                                               # three frames lost
        t = j * 0.01
        e = math.sin(2 * math.pi * t) * (0.2 if k < 300 else 0.05)
        theta = "nan" if k in (40, 41, 613) else repr(0.5 - e)
        flags = 1 | (2 if k % 17 == 0 else 0) | (4 if k >= 700 else 0)
        rows.append([repr(round(t, 9)), str(j), theta, "0.5", repr(7.0 if k % 11 == 0 else 1.0), "8000",
                     "0" if k < 300 else ("1" if k < 800 else "2"), str(min(j // 100, 3)), str(flags)])
    path = _write(tmp_path / "mixed.csv", rows, head)
    T, Q = 0.035, 100.0
    whole = measures(load_run(path), T=T, Q=Q)
    monkeypatch.setattr(load_mod, "BLOCK_BYTES", 300)
    streamed = measures_of_file(path, T=T, Q=Q)
    assert whole["segments"] == streamed["segments"] == 2 and whole["log_dropped_frames"] == 3
    assert whole["nonfinite_samples"] == 3 and len(whole["revisions"]) == 3 and whole["overruns"] == 3 + 3

    def same(a, b, where="m"):
        if isinstance(a, dict):
            assert set(a) == set(b), where
            for k in a:
                same(a[k], b[k], f"{where}.{k}")
        elif isinstance(a, list):
            assert len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b)):
                same(x, y, f"{where}[{i}]")
        elif isinstance(a, float) and not (math.isnan(a) and math.isnan(b)):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-15), where
        elif not isinstance(a, float):
            assert a == b, where
    streamed["signals"].pop("y_unit"), streamed["signals"].pop("u_unit")
    whole["signals"].pop("y_unit"), whole["signals"].pop("u_unit")
    same(whole, streamed)
    # and J is (3.3) of each segment's finite rows, as performance_index computes it over the arrays
    run = load_run(path)
    from host_tools.report import performance_index_segments
    J, _ = performance_index_segments(run, T, Q)
    assert streamed["J_mean"] == pytest.approx(float(np.mean(J)), rel=1e-12)
    assert streamed["J_max"] == pytest.approx(float(np.max(J)), rel=1e-12)
    assert streamed["J_final"] == pytest.approx(float(J[-1]), rel=1e-12)
