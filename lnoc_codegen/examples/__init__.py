"""The shipped example models.  Each module has `build(seed: int = 0) -> LnocModel`."""
from __future__ import annotations

import importlib

from lnoc_codegen.errors import ModelError

NAMES = ("example1", "example2", "vanderpol", "dc_motor", "dc_motor_pid", "vessel", "vessel_noisy", "linear", "ch4_sim",
         "dc_motor_nn")


def load(name: str, seed: int = 0, **overrides):
    if name not in NAMES:
        raise ModelError("example", f"unknown example {name!r}", f"use one of {', '.join(NAMES)}")
    module = importlib.import_module(f"lnoc_codegen.examples.{name}")
    return module.build(seed=seed, **overrides)
