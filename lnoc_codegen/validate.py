"""Stage 1: check a model before anything is derived or emitted.

Every failure is a ModelError naming the field and the fix.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from lnoc_codegen.blocks import differentiator, law, sliding_aux
from lnoc_codegen.errors import ModelError
from lnoc_codegen.model import (
    DeadZoneInverse, Differentiator, LnocLaw, LnocModel, Measured, Pid, Plant, Setpoint, SlidingModeAux, Y, nu_of, t,
)
from lnoc_codegen.names import check_c_identifier
from lnoc_codegen.symbolic import ReferenceError_, reference_derivatives, relative_degree


def is_number(v) -> bool:
    """A real number as a model writes it: int, float, numpy or sympy number; not str or bool."""
    if isinstance(v, bool) or isinstance(v, str):
        return False
    if isinstance(v, sp.Basic):
        return bool(v.is_number and v.is_real)
    return isinstance(v, (int, float, np.integer, np.floating))


def number(field: str, value, low: float | None = None, strict: bool = True, what: str = "") -> float:
    """value as a finite float, optionally > low (>= low when strict=False)."""
    if not is_number(value):
        kind = "a string" if isinstance(value, str) else type(value).__name__
        raise ModelError(field, f"must be a number, got {kind} {value!r}",
                         f"write a number without quotes, e.g. {field.rsplit('.', 1)[-1]}=0.01")
    v = float(value)
    if not math.isfinite(v):
        raise ModelError(field, f"must be finite, got {v}", "give a finite number")
    if low is not None and not (v > low if strict else v >= low):
        raise ModelError(field, what or f"must be {'>' if strict else '>='} {low:g}, got {v:g}",
                         f"give a number {'>' if strict else '>='} {low:g}")
    return v


def _positive(field: str, value, what: str = "must be > 0") -> None:
    values = value if isinstance(value, (list, tuple)) else [value]
    for i, v in enumerate(values):
        number(field if len(values) == 1 or not isinstance(value, (list, tuple)) else f"{field}[{i}]", v, 0.0,
               what=f"{what}, got {v!r}")


def numbers(field: str, values, length: int | None = None, what: str = "") -> list[float]:
    """A list of finite numbers (of `length`)."""
    if not isinstance(values, (list, tuple, np.ndarray)):
        raise ModelError(field, f"must be a list, got {type(values).__name__} {values!r}",
                         f"give a list{f' of {length}' if length else ''}, e.g. [1.0]")
    if length is not None and len(values) != length:
        raise ModelError(field, f"has {len(values)} values, needs {length}{what}", f"give {length} values")
    return [number(f"{field}[{i}]", v) for i, v in enumerate(values)]


def hurwitz(coeffs_high_first) -> tuple[bool, np.ndarray]:
    roots = np.roots(coeffs_high_first) if len(coeffs_high_first) > 1 else np.array([])
    return bool(np.all(roots.real < 0)), roots


@dataclass
class Facts:
    """What validation derives on the way, for the family's compose and check."""

    family: str
    rho: int
    n: int
    m: int = 1
    data: dict = field(default_factory=dict)  # family-specific (Lie derivatives, matrices)


def validate(model: LnocModel) -> Facts:
    """Every check of the model's family; ModelError naming the field and the fix."""
    from lnoc_codegen.families import family_of
    from lnoc_codegen.model import SystemModel

    if not isinstance(model, (LnocModel, SystemModel)):
        raise ModelError("model", f"{type(model).__name__} is not an LnocModel", "build an lnoc_codegen.model.LnocModel")
    return family_of(model).validate(model)


