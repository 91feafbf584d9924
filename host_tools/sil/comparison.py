"""LNOC beside PID and the receding-horizon optimum it approximates, one row per controller.

`comparison(model_ref)` closes the SIL loop of every controller of the study on the
scenario's plant (the reference motor for dc_motor) and measures each row the same way:

- mean |e|, std e, final-window max |e| (host_tools.sil.run.tracking_measures);
- J_final and J_mean: J(t) of (3.3) at the last sample whose window fits, and its mean over
  the run, with ONE T and Q for every row (`performance`: the model's, or its thesis
  setting's, T = 1 ms, Q = 1000 for dc_motor and dc_motor_thesis), so the rows are comparable
  whatever horizon each controller was designed with;
- saturation_fraction: the share of samples with |u| at the box;
- NMPC rows: the solve time per step (solve_ms: mean, max) and Ipopt's failures;
- LNOC rows: near_optimal, how near the law comes to the optimum of the same problem:
  the mean J(t) of the LNOC row over that of the NMPC row with the same T and Q, both with
  J measured at that T (the cost the NMPC minimises; 1 = the optimum's closed loop), over
  the run and over the final window.  Over the run the initial transient weighs most, and
  there a receding-horizon optimum is myopic (it can lose to the law); the final window is
  what Theorem 3 claims (J(t) converges to the optimum).

Rows (dc_motor): LNOC (the shipped design), LNOC (the thesis's setting, dc_motor_thesis), LNOC
(the design procedure on the thesis's model: `designed_lnoc`), PID (the thesis's gains), PID
(tuned, host_tools.sil.pid_tuning, on the thesis's sensor path and on the designed one), NMPC
(host_tools.sil.nmpc) at dc_motor's T = 40 ms given the true state (the bound) and given the
encoder and the same differentiator (C = 1000) as the embedded controllers, and at the
thesis's T = h (NMPC_HORIZONS).  dc_motor_thesis: its LNOC, its design, the PIDs, NMPC at
T = h and at the design's T.  example1 and vanderpol: LNOC and NMPC at the model's T.  These two have no saturation; the NMPC's box there is the largest |u|
the LNOC row used (the unconstrained optimum of (3.3) asks for inputs two orders larger
at the initial error, and van der Pol's prediction overflows on Ipopt's first steps),
so the optimum is sought with no more actuation than the law used.
"""
from __future__ import annotations

import math

import numpy as np

from host_tools.scenario import scenario_of
from host_tools.sil.nmpc import SUPPORTED, Horizon, NmpcController, run_nmpc
from host_tools.sil.report import closed_loop_summary
from host_tools.sil.run import performance_index, tracking_measures
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load
from lnoc_codegen.model import LnocLaw

def designed_lnoc(ref: str = "dc_motor_thesis", seed: int = 0):
    """The designed LNOC: the model with the sampled-loop design procedure's --set options
    (`lnoc check dc_motor_thesis --design`, host_tools/sil/sampled_design.py: C = 1000, T = 15 ms,
    the learning gains x 0.05)."""
    from host_tools.sil.sampled_design import designed_sets

    return load(ref, seed=seed, sets=designed_sets(ref, seed))

# NMPC horizons per example: (T, shooting intervals, RK4 sub-steps per interval, estimator); T
# None: the model's, "designed": designed_lnoc()'s; estimator (nmpc.ESTIMATORS): the true state
# (the bound) or the encoder and the model's differentiator (the embedded controllers' information)
NMPC_HORIZONS = {
    "dc_motor": [(None, 10, 4, "true state"), (None, 10, 4, "encoder"), (0.001, 1, 4, "true state")],
    "dc_motor_thesis": [(None, 1, 4, "true state"), ("designed", 10, 4, "true state")],
    "example1": [(None, 20, 4, "true state")],
    "vanderpol": [(None, 20, 4, "true state")],
}

# the J of every row for a model whose thesis setting is another example: the thesis's (T, Q),
# T = 1 ms, Q = 1000 for the motor, as the study's (host_tools/sweep/study.py PERFORMANCE)
THESIS_OF = {"dc_motor": "dc_motor_thesis"}


