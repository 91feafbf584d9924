"""PUMA 560, minimum velocity norm, with a tool change: d6 jumps from 0.2 to 0.3 m at t = 10 s
(Remark 7, Fig. 6.6).

Thesis settings: those of puma_minnorm except zeta = 8.  What differs: as puma_minnorm, and
the excitation enters the index's linear term (excitation="null"), so the network moves it into
the null space of J^ and the end effector does not feel it once J^ is right (final-window error
0.05 mm instead of 1.7 mm).  Only the simulated arm changes (plant_params).  At the jump r moves by
0.1 m in one step, more than any joint motion of a step can; the learning skips such a step
(blocks/projection_net.learning) and re-learns d6 from the next.
"""
import sympy as sp

from lnoc_codegen.examples._manipulators import puma
from lnoc_codegen.model import t

D6 = sp.Piecewise((0.2, t < 10), (0.3, True))


def build(seed: int = 0, **overrides):
    return puma("puma_d6_jump", seed, **{"zeta": 8.0, "excitation": "null", "plant_params": {"d6": D6}, **overrides})


def true_values(at: float = 20.0) -> dict:
    """The true values at the end of the 20-s run (d6 = 0.3 m after the jump)."""
    return build().true_values(at)
