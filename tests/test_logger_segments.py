"""Restarts and wraps (issue 11, "Restarts corrupt the report"): seq or tick going back starts a
new segment (the CSV's `segment` column, the report's per-segment measures), never a count of
dropped frames; the 16-bit sequence wrap is neither; time going back never corrupts J or the
duration, and rows in reverse order are refused (they were reported as 0 s)."""
from __future__ import annotations

import csv
import math
import os
import threading
import time

import numpy as np
import pytest

from host_tools.logger import log_run, replay
from host_tools.logger.sim_device import PacedDevice, synthetic_frame, wait_read
from host_tools.report import find_segments, load_run, measures, report
from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import StreamDecoder, dc_motor_schema, encode_frame
from lnoc_codegen.telemetry.decoder import classify_step

SCHEMA = dc_motor_schema()


def rows_of(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def frames_bytes(pairs):
    """Frames for (seq, tick) pairs, e = 0.05 sin(2 pi t) (synthetic_frame)."""
    return b"".join(synthetic_frame(SCHEMA, seq, tick) for seq, tick in pairs)


@pytest.mark.parametrize("last, seq, last_tick, tick, want", [
    (39_999, 40_000, 399_990, 400_000, ("next", 0)),
    (40_000, 0, 400_000, 0, ("restart", 0)),            # restart after seq 40,000 (tick back)
    (40_000, 0, None, None, ("restart", 0)),            # ... and without a tick: seq back by more than a wrap
    (65_535, 0, 655_350, 655_360, ("next", 0)),         # the 16-bit wrap
    (65_533, 2, 655_330, 655_380, ("gap", 4)),          # a wrap with 4 frames lost
    (65_533, 2, None, None, ("gap", 4)),
    (65_535, 0, 655_350, 0, ("restart", 0)),            # restart exactly at the wrap: the tick says so
    (100, 2, None, None, ("restart", 0)),
    (3, 3, 30, 30, ("duplicate", 0)),
    (4, 100, None, None, ("gap", 95)),
    (7, 8, 2**32 - 5, 5, ("tick_wrap", 0)),             # 49.7 days at 1 kHz: same boot, new segment
    (7, 10, 2**32 - 50, 5, ("tick_wrap", 2)),
])
def test_classify_step(last, seq, last_tick, tick, want):
    assert classify_step(last, seq, last_tick, tick) == want


def test_restart_after_seq_40000_live_over_a_pty_two_segments_no_drops(tmp_path):
    """A device at seq 39,950 restarts after 60 frames (seq and tick from 0): logged live through
    pyserial over a pty, the CSV has two segments and the report counts no dropped frame."""
    dev = PacedDevice(SCHEMA, rate_hz=500.0, frames=140, seq0=39_950, restart_after=60)
    out = tmp_path / "restart.csv"

    def go():
        time.sleep(0.3)
        dev.start()
        dev._thread.join()
        # a pty loses what is unread when its master closes: close once the logger has read it
        # all (a fixed 0.2 s lost frames on a machine with both cores busy)
        wait_read(dev.slave)
        os.close(dev.master)
    threading.Thread(target=go, daemon=True).start()
    s = log_run(dev.port, out, seconds=30, schema=SCHEMA)
    os.close(dev.slave)
    assert s.frames == 140 and s.stop_reason == "device_gone"
    st = s.stats
    assert st["dropped_frames"] == 0 and st["seq_gaps"] == 0 and st["seq_resets"] == 1 and st["segments"] == 2
    rows = rows_of(out)
    assert rows[0][:3] == ["t [s]", "seq [1]", "segment [1]"]
    assert [int(r[2]) for r in rows[1:]] == [0] * 60 + [1] * 80
    assert [int(r[1]) for r in rows[1:61]] == list(range(39_950, 40_010))
    m = report([out])["runs"][0]["measures"]
    assert m["segments"] == 2 and m["restarts"] == 1 and m["log_dropped_frames"] == 0
    seg = m["segment_measures"]
    assert [x["samples"] for x in seg] == [60, 80] and [x["cause"] for x in seg] == ["start", "restart"]
    assert seg[0]["t_start"] == pytest.approx(399.5) and seg[1]["t_start"] == 0.0
    assert m["duration_s"] == pytest.approx(59 * 0.01 + 79 * 0.01)   # the two segments' durations, not 400 s back
    # the same report from a CSV without the segment column (derived by the same rules)
    bare = tmp_path / "bare.csv"
    bare.write_text("\n".join(",".join(r[:2] + r[3:]) for r in rows) + "\n")
    m2 = report([bare])["runs"][0]["measures"]
    assert (m2["segments"], m2["restarts"], m2["log_dropped_frames"], m2["J_mean"]) == \
        (2, 1, 0, pytest.approx(m["J_mean"], rel=1e-12))


def test_sequence_wrap_is_one_segment_and_no_drop(tmp_path):
    pairs = [((65_500 + k) & 0xFFFF, 10 * (65_500 + k)) for k in range(100)]      # 65500 .. 65535, 0 .. 63
    (tmp_path / "w.bin").write_bytes(frames_bytes(pairs))
    s = replay(tmp_path / "w.bin", tmp_path / "w.csv", SCHEMA)
    assert s.frames == 100 and s.stats["dropped_frames"] == 0 and s.stats["seq_resets"] == 0
    assert s.stats["segments"] == 1
    assert {r[2] for r in rows_of(tmp_path / "w.csv")[1:]} == {"0"}
    m = report([tmp_path / "w.csv"])["runs"][0]["measures"]
    assert m["segments"] == 1 and m["log_dropped_frames"] == 0 and m["duration_s"] == pytest.approx(0.99)
    # a wrap with frames lost across it: counted, still one segment
    lossy = [p for p in pairs if p[0] not in (65_534, 65_535, 0)]
    (tmp_path / "l.bin").write_bytes(frames_bytes(lossy))
    s = replay(tmp_path / "l.bin", tmp_path / "l.csv", SCHEMA)
    assert s.stats["dropped_frames"] == 3 and s.stats["seq_gaps"] == 1 and s.stats["segments"] == 1
    m = report([tmp_path / "l.csv"])["runs"][0]["measures"]
    assert m["segments"] == 1 and m["log_dropped_frames"] == 3


def test_tick_wrap_is_a_new_segment_but_not_a_restart():
    start = 2**32 - 10 * 30
    pairs = [(k, (start + 10 * k) & 0xFFFFFFFF) for k in range(60)]
    dec = StreamDecoder(SCHEMA)
    dec.feed(frames_bytes(pairs))
    st = dec.stats
    assert (st.frames, st.segments, st.seq_resets, st.dropped_frames) == (60, 2, 0, 0)


def sine_csv(path, n=801, dt=0.01, restart_at=None, reverse=False):
    """e = sin(2 pi t) on t = k dt, logged with seq/tick; `restart_at`: the device restarts there
    (seq, tick and t from 0 again)."""
    s = dc_motor_schema()
    frames = []
    for k in range(n):
        j = k if restart_at is None or k < restart_at else k - restart_at
        raw = {f.name: 0 for f in s.fields}
        t = j * dt
        raw.update(tick=round(t * 1000), theta=0.0, theta_d=math.sin(2 * math.pi * t), u=1.0)
        frames.append(encode_frame(s, j, raw))
    if reverse:
        frames = frames[::-1]
    path.with_suffix(".bin").write_bytes(b"".join(frames))
    replay(path.with_suffix(".bin"), path, s)
    return path


def test_time_going_back_does_not_corrupt_J_or_the_duration(tmp_path):
    one = measures(load_run(sine_csv(tmp_path / "one.csv", n=401)))
    # the same 4 s twice: the device restarted at row 401
    two = measures(load_run(sine_csv(tmp_path / "two.csv", n=802, restart_at=401)))
    assert one["segments"] == 1 and two["segments"] == 2 and two["restarts"] == 1
    assert two["J_mean"] == pytest.approx(one["J_mean"], rel=1e-12)
    assert two["duration_s"] == pytest.approx(2 * one["duration_s"]) == pytest.approx(8.0)
    assert two["log_dropped_frames"] == 0 and two["sample_period_s"] == pytest.approx(0.01)
    # J of (3.3) with T = 1 ms on a 10 ms log: Q e^2 T, mean Q T / 2 = 0.5 for e = sin
    assert one["J_mean"] == pytest.approx(0.5, rel=3e-3)
    # rows in reverse order: once reported as 401 stretches of time and a duration of 0 s (a wrong
    # number with exit 0); now refused: seq goes back 144 times to a value no restart starts from (399 .. 256)
    rev = load_run(sine_csv(tmp_path / "rev.csv", n=401, reverse=True))
    with pytest.raises(ModelError, match=r"rows are not in the order they were logged: 144 times seq goes back"):
        measures(rev)
    from host_tools.report import performance_index_segments
    J, _ = performance_index_segments(rev)              # J segment by segment is still never negative
    assert (J >= 0).all()


def test_counters_since_boot_add_up_over_restarts():
    t = np.concatenate([np.arange(5) * 0.01, np.arange(4) * 0.01])
    seq = np.concatenate([np.arange(5), np.arange(4)]).astype(float)
    seg = find_segments(t, seq, (t * 1000).round())
    assert list(seg.start) == [0, 5] and seg.cause == ["start", "restart"] and seg.dropped.sum() == 0
    from host_tools.report.load import Run
    cols = {"t": t, "seq": seq, "theta": np.zeros(9), "theta_d": np.ones(9) * 0.1,
            "overruns": np.array([0, 1, 1, 2, 3, 0, 0, 4, 4], dtype=float)}
    m = measures(Run("r", "r.csv", t, cols, {}))
    assert m["overruns"] == 3 + 4 and m["segments"] == 2


def test_report_table_shows_segments_only_when_there_are_several(tmp_path, capsys):
    from host_tools.cli import main

    a = sine_csv(tmp_path / "a.csv", n=101)
    b = sine_csv(tmp_path / "b.csv", n=202, restart_at=101)
    assert main(["report", str(a)]) == 0
    assert "segments" not in capsys.readouterr().out
    assert main(["report", str(a), str(b), "--plot", str(tmp_path / "ab.png")]) == 0
    out = capsys.readouterr().out
    row = [ln for ln in out.splitlines() if ln.startswith("segments (restarts)")][0]
    assert row.split()[-4:] == ["1", "(0)", "2", "(1)"]
    assert (tmp_path / "ab.png").stat().st_size > 10_000


def test_logger_csvs_joined_by_hand_are_still_split_where_time_goes_back(tmp_path):
    """Two logger CSVs (each all segment 0) pasted one after the other, and one in reverse order."""
    one = sine_csv(tmp_path / "one.csv", n=401)
    lines = one.read_text().splitlines()
    (tmp_path / "twice.csv").write_text("\n".join([lines[0]] + lines[1:] + lines[1:]) + "\n")
    (tmp_path / "rev.csv").write_text("\n".join([lines[0]] + lines[1:][::-1]) + "\n")
    m1 = measures(load_run(one))
    m2 = measures(load_run(tmp_path / "twice.csv"))
    assert (m2["segments"], m2["restarts"], m2["log_dropped_frames"]) == (2, 1, 0)
    assert m2["J_mean"] == pytest.approx(m1["J_mean"], rel=1e-12) and m2["duration_s"] == pytest.approx(8.0)
    with pytest.raises(ModelError, match="not in the order they were logged"):      # was: duration 0.0 s
        measures(load_run(tmp_path / "rev.csv"))
