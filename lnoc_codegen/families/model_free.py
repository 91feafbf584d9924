"""Chapter 4: model-free LNOC with a sigmoid network.

reference -> differentiator -> network (loop) -> law -> saturation -> auxiliary system.

The law solves (4.15) for u.  Solving it gives
    u = (sum_i g_i (y_r^(i) - y^(i)) + y_r^(rho) - F_nn) / F'_nn,
    g_i = T^i (2 rho + 1) rho! / ((rho + 1 + i) i! T^rho),
the same as (3.13) with W1 phi1 -> F_nn and W2 phi2 -> F'_nn; the printed (4.16)
(and (4.22)) carry a leading minus and a flipped sign on the error terms that the
derivation from (4.12) does not give (see docs/model-free.md).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import sympy as sp

from lnoc_codegen import __version__, design, ir
from lnoc_codegen.blocks import law, saturation, sigmoid_net, sliding_aux
from lnoc_codegen.blocks.common import num, real
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families.common import finish, output_front, sensors, tunable
from lnoc_codegen.model import LnocLaw, LnocModel, SigmoidNetworkAux, Y
from lnoc_codegen.validate import Facts, is_number, number, numbers, output_feedback, validate_robust


NAME = "model_free"
AUX_TYPES = (SigmoidNetworkAux,)


def validate(model: LnocModel) -> Facts:
    # the output-feedback checks (relative degree, reference, differentiator, T), then the network's
    facts = output_feedback(model, NAME, check_aux=False)
    a: SigmoidNetworkAux = model.aux
    l = a.neurons
    if l < 1:
        raise ModelError("aux.bias", f"the network has {l} neurons", "give at least one neuron (l >= 1)")
    n = len(a.inputs)
    if len(a.w_in) != l or any(len(r) != n for r in a.w_in):
        raise ModelError("aux.w_in", f"must be {l} x {n} (neurons x inputs)", f"give {l} rows of {n} weights")
    for field, vals in (("aux.sharpness", a.sharpness), ("aux.wo_0", a.wo_0), ("aux.wpo_0", a.wpo_0)):
        if len(vals) != l:
            raise ModelError(field, f"has {len(vals)} values for {l} neurons", f"give {l}, one per neuron")
    for i, row in enumerate(a.w_in):
        numbers(f"aux.w_in[{i}]", row, n)
    for fld in ("bias", "sharpness", "wo_0", "wpo_0"):
        numbers(f"aux.{fld}", getattr(a, fld), l, ", one per neuron")
    if not (is_number(a.d0) and a.d0 > 0 and math.isfinite(a.d0)):
        raise ModelError("aux.d0", f"must be > 0, got {a.d0!r}", "give the known lower bound of L_g L_f^(rho-1) h, e.g. 1e-4")
    number("aux.lam", a.lam, 0.0)
    number("aux.gamma", a.gamma, 0.0)
    numbers("aux.alpha", a.alpha, facts.rho, " (alpha_0 .. alpha_{rho-1})")
    if a.yhat0 is not None:
        numbers("aux.yhat0", a.yhat0, facts.rho, ", one per output derivative")
    if a.scheme not in sliding_aux.SCHEMES:
        raise ModelError("aux.scheme", f"unknown scheme {a.scheme!r}", f"use one of {sliding_aux.SCHEMES}")
    if a.activation not in ("bipolar", "linear"):
        raise ModelError("aux.activation", f"unknown {a.activation!r}", "use 'bipolar' or 'linear'")
    if not isinstance(model.law, LnocLaw):
        raise ModelError("law", "the model-free family needs an LnocLaw", "use LnocLaw(T=...)")
    validate_robust(a.robust, estimate_table(model), float(model.h), ball=False)
    fp0 = initial_input_gain(model)
    if fp0 < a.d0:
        raise ModelError("aux.wpo_0", f"F'_nn(x(0)) = {fp0:.4g} is below d0 = {a.d0:g} (Theorem 1)",
                         "draw w'_o(0) so that w'_o(0) . sigma(x(0)) >= d0, e.g. all positive")
    return facts


def check(model: LnocModel, facts: Facts) -> design.DesignReport:
    rep = design.check_common(model, facts.rho)
    design.check_sliding(rep, model.aux.alpha, model.aux.lam, float(model.h))
    sat = float(model.saturation) if model.saturation else None
    design.check_robust(rep, model.aux.robust, estimate_table(model), float(model.h), float(model.aux.lam),
                        sup_phi={"net_wo": 1.0, "net_wpo": sat})  # 0 < sigma_j < 1, |u| <= saturation
    return rep


def estimate_table(model: LnocModel, facts: Facts | None = None) -> dict:
    """name -> (initial values, gain, learnt) of the network's learnt output weights (one
    list per array)."""
    a = model.aux
    return {"net_wo": ([float(v) for v in a.wo_0], float(a.gamma), True),
            "net_wpo": ([float(v) for v in a.wpo_0], float(a.gamma), True)}


def float_floor_safe(d0: float) -> float:
    """The smallest float32 >= d0, as a double: the literal the law floors F' at, so that
    F'_used >= d0 holds in the float build as well as in the double one (the nearest
    float to 1e-4 is 9.99999975e-05, below the bound Theorem 1 keeps)."""
    f = np.float32(d0)
    if float(f) < float(d0):
        f = np.nextafter(f, np.float32(np.inf))
    return float(f)


def initial_input_gain(model: LnocModel) -> float:
    """F'_nn(x(0)) with w'_o(0): Theorem 1 needs it >= d0."""
    a = model.aux
    subs = {sp.sympify(k): sp.sympify(e) for k, e in model.state_map.items()}
    x0 = dict(zip(model.plant.states, model.plant.x0))
    y0 = {Y[0]: sp.sympify(model.plant.output).subs(x0)}
    y0.update({Y[j]: 0.0 for j in range(1, 4)})  # differentiators start at 0
    z = [float(sp.sympify(e).xreplace(subs).subs(x0).subs(y0)) for e in a.inputs]
    act = np.asarray(a.w_in, float) @ np.asarray(z) - np.asarray(a.bias, float)
    sig = 1.0 / (1.0 + np.exp(-np.asarray(a.sharpness, float) * act))
    return float(np.dot(a.wpo_0, sig))


def compose(model: LnocModel, facts: Facts | None = None) -> ir.StepProgram:
    facts = facts or validate(model)
    rho = facts.rho
    a: SigmoidNetworkAux = model.aux

    front = output_front(model, rho)
    inputs, states, blocks, ys, k, phases, refs = (front.inputs, front.states, front.blocks, front.ys, front.k,
                                                   front.phases, front.refs)

    subs = {sp.sympify(x): sp.sympify(e) for x, e in model.state_map.items()}
    z = [sp.sympify(e).xreplace(subs) for e in a.inputs]
    for x in model.plant.states:
        if any(x in e.free_symbols for e in z):
            inputs.append(ir.Signal(str(x), x, f"measured plant state {x}", front.units.get(str(x), "")))
    nspec = sigmoid_net.NetworkSpec(w_in=a.w_in, bias=a.bias, sharpness=a.sharpness, wo_0=a.wo_0, wpo_0=a.wpo_0)
    net = sigmoid_net.build(nspec, z=z)
    blocks.append(net)
    F, Fp, S = (sym for sym, _ in net.sums)

    L = model.law
    lspec = law.LawSpec(rho=rho, T=tunable(model, "law.T", L.T), regularisation="none")  # F' is kept >= d0 below, no regularisation
    lblock, u_raw = law.build_given(lspec, ref=refs, ys=ys, f1=F, M=real("Fp_used"),
                                    doc=f"LNOC law (4.15) solved for u, rho = {rho}, T = {L.T:g}, F' >= d0 = {a.d0:g}")
    d0 = num(float_floor_safe(a.d0))  # >= d0 in the float build too (the chip's arithmetic)
    proj_cond = Fp < d0
    lblock.assigns.insert(0, (real("Fp_used"), sp.Piecewise((d0, proj_cond), (Fp, True))))
    proj = lblock.assign(real("net_proj"), sp.Piecewise(((d0 - Fp) / S, proj_cond), (0, True)))
    blocks.append(lblock)
    if model.saturation is not None:
        sblock, u = saturation.build(u_raw, tunable(model, "saturation", model.saturation))
    else:
        sblock = ir.Block("saturation", "no saturation")
        u = sblock.assign(real("u"), u_raw)
    blocks.append(sblock)

    order = rho
    yhat = [real(f"aux_yhat{i}") for i in range(order)]
    y0 = list(a.yhat0) if a.yhat0 is not None else [0.0] * order
    states += [ir.State(str(s), s, float(v), f"auxiliary y^({i}) (4.13)") for i, (s, v) in enumerate(zip(yhat, y0))]
    # the network's learning gain on s: d/dt (F + F' u) = -gamma ||sigma||^2 (1 + u^2) s
    energy = num(a.gamma) * S * (1 + u * u)
    # no W1, W2: the learnt weights are the network's, F_nn and F'_nn stand for W1 phi1, W2 phi2
    mods = sliding_aux.Modifications.of(a.robust)
    aspec = sliding_aux.SlidingAuxSpec(rho=rho, order=order, alpha=a.alpha, lam=a.lam, h=model.h, scheme=a.scheme,
                                       activation=a.activation, robust=dataclasses.replace(mods, sigma=0.0, e_mod=0.0))
    ablock, s, s_learn = sliding_aux.build(aspec, ys=ys, yhat=yhat, u=u, f1=F, M=real("Fp_used"), energy=energy)
    ablock.doc = f"auxiliary system (4.13), lambda = {a.lam:g}, gamma = {a.gamma:g}, phi = {a.activation}, {a.scheme}"
    blocks.append(ablock)
    rob = a.robust
    sigmoid_net.learning(net, s=s_learn, u=u, proj=proj, h=model.h, gamma=a.gamma, robust=mods, signals=ablock,
                         box={k: tuple(map(float, v)) for k, v in ((rob.box or {}) if rob else {}).items()},
                         nominal=dict((rob.nominal or {}) if rob else {}))

    outputs = [ir.Signal("u", u, "applied input (saturated)", front.u_unit),
               ir.Signal("u_raw", u_raw, "law output", front.u_unit)]
    outputs += [ir.Signal(str(r), r, f"y_d^({j})", front.unit_of_derivative(j)) for j, r in enumerate(refs)]
    outputs += [ir.Signal(f"dy{j}", Y[j], f"y^({j}) used by the law", front.unit_of_derivative(j))
                for j in range(1, rho)]
    outputs += [ir.Signal("s", s, "sliding variable"), ir.Signal("F_nn", F, "F_nn (4.16)"),
                ir.Signal("Fp_nn", Fp, "F'_nn (4.16) before the projection"),
                ir.Signal("Fp_used", real("Fp_used"), "input gain the law divides by (>= d0)"),
                ir.Signal("sigma2", S, "||sigma||^2 of the hidden layer")]
    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=states, phases=phases,
        blocks=blocks, tick=k, u_max=float(model.saturation or 0.0),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": rho,
              "law": "LnocLaw", "family": "model_free", "d0": a.d0},
        sensors=sensors(model, inputs),
    )
    prog.learning.append(("s (4.13)", model.h * energy, float(a.lam)))
    # what the output weights learn from, per neuron (host tools: the excitation of the regressor)
    prog.meta["regressors"] = [{"loop": "s (4.13)", "damping": float(a.lam),
                                "estimates": [["net_wo", float(a.gamma), str(net.sigma)],
                                              ["net_wpo", float(a.gamma), str(net.sigma * u)]]}]
    return finish(prog, model)
