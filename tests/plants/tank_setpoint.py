"""The tank with its level setpoint from outside (lnoc tune setpoint=...), through a first-order prefilter."""
import tank
from lnoc_codegen.model import Setpoint

SCENARIO = dict(tank.SCENARIO, seconds=30.0)


def build(seed: int = 0, **overrides):
    args = dict(name="tank_sp", reference=Setpoint(value=0.25, bandwidth=0.5, lo=0.05, hi=0.45))
    args.update(overrides)
    return tank.build(seed, **args)
