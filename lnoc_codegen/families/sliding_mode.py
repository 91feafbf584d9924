"""Chapter 3 (and its PID baseline): output feedback, the sliding-mode auxiliary
system (3.8), the law (3.13).

reference -> differentiator -> law -> saturation -> auxiliary system.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen import __version__, design, ir
from lnoc_codegen.blocks import law, pid, saturation, sliding_aux
from lnoc_codegen.blocks.common import real
from lnoc_codegen.families.common import finish, order_states, output_front, sensors, tunable
from lnoc_codegen.model import LnocLaw, LnocModel, SlidingModeAux, Y
from lnoc_codegen.validate import Facts, output_feedback, validate_robust

NAME = "sliding_mode"
AUX_TYPES = (SlidingModeAux, type(None))


def validate(model: LnocModel) -> Facts:
    facts = output_feedback(model, NAME, check_aux=True)
    if isinstance(model.law, LnocLaw) and isinstance(model.aux, SlidingModeAux):
        validate_robust(model.aux.robust, estimate_table(model), float(model.h))
    return facts


def check(model: LnocModel, facts: Facts) -> design.DesignReport:
    rep = design.check_common(model, facts.rho)
    if isinstance(model.aux, SlidingModeAux):
        design.check_sliding(rep, model.aux.alpha, model.aux.lam, float(model.h))
        if isinstance(model.law, LnocLaw):
            design.check_robust(rep, model.aux.robust, estimate_table(model), float(model.h), float(model.aux.lam),
                                sup_phi=regressor_bounds(model))
    return rep


def regressor_bounds(model: LnocModel) -> dict:
    """name -> sup |phi| of the elements whose regressor the model bounds: a constant
    basis function of W1, a constant one of W2 times the saturation (phi2 u)."""
    a, out = model.aux, {}
    for i, p in enumerate(a.phi1):
        if sp.sympify(p).is_number:
            out[f"W1_0_{i}"] = abs(float(p))
    for i, p in enumerate(a.phi2):
        if sp.sympify(p).is_number and model.saturation:
            out[f"W2_0_{i}"] = abs(float(p)) * float(model.saturation)
    return out


def estimate_table(model: LnocModel, facts: Facts | None = None) -> dict:
    """name -> (initial value, gain, learnt) of every element of W1^, W2^ (3.8)."""
    a = model.aux
    out = {}
    for prefix, W0, K, adapt in (("W1", a.W1_0, a.K1, a.W1_adapt), ("W2", a.W2_0, a.K2, a.W2_adapt)):
        for i, (w0, k) in enumerate(zip(W0, K)):
            out[f"{prefix}_0_{i}"] = (float(w0), float(k), bool(adapt[i]) if adapt is not None else True)
    return out


def compose(model: LnocModel, facts: Facts | None = None) -> ir.StepProgram:
    facts = facts or validate(model)
    rho = facts.rho
    front = output_front(model, rho)
    inputs, states, blocks, ys, k, phases, refs = (front.inputs, front.states, front.blocks, front.ys, front.k,
                                                   front.phases, front.refs)
    outputs = [ir.Signal(str(r), r, f"y_d^({j})", front.unit_of_derivative(j)) for j, r in enumerate(refs)]
    outputs += [ir.Signal(f"dy{j}", Y[j], f"y^({j}) used by the law", front.unit_of_derivative(j))
                for j in range(1, rho)]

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
            inputs.append(ir.Signal(str(x), x, f"measured plant state {x}", front.units.get(str(x), "")))
        W1 = [real(f"W1_0_{i}") for i in range(len(phi1))]
        W2 = [real(f"W2_0_{i}") for i in range(len(phi2))]
        adapt1 = list(aux.W1_adapt) if aux.W1_adapt is not None else [True] * len(W1)
        adapt2 = list(aux.W2_adapt) if aux.W2_adapt is not None else [True] * len(W2)
        for w, v, a in zip(W1, aux.W1_0, adapt1):
            states.append(ir.State(str(w), w, float(v), "estimate of W1 (3.8)" if a else "known element of W1", estimate=a))
        for w, v, a in zip(W2, aux.W2_0, adapt2):
            states.append(ir.State(str(w), w, float(v), "estimate of W2 (3.8)" if a else "known element of W2", estimate=a))
        L = model.law
        lspec = law.LawSpec(rho=rho, T=tunable(model, "law.T", L.T), Q=tunable(model, "law.Q", L.Q),
                            nu=tunable(model, "law.nu", L.nu), regularisation=L.regularisation)
        lblock, u_raw, f1, M, phi1, phi2 = law.build(lspec, ref=refs, ys=ys, W1=W1, phi1=phi1, W2=W2, phi2=phi2)
        blocks.append(lblock)
    else:
        pspec = pid.PidSpec(Kp=model.law.Kp, Ki=model.law.Ki, Kd=model.law.Kd)
        lblock, u_raw, integ = pid.build(pspec, ref=refs, ys=ys)
        blocks.append(lblock)
        states.append(integ)

    if model.saturation is not None:
        sblock, u = saturation.build(u_raw, tunable(model, "saturation", model.saturation))
        blocks.append(sblock)
    else:
        sblock = ir.Block("saturation", "no saturation")
        u = sblock.assign(real("u"), u_raw)
        blocks.append(sblock)
    outputs = [ir.Signal("u", u, "applied input (saturated)", front.u_unit),
               ir.Signal("u_raw", u_raw, "law output", front.u_unit)] + outputs

    if isinstance(model.law, LnocLaw):
        order = aux.order if aux.order is not None else rho
        yhat = [real(f"aux_yhat{rho - order + i}") for i in range(order)]
        y0 = list(aux.yhat0) if aux.yhat0 is not None else [0.0] * order
        states = states[: len(states)] + [
            ir.State(str(s), s, float(v), f"auxiliary y^({rho - order + i}) (3.8)") for i, (s, v) in enumerate(zip(yhat, y0))
        ]
        rob = aux.robust
        box = dict(rob.box or {}) if rob is not None else {}
        nominal = {str(w): float(v) for w, v in zip(W1 + W2, list(aux.W1_0) + list(aux.W2_0))}
        nominal.update({k: float(v) for k, v in ((rob.nominal or {}) if rob is not None else {}).items()})
        robust_of = (lambda Ws: dict(box=[box.get(str(w)) for w in Ws], nominal=[nominal[str(w)] for w in Ws])) \
            if rob is not None else (lambda Ws: {})
        aspec = sliding_aux.SlidingAuxSpec(
            rho=rho, order=order, alpha=aux.alpha, lam=aux.lam, h=model.h, scheme=aux.scheme,
            W1=sliding_aux.Learning(basis=phi1, estimates=W1, gains=aux.K1, adapt=adapt1, **robust_of(W1)),
            W2=sliding_aux.Learning(basis=phi2, estimates=W2, gains=aux.K2, adapt=adapt2, **robust_of(W2)),
            robust=sliding_aux.Modifications.of(rob))
        ablock, s, _ = sliding_aux.build(aspec, ys=ys, yhat=yhat, u=u, f1=f1, M=M)
        blocks.append(ablock)
        outputs.append(ir.Signal("s", s, "sliding variable (3.7)"))

    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=order_states(states),
        phases=phases, blocks=blocks, tick=k, u_max=float(model.saturation or 0.0),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": rho,
              "law": type(model.law).__name__, "family": "sliding_mode"},
        sensors=sensors(model, inputs),
    )
    if isinstance(model.law, LnocLaw):
        energy = sum(k * p**2 for k, p, on in zip(aux.K1, raw_phi1, adapt1) if on)
        energy += sum(k * (p * u) ** 2 for k, p, on in zip(aux.K2, raw_phi2, adapt2) if on)
        prog.learning.append(("s (3.10)", model.h * energy, float(aux.lam)))
        # what each estimate learns from (host tools: the excitation of the regressor)
        basis = [(w, k, p) for w, k, p, on in zip(W1, aux.K1, raw_phi1, adapt1) if on]
        basis += [(w, k, p * u) for w, k, p, on in zip(W2, aux.K2, raw_phi2, adapt2) if on]
        prog.meta["regressors"] = [{"loop": "s (3.10)", "damping": float(aux.lam),
                                    "estimates": [[str(w), float(k), str(p)] for w, k, p in basis]}]
    return finish(prog, model)
