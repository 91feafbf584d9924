"""Closed-loop SIL runs, open-loop replay and the tracking measures."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_tools.sil.build import CController, generate
from host_tools.scenario import scenario_of
from host_tools.sil.plants import rk4
from lnoc_codegen.pyref import ReferenceStep


@dataclass
class Trajectory:
    h: float
    t: np.ndarray
    y: np.ndarray  # true plant output at each sample: (steps,) for m = 1, (steps, m) otherwise
    inputs: list[dict]  # controller inputs per step
    outputs: dict[str, np.ndarray]
    states: dict[str, np.ndarray]  # after each step
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    ref0_names: list = field(default_factory=lambda: ["ref0"])

    @property
    def error(self) -> np.ndarray:
        """e = y_d - y for one output; the Euclidean norm of y_d - y for several."""
        if len(self.ref0_names) == 1:
            return self.outputs[self.ref0_names[0]] - (self.y if self.y.ndim == 1 else self.y[:, 0])
        e = np.stack([self.outputs[n] for n in self.ref0_names], axis=1) - self.y
        return np.sqrt(np.sum(e * e, axis=1))


def make_controller(gen, kind: str):
    if kind == "py":
        return ReferenceStep(gen.program)
    return CController(gen, kind)


def run_closed_loop(model, seconds: float | None = None, controller: str = "float", gen=None,
                    plant=None, init: dict | None = None, scenario=None, seed: int = 0,
                    tune: list | None = None) -> Trajectory:
    """Close the loop: controller ('double', 'float' or 'py') every h, plant by RK4 in between,
    in the model's scenario (host_tools/scenario.py) unless one is given.  tune: [(t, {tunable:
    value})]: the controller's tunables change before the first step at or after t (as the
    firmware applies a parameter write between two steps)."""
    sc = scenario or scenario_of(model)
    gen = gen or generate(model)
    ctrl = make_controller(gen, controller)
    ctrl.reset(init)
    prog = gen.program
    plant = plant or sc.make_plant(model, prog, seed)
    h = float(model.h)
    n = max(1, int(round((seconds if seconds is not None else sc.seconds) / h)))
    x = list(plant.x0)
    latency = float(sc.latency)
    previous = None
    m = len(prog.ref0_names)
    t, y, ins, status = np.zeros(n), np.zeros((n, m)), [], np.zeros(n, dtype=int)
    outs = {o.name: np.zeros(n) for o in gen.program.outputs}
    states = {name: np.zeros(n) for name in ctrl.state_by_name()}
    events = sorted(tune or [], key=lambda e: e[0])
    for k in range(n):
        while events and events[0][0] <= k * h + 1e-12:
            refused = ctrl.tune(events.pop(0)[1])
            if refused:
                raise ValueError(f"tune at step {k}: tunable id {refused - 1} refused (out of range or not finite)")
        meas = plant.measure(x)
        out = ctrl.step(meas)
        t[k], y[k] = k * h, plant.output(x)
        ins.append(meas)
        for name, v in out.items():
            outs[name][k] = v
        for name, v in ctrl.state_by_name().items():
            states[name][k] = v
        status[k] = getattr(ctrl, "status", 0)
        u = [out[name] for name in prog.u_names]
        if not all(map(math.isfinite, u)) or not all(map(math.isfinite, x)) or max(map(abs, x)) > 1e6:
            for arr in list(outs.values()) + list(states.values()):
                arr[k + 1:] = np.nan
            y[k + 1:] = np.nan
            t[k + 1:] = np.arange(k + 1, n) * h
            break
        applied = plant.apply(u)
        try:
            x = _advance(plant, x, applied, previous, h, latency, k, len(u))
        except (OverflowError, ValueError, ZeroDivisionError):
            x = [math.nan] * len(x)  # the plant blew up: the next step marks the run diverged
        previous = applied
    return Trajectory(h, t, y[:, 0] if m == 1 else y, ins, outs, states, status, list(prog.ref0_names))


def _advance(plant, x, applied, previous, h, latency, k, m):
    """RK4 over one period; with a latency the previous input (0 before the first
    step) holds until the target has computed and written the new one."""
    if latency <= 0.0:
        return rk4(plant.rhs, x, applied, h, plant.substeps)
    before = previous if k > 0 else plant.apply([0.0] * m)
    n_old = max(1, int(round(plant.substeps * latency / h)))
    x = rk4(plant.rhs, x, before, latency, n_old)
    return rk4(plant.rhs, x, applied, h - latency, max(1, plant.substeps - n_old))


def performance_index(e: np.ndarray, h: float, T: float, Q: float) -> np.ndarray:
    """J(t) of (3.3) from a sampled error: the trapezoid of Q e^2 over [t, t + T].
    Defined for the samples whose window fits in the run."""
    w = max(int(round(T / h)), 1)
    q = Q * e * e
    c = np.concatenate([[0.0], np.cumsum((q[1:] + q[:-1]) * 0.5 * h)])
    return c[w:] - c[:-w]


def tracking_measures(traj: Trajectory, final_window: float, T: float, Q: float) -> dict:
    """The measures of a run; its final window is at most the run (then final_window_seconds
    says the run's length, not the window asked for)."""
    e = traj.error
    final_window = min(float(final_window), len(e) * traj.h)
    finite = np.isfinite(e)
    if not finite.all():
        return {"max_abs_error": math.inf, "min_abs_error": math.inf, "mean_abs_error": math.inf,
                "mean_error": math.inf, "std_error": math.inf, "final_window_max_abs_error": math.inf,
                "final_window_seconds": final_window, "J_final": math.inf, "diverged_at": float(traj.t[~finite][0])}
    nw = int(round(final_window / traj.h))
    J = performance_index(e, traj.h, T, Q)
    return {
        "max_abs_error": float(np.max(np.abs(e))),
        "min_abs_error": float(np.min(np.abs(e))),
        "mean_abs_error": float(np.mean(np.abs(e))),
        "mean_error": float(np.mean(e)),
        "std_error": float(np.std(e)),
        "final_window_max_abs_error": float(np.max(np.abs(e[-nw:]))),
        "final_window_seconds": final_window,
        "J_final": float(J[-1]) if len(J) else math.nan,
    }


def replay(gen, inputs: list[dict], controller: str, status: bool = False, before=None) -> tuple:
    """Run a recorded input sequence through one controller ('py', 'double' or 'float');
    returns (outputs, states) arrays, and with status=True (outputs, states, status): the
    status bits of every step (lnoc_codegen.ir.STATUS; bad_input where the step refused
    its input).  before(k, ctrl), when given, runs before step k (it may set the state)."""
    ctrl = make_controller(gen, controller)
    ctrl.reset()
    n = len(inputs)
    outs = {o.name: np.zeros(n) for o in gen.program.outputs}
    states = {name: np.zeros(n) for name in ctrl.state_by_name()}
    bits = np.zeros(n, dtype=int)
    for k, meas in enumerate(inputs):
        if before is not None:
            before(k, ctrl)
        for name, v in ctrl.step(meas).items():
            outs[name][k] = v
        for name, v in ctrl.state_by_name().items():
            states[name][k] = v
        bits[k] = ctrl.status
    return (outs, states, bits) if status else (outs, states)


def max_rel_error(a: dict, b: dict) -> tuple[float, str]:
    """max over signals of max_k |a - b| / peak |b| (each signal by its own peak)."""
    worst, which = 0.0, ""
    for name in b:
        peak = float(np.max(np.abs(b[name])))
        if peak == 0.0:
            err = float(np.max(np.abs(a[name])))
        else:
            err = float(np.max(np.abs(a[name] - b[name]))) / peak
        if not math.isfinite(err):
            err = math.inf
        if err > worst or not which:
            worst, which = err, name
    return worst, which
