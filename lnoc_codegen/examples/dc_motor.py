"""The DC motor of section 3.6 on the reference motor (docs/reference-motor.md), designed
for the sampled loop and with learning that converges (docs/learning.md).
`dc_motor_thesis` keeps the thesis's setting (T = h = 1 ms, C = 100, its basis and gains).

Model (3.18) with what biases the thesis's estimates written into the basis: Coulomb
friction in each direction of motion and the driver's dead-zone,

    theta'' = -c1 omega + f+ s+(omega) + f- s-(omega) + c2 dz(u),
    s+- = (1 +- sgn~(omega)) / 2,   sgn~(x) = min(max(x / 1 rad/s, -1), 1),

so W1 = [-c1, f+, f-] with f+- = c3 -+ tau_c (the load and the friction met moving forward
and backward), W2 = c2, and the dead-zone's Wd = c2 d (lnoc_codegen.model.DeadZoneInverse),
which the law inverts.  The constant load c3 alone is 2 rad/s^2, a thousandth of what the
motor's input gives: no 8 s run on a 1040-count encoder resolves it to 10 %, while f+ and f-
(the torque met in each direction, what the law compensates) are resolved to a few percent.

Learning: from the prediction error of the auxiliary system run on the encoder angle and on
every regressor through a / (s + a), a = 50 rad/s (`filter`: the filtered parametric model,
Ioannou & Sun 1996 section 4.3; not from the differentiator's omega_e, whose lag and
transients at the friction's and the dead-zone's jumps bias the estimates), each estimate's
gain normalised to 16 /s on its own regressor (`lnoc check dc_motor --design`, rule 3).

The design for the sampled loop (`lnoc check dc_motor --design`, docs/discretisation.md):
T = 40 ms, the smallest on the series where the differentiator's quantisation noise (C = 1000
on a 1040-count encoder, ~2.6 rad/s) spends at most a quarter of the +-7 V (rule 1b); C = 1000
for the reference's 316 rad/s^2 (rule 2); the gains of rule 3.  The differentiator is the
thesis's explicit Euler and the learning explicit Euler too: the step takes ~12,000 of the
16,000 cycles of 1 ms on the ATmega328P; the auxiliary system's y^ as the law's velocity
(`observe`, less noise) and the input-delay regressor would not fit (docs/learning.md).

Box (declared bounds): -c1 in [-100, 100], f+- in [-500, 500], c2 in [10, 1000] (the input
gain keeps its sign, 10 from zero), Wd in [0, 200] (a dead-zone below 2 V at c2 = 100).
"""
from __future__ import annotations

import dataclasses

import sympy as sp

from lnoc_codegen.iomap import Encoder, HBridge, IoMap
from lnoc_codegen.model import (DeadZoneInverse, Differentiator, LnocLaw, LnocModel, Plant, Robust, SlidingModeAux, Y,
                                smooth_sign, t)

theta, omega, u = sp.symbols("theta omega u", real=True)

# the reference motor's nominal (3.18) terms (its plant, the true values of the estimates)
C1, C2, C3 = 5.0, 100.0, -2.0
# the reference motor's own friction and dead-zone (docs/reference-motor.md: the SIL's and the
# PIL's motor takes them from here): Coulomb level tau_c, its tanh speed, the dead-zone
TAU_C, OMEGA_S, U_DZ = 15.0, 0.05, 0.3

OMEGA_SIGN = 1.0        # rad/s: the smooth sign of the rate, linear within +-1 rad/s
DEAD_ZONE_WIDTH = 0.3   # V: the dead-zone inverse's smooth sign, linear within +-0.3 V at W2(0)

ROBUST = Robust(box={"W1_0_0": (-100.0, 100.0), "W1_0_1": (-500.0, 500.0), "W1_0_2": (-500.0, 500.0),
                     "W2_0_0": (10.0, 1000.0), "Wd_0_0": (0.0, 200.0)})

