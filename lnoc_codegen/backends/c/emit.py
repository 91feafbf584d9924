"""Stage 5 (C): print the lowered program through one template per file."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import jinja2

from lnoc_codegen import ir
from lnoc_codegen.backends.c.config import CConfig
from lnoc_codegen.backends.c.printer import LnocCPrinter, function_names, literal
from lnoc_codegen.lower import lower, next_symbol

TEMPLATES = Path(__file__).parent / "templates"
STATUS_BITS = ("saturated", "nonfinite")  # bit i of the step's return value


@dataclass
class Emitted:
    files: dict[str, str]  # file name -> text

    def write(self, out_dir: Path) -> list[Path]:
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, text in self.files.items():
            (out_dir / name).write_text(text)
            paths.append(out_dir / name)
        return paths


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)


def emit(program: ir.StepProgram, flops: dict, config: CConfig = CConfig()) -> Emitted:
    names = {i.symbol: f"in->{i.name}" for i in program.inputs}
    names.update({s.symbol: f"state->{s.name}" for s in program.states})
    printer = LnocCPrinter(names)
    blocks = lower(program, cse=config.cse)

    used = set()
    for lb in blocks:
        for line in lb.lines:
            used |= line.expr.free_symbols
    output_syms = {o.symbol for o in program.outputs}
    code_blocks = []
    for lb in blocks:
        lines = []
        for line in lb.lines:
            name = printer._print(line.target)
            unused = line.kind != "next" and line.target not in used and line.target not in output_syms
            lines.append({"name": name, "expr": printer._print(line.expr), "kind": line.kind, "unused": unused})
        code_blocks.append({"name": lb.name, "doc": lb.doc, "lines": lines})

    all_exprs = [line.expr for lb in blocks for line in lb.lines]
    tables = {ph.name: [literal(v) for v in ph.table()] for ph in program.phases
              if ph.tabulated and (ph.sin_symbol in used or ph.cos_symbol in used)}
    angles_used = {ph.name for ph in program.phases if ph.symbol in used}
    prefix = program.name
    ctx = {
        "p": prefix,
        "P": prefix.upper(),
        "meta": program.meta,
        "flops": flops,
        "h": repr(program.h),
        "u_max": repr(program.u_max),
        "inputs": program.inputs,
        "outputs": [{"name": o.name, "doc": o.doc, "expr": printer._print(o.symbol)} for o in program.outputs],
        "states": program.states,
        "estimates": program.estimates(),
        "phases": program.phases,
        "uses_tick": program.tick in used,
        "tick_name": printer._print(program.tick),
        "blocks": code_blocks,
        "commits": [(s.name, printer._print(next_symbol(s.symbol))) for s in program.states
                    if any(next_symbol(s.symbol) == line.target for lb in blocks for line in lb.lines)],
        "functions": sorted(function_names(all_exprs)),
        "default_real": config.real,
        "phase_to_rad": literal(ir.PHASE_TO_RAD),
        "turn": ir.TURN,
        "literal": literal,
        "status_bits": STATUS_BITS,
        "has_saturation": program.u_max > 0,
        "u_pairs": list(zip(program.u_names, program.meta.get("u_raw", ["u_raw"]))),
        "block_ids": [b.name for b in program.blocks],
        "tables_in_flash": config.tables_in_flash,
        "tables": tables,
        "angles_used": angles_used,
    }
    env = _env()
    return Emitted({
        f"{prefix}.h": env.get_template("model.h.j2").render(**ctx),
        f"{prefix}.c": env.get_template("model.c.j2").render(**ctx),
    })
