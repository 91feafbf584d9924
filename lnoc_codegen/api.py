"""The generator's public API: load, validate, check, count, generate.  The CLI
(and the tests) use these; nothing here knows the host tools."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lnoc_codegen import ir
from lnoc_codegen.backends.c import CConfig, emit
from lnoc_codegen.compose import compose
from lnoc_codegen.design import DesignReport
from lnoc_codegen.design import check as _design_check
from lnoc_codegen.files import atomic_dir, write_text
from lnoc_codegen.flops import count_program
from lnoc_codegen.loader import load
from lnoc_codegen.model import LnocModel
from lnoc_codegen.validate import Facts
from lnoc_codegen.validate import validate as _validate

BUILD_ROOT = Path("build")

__all__ = ["load", "validate", "check", "flops", "generate", "compose", "GeneratedCode"]


@dataclass
class GeneratedCode:
    """What `generate` wrote: the C pair, the intermediate form and the interface
    description (the machine-readable contract of the C: structs, estimates, status bits)."""

    program: ir.StepProgram
    flops: dict
    c_file: Path
    h_file: Path
    out_dir: Path
    # the .h and .c as this generation wrote them (file name -> text): what a host build
    # compiles, whatever another generation of the same name wrote into out_dir since
    texts: dict = field(default_factory=dict)

    @property
    def json_file(self) -> Path:
        return self.out_dir / f"{self.program.name}.json"

    @property
    def interface_file(self) -> Path:
        return self.out_dir / f"{self.program.name}.interface.json"

    @property
    def codes(self) -> list:
        """[self]: the controllers a generation wrote, as for a GeneratedSystem."""
        return [self]


@dataclass
class GeneratedSystem:
    """What `generate` wrote for a SystemModel with several controllers: one GeneratedCode each."""

    codes: list
    out_dir: Path

    @property
    def programs(self) -> list:
        return [c.program for c in self.codes]


def validate(model: LnocModel) -> Facts:
    """Every check of the model's family; raises ModelError naming the field and the fix."""
    return _validate(model)


def check(model: LnocModel, programs: list | None = None) -> DesignReport:
    """The design-time report: poles in continuous time and under sampling at h, the
    differentiator's reach, and the estimated cycle budget on the ATmega328P.  programs: the
    model's StepPrograms when the caller has composed them already (compose.programs)."""
    rep = _design_check(model)
    _add_budget(rep, model, programs)
    return rep


def _add_budget(rep: DesignReport, model: LnocModel, progs: list | None = None) -> None:
    try:
        from lnoc_codegen import budget
    except ImportError:  # pragma: no cover - the estimate is optional
        return
    from lnoc_codegen.compose import programs

    for prog in progs if progs is not None else programs(model):
        rep.findings += budget.budget_findings(prog)


def flops(model: LnocModel, cse: bool = True) -> dict:
    """FLOPs per step and per block (section 2.4.4), math calls by name; for a SystemModel with
    several controllers {"controllers": {name: counts}}."""
    from lnoc_codegen.compose import programs

    progs = programs(model)
    if len(progs) > 1:
        return {"controllers": {p.name: count_program(p, cse=cse) for p in progs}}
    return count_program(progs[0], cse=cse)


def generate(model: LnocModel, out_dir: str | Path | None = None, real: str = "float",
             config: CConfig | None = None, out_hint: str | None = None, programs: list | None = None):
    """Emit <name>.h, <name>.c, <name>.json (the StepProgram) and <name>.interface.json
    into out_dir (default build/<name>/gen).  out_hint: the --out to name in the
    regeneration command of the header (default: none).  programs: the model's StepPrograms
    when the caller has composed them already.  A SystemModel with several controllers gives
    a GeneratedSystem (one GeneratedCode each, side by side), any other model a GeneratedCode."""
    config = config or CConfig(real=real)
    from lnoc_codegen.compose import programs as compose_programs
    from lnoc_codegen.model import SystemModel

    progs = programs if programs is not None else compose_programs(model)
    final = Path(out_dir if out_dir is not None else BUILD_ROOT / model.name / "gen")
    with atomic_dir(final) as tmp:           # the model's directory whole, or as it was
        written = [emit_program(p, model, tmp, config, out_hint) for p in progs]
    # the texts too: the host builds compile them (sil.build.source_dir), not the files read back
    codes = [GeneratedCode(c.program, c.flops, final / c.c_file.name, final / c.h_file.name, final, texts=c.texts)
             for c in written]
    if isinstance(model, SystemModel) and len(codes) > 1:
        return GeneratedSystem(codes, final)
    return codes[0]


def emit_program(program: ir.StepProgram, model, out_dir, config: CConfig, out_hint: str | None = None):
    """Write one program's <name>.h, .c, .json and .interface.json into out_dir."""
    program.meta.update(provenance(model, out_hint))
    counts = count_program(program, cse=config.cse)
    out_dir = Path(out_dir if out_dir is not None else BUILD_ROOT / model.name / "gen")
    emitted = emit(program, counts, config)
    paths = emitted.write(out_dir)
    h_file = next(p for p in paths if p.suffix == ".h")
    c_file = next(p for p in paths if p.suffix == ".c")
    write_text(out_dir / f"{program.name}.json", program.to_json())
    return GeneratedCode(program, counts, c_file, h_file, out_dir,
                         texts={p.name: emitted.files[p.name] for p in (h_file, c_file)})


def provenance(model: LnocModel, out_hint: str | None = None) -> dict:
    src = getattr(model, "source", None)
    if src is None:
        return {"ref": f"a model built in Python ({model.name})", "regenerate": "lnoc_codegen.generate(model, ...)"}
    return {"ref": src.ref, "file": src.path.name if src.path else src.module.__name__,
            "file_hash": src.file_hash or "-", "regenerate": src.command("generate", out_hint)}
