"""What the chapter-6 examples share: the two arms (Tables 6.1 and 6.3), the PUMA 560's path
(6.17) and settings of section 6.5.  The leading underscore keeps this module from being taken
for a model (lnoc_codegen.loader lists the examples without it)."""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from lnoc_codegen.manipulator import ManipulatorModel
from lnoc_codegen.model import t

PI = math.pi

# Table 6.1, as printed (the Appendix with the thesis's exact kinematics is missing)
PUMA_DH = [(0, PI / 2, "d1"), ("a2", 0, 0), ("a3", -PI / 2, "d3"), (0, PI / 2, 0), (0, -PI / 2, 0), (0, 0, "d6")]
PUMA_TRUE = {"a2": 0.4318, "a3": 0.438, "d1": 0.67, "d3": 0.1505, "d6": 0.2}   # section 6.5.1
PUMA_UNKNOWN = ["a2", "a3", "d3", "d6"]       # "W is only related to d3, d6, a2 and a3"
PUMA_NOMINAL = {p: 0.1 for p in PUMA_UNKNOWN}  # W^(0): all four 0.1 m (section 6.5.2)
PUMA_THETA0 = [3.1649, 1.9548, 0.4584, 4.9330, 0.9870, 2.6527]
# (6.17): a closed path of period 10 s
PUMA_PATH = [sp.cos(sp.pi * t / 5) / 5 + sp.Rational(7, 20), -sp.sqrt(3) * sp.sin(sp.pi * t / 5) / 10,
             sp.sin(sp.pi * t / 5) / 10 + sp.Rational(13, 10)]

# Table 6.3 with the values of section 6.6
JACO_DH = [(0, PI / 2, "d1"), ("a2", PI, 0), (0, PI / 2, "d3"), (0, PI / 3, "d4"), (0, PI / 3, "d5"), (0, PI, "d6")]
JACO_TRUE = {"a2": 0.41, "d1": 0.2755, "d3": -0.0098, "d4": -0.2501, "d5": -0.0856, "d6": -0.1578}
JACO_UNKNOWN = ["a2", "d3", "d4", "d5", "d6"]  # "W does not relate to d1"


def lambda0(seed: int, m: int = 3) -> list[float]:
    """lambda(0): each element drawn in (0, 1) (section 6.5.2), from the seed."""
    return [float(v) for v in np.random.default_rng(seed).uniform(0.0, 1.0, m)]


def puma(name: str, seed: int, **overrides) -> ManipulatorModel:
    """The PUMA 560 of section 6.5 with the minimum-velocity-norm settings; overrides change
    any field (gamma for the repetitive motion, plant_params for a changing d6, ...)."""
    fields = dict(
        name=name, h=0.01, dh=PUMA_DH, params=dict(PUMA_TRUE), unknown=list(PUMA_UNKNOWN),
        nominal=dict(PUMA_NOMINAL), path=list(PUMA_PATH), theta0=list(PUMA_THETA0),
        qdot_min=[-1.0] * 6, qdot_max=[1.0] * 6, zeta=0.1, epsilon=1e-4, nu=300.0, sigma=0.03,
        lambda0=lambda0(seed),
    )
    start_on_path = overrides.pop("start_on_path", False)
    fields.update(overrides)
    if start_on_path:
        fields["path"] = on_start(fields)
    return ManipulatorModel(**fields)


def start_position(fields: dict) -> np.ndarray:
    """f(theta(0)) of the true arm the fields describe."""
    from lnoc_codegen import kinematics
    from lnoc_codegen.families.projection import dh_table

    model = ManipulatorModel(**fields)
    syms = {sp.Symbol(k, real=True): v for k, v in model.params.items()}
    return kinematics.numeric(kinematics.position(dh_table(model)).xreplace(syms), model.n)(model.theta0).ravel()


def on_start(fields: dict) -> list:
    """The path moved so that r_d(0) = f(theta(0)): with Table 6.1 as printed the thesis's
    theta(0) is 4.7 cm off (6.17); the thesis's own kinematics presumably started on it."""
    r0 = start_position(fields)
    path = [sp.sympify(e) for e in fields["path"]]
    return [e + sp.Float(float(r0[i] - e.subs(t, 0)), 17) for i, e in enumerate(path)]


# a JACO2 posture whose smallest singular value of J is large (0.31 m; the thesis gives none):
# the best of 3000 uniform draws, rounded
JACO_THETA0 = [4.64, 2.83, 3.19, 4.91, 4.75, 2.02]


def circle_from(fields: dict, radius: float, period: float) -> list:
    """A circle of `radius` in the x-y plane that starts at f(theta(0)) (section 6.6 computes
    r_d from the exact kinematics), through it at t = 0."""
    r0 = start_position(fields)
    w = 2 * sp.pi / period
    centre = [sp.Float(float(r0[0]) - radius, 17), sp.Float(float(r0[1]), 17), sp.Float(float(r0[2]), 17)]
    return [centre[0] + radius * sp.cos(w * t), centre[1] + radius * sp.sin(w * t), centre[2]]
