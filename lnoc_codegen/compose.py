"""Stage 2: compose a validated model into a StepProgram (the blocks in order),
then discretise it (stage 3).  The family (lnoc_codegen/families/) is chosen by
the model's auxiliary system; each family validates the model into typed facts
and composes the shared blocks with its own auxiliary system.
"""
from __future__ import annotations

from lnoc_codegen import ir
from lnoc_codegen.families import family_of
from lnoc_codegen.model import LnocModel


def programs(model) -> list[ir.StepProgram]:
    """Every StepProgram a model compiles to: one for an LnocModel; for a SystemModel its
    family's (one per agent for consensus, one for a manipulator)."""
    from lnoc_codegen.model import SystemModel

    if isinstance(model, SystemModel):
        return family_of(model).programs(model)
    return [compose(model)]


def compose(model: LnocModel) -> ir.StepProgram:
    """The model's StepProgram (a SystemModel with several controllers: use programs())."""
    from lnoc_codegen.model import SystemModel

    if isinstance(model, SystemModel):
        progs = family_of(model).programs(model)
        if len(progs) != 1:
            from lnoc_codegen.errors import ModelError

            raise ModelError("model", f"{model.name} has {len(progs)} controllers, not one",
                             "use lnoc_codegen.compose.programs(model) (lnoc generate writes them all)")
        return progs[0]
    family = family_of(model)
    program = family.compose(model, family.validate(model))
    # the ranges the model declares for its inputs: outside them the step refuses the input
    program.input_ranges = model.declared_input_ranges([i.name for i in program.inputs])
    program.meta["y"] = measured_outputs(model, program)
    if model.io is not None:   # the I/O map is checked here, before anything is emitted or built
        from lnoc_codegen.iomap import validate_io

        validate_io(model.io, [i.name for i in program.inputs], program.u_names)
    return program


def measured_outputs(model: LnocModel, program: ir.StepProgram) -> list:
    """Per plant output (the reference's order), the controller input whose sensor is that
    output, or None: what the firmware's telemetry and the report pair with y_d."""
    import sympy as sp

    outs = [sp.sympify(h) for h in model.plant.outputs]
    sensed = {name: sp.sympify(expr) for name, expr in program.sensors.items()}
    return [next((n for n, e in sensed.items() if sp.simplify(e - h) == 0), None) for h in outs]

