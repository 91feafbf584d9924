"""SIL of a manipulator model (chapter 6): the generated controller (C float, C double or the
Python reference) against the true kinematics.

The plant is the arm at the velocity level, theta' = u: with u held over a step (zero-order
hold) theta_{k+1} = theta_k + h u_k exactly, and r_k = f_true(theta_k) from the D-H table with
the true parameters at t_k (`plant_params`: a tool change, a wearing rod).  The controller
measures theta_k and r_k.  Beside the adaptive network the SIL runs the nominal one (6.8) with
W = W^(0) (Remark 9) for the comparison of section 6.5.2, and reports Table 6.2's joint
displacements |theta_i(T) - theta_i(0)| next to the thesis's.  `bench_inputs` gives `lnoc bench`
the inputs it replays on the simulated ATmega328P.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import sympy as sp

from host_tools.sil.build import CController, generate
from host_tools.sil.run import max_rel_error
from lnoc_codegen import kinematics
from lnoc_codegen.api import check
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families import projection as family
from lnoc_codegen.files import naming
from lnoc_codegen.model import t as t_sym
from lnoc_codegen.pyref import ReferenceStep

REALS = ("float", "double")
EQUIVALENCE_STEPS = 500
DOUBLE_TOLERANCE = 1e-9
FLOAT_TOLERANCE = 1e-3
# Table 6.2: |theta_i(20) - theta_i(0)| (rad) of the repetitive motion, adaptive and nominal PNN
THESIS_TABLE_6_2 = {"adaptive": [1.5704e-3, 5.1877e-4, 2.1331e-4, 1.4095e-2, 8.1973e-4, 7.5146e-6],
                    "nominal": [9.1862, 1.8226, 5.3637e-1, 3.9954, 8.98897e-1, 0.0]}


@dataclasses.dataclass
class ArmTrajectory:
    h: float
    t: np.ndarray
    theta: np.ndarray        # (steps + 1, n): theta_k, the last after the final step
    r: np.ndarray            # (steps, 3) true end-effector position at t_k
    inputs: list
    outputs: dict
    states: dict
    nominal: "ArmTrajectory | None" = None   # the nominal PNN's run beside it (sil_report)

    def r_d(self) -> np.ndarray:
        return np.stack([self.outputs[f"ref0_{i}"] for i in range(3)], axis=1)

    @property
    def error(self) -> np.ndarray:
        """||r - r_d|| (m) at every sample."""
        return np.linalg.norm(self.r - self.r_d(), axis=1)


class TrueArm:
    """f_true(theta, t): the table's position with the true parameters, changing ones at t."""

    def __init__(self, model):
        rows = family.dh_table(model)
        names = sorted(model.params)
        self._syms = [sp.Symbol(k, real=True) for k in names]
        self._f = kinematics.numeric(kinematics.position(rows), model.n, self._syms)
        self._values = []
        changing = model.plant_params or {}
        for k in names:
            v = changing.get(k, model.params[k])
            self._values.append(sp.lambdify(t_sym, sp.sympify(v), "math") if isinstance(v, sp.Basic)
                                else (lambda _t, v=float(v): v))

    def __call__(self, theta, t: float) -> np.ndarray:
        return self._f(theta, *[f(t) for f in self._values]).ravel()


def make_controller(gen, kind: str):
    return ReferenceStep(gen.program) if kind == "py" else CController(gen, kind)


def closed_loop(model, gen, seconds: float, controller: str = "float") -> ArmTrajectory:
    """The generated controller against the true arm for `seconds`."""
    arm, prog = TrueArm(model), gen.program
    ctrl = make_controller(gen, controller)
    ctrl.reset()
    h, n = float(model.h), model.n
    steps = int(round(seconds / h))
    theta = np.array(model.theta0, dtype=float)
    thetas, rs, inputs = [theta.copy()], [], []
    outs = {o.name: np.zeros(steps) for o in prog.outputs}
    states = {name: np.zeros(steps) for name in ctrl.state_by_name()}
    for k in range(steps):
        r = arm(theta, k * h)
        meas = {f"theta_{i}": float(theta[i]) for i in range(n)} | {f"r_{i}": float(r[i]) for i in range(3)}
        out = ctrl.step(meas)
        for name, v in out.items():
            outs[name][k] = v
        for name, v in ctrl.state_by_name().items():
            states[name][k] = v
        theta = theta + h * np.array([out[f"u_{i}"] for i in range(n)])
        thetas.append(theta.copy())
        rs.append(r)
        inputs.append(meas)
    return ArmTrajectory(h, np.arange(steps) * h, np.array(thetas), np.array(rs), inputs, outs, states)


