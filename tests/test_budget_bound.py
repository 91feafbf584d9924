"""The board budget against the chip: for every model in tests/plants/ (each built and run in the
PIL against its own plant, through its I/O map), the busiest period the firmware measured
(busy_cycles_max: from the loop's first timestamp after a tick to the end of its telemetry) is
never above the budget's worst case (lnoc_codegen.budget.board_budget: the step with every float
routine at its measured maximum, and the I/O), and the budget is tight: its typical figure (the
estimated step and the I/O) within 25 % of the measurement, the worst case within 25 % too, but
for the models in WORST_CASE_FACTOR, whose excess is what the routines' maxima add to the step
(tests/plants/README.md has the table)."""
from __future__ import annotations

import pathlib
import shutil

import pytest

from host_tools import api
from lnoc_codegen.loader import load

PLANTS = sorted((pathlib.Path(__file__).resolve().parent / "plants").glob("*.py"))
SECONDS = 2.0
TIGHT = 1.25

# worst case / measured busiest period above 1.25 (measured over 2 s of PIL, at most): a strict bound
# prices every addition at 298 cycles (__addsf3 cancelling 23 bits, 9 cycles a bit; ~130 typical),
# every division at 496, every expf at 3,001, and the PIL's operands rarely take those paths; the
# excess is at most the step's bound minus its estimate (checked below).  The cart's encoder is
# counted at the tachometer's declared 0.8 m/s over the whole window (it runs at 0.7 m/s), which
# also sets its typical figure at 1.30x.
WORST_CASE_FACTOR = {"pendulum": 1.5, "servo_pot": 1.5, "tank": 1.4, "tank_setpoint": 1.4, "cart": 1.6,
                     "fan": 1.7}
TYPICAL_FACTOR = {"cart": 1.35}

needs_sim = pytest.mark.skipif(shutil.which("avr-gcc") is None or shutil.which("simavr") is None,
                               reason="needs avr-gcc and simavr")


@pytest.fixture(scope="module")
def measured():
    """plant -> (its budget as lnoc check prints it, the PIL's summary)"""
    return {p.stem: (api.check_budget(load(str(p))), api.pil(str(p), seconds=SECONDS, compare_sil=False))
            for p in PLANTS}


@pytest.mark.slow
@needs_sim
@pytest.mark.parametrize("name", [p.stem for p in PLANTS])
def test_the_worst_case_bounds_the_busiest_period_and_is_tight(name, measured, capsys):
    b, s = measured[name]
    assert s["ok"], s["board_failure"]
    busy, worst, typical = s["busy_cycles_max"], b["worst_case_cycles"], b["total_cycles"]
    with capsys.disabled():
        print(f"\n{name}: busy {busy:,}, typical {typical:,} ({typical / busy:.3f}x), worst case {worst:,} "
              f"({worst / busy:.3f}x); step estimate {b['step_cycles']:,}, bound {b['step_bound_cycles']:,}")
    assert 0 < busy <= worst, (name, busy, worst)
    assert typical <= TYPICAL_FACTOR.get(name, TIGHT) * busy, (name, typical, busy)
    assert worst <= WORST_CASE_FACTOR.get(name, TIGHT) * busy, (name, worst, busy)
    if name in WORST_CASE_FACTOR and name not in TYPICAL_FACTOR:
        # the excess over 1.25x is the routines' maxima in the step, no more
        assert worst - TIGHT * busy <= b["step_bound_cycles"] - b["step_cycles"], (name, worst, busy)
