"""Chapter 6: the kinematic control of a redundant manipulator by the adaptive projection
neural network (6.9), as a model the engineer writes (the family is families/projection.py).

The plant is kinematic, theta' = u (joint velocities commanded), r = f(theta) the end-effector
position from the D-H table.  The controller measures theta and r (Remark 5: a motion-capture
system), learns the link parameters that enter the Jacobian (J = W phi(theta), Property 1) and
resolves the redundancy as the QP (6.4): min u^T A u / 2 + b^T u subject to J u = r_d' +
zeta (r_d - r) and u in the joint-velocity box Omega (with the joint-angle limits folded in
by Remark 3).  docs/manipulator.md says what differs from the thesis and why.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

from lnoc_codegen.model import SystemModel, strict

SCHEMES = ("iteration", "euler")
EXCITATIONS = ("output", "null")


@strict
@dataclass
class ManipulatorModel(SystemModel):
    """An n-joint arm whose end-effector position (m = 3) follows `path`.

    dh: rows (a_i, alpha_i, d_i), the joint angle theta_i being the variable; a_i and d_i are
        numbers or names of `params`, alpha_i numbers (rad).
    params: name -> true value (m) of every named link parameter: the plant's, and the
        controller's for the ones not in `unknown`.
    unknown: the learnt parameters (those the Jacobian depends on); nominal: their initial
        estimates W^(0) (Remark 9: the nominal values), which the nominal PNN (6.8) keeps.
    path: r_d(t), three sympy expressions in lnoc_codegen.model.t (periodic parts on phases).
    theta0: theta(0), rad.  qdot_min / qdot_max: eta^- / eta^+ (rad/s), the box Omega.
    gamma: 0 for the minimum-velocity-norm index (b = 0), > 0 for the repetitive-motion one
        (b = gamma (theta - theta(0))).  A: the diagonal of A (default 1 for every joint).
    theta_limits: optional (lo, hi) per joint (rad), folded into Omega by Remark 3 with gain
        k_limit: eta^- = max(qdot_min, -k (theta - lo)), eta^+ = min(qdot_max, -k (theta - hi)).
    epsilon: the network's time constant of (6.8)/(6.9) (the thesis: 1e-4 s).  scheme
        "iteration" (default): per step, `iterations` sweeps of the preconditioned projection
        iteration the network converges to (blocks/projection_net.py), relaxation `relax` in
        (0, 2), regularisation `delta`; "euler": explicit Euler of (6.9a,b) at h, which is
        stable only for epsilon above the bound `lnoc check` prints.
    nu: the learning gain of (6.9c) (the thesis: 1e4; 300 keeps the sampled law's rounding
        within the float tolerance, docs/manipulator.md).  sigma: the deviation (rad/s) of the
        exciting signal rho of (6.9d) (a multi-sine here; the thesis: 0.001).  excitation
        "output": u = u-check + rho as (6.9d); "null": rho enters the index's linear term
        (b - rho), so the network moves it into the null space of J^ and the end effector does
        not feel it once J^ is right (beyond the thesis).  adaptive False: the nominal PNN
        (6.8), W fixed at `nominal` and no excitation.
    lambda0: lambda(0) (default 0).
    plant_params: simulation only: name -> value or expression in t of a parameter of the
        true arm that changes while it runs (Remark 7: a tool change, a welding rod that wears).
    seconds, final_window: what the SIL runs and where it measures the tracking error.

    name: the model's name (its controller's C prefix).  h: the sampling period, s.
    zeta: the gain of the position error e+ = (1 - zeta h) e (Remark 2), 1/s.
    k_limit: the gain of the joint-limit conversion above, 1/s.
    scheme: "iteration" (default) or "euler", as above.  iterations: sweeps of the projection
    iteration per step.  relax: its relaxation, in (0, 2).  delta: its regularisation.
    excitation: "output" or "null", as above.  adaptive: False for the nominal PNN (6.8).
    doc: free text.  source: set by the loader (where the model came from).
    """

    family = "projection"

    name: str
    h: float
    dh: Sequence[Sequence[Any]]
    params: dict
    unknown: Sequence[str]
    nominal: dict
    path: Sequence[Any]
    theta0: Sequence[float]
    qdot_min: Sequence[float]
    qdot_max: Sequence[float]
    zeta: float
    gamma: float = 0.0
    A: Optional[Sequence[float]] = None
    theta_limits: Optional[Sequence[Sequence[float]]] = None
    k_limit: float = 1.0
    epsilon: float = 1e-4
    scheme: str = "iteration"
    iterations: int = 2
    relax: float = 1.0
    delta: float = 1e-6
    nu: float = 300.0
    sigma: float = 0.03
    excitation: str = "output"
    adaptive: bool = True
    lambda0: Optional[Sequence[float]] = None
    plant_params: Optional[dict] = None
    seconds: float = 20.0
    final_window: float = 2.0
    doc: str = ""
    source: object = field(default=None, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.dh)

    def weights(self) -> list[float]:
        """The diagonal of A."""
        return [1.0] * self.n if self.A is None else [float(a) for a in self.A]

    def true_values(self, at: float = 0.0) -> dict:
        """The learnt parameters' true values at time `at` (plant_params may change them), by
        the estimates' names W_<param>: what the SIL compares the estimates with."""
        import sympy as sp

        from lnoc_codegen.model import t

        out = {}
        for p in self.unknown:
            v = (self.plant_params or {}).get(p, self.params[p])
            out[f"W_{p}"] = float(sp.sympify(v).subs(t, at))
        return out

    def fingerprint(self) -> str:
        """A short hash of everything that shapes the generated code."""
        import hashlib

        skip = {"source", "plant_params", "seconds", "final_window", "doc"}
        text = repr(sorted((k, repr(v)) for k, v in self.__dict__.items() if k not in skip))
        return hashlib.sha256(text.encode()).hexdigest()[:12]
