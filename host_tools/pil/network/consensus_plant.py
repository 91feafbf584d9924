"""The boards and plants of a consensus model (family "consensus", chapter 5) for the networked
PIL: one board per agent, its neighbours the graph's; its sensor frame carries its own state
x, x', .., x^(sigma-1), its frame that state and its u (docs/network-pil.md)."""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.families.consensus import fingerprint

from .build import DEFAULT_BAUD, Board, Frames, Plant, ccode


def frames(model) -> Frames:
    deg = max(len(model.graph.neighbours(i)) for i in range(len(model.agents)))
    return Frames(model.sigma, 1, deg, DEFAULT_BAUD)


def _state_index(model) -> dict:
    """plant state symbol -> (agent 0-based, derivative order)."""
    return {sp.sympify(s): (i, j) for i, a in enumerate(model.agents) for j, s in enumerate(a.states)}


def _fill(model, program) -> list[str]:
    """Each input of the agent's struct from the frame it is measured in (program.sensors: input
    name -> plant state symbol): its own sensor frame or a neighbour's frame."""
    i = program.meta["agent"] - 1
    nbs = [k - 1 for k in program.meta["neighbours"]]
    where = _state_index(model)
    out = []
    for sig in program.inputs:
        agent, j = where[sp.sympify(program.sensors[sig.name])]
        out.append(("(own)", j) if agent == i else (f"(nb)[{nbs.index(agent)}]", j))
    return out


def boards(model, programs) -> list[Board]:
    return [Board(p, p.meta["agent"], list(p.meta["neighbours"]), _fill(model, p), ["u"]) for p in programs]


def _rhs(agent) -> list[str]:
    """dx = [x', x'', .., omega . phi(x) + (b . varphi(x)) u]."""
    xs = [sp.Symbol(f"x[{j}]") for j in range(agent.sigma)]
    u = sp.Symbol("u[0]")
    top = (agent.drift() + agent.gain() * u).xreplace(dict(zip(agent.states, xs)))
    return [f"dx[{j}] = x[{j + 1}];" for j in range(agent.sigma - 1)] + [f"dx[{agent.sigma - 1}] = {ccode(top)};"]


def plant(model, programs) -> Plant:
    n, sigma = len(model.agents), model.sigma
    return Plant(model.name, fingerprint(model), float(model.h), sigma, sigma, 1,
                 x0=[[float(v) for v in a.x0] for a in model.agents], rhs=[_rhs(a) for a in model.agents],
                 sense=[[f"y[{j}] = x[{j}];" for j in range(sigma)] for _ in range(n)],
                 neighbours=[[k + 1 for k, _ in model.graph.neighbours(i)] for i in range(n)])
