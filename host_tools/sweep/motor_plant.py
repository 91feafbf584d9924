"""The perturbed reference motor (motor.py) as a C plant of the host closed loop, with its
parameters set at run time, so one compiled loop per controller runs every draw.

The plant is host_tools/pil/motor.c (PWM voltage, dead-zone, RK4 of (3.18) with Coulomb
friction, the encoder count), like cloop_plant.reference_dc_motor, around parameters held
in the plant's own statics instead of the constant `motor_reference_params`.  The loaded
library exports

    void sweep_motor_set(const double *v, uint64_t seed);   v in motor.PARAM_NAMES' order

which sets a draw and restarts the plant's sample counter (the load step's clock) and its
noise generator (splitmix64, Gaussian by Marsaglia's polar method); `MotorLoop.run` calls
it before each run.  Its statics start at the nominal motor, so a run that never calls it
is the reference motor's.

Importing this module registers the plant as "sweep_dc_motor" in the C closed loop's
registry (host_tools.sil.cloop_plant.C_PLANTS) -- the registry's own extension point, no
change to that module.
"""
from __future__ import annotations

import ctypes
import dataclasses
import threading

from host_tools.scenario import scenario_of
from host_tools.sil import cloop_plant
from host_tools.sil.cloop import CLoop, build_cloop
from host_tools.sweep.motor import NOMINAL, PARAM_NAMES, MotorDraw

NAME = "sweep_dc_motor"

# where each of PARAM_NAMES lands in the C (one source for the setter's order)
_C_FIELDS = {"c1": "sw_p.c1", "c2": "sw_p.c2", "c3": "sw_p.c3", "tau_c": "sw_p.tau_c", "omega_s": "sw_p.omega_s",
             "u_dz": "sw_p.u_dz", "v_supply": "sw_p.v_supply", "v_rig": "sw_v_rig", "cpr": "sw_p.cpr",
             "load": "sw_load", "load_time": "sw_load_time", "noise_counts": "sw_noise", "h": "sw_h"}


def _setter() -> str:
    lines = []
    for i, name in enumerate(PARAM_NAMES):
        cast = "(long)" if name == "cpr" else ""
        lines.append(f"    {_C_FIELDS[name]} = {cast}v[{i}];\n")
    return "".join(lines)