def common(model: LnocModel) -> int:
    """The checks every family shares; returns n, the number of plant states."""
    check_c_identifier("name", model.name, "dc_motor", lower=True)
    number("h", model.h, 0.0)
    if not isinstance(model.plant, Plant):
        raise ModelError("plant", f"{type(model.plant).__name__} is not a Plant", "give plant=Plant(...)")
    p = model.plant
    for fname in ("states", "f", "g", "x0"):
        if not isinstance(getattr(p, fname), (list, tuple)):
            raise ModelError(f"plant.{fname}", f"must be a list, got {type(getattr(p, fname)).__name__}",
                             "give one entry per state")
    n = len(p.states)
    if n < 1 or any(not isinstance(x, sp.Symbol) for x in p.states):
        raise ModelError("plant.states", "must be a non-empty list of sympy symbols", "use sympy.symbols('x1 x2')")
    if len(p.f) != n or len(p.g) != n or len(p.x0) != n:
        raise ModelError("plant", f"{n} states but len(f)={len(p.f)}, len(g)={len(p.g)}, len(x0)={len(p.x0)}",
                         "give f, g and x0 one entry per state")
    numbers("plant.x0", p.x0, n)
    inputs = p.inputs
    if any(not isinstance(u, sp.Symbol) for u in inputs):
        raise ModelError("plant.input", "must be a sympy symbol (or a list of them)", "use sympy.Symbol('u')")
    allowed = set(p.states) | {t}
    exprs = [("plant.f", i, e) for i, e in enumerate(p.f)]
    exprs += [("plant.g", i, e) for i, e in enumerate(p.g)]
    exprs += [("plant.output", i, e) for i, e in enumerate(p.outputs)]
    for fname, i, e in exprs:
        for item in (e if isinstance(e, (list, tuple)) else [e]):
            try:
                expr = sp.sympify(item)
            except (sp.SympifyError, TypeError):
                raise ModelError(f"{fname}[{i}]", f"{item!r} is not an expression", "write it with sympy") from None
            extra = expr.free_symbols - allowed
            if extra:
                raise ModelError(f"{fname}[{i}]", f"uses {sorted(map(str, extra))}, which are not plant states or t",
                                 f"write it in the states {[str(x) for x in p.states]} (and t), or substitute "
                                 "the parameter's value")
            if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
                raise ModelError(f"{fname}[{i}]", f"{expr} is not finite", "correct the expression")
    rho = model.relative_degree
    if isinstance(rho, bool) or rho not in (1, 2, 3, 4):
        raise ModelError("relative_degree", f"{rho!r} is outside {{1, 2, 3, 4}}",
                         "LNOC (3.13) is stable only for rho in 1..4 (Theorem 2); choose another output")
    if model.saturation is not None:
        number("saturation", model.saturation, 0.0)
    if isinstance(model.law, LnocLaw):
        L = model.law
        number("law.T", L.T, 0.0)
        for fname, v, count, what in (("law.Q", L.Q, len(p.outputs), "output"), ("law.R", L.R, len(p.inputs), "input")):
            vals = v if isinstance(v, (list, tuple)) else [v]
            if isinstance(v, (list, tuple)) and len(v) != count:     # (2.26): a diagonal, one weight per output/input
                raise ModelError(fname, f"has {len(v)} weights for the plant's {count} {what}"
                                 f"{'s' if count != 1 else ''}",
                                 f"give one number, or a list of {count} (one per {what})" if count > 1 else
                                 f"give one number, e.g. {fname.split('.')[1]}={vals[0] if vals else 1}")
            for i, q in enumerate(vals):
                number(fname if len(vals) == 1 else f"{fname}[{i}]", q, 0.0, strict=fname == "law.Q")
        if L.nu is not None:
            number("law.nu", L.nu, 0.0, strict=False)
        if L.regularisation not in law.REGULARISATIONS:
            raise ModelError("law.regularisation", f"unknown {L.regularisation!r}", f"use one of {law.REGULARISATIONS}")
    elif isinstance(model.law, Pid):
        for k in ("Kp", "Ki", "Kd"):
            number(f"law.{k}", getattr(model.law, k), 0.0, strict=False)
    else:
        raise ModelError("law", f"{model.law!r} is not LnocLaw or Pid", "use LnocLaw(T=...) or Pid(...)")
    return n


