"""Models of any size, for measuring how the generator scales (`lnoc bench --generator`).

chain(n): the n-state chain of issue 23, state feedback as the shipped `linear` example
(phi_f = x, phi_g = 1, every element of Wf^ and Wg^ learnt: n^2 + n estimates),

    x1' = x2,  x2' = -x1 - x2 + x3 + u,  xk' = -xk + x1 (k = 3..n),  y = x1

(n = 2: x2' = -x1 - x2 + u), relative degree 2, started at the true A and B.
network(N): the model-free example ch4_sim (4.27) with a sigmoid network of N neurons.

Each size is also a model reference of its own, `lnoc_codegen.scaling:chain30` or
`lnoc_codegen.scaling:network1000`, so `lnoc generate lnoc_codegen.scaling:chain30` is the
command the benchmark times.
"""
from __future__ import annotations

import re

import sympy as sp

from lnoc_codegen.examples import ch4_sim
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, StateAux, t

STATES = (2, 5, 10, 20, 30, 40)      # the benchmark's chain sizes
NEURONS = (10, 100, 300, 1000)       # the benchmark's network sizes


def chain(seed: int = 0, n: int = 30, **overrides) -> LnocModel:
    """The n-state chain model (n >= 2) with state feedback; seed unused (the estimates start
    at the truth, so every size is the same problem)."""
    if not isinstance(n, int) or n < 2:
        raise ValueError(f"chain: n = {n!r}, give an integer >= 2")
    xs = list(sp.symbols(f"x1:{n + 1}", real=True))
    u = sp.Symbol("u", real=True)
    f = [xs[1], -xs[0] - xs[1] + (xs[2] if n > 2 else 0)] + [-xs[k] + xs[0] for k in range(2, n)]
    A = [[float(sp.diff(fi, x)) for x in xs] for fi in f]
    B = [[0], [1]] + [[0]] * (n - 2)
    plant = Plant(states=xs, input=[u], f=f, g=B, output=[xs[0]], x0=[0.0] * n, doc="issue 23's chain")
    aux = StateAux(phi_f=xs, phi_g=[[1]], Kx=[3.0] * n, Kf=[30.0] * n, Kg=[30.0] * n, Wf_0=A,
                   Wg_0=[[float(b) for b in row] for row in B])
    args = dict(name=f"chain{n}", h=1e-3, plant=plant, relative_degree=2,
                reference=[sp.sin(t / 2) + sp.Rational(1, 2)], aux=aux,
                law=LnocLaw(T=0.2, Q=1, R=0, nu=1e-6), saturation=10.0, doc=__doc__)
    args.update(overrides)
    return LnocModel(**args)


def network(seed: int = 0, neurons: int = 256, **overrides) -> LnocModel:
    """ch4_sim with `neurons` neurons, named network<neurons>."""
    return ch4_sim.build(seed=seed, neurons=neurons, **{"name": f"network{neurons}", **overrides})


def __getattr__(name: str):
    """chain<n> and network<N> as builders: the model references of the benchmark."""
    match = re.fullmatch(r"(chain|network)([1-9][0-9]*)", name)
    if match is None:
        raise AttributeError(name)
    size = int(match.group(2))
    if match.group(1) == "chain":
        def build(seed: int = 0, **overrides) -> LnocModel:
            return chain(seed, n=size, **overrides)
    else:
        def build(seed: int = 0, **overrides) -> LnocModel:
            return network(seed, neurons=size, **overrides)
    build.__name__ = name
    return build
