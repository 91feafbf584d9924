"""The SIL side of `lnoc pil`: the same model closed around the same plant (its scenario's, with
the I/O map's sensors and actuators when it declares one).

The SIL models the target's input-to-actuation delay (its scenario's latency); it can
also run with the delay the PIL measured, which separates "the chip computes the same
thing" from "the law tolerates the chip's latency"."""
from __future__ import annotations

import numpy as np


def sil_mean_abs_error(example, seconds: float, delay_s: float | None = None) -> float:
    """mean |y_d - y| of the SIL (float build of the generated C).  The SIL models
    the target's input-to-actuation delay (the scenario's latency); delay_s overrides it
    (e.g. with the delay the PIL measured)."""
    from host_tools.scenario import scenario_of
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.loader import load

    model = load(example)
    sc = scenario_of(model) if delay_s is None else scenario_of(model, latency=float(delay_s))
    traj = run_closed_loop(model, seconds=seconds, controller="float", scenario=sc)
    e = traj.error
    return float(np.mean(np.abs(e))) if np.isfinite(e).all() else float("inf")
