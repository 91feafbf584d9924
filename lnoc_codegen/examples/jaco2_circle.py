"""Kinova JACO2 drawing a circle of 0.2 m diameter, minimum velocity norm, adaptive PNN (6.9)
(section 6.6, the experiment).

Thesis settings: Table 6.3 with a2 = 0.41, d1 = 0.2755, d3 = -0.0098, d4 = -0.2501,
d5 = -0.0856, d6 = -0.1578 m (W does not depend on d1: a2, d3, d4, d5, d6 learnt);
|u_i| <= 1 rad/s; epsilon = 1e-4 s; nu = 4; rho of deviation 0.001; r_d from the exact
kinematics.

What differs (the thesis does not give them): theta(0) (a posture with a well-conditioned J),
the circle's period (10 s) and plane (x-y, starting at f(theta(0))), zeta = 1, the nominal
values (each parameter 10 % off) and the run (20 s, simulated: no arm here).  nu = 300 and
sigma = 0.03 rad/s instead of 4 and 0.001: with the thesis's the estimates of the weakly excited
directions do not settle in 20 s.  The excitation enters the index's linear term
(excitation="null", as puma_d6_jump).  The network and the learning are discretised as in
puma_minnorm (docs/manipulator.md).
"""
from lnoc_codegen.examples._manipulators import (JACO_DH, JACO_THETA0, JACO_TRUE, JACO_UNKNOWN, circle_from,
                                                 lambda0)
from lnoc_codegen.manipulator import ManipulatorModel

NOMINAL = {p: 1.1 * JACO_TRUE[p] for p in JACO_UNKNOWN}
RADIUS, PERIOD = 0.1, 10.0


def build(seed: int = 0, **overrides):
    fields = dict(name="jaco2_circle", h=0.01, dh=JACO_DH, params=dict(JACO_TRUE), unknown=list(JACO_UNKNOWN),
                  nominal=dict(NOMINAL), path=[0, 0, 0], theta0=list(JACO_THETA0), qdot_min=[-1.0] * 6,
                  qdot_max=[1.0] * 6, zeta=1.0, epsilon=1e-4, nu=300.0, sigma=0.03, excitation="null",
                  lambda0=lambda0(seed))
    fields.update(overrides)
    if "path" not in overrides:
        fields["path"] = circle_from(fields, RADIUS, PERIOD)
    return ManipulatorModel(**fields)


def true_values() -> dict:
    """The learnt parameters' true values (they do not change), by the estimates' names."""
    return build().true_values()
