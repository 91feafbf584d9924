"""What every family shares: the output-feedback front (measured output, its
derivatives from sensors or the differentiator, the reference) and the common
tail (stage 3, discretise; literals as floats; the program's own checks)."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks import differentiator, reference
from lnoc_codegen.blocks.common import nfloat, real
from lnoc_codegen.discretise import discretise
from lnoc_codegen.model import LnocModel, Measured, Setpoint, Y
from lnoc_codegen.symbolic import reference_derivatives
from lnoc_codegen.validate import check_units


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
    units: dict = None  # name -> unit the model declares (validate.check_units)
    y_unit: str = ""
    u_unit: str = ""

    def unit_of_derivative(self, j: int) -> str:
        return ir.derivative_unit(self.y_unit, j)


def output_front(model: LnocModel, rho: int) -> Front:
    units = check_units(model)
    y_unit = units.get(model.output_name, "")
    inputs = [ir.Signal(model.output_name, Y[0], "measured output y", y_unit)]
    ys, diff = [Y[0]], None
    for j in range(1, rho):
        src = model.derivatives[j]
        if isinstance(src, Measured):
            inputs.append(ir.Signal(f"dy{j}", Y[j], f"measured y^({j})", ir.derivative_unit(y_unit, j)))
        else:
            diff = src
        ys.append(Y[j])
    k = real("k")
    if isinstance(model.reference, Setpoint):   # from outside, through the prefilter
        from lnoc_codegen.blocks import prefilter

        rblock, refs, states = prefilter.build(model.reference, rho, model.h,
                                               tunable(model, "setpoint", model.reference.value))
        phases, blocks = [], [rblock]
    else:
        ref = reference_derivatives(model.reference, rho, model.h, k)
        phases = [ir.make_phase(f"phase{i}", sym, w, model.h) for i, (sym, w) in enumerate(ref.phases)]
        rblock, refs = reference.build(ref, phases)
        blocks, states = [rblock], []
    if diff is not None:
        z1, z2 = differentiator.states()
        spec = differentiator.DifferentiatorSpec(C=diff.C, h=model.h, scheme=diff.scheme)
        blocks.append(differentiator.build(spec, w=Y[0], out=Y[1], z1=z1, z2=z2))
        states += [ir.State("diff_z1", z1, 0.0, "differentiator z1 (3.16)"),
                   ir.State("diff_z2", z2, 0.0, "differentiator z2 (3.16)")]
    return Front(inputs, states, blocks, ys, k, phases, refs, units, y_unit,
                 units.get(str(model.plant.inputs[0]), ""))


def finish(prog: ir.StepProgram, model: LnocModel | None = None) -> ir.StepProgram:
    """Stage 3 and the common tail of every family: the model's tunables, discretise, literals
    as floats, check."""
    if model is not None and (model.tunable or isinstance(model.reference, Setpoint)):
        add_tunables(model, prog)
    discretise(prog)
    for b in prog.blocks:
        b.assigns = [(sym, nfloat(e)) for sym, e in b.assigns]
        b.updates = [(sym, nfloat(e)) for sym, e in b.updates]
        b.derived = [(sym, nfloat(e)) for sym, e in b.derived]
        if isinstance(b, ir.LayerBlock):
            b.body = nfloat(b.body)
            b.pre = [(sym, nfloat(e)) for sym, e in b.pre]
            b.sums = [(sym, nfloat(e)) for sym, e in b.sums]
            b.array_updates = [(name, nfloat(e)) for name, e in b.array_updates]
    prog.validate()
    return prog


def order_states(states):
    """Estimates last, so a struct dump reads: differentiator, auxiliary, estimates."""
    return [s for s in states if not s.name.startswith("W")] + [s for s in states if s.name.startswith("W")]


def sensors(model: LnocModel, inputs) -> dict:
    """What each controller input measures, in the plant's states (for simulation)."""
    sensors = {model.output_name: sp.sympify(model.plant.output)}
    for j, src in model.derivatives.items():
        if isinstance(src, Measured):
            sensors[f"dy{j}"] = sp.sympify(src.expr)
    for i in inputs:
        sensors.setdefault(i.name, i.symbol)  # a measured plant state
    return sensors


# -- tunable parameters (LnocModel.tunable) -------------------------------------------------

