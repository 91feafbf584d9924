"""The SIL side of `lnoc pil`: the same example closed around the same reference motor.

Besides the lead's SIL as it is (u applied at the sample instant), this can run the
SIL with the PIL's measured computation delay: over each period the motor sees the
previous u for the first `delay` seconds, then the new one (the firmware writes the
PWM when its step ends).  That separates "the chip computes the same thing" from
"the law tolerates the chip's latency"."""
from __future__ import annotations

import numpy as np


class DelayedPlant:
    """Wraps a SIL plant: the new input takes effect `delay_substeps` RK4 substeps late."""

    def __init__(self, base, delay_substeps: int):
        self.base, self.delay = base, delay_substeps
        self.substeps, self.x0 = base.substeps, base.x0
        self._prev, self._calls = base.apply(0.0), 0

    def apply(self, u: float):
        pair = (self._prev, self.base.apply(u))
        self._prev, self._calls = pair[1], 0
        return pair

    def rhs(self, x, pair):
        substep = self._calls // 4          # rk4 evaluates rhs four times per substep
        self._calls += 1
        return self.base.rhs(x, pair[0] if substep < self.delay else pair[1])

    def measure(self, x):
        return self.base.measure(x)

    def output(self, x):
        return self.base.output(x)


def sil_mean_abs_error(example: str, seconds: float, delay_s: float = 0.0) -> float:
    """mean |theta_d - theta| of the SIL (float build of the generated C), optionally with
    the input delayed by delay_s (rounded to the SIL's RK4 substep)."""
    from host_tools.sil.build import generate
    from host_tools.sil.plants import plant_for
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.examples import load

    model = load(example)
    plant = None
    if delay_s > 0:
        gen = generate(model)
        base = plant_for(model, gen.program)
        d = int(round(delay_s / (float(model.h) / base.substeps)))
        plant = DelayedPlant(base, min(d, base.substeps))
        traj = run_closed_loop(model, seconds=seconds, controller="float", gen=gen, plant=plant)
    else:
        traj = run_closed_loop(model, seconds=seconds, controller="float")
    e = traj.error
    return float(np.mean(np.abs(e))) if np.isfinite(e).all() else float("inf")
