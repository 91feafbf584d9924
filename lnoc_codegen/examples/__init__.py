"""The shipped example models.  Each module has `build(seed: int = 0, **overrides) -> LnocModel`
and, beside it, the SCENARIO the host tools simulate it in (see docs/tutorial.md)."""
from __future__ import annotations

NAMES = ("example1", "example2", "vanderpol", "dc_motor", "dc_motor_thesis", "dc_motor_pid", "vessel", "vessel_noisy",
         "linear", "ch4_sim", "dc_motor_nn")
# SystemModels (lnoc_codegen.model.SystemModel): several controllers, or a manipulator; the
# commands that take one controller (pil, bench, replay, ...) refuse them or run each agent
SYSTEM_NAMES = ("consensus10", "puma_minnorm", "puma_repetitive", "puma_d6_jump", "puma_d6_wear", "jaco2_circle")


def load(name: str, seed: int = 0, **overrides):
    """A shipped example, or any model reference (see lnoc_codegen.loader)."""
    from lnoc_codegen.loader import load as load_ref

    return load_ref(name, seed=seed, **overrides)