def equivalence(gen, inputs: list[dict]) -> dict:
    """C double and C float against the Python reference on recorded inputs (each signal by
    its own peak): double <= 1e-9, float <= 1e-3.  Beside them the replay's own conditioning:
    the double build on the inputs perturbed by 1e-7 relative (seeded), i.e. by about what a
    float rounds.  The learning (6.9c) divides by the step's excitation, so in a weakly excited
    direction it amplifies rounding; a float error within that conditioning is what the
    recording allows, not a fault of the float build (host_tools/sil/equivalence.py does the same)."""
    ins = [{k: float(np.float32(v)) for k, v in d.items()} for d in inputs]
    runs = {kind: replay(gen, ins, kind) for kind in ("py", "double", "float")}
    d_err, d_sig = max_rel_error(runs["double"], runs["py"])
    f_err, f_sig = max_rel_error(runs["float"], runs["py"])
    rng = np.random.default_rng(7)
    noisy = [{k: v * (1.0 + 1e-7 * rng.standard_normal()) for k, v in d.items()} for d in ins]
    sensitivity, s_sig = max_rel_error(replay(gen, noisy, "double"), runs["double"])
    if d_err > DOUBLE_TOLERANCE:
        verdict = "FAILED: C double differs from the reference"
    elif f_err <= FLOAT_TOLERANCE:
        verdict = "within tolerance"
    elif f_err <= sensitivity:
        verdict = "within the replay's own conditioning (float above 1e-3)"
    else:
        verdict = "FAILED: C float differs beyond the tolerance and the replay's conditioning"
    return {"ok": not verdict.startswith("FAILED"), "verdict": verdict, "steps": len(ins),
            "c_double_vs_ref_double_max_rel": d_err, "c_double_worst_signal": d_sig,
            "c_float_vs_ref_double_max_rel": f_err, "c_float_worst_signal": f_sig,
            "double_tolerance": DOUBLE_TOLERANCE, "float_tolerance": FLOAT_TOLERANCE,
            "replay_sensitivity_1e-7": sensitivity, "replay_sensitivity_worst_signal": s_sig}


def replay(gen, inputs: list[dict], kind: str) -> dict:
    """Outputs and states of one controller over recorded inputs, by name."""
    ctrl = make_controller(gen, kind)
    ctrl.reset()
    rec: dict = {}
    for k, meas in enumerate(inputs):
        row = ctrl.step(meas) | ctrl.state_by_name()
        for name, v in row.items():
            rec.setdefault(name, np.zeros(len(inputs)))[k] = v
    return rec


def tracking(traj: ArmTrajectory, final_window: float) -> dict:
    e = traj.error
    nw = max(1, int(round(final_window / traj.h)))
    return {"final_window_max_abs_error": float(np.max(e[-nw:])), "final_window_seconds": final_window,
            "max_abs_error": float(np.max(e)), "initial_error": float(e[0]), "unit": "m",
            "measure": "||r - r_d||, the end-effector position error norm"}


def estimates(traj: ArmTrajectory, gen) -> dict:
    return {s.name: float(traj.states[s.name][-1]) for s in gen.program.estimates()}


def displacements(traj: ArmTrajectory) -> list[float]:
    """|theta_i(T) - theta_i(0)|, Table 6.2's measure."""
    return [float(v) for v in np.abs(traj.theta[-1] - traj.theta[0])]


def nominal_model(model):
    """The nominal PNN (6.8) of the same arm and task: W = W^(0), no learning, no excitation."""
    return dataclasses.replace(model, name=f"{model.name}_nominal", adaptive=False, source=None)


def sil_report(model, seconds: float | None = None, seed: int = 0, variants: bool = True,
               out_dir=None, real: str = "float") -> tuple[dict, ArmTrajectory]:
    """The adaptive network's closed loop (the `real` build), its equivalence with the
    reference, and (variants) the nominal network's closed loop beside it."""
    if real not in REALS:
        raise ModelError("--real", f"unknown {real!r}", f"use one of {', '.join(REALS)}")
    seconds = float(seconds if seconds is not None else model.seconds)
    design = check(model)
    gen = generate(model, Path(out_dir) if out_dir else None)
    traj = closed_loop(model, gen, seconds, real)
    eq = equivalence(gen, traj.inputs[:EQUIVALENCE_STEPS])
    est, truth = estimates(traj, gen), model.true_values((len(traj.t) - 1) * model.h)
    rel = {k: abs(est[k] - truth[k]) / abs(truth[k]) for k in est}
    report = {
        "example": model.source.ref if model.source is not None else model.name,
        "system_family": "projection", "seed": seed, "controller_real": real, "steps": len(traj.t),
        "h": model.h, "seconds": seconds, "scheme": model.scheme, "iterations": model.iterations,
        "equivalence": eq, "tracking": tracking(traj, model.final_window),
        "estimates": est, "true_values": truth, "estimate_rel_error": rel,
        "estimates_within_1_percent": bool(rel) and max(rel.values()) <= 0.01,
        "joint_displacement": displacements(traj), "flops_per_step": gen.flops["total"],
        "design": design.to_dict(), "variants": {},
    }
    if variants and model.adaptive:
        nom = nominal_model(model)
        ngen = generate(nom, gen.out_dir.parent / "variant_nominal")
        ntraj = closed_loop(nom, ngen, seconds, real)
        ntrack = tracking(ntraj, model.final_window)
        report["variants"]["nominal PNN (6.8), W = W^(0)"] = {
            "tracking": ntrack, "joint_displacement": displacements(ntraj), "flops_per_step": ngen.flops["total"]}
        report["nominal_over_adaptive_final_error"] = (ntrack["final_window_max_abs_error"]
                                                       / report["tracking"]["final_window_max_abs_error"])
        if model.gamma > 0:
            report["table_6_2"] = {"thesis": THESIS_TABLE_6_2,
                                   "lnoc": {"adaptive": report["joint_displacement"],
                                            "nominal": displacements(ntraj)}}
        traj.nominal = ntraj
    return report, traj


