"""C plants for the host closed loop (host_tools/sil/cloop.c).

A C plant is a piece of C that defines four functions over double arrays, the
same four things a Python plant of host_tools/sil/plants.py does:

    static void cl_plant_apply(const double *u, double *applied);         plant.apply
    static void cl_plant_advance(double *x, const double *applied,
                                 double span, int n);                       rk4(plant.rhs, x, applied, span, n)
    static void cl_plant_sense(const double *x, double *meas);            plant.measure (controller inputs, in order)
    static void cl_plant_output(const double *x, double *y);              plant.output
    static void cl_plant_truth(const double *x, double *meas);            what the sensors measure, unquantised
                                                                          (the PIL harness's peripherals quantise it)

Two kinds exist:

* the model's own sympy plant (scenario plant None, SymbolicPlant in Python):
  x' = f(x) + g(x) u, y = h(x) and the sensors the program declares
  (`StepProgram.sensors`), printed with sympy's C99 code printer, RK4 with the
  input held over the span.  Every expression is the one SymbolicPlant
  lambdifies, with the same symbol names, so the printed order of operations is
  the same; the one difference is that sympy's C printer writes a Float with 17
  significant digits (the exact double) where lambdify writes 15.
* registered plants with a C implementation (`C_PLANTS`, by the name a scenario
  gives): "reference_dc_motor", the motor of docs/reference-motor.md, from
  host_tools/pil/motor.c (the PIL harness's motor; compiled and linked, not copied).

A scenario whose plant is a Python factory has no C version: `c_plant` raises
ModelError naming scenario.plant.
"""
from __future__ import annotations

import dataclasses
import keyword
import re
from pathlib import Path

import sympy as sp
from sympy.printing.c import C99CodePrinter

from lnoc_codegen.errors import ModelError

# libm and C names a plant symbol must not shadow as a local variable (the functions' own
# parameters are cl_-prefixed, as is every renamed symbol)
_C_TAKEN = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log", "log10",
            "pow", "sqrt", "fabs", "floor", "ceil", "fmod", "fmin", "fmax", "erf", "gamma", "lgamma", "tgamma",
            "exp2", "log2", "cbrt", "hypot", "copysign", "round", "trunc", "y0", "y1", "j0", "j1", "yn", "jn",
            "main", "abs", "signbit", "isfinite",
            "isnan", "M_PI", "M_E", "NAN", "INFINITY", "int", "double", "float", "const", "static", "void",
            "return", "for", "if", "else", "while", "do", "char", "long", "short", "unsigned", "signed"}


@dataclasses.dataclass
class CPlant:
    """What cloop.c needs from a plant: sizes, x(0), the C of the cl_plant_* functions,
    the C files to compile beside it and their include directories."""

    kind: str  # "symbolic" or the registered name
    n_x: int
    n_u: int  # size of the applied input (what cl_plant_apply writes)
    n_y: int
    x0: list
    code: str
    sources: list = dataclasses.field(default_factory=list)  # [(Path, C standard)]
    include_dirs: list = dataclasses.field(default_factory=list)
    noisy: bool = True  # the scenario's sensor_noise applies (SymbolicPlant) or not (ReferenceDCMotor)
    substeps: int = 10  # RK4 sub-steps per period (the Python plant's `substeps`)
    state_names: list = dataclasses.field(default_factory=list)


def c_plant(model, program, scenario) -> CPlant:
    """The C plant of the model's scenario (ModelError when the scenario's plant has none)."""
    plant = scenario.plant
    if plant is None:
        cp = symbolic_plant(model, program)
        cp.substeps = int(scenario.substeps)
        return cp
    if isinstance(plant, str):
        if plant not in C_PLANTS:
            raise ModelError("scenario.plant", f"plant {plant!r} has no C implementation for the C closed loop",
                             f"use one of {', '.join(C_PLANTS)} or None (the model's own plant)")
        return C_PLANTS[plant](model, program)
    raise ModelError("scenario.plant", f"{plant!r} is a Python plant factory, which the C closed loop cannot run",
                     f"use None (the model's own sympy plant) or a plant with a C implementation "
                     f"({', '.join(C_PLANTS)}), or the Python loop (host_tools.sil.run.run_closed_loop)")


# -- the model's own sympy plant ---------------------------------------------

def _identifier(printer: C99CodePrinter, sym: sp.Symbol, index: int, prefix: str) -> str:
    name = printer.doprint(sym)
    if (not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) or name in _C_TAKEN or name.startswith("cl_")
            or keyword.iskeyword(name)):
        return f"cl_{prefix}{index}"
    return name


