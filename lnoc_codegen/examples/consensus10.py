"""Ten heterogeneous third-order agents of section 5.4, (5.15), driven to consensus.

    x1''' = 3 x1 sin x1 + 8 x1'' + 10 u1          x6'''  = 6 x6'^2 - 2 x6 + 14 u6
    x2''' = 8 cos(x2') x2 - 3 x2'' + 12 u2        x7'''  = 2 cos x7 - 3 x7' + 9 u7
    x3''' = 2 x3 x3'' - 2 x3' + 4 sin x3'' + 7 u3 x8'''  = 9 sin x8 + 18 u8
    x4''' = 2 sin x4 + 9 u4                       x9'''  = 7 sin x9' + 4 x9 x9' + 15 u9
    x5''' = -3 x5'' sin x5' + 4 x5 + 5 u5         x10''' = 2 x10 x10' + 6 u10

The thesis's settings: gamma = 6, K1 = K2 = 8 I, nu = [6, 5, 1], Q = I (zeta = 1), the
initial estimates of omega_i and b_i drawn from (0, 5) (here with the seed), T swept
(Figure 5.4); the issue's T = 2.

Not in the text, chosen here (docs/consensus.md):
- the graph.  Figure 5.2 is not reproduced in the text; the default is a ring 1-2-..-10-1
  plus three chords 1-6, 3-8, 5-10 (lambda_2 = 1.065, lambda_n = 5.473).  `graph="ring"`
  and `graph="path"` are the other shipped options, or pass any Graph;
- x(0): the agents start at the x_i(0) below (in [-1.5, 1.5]), at rest;
- a box b^_i in [2, 100] (beyond the thesis, `b_box=None` removes it).  The draws from (0, 5)
  put b_i / b^_i up to ~30 (b_i is 5..18): the law's effective feedback gain is then too high
  for 100 Hz sampling and the loop diverges within a second (seed 0); section 5.1's g_i > 0,
  with a lower bound, is the prior knowledge the box uses;
- the step: h = 10 ms (100 Hz).  In the ten-board PIL (docs/network-pil.md) a board receives
  its sensor frame and one 24-byte frame per neighbour each period, 92 bytes at degree 3: 40 %
  of a 250,000-baud line in 10 ms (115,200 baud would be 88 %, refused); at 1 ms nothing fits.
- the auxiliary system's learning takes the implicit step (blocks/sliding_aux.py): with
  K = 8 and |phi|^2 up to ~100 along the run, explicit Euler needs h G < gamma.

With T = 2 and this graph, T is above Remark 2's bound 1.873 s: L0 is indefinite, so J(t) of
(5.2) is not a performance index at T = 2 (reported by `lnoc check`); the protocol is
stable (Theorem 1: every mode of (5.7) is in the left half-plane, and under sampling at h).

With the thesis's gamma = 6 the estimates learn slowly once the agents gather: near
agreement s ~ W~ phi / gamma, so W^' = -K s phi moves at K phi^2 / gamma, and phi is small at
the agreed value.  The spread at 30 s is 0.062 (seed 0; 0.014 .. 0.15 over seeds 0-9); the
variant gamma = 2 learns three times faster (docs/consensus.md).
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen.multiagent import Agent, ConsensusAux, ConsensusModel, Graph

N = 10
SIGMA = 3
X0 = [1.0, -0.75, 1.5, -1.25, 0.5, -1.5, 1.25, -0.25, 0.75, -0.5]
B_BOX = (2.0, 100.0)


def _agent(i: int) -> Agent:
    """Agent i (1-based, as (5.15)): its basis and true parameters."""
    x, dx, ddx = sp.symbols(f"x{i} x{i}_d1 x{i}_d2", real=True)
    table = {
        1: ([x * sp.sin(x), ddx], [3, 8], 10),
        2: ([sp.cos(dx) * x, ddx], [8, -3], 12),
        3: ([x * ddx, dx, sp.sin(ddx)], [2, -2, 4], 7),
        4: ([sp.sin(x)], [2], 9),
        5: ([ddx * sp.sin(dx), x], [-3, 4], 5),
        6: ([dx**2, x], [6, -2], 14),
        7: ([sp.cos(x), dx], [2, -3], 9),
        8: ([sp.sin(x)], [9], 18),
        9: ([sp.sin(dx), x * dx], [7, 4], 15),
        10: ([x * dx], [2], 6),
    }
    phi, omega, b = table[i]
    return Agent(states=[x, dx, ddx], phi=phi, varphi=[1], omega=[float(w) for w in omega], b=[float(b)],
                 x0=[X0[i - 1], 0.0, 0.0], doc=f"agent {i} of (5.15)")


GRAPHS = {
    "ring_chords": Graph(N, [(i, (i + 1) % N) for i in range(N)] + [(0, 5), (2, 7), (4, 9)],
                         doc="ring 1-2-..-10-1 plus chords 1-6, 3-8, 5-10"),
    "ring": Graph(N, [(i, (i + 1) % N) for i in range(N)], doc="ring 1-2-..-10-1"),
    "path": Graph(N, [(i, i + 1) for i in range(N - 1)], doc="path 1-2-..-10"),
}


def aux(seed: int, scheme: str = "implicit", b_box=B_BOX, gamma: float = 6.0) -> ConsensusAux:
    """The thesis's auxiliary system; the initial estimates drawn from (0, 5) with the seed, those
    of b_i then projected onto b_box (what the box does to them at the first step anyway)."""
    rng = np.random.default_rng(seed)
    agents = [_agent(i) for i in range(1, N + 1)]
    omega_0 = [[float(v) for v in rng.uniform(0.0, 5.0, size=len(a.omega))] for a in agents]
    b_0 = [[float(v) for v in rng.uniform(0.0, 5.0, size=len(a.b))] for a in agents]
    if b_box is not None:
        b_0 = [[min(max(v, b_box[0]), b_box[1]) for v in row] for row in b_0]
    return ConsensusAux(gamma=gamma, nu=[6.0, 5.0, 1.0], K1=8.0, K2=8.0, omega_0=omega_0, b_0=b_0, scheme=scheme,
                        b_box=b_box)


VARIANTS = {"nominal protocol (5.5)": {"overrides": {"protocol": "nominal"}},
            "adaptive, gamma = 2": {"overrides": {"gamma": 2.0}}}

# T swept as Figure 5.4 does (J(t) of (5.2) per T; above Remark 2's bound J is not defined)
T_SWEEP = (0.5, 1.0, 1.5, 2.0)

# the true values of the estimates are the agents' own omega, b (families/consensus.true_values)
SCENARIO = dict(seconds=30.0, final_window=5.0, substeps=10)


def build(seed: int = 0, graph: str = "ring_chords", scheme: str = "implicit", b_box=B_BOX, gamma: float = 6.0,
          **overrides) -> ConsensusModel:
    if isinstance(graph, str) and graph not in GRAPHS:
        from lnoc_codegen.errors import ModelError

        raise ModelError("graph", f"unknown graph {graph!r}", f"use one of {sorted(GRAPHS)} or pass a Graph")
    args = dict(name="consensus10", h=0.01, agents=[_agent(i) for i in range(1, N + 1)],
                graph=GRAPHS[graph] if isinstance(graph, str) else graph, T=2.0, zeta=1.0,
                protocol="adaptive", aux=aux(seed, scheme, b_box, gamma), doc=__doc__)
    args.update(overrides)
    return ConsensusModel(**args)
