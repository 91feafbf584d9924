"""The ten-board PIL of consensus10 (issue 12, "Ten boards in PIL"): every agent's firmware on its
own simulated ATmega328P in one libsimavr harness, a hub routing their frames (docs/network-pil.md).

Real avr-gcc and simavr; short runs (2-3 s of simulated time); fixed seeds."""
from __future__ import annotations

import math

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.pil import build as pil_build
from host_tools.pil.network import build as net_build
from host_tools.pil.network import run as net_run
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load

pytestmark = pytest.mark.slow

SECONDS = 3.0
SEED = 0


@pytest.fixture(scope="module")
def model():
    return load("consensus10", seed=SEED)


@pytest.fixture(scope="module")
def boards(model, tmp_path_factory):
    return net_build.build(model, tmp_path_factory.mktemp("net"))


@pytest.fixture(scope="module")
def clean(model, boards):
    return net_run.run(model, SECONDS, seed=SEED, nb=boards)


def _expected_ticks(r, i):
    """Ticks k whose time, Timer2 start + (k + 1) periods, falls inside the run (the hub sees the start
    within one 160-cycle quantum)."""
    return int((r.seconds * pil_build.F_CPU - r.hub[i]["start_cycle"]) // r.schedule["period_cycles"])


def test_every_board_keeps_its_period_and_fits_the_uno(clean):
    for i, st in enumerate(clean.stats):
        assert st["overruns"] == 0, f"agent {i + 1}"
        assert abs(st["steps"] - _expected_ticks(clean, i)) <= 1
        assert st["control_steps"] == st["steps"] - 1   # tick 0: no neighbour state yet
        # the step (inputs, generated step, frame queued) well inside the 160,000-cycle period
        assert 5_000 < st["cycles_min"] <= st["cycles_sum"] / st["control_steps"] <= st["cycles_max"] < 40_000
        assert st["cycles_max"] <= st["busy_max"] < 40_000   # tick to frame queued, the frames drained first
        assert st["bad_status"] == 0
        assert not pil_build.check_budgets({**clean.sizes[i]})


def test_frame_counts_match_the_periods(clean, model):
    for i, st in enumerate(clean.stats):
        hub = clean.hub[i]
        assert st["frames_sent"] == st["steps"]
        assert st["frames_sent"] - 1 <= hub["tx_good"] <= st["frames_sent"]   # the last may still be on the line
        assert hub["tx_bad"] == hub["tx_overlong"] == hub["tx_backlog"] == hub["queue_full"] == 0
        assert st["sensor_ok"] >= st["steps"] and st["sensor_stale"] == 0 and hub["sensor_late"] == 0
        for j, (k, _) in enumerate(model.graph.neighbours(i)):
            sent = clean.stats[k]["frames_sent"]
            assert sent - 2 <= st["rx_ok"][j] <= sent, f"agent {i + 1} from {k + 1}"
            assert st["lost"][j] == 0
        assert st["rx_bad"] == 0 and st["rx_foreign"] == 0


def test_neighbour_states_are_one_period_old_without_loss(clean):
    for st in clean.stats:
        assert st["age_min"] == st["age_max"] == net_run.AGE_NO_LOSS
        assert st["age_n"] == st["control_steps"] * len(st["rx_ok"])


def test_spread_decreases_as_in_the_sil(clean, model):
    from host_tools.sil import consensus as sil

    spread = clean.x[:, :, 0].max(axis=1) - clean.x[:, :, 0].min(axis=1)
    h = float(model.h)
    at = [spread[int(round(t / h)) - 1] for t in (1.0, 2.0)] + [spread[-1]]
    assert spread[0] > at[0] > at[1] > at[2]
    ref = sil.simulate(model, SECONDS, controller="float", delay=1, seed=SEED)
    # the PIL's links deliver a period late (age 1), its sensors 1 ms before the tick, u ~1 ms after it
    assert at[2] == pytest.approx(ref["spread"][-1], rel=0.03)
    est = [v for i in range(len(model.agents)) for v in ref["estimates"][model.agent_name(i)].items()]
    pil = [(k, clean.states[i][k]) for i in range(len(model.agents)) for k in ref["estimates"][model.agent_name(i)]]
    assert max(abs(a[1] - b[1]) for a, b in zip(est, pil)) < 0.1


def test_lost_frames_are_counted_held_and_consensus_still_forms(model, boards, clean):
    loss = 0.1
    r = net_run.run(model, SECONDS, loss=loss, seed=3, nb=boards)
    into = net_run.incoming(r)
    dropped = sum(b["dropped"] for b in into)
    offered = dropped + sum(b["forwarded"] for b in into)
    # binomial: within 4 standard deviations of loss x frames
    assert abs(dropped - loss * offered) < 4 * math.sqrt(offered * loss * (1 - loss))
    for i, st in enumerate(r.stats):
        deg = len(st["lost"])
        # the board sees a loss at the next frame that arrives: the last period's may be unseen
        assert into[i]["dropped"] - 2 * deg <= sum(st["lost"]) <= into[i]["dropped"]
        assert st["overruns"] == 0
        assert st["age_max"] > 1
        # a state held over m lost periods is m + 1 old: the mean age is 1 / (1 - loss)
        assert st["age_sum"] / st["age_n"] == pytest.approx(1 / (1 - loss), abs=0.05)
    spread = r.x[:, :, 0].max(axis=1) - r.x[:, :, 0].min(axis=1)
    at = [spread[int(round(t / float(model.h))) - 1] for t in (1.0, 2.0)] + [spread[-1]]
    assert spread[0] > at[0] > at[1] > at[2]
    clean_spread = clean.x[-1, :, 0].max() - clean.x[-1, :, 0].min()
    assert at[2] == pytest.approx(clean_spread, rel=0.05)   # 10 % of the frames lost: a held state a period older


def test_corrupted_frames_are_counted_and_not_used(model, boards):
    # a frame's draw is a hash of (seed, sender, receiver, tick): corrupt=P strikes the frames loss=P drops
    bad = net_run.run(model, 2.0, corrupt=0.05, seed=5, nb=boards)
    lossy = net_run.run(model, 2.0, loss=0.05, seed=5, nb=boards)
    into, into_lossy = net_run.incoming(bad), net_run.incoming(lossy)
    assert sum(b["corrupted"] for b in into) > 50
    for i, st in enumerate(bad.stats):
        deg = len(st["lost"])
        assert into[i]["corrupted"] == into_lossy[i]["dropped"] and into_lossy[i]["corrupted"] == 0
        # every corrupted frame fails its CRC on the board (one bit of a data byte flipped) ...
        assert into[i]["corrupted"] - deg <= st["rx_bad"] <= into[i]["corrupted"]
        # ... and is not taken: a gap in that neighbour's ticks, its value held, exactly as a lost frame
        assert st["lost"] == lossy.stats[i]["lost"] and st["rx_ok"] == lossy.stats[i]["rx_ok"]
        assert lossy.stats[i]["rx_bad"] == 0
        for k, v in bad.states[i].items():
            assert v == pytest.approx(lossy.states[i][k], abs=1e-4)
    # the same steps on the same values; u reaches the plants a few cycles apart (the extra bytes'
    # interrupts delay a transmission), hence not bit for bit
    np.testing.assert_allclose(bad.x, lossy.x, atol=1e-4)


@pytest.mark.parametrize("argv, option", [
    (["--loss", "1.5"], "--loss"),
    (["--loss", "-0.1"], "--loss"),
    (["--seconds", "1000"], "--seconds"),
])
def test_bad_options_are_refused_in_one_line(argv, option, capsys):
    assert main(["pil", "consensus10", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lnoc pil: error: {option}:") and "Fix:" in err[0]


def test_loss_on_a_single_board_model_is_refused(capsys):
    assert main(["pil", "dc_motor", "--loss", "0.05"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lnoc pil: error: --loss:") and "Fix:" in err[0]


def test_a_line_too_slow_for_the_frames_is_refused(model):
    # 20 + 3 x 24 bytes a period at 11 bits a byte need 88 % of a 115,200-baud line
    with pytest.raises(ModelError) as exc:
        net_build.schedule(model, 115_200)
    assert exc.value.field == "--baud" and "250000" in exc.value.fix
    assert net_build.schedule(model, 250_000)["rx_line_load"] == pytest.approx(92 * 704 / 160_000)


def test_a_step_timer2_cannot_make_is_refused():
    assert net_build.subticks(0.01) == 5 and net_build.subticks(0.001) == 1   # 2 ms = 128 x 250 cycles; 1 ms
    with pytest.raises(ModelError) as exc:
        net_build.subticks(0.0123457)
    assert exc.value.field == "h"