def output_feedback(model: LnocModel, family: str, check_aux: bool = True) -> Facts:
    """The checks of the output-feedback families (chapters 3 and 4): one output, its
    derivatives measured or differentiated, a scalar reference.  check_aux=False leaves
    the auxiliary system to its family's own checks."""
    n = common(model)
    p = model.plant
    if len(p.inputs) != 1 or len(p.outputs) != 1:
        raise ModelError("plant.input", f"{len(p.inputs)} inputs and {len(p.outputs)} outputs: the {family} family "
                         "is single-input single-output", "use one input and one output, or aux=StateAux(...)")
    if isinstance(model.law, LnocLaw):
        for fname in ("law.Q", "law.R"):
            v = getattr(model.law, fname[4:])
            if isinstance(v, (list, tuple)):
                raise ModelError(fname, f"is a list ({list(v)!r}); the single-output law (3.13) takes one number",
                                 f"give one number, e.g. {fname[4:]}={v[0] if v else 1}")
    rho = model.relative_degree
    r, lfr, lglf = relative_degree(p.f, p.g, p.output, list(p.states))
    if r != rho:
        raise ModelError("relative_degree", f"declared {rho} but the Lie derivatives of (f, g, h) give {r}",
                         f"set relative_degree={r} or correct f, g or the output")
    check_c_identifier("output_name", model.output_name, "theta")
    if not isinstance(model.derivatives, dict):
        raise ModelError("derivatives", f"must be a dict, got {type(model.derivatives).__name__}",
                         "give {1: Measured(expr)} or {1: Differentiator(C=...)}")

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
        elif isinstance(src, Measured):
            extra = sp.sympify(src.expr).free_symbols - set(p.states)
            if extra:
                raise ModelError(f"derivatives[{j}].expr", f"uses {sorted(map(str, extra))}, not plant states",
                                 "write the measured derivative in the plant states")
        else:
            raise ModelError(f"derivatives[{j}]", f"{src!r} is not Measured or Differentiator",
                             "use Measured(expr) or Differentiator(C=...)")
    for j in model.derivatives:
        if not (isinstance(j, int) and 1 <= j < rho):
            raise ModelError(f"derivatives[{j!r}]", f"only orders 1..{rho - 1} are used", "remove it")
    if not isinstance(model.state_map, dict):
        raise ModelError("state_map", f"must be a dict, got {type(model.state_map).__name__}", "give {state: Y[j]}")
    for x, e in model.state_map.items():
        if x not in p.states:
            raise ModelError(f"state_map[{x}]", f"{x} is not a plant state", f"use one of {[str(s) for s in p.states]}")
        extra = sp.sympify(e).free_symbols - set(Y[:rho])
        if extra:
            raise ModelError(f"state_map[{x}]", f"maps to {e}, which is not in y .. y^({rho - 1})",
                             "map a state onto lnoc_codegen.model.Y[j], j < rho")

    if isinstance(model.reference, (list, tuple)):
        raise ModelError("reference", f"is a list of {len(model.reference)}, the {family} family has one output",
                         "give one expression in t")
    if isinstance(model.reference, Setpoint):
        sp_ = model.reference
        for name in ("value", "bandwidth", "lo", "hi"):
            v = getattr(sp_, name)
            if not is_number(v):
                raise ModelError(f"reference.{name}", f"{v!r} is not a finite number", "give a number")
        _positive("reference.bandwidth", sp_.bandwidth, "must be > 0 rad/s: the prefilter's poles are at -bandwidth")
        if not sp_.lo < sp_.hi:
            raise ModelError("reference.lo", f"lo = {sp_.lo:g} is not below hi = {sp_.hi:g}", "give lo < hi")
        if not sp_.lo <= sp_.value <= sp_.hi:
            raise ModelError("reference.value", f"{sp_.value:g} is outside [{sp_.lo:g}, {sp_.hi:g}]",
                             "start the setpoint within its range")
    else:
        _check_reference(model, rho)
    if isinstance(model.law, LnocLaw):
        _positive("law.nu", nu_of(model.law), "must be > 0: it keeps the law from dividing by zero (Remark 1)")
        if model.aux is None:
            raise ModelError("aux", "an LNOC law needs an auxiliary system", "add aux=SlidingModeAux(...)")
        if check_aux:
            _validate_aux(model, rho)
    return Facts(family, rho, n, 1, {"Lf_rho_h": lfr, "LgLf_h": lglf, "units": check_units(model)})


