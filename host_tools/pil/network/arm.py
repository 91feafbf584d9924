"""The board and plant of a chapter-6 manipulator (family "projection") for the networked PIL:
one board with no neighbours whose sensor frame carries the program's inputs, the measured
theta_0..n-1 and r_0..2, and whose frame carries what it measured, its joint velocities
u_0..n-1 and its r_d (ref0_0..2, for the tracking error).  The plant is the true arm as
host_tools/sil/projection.py closes the loop on it: theta' = u (u held between frames, so
integrated exactly), r = f_true(theta, t) from the D-H table with the true parameters, those
of plant_params changing with the plant time t (a tool change, a wearing rod).
docs/network-pil.md, "The manipulator board"."""
from __future__ import annotations

import sympy as sp

from lnoc_codegen import kinematics
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families import projection as family
from lnoc_codegen.model import t as t_sym

from .build import Board, Frames, Plant, ccode

M_TASK = 3          # r: the end-effector position
DEFAULT_BAUD = 500_000   # exact at 16 MHz (U2X, UBRR0 = 3); the frame's 80 bytes take 1.8 ms


def frames(model) -> Frames:
    return Frames(model.n + M_TASK, model.n + M_TASK, 0, DEFAULT_BAUD)


def input_names(model) -> list[str]:
    """The sensor frame's floats, in order: the program's inputs."""
    return [f"theta_{i}" for i in range(model.n)] + [f"r_{i}" for i in range(M_TASK)]


def boards(model, programs) -> list[Board]:
    (program,) = programs
    names = [s.name for s in program.inputs]
    if names != input_names(model):
        raise ModelError("inputs", f"{program.name}'s inputs are {names}, not theta_i then r_i",
                         "regenerate the program from lnoc_codegen/families/projection.py")
    outputs = list(program.meta["u"]) + list(program.meta["ref0"])
    return [Board(program, 1, [], [("(own)", j) for j in range(len(names))], outputs)]


def true_position(model) -> sp.Matrix:
    """f_true(theta, t) (3 x 1) in s_i, c_i and t: the table's position with the true parameters
    (plant_params: expressions in lnoc_codegen.model.t), as host_tools.sil.projection.TrueArm."""
    values = {**model.params, **(model.plant_params or {})}
    subs = {sp.Symbol(k, real=True): sp.sympify(v) for k, v in values.items()}
    return kinematics.position(family.dh_table(model)).xreplace(subs)


def _sense(model) -> list[str]:
    """y = [theta, f_true(theta, t)]: sines and cosines once, the position by common subexpressions."""
    n = model.n
    s, c = kinematics.trig_symbols(n)
    names = {**{s[i]: sp.Symbol(f"s[{i}]") for i in range(n)}, **{c[i]: sp.Symbol(f"c[{i}]") for i in range(n)},
             t_sym: sp.Symbol("t")}
    pos = true_position(model).xreplace(names)
    common, reduced = sp.cse(list(pos), symbols=sp.numbered_symbols("e"))
    body = ["{", f"double s[{n}], c[{n}];"]
    body += [f"s[{i}] = sin(x[{i}]); c[{i}] = cos(x[{i}]);" for i in range(n)]
    body += [f"y[{i}] = x[{i}];" for i in range(n)]
    body += [f"const double {sym} = {ccode(e)};" for sym, e in common]
    body += [f"y[{n + r}] = {ccode(e)};" for r, e in enumerate(reduced)]
    return body + ["}"]


def plant(model, programs) -> Plant:
    n = model.n
    return Plant(model.name, model.fingerprint(), float(model.h), n, n + M_TASK, n + M_TASK,
                 x0=[[float(v) for v in model.theta0]], rhs=[[f"dx[{i}] = u[{i}];" for i in range(n)]],
                 sense=[_sense(model)], neighbours=[[]])