def symbolic_plant(model, program) -> CPlant:
    """x' = f(x) + g(x) u, y = h(x), the sensors of `program`, as C (SymbolicPlant's expressions)."""
    p = model.plant
    xs, us = list(p.states), list(p.inputs)
    rhs = list(sp.Matrix([sp.sympify(f) for f in p.f]) + p.g_matrix() * sp.Matrix(us))
    outputs = [sp.sympify(h) for h in p.outputs]
    inputs = [i.name for i in program.inputs]
    missing = [n for n in inputs if n not in program.sensors]
    if missing:
        raise ModelError("plant", f"controller inputs {missing} have no sensor expression",
                         "declare how each input is measured (Measured(...) or a plant state)")
    sensors = [sp.sympify(program.sensors[n]) for n in inputs]

    known = set(xs) | set(us)
    for what, exprs in (("plant.f/plant.g", rhs), ("plant.output", outputs), ("sensors", sensors)):
        free = set().union(*(e.free_symbols for e in exprs)) - known if exprs else set()
        if what != "plant.f/plant.g":
            free -= set(us)
        if free:
            raise ModelError(what, f"uses symbols {sorted(map(str, free))} that are neither states nor inputs",
                             "give numbers for every parameter of the plant")
    for what, exprs in (("plant.output", outputs), ("sensors", sensors)):
        if any(e.free_symbols & set(us) for e in exprs):
            raise ModelError(what, "depends on the input u", "measure plant states only")

    printer = C99CodePrinter()
    xnames = [_identifier(printer, s, i, "x") for i, s in enumerate(xs)]
    unames = [_identifier(printer, s, i, "u") for i, s in enumerate(us)]
    if len(set(xnames + unames)) != len(xnames) + len(unames):
        xnames = [f"cl_x{i}" for i in range(len(xs))]
        unames = [f"cl_u{i}" for i in range(len(us))]
    rename = {s: sp.Symbol(n) for s, n in zip(xs + us, xnames + unames) if printer.doprint(s) != n}

    def c(expr) -> str:
        expr = expr.xreplace(rename) if rename else expr
        text = printer.doprint(expr)
        if "Not supported" in text or "//" in text:
            raise ModelError("plant", f"{expr} has no C99 form", "write the plant with functions C99 has")
        return text

    nx, nu = len(xs), len(us)
    uses = lambda name, body: name in re.findall(r"[A-Za-z_][A-Za-z0-9_]*", body)  # noqa: E731
    rhs_body = "".join(f"    cl_dx[{i}] = {c(e)};\n" for i, e in enumerate(rhs))
    sense_body = "".join(f"    cl_meas[{i}] = {c(e)};\n" for i, e in enumerate(sensors))
    out_body = "".join(f"    cl_y[{i}] = {c(e)};\n" for i, e in enumerate(outputs))

    def locals_for(body: str, arg: str, names, with_u: bool) -> str:
        text = "".join(f"    const double {n} = {arg}[{i}];\n" for i, n in enumerate(names) if uses(n, body))
        if with_u:
            text += "".join(f"    const double {n} = cl_u[{i}];\n" for i, n in enumerate(unames) if uses(n, body))
        return text

    from host_tools.sil.io_models import io_models_for

    io = io_models_for(model, program)
    apply_body = io.c_apply() if io else f"    for (int i = 0; i < {nu}; ++i) applied[i] = u[i];"
    sensors_fn = ("\n/* the I/O map's sensors: encoder counts, ADC codes (io_models.py) */\n#define CL_PLANT_SENSORS 1\n"
                  "static void cl_plant_sensors(double *cl_meas)\n{\n" + io.c_sense() + "\n}\n") if io else ""
    code = f"""/* The model's own plant (SymbolicPlant): x' = f(x) + g(x) u, y = h(x), the sensors. */
static void cl_rhs(const double *cl_x, const double *cl_u, double *cl_dx)
{{
{locals_for(rhs_body, "cl_x", xnames, True)}    (void)cl_x; (void)cl_u;
{rhs_body}}}

static void cl_plant_apply(const double *u, double *applied)
{{
{apply_body}
}}
{sensors_fn}

/* RK4 over `span` seconds in n sub-steps with the input held: plants.rk4, operation for operation. */
static void cl_plant_advance(double *x, const double *u, double span, int n)
{{
    const double dt = span / n;
    double k1[{nx}], k2[{nx}], k3[{nx}], k4[{nx}], t[{nx}];
    for (int s = 0; s < n; ++s) {{
        cl_rhs(x, u, k1);
        for (int i = 0; i < {nx}; ++i) t[i] = x[i] + 0.5 * dt * k1[i];
        cl_rhs(t, u, k2);
        for (int i = 0; i < {nx}; ++i) t[i] = x[i] + 0.5 * dt * k2[i];
        cl_rhs(t, u, k3);
        for (int i = 0; i < {nx}; ++i) t[i] = x[i] + dt * k3[i];
        cl_rhs(t, u, k4);
        for (int i = 0; i < {nx}; ++i) x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }}
}}

static void cl_plant_sense(const double *cl_x, double *cl_meas)
{{
{locals_for(sense_body, "cl_x", xnames, False)}    (void)cl_x;
{sense_body}}}

/* What each sensor measures, before the sensor (the PIL's peripherals quantise it). */
__attribute__((unused)) static void cl_plant_truth(const double *cl_x, double *cl_meas)
{{
    cl_plant_sense(cl_x, cl_meas);
}}

static void cl_plant_output(const double *cl_x, double *cl_y)
{{
{locals_for(out_body, "cl_x", xnames, False)}    (void)cl_x;
{out_body}}}
"""
    x0 = [float(v) for v in p.x0]
    return CPlant("symbolic", nx, nu, len(outputs), x0, code, state_names=[str(s) for s in xs])


