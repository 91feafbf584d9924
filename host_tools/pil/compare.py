"""The SIL side of `lnoc pil`: the same example closed around the same reference motor."""
from __future__ import annotations

import numpy as np


def sil_mean_abs_error(example: str, seconds: float) -> float:
    """mean |theta_d - theta| of the lead's SIL (float build of the generated C)."""
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.examples import load

    traj = run_closed_loop(load(example), seconds=seconds, controller="float")
    return float(np.mean(np.abs(traj.error)))