def _validate_aux(model: LnocModel, rho: int) -> None:
    a: SlidingModeAux = model.aux
    order = a.order if a.order is not None else rho
    if not (isinstance(order, int) and 1 <= order <= rho):
        raise ModelError("aux.order", f"{order!r} is outside 1..{rho}", f"use {rho} (3.8) or 1 (section 3.6)")
    numbers("aux.alpha", a.alpha)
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
    for fname, vals, basis, nn in (("aux.W1_0", a.W1_0, "phi1", n1), ("aux.W2_0", a.W2_0, "phi2", n2),
                                   ("aux.K1", a.K1, "phi1", n1), ("aux.K2", a.K2, "phi2", n2)):
        numbers(fname, vals, nn, f", one per basis function of {basis}")
    for fname, vals, nn in (("aux.W1_adapt", a.W1_adapt, n1), ("aux.W2_adapt", a.W2_adapt, n2)):
        if vals is not None and len(vals) != nn:
            raise ModelError(fname, f"has {len(vals)} flags for {nn} basis functions", f"give {nn} booleans")
    for i, (k, on) in enumerate(zip(a.K1, a.W1_adapt or [True] * n1)):
        if on:
            _positive(f"aux.K1[{i}]", k)
    for i, (k, on) in enumerate(zip(a.K2, a.W2_adapt or [True] * n2)):
        if on:
            _positive(f"aux.K2[{i}]", k)
    if a.scheme not in sliding_aux.SCHEMES:
        raise ModelError("aux.scheme", f"unknown scheme {a.scheme!r}", f"use one of {sliding_aux.SCHEMES}")
    if a.yhat0 is not None:
        numbers("aux.yhat0", a.yhat0, order, ", one per reconstructed derivative")
    # basis functions: only plant states (mapped or measured) and Y may appear
    allowed = set(model.plant.states) | set(Y[:rho])
    for fname, phis in (("aux.phi1", a.phi1), ("aux.phi2", a.phi2)):
        for i, e in enumerate(phis):
            extra = sp.sympify(e).free_symbols - allowed
            if extra:
                raise ModelError(f"{fname}[{i}]", f"uses unknown symbols {sorted(map(str, extra))}",
                                 "write basis functions in the plant states or in lnoc_codegen.model.Y")
            if any(sym in Y[:rho] and Y.index(sym) >= rho for sym in sp.sympify(e).free_symbols):
                raise ModelError(f"{fname}[{i}]", "uses an output derivative of order >= rho", "use y .. y^(rho-1)")
    _validate_aux_extensions(model, a, rho, order)


def _validate_aux_extensions(model: LnocModel, a: SlidingModeAux, rho: int, order: int) -> None:
    """The fields of SlidingModeAux beyond the thesis: dead_zone, input_delay, filter, observe, composite."""
    h = float(model.h)
    dz = a.dead_zone
    if dz is not None:
        if not isinstance(dz, DeadZoneInverse):
            raise ModelError("aux.dead_zone", f"{dz!r} is not a DeadZoneInverse", "give DeadZoneInverse(W0=..., K=..., width=...)")
        if len(a.phi2) != 1:
            raise ModelError("aux.dead_zone", f"the dead-zone inverse needs one input basis function, phi2 has {len(a.phi2)}",
                             "give phi2 = [one expression]")
        number("aux.dead_zone.W0", dz.W0)
        _positive("aux.dead_zone.K", dz.K)
        _positive("aux.dead_zone.width", dz.width, "must be > 0: the smooth sign's linear band (input units)")
    d = a.input_delay
    if not (is_number(d) and 0.0 <= float(d) < h):
        raise ModelError("aux.input_delay", f"{d!r} is not in [0, h = {h:g}) s",
                         "give the target's input-to-actuation delay in seconds, below one sample")
    if a.filter is not None:
        _positive("aux.filter", a.filter, "must be > 0 rad/s: the filter a / (s + a) of the learning's prediction error")
        if rho > 2 or order != 1:
            raise ModelError("aux.filter", f"the filtered learning needs rho <= 2 and order 1 (rho = {rho}, order = {order})",
                             "use order=1, or leave filter=None")
        if float(a.filter) * h >= 1.0:
            raise ModelError("aux.filter", f"a h = {float(a.filter) * h:g} >= 1: the filter is faster than the sampling",
                             f"give a < 1 / h = {1 / h:g} rad/s")
    if not isinstance(a.observe, bool):
        raise ModelError("aux.observe", f"{a.observe!r} is not True or False", "give observe=True or False")
    if a.observe and rho < 2:
        raise ModelError("aux.observe", "with rho = 1 there is no derivative for the auxiliary system to observe",
                         "leave observe=False")
    n = a.learn_every
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 16:
        raise ModelError("aux.learn_every", f"{n!r} is not a whole number of steps in 1..16",
                         "give 1 (every step) or the number of steps between two updates")
    if n > 1 and a.filter is None:
        raise ModelError("aux.learn_every", "only the filtered learning takes its updates every N steps",
                         "use learn_every with filter=..., or leave it at 1")
    rob = a.robust
    if n > 1 and rob is not None and (float(rob.sigma) > 0 or float(rob.e_mod) > 0):
        raise ModelError("aux.learn_every", "a leakage is a rate every step, not every N-th",
                         "leave learn_every at 1 with sigma or e_mod")
    g = a.composite
    if not (is_number(g) and float(g) >= 0.0):
        raise ModelError("aux.composite", f"{g!r} is not a number >= 0", "give gamma >= 0 (0: no tracking-error term)")
    if float(g) > 0 and model.tunable and "law.T" in model.tunable:
        raise ModelError("aux.composite", "the tracking-error term uses the law's gains, and law.T is tunable",
                         "make law.T fixed, or leave composite=0")


