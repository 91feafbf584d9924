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
from lnoc_codegen.model import LnocLaw, LnocModel, SlidingModeAux, Y, nu_of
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
    if getattr(a, "dead_zone", None) is not None:
        out["Wd_0_0"] = (float(a.dead_zone.W0), float(a.dead_zone.K), True)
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
        order = aux.order if aux.order is not None else rho
        yhat = [real(f"aux_yhat{rho - order + i}") for i in range(order)]
        # observe: the law and the basis take y^(rho-1) from the auxiliary system's y^ (its state)
        seen = {Y[rho - 1]: yhat[-1]} if aux.observe and rho > 1 else {}
        phi1 = raw_phi1 = [controller_expr(e).xreplace(seen) for e in aux.phi1]
        phi2 = raw_phi2 = [controller_expr(e).xreplace(seen) for e in aux.phi2]
        ys_law = [v.xreplace(seen) for v in ys]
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
        dz = aux.dead_zone
        Wd = [real("Wd_0_0")] if dz is not None else None
        if dz is not None:
            states.append(ir.State("Wd_0_0", Wd[0], float(dz.W0), "estimate of the dead-zone's Wd = W2 d "
                                   "(model.DeadZoneInverse)", estimate=True))
        L = model.law
        lspec = law.LawSpec(rho=rho, T=tunable(model, "law.T", L.T), Q=tunable(model, "law.Q", L.Q),
                            nu=tunable(model, "law.nu", nu_of(L)), regularisation=L.regularisation)
        lblock, u_raw, f1, M, phi1, phi2, D = law.build(lspec, ref=refs, ys=ys_law, W1=W1, phi1=phi1, W2=W2, phi2=phi2,
                                                        Wd=Wd, dead_zone_width=dz.width if dz is not None else None,
                                                        dead_zone_M0=_initial_gain(model) if dz is not None else None)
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
        y0 = list(aux.yhat0) if aux.yhat0 is not None else [0.0] * order
        if aux.filter is None or aux.observe:   # with filtered learning, (3.8) runs only to observe
            states = states[: len(states)] + [
                ir.State(str(s), s, float(v), f"auxiliary y^({rho - order + i}) (3.8)")
                for i, (s, v) in enumerate(zip(yhat, y0))]
        rob = aux.robust
        box = dict(rob.box or {}) if rob is not None else {}
        nominal = {str(w): float(v) for w, v in zip(W1 + W2, list(aux.W1_0) + list(aux.W2_0))}
        if dz is not None:
            nominal["Wd_0_0"] = float(dz.W0)
        nominal.update({k: float(v) for k, v in ((rob.nominal or {}) if rob is not None else {}).items()})
        robust_of = (lambda Ws: dict(box=[box.get(str(w)) for w in Ws], nominal=[nominal[str(w)] for w in Ws])) \
            if rob is not None else (lambda Ws: {})
        aspec = sliding_aux.SlidingAuxSpec(
            rho=rho, order=order, alpha=aux.alpha, lam=aux.lam, h=model.h, scheme=aux.scheme,
            W1=sliding_aux.Learning(basis=phi1, estimates=W1, gains=aux.K1, adapt=adapt1, **robust_of(W1)),
            W2=sliding_aux.Learning(basis=phi2, estimates=W2, gains=aux.K2, adapt=adapt2, **robust_of(W2)),
            Wd=sliding_aux.Learning(basis=phi2, estimates=Wd, gains=[dz.K], adapt=[True], **robust_of(Wd))
            if dz is not None else sliding_aux.Learning(),
            dead_zone_width=float(dz.width) if dz is not None else 0.0,
            delay=float(aux.input_delay) / float(model.h), filter=aux.filter, composite=float(aux.composite),
            observer=aux.filter is None or bool(aux.observe), learn_every=int(aux.learn_every),
            robust=sliding_aux.Modifications.of(rob))
        if aspec.extended:
            ablock, s, _, extra, regressors = sliding_aux.build_extended(
                aspec, measured=ys, y=Y[0], yhat=yhat, u=u, f1=f1, M=M, D=D, tracking=_tracking(lblock, rho, L.T),
                y0=float(sp.sympify(model.plant.output).subs(dict(zip(model.plant.states, model.plant.x0)))),
                raw=[p for p, on in zip(raw_phi1, adapt1) if on], rate={Y[rho - 1], yhat[-1]} if rho == 2 else None)
            states += extra
        else:
            ablock, s, _ = sliding_aux.build(aspec, ys=ys, yhat=yhat, u=u, f1=f1, M=M)
        blocks += ablock if isinstance(ablock, list) else [ablock]
        outputs.append(ir.Signal("s", s, "sliding variable (3.7)" if aspec.observer else
                                 "the filtered auxiliary system's prediction error s_f"))

    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=order_states(states),
        phases=phases, blocks=blocks, tick=k, u_max=float(model.saturation or 0.0),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": rho,
              "law": type(model.law).__name__, "family": "sliding_mode"},
        sensors=sensors(model, inputs),
    )
    if isinstance(model.law, LnocLaw):
        # what each estimate learns from (host tools: the excitation of the regressor; design: the
        # learning margin), in inputs, outputs and states
        basis = [(w, k, p) for w, k, p, on in zip(W1, aux.K1, raw_phi1, adapt1) if on]
        if aspec.extended:   # the regressors as the block has them, in inputs, outputs and states
            learnt = [(w, k) for w, k, on in zip(W2, aux.K2, adapt2) if on] + ([(Wd[0], dz.K)] if dz else [])
            basis = [(w, k, p) for (w, k), p in zip([(w, k) for w, k, _ in basis] + learnt, regressors)]
        else:
            basis += [(w, k, p * u) for w, k, p, on in zip(W2, aux.K2, raw_phi2, adapt2) if on]
        loop, damping = ("s_f (filtered 3.10)", float(aux.filter)) if aux.filter is not None else \
            ("s (3.10)", float(aux.lam))
        prog.learning.append((loop, model.h * sum(k * p ** 2 for _, k, p in basis), damping))
        prog.meta["regressors"] = [{"loop": loop, "damping": damping,
                                    "estimates": [[str(w), float(k), str(p)] for w, k, p in basis]}]
    return finish(prog, model)


