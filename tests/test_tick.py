"""The control tick's plan (lnoc_codegen/tick.py): which Timer2 settings and software divider
make a sample period h exactly, and the one-line refusal, naming the nearest periods that can
be made, of an h they cannot make -- by `lnoc check` and by `lnoc build` before anything is
written."""
from __future__ import annotations

import pytest

from host_tools.cli import main
from lnoc_codegen import tick
from lnoc_codegen.backends.uno import adapter
from lnoc_codegen.errors import ModelError
from lnoc_codegen.iomap import dc_motor_rig

F = 16_000_000


@pytest.mark.parametrize("h, prescaler, counts, divider", [
    (1e-3, 64, 250, 1),          # as before the divider: one Timer2 period of 250 counts at /64
    (1e-4, 8, 200, 1),           # the shortest h
    (2.5e-4, 32, 125, 1),
    (16e-3, 1024, 250, 1),
    (3e-3, 64, 250, 3),
    (10e-3, 128, 250, 5),        # hung in for(;;) before the divider
    (20e-3, 256, 250, 5),
    (0.1, 256, 250, 25),
    (1.0, 1024, 125, 125),
    (10.0, 1024, 250, 625),      # the longest h
])
def test_plans_of_round_periods(h, prescaler, counts, divider):
    p = tick.plan(h)
    assert (p.prescaler, p.top + 1, p.divider) == (prescaler, counts, divider)
    assert p.period_cycles == round(h * F) == p.prescaler * (p.top + 1) * p.divider
    assert p.clock_select == tick.PRESCALERS.index(prescaler) + 1


def test_every_whole_millisecond_and_the_round_sub_millisecond_periods_are_made():
    hs = [k * 1e-3 for k in range(1, 1001)] + [k * 0.1 for k in range(1, 101)]
    hs += [1e-4, 1.25e-4, 2e-4, 2.5e-4, 4e-4, 5e-4, 8e-4]
    for h in hs:
        p = tick.plan(h)
        assert p.prescaler * (p.top + 1) * p.divider == round(h * F)
        assert tick.HW_MIN <= p.hardware_cycles <= tick.HW_MAX and 1 <= p.divider <= tick.DIVIDER_MAX
        assert p.top <= 255


def test_a_plan_has_the_fewest_compare_matches():
    # 10 ms: 4 matches of 40,000 cycles cannot be made (40,000 = 2^6 x 625), 5 of 32,000 = 128 x 250 can
    assert tick.plan_cycles(160_000).divider == 5
    for d in range(1, 5):
        assert tick._hardware(160_000 // d) is None or 160_000 % d


def test_an_h_the_tick_cannot_make_is_refused_naming_the_nearest_periods():
    with pytest.raises(ModelError) as e:
        tick.plan(1.234e-3)   # 19,744 cycles = 2^5 x 617: 617 is prime, and a match of 32 cycles is too short
    msg = str(e.value)
    assert msg.startswith("h: ") and "19,744 cycles" in msg
    assert "h = 1.232 ms (19,712 cycles) or h = 1.235 ms (19,760 cycles)" in msg
    assert tick.plan_cycles(19_712) and tick.plan_cycles(19_760)
    assert not any(tick.plan_cycles(n) for n in range(19_713, 19_760))   # the nearest: none between
    with pytest.raises(ModelError, match="16,000.160 cycles .* not a whole number"):
        tick.plan(1.00001e-3)
    for h in (5e-5, 20.0, float("nan")):
        with pytest.raises(ModelError, match="100 us .. 10 s"):
            tick.plan(h)


def test_frames_every_rounds_to_whole_periods_at_least_one():
    assert tick.frames_every(10, 16_000) == 10
    assert tick.frames_every(10, 48_000) == 3          # 3.33 periods of 3 ms: a frame every 9 ms
    assert tick.frames_every(10, 32_000 * 5) == 1      # h = 10 ms
    assert tick.frames_every(10, 320_000) == 1         # h = 20 ms: one a period, not none
    assert tick.frames_every(5, 4_000 * 10 // 4) == 8  # 5 ms of 0.625 ms periods: exactly 8
    assert tick.frames_every(1, 32_000) == 1           # half a period rounds up


def test_check_and_build_refuse_an_h_that_cannot_be_made_in_one_line(capsys, tmp_path):
    for cmd in (["check", "dc_motor"], ["build", "dc_motor", "--build-dir", str(tmp_path / "fw")]):
        assert main([*cmd, "--set", "h=0.0012345"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"lnoc {cmd[0]}: error: h: ")
        assert "19,752 cycles" in err and "h = 1.232 ms (19,712 cycles) or h = 1.235 ms (19,760 cycles)" in err
    assert not (tmp_path / "fw").exists()   # refused before anything was generated or built


def test_the_generated_adapter_carries_the_plan():
    h = adapter.render("m", dc_motor_rig(), [], tick=tick.plan(0.1))["lnoc_io.h"]
    for line in ("#define LNOC_TICK_PERIOD_CYCLES 1600000UL", "#define LNOC_TICK_PRESCALER 256UL",
                 "#define LNOC_TICK_CS 6", "#define LNOC_TICK_TOP 249u", "#define LNOC_TICK_DIVIDER 25u"):
        assert line in h
