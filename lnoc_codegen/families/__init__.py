"""Controller families: each composes the shared blocks with its own auxiliary
system, behind one interface:

    NAME, AUX_TYPES                      which models it takes (by the auxiliary system)
    validate(model) -> validate.Facts    every check, ModelError naming the field
    compose(model, facts) -> StepProgram
    check(model, facts) -> DesignReport  the design-time conditions of its chapter

sliding_mode    chapter 3: output feedback, sliding-mode auxiliary system (3.8)
state_feedback  chapter 2: full state, auxiliary system (2.23), law (2.26)
model_free      chapter 4: sigmoid network (4.16) learnt by the auxiliary system (4.13)

Two families take a SystemModel instead (named by the model's class, not its aux):
consensus       chapter 5: one controller per agent of a multi-agent system (5.5), (5.13)
projection      chapter 6: the adaptive projection network of a redundant manipulator (6.9)
"""
from __future__ import annotations

import importlib

from lnoc_codegen.errors import ModelError

FAMILIES = ("sliding_mode", "state_feedback", "model_free")
SYSTEM_FAMILIES = ("consensus", "projection")


def family(name: str):
    return importlib.import_module(f"lnoc_codegen.families.{name}")


def family_of(model):
    """The family module whose auxiliary system the model uses (a SystemModel names its own)."""
    from lnoc_codegen.model import SystemModel

    if isinstance(model, SystemModel):
        return family(model.family)
    aux = getattr(model, "aux", None)
    for name in FAMILIES:
        mod = family(name)
        if isinstance(aux, mod.AUX_TYPES):
            return mod
    known = ", ".join(t.__name__ for name in FAMILIES for t in family(name).AUX_TYPES if t is not type(None))
    raise ModelError("aux", f"{type(aux).__name__} is not an auxiliary system lnoc knows", f"use one of {known}")
