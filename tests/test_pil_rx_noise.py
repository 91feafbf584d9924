"""Random bytes on the board's receive line at its full rate (`lnoc pil --rx-noise`, docs/tuning.md):
the unmodified firmware of dc_motor_thesis with two tunables, in simavr, gets 20 pseudo-random bytes and a
0x00 over and over, a byte every line-byte time, for the whole run.  The issue's probe (the same
pattern every 2 ms) corrupted the firmware's static RAM through params.c's 8-bit COBS bound: a
latched non-finite fault, lost telemetry, garbage counters.  Here: no fault, no overrun, every
telemetry frame sent, and every delimited frame the line carried refused and counted by reason
(none applied).  The documented run is 30 s; this one is 3 s."""
from __future__ import annotations

import numpy as np
import pytest

from host_tools.cli import main

TUNABLE = {"law.T": (0.001, 0.05), "saturation": (1.0, 12.0)}
SECONDS, PERIOD_MS = 3.0, 20


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    from host_tools.pil import build, run
    from lnoc_codegen.loader import load

    wd = tmp_path_factory.mktemp("rx_noise")
    # frames every 20 ms, as tests/test_pil_tune.py: the 65-byte frame of a controller with tunables
    # does not fit every 10 ms beside a step that holds the UART for half the period
    # (dc_motor_thesis: the shipped dc_motor's learning step, ~12,600 cycles, with a parameter poll
    # in every period without a frame and the receive interrupt at the line's full rate overran
    # 747 times in 3 s; lnoc check refuses it with tunables at 1 ms)
    fw = build.build_firmware(load("dc_motor_thesis", tunable=TUNABLE), build_dir=wd / "fw",
                              telemetry_period_ms=PERIOD_MS)
    noise = run.RxNoise(0.02, SECONDS - 0.02, 20, seed=7)
    r = run.run_pil(fw.example, SECONDS, fw=fw, rx_noise=noise, workdir=wd)
    return r, run.rx_noise_summary(r, noise), fw


@pytest.mark.slow
def test_the_line_runs_at_its_full_rate_and_every_frame_is_accounted_for(noisy):
    r, n, fw = noisy
    from host_tools.pil import build

    rate = build.F_CPU / build.byte_cycles(fw.baud)           # 10,417 B/s at 115200 (simavr's 11-bit bytes)
    assert abs(n["bytes"] - rate * (n["t1"] - n["t0"])) <= 2
    assert n["receiver_fifo_full"] == 0                        # simavr's 64-byte FIFO never overflowed
    # 21-byte cycles, plus the random bytes that happen to be 0x00 (1 in 256): a frame each
    assert 0.95 * n["bytes"] / 21 < n["frames"] < 1.15 * n["bytes"] / 21
    assert n["unaccounted"] == 0 and n["applied"] == 0 and n["refused_total"] == n["frames"]
    assert n["refused"]["overflow"] == 0                       # the ring kept up: no byte lost
    assert n["refused"]["frame"] > 0.9 * n["frames"]           # mostly broken COBS or short


@pytest.mark.slow
def test_no_fault_no_overrun_and_every_telemetry_frame_sent(noisy):
    r, n, fw = noisy
    f = r.frames
    assert r.stats["overruns"] == 0 and r.stats["overrun_run_max"] == 0 and r.stats["faults"] == []
    assert r.stats["busy_max"] < r.stats["period_cycles"]
    assert len(f) == round(SECONDS * 1000 / PERIOD_MS) and f.lost == 0 and f.dropped[-1] == 0
    assert n["telemetry_lost"] == 0
    # the telemetry's own counters are the firmware's, and its controller ran on unchanged
    assert int(f.cols["param_rev"].max()) == 0
    got = {k[len("param_rej_"):]: int(v[-1]) for k, v in f.cols.items() if k.startswith("param_rej_")}
    assert all(got[k] <= n["refused"][k] for k in got) and sum(got.values()) > 0.95 * n["refused_total"]
    assert np.all(np.isfinite(f.u)) and r.stats["steps"] >= SECONDS * 1000 - 2


def test_a_model_without_tunables_is_refused_in_one_line(capsys):
    assert main(["pil", "dc_motor", "--rx-noise", "1", "--seconds", "1", "--no-sil"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--rx-noise" in err and "no tunable parameters" in err
