"""Stage 2: compose a validated model into a StepProgram (the blocks in order),
then discretise it (stage 3).

reference -> differentiator -> law -> saturation -> auxiliary system.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import __version__, ir
from lnoc_codegen.blocks import differentiator, law, pid, reference, saturation, sliding_aux
from lnoc_codegen.blocks.common import nfloat, real
from lnoc_codegen.model import LnocLaw, LnocModel, Measured, Y
from lnoc_codegen.discretise import discretise
from lnoc_codegen.symbolic import reference_derivatives
from lnoc_codegen.validate import validate


def compose(model: LnocModel) -> ir.StepProgram:
    """Pick the family from the auxiliary system, then compose."""
    from lnoc_codegen.model import SigmoidNetworkAux, StateAux

    if isinstance(model.aux, StateAux):
        from lnoc_codegen.families import state_feedback

        return state_feedback.compose(model)
    if isinstance(model.aux, SigmoidNetworkAux):
        from lnoc_codegen.families import model_free

        return model_free.compose(model)
    return compose_sliding_mode(model)


def compose_sliding_mode(model: LnocModel) -> ir.StepProgram:
    """Chapter 3 (and its PID baseline): output feedback, sliding-mode auxiliary system."""
    facts = validate(model)
    rho = facts["rho"]
    front = output_front(model, rho)
    inputs, states, blocks, ys, k, phases, refs = (front.inputs, front.states, front.blocks, front.ys, front.k,
                                                   front.phases, front.refs)
    outputs = [ir.Signal(str(r), r, f"y_d^({j})") for j, r in enumerate(refs)]
    outputs += [ir.Signal(f"dy{j}", Y[j], f"y^({j}) used by the law") for j in range(1, rho)]

    # states that basis functions need: mapped onto Y, or measured
    aux = model.aux
    subs = {sp.sympify(x): sp.sympify(e) for x, e in model.state_map.items()}
    measured_states = []

    def controller_expr(e):
        e = sp.sympify(e).xreplace(subs)
        for x in model.plant.states:
            if x in e.free_symbols and x not in measured_states:
                measured_states.append(x)
        return e

    if isinstance(model.law, LnocLaw):
        phi1 = raw_phi1 = [controller_expr(e) for e in aux.phi1]
        phi2 = raw_phi2 = [controller_expr(e) for e in aux.phi2]
        for x in measured_states:
            inputs.append(ir.Signal(str(x), x, f"measured plant state {x}"))
        W1 = [real(f"W1_0_{i}") for i in range(len(phi1))]
        W2 = [real(f"W2_0_{i}") for i in range(len(phi2))]
        adapt1 = list(aux.W1_adapt) if aux.W1_adapt is not None else [True] * len(W1)
        adapt2 = list(aux.W2_adapt) if aux.W2_adapt is not None else [True] * len(W2)
        for w, v, a in zip(W1, aux.W1_0, adapt1):
            states.append(ir.State(str(w), w, float(v), "estimate of W1 (3.8)" if a else "known element of W1", estimate=a))
        for w, v, a in zip(W2, aux.W2_0, adapt2):
            states.append(ir.State(str(w), w, float(v), "estimate of W2 (3.8)" if a else "known element of W2", estimate=a))
        L = model.law
        lblock, u_raw, f1, M, phi1, phi2 = law.build(refs, ys, W1, phi1, W2, phi2, rho, L.T, L.Q, L.nu, L.regularisation)
        blocks.append(lblock)
    else:
        lblock, u_raw, integ = pid.build(refs, ys, model.law.Kp, model.law.Ki, model.law.Kd, model.h)
        blocks.append(lblock)
        states.append(integ)

    if model.saturation is not None:
        sblock, u = saturation.build(u_raw, model.saturation)
        blocks.append(sblock)
    else:
        sblock = ir.Block("saturation", "no saturation")
        u = sblock.assign(real("u"), u_raw)
        blocks.append(sblock)
    outputs = [ir.Signal("u", u, "applied input (saturated)"), ir.Signal("u_raw", u_raw, "law output")] + outputs

    if isinstance(model.law, LnocLaw):
        order = aux.order if aux.order is not None else rho
        yhat = [real(f"aux_yhat{rho - order + i}") for i in range(order)]
        y0 = list(aux.yhat0) if aux.yhat0 is not None else [0.0] * order
        states = states[: len(states)] + [
            ir.State(str(s), s, float(v), f"auxiliary y^({rho - order + i}) (3.8)") for i, (s, v) in enumerate(zip(yhat, y0))
        ]
        ablock, s, _ = sliding_aux.build(ys, rho, order, [float(a) for a in aux.alpha], aux.lam, phi1, phi2, W1, W2,
                                      aux.K1, aux.K2, adapt1, adapt2, u, model.h, yhat, aux.scheme, f1=f1, M=M)
        blocks.append(ablock)
        outputs.append(ir.Signal("s", s, "sliding variable (3.7)"))

    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=_order_states(states),
        phases=phases, blocks=blocks, tick=k, u_max=float(model.saturation or 0.0),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": rho,
              "law": type(model.law).__name__, "family": "sliding_mode"},
        sensors=_sensors(model, inputs),
    )
    if isinstance(model.law, LnocLaw):
        energy = sum(k * p**2 for k, p, on in zip(aux.K1, raw_phi1, adapt1) if on)
        energy += sum(k * (p * u) ** 2 for k, p, on in zip(aux.K2, raw_phi2, adapt2) if on)
        prog.learning.append(("s (3.10)", model.h * energy, float(aux.lam)))
    return finish(prog)


@dataclass
class Front:
    """What every output-feedback family starts with: the measured output, its
    derivatives (measured, or from the differentiator), and the reference."""

    inputs: list
    states: list
    blocks: list
    ys: list
    k: sp.Symbol
    phases: list
    refs: list


def output_front(model: LnocModel, rho: int) -> Front:
    inputs = [ir.Signal(model.output_name, Y[0], "measured output y")]
    ys, diff = [Y[0]], None
    for j in range(1, rho):
        src = model.derivatives[j]
        if isinstance(src, Measured):
            inputs.append(ir.Signal(f"dy{j}", Y[j], f"measured y^({j})"))
        else:
            diff = src
        ys.append(Y[j])
    k = real("k")
    ref = reference_derivatives(model.reference, rho, model.h, k)
    phases = [ir.make_phase(f"phase{i}", sym, w, model.h) for i, (sym, w) in enumerate(ref.phases)]
    rblock, refs = reference.build(ref, phases)
    blocks, states = [rblock], []
    if diff is not None:
        z1, z2 = differentiator.states()
        blocks.append(differentiator.build(Y[0], Y[1], diff.C, model.h, diff.scheme, z1, z2))
        states += [ir.State("diff_z1", z1, 0.0, "differentiator z1 (3.16)"),
                   ir.State("diff_z2", z2, 0.0, "differentiator z2 (3.16)")]
    return Front(inputs, states, blocks, ys, k, phases, refs)


def finish(prog: ir.StepProgram) -> ir.StepProgram:
    """Stage 3 and the common tail of every family: discretise, literals as floats, check."""
    discretise(prog)
    for b in prog.blocks:
        b.assigns = [(sym, nfloat(e)) for sym, e in b.assigns]
        b.updates = [(sym, nfloat(e)) for sym, e in b.updates]
        if isinstance(b, ir.LayerBlock):
            b.body = nfloat(b.body)
            b.sums = [(sym, nfloat(e)) for sym, e in b.sums]
            b.array_updates = [(name, nfloat(e)) for name, e in b.array_updates]
    prog.validate()
    return prog


def _order_states(states):
    """Estimates last, so a struct dump reads: differentiator, auxiliary, estimates."""
    return [s for s in states if not s.name.startswith("W")] + [s for s in states if s.name.startswith("W")]


def _sensors(model: LnocModel, inputs) -> dict:
    """What each controller input measures, in the plant's states (for simulation)."""
    sensors = {model.output_name: sp.sympify(model.plant.output)}
    for j, src in model.derivatives.items():
        if isinstance(src, Measured):
            sensors[f"dy{j}"] = sp.sympify(src.expr)
    for i in inputs:
        sensors.setdefault(i.name, i.symbol)  # a measured plant state
    return sensors
