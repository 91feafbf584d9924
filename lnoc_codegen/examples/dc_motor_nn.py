"""Section 4.6: model-free LNOC of the DC motor, on the reference motor
(docs/reference-motor.md).

l = 10 neurons with b_j = -5 + j (j = 1..10, centres on [-4, 5]), c_j = 1e-4,
w_ij, w_o(0), w'_o(0) from (0, 1) with the seed (the simulative example's
settings, as the thesis says); network input z = [theta, omega_e]; T = 0.001,
gamma = 3, lambda = 3, alpha = [2, 1], d0 = 1e-4, differentiator C = 100 (the
thesis's explicit Euler), saturation +-7 V, theta_r = 4 sin(pi t / 5) + 0.2 rad.

On the ATmega328P a sigmoid by expf costs ~2,500 cycles; the generated one takes a
cubic below |x| = 1/32 (error < 6.2e-11), which with c = 1e-4 is every neuron here:
the step takes ~46,900 cycles (`lnoc bench dc_motor_nn`), ~335 Hz at most, so it
still cannot run at 1 kHz on the UNO.  The SIL runs it at 1 kHz with the input applied at the sample.

Beyond the thesis (docs/robust-learning.md): every output weight is kept in
[-10, 10] by a box (a clamp in the learning loop), so |F_nn|, |F'_nn| <= 10 l.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.examples import ch4_sim, dc_motor
from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Robust, SigmoidNetworkAux, Y, t

theta, omega = dc_motor.theta, dc_motor.omega


REFERENCE = 4 * sp.sin(sp.pi * t / 5) + sp.Rational(1, 5)

# beside it in `lnoc sil dc_motor_nn`: the chapter-3 controller on the same motor and reference
VARIANTS = {"ch. 3 LNOC (dc_motor_thesis), same reference": {"example": "dc_motor_thesis",
                                                             "overrides": {"reference": REFERENCE}}}


SCENARIO = dict(plant="reference_dc_motor", seconds=20.0, final_window=5.0, performance=(0.001, 1000.0))


def build(seed: int = 0, scheme: str = "implicit", **overrides) -> LnocModel:
    net = ch4_sim.network(seed, 10, 2, bias=[-5.0 + j for j in range(1, 11)], wo_max=1.0)
    aux = SigmoidNetworkAux(inputs=[theta, omega], lam=3.0, gamma=3.0, alpha=[2, 1], d0=1e-4, scheme=scheme,
                            robust=Robust(box={"net_wo": (-10.0, 10.0), "net_wpo": (-10.0, 10.0)}), **net)
    args = dict(
        name="dc_motor_nn", h=1e-3, plant=dc_motor.plant(), relative_degree=2,
        reference=REFERENCE, output_name="theta",
        derivatives={1: Differentiator(C=100, scheme="euler")}, state_map={theta: Y[0], omega: Y[1]},
        aux=aux, law=LnocLaw(T=0.001, Q=1000), saturation=7.0, io=dc_motor.RIG, doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
