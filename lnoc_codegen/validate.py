"""Stage 1: check a model before anything is derived or emitted.

Every failure is a ModelError naming the field and the fix.
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from lnoc_codegen.blocks import differentiator, law, sliding_aux
from lnoc_codegen.errors import ModelError
from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Measured, Pid, SlidingModeAux, Y
from lnoc_codegen.symbolic import ReferenceError_, reference_derivatives, relative_degree


def _positive(field: str, value, what: str = "must be > 0") -> None:
    values = value if isinstance(value, (list, tuple)) else [value]
    for v in values:
        try:
            ok = math.isfinite(float(v)) and float(v) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ModelError(field, f"{what}, got {value!r}", "give a finite positive number")


def hurwitz(coeffs_high_first) -> tuple[bool, np.ndarray]:
    roots = np.roots(coeffs_high_first) if len(coeffs_high_first) > 1 else np.array([])
    return bool(np.all(roots.real < 0)), roots


def validate(model: LnocModel, check_aux: bool = True) -> dict:
    """Checks the model; returns facts derived on the way (relative degree, Lie derivatives).
    check_aux=False leaves the auxiliary system to its family's own checks."""
    if not isinstance(model.name, str) or not model.name.isidentifier() or not model.name.islower():
        raise ModelError("name", f"{model.name!r} is not a lower-case C identifier", "use e.g. 'dc_motor'")
    _positive("h", model.h)
    p = model.plant
    n = len(p.states)
    if len(p.f) != n or len(p.g) != n or len(p.x0) != n:
        raise ModelError("plant", f"{n} states but len(f)={len(p.f)}, len(g)={len(p.g)}, len(x0)={len(p.x0)}",
                         "give f, g and x0 one entry per state")
    rho = model.relative_degree
    if rho not in (1, 2, 3, 4):
        raise ModelError("relative_degree", f"{rho!r} is outside {{1, 2, 3, 4}}",
                         "LNOC (3.13) is stable only for rho in 1..4 (Theorem 2); choose another output")
    r, lfr, lglf = relative_degree(p.f, p.g, p.output, list(p.states))
    if r != rho:
        raise ModelError("relative_degree", f"declared {rho} but the Lie derivatives of (f, g, h) give {r}",
                         f"set relative_degree={r} or correct f, g or the output")

    # output derivatives
    for j in range(1, rho):
        src = model.derivatives.get(j)
        if src is None:
            raise ModelError(f"derivatives[{j}]", f"y^({j}) is neither measured nor differentiated",
                             f"add derivatives={{{j}: Measured(expr)}} or {{{j}: Differentiator(C=...)}}")
        if isinstance(src, Differentiator):
            if j != 1:
                raise ModelError(f"derivatives[{j}]", "the differentiator (3.16) is first order",
                                 "measure higher derivatives, or reduce the relative degree")
            _positive(f"derivatives[{j}].C", src.C)
            if src.scheme not in differentiator.SCHEMES:
                raise ModelError(f"derivatives[{j}].scheme", f"unknown scheme {src.scheme!r}",
                                 f"use one of {differentiator.SCHEMES}")
        elif not isinstance(src, Measured):
            raise ModelError(f"derivatives[{j}]", f"{src!r} is not Measured or Differentiator",
                             "use Measured(expr) or Differentiator(C=...)")
    for j in model.derivatives:
        if not (isinstance(j, int) and 1 <= j < rho):
            raise ModelError(f"derivatives[{j!r}]", f"only orders 1..{rho - 1} are used", "remove it")

    try:
        reference_derivatives(model.reference, rho, model.h, sp.Symbol("k"))
    except ReferenceError_ as exc:
        raise ModelError("reference", f"y_d cannot be differentiated {rho} times: {exc}",
                         "use a smooth expression in t only (sin, cos, polynomials, exp)") from None

    if model.saturation is not None:
        _positive("saturation", model.saturation)

    if isinstance(model.law, LnocLaw):
        _positive("law.T", model.law.T)
        _positive("law.Q", model.law.Q)
        _positive("law.nu", model.law.nu, "must be > 0: it keeps the law from dividing by zero (Remark 1)")
        if model.law.regularisation not in law.REGULARISATIONS:
            raise ModelError("law.regularisation", f"unknown {model.law.regularisation!r}",
                             f"use one of {law.REGULARISATIONS}")
        if model.aux is None:
            raise ModelError("aux", "an LNOC law needs an auxiliary system", "add aux=SlidingModeAux(...)")
        if check_aux:
            _validate_aux(model, rho)
    elif isinstance(model.law, Pid):
        for k in ("Kp", "Ki", "Kd"):
            v = getattr(model.law, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ModelError(f"law.{k}", f"must be >= 0, got {v!r}", "give a non-negative gain")
    else:
        raise ModelError("law", f"{model.law!r} is not LnocLaw or Pid", "use LnocLaw(T=...) or Pid(...)")
    return {"rho": r, "Lf_rho_h": lfr, "LgLf_h": lglf}


def _validate_aux(model: LnocModel, rho: int) -> None:
    a: SlidingModeAux = model.aux
    order = a.order if a.order is not None else rho
    if not (isinstance(order, int) and 1 <= order <= rho):
        raise ModelError("aux.order", f"{order!r} is outside 1..{rho}", f"use {rho} (3.8) or 1 (section 3.6)")
    if len(a.alpha) != order or float(a.alpha[-1]) != 1.0:
        raise ModelError("aux.alpha", f"needs {order} coefficients ending in alpha_{order - 1} = 1, got {list(a.alpha)}",
                         f"give [alpha_0, ..., 1] of length {order}")
    ok, roots = hurwitz([float(c) for c in reversed(a.alpha)])
    if not ok:
        raise ModelError("aux.alpha", f"sum alpha_j s^j is not Hurwitz (roots {np.round(roots, 4).tolist()})",
                         "choose alpha with all roots in the open left half-plane, e.g. [2, 1]")
    _positive("aux.lam", a.lam)
    n1, n2 = len(a.phi1), len(a.phi2)
    if n1 < 1 or n2 < 1:
        raise ModelError("aux.phi1" if n1 < 1 else "aux.phi2", "is empty", "give at least one basis function")
    for field, vals, basis, nn in (("aux.W1_0", a.W1_0, "phi1", n1), ("aux.W2_0", a.W2_0, "phi2", n2),
                                   ("aux.K1", a.K1, "phi1", n1), ("aux.K2", a.K2, "phi2", n2)):
        if len(vals) != nn:
            raise ModelError(field, f"has {len(vals)} elements but {basis} has {nn}",
                             f"give {nn} values, one per basis function")
    for field, vals, nn in (("aux.W1_adapt", a.W1_adapt, n1), ("aux.W2_adapt", a.W2_adapt, n2)):
        if vals is not None and len(vals) != nn:
            raise ModelError(field, f"has {len(vals)} flags for {nn} basis functions", f"give {nn} booleans")
    for i, (k, on) in enumerate(zip(a.K1, a.W1_adapt or [True] * n1)):
        if on:
            _positive(f"aux.K1[{i}]", k)
    for i, (k, on) in enumerate(zip(a.K2, a.W2_adapt or [True] * n2)):
        if on:
            _positive(f"aux.K2[{i}]", k)
    if a.scheme not in sliding_aux.SCHEMES:
        raise ModelError("aux.scheme", f"unknown scheme {a.scheme!r}", f"use one of {sliding_aux.SCHEMES}")
    if a.yhat0 is not None and len(a.yhat0) != order:
        raise ModelError("aux.yhat0", f"has {len(a.yhat0)} values", f"give {order}, one per reconstructed derivative")
    # basis functions: only plant states (mapped or measured) and Y may appear
    allowed = set(model.plant.states) | set(Y[:rho])
    for field, phis in (("aux.phi1", a.phi1), ("aux.phi2", a.phi2)):
        for i, e in enumerate(phis):
            extra = sp.sympify(e).free_symbols - allowed
            if extra:
                raise ModelError(f"{field}[{i}]", f"uses unknown symbols {sorted(map(str, extra))}",
                                 "write basis functions in the plant states or in lnoc_codegen.model.Y")
            if any(sym in Y[:rho] and Y.index(sym) >= rho for sym in sp.sympify(e).free_symbols):
                raise ModelError(f"{field}[{i}]", "uses an output derivative of order >= rho", "use y .. y^(rho-1)")
