"""The tank with its level setpoint from outside (lnoc tune setpoint=...), through a first-order prefilter.

At h = 2 ms, not the tank's 1 ms: a level loop (error pole -3 1/s, a 4.4 s rise) has no use for
1 kHz, and at 1 ms the step with the I/O map's work (the ADC, the pump's PWM, a telemetry frame
and the setpoint's parameter frames) is priced at 15,313 of 16,000 cycles, 96 %, over the 95 %
lnoc build holds; at 2 ms it is 48 % of 32,000 (`lnoc check`).
"""
import tank
from lnoc_codegen.model import Setpoint

SCENARIO = dict(tank.SCENARIO, seconds=30.0)


def build(seed: int = 0, **overrides):
    args = dict(name="tank_sp", h=2e-3, reference=Setpoint(value=0.25, bandwidth=0.5, lo=0.05, hi=0.45))
    args.update(overrides)
    return tank.build(seed, **args)
