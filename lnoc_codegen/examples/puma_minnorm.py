"""PUMA 560, minimum-velocity-norm redundancy resolution by the adaptive PNN (6.9) (section 6.5.2).

Thesis settings: Table 6.1, a2 = 0.4318, a3 = 0.438, d1 = 0.67, d3 = 0.1505, d6 = 0.2 m, the
four in the Jacobian unknown and started at 0.1 m; A = I, b = 0; zeta = 0.1; |u_i| <= 1 rad/s;
epsilon = 1e-4 s, nu = 1e4, rho of deviation 0.001; path (6.17) of period 10 s; theta(0) as
printed; lambda(0) drawn in (0, 1) (here from the seed); 20 s.

What differs (docs/manipulator.md): the network runs as 2 sweeps a step of the projection
iteration it converges to, at h = 10 ms (explicit Euler at epsilon = 1e-4 s needs h < 0.12 ms);
the learning is the backward-Euler step of (6.9c) on the measured displacement, with nu = 300
(at nu = 1e4 and 100 Hz the step amplifies rounding in weakly excited directions beyond the
float tolerance); the exciting signal is a multi-sine of deviation sigma = 0.03 rad/s at
4.2-6.7 Hz (here 0.001 would do, 0.078 % at 20 s, but the repetitive motion's estimates are
then 4.5 % off; one setting for the PUMA examples).  With Table 6.1 as printed FK(theta(0)) is
4.7 cm from r_d(0), which the zeta = 0.1 feedback closes only slowly; build(start_on_path=True)
moves the path onto FK(theta(0)).
"""
from lnoc_codegen.examples._manipulators import puma


def build(seed: int = 0, **overrides):
    return puma("puma_minnorm", seed, **overrides)


def true_values() -> dict:
    """The learnt parameters' true values (they do not change), by the estimates' names."""
    return build().true_values()
