"""Chapter 2: state-feedback LNOC.  The plant's full state x is measured; the
auxiliary system (2.23) learns Wf, Wg of x' = Wf phi_f(x) + Wg phi_g(x) u, and
the law (2.26) uses the Lie derivatives of the *estimated* model,

    Y^ = [y, L_f^ h, ..., L_f^^rho h],  M = L_g^ L_f^^(rho-1) h,

derived symbolically with the estimates as symbols (so they are re-evaluated
every step from the current estimates, with CSE).

reference -> law -> saturation -> auxiliary system.

Names: one output gives the fields u, u_raw, ref0, ref1, ...; several give u_0, u_1,
ref0_0, ....  Every state is an input; an output that is exactly one of the states
is that input (no second copy), any other output is an input of its own, named
output_name ("y"; y_0, y_1, ... for several).
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen import __version__, design, ir
from lnoc_codegen.blocks import law, reference, saturation, state_aux
from lnoc_codegen.blocks.common import real
from lnoc_codegen.families.common import finish
from lnoc_codegen.errors import ModelError
from lnoc_codegen.model import NU_DEFAULT, LnocLaw, LnocModel, StateAux
from lnoc_codegen.names import check_c_identifier
from lnoc_codegen.symbolic import ReferenceError_, law_weights, lie, product, reference_derivatives_multi, relative_degrees
from lnoc_codegen.validate import Facts, check_units, common, number, numbers, validate_robust


def _matrix(field, rows, n, cols, values=True):
    if not isinstance(rows, (list, tuple)) or len(rows) != n or any(
            not isinstance(r, (list, tuple)) or len(r) != cols for r in rows):
        raise ModelError(field, f"must be {n} x {cols}", f"give {n} rows of {cols} values")
    return [numbers(f"{field}[{i}]", r, cols) for i, r in enumerate(rows)] if values else rows


NAME = "state_feedback"
AUX_TYPES = (StateAux,)


def validate(model: LnocModel) -> Facts:
    n = common(model)
    p, a = model.plant, model.aux
    xs, us, hs = list(p.states), p.inputs, p.outputs
    m = len(us)
    if len(hs) != m:
        raise ModelError("plant.output", f"{len(hs)} outputs for {m} inputs", "give one output per input (square)")
    check_c_identifier("output_name", model.output_name, "y")
    for h, name in zip(map(sp.sympify, hs), _names(model.output_name, m)):
        if not _is_state(h, xs) and name in {str(x) for x in xs}:
            raise ModelError("output_name", f"the output {h} would be the input {name!r}, which is a plant state",
                             "set output_name to a name that is not a state, e.g. output_name='y'")
    units = check_units(model)
    if not isinstance(model.law, LnocLaw):
        raise ModelError("law", "the state-feedback family needs an LnocLaw", "use LnocLaw(T=...)")
    G = p.g_matrix()
    rho = model.relative_degree
    degrees = relative_degrees(p.f, G, hs, xs)
    if any(r != rho for r in degrees):
        raise ModelError("relative_degree", f"declared {rho} but the outputs have relative degrees {degrees}",
                         "the law (2.26) needs one relative degree for every output; choose the outputs so")
    nf, ng = len(a.phi_f), len(a.phi_g)
    if any(len(row) != m for row in a.phi_g):
        raise ModelError("aux.phi_g", f"rows must have {m} entries (N_g x m)", f"give {ng} rows of {m}")
    Wf0 = _matrix("aux.Wf_0", a.Wf_0, n, nf)
    Wg0 = _matrix("aux.Wg_0", a.Wg_0, n, ng)
    if a.Wf_adapt is not None:
        _matrix("aux.Wf_adapt", a.Wf_adapt, n, nf, values=False)
    if a.Wg_adapt is not None:
        _matrix("aux.Wg_adapt", a.Wg_adapt, n, ng, values=False)
    for name in ("Kx", "Kf", "Kg"):
        for i, k in enumerate(numbers(f"aux.{name}", getattr(a, name), n, ", one per state row")):
            number(f"aux.{name}[{i}]", k, 0.0)
    if a.xhat0 is not None:
        numbers("aux.xhat0", a.xhat0, n, ", one per state")
    if a.scheme not in state_aux.SCHEMES:
        raise ModelError("aux.scheme", f"unknown scheme {a.scheme!r}", f"use one of {state_aux.SCHEMES}")
    for field, exprs in (("aux.phi_f", a.phi_f), ("aux.phi_g", [e for r in a.phi_g for e in r])):
        for i, e in enumerate(exprs):
            extra = sp.sympify(e).free_symbols - set(xs)
            if extra:
                raise ModelError(f"{field}[{i}]", f"uses {sorted(map(str, extra))}, not plant states",
                                 "write basis functions in the plant states")
    refs = model.reference if isinstance(model.reference, (list, tuple)) else [model.reference]
    if len(refs) != m:
        raise ModelError("reference", f"{len(refs)} references for {m} outputs", "give one y_d per output")
    try:
        reference_derivatives_multi(refs, rho, model.h, sp.Symbol("k"))
    except ReferenceError_ as exc:
        raise ModelError("reference", f"y_d cannot be differentiated {rho} times: {exc}",
                         "use smooth expressions in t only") from None
    facts = Facts(NAME, rho, n, m, {"Wf0": Wf0, "Wg0": Wg0, "units": units})
    validate_robust(a.robust, estimate_table(model, facts), float(model.h), rows=n)
    return facts


AUTHORITY_MIN = 0.5
"""Of (2.26)'s gain, what the regularisation must leave at x(0) (`authority`): below it the law
hardly moves (a WARNING in `lnoc check`, a failed law verdict in `lnoc sil`)."""


def check(model: LnocModel, facts: Facts) -> design.DesignReport:
    rep = design.check_common(model, facts.rho)
    design.check_state_aux(rep, model.aux.Kx, float(model.h))
    M0 = model_initial_gain(model)
    nu = effective_nu(model.law, facts.rho, M0)
    auth = authority(model.law, facts.rho, M0, nu)
    _, kappa = law_weights(facts.rho, model.law.T)
    what = (f"(T R + nu) / kappa = {(float(model.law.T) * max(float(v) for v in _per(model.law.R, facts.m)) + nu) / float(kappa):.4g}"
            f" beside M0^T Q M0 at x(0) (nu = {nu:.4g}, T = {float(model.law.T):g} s)")
    if auth < AUTHORITY_MIN:
        rep.warn("law.nu", f"the law cannot move: {what} leaves it {auth:.3g} of its gain, u ~ {auth:.3g} of what the "
                           f"near-optimal law asks; leave nu to the family (LnocLaw(nu=None), scaled with kappa) or raise T")
    else:
        rep.info("law.nu", f"{what}: the law keeps {auth:.3g} of its gain")
    design.check_robust(rep, model.aux.robust, estimate_table(model, facts), float(model.h),
                        [float(k) for k in model.aux.Kx], sup_phi=regressor_bounds(model))
    return rep


def regressor_bounds(model: LnocModel) -> dict:
    """name -> sup |phi| where the model bounds it: a constant phi_f,j (for every row's
    Wf_i_j), a constant row of phi_g times the saturation (psi_k = phi_g,k u)."""
    a, out = model.aux, {}
    n = len(model.plant.states)
    for j, p in enumerate(a.phi_f):
        if sp.sympify(p).is_number:
            out.update({f"Wf_{i}_{j}": abs(float(p)) for i in range(n)})
    for k, row in enumerate(a.phi_g):
        if model.saturation and all(sp.sympify(p).is_number for p in row):
            out.update({f"Wg_{i}_{k}": sum(abs(float(p)) for p in row) * float(model.saturation) for i in range(n)})
    return out


def estimate_table(model: LnocModel, facts: Facts) -> dict:
    """name -> (initial value, gain, learnt) of every element of Wf^, Wg^ (2.23) that exists
    (learnt, or known and non-zero); learnt elements also carry their row."""
    a = model.aux
    out = {}
    for prefix, W0, K, adapt in (("Wf", facts.data["Wf0"], a.Kf, a.Wf_adapt), ("Wg", facts.data["Wg0"], a.Kg, a.Wg_adapt)):
        for i, row in enumerate(W0):
            for j, v in enumerate(row):
                on = bool(adapt[i][j]) if adapt is not None else True
                if on or v != 0.0:
                    out[f"{prefix}_{i}_{j}"] = (float(v), float(K[i]), on)
    return out


def compose(model: LnocModel, facts: Facts | None = None) -> ir.StepProgram:
    facts = facts or validate(model)
    p, a, L = model.plant, model.aux, model.law
    rho, n, m = facts.rho, facts.n, facts.m
    xs = list(p.states)
    units = facts.data["units"] if "units" in facts.data else check_units(model)
    ynames = _names(model.output_name, m)
    inputs = [ir.Signal(str(x), x, f"measured state {x}", units.get(str(x), "")) for x in xs]
    sensors = {str(x): x for x in xs}
    ys = []
    for name, h in zip(ynames, p.outputs):
        h = sp.sympify(h)
        if _is_state(h, xs):  # a measured state: the law reads that input
            ys.append(h)
            continue
        ys.append(real(name))
        inputs.append(ir.Signal(name, ys[-1], f"measured output {name}", units.get(name, "")))
        sensors[name] = h

    # estimates: a symbol per learnt element or non-zero known one; 0 elsewhere
    def estimates(prefix, init, adapt):
        W, states, learnt = [], [], set()
        for i, row in enumerate(init):
            Wrow = []
            for j, v in enumerate(row):
                on = bool(adapt[i][j]) if adapt is not None else True
                if not on and v == 0.0:
                    Wrow.append(sp.Integer(0))
                    continue
                sym = real(f"{prefix}_{i}_{j}")
                Wrow.append(sym)
                states.append(ir.State(sym.name, sym, v, f"{'estimate' if on else 'known element'} of {prefix} (2.23)",
                                       estimate=on))
                if on:
                    learnt.add(sym)
            W.append(Wrow)
        return W, states, learnt

    Wf, sf, lf = estimates("Wf", facts.data["Wf0"], a.Wf_adapt)
    Wg, sg, lg = estimates("Wg", facts.data["Wg0"], a.Wg_adapt)
    dx = [real(f"aux_dx{i}") for i in range(n)]
    xprev = [real(f"aux_xprev{i}") for i in range(n)]
    x0 = list(a.xhat0) if a.xhat0 is not None else [float(v) for v in p.x0]
    states = [ir.State(s.name, s, 0.0, f"x^_{i} - x_prev,{i} (2.23)") for i, s in enumerate(dx)]
    states += [ir.State(s.name, s, float(v), f"previous sample of x_{i}") for i, (s, v) in enumerate(zip(xprev, x0))]
    states += sf + sg

    k = real("k")
    refs = model.reference if isinstance(model.reference, (list, tuple)) else [model.reference]
    derivs, ph = reference_derivatives_multi(refs, rho, model.h, k)
    phases = [ir.make_phase(f"phase{i}", sym, w, model.h) for i, (sym, w) in enumerate(ph)]
    rblock, ref = reference.build_vector(derivs, phases)

    # Lie derivatives of the estimated model (2.25)
    phi_f = [sp.sympify(e) for e in a.phi_f]
    phi_g = sp.Matrix([[sp.sympify(e) for e in row] for row in a.phi_g])
    # f^ = Wf phi_f and g^ = Wg phi_g, each entry one Add of its products (sympy's matrix product
    # gives the same sums through its domain arithmetic, several times slower for 30 x 30)
    fhat = [sp.Add(*[product((sp.sympify(w),) + sp.Mul.make_args(f)) for w, f in zip(row, phi_f)]) for row in Wf]
    ghat = [[sp.Add(*[product((sp.sympify(row[k]),) + sp.Mul.make_args(phi_g[k, c])) for k in range(phi_g.rows)])
             for c in range(m)] for row in Wg]
    lies = [[sp.sympify(h) for h in p.outputs]]
    for _ in range(rho):
        lies.append([lie(e, fhat, xs) for e in lies[-1]])
    M = sp.Matrix(m, m, lambda i, c: lie(lies[rho - 1][i], [g[c] for g in ghat], xs))
    nu = effective_nu(L, rho, initial_gain(M, xs, p.x0, sf + sg))
    if nu == 0 and not any(_per(L.R, m)):
        _check_invertible(M, xs, p.x0, [s for s in sf + sg])
    yhat = [[ys[i]] + [lies[j][i] for j in range(1, rho + 1)] for i in range(m)]
    lspec = law.MimoLawSpec(rho=rho, T=L.T, Q=L.Q, R=L.R, nu=nu)
    lblock, u_raw = law.build_mimo(lspec, ref=ref, yhat=yhat, M=M)

    beta = model.saturation
    if beta is not None:
        sblock, u = saturation.build_vector(u_raw, [beta] * m)
    else:
        sblock = ir.Block("saturation", "no saturation")
        u = [sblock.assign(real(f"u_{i}"), r) for i, r in enumerate(u_raw)]
    if m == 1:  # one output: u, u_raw, ref0, ... without the _0 (docs/generated-c.md)
        plain = {u[0]: real("u"), u_raw[0]: real("u_raw")} | {r: real(f"ref{j}") for j, r in enumerate(ref[0])}
        _rename([rblock, lblock, sblock], plain)
        u, u_raw, ref = [plain[u[0]]], [plain[u_raw[0]]], [[plain[r] for r in ref[0]]]

    # the auxiliary system learns from phi_f(x) and psi = phi_g(x) u (shared signals)
    ablock_pre = [lblock.assign(real(f"phi_f_{j}"), e) if not e.is_Atom else e for j, e in enumerate(phi_f)]
    psi = list(phi_g * sp.Matrix(u))
    rob = a.robust
    if rob is None:
        aspec = state_aux.StateAuxSpec(Kx=a.Kx, Kf=a.Kf, Kg=a.Kg, h=model.h, scheme=a.scheme)
    else:
        by_name = {s.name: s for s in sf + sg}
        nominal = {s.symbol: float(s.init) for s in sf + sg}
        nominal.update({by_name[k].symbol: float(v) for k, v in (rob.nominal or {}).items()})
        aspec = state_aux.StateAuxSpec(Kx=a.Kx, Kf=a.Kf, Kg=a.Kg, h=model.h, scheme=a.scheme,
                                       robust=state_aux.Modifications.of(rob), nominal=nominal,
                                       box={by_name[k].symbol: tuple(map(float, v)) for k, v in (rob.box or {}).items()})
    ablock = state_aux.build(aspec, x=xs, dx=dx, xprev=xprev, phi_f=ablock_pre, psi=psi, Wf=Wf, Wg=Wg, learnt=lf | lg)

    uunits = [units.get(str(v), "") for v in p.inputs]
    yunits = [units.get(name, "") for name in ynames]
    if m == 1:
        outputs = [ir.Signal("u", u[0], "applied input (saturated)", uunits[0]),
                   ir.Signal("u_raw", u_raw[0], "law output", uunits[0])]
        outputs += [ir.Signal(str(r), r, f"y_d^({j})", ir.derivative_unit(yunits[0], j)) for j, r in enumerate(ref[0])]
    else:
        outputs = [ir.Signal(f"u_{i}", u[i], f"applied input {i} (saturated)", uunits[i]) for i in range(m)]
        outputs += [ir.Signal(f"u_raw_{i}", u_raw[i], f"law output {i}", uunits[i]) for i in range(m)]
        outputs += [ir.Signal(str(ref[i][j]), ref[i][j], f"y_d,{i}^({j})", ir.derivative_unit(yunits[i], j))
                    for i in range(m) for j in range(rho + 1)]
    prog = ir.StepProgram(
        name=model.name, h=float(model.h), inputs=inputs, outputs=outputs, states=states, phases=phases,
        blocks=[rblock, lblock, sblock, ablock], tick=k, u_max=float(beta or 0.0),
        meta={"model": model.name, "hash": model.fingerprint(), "version": __version__, "rho": rho,
              "law": "LnocLaw", "family": "state_feedback", "u": [str(v) for v in u],
              "u_raw": [str(v) for v in u_raw], "ref0": [str(row[0]) for row in ref]},
        sensors=sensors,
    )
    for i in range(n):
        energy = sp.Add(*[a.Kf[i] * phi_f[j] ** 2 for j in range(len(phi_f)) if Wf[i][j] in lf],
                        *[a.Kg[i] * psi[j] ** 2 for j in range(len(psi)) if Wg[i][j] in lg])
        if energy != 0:
            prog.learning.append((f"row {i} (x{i + 1})", model.h * energy, float(a.Kx[i])))
    # what each estimate learns from, row by row (host tools: the excitation of the regressor)
    prog.meta["regressors"] = [
        {"loop": f"row {i} (x{i + 1})", "damping": float(a.Kx[i]),
         "estimates": [[str(w), float(a.Kf[i]), str(phi_f[j])] for j, w in enumerate(Wf[i]) if w in lf]
         + [[str(w), float(a.Kg[i]), str(psi[j])] for j, w in enumerate(Wg[i]) if w in lg]}
        for i in range(n) if any(w in lf for w in Wf[i]) or any(w in lg for w in Wg[i])]
    return finish(prog, model)


def model_initial_gain(model: LnocModel) -> np.ndarray:
    """M0 = L_g^ L_f^^(rho-1) h of the model at x(0) and its initial estimates Wf_0, Wg_0."""
    facts = validate(model)
    p, a = model.plant, model.aux
    xs = list(p.states)
    fhat = sp.Matrix(facts.data["Wf0"]) * sp.Matrix([sp.sympify(e) for e in a.phi_f])
    ghat = sp.Matrix(facts.data["Wg0"]) * sp.Matrix([[sp.sympify(e) for e in row] for row in a.phi_g])
    lf = [sp.sympify(h) for h in p.outputs]
    for _ in range(facts.rho - 1):
        lf = [lie(e, list(fhat), xs) for e in lf]
    m = len(p.inputs)
    M = sp.Matrix(m, m, lambda i, c: lie(lf[i], list(ghat[:, c]), xs))
    return initial_gain(M, xs, p.x0, [])


def initial_gain(M, xs, x0, estimate_states) -> np.ndarray:
    """M0 = L_g^ L_f^^(rho-1) h at x(0) and the initial estimates, as numbers."""
    subs = {x: float(v) for x, v in zip(xs, x0)} | {st.symbol: float(st.init) for st in estimate_states}
    return np.array(M.subs(subs).evalf(), dtype=float)


def effective_nu(L: LnocLaw, rho: int, M0) -> float:
    """The law's nu: the model's, or, left at None, NU_DEFAULT kappa(T) max(Q) max(1, ||M0||_F^2):
    nu / kappa, what (2.26) adds to M^T Q M, is then NU_DEFAULT of Q ||M0||^2 at every T (with
    a fixed nu it grows as T^-(2 rho + 1) and takes the law's authority at small T)."""
    if L.nu is not None:
        return float(L.nu)
    _, kappa = law_weights(rho, L.T)
    q = max(float(v) for v in _per(L.Q, M0.shape[0]))
    return float(NU_DEFAULT * float(kappa) * q * max(1.0, float(np.sum(np.asarray(M0) ** 2))))


def authority(L: LnocLaw, rho: int, M0, nu: float) -> float:
    """How much of (2.26)'s gain the regularisation leaves at x(0): lambda_min(M0^T Q M0) /
    (lambda_min(M0^T Q M0) + (T r_max + nu) / kappa), in [0, 1] (1: none taken; ~0: u ~ 0)."""
    _, kappa = law_weights(rho, L.T)
    m = M0.shape[0]
    Q = np.diag([float(v) for v in _per(L.Q, m)])
    lam = float(np.min(np.linalg.eigvalsh(M0.T @ Q @ M0)))
    reg = (float(L.T) * max(float(v) for v in _per(L.R, m)) + nu) / float(kappa)
    return lam / (lam + reg) if lam + reg > 0 else 0.0


def _names(base: str, m: int) -> list[str]:
    """Per-output field names: `base` for one output, base_0, base_1, ... for several."""
    return [base] if m == 1 else [f"{base}_{i}" for i in range(m)]


def _is_state(h, xs) -> bool:
    return isinstance(h, sp.Symbol) and h in xs


def _rename(blocks, names: dict) -> None:
    """Rename signals in blocks already built (targets and every use)."""
    for b in blocks:
        b.assigns = [(names.get(sym, sym), e.xreplace(names)) for sym, e in b.assigns]
        b.rates = [(sym, e.xreplace(names)) for sym, e in b.rates]
        b.updates = [(sym, e.xreplace(names)) for sym, e in b.updates]


def _per(value, m):
    return list(value) if isinstance(value, (list, tuple)) else [value] * m


def _check_invertible(M, xs, x0, estimate_states) -> None:
    """Without nu (and R = 0) the law needs L_g^ L_f^^(rho-1) h invertible; check it at x(0), W^(0)."""
    subs = {x: float(v) for x, v in zip(xs, x0)} | {s.symbol: s.init for s in estimate_states}
    det = float(sp.N(M.subs(subs).det()))
    if abs(det) < 1e-12:
        raise ModelError("law.nu", f"L_g^ L_f^^(rho-1) h is singular at the initial state and estimates "
                                   f"(det = {det:.3g}) and nu = 0",
                         "set nu > 0 (Remark 7, e.g. 1e-6), or start aux.Wf_0 / aux.Wg_0 where it is invertible")