def _initial_gain(model) -> float:
    """|W2(0) phi2(x0)|: the input gain the auxiliary system starts from (the dead-zone inverse's
    scale of n into input units)."""
    p, a = model.plant, model.aux
    at = dict(zip(p.states, p.x0))
    subs = {sp.sympify(x): sp.sympify(e) for x, e in model.state_map.items()}
    val = sum(float(w) * float(sp.sympify(e).xreplace(subs).subs(at).subs({y: 0.0 for y in Y}))
              for w, e in zip(a.W2_0, a.phi2))
    if not abs(val) > 0:
        from lnoc_codegen.errors import ModelError

        raise ModelError("aux.W2_0", "the initial input gain W2(0) phi2(x0) is 0, so the dead-zone inverse has no scale",
                         "start W2_0 at a non-zero estimate of the input gain")
    return abs(val)


def _tracking(lblock, rho: int, T):
    """r of the composite term: e^(rho-1) + (g_(rho-2) / g_(rho-1)) e^(rho-2) from the law's error
    signals law_e{j} and gains g_j = v_j / kappa (3.13); e for rho = 1."""
    from lnoc_codegen.symbolic import law_weights

    e = [real(f"law_e{j}") for j in range(rho)]
    if rho == 1:
        return e[0]
    v, kappa = law_weights(rho, float(T)) if isinstance(T, (int, float)) else (None, None)
    if v is None:
        return None
    return e[rho - 1] + sp.Float(float(v[rho - 2] / v[rho - 1]), 17) * e[rho - 2]
