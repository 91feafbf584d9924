"""The control tick: the timer settings that make a sample period h exactly, or a refusal.

The firmware (firmware/main.c) takes its tick from Timer2 in CTC mode: the counter runs at
F_CPU / prescaler up to TOP = OCR2A (at most 256 counts), and every `divider`-th compare match
is a tick, so h = prescaler x counts x divider / F_CPU.  A software divider lets any period
that factors so be made, from 100 us to 10 s (lnoc_codegen/data/uno.json, "tick"), not only
the few below 16.4 ms that one Timer2 period reaches (1, 2, 4, 8, 16 ms among the round ones).

    plan(h)            -> TickPlan (prescaler, top, divider), or ModelError("h", ...) naming
                          the nearest periods that can be made
    plan_cycles(n)     -> TickPlan or None, for a period of n CPU cycles

A plan uses the fewest compare matches a period (each one an interrupt of ~40 cycles), each of
them at least `hardware_period_min_cycles` long, and of those plans the smallest prescaler
(1 ms stays what it was: prescaler 64, 250 counts, no divider).  The network boards
take the same planner with a shorter hardware period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from lnoc_codegen.board import F_CPU, TICK
from lnoc_codegen.errors import ModelError

PRESCALERS = tuple(int(p) for p in TICK["prescalers"])
COUNTS_MAX = int(TICK["counts_max"])
DIVIDER_MAX = int(TICK["divider_max"])
HW_MIN = int(TICK["hardware_period_min_cycles"])
H_MIN, H_MAX = float(TICK["h_min_seconds"]), float(TICK["h_max_seconds"])
HW_MAX = PRESCALERS[-1] * COUNTS_MAX  # 262,144 cycles, 16.4 ms


@dataclass(frozen=True)
class TickPlan:
    """period_cycles = prescaler x (top + 1) x divider CPU cycles."""

    period_cycles: int
    prescaler: int
    top: int       # OCR2A
    divider: int   # compare matches per tick

    @property
    def hardware_cycles(self) -> int:
        """cycles between two compare matches (one Timer2 interrupt)"""
        return self.prescaler * (self.top + 1)

    @property
    def clock_select(self) -> int:
        """TCCR2B's CS22..0 for the prescaler"""
        return PRESCALERS.index(self.prescaler) + 1

    @property
    def h_seconds(self) -> float:
        return self.period_cycles / F_CPU

    def describe(self) -> str:
        div = f", every {self.divider}th match a tick" if self.divider > 1 else ""
        return (f"Timer2 CTC, prescaler {self.prescaler}, {self.top + 1} counts "
                f"({self.hardware_cycles:,} cycles){div}")


def _hardware(sub: int) -> tuple[int, int] | None:
    """(prescaler, counts) that make `sub` cycles in one Timer2 period, smallest prescaler first."""
    for p in PRESCALERS:
        if sub % p == 0 and sub // p <= COUNTS_MAX:
            return p, sub // p
    return None


def plan_cycles(period_cycles: int, hw_min: int = HW_MIN, hw_max: int = HW_MAX) -> TickPlan | None:
    """The plan of a period of `period_cycles` CPU cycles (None when none makes it): the fewest
    compare matches a period, each one hw_min..hw_max cycles long."""
    n = int(period_cycles)
    if n <= 0:
        return None
    for d in range(max(1, -(-n // hw_max)), min(DIVIDER_MAX, n // max(hw_min, 1)) + 1):
        if n % d:
            continue
        hw = _hardware(n // d)
        if hw is not None and n // d >= min(hw_min, n):
            return TickPlan(n, hw[0], hw[1] - 1, d)
    return None


def _ms(cycles: int) -> str:
    return f"{cycles / F_CPU * 1e3:.7g} ms ({cycles:,} cycles)"


def nearest(period_cycles: int, hw_min: int = HW_MIN) -> list[int]:
    """The nearest period below and the nearest above `period_cycles` that a plan makes."""
    lo_end, hi_end = round(H_MIN * F_CPU), round(H_MAX * F_CPU)
    found = []
    for step in (-1, 1):
        n = int(period_cycles) + step
        while lo_end <= n <= hi_end and plan_cycles(n, hw_min) is None:
            n += step
        if lo_end <= n <= hi_end:
            found.append(n)
    return found


def plan(h: float, field: str = "h", hw_min: int = HW_MIN) -> TickPlan:
    """The tick of sample period h seconds; ModelError naming `field` (and the nearest periods
    the timer makes) when h is out of 100 us .. 10 s, not a whole number of CPU cycles, or not
    a product the timer and its divider can make."""
    h = float(h)
    if not (math.isfinite(h) and H_MIN * (1 - 1e-12) <= h <= H_MAX * (1 + 1e-12)):
        raise ModelError(field, f"h = {h:g} s is outside what the firmware's tick makes, "
                                f"{H_MIN * 1e6:g} us .. {H_MAX:g} s",
                         f"give {H_MIN:g} <= h <= {H_MAX:g}")
    exact = h * F_CPU
    cycles = round(exact)
    if abs(exact - cycles) > 1e-6 * max(1.0, exact * 1e-9):
        near = nearest(cycles)
        raise ModelError(field, f"h = {h:g} s is {exact:,.3f} cycles of the {F_CPU / 1e6:g} MHz clock, not a whole "
                                "number, so no timer makes it exactly",
                         "use " + " or ".join(f"h = {_ms(n)}" for n in near) + ", the nearest periods the tick makes")
    p = plan_cycles(cycles, hw_min)
    if p is None:
        near = nearest(cycles, hw_min)
        raise ModelError(field, f"h = {_ms(cycles)} cannot be made by the control tick (Timer2: at most "
                                f"{COUNTS_MAX} counts at a prescaler of {', '.join(map(str, PRESCALERS))}, each "
                                f"match >= {hw_min:,} cycles, times a software divider)",
                         "use " + " or ".join(f"h = {_ms(n)}" for n in near) + ", the nearest periods the tick makes")
    return p


def frames_every(telemetry_period_ms: int, period_cycles: int) -> int:
    """Control periods between two telemetry frames: the telemetry period rounded to whole periods
    (halves up), at least one; the firmware's TELEMETRY_EVERY (firmware/main.c) to the integer."""
    n = (int(telemetry_period_ms) * (F_CPU // 1000) + int(period_cycles) // 2) // int(period_cycles)
    return max(1, n)
