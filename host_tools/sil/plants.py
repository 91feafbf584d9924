"""Plants the SIL closes the loop around, integrated accurately between samples.

The controller's Euler step is not used here: the plant takes `substeps`
classical RK4 steps per sample period with the input held (zero-order hold).
"""
from __future__ import annotations

import math
import random

import sympy as sp

from lnoc_codegen.model import LnocModel


def rk4(rhs, x, u, h, substeps):
    dt = h / substeps
    for _ in range(substeps):
        k1 = rhs(x, u)
        k2 = rhs([a + 0.5 * dt * b for a, b in zip(x, k1)], u)
        k3 = rhs([a + 0.5 * dt * b for a, b in zip(x, k2)], u)
        k4 = rhs([a + dt * b for a, b in zip(x, k3)], u)
        x = [a + dt / 6.0 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
    return x


class SymbolicPlant:
    """x' = f(x) + g(x) u from the model, sensors as the program declares them,
    optionally with seeded Gaussian measurement noise on every sensor."""

    def __init__(self, model: LnocModel, program, seed: int = 0, substeps: int = 10, noise: float = 0.0):
        p = model.plant
        xs, us = list(p.states), p.inputs
        self.substeps = int(substeps)
        self.x0 = [float(v) for v in p.x0]
        rhs = sp.Matrix([sp.sympify(f) for f in p.f]) + p.g_matrix() * sp.Matrix(us)
        self._rhs = sp.lambdify([xs, us], list(rhs), "math")
        self._names = list(program.sensors)
        self._sense = sp.lambdify([xs], [sp.sympify(e) for e in program.sensors.values()], "math")
        self._out = sp.lambdify([xs], [sp.sympify(h) for h in p.outputs], "math")
        self.noise = float(noise)
        self._rng = random.Random(1000 + seed)
        from host_tools.sil.io_models import io_models_for

        self.io = io_models_for(model, program)   # the I/O map's sensors and actuators, if declared

    def rhs(self, x, u):
        return self._rhs(x, u)

    def apply(self, u: list) -> list:
        return self.io.apply(u) if self.io else list(u)

    def measure(self, x) -> dict:
        vals = self._sense(x)
        if self.noise:
            vals = [v + self._rng.gauss(0.0, self.noise) for v in vals]
        m = dict(zip(self._names, vals))
        return self.io.sense(m) if self.io else m

    def output(self, x) -> list:
        return [float(v) for v in self._out(x)]


class ReferenceDCMotor:
    """The motor of docs/reference-motor.md: (3.18) plus dead-zone, Coulomb
    friction, 8-bit PWM and a 1040-count encoder."""

    substeps = 10
    # Each constant is written once, in the dc_motor example: the (3.18) terms c1, c2, c3 (its
    # nominal model), the friction and the driver's dead-zone (the true values of its
    # estimates); the encoder's counts and the bridge's supply are its I/O map's (the rig).  The C motor
    # (host_tools/pil/motor.c, for the C closed loop and the PIL) gets all of them from here
    # (host_tools/sil/cloop_plant.py writes motor_reference_params).
    from lnoc_codegen.examples.dc_motor import C1 as c1, C2 as c2, C3 as c3, RIG as _rig
    from lnoc_codegen.examples.dc_motor import OMEGA_S as omega_s, TAU_C as tau_c, U_DZ as u_dz
    v_supply = _rig.outputs["u"].v_supply
    cpr = _rig.inputs["theta"].cpr
    del _rig
    # what a perturbed motor (host_tools/sweep/motor.py) changes: the firmware scales its PWM to
    # the rig's supply v_rig whatever the bridge delivers, and a load torque acts once switched on
    v_rig = v_supply
    load, _load_on = 0.0, False

    def __init__(self, *_args):
        self.x0 = [0.0, 0.0]

    def pwm(self, u: float) -> float:
        if not math.isfinite(u):
            return 0.0
        value = min(int(math.floor(255.0 * abs(u) / self.v_rig)), 255)
        return math.copysign(self.v_supply * value / 255.0, u)

    def rhs(self, x, u_pwm):
        _, w = x
        c3 = self.c3 - self.load if self._load_on else self.c3
        u_eff = math.copysign(max(abs(u_pwm) - self.u_dz, 0.0), u_pwm)
        return [w, -self.c1 * w + self.c2 * u_eff + c3 - self.tau_c * math.tanh(w / self.omega_s)]

    def apply(self, u) -> float:
        """u: the controller's voltage (a float, or a one-element list)."""
        return self.pwm(u[0] if isinstance(u, (list, tuple)) else u)

    def counts(self, theta: float) -> int:
        return math.floor(theta * self.cpr / (2 * math.pi))

    def measure(self, x) -> dict:
        return {"theta": self.counts(x[0]) * 2 * math.pi / self.cpr}

    def output(self, x) -> list:
        return [float(x[0])]


PLANTS = {"reference_dc_motor": ReferenceDCMotor}
"""Plants a scenario can name (Scenario.plant)."""


def plant_for(model: LnocModel, program, seed: int = 0, scenario=None):
    from host_tools.scenario import scenario_of

    return (scenario or scenario_of(model)).make_plant(model, program, seed)