def check_units(model: LnocModel) -> dict[str, str]:
    """plant.units checked; returns the unit of each name that has one.

    Keys of plant.units: a plant state or input (its symbol or its name), or an output
    by its field name -- `model.output_name` for one output, `<output_name>_<i>` for
    several.  An output that is a plain state carries that state's unit.  Values:
    non-empty strings that fit in a C comment.  The result is keyed by name: states,
    inputs and every output name (resolved), so a family looks a field's unit up by the
    name it measures or drives; references use ir.derivative_unit(output unit, j).
    Call after common(model)."""
    p = model.plant
    units = {} if p.units is None else p.units
    if not isinstance(units, dict):
        raise ModelError("plant.units", f"must be a dict, got {type(units).__name__} {units!r}",
                         "give {symbol: 'unit'} for the states, inputs and outputs, e.g. units={theta: 'rad', u: 'V'}")
    base = model.output_name if isinstance(model.output_name, str) else "y"
    outs = [sp.sympify(h) for h in p.outputs]
    out_names = [base] if len(outs) == 1 else [f"{base}_{i}" for i in range(len(outs))]
    states = [str(x) for x in p.states]
    named = states + [str(u) for u in p.inputs]
    named += [n for n in out_names if n not in named]
    found: dict[str, str] = {}
    for key, unit in units.items():
        if not isinstance(key, (sp.Symbol, str)):
            raise ModelError(f"plant.units[{key!r}]", f"the key {key!r} is not a symbol or a name",
                             f"key each unit by a plant state or input (symbol or name) or an output name: {named}")
        name = key.name if isinstance(key, sp.Symbol) else key
        field = f"plant.units[{name}]"
        if name not in named:
            raise ModelError(field, f"{name!r} is not a plant state, input or output",
                             f"use one of {named} (an output that is not a state is named by output_name)")
        if name in found:
            raise ModelError(field, "is given twice (as a symbol and as a name)", "give each unit once")
        if not isinstance(unit, str):
            raise ModelError(field, f"must be a string, got {type(unit).__name__} {unit!r}",
                             f"write the unit in quotes, e.g. units={{{name}: \"rad\"}}")
        if not unit.strip():
            raise ModelError(field, "is empty", "give a unit such as \"rad\", or leave the entry out")
        if not unit.isprintable() or "*/" in unit or "/*" in unit:
            raise ModelError(field, f"{unit!r} cannot be printed in a C comment",
                             "write it on one line without /* or */, e.g. \"rad/s\"")
        found[name] = unit.strip()
    for i, (h, name) in enumerate(zip(outs, out_names)):
        if isinstance(h, sp.Symbol) and str(h) in states and str(h) in found and name != str(h):
            if name in found and found[name] != found[str(h)]:
                raise ModelError(f"plant.units[{name}]", f"is {found[name]!r}, but output {i} is the state {h}, "
                                                         f"in {found[str(h)]!r}", f"give the unit once, on {h}")
            found[name] = found[str(h)]
    return found


