"""The PIL of a chapter-6 manipulator: its generated step on one simulated ATmega328P in closed
loop with the true arm the harness simulates (host_tools/pil/network/arm.py), measured and set
beside the SIL (docs/network-pil.md, "The manipulator board").

Two references run beside the board, both the generated C in float against the same true arm
(host_tools.sil.projection): the SIL as it closes the loop (sensors at the tick, u applied at
once), and the same loop with the PIL's timing (the sensors sampled and each u applied when the
harness logged it: the step takes ~100,000 of the 160,000 cycles and its frame ~1.8 ms more, so
u_k reaches the arm ~8 ms after tick k).  The first says what the chip's timing costs, the second
that the board computes what the C computes.
"""
from __future__ import annotations

import math

import numpy as np

from host_tools.pil import build as pil_build

from . import run as net_run


def trajectory(model, r: net_run.NetRun):
    """The PIL's run as an ArmTrajectory (host_tools.sil.projection): theta and r as sensed,
    the board's outputs (u_i, ref0_i) per tick, its controller state at the end only."""
    from host_tools.sil.projection import ArmTrajectory

    n, h = model.n, float(model.h)
    y, out = r.y[:, 0, :], r.out[:, 0, :]
    names = [f"u_{i}" for i in range(n)] + [f"ref0_{i}" for i in range(3)]
    outputs = {name: out[:, j] for j, name in enumerate(names)}
    return ArmTrajectory(h, np.arange(len(y)) * h, y[:, :n], y[:, n:n + 3], [], outputs, {})


def timed_loop(model, gen, sampled: np.ndarray, applied: np.ndarray):
    """The generated C (float) against the true arm with the PIL's timing: tick k's sensors
    sampled at k h + sampled[k], its u applied (held) from k h + applied[k]; theta' = u."""
    from host_tools.sil.projection import ArmTrajectory, TrueArm, make_controller

    arm, ctrl = TrueArm(model), make_controller(gen, "float")
    ctrl.reset()
    n, h, steps = model.n, float(model.h), len(sampled)
    theta, held, pending = np.array(model.theta0, dtype=float), np.zeros(n), []
    rs, outs = [], {o.name: np.zeros(steps) for o in gen.program.outputs}
    for k in range(steps):
        t_k = k * h + sampled[k]
        r = arm(theta, t_k)
        out = ctrl.step({f"theta_{i}": float(theta[i]) for i in range(n)} | {f"r_{i}": float(r[i]) for i in range(3)})
        for name, v in out.items():
            outs[name][k] = v
        rs.append(r)
        pending.append((k * h + applied[k], np.array([out[f"u_{i}"] for i in range(n)])))
        t_next = (k + 1) * h + sampled[k + 1] if k + 1 < steps else t_k + h
        while pending and pending[0][0] < t_next:   # u changes inside this sampling interval
            at, u = pending.pop(0)
            theta = theta + (at - t_k) * held
            t_k, held = at, u
        theta = theta + (t_next - t_k) * held
    states = {k: np.array([v]) for k, v in ctrl.state_by_name().items()}   # at the end only
    return ArmTrajectory(h, np.arange(steps) * h, np.zeros((steps + 1, n)), np.array(rs), [], outs, states)


def head(traj, steps: int):
    """The first `steps` samples of a trajectory (the SIL cut to the PIL's complete ticks)."""
    from host_tools.sil.projection import ArmTrajectory

    cut = {k: v[:steps] for k, v in traj.outputs.items()}, {k: v[:steps] for k, v in traj.states.items()}
    return ArmTrajectory(traj.h, traj.t[:steps], traj.theta[:steps + 1], traj.r[:steps], traj.inputs[:steps], *cut)


