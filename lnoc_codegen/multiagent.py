"""What a control engineer writes for chapter 5: n heterogeneous agents of order sigma on an
undirected graph, driven to consensus by the near-optimal protocol (5.5) or (5.13).

Agent i (section 5.3's form, which (5.15) is):

    x_i^(sigma) = omega_i . phi_i(x_i) + (b_i . varphi_i(x_i)) u_i,   x_i = [x_i, x_i', ..., x_i^(sigma-1)]

omega_i, b_i are the true parameters (the plant the host tools simulate); the controller
learns them (protocol "adaptive", (5.13) with the auxiliary system (5.11)) or is given them
(protocol "nominal", (5.5): the same law with the estimates held at the true values and no
auxiliary system).  The code generator emits one controller per agent whose inputs are the
agent's own state and its neighbours' states (families/consensus.py); nothing is central.

Agents are numbered 1..n in names (`<model>_a3` is agent 3's controller, `n5_x` its
neighbour 5's x), 0..n-1 in Python lists (`Graph.edges`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import sympy as sp

from lnoc_codegen.model import SystemModel, strict

PROTOCOLS = ("adaptive", "nominal")


@strict
@dataclass
class Graph:
    """An undirected communication graph on n agents: edges (i, j), 0-based, each once;
    weights a_ij > 0 per edge (default 1).  L = D - A, the Laplacian of section 5.1.

    n: the number of agents.  edges: the pairs (i, j), 0-based, each once.
    weights: a_ij > 0 per edge (default 1 each).  doc: free text."""

    n: int
    edges: Sequence[tuple]
    weights: Optional[Sequence[float]] = None
    doc: str = ""

    def weight_list(self) -> list[float]:
        return [1.0] * len(self.edges) if self.weights is None else [float(w) for w in self.weights]

    def laplacian(self) -> np.ndarray:
        L = np.zeros((self.n, self.n))
        for (i, j), w in zip(self.edges, self.weight_list()):
            L[i, j] -= w
            L[j, i] -= w
            L[i, i] += w
            L[j, j] += w
        return L

    def neighbours(self, i: int) -> list[tuple[int, float]]:
        """(k, a_ik) of agent i's neighbours, by k."""
        out = [(j if a == i else a, w) for (a, j), w in zip(self.edges, self.weight_list()) if i in (a, j)]
        return sorted(out)


@strict
@dataclass
class Agent:
    """One agent: its state symbols [x, x', .., x^(sigma-1)], the basis phi (drift) and
    varphi (input gain) in those symbols, the true omega and b, and x(0).

    states: [x, x', .., x^(sigma-1)], sympy symbols.  phi: the drift's basis functions;
    varphi: the input gain's.  omega, b: their true weights (the simulated agent's).
    x0: the agent's initial state.  doc: free text."""

    states: Sequence[sp.Symbol]
    phi: Sequence
    varphi: Sequence
    omega: Sequence[float]
    b: Sequence[float]
    x0: Sequence[float]
    doc: str = ""

    @property
    def sigma(self) -> int:
        return len(self.states)

    def drift(self):
        return sum(sp.sympify(w) * sp.sympify(p) for w, p in zip(self.omega, self.phi))

    def gain(self):
        return sum(sp.sympify(w) * sp.sympify(p) for w, p in zip(self.b, self.varphi))


@strict
@dataclass
class ConsensusAux:
    """The sliding-mode auxiliary system (5.10)/(5.11), the same for every agent except the
    initial estimates: gamma, nu = [nu_0 .. nu_(sigma-1)] with nu_(sigma-1) = 1, K1 and K2
    (the diagonal gains k_1ii, k_2ii: one number for all agents, or one per agent),
    omega_0 and b_0 (one list per agent), scheme "implicit" (default: a backward-Euler step
    of the learning, stable for any gain; blocks/sliding_aux.py) or "euler" (the thesis).
    b_box: (lo, hi) with 0 < lo, a box every element of b^_i is projected onto after each
    step (beyond the thesis: section 5.1's g_i > 0 as prior knowledge, so that the law's
    division by b^_i . varphi_i never meets zero; docs/consensus.md); None: none (the thesis).

    gamma: the damping of the s-dynamics (5.10), 1/s.  nu: the sliding polynomial's coefficients.
    K1, K2: the learning gains of omega^ and b^.  omega_0, b_0: the initial estimates, one list per agent.
    scheme: "implicit" (default) or "euler"."""

    gamma: float
    nu: Sequence[float]
    K1: object
    K2: object
    omega_0: Sequence[Sequence[float]]
    b_0: Sequence[Sequence[float]]
    scheme: str = "implicit"
    b_box: Optional[tuple] = None

    def per_agent(self, gain, i: int) -> float:
        return float(gain[i]) if isinstance(gain, (list, tuple)) else float(gain)


@strict
@dataclass
class ConsensusModel(SystemModel):
    """n agents, their graph, the protocol (T of (5.2), zeta of Q = zeta I) and, for the
    adaptive protocol, the auxiliary system.  saturation: |u_i| <= saturation (None: none).
    nu_reg: the law divides by b^ . varphi; with nu_reg > 0 it uses M / (M^2 + nu_reg)
    instead (Remark 1 of chapter 3, Tikhonov), which never divides by zero.

    name: the model's name (the agents' controllers are name_a1 .. name_an).  h: the sampling
    period, s.  agents: the Agent list.  graph: the Graph.  T: the window of J (5.2), s.
    zeta: the weight Q = zeta I.  protocol: "adaptive" (5.13) or "nominal" (5.5, the true omega, b).
    aux: the ConsensusAux of the adaptive protocol.  epsilon: chi_1 = n epsilon of Theorem 1
    (any epsilon > 0).  doc: free text.  source: set by the loader (where the model came from)."""

    family = "consensus"

    name: str
    h: float
    agents: Sequence[Agent]
    graph: Graph
    T: float
    zeta: float = 1.0
    protocol: str = "adaptive"
    aux: Optional[ConsensusAux] = None
    saturation: Optional[float] = None
    nu_reg: float = 0.0
    epsilon: float = 1.0  # chi_1 = n epsilon of Theorem 1 (any epsilon > 0)
    doc: str = ""
    source: object = field(default=None, repr=False, compare=False)

    @property
    def sigma(self) -> int:
        return self.agents[0].sigma

    def agent_name(self, i: int) -> str:
        return f"{self.name}_a{i + 1}"