# model field -> (what it is, its unit given the model's units); the families that read each
TUNABLE = {
    "law.T": "the law's prediction horizon T (3.3), s",
    "law.Q": "the law's output weight Q (3.3)",
    "law.nu": "the law's regularisation nu (Remark 1)",
    "saturation": "the saturation bound u_max (3.19)",
    "setpoint": "the setpoint r of the reference's prefilter (model.Setpoint)",
}
TUNABLE_FAMILIES = {"sliding_mode": ("law.T", "law.Q", "law.nu", "saturation", "setpoint"),
                    "model_free": ("law.T", "saturation", "setpoint")}


def tunable_name(path: str) -> str:
    return "tune_" + path.replace(".", "_")


def tunable(model, path: str, value):
    """The value a block builds with: the number, or the tunable's symbol when the model
    declares `path` tunable (the block then reads it, or constants derived from it, from the state)."""
    if path in (getattr(model, "tunable", None) or {}) or (path == "setpoint" and isinstance(model.reference, Setpoint)):
        from lnoc_codegen.blocks.common import real

        return real(tunable_name(path))
    return value


def _default(model: LnocModel, path: str) -> float:
    if path == "setpoint":
        return float(model.reference.value)
    if path == "law.nu":
        from lnoc_codegen.model import nu_of

        return float(nu_of(model.law))
    obj = model
    for part in path.split("."):
        obj = getattr(obj, part)
    return float(obj)


def add_tunables(model: LnocModel, program: ir.StepProgram) -> None:
    """The model's tunables (checked: a field the family can tune, a finite range that holds the
    model's own value) and the constants derived from them, as states of the program."""
    import math

    import sympy as sp

    from lnoc_codegen.errors import ModelError

    family = program.meta.get("family", "")
    allowed = TUNABLE_FAMILIES.get(family, ())
    if model.tunable is not None and not isinstance(model.tunable, dict):
        raise ModelError("tunable", f"{model.tunable!r} is not a dict", 'give {"law.T": (lo, hi), ...}')
    items = dict(model.tunable or {})
    if isinstance(model.reference, Setpoint):   # a setpoint is written at run time: always tunable
        items.setdefault("setpoint", (model.reference.lo, model.reference.hi))
    tunables = []
    for path, rng in items.items():
        where = f"tunable.{path}"
        if path not in allowed:
            fix = f"tunable fields of the {family} family: {', '.join(allowed)}" if allowed else \
                f"the {family} family has no tunable fields yet; remove tunable"
            raise ModelError(where, "is not a tunable field" if path not in TUNABLE else f"is not tunable in the "
                             f"{family} family", fix)
        ok = isinstance(rng, (tuple, list)) and len(rng) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in rng)
        if not ok or not rng[0] < rng[1]:
            raise ModelError(where, f"{rng!r} is not (lo, hi) with finite lo < hi", "give (lo, hi), e.g. (0.002, 0.05)")
        lo, hi = float(rng[0]), float(rng[1])
        if path not in ("law.nu", "setpoint") and lo <= 0:
            raise ModelError(where, f"lo = {lo:g} must be > 0 ({TUNABLE[path]})", "give a positive lower bound")
        if lo < 0 and path != "setpoint":
            raise ModelError(where, f"lo = {lo:g} must be >= 0", "give a non-negative lower bound")
        try:
            default = _default(model, path)
        except (AttributeError, TypeError) as exc:
            raise ModelError(where, f"the model has no number at {path} ({exc})", "give the field a value") from exc
        if not lo <= default <= hi:
            raise ModelError(where, f"the model's own {path} = {default:g} is outside [{lo:g}, {hi:g}]",
                             "widen the range to hold the model's value")
        name = tunable_name(path)
        sym = sp.Symbol(name, real=True)
        tunables.append(ir.Tunable(path, name, sym, default, lo, hi, doc=TUNABLE[path]))
    values = {t.symbol: t.default for t in tunables}
    states = [ir.State(t.name, t.symbol, t.default, f"tunable: {t.doc}, in [{t.lo:g}, {t.hi:g}]") for t in tunables]
    for sym, expr in program.derived():
        states.append(ir.State(str(sym), sym, float(expr.xreplace(values)), f"derived from tunables: {expr}"))
    program.states = list(program.states) + states
    program.tunables = tunables
