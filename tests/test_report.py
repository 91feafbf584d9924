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
