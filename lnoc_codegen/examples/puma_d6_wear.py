"""PUMA 560, minimum velocity norm, welding with a rod that wears: d6 = 0.2 - 0.0075 t m
(Remark 7, Fig. 6.7).

Thesis settings: those of puma_minnorm except zeta = 8.  What differs: as puma_minnorm, and
the excitation enters the index's linear term (excitation="null"), so the network moves it into
the null space of J^ and the end effector does not feel it once J^ is right (final-window error
0.12 mm instead of 1.7 mm).  Only the simulated arm changes (plant_params).  (6.9c) assumes W
constant: the wear's d6' z_6 in r' is read as an error of the other parameters, so the
estimates are biased (by ~ d6' / |phi u|: several %, d6 itself ~50 %) while the tracking holds.
"""
from lnoc_codegen.examples._manipulators import puma
from lnoc_codegen.model import t

D6 = 0.2 - 0.0075 * t


def build(seed: int = 0, **overrides):
    return puma("puma_d6_wear", seed, **{"zeta": 8.0, "excitation": "null", "plant_params": {"d6": D6}, **overrides})


def true_values(at: float = 20.0) -> dict:
    """The true values at the end of the 20-s run (d6 = 0.05 m)."""
    return build().true_values(at)
