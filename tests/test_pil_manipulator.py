"""The PIL of a chapter-6 manipulator (issue 12: "each example fits the UNO at >= 100 Hz in PIL"):
the example's generated step on one simulated ATmega328P, in closed loop with the true arm the
harness simulates, its frames carrying the program's inputs and outputs (docs/network-pil.md,
"The manipulator board").

Real avr-gcc and simavr; one example (puma_d6_wear: its true d6 changes with time, so the
harness's sensors must follow the plant time) for 1.5 s; fixed seed."""
from __future__ import annotations

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.pil import build as pil_build
from host_tools.pil.network import build as net_build
from host_tools.pil.network import manipulator
from host_tools.pil.network import run as net_run
from host_tools.sil.projection import TrueArm
from lnoc_codegen.loader import load

pytestmark = pytest.mark.slow

EXAMPLE, SECONDS, SEED = "puma_d6_wear", 1.5, 0
WINDOW = 0.5   # s: the tracking error is the max over the run's last 0.5 s (the example's 2 s is all of it)


@pytest.fixture(scope="module")
def model():
    return load(EXAMPLE, seed=SEED)


@pytest.fixture(scope="module")
def built(model, tmp_path_factory):
    return net_build.build(model, tmp_path_factory.mktemp("arm"))


@pytest.fixture(scope="module")
def run(model, built):
    return net_run.run(model, SECONDS, nb=built)


@pytest.fixture(scope="module")
def summary(model, run, built):
    sil = manipulator.sil_comparison(model, run, built.gen_dir.parent, window=WINDOW)
    return manipulator.summarise(model, run, sil, window=WINDOW)


def test_the_board_keeps_100_hz_and_fits_the_uno(run, built):
    st, period = run.stats[0], built.schedule["period_cycles"]
    assert period == 160_000 and st["period_cycles"] == period
    ticks = int((SECONDS * pil_build.F_CPU - run.hub[0]["start_cycle"]) // period)
    assert st["overruns"] == 0 and abs(st["steps"] - ticks) <= 1
    assert st["control_steps"] == st["steps"]   # no neighbours: the controller runs from tick 0
    # the step is ~100,000 cycles: counted past Timer1's 16 bits, and inside the period
    assert 70_000 < st["cycles_min"] <= st["cycles_sum"] / st["control_steps"] <= st["cycles_max"] < period
    assert st["cycles_max"] <= st["busy_max"] < period
    assert st["bad_status"] == 0
    assert run.sizes[0]["flash_bytes"] > 10_000 and not pil_build.check_budgets(run.sizes[0])


def test_frame_counts_equal_the_periods(run):
    st, hub = run.stats[0], run.hub[0]
    assert st["frames_sent"] == st["steps"]
    assert st["frames_sent"] - 1 <= hub["tx_good"] <= st["frames_sent"]   # the last may still be on the line
    assert hub["tx_bad"] == hub["tx_overlong"] == hub["tx_backlog"] == hub["queue_full"] == 0
    assert st["sensor_ok"] == st["steps"] and st["sensor_stale"] == 0 and hub["sensor_late"] == 0
    assert st["rx_bad"] == st["rx_foreign"] == 0 and st["rx_ok"] == [] and st["age_n"] == 0
    assert len(run.y) >= st["steps"] - 1


def test_frames_carry_the_programs_inputs_and_outputs(model, built):
    # sensor frame: theta (6) and r (3); the board's frame: those, u (6) and r_d (3), as f32
    assert built.plant.n_in == built.plant.n_out == model.n + 3
    assert built.schedule["sensor_frame_bytes"] == 4 + 4 * 9 + 2 + 2
    assert built.schedule["agent_frame_bytes"] == 4 + 4 * 18 + 2 + 2
    assert built.boards[0].outputs == [f"u_{i}" for i in range(6)] + [f"ref0_{i}" for i in range(3)]


def test_the_harness_senses_the_true_arm_at_the_plant_time(model, run):
    # r in each sensor frame is f_true(theta, t) with the wearing d6(t) at the sampling instant
    arm, h = TrueArm(model), float(model.h)
    for k in (0, len(run.y) // 2, len(run.y) - 1):
        theta, t = run.y[k, 0, :6], k * h + run.sampled[k, 0]
        np.testing.assert_allclose(run.y[k, 0, 6:], arm(theta, t), rtol=0, atol=1e-12)
    # sampled before the tick (lead, 1.07 ms); u applied after the step and its frame (~8 ms), within h
    assert np.all((-1.2e-3 < run.sampled) & (run.sampled < -1.0e-3))
    assert np.all((5e-3 < run.applied) & (run.applied < h))


def test_tracking_and_estimates_agree_with_the_sil(summary):
    sil = summary["sil"]
    # the same float C against the same arm with the PIL's timing: the board computes what it computes
    assert summary["pil_vs_timed_sil_final_error_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert sil["timed_estimates_max_abs_diff"] < 1e-5
    # the SIL (sensors at the tick, u at once): u ~8 ms late on the board changes little at zeta = 8
    assert summary["pil_vs_sil_final_error_ratio"] == pytest.approx(1.0, abs=0.15)
    assert sil["estimates_max_abs_diff"] < 0.015   # m, of estimates 0.1 .. 0.45 m still learning at 1.5 s


def test_the_loop_closes_on_the_board(model, run):
    # zeta = 8 takes the 4.7 cm start offset down within the run (the SIL's 2-s window is the whole run)
    e = manipulator.trajectory(model, run).error
    assert e[0] > 0.04 and e[-1] < 0.1 * e[0]


@pytest.mark.parametrize("argv, option", [
    (["--seconds", "1000"], "--seconds"),
    (["--seconds", "0.05"], "--seconds"),
    (["--loss", "0.1"], "--loss"),
])
def test_bad_options_are_refused_in_one_line(argv, option, capsys):
    assert main(["pil", EXAMPLE, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lnoc pil: error: {option}:") and "Fix:" in err[0]


def test_every_manipulator_example_fits_the_uno_at_100_hz():
    """The largest step, jaco2_circle (five learnt parameters, 6 joints): its PIL firmware within the
    32,256-byte flash budget (measured 32,088 B since init copies the params in one memcpy; 32,662 B
    before) and 0 overruns at 100 Hz over 0.5 s.  Mutation caught: the per-field init copy back."""
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "pil", "jaco2_circle", "--seconds", "0.5", "--no-sil",
                           "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(proc.stdout)
    assert r["flash_bytes"] <= 32256 and r["overruns"] == 0 and r["steps"] == 49
    assert r["busy_cycles_max"] < r["period_cycles"] == 160000
