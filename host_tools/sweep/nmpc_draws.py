"""The receding-horizon optimum on a few of the study's perturbed motors (`lnoc sweep
dc_motor-study --nmpc K`): the NMPC of host_tools/sil/nmpc.py, given each draw's own motor
(c1, c2 times the supply's ratio to the rig's 12 V, c3, Coulomb friction, dead-zone) and the
true state, closed around that draw's motor (PerturbedDCMotor: its load step, which the
prediction does not know, and its PWM).  It is slow (Ipopt every sample: seconds per run of
8 s), so it runs on the first K draws only, in this process, beside the embedded
controllers' rows of the same draws."""
from __future__ import annotations

import types

import numpy as np

from host_tools.sweep.motor import PerturbedDCMotor, draw_motor

INTERVALS, RK4_STEPS = 10, 4   # over dc_motor's T = 40 ms: as comparison.py's dc_motor rows
ESTIMATORS = ("true state", "encoder")   # the bound, and the embedded controllers' information


def nmpc_draw(index: int, seconds: float = 8.0, ranges=None, draw_seed: int = 0, reference: str = "thesis",
              estimator: str = "true state") -> dict:
    from host_tools.sil.nmpc import Horizon, NmpcController, motor_rhs, run_nmpc
    from host_tools.sil.run import tracking_measures
    from host_tools.scenario import scenario_of
    from host_tools.sweep.study import PERFORMANCE, RANGES, _overrides
    from lnoc_codegen.loader import load

    model = load("dc_motor", **dict(_overrides(reference)))
    sc = scenario_of(model)
    draw = draw_motor(index, ranges or RANGES, draw_seed)
    plant = PerturbedDCMotor(draw, float(model.h), seconds)
    known = types.SimpleNamespace(c1=plant.c1, c2=plant.c2 * plant.v_supply / plant.v_rig, c3=plant.c3,
                                  tau_c=plant.tau_c, omega_s=plant.omega_s, u_dz=plant.u_dz)
    T = float(model.law.T)
    horizon = Horizon(T=T, Q=PERFORMANCE[1], intervals=INTERVALS, u_max=float(model.saturation), rk4_steps=RK4_STEPS)
    ctrl = NmpcController(model, horizon, sc, predict=motor_rhs(known), estimator=estimator)
    traj = run_nmpc(model, ctrl, seconds, sc, plant=plant)
    tm = tracking_measures(traj, sc.final_window, *PERFORMANCE)
    sat = float(np.mean(np.abs(traj.outputs["u"]) >= float(model.saturation) * (1 - 1e-6)))
    return {"controller": f"NMPC T={T * 1e3:g}ms ({estimator})", "draw": index, "estimator": estimator,
            "mean_abs_error": tm["mean_abs_error"], "final_window_max_abs_error": tm["final_window_max_abs_error"],
            "J_final": tm["J_final"], "saturation_fraction": sat, "solve_ms": ctrl.solve_time_ms()}


def table(nmpc_rows: list[dict], sweep_rows: list[dict]) -> str:
    """Mean |e| [rad] on each draw: the NMPC beside every embedded controller of the sweep."""
    draws = list(dict.fromkeys(r["draw"] for r in nmpc_rows))
    labels = list(dict.fromkeys(r["controller"] for r in sweep_rows))
    by = {(r["controller"], int(r["draw"])): float(r["mean_abs_error"]) for r in sweep_rows if r.get("draw") != ""}
    head = f"  {'mean |e| [rad] on draw':<24}" + "".join(f"{d:>10}" for d in draws)
    lines = [head]
    for lab in labels:
        lines.append(f"  {lab:<24}" + "".join(f"{by.get((lab, d), float('nan')):>10.4g}" for d in draws))
    for lab in dict.fromkeys(r["controller"] for r in nmpc_rows):
        by_draw = {r["draw"]: r["mean_abs_error"] for r in nmpc_rows if r["controller"] == lab}
        lines.append(f"  {lab:<24}" + "".join(f"{by_draw.get(d, float('nan')):>10.4g}" for d in draws))
    solve = [r["solve_ms"] for r in nmpc_rows]
    lines.append(f"  NMPC solve per step: mean {np.mean([s['mean'] for s in solve]):.3g} ms, max "
                 f"{max(s['max'] for s in solve):.3g} ms; not converged {sum(s['failed'] for s in solve)} of "
                 f"{sum(s['steps'] for s in solve)} solves")
    return "\n".join(lines)
