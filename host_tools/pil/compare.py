"""The SIL side of `lnoc pil`: the same example closed around the same reference motor.

The SIL models the target's input-to-actuation delay (LnocModel.sil_latency); it can
also run with the delay the PIL measured, which separates "the chip computes the same
thing" from "the law tolerates the chip's latency"."""
from __future__ import annotations

import numpy as np


def sil_mean_abs_error(example: str, seconds: float, delay_s: float | None = None) -> float:
    """mean |theta_d - theta| of the SIL (float build of the generated C).  The SIL models
    the target's input-to-actuation delay (the model's sil_latency); delay_s overrides it
    (e.g. with the delay the PIL measured)."""
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.examples import load

    model = load(example) if delay_s is None else load(example, sil_latency=float(delay_s))
    traj = run_closed_loop(model, seconds=seconds, controller="float")
    e = traj.error
    return float(np.mean(np.abs(e))) if np.isfinite(e).all() else float("inf")