# -- the reference DC motor (host_tools/pil/motor.c) ----------------------------

def _pil_dir() -> Path:
    from host_tools.pil.build import PIL_DIR

    return Path(PIL_DIR)


def reference_dc_motor(model, program) -> CPlant:
    """ReferenceDCMotor (plants.py) on motor.c: 8-bit PWM, dead-zone, RK4 of (3.18) with
    Coulomb friction, the 1040-count encoder.  It measures theta only and has no noise."""
    inputs = [i.name for i in program.inputs]
    if inputs != ["theta"]:
        raise ModelError("scenario.plant", f"reference_dc_motor measures only theta, the controller reads {inputs}",
                         "name the motor's output theta (output_name='theta') and measure nothing else")
    pil = _pil_dir()
    for name in ("motor.c", "motor.h"):
        if not (pil / name).is_file():
            raise ModelError("scenario.plant", f"{pil / name} is missing", "reinstall lnoc (host_tools.pil data)")
    from host_tools.sil.plants import ReferenceDCMotor as M

    params = (f"const motor_params_t motor_reference_params = {{\n    .c1 = {float(M.c1)!r}, .c2 = {float(M.c2)!r}, "
              f".c3 = {float(M.c3)!r}, .tau_c = {float(M.tau_c)!r}, .omega_s = {float(M.omega_s)!r},\n"
              f"    .u_dz = {float(M.u_dz)!r}, .v_supply = {float(M.v_supply)!r}, .cpr = {int(M.cpr)},\n}};\n")
    code = """/* The reference DC motor of docs/reference-motor.md: host_tools/pil/motor.c, with the
 * constants of host_tools.sil.plants.ReferenceDCMotor. */
#include "motor.h"

""" + params + """

/* ReferenceDCMotor.pwm: value = min(floor(255 |u| / 12), 255), u_pwm = sign(u) 12 value / 255 */
static void cl_plant_apply(const double *u, double *applied)
{
    const motor_params_t *p = &motor_reference_params;
    if (!isfinite(u[0])) { applied[0] = 0.0; return; }
    double v = floor(255.0 * fabs(u[0]) / p->v_supply);
    int value = v > 255.0 ? 255 : (int)v;
    applied[0] = motor_pwm_voltage(p, value, u[0] > 0.0 ? 1 : (u[0] < 0.0 ? -1 : 0));
}

/* RK4 in n sub-steps over span with the PWM voltage held; the dead-zone is applied once
 * (ReferenceDCMotor.rhs applies it at every stage to the same held voltage). */
static void cl_plant_advance(double *x, const double *applied, double span, int n)
{
    const motor_params_t *p = &motor_reference_params;
    const double dt = span / n;
    const double u_eff = motor_dead_zone(p, applied[0]);
    motor_state_t s = {x[0], x[1]};
    for (int i = 0; i < n; ++i) motor_rk4(p, &s, u_eff, dt);
    x[0] = s.theta;
    x[1] = s.omega;
}

/* theta_meas = count 2 pi / CPR with count = floor(theta CPR / 2 pi) (ReferenceDCMotor.measure) */
static void cl_plant_sense(const double *x, double *meas)
{
    const motor_params_t *p = &motor_reference_params;
    if (!(fabs(x[0]) < 1e15)) { meas[0] = x[0]; return; }  /* non-finite: the run stops at this step */
    motor_state_t s = {x[0], x[1]};
    long count = motor_count(p, &s);
    meas[0] = (double)(count * 2) * M_PI / (double)p->cpr;
}

static void cl_plant_output(const double *x, double *y)
{
    y[0] = x[0];
}

/* The angle before the encoder (the PIL's encoder peripheral quantises it). */
__attribute__((unused)) static void cl_plant_truth(const double *x, double *meas)
{
    meas[0] = x[0];
}
"""
    from host_tools.sil.plants import ReferenceDCMotor

    return CPlant("reference_dc_motor", 2, 1, 1, [0.0, 0.0], code, sources=[(pil / "motor.c", "gnu11")],
                  include_dirs=[pil], noisy=False, substeps=ReferenceDCMotor.substeps, state_names=["theta", "omega"])


C_PLANTS = {"reference_dc_motor": reference_dc_motor}
"""Registered plants (host_tools.sil.plants.PLANTS) that have a C implementation."""