def _code() -> str:
    M = NOMINAL
    nominal = (f"{{.c1 = {float(M.c1)!r}, .c2 = {float(M.c2)!r}, .c3 = {float(M.c3)!r}, .tau_c = {float(M.tau_c)!r}, "
               f".omega_s = {float(M.omega_s)!r}, .u_dz = {float(M.u_dz)!r}, .v_supply = {float(M.v_supply)!r}, "
               f".cpr = {int(M.cpr)}}}")
    return f"""/* The perturbed reference motor of host_tools/sweep/motor.py (PerturbedDCMotor) on
 * host_tools/pil/motor.c, its draw set at run time by sweep_motor_set. */
#include "motor.h"

static motor_params_t sw_p = {nominal};
static double sw_v_rig = {float(M.v_supply)!r};   /* the supply the firmware's PWM scale assumes */
static double sw_load = 0.0, sw_load_time = 0.0, sw_noise = 0.0, sw_h = 1e-3;
static int64_t sw_k = 0;   /* samples sensed: the load step's clock */
static int sw_load_on = 0;
static uint64_t sw_rng = 0;
static int sw_has_spare = 0;
static double sw_spare = 0.0;

void sweep_motor_set(const double *v, uint64_t seed);
void sweep_motor_set(const double *v, uint64_t seed)
{{
{_setter()}    sw_k = 0;
    sw_load_on = 0;
    sw_rng = seed;
    sw_has_spare = 0;
}}

static uint64_t sw_next(void)   /* splitmix64 */
{{
    uint64_t z = (sw_rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}}

static double sw_gauss(void)   /* N(0, 1), Marsaglia's polar method */
{{
    if (sw_has_spare) {{ sw_has_spare = 0; return sw_spare; }}
    double a, b, q;
    do {{
        a = 2.0 * (double)(sw_next() >> 11) * 0x1.0p-53 - 1.0;
        b = 2.0 * (double)(sw_next() >> 11) * 0x1.0p-53 - 1.0;
        q = a * a + b * b;
    }} while (q >= 1.0 || q == 0.0);
    const double m = sqrt(-2.0 * log(q) / q);
    sw_spare = b * m;
    sw_has_spare = 1;
    return a * m;
}}

/* PerturbedDCMotor.pwm: value = min(floor(255 |u| / v_rig), 255), u_pwm = sign(u) v_supply value / 255 */
static void cl_plant_apply(const double *u, double *applied)
{{
    if (!isfinite(u[0])) {{ applied[0] = 0.0; return; }}
    double v = floor(255.0 * fabs(u[0]) / sw_v_rig);
    int value = v > 255.0 ? 255 : (int)v;
    applied[0] = motor_pwm_voltage(&sw_p, value, u[0] > 0.0 ? 1 : (u[0] < 0.0 ? -1 : 0));
}}

/* RK4 in n sub-steps over span with the PWM voltage held; the load, once on, is part of c3. */
static void cl_plant_advance(double *x, const double *applied, double span, int n)
{{
    motor_params_t p = sw_p;
    if (sw_load_on) p.c3 = sw_p.c3 - sw_load;
    const double dt = span / n;
    const double u_eff = motor_dead_zone(&p, applied[0]);
    motor_state_t s = {{x[0], x[1]}};
    for (int i = 0; i < n; ++i) motor_rk4(&p, &s, u_eff, dt);
    x[0] = s.theta;
    x[1] = s.omega;
}}

/* PerturbedDCMotor.measure: the load's clock, then count = floor(theta CPR / 2 pi + noise) */
static void cl_plant_sense(const double *x, double *meas)
{{
    sw_load_on = (double)sw_k * sw_h >= sw_load_time - 0.5 * sw_h;
    ++sw_k;
    if (!(fabs(x[0]) < 1e15)) {{ meas[0] = x[0]; return; }}  /* non-finite: the run stops at this step */
    double c = x[0] * (double)sw_p.cpr / (2.0 * M_PI);
    if (sw_noise > 0.0) c += sw_noise * sw_gauss();
    const long count = (long)floor(c);
    meas[0] = (double)(count * 2) * M_PI / (double)sw_p.cpr;
}}

static void cl_plant_output(const double *x, double *y)
{{
    y[0] = x[0];
}}

__attribute__((unused)) static void cl_plant_truth(const double *x, double *meas)
{{
    meas[0] = x[0];
}}
"""


def sweep_dc_motor(model, program) -> cloop_plant.CPlant:
    """The C plant for the C closed loop (registered as "sweep_dc_motor"): the reference
    motor's checks and files, this module's code."""
    return dataclasses.replace(cloop_plant.reference_dc_motor(model, program), kind=NAME, code=_code())


cloop_plant.C_PLANTS.setdefault(NAME, sweep_dc_motor)


class MotorLoop:
    """The C closed loop of one controller on the perturbed motor: built once, then
    `run(draw, seconds)` for any draw.  Not thread-safe: the draw lives in the library's
    statics (a lock per loop serialises runs; the sweep's workers run one thread each)."""

    def __init__(self, model, controller: str = "float", gen=None, scenario=None):
        sc = (scenario or scenario_of(model)).replace(plant=NAME)
        self.loop = CLoop(model, controller, gen=gen, scenario=sc)
        # the library the loop loaded: dlopen of the same path gives the same handle, so the same statics
        lib = ctypes.CDLL(str(build_cloop(self.loop.gen, self.loop.plant, controller)))
        self._set = lib.sweep_motor_set
        self._set.restype = None
        self._set.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_uint64]
        self.lock = threading.Lock()

    def run(self, draw: MotorDraw, seconds: float, record: bool = True):
        """The CLoopRun of `draw` for `seconds` from t = 0 (host_tools.sil.cloop.CLoop.run)."""
        steps = max(1, int(round(seconds / self.loop.h)))
        p = draw.params(self.loop.h, seconds)
        values = (ctypes.c_double * len(PARAM_NAMES))(*[float(p[n]) for n in PARAM_NAMES])
        with self.lock:
            self._set(values, ctypes.c_uint64(draw.noise_seed))
            return self.loop.run(steps, record=record)
