"""PUMA 560, repetitive-motion redundancy resolution by the adaptive PNN (6.9) (section 6.5.3).

Thesis settings: those of puma_minnorm (Table 6.1, the unknown a2, a3, d3, d6 started at 0.1 m,
zeta = 0.1, |u_i| <= 1 rad/s, epsilon = 1e-4 s, nu = 1e4, path (6.17), 20 s) with
b = gamma (theta - theta(0)), gamma = 0.1; Table 6.2 lists |theta_i(20) - theta_i(0)|.

What differs: as puma_minnorm (the projection iteration at h = 10 ms, the backward-Euler
learning on the measured displacement with nu = 300, a multi-sine excitation of sigma =
0.03 rad/s).  With Table 6.1 as printed FK(theta(0)) is 4.7 cm from r_d(0), and on these
kinematics gamma = 0.1 does not stop the drift of joints 1, 3, 4, 5 even with the exact W
(0.29 .. 1.24 rad after 20 s): the displacements differ from Table 6.2's because the
kinematics do (the thesis's Appendix is missing), not because of the learning.
build(start_on_path=True, gamma=1.0) gives Table 6.2's order (docs/manipulator.md).
"""
from lnoc_codegen.examples._manipulators import puma


def build(seed: int = 0, **overrides):
    return puma("puma_repetitive", seed, **{"gamma": 0.1, **overrides})


def true_values() -> dict:
    """The learnt parameters' true values (they do not change), by the estimates' names."""
    return build().true_values()