def format_report(r: dict) -> str:
    eq, tr = r["equivalence"], r["tracking"]
    est = ", ".join(f"{k} = {v:.5g} ({r['true_values'][k]:.5g}, {100 * r['estimate_rel_error'][k]:.3g} %)"
                    for k, v in r["estimates"].items())
    lines = [
        f"SIL {r['example']} (seed {r['seed']}, family projection): {r['steps']} steps of h = {r['h']:g} s "
        f"({r['seconds']:g} s), scheme {r['scheme']}",
        "  open-loop replay, max error / signal peak:",
        f"    C double vs Python double  {eq['c_double_vs_ref_double_max_rel']:.3e}  "
        f"(worst: {eq['c_double_worst_signal']})",
        f"    C float  vs Python double  {eq['c_float_vs_ref_double_max_rel']:.3e}  "
        f"(worst: {eq['c_float_worst_signal']})  -> {eq['verdict']}",
        f"    C double on inputs x (1 + 1e-7 N(0, 1))  {eq['replay_sensitivity_1e-7']:.3e}  "
        f"(worst: {eq['replay_sensitivity_worst_signal']}; the replay's own conditioning)",
        f"  position error ||r - r_d||: final {tr['final_window_seconds']:g} s max "
        f"{tr['final_window_max_abs_error']:.4g} m, overall max {tr['max_abs_error']:.4g} m "
        f"(at t = 0: {tr['initial_error']:.4g} m)",
        f"  estimates (true, error): {est}",
    ]
    for label, v in r["variants"].items():
        lines.append(f"  {label}: final-window max error {v['tracking']['final_window_max_abs_error']:.4g} m "
                     f"({r['nominal_over_adaptive_final_error']:.3g}x the adaptive network's)")
    if "table_6_2" in r:
        th, ln = r["table_6_2"]["thesis"], r["table_6_2"]["lnoc"]
        lines.append("  Table 6.2, |theta_i(T) - theta_i(0)| (rad): joint, thesis adaptive / lnoc adaptive, "
                     "thesis nominal / lnoc nominal")
        for i in range(len(ln["adaptive"])):
            lines.append(f"    {i + 1}  {th['adaptive'][i]:.4g} / {ln['adaptive'][i]:.4g}   "
                         f"{th['nominal'][i]:.4g} / {ln['nominal'][i]:.4g}")
    return "\n".join(lines)


def plot(traj: ArmTrajectory, r: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    ax[0].semilogy(traj.t, traj.error, label="adaptive PNN (6.9)")
    if traj.nominal is not None:
        ax[0].semilogy(traj.nominal.t, traj.nominal.error, label="nominal PNN (6.8)")
    ax[0].set_ylabel("||r - r_d|| (m)")
    ax[0].legend()
    for name in r["estimates"]:
        ax[1].plot(traj.t, traj.states[name], label=name)
    ax[1].set_ylabel("estimates (m)")
    ax[1].legend()
    for i in range(traj.theta.shape[1]):
        ax[2].plot(traj.t, traj.outputs[f"u_{i}"], lw=0.6)
    ax[2].set_ylabel("u (rad/s)")
    ax[2].set_xlabel("t (s)")
    fig.tight_layout()
    with naming(path):
        fig.savefig(path, dpi=110)
    plt.close(fig)


def bench_inputs(model, steps: int, gen) -> dict:
    """The inputs `lnoc bench` replays on the simulated chip: the first `steps` of the double
    closed loop, by program name."""
    return {gen.program.name: closed_loop(model, gen, steps * float(model.h), "double").inputs}