def performance(model) -> tuple[float, float]:
    """The one (T, Q) of J for every row: the LNOC model's own (3.3), or its thesis setting's
    (THESIS_OF)."""
    law = model.law
    if not isinstance(law, LnocLaw):
        raise ModelError("--vs", f"{model.name} is not an LNOC model (its law is {type(law).__name__})",
                         "compare a model whose law is LnocLaw: its T and Q define the cost the NMPC minimises")
    if model.name in THESIS_OF:
        law = load(THESIS_OF[model.name]).law
    return float(law.T), float(np.mean(law.Q)) if isinstance(law.Q, (list, tuple)) else float(law.Q)


DEFAULT_HORIZONS = [(None, 20, 4, "true state")]   # any other model: the NMPC at its own T, 20 intervals


def supported(model) -> None:
    """ModelError naming --vs unless the NMPC comparison covers this model: an LNOC law (its
    T and Q define J) on one input and one output, closed around the reference motor or the
    model's own sympy plant (nmpc.prediction_model) -- a shipped example or a user's file."""
    performance(model)
    from host_tools.scenario import scenario_of

    if len(model.plant.inputs) != 1 or len(model.plant.outputs) != 1:
        raise ModelError("--vs", f"{model.name} has {len(model.plant.inputs)} inputs and {len(model.plant.outputs)} "
                                 "outputs: the NMPC reference handles one of each",
                         f"compare a single-input, single-output model (e.g. {', '.join(SUPPORTED)})")
    from host_tools.sil.nmpc import prediction_model

    prediction_model(model, scenario_of(model))   # ModelError for a plant it cannot predict


def comparison(model_ref, seconds: float | None = None, seed: int = 0, sets=(), real: str = "float",
               progress=None) -> list[dict]:
    """One dict per controller (module docstring); seconds: the scenario's unless given;
    real: the build the embedded controllers' loop runs; progress(label): called as each
    row starts."""
    model = load(model_ref, seed=seed, sets=sets)
    supported(model)
    sc = scenario_of(model)
    seconds = float(seconds if seconds is not None else sc.seconds)
    common = performance(model)
    rows, trajectories = [], {}
    for label, m in embedded_controllers(model, seed):
        if progress:
            progress(label)
        _, traj, summary = closed_loop_summary(m, seconds, controller=real)
        rows.append(_row(label, traj, sc, common, summary["saturation_fraction"], config=_config(m)))
        trajectories[label] = traj
    u_max = model.saturation or _peak_input(trajectories[rows[0]["controller"]])
    Q = performance(model)[1]
    for T, N, M, estimator in NMPC_HORIZONS.get(model.name, DEFAULT_HORIZONS):
        T = float(model.law.T) if T is None else float(designed_lnoc().law.T) if T == "designed" else T
        horizon = Horizon(T=T, Q=Q, intervals=N, u_max=u_max, rk4_steps=M)
        label = f"NMPC T={T * 1e3:g}ms" + (" (encoder)" if estimator == "encoder" else "")
        if progress:
            progress(label)
        row, trajectories[label] = _nmpc_row(label, model, sc, horizon, seconds, common, estimator)
        rows.append(row)
    _near_optimal(rows, trajectories, sc.final_window)
    return rows


def _nmpc_row(label, model, sc, horizon: Horizon, seconds: float, common,
              estimator: str = "true state") -> tuple[dict, object]:
    """The NMPC's closed loop and its row (with the solve time per step)."""
    ctrl = NmpcController(model, horizon, sc, estimator=estimator)
    traj = run_nmpc(model, ctrl, seconds, sc)
    row = _row(label, traj, sc, common, _saturated(traj.outputs["u"], horizon.u_max),
               config={"T": horizon.T, "Q": horizon.Q, "intervals": horizon.intervals, "rk4_steps": horizon.rk4_steps,
                       "u_max": horizon.u_max, "estimator": estimator})
    row["solve_ms"] = ctrl.solve_time_ms()
    return row, traj


