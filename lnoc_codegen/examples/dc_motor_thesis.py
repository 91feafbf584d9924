"""The DC-motor experiment of section 3.6 on the reference motor (docs/reference-motor.md),
with the thesis's setting.  `dc_motor` is the design for the sampled loop with learning that
converges; this model keeps the thesis's numbers so that its findings stay visible
(docs/discretisation.md).

Model (3.18): theta' = omega, omega' = -c1 omega + c2 u + c3; phi1 = [omega, 1],
phi2 = 1, so W1 = [-c1, c3], W2 = c2.  omega_e comes from the differentiator
(C = 100) on the encoder angle, and the auxiliary system is built directly on
omega_e (order 1, alpha_i = 0 in the thesis's words).  T = 0.001 s, Q = 1000,
lambda = 0.1, K1 = diag(0.2, 0.4), K2 = 0.1, saturation +-7 V, h = 1 ms,
theta_d = 2 sin(4 pi t) + 1 rad.

Two choices made for the ATmega328P's cycle budget (8,000 cycles a step):
the differentiator uses the thesis's explicit Euler (the implicit one costs
~850 cycles more, and on this relay-like loop the SIL measures no gain from
it: mean |e| 0.153 explicit vs 0.158 implicit), and the law's regularisation
is "floor" (|W2^ phi2| floored at nu) instead of tikhonov (~400 cycles less).

The firmware writes the PWM when the step ends, 0.41 ms after it read the
encoder (measured in the PIL: `lnoc pil dc_motor`, latency mean); the SIL applies
u with that delay (sil_latency), without which a relay-like loop like this one
looks 1.5x better in the SIL than on the chip.

The thesis does not give W^(0); lnoc uses W1^(0) = [0, 0], W2^(0) = 50 (half
the reference motor's c2 = 100).

Beyond the thesis (docs/robust-learning.md): the learning laws carry aux.robust.
With lambda = 0.1 the learning loop is barely damped and, in this relay-like
loop, never identifies: without a modification the estimates drift (double:
W2 50 -> 209 -> 140 in 400 s) and in float W2 crosses zero after ~5 minutes,
where the law's sign flips and the loop is lost.  The default is a box, the
declared bounds -c1, c3 in [-100, 100] and c2 in [10, 1000]: the input gain keeps
its sign and stays 10 from zero (six comparisons, ~370 cycles a step on the
chip).  The e-modification (e_mod=0.2) would keep the estimates off the box's
walls too (|W2 - 50| <= u_max / nu = 35), at ~1,600 cycles more.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.examples.dc_motor import C1, C2, C3, RIG as IO, omega, plant, theta
from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Robust, SlidingModeAux, Y, t

__all__ = ["C1", "C2", "C3", "IO", "omega", "plant", "theta", "build", "SCENARIO", "VARIANTS", "ROBUST"]

# beyond the thesis: the declared bounds of W1 = [-c1, c3] and W2 = c2 (a box)
ROBUST = Robust(box={"W1_0_0": (-100.0, 100.0), "W1_0_1": (-100.0, 100.0), "W2_0_0": (10.0, 1000.0)})


# shown beside the thesis's setting in `lnoc sil dc_motor_thesis`: the thesis's PID, the
# design for the sampled loop ("designed": the T, C and learning gains `lnoc check
# dc_motor_thesis --design` chooses, docs/discretisation.md), the PID tuned on each sensor
# path (dc_motor_pid.TUNED, TUNED_C1000) and dc_motor, the design with learning that converges
VARIANTS = {
    "PID": {"example": "dc_motor_pid"},
    "LNOC designed": {"designed": True},
    "PID tuned": {"example": "lnoc_codegen.examples.dc_motor_pid:tuned"},
    "PID tuned C=1000": {"example": "lnoc_codegen.examples.dc_motor_pid:tuned_designed"},
    "LNOC (dc_motor)": {"example": "dc_motor"},
}


def true_values(c1=C1, c2=C2, c3=C3, tau_c=0.0, u_dz=0.0, v_supply=12.0, v_rig=12.0) -> dict:
    """(3.18)'s terms on a motor: -c1, c3 and the input gain the bridge delivers (the thesis's
    basis has no term for the friction or the dead-zone: they bias these)."""
    return {"W1_0_0": -c1, "W1_0_1": c3, "W2_0_0": c2 * v_supply / v_rig}


# what the SIL and PIL close the loop around (the host tools' Scenario): the reference
# motor, the firmware's measured input-to-actuation delay, the true (3.18) terms
SCENARIO = dict(plant="reference_dc_motor", latency=0.41e-3, seconds=8.0, final_window=2.0,
                true_values=true_values(), true_values_of=true_values)


def build(seed: int = 0, scheme: str = "euler", **overrides) -> LnocModel:
    args = dict(
        name="dc_motor_thesis", h=1e-3, plant=plant(), relative_degree=2,
        reference=2 * sp.sin(4 * sp.pi * t) + 1, output_name="theta",
        derivatives={1: Differentiator(C=100, scheme=scheme)}, state_map={theta: Y[0], omega: Y[1]},
        aux=SlidingModeAux(phi1=[omega, 1], phi2=[1], lam=0.1, alpha=[1], K1=[0.2, 0.4], K2=[0.1],
                           W1_0=[0.0, 0.0], W2_0=[50.0], order=1, robust=ROBUST),
        law=LnocLaw(T=0.001, Q=1000, regularisation="floor"), saturation=7.0,
        io=IO, doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