# shown beside it in `lnoc sil dc_motor` and `lnoc demo`: the thesis's setting, the design
# procedure on the thesis's model, the thesis's PID and the PIDs tuned on each sensor path
VARIANTS = {
    "LNOC thesis": {"example": "dc_motor_thesis"},
    "LNOC thesis designed": {"example": "dc_motor_thesis", "designed": True},
    "PID": {"example": "dc_motor_pid"},
    "PID tuned": {"example": "lnoc_codegen.examples.dc_motor_pid:tuned"},
    "PID tuned C=1000": {"example": "lnoc_codegen.examples.dc_motor_pid:tuned_designed"},
}


def plant() -> Plant:
    return Plant(states=[theta, omega], input=u, f=[omega, -C1 * omega + C3], g=[0, C2], output=theta,
                 x0=[0.0, 0.0], doc="(3.18) with the reference motor's c1, c2, c3",
                 units={theta: "rad", omega: "rad/s", u: "V"})


# the rig of section 3.6: how the controller meets the UNO (lnoc_codegen/iomap.py), the one
# place its pins, the encoder's counts and the bridge's supply are defined (a frame every
# 10 ms, the thesis's telemetry: dc_motor_thesis, dc_motor_pid and dc_motor_nn use RIG)
RIG = IoMap(inputs={"theta": Encoder(cpr=1040, rate_name="omega_e")},   # D2/D3, rad
            outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"), v_supply=12.0)},
            pwm_hz=976.5625, doc="section 3.6: 1040-count encoder, H-bridge from a 12 V supply")
# this controller's: a frame every 20 ms.  Its 58-byte frame (five estimates) does not fit the
# 10 ms the line carries beside a step of ~60 % of the period (the firmware sends between steps:
# at 10 ms a third of the frames are dropped, measured in the PIL)
IO = dataclasses.replace(RIG, telemetry_ms=20)


def true_values(c1=C1, c2=C2, c3=C3, tau_c=TAU_C, u_dz=U_DZ, v_supply=12.0, v_rig=12.0) -> dict:
    """What each estimate should learn on a motor: -c1, f+- = c3 -+ tau_c, the input gain the
    bridge delivers c2 v_supply / v_rig, and Wd = that gain times the dead-zone plus the 8-bit
    PWM's mean truncation (half a step, v_rig / 510 V of the command: the firmware floors
    255 |u| / v_rig), which the law's inverse meets as dead-zone too."""
    gain = c2 * v_supply / v_rig
    return {"W1_0_0": -c1, "W1_0_1": c3 - tau_c, "W1_0_2": c3 + tau_c, "W2_0_0": gain,
            "Wd_0_0": gain * (u_dz * v_rig / v_supply + v_rig / 510.0)}


# what the SIL and PIL close the loop around (the host tools' Scenario): the reference
# motor, the firmware's measured input-to-actuation delay, the true values of the estimates
SCENARIO = dict(plant="reference_dc_motor", latency=0.34e-3, seconds=8.0, final_window=2.0,
                true_values=true_values(), true_values_of=true_values)


def build(seed: int = 0, **overrides) -> LnocModel:
    sgn = smooth_sign(omega, OMEGA_SIGN)
    aux = SlidingModeAux(phi1=[omega, (1 + sgn) / 2, (1 - sgn) / 2], phi2=[1], lam=50.0, alpha=[1],
                         K1=[2.66, 1740.0, 1740.0], K2=[112.0], W1_0=[0.0, 0.0, 0.0], W2_0=[50.0], order=1,
                         robust=ROBUST, dead_zone=DeadZoneInverse(W0=0.0, K=1100.0, width=DEAD_ZONE_WIDTH),
                         filter=50.0, learn_every=2)
    args = dict(
        name="dc_motor", h=1e-3, plant=plant(), relative_degree=2,
        reference=2 * sp.sin(4 * sp.pi * t) + 1, output_name="theta",
        derivatives={1: Differentiator(C=1000, scheme="euler")}, state_map={theta: Y[0], omega: Y[1]},
        aux=aux, law=LnocLaw(T=0.04, Q=1000, regularisation="floor"), saturation=7.0,
        io=IO, doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