def embedded_controllers(model, seed: int) -> list[tuple[str, object]]:
    """(label, model) of the controllers that run on the chip, the model's own first."""
    pid = "lnoc_codegen.examples.dc_motor_pid"
    pids = [("PID (thesis gains)", load(pid + ":build", seed=seed)),
            ("PID (tuned, C=100)", load(pid + ":tuned", seed=seed)),
            ("PID (tuned, C=1000)", load(pid + ":tuned_designed", seed=seed))]
    if model.name == "dc_motor":   # the shipped design, then the thesis's setting and its design
        thesis = load("dc_motor_thesis", seed=seed)
        designed = designed_lnoc("dc_motor_thesis", seed)
        return [(f"LNOC (dc_motor: T={float(model.law.T) * 1e3:g}ms, C={model.derivatives[1].C:g}, dead-zone inverse, "
                 f"filtered learning)", model),
                (f"LNOC (thesis: T={float(thesis.law.T) * 1e3:g}ms)", thesis),
                (f"LNOC (thesis designed: T={float(designed.law.T) * 1e3:g}ms, C={designed.derivatives[1].C:g})",
                 designed), *pids]
    whose = "thesis" if model.name in SUPPORTED else "the model"   # a user's file is not the thesis's
    out = [(f"LNOC ({whose}: T={float(model.law.T) * 1e3:g}ms)", model)]
    if model.name == "dc_motor_thesis":
        ref = model.source.ref if model.source is not None else "dc_motor_thesis"
        designed = designed_lnoc(ref, seed)
        out += [(f"LNOC (designed: T={float(designed.law.T) * 1e3:g}ms, C={designed.derivatives[1].C:g}, "
                 f"K1={list(designed.aux.K1)}, K2={list(designed.aux.K2)})", designed), *pids]
    return out


def _row(label, traj, sc, common, saturation, config) -> dict:
    T, Q = common
    tm = tracking_measures(traj, sc.final_window, T, Q)
    return {"controller": label, "mean_abs_error": tm["mean_abs_error"], "J_final": tm["J_final"],
            "saturation_fraction": saturation, "std_error": tm["std_error"],
            "final_window_max_abs_error": tm["final_window_max_abs_error"], "J_mean": _j_mean(traj, T, Q),
            "J_T": T, "J_Q": Q, "config": config}


def _j_mean(traj, T: float, Q: float, last: float | None = None) -> float:
    """The mean of J(t) (3.3) over the run, or over its last `last` seconds (inf if it diverged)."""
    e = traj.error
    if not np.all(np.isfinite(e)):
        return math.inf
    J = performance_index(e, traj.h, T, Q)
    if last is not None:
        J = J[-max(1, int(round(last / traj.h))):]
    return float(np.mean(J)) if len(J) else math.nan


def _near_optimal(rows: list[dict], trajectories: dict, final_window: float) -> None:
    """Each LNOC row's mean J over that of the NMPC row with the same T and Q, J at that T:
    over the run (the transient weighs most) and over the final window (Theorem 3's claim:
    J converges to the optimum)."""
    nmpc = {(r["config"]["T"], r["config"]["Q"]): r["controller"] for r in rows
            if "solve_ms" in r and r["config"].get("estimator") == "true state"}
    for r in rows:
        key = (r["config"].get("T"), r["config"].get("Q"))
        if not r["controller"].startswith("LNOC") or key not in nmpc:
            continue
        T, Q = key
        lnoc, opt = trajectories[r["controller"]], trajectories[nmpc[key]]
        near = {"nmpc": nmpc[key], "T": T, "Q": Q, "final_window_seconds": final_window}
        for suffix, last in (("", None), ("_final_window", final_window)):
            a, b = _j_mean(lnoc, T, Q, last), _j_mean(opt, T, Q, last)
            near.update({f"J_mean{suffix}": a, f"J_mean{suffix}_nmpc": b, f"ratio{suffix}": a / b if b > 0 else math.inf})
        r["near_optimal"] = near


def _peak_input(traj) -> float:
    """The largest |u| of a run: the NMPC's box for a model without a saturation."""
    return float(np.nanmax(np.abs(traj.outputs["u"])))


def _saturated(u, u_max) -> float:
    if not u_max:
        return 0.0
    return float(np.mean(np.abs(u) >= u_max * (1 - 1e-6)))


def _config(model) -> dict:
    cfg = {}
    if isinstance(model.law, LnocLaw):
        cfg.update(T=float(model.law.T), Q=float(model.law.Q) if not isinstance(model.law.Q, (list, tuple))
                   else float(np.mean(model.law.Q)))
    else:
        cfg.update(Kp=model.law.Kp, Ki=model.law.Ki, Kd=model.law.Kd)
    diff = model.derivatives.get(1)
    if diff is not None and hasattr(diff, "C"):
        cfg.update(C=float(diff.C), differentiator=diff.scheme)
    return cfg
