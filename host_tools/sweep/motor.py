"""The perturbed reference motor of the robustness study: docs/reference-motor.md with its
parameters drawn over stated ranges, a load-torque step mid-run and encoder noise.

The motor's equation (3.18) with friction, J ω' = −b ω + k u_eff + τ3 − Tc tanh(ω/ωs), is
written per unit inertia: c1 = b/J, c2 = k/J, c3 = τ3/J, τc = Tc/J.  A draw scales the
inertia by j = J/J0, so every per-inertia term (c1, c2, c3, τc and the load) is divided by
j; b (viscous friction and back-EMF together) gets its own factor; τc, the dead-zone and
the supply voltage are drawn on their own.  The firmware still assumes the rig's 12 V
(PWM value = ⌊255 |u| / 12⌋, the I/O map's `v_supply`); the bridge delivers the drawn
supply, so a low supply is a lower input gain the controller does not know about.

    ranges = Ranges()                       # the study's ranges (the docstrings give the units)
    draw = draw_motor(17, ranges, seed=0)   # draw 17; draw 0 is the nominal motor
    draw.params(h=1e-3, seconds=8.0)        # what the C plant (motor_plant.py) is set to

Draw 0 is the unperturbed reference motor, bit for bit (tests/test_sweep.py).
`PerturbedDCMotor` is the same plant in Python (the interface of ReferenceDCMotor), the
specification the C plant is tested against.
"""
from __future__ import annotations

import dataclasses
import math
import random

import numpy as np

from host_tools.sil.plants import ReferenceDCMotor

NOMINAL = ReferenceDCMotor  # c1, c2, c3, tau_c, omega_s, u_dz, v_supply, cpr: each written once, there

# what the C plant's setter takes, in this order (motor_plant.py writes its C from this tuple)
PARAM_NAMES = ("c1", "c2", "c3", "tau_c", "omega_s", "u_dz", "v_supply", "v_rig", "cpr", "load", "load_time",
               "noise_counts", "h")


@dataclasses.dataclass(frozen=True)
class Ranges:
    """Uniform ranges (lo, hi) of a draw.  Per-inertia quantities are given at the nominal
    inertia J0 and divided by the drawn J/J0."""

    inertia: tuple = (0.8, 1.25)       # J / J0: c1, c2, c3, tau_c and the load scale as 1/J
    viscous: tuple = (0.5, 2.0)        # b / b0, viscous friction and back-EMF: c1 = 5 b/b0 / (J/J0), 1/s
    tau_c: tuple = (5.0, 30.0)         # Coulomb friction level at J0, rad/s^2 (nominal 15)
    u_dz: tuple = (0.1, 0.6)           # the driver's dead-zone, V (nominal 0.3)
    v_supply: tuple = (10.8, 13.2)     # the bridge's supply, V (nominal 12, the firmware assumes 12)
    load: tuple = (-100.0, 100.0)      # load-torque step at J0, rad/s^2 (100 = 1 V of c2 = 100)
    load_at: float = 0.5               # when the load steps on, as a fraction of the run
    noise_counts: tuple = (0.0, 2.0)   # std of the encoder's noise, counts (before the count is floored)


@dataclasses.dataclass(frozen=True)
class MotorDraw:
    """One plant of the study: the factors drawn and the motor they make."""

    index: int
    inertia: float = 1.0
    viscous: float = 1.0
    tau_c0: float = float(NOMINAL.tau_c)   # at J0
    u_dz: float = float(NOMINAL.u_dz)
    v_supply: float = float(NOMINAL.v_supply)
    load0: float = 0.0                      # at J0
    load_at: float = 0.5
    noise_counts: float = 0.0
    noise_seed: int = 0

    @property
    def nominal(self) -> bool:
        return self == MotorDraw(self.index, load_at=self.load_at, noise_seed=self.noise_seed)

    def motor(self) -> dict:
        """The per-inertia terms of (3.18) with friction, and the rig, for this draw."""
        j = self.inertia
        return {"c1": float(NOMINAL.c1) * self.viscous / j, "c2": float(NOMINAL.c2) / j, "c3": float(NOMINAL.c3) / j,
                "tau_c": self.tau_c0 / j, "omega_s": float(NOMINAL.omega_s), "u_dz": self.u_dz,
                "v_supply": self.v_supply, "v_rig": float(NOMINAL.v_supply), "cpr": int(NOMINAL.cpr),
                "load": self.load0 / j, "noise_counts": self.noise_counts}

    def params(self, h: float, seconds: float) -> dict:
        """PARAM_NAMES -> value for a run of `seconds` at period h."""
        return {**self.motor(), "load_time": self.load_at * seconds, "h": float(h)}

    def columns(self) -> dict:
        """What a results row says about the plant: the factors and the motor."""
        m = self.motor()
        return {"draw": self.index, "inertia": self.inertia, "viscous": self.viscous, **{k: m[k] for k in (
            "c1", "c2", "c3", "tau_c", "u_dz", "v_supply", "load")}, "load_at": self.load_at,
            "noise_counts": self.noise_counts, "noise_seed": self.noise_seed}


def draw_motor(index: int, ranges: Ranges = Ranges(), seed: int = 0) -> MotorDraw:
    """Draw `index` of the study seeded by `seed`: uniform in each range, from a generator
    seeded by (seed, index) so a draw does not depend on how many others are made.  Draw 0
    is the nominal motor (no load step, no noise)."""
    if index == 0:
        return MotorDraw(0, load_at=ranges.load_at)
    rng = np.random.default_rng([int(seed), int(index)])

    def u(pair):
        return float(rng.uniform(*pair))

    return MotorDraw(int(index), inertia=u(ranges.inertia), viscous=u(ranges.viscous), tau_c0=u(ranges.tau_c),
                     u_dz=u(ranges.u_dz), v_supply=u(ranges.v_supply), load0=u(ranges.load), load_at=ranges.load_at,
                     noise_counts=u(ranges.noise_counts), noise_seed=int(rng.integers(0, 2**63)))


class PerturbedDCMotor(ReferenceDCMotor):
    """A draw of the study in Python, with ReferenceDCMotor's interface (for
    host_tools.sil.run.run_closed_loop): the specification of motor_plant.py's C.

    The load acts from the first sample at t >= load_time - h/2 on (the plant counts
    samples in `measure`, which the loop calls once a sample).  Encoder noise: N(0, σ²)
    counts added before the count is floored, from Python's random (the C plant's
    generator is another, so a noisy draw is statistically equal, not identical)."""

    def __init__(self, draw: MotorDraw, h: float, seconds: float):
        super().__init__()
        p = draw.params(h, seconds)
        for name in PARAM_NAMES:
            setattr(self, name, p[name])
        self.cpr = int(self.cpr)
        self._k, self._load_on = 0, False
        self._rng = random.Random(draw.noise_seed)

    def measure(self, x) -> dict:
        self._load_on = self._k * self.h >= self.load_time - 0.5 * self.h
        self._k += 1
        c = x[0] * self.cpr / (2 * math.pi)
        if self.noise_counts > 0.0:
            c += self.noise_counts * self._rng.gauss(0.0, 1.0)
        return {"theta": math.floor(c) * 2 * math.pi / self.cpr}