def validate_robust(robust, estimates: dict, h: float, rows: int | None = None, ball: bool = True) -> None:
    """aux.robust (model.Robust, beyond the thesis) against the auxiliary system's estimates.

    estimates: name -> (initial value (a list for a network's array), gain, learnt).
    rows: the state-feedback family's number of rows (dead_zone may give one per row);
    ball: whether the family offers the ball (the network's loop does not)."""
    from lnoc_codegen.model import Robust

    if robust is None:
        return
    if not isinstance(robust, Robust):
        raise ModelError("aux.robust", f"is a {type(robust).__name__}, not a Robust",
                         "give robust=Robust(box={...}, sigma=..., dead_zone=...) (lnoc_codegen.model.Robust)")
    learnt = {k: v for k, v in estimates.items() if v[2]}
    known = sorted(k for k, v in estimates.items() if not v[2])

    def name_of(field, key):
        name = key.name if isinstance(key, sp.Symbol) else key
        if name in learnt:
            return name
        if name in known:
            raise ModelError(f"{field}[{name}]", f"{name} is a known element, not learnt",
                             "bound only learnt estimates (or mark it learnt with W*_adapt)")
        raise ModelError(f"{field}[{name}]", f"{name!r} is not a learnt estimate of this auxiliary system",
                         f"use one of {sorted(learnt)}")

    def initial(name):
        v = learnt[name][0]
        return list(v) if isinstance(v, (list, tuple)) else [v]

    for fld in ("sigma", "e_mod"):
        number(f"aux.robust.{fld}", getattr(robust, fld), 0.0, strict=False)
    sigma = float(robust.sigma)
    for name, (_, k, _) in learnt.items():
        if h * float(k) * sigma >= 1.0:
            raise ModelError("aux.robust.sigma", f"h K sigma = {h * float(k) * sigma:.4g} >= 1 for {name}: the "
                             "sampled leakage overshoots W0", f"give sigma < 1/(h K) = {1.0 / (h * float(k)):.4g}")
    dz = robust.dead_zone
    if isinstance(dz, (list, tuple, np.ndarray)):
        if rows is None:
            raise ModelError("aux.robust.dead_zone", "is a list, but this auxiliary system has one learning error",
                             "give one threshold, e.g. dead_zone=0.01")
        for i, d in enumerate(numbers("aux.robust.dead_zone", dz, rows, ", one per state row")):
            number(f"aux.robust.dead_zone[{i}]", d, 0.0, strict=False)
    else:
        number("aux.robust.dead_zone", dz, 0.0, strict=False)

    box = robust.box
    if box is not None and not isinstance(box, dict):
        raise ModelError("aux.robust.box", f"is a {type(box).__name__}, not a dict",
                         "give {estimate name: (lo, hi)}, e.g. box={'W2_0_0': (10.0, 1000.0)}")
    bounds = {}
    for key, pair in (box or {}).items():
        name = name_of("aux.robust.box", key)
        fld = f"aux.robust.box[{name}]"
        if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
            raise ModelError(fld, f"{pair!r} is not a pair (lo, hi)", "give (lo, hi), e.g. (10.0, 1000.0)")
        lo, hi = number(f"{fld}[0]", pair[0]), number(f"{fld}[1]", pair[1])
        if not lo < hi:
            raise ModelError(fld, f"lower bound {lo:g} >= upper bound {hi:g}", "give (lo, hi) with lo < hi")
        bounds[name] = (lo, hi)  # an initial estimate outside is projected in by the first update (design check)

    nominal = robust.nominal
    if nominal is not None and not isinstance(nominal, dict):
        raise ModelError("aux.robust.nominal", f"is a {type(nominal).__name__}, not a dict",
                         "give {estimate name: W0}, e.g. nominal={'W2_0_0': 100.0}")
    centre = {name: initial(name) for name in learnt}
    for key, value in (nominal or {}).items():
        name = name_of("aux.robust.nominal", key)
        fld = f"aux.robust.nominal[{name}]"
        n = len(initial(name))
        if isinstance(value, (list, tuple, np.ndarray)):
            if n == 1:
                raise ModelError(fld, "is a list for a single estimate", "give one number")
            vals = numbers(fld, value, n, ", one per neuron")
        else:
            vals = [number(fld, value)] * n
        if name in bounds and any(not bounds[name][0] <= v <= bounds[name][1] for v in vals):
            raise ModelError(fld, f"the leakage centre is outside the box {list(bounds[name])}",
                             "give a nominal value inside the box")
        centre[name] = vals

    if robust.ball is not None:
        if not ball:
            raise ModelError("aux.robust.ball", "the network's output weights are learnt in one loop over the "
                             "neurons; a ball needs their norm after the update", "bound them with box={'net_wo': "
                             "(lo, hi), 'net_wpo': (lo, hi)} instead")
        number("aux.robust.ball", robust.ball, 0.0)


def _check_reference(model, rho: int) -> None:
    try:
        reference_derivatives(model.reference, rho, model.h, sp.Symbol("k"))
    except (ReferenceError_, sp.SympifyError, TypeError) as exc:
        raise ModelError("reference", f"y_d cannot be differentiated {rho} times: {exc}",
                         "use a smooth expression in t only (sin, cos, polynomials, exp)") from None