def sil_comparison(model, r: net_run.NetRun, build_dir=None, window: float | None = None) -> dict:
    """The SIL (as many steps as the board took) and the PIL-timed loop (over the PIL's complete
    ticks): their tracking over the PIL's ticks (final `window` s, default the model's final_window),
    their estimates at the end beside the board's."""
    window = model.final_window if window is None else window
    from host_tools.sil import projection as sil
    from host_tools.sil.build import generate

    steps = r.stats[0]["steps"]
    gen = generate(model, None if build_dir is None else build_dir / "sil-gen")
    traj = sil.closed_loop(model, gen, steps * float(model.h), "float")
    est = sil.estimates(traj, gen)
    m = len(r.y)
    timed = timed_loop(model, gen, r.sampled[:, 0], r.applied[:, 0])
    timed_est = {k: float(timed.states[k][-1]) for k in est}
    return {"steps": steps, "tracking": sil.tracking(head(traj, m), window), "estimates": est,
            "estimates_max_abs_diff": max(abs(est[k] - r.states[0][k]) for k in est),
            "timed_steps": m, "timed_tracking": sil.tracking(timed, window), "timed_estimates": timed_est,
            "timed_estimates_max_abs_diff": max(abs(timed_est[k] - r.states[0][k]) for k in est)}


def summarise(model, r: net_run.NetRun, sil: dict | None = None, window: float | None = None) -> dict:
    """The figures `lnoc pil` prints; the tracking over the final `window` s (default the model's
    final_window, as the SIL's report), which must be the `sil` comparison's."""
    from host_tools.sil import projection as sil_mod

    window = model.final_window if window is None else window
    st, hub = r.stats[0], r.hub[0]
    cs, period = st["control_steps"], r.schedule["period_cycles"]
    mean = st["cycles_sum"] / cs if cs else math.nan
    track = sil_mod.tracking(trajectory(model, r), window)
    estimates = {k: v for k, v in r.states[0].items() if k.startswith("W_")}
    end = len(r.y) * float(model.h)
    out = {"model": model.name, "seconds": r.seconds, "sim_wall_seconds": r.wall_seconds, "network": r.schedule,
           "period_cycles": period, "rate_hz": 1.0 / float(model.h),
           "cycles_per_step": {"min": st["cycles_min"], "mean": mean, "max": st["cycles_max"]},
           "cpu_load": mean / period, "cpu_load_worst": st["busy_max"] / period, "busy_cycles_max": st["busy_max"],
           "overruns": st["overruns"], "steps": st["steps"], "control_steps": cs, "bad_status": st["bad_status"],
           **r.sizes[0], "budgets": {"flash_bytes": pil_build.FLASH_BUDGET, "static_ram_bytes": pil_build.SRAM_BUDGET},
           "frames": {"sent": st["frames_sent"], "tx_dropped": st["tx_dropped"], "hub_received": hub["tx_good"],
                      "hub_bad": hub["tx_bad"], "sensor_sent": hub["sensor_sent"], "sensor_received": st["sensor_ok"],
                      "sensor_stale": st["sensor_stale"], "sensor_late": hub["sensor_late"], "rx_bad": st["rx_bad"]},
           "timing_seconds": {"sampled_before_tick": float(-np.mean(r.sampled[:, 0])),
                              "u_applied_after_tick": {"min": float(np.min(r.applied[:, 0])),
                                                       "mean": float(np.mean(r.applied[:, 0])),
                                                       "max": float(np.max(r.applied[:, 0]))}},
           "tracking": track, "estimates": estimates, "true_values": model.true_values(end),
           "max_abs_u": float(np.max(np.abs(r.out[:, 0, :model.n])))}
    if sil is not None:
        out["sil"] = sil
        out["pil_vs_sil_final_error_ratio"] = (track["final_window_max_abs_error"]
                                               / sil["tracking"]["final_window_max_abs_error"])
        out["pil_vs_timed_sil_final_error_ratio"] = (track["final_window_max_abs_error"]
                                                     / sil["timed_tracking"]["final_window_max_abs_error"])
    return out


def pil_manipulator(model, seconds: float | None = None, compare_sil: bool = True, build_dir=None) -> dict:
    """The manipulator's PIL, summarised (what `lnoc pil MODEL` prints for a manipulator)."""
    r = net_run.run(model, model.seconds if seconds is None else seconds, build_dir=build_dir)   # validates first
    return summarise(model, r, sil_comparison(model, r) if compare_sil else None)
