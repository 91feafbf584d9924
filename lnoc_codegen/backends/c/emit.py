"""Stage 5 (C): print the lowered program through one template per file."""
from __future__ import annotations

import functools
import os

from dataclasses import dataclass
from pathlib import Path

import jinja2
import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.backends.c import interface
from lnoc_codegen.backends.c.config import CConfig
from lnoc_codegen.backends.c.printer import LnocCPrinter, function_names, literal
from lnoc_codegen.files import write_text
from lnoc_codegen.lower import DIRECT_TABLE_DOC, lowered, next_symbol

TEMPLATES = Path(__file__).parent / "templates"
STATUS_BITS = ir.STATUS_BITS  # bit i of the step's return value


@dataclass
class Emitted:
    files: dict[str, str]  # file name -> text

    def write(self, out_dir: Path) -> list[Path]:
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, text in self.files.items():
            write_text(out_dir / name, text)
            paths.append(out_dir / name)
        return paths


@functools.lru_cache(maxsize=None)
def _env() -> jinja2.Environment:
    """One environment a process: it keeps the compiled templates (compiling them is most of an
    emit's time; jinja2 recompiles a template whose file changed), and a process finds them
    compiled by the one before in the bytecode cache (`_bytecode_cache`)."""
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                              bytecode_cache=_bytecode_cache())


class _TemplateCache(jinja2.FileSystemBytecodeCache):
    """jinja2's cache of compiled templates, which a directory that cannot be written to only
    turns off (the template is compiled as without a cache)."""

    def dump_bytecode(self, bucket) -> None:
        try:
            super().dump_bytecode(bucket)
        except OSError:
            pass


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """The compiled templates in $XDG_CACHE_HOME/lnoc/templates (~/.cache/lnoc/templates), as
    Python keeps compiled modules: compiling the four templates took 0.1 s of every `lnoc
    generate`.  jinja2 keys each by the template's name and checks its source's checksum and the
    Python version, so an edited template is compiled again.  LNOC_TEMPLATE_CACHE=0: none."""
    if os.environ.get("LNOC_TEMPLATE_CACHE") == "0":
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    directory = os.path.join(base, "lnoc", "templates")
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError:
        return None
    return _TemplateCache(directory) if os.access(directory, os.W_OK | os.R_OK) else None


def emit(program: ir.StepProgram, flops: dict, config: CConfig = CConfig()) -> Emitted:
    names = {i.symbol: f"in->{i.name}" for i in program.inputs}
    names.update({s.symbol: f"state->{s.name}" for s in program.states})
    printer = LnocCPrinter(names)
    internal = LnocCPrinter(names, order="none")   # the lines of a large block (lower.LARGE_BLOCK_DOC)
    blocks = lowered(program, cse=config.cse)

    used = set()
    for lb in blocks:
        for line in lb.lines:
            used |= line.expr.free_symbols
        if lb.layer is not None:
            used |= set().union(*(e.free_symbols for e in lb.layer.forward_exprs()))
            for _, e in lb.layer.sums + lb.layer.array_updates:
                used |= e.free_symbols
    output_syms = {o.symbol for o in program.outputs}
    code_blocks = []
    for lb in blocks:
        if lb.layer is not None:
            code_blocks.append({"name": lb.name, "doc": lb.doc, "lines": [],
                                "raw": _layer_forward(lb.layer, printer, program.name)})
            continue
        sincos = []
        lp = internal if lb.large else printer
        printer.paired.clear()   # a pair is computed in its own block: another block prints sin and cos
        internal.paired.clear()
        for k, (arg, sin_e, cos_e) in enumerate(_sincos_pairs(lb)):
            var = f"{lb.name}_sc{k}"
            lp.paired.update({sin_e: f"{var}.s", cos_e: f"{var}.c"})
            sincos.append({"name": var, "arg": lp._print(arg)})
        lines = []
        for line in lb.lines:
            name = lp._print(line.target)
            unused = line.kind != "next" and line.target not in used and line.target not in output_syms
            # a comparison CSE took out is a truth value: uint8_t, not a float to convert and test
            # (not a Symbol, which sympy also counts as Boolean)
            ctype = "uint8_t" if isinstance(line.expr, (sp.core.relational.Relational,
                                                        sp.logic.boolalg.BooleanFunction)) else "LNOC_REAL"
            text = lp.print_plain(line.expr) if lb.large else lp._print(line.expr)
            lines.append({"name": name, "expr": text, "kind": line.kind, "unused": unused,
                          "ctype": ctype})
        block = {"name": lb.name, "doc": lb.doc, "lines": lines, "sincos": sincos}
        if lb.gate is not None:   # an `if`: its next values are declared before it with their `else`
            block["gate"] = printer._print(lb.gate)
            block["otherwise"] = [{"name": printer._print(t), "expr": printer._print(e)} for t, e in lb.otherwise]
        code_blocks.append(block)

    # Two phases: `output` runs the blocks up to the saturation and returns u as
    # early as possible (the firmware writes the PWM right after it); `update`
    # runs the rest (the learning) and advances the state.  What `update` needs
    # from `output` travels in a work struct.
    split = next((i for i, b in enumerate(blocks) if b.name == "saturation"), len(blocks) - 1) + 1
    out_part, upd_part = code_blocks[:split], code_blocks[split:]
    # The input check runs right after the reference block (y_d depends on time only, so a
    # step that refuses its input still reports it) and before anything reads an input.
    n_pre = 1 if out_part and out_part[0]["name"] == "reference" else 0
    pre_part, out_part = out_part[:n_pre], out_part[n_pre:]
    defined_early = {line.target for lb in blocks[:split] for line in lb.lines}
    needed_late = set()
    for lb in blocks[split:]:
        for line in lb.lines:
            needed_late |= line.expr.free_symbols
    for layer in program.layers():  # the learning of a layer runs with the state advance
        for _, e in layer.array_updates:
            needed_late |= e.free_symbols
    defined_early |= {sym for layer in program.layers() for sym, _ in layer.sums}
    early_names = {printer._print(sym) for sym in defined_early}
    outputs_early = [o for o in program.outputs if printer._print(o.symbol) in early_names
                     or o.symbol in {i.symbol for i in program.inputs}]
    outputs_late = [o for o in program.outputs if o not in outputs_early]
    # next values of the early blocks go straight into the state when nothing later reads
    # that state; signals the late blocks need are read back from `out` when they are
    # outputs; only the rest travels in the work struct
    state_of_next = {next_symbol(s.symbol): s for s in program.states}
    commit_early = [(state_of_next[line.target].name, printer._print(line.target))
                    for lb in blocks[:split] for line in lb.lines
                    if line.kind == "next" and state_of_next[line.target].symbol not in needed_late]
    early_out = {o.symbol: o.name for o in outputs_early}
    early = [(line.target, line.kind) for lb in blocks[:split] for line in lb.lines]
    early += [(sym, "sum") for lb in blocks[:split] if lb.layer is not None for sym, _ in lb.layer.sums]
    from_out = [(printer._print(sym), early_out[sym]) for sym, _ in early if sym in needed_late and sym in early_out]
    committed = {name for name, _ in commit_early}
    work = [printer._print(sym) for sym, kind in early
            if (sym in needed_late and sym not in early_out)
            or (kind == "next" and state_of_next[sym].name not in committed)]

    targets = {line.target for lb in blocks for line in lb.lines}
    all_exprs = [line.expr for lb in blocks for line in lb.lines]
    for layer in program.layers():
        all_exprs += layer.forward_exprs() + [e for _, e in layer.sums + layer.array_updates]
    tables = {ph.name: [literal(v) for v in ph.table()] for ph in program.phases
              if ph.tabulated and not ph.two_level and not ph.split
              and (ph.sin_symbol in used or ph.cos_symbol in used)}
    split = {ph.name: {k: [literal(v) for v in t] for k, t in ph.split_tables().items()} for ph in program.phases
             if ph.split and (ph.sin_symbol in used or ph.cos_symbol in used)}
    two_level = [ph for ph in program.phases if ph.two_level and (ph.sin_symbol in used or ph.cos_symbol in used)]
    sincos_used = any(b.get("sincos") for b in code_blocks)
    angles_used = {ph.name for ph in program.phases if ph.symbol in used}
    # a single-table phase whose signals are tabulated may leave its sine or cosine unread
    trig_used = {sym.name for ph in program.phases if ph.tabulated
                 for sym in (ph.sin_symbol, ph.cos_symbol) if sym in used}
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
        "outputs_early": [{"name": o.name, "expr": printer._print(o.symbol)} for o in outputs_early],
        "outputs_late": [{"name": o.name, "expr": printer._print(o.symbol)} for o in outputs_late],
        "pre_part": pre_part,
        "out_part": out_part,
        "input_checks": [_input_check(i.name, program.input_ranges.get(i.name)) for i in program.inputs],
        "refused_outputs": _refused_outputs(program, printer, with_reference=bool(n_pre)),
        "input_ranges": dict(program.input_ranges),
        "status_docs": ir.STATUS_DOCS,
        "float_max": repr(ir.FLOAT_MAX),
        "upd_part": upd_part,
        "work": work,
        "commit_early": commit_early,
        "from_out": from_out,
        "states": program.states,
        "estimates": program.estimates(),
        "phases": program.phases,
        "uses_tick": program.tick in used,
        "tick_base": program.uses_tick,
        "tick_name": printer._print(program.tick),
        "blocks": code_blocks,
        "commits": [(s.name, printer._print(next_symbol(s.symbol))) for s in program.states
                    if next_symbol(s.symbol) in targets and s.name not in committed],
        "functions": sorted(function_names(all_exprs)),
        "default_real": config.real,
        "phase_to_rad": literal(ir.PHASE_TO_RAD),
        "turn": ir.TURN,
        "literal": literal,
        "status_bits": STATUS_BITS,
        "has_saturation": program.u_max > 0,
        "output_first": any(getattr(b, "gate", None) is not None for b in program.blocks),
        "u_pairs": list(zip(program.u_names, program.u_raw_names)),
        "block_ids": [b.name for b in program.blocks],
        "tables_in_flash": config.tables_in_flash,
        "tables": tables,
        "arrays": [{"name": a.name, "count": layer.count, "doc": a.doc, "init": [literal(v) for v in a.init]}
                   for layer in program.layers() for a in layer.arrays],
        "layer_tables": [{"name": f"{program.name}_{name}", "data": [literal(v) for v in vals]}
                         for layer in program.layers() for name, (_, vals) in layer.tables.items()],
        "direct_tables": [{"name": name, "data": [literal(v) for v in vals]}
                          for lb in blocks for name, vals in lb.tables.items()],
        "direct_table_doc": DIRECT_TABLE_DOC,
        "layer_work": [(f"{layer.name}_sigma_v", layer.count) for layer in program.layers()],
        "layer_updates": [_layer_update(layer, printer, program.name) for layer in program.layers()],
        "angles_used": angles_used,
        "trig_used": trig_used,
        "tunables": program.tunables,
        "two_level": two_level,
        "split": split,
        "split_doc": ir.SPLIT_DOC,
        "two_level_tables": [[literal(v) for v in t] for t in ir.two_level_tables()] if (two_level or sincos_used)
        else [],
        "sincos_used": sincos_used,
        "sincos_doc": ir.SINCOS_DOC,
        "two_level_doc": ir.TWO_LEVEL_DOC,
        "two_pi_over_2_32": literal(2.0 * 3.141592653589793 / 2**32),
        "derived": [{"name": str(sym), "expr": printer._print(e)} for sym, e in program.derived()],
    }
    env = _env()
    header = env.get_template("model.h.j2").render(**ctx)
    # the contract for the host tools, from the same context the structs are printed from
    described = interface.describe(program, config, ctx, header)
    return Emitted({
        f"{prefix}.h": header,
        f"{prefix}.c": env.get_template("model.c.j2").render(**ctx),
        interface.file_name(prefix): interface.to_json(described),
    })


def _input_check(name: str, bounds) -> str:
    """The C test that refuses one input (ir.input_refused): its declared range, which a NaN
    fails too, or the finite check on the bit pattern (LNOC_NOT_FLOAT, model.c.j2)."""
    if bounds is None:
        return f"LNOC_NOT_FLOAT(in->{name})"
    lo, hi = bounds
    return f"!(in->{name} >= {literal(lo)} && in->{name} <= {literal(hi)})"


def _refused_outputs(program: ir.StepProgram, printer: LnocCPrinter, with_reference: bool) -> list[dict]:
    """What each output is on a refused step: u and u_raw the safe value, the reference's
    outputs as computed (time still advances), every other output 0."""
    refs = set(program.reference_outputs()) if with_reference else set()
    u_like = set(program.u_names) | set(program.u_raw_names)
    out = []
    for o in program.outputs:
        if o.name in refs:
            expr = printer._print(o.symbol)
        elif o.name in u_like:
            expr = literal(ir.SAFE_U)
        else:
            expr = literal(0.0)
        out.append({"name": o.name, "expr": expr})
    return out


def _loop_printer(layer, printer: LnocCPrinter, prefix: str) -> LnocCPrinter:
    names = dict(printer._names)
    names.update({sym: f"LNOC_TABLE({prefix}_{name}, j)" for name, (sym, _) in layer.tables.items()})
    names.update({a.element: f"state->{a.name}[j]" for a in layer.arrays})
    return LnocCPrinter(names)


def _layer_forward(layer, printer: LnocCPrinter, prefix: str) -> str:
    """The loop of a LayerBlock: sigma_j from the tables, the sums accumulated."""
    lp = _loop_printer(layer, printer, prefix)
    sig = lp._print(layer.sigma)
    out = [f"    LNOC_REAL {lp._print(sym)} = LNOC_F(0.0);" for sym, _ in layer.sums]
    out.append(f"    for (uint16_t j = 0; j < {layer.count}u; ++j) {{")
    out += [f"        const LNOC_REAL {lp._print(sym)} = {lp._print(e)};" for sym, e in layer.pre]
    out.append(f"        const LNOC_REAL {sig} = {lp._print(layer.body)};")
    out.append(f"        work->{layer.name}_sigma_v[j] = {sig};")
    out += [f"        {lp._print(sym)} += {lp._print(e)};" for sym, e in layer.sums]
    out.append("    }")
    return "\n".join(out)


def _layer_update(layer, printer: LnocCPrinter, prefix: str) -> str:
    """The learning of a LayerBlock's arrays, element by element, old values first."""
    lp = _loop_printer(layer, printer, prefix)
    sig = lp._print(layer.sigma)
    out = [f"    for (uint16_t j = 0; j < {layer.count}u; ++j) {{",
           f"        const LNOC_REAL {sig} = work->{layer.name}_sigma_v[j];"]
    out += [f"        const LNOC_REAL next_{name} = {lp._print(e)};" for name, e in layer.array_updates]
    out += [f"        state->{name}[j] = next_{name};" for name, _ in layer.array_updates]
    out.append("    }")
    return "\n".join(out)


def _sincos_pairs(lb) -> list[tuple]:
    """(a, sin(a), cos(a)) for every angle a of which a block takes both the sine and the cosine,
    when a is known at the block's start (none of its own lines defines what a reads): computed
    once per step by lnoc_sincos (ir.SINCOS_DOC) instead of two libm calls."""
    own = {line.target for line in lb.lines}
    funcs = set()
    for line in lb.lines:
        funcs |= {f for f in line.expr.atoms(sp.Function) if f.func in (sp.sin, sp.cos)}
    pairs = []
    for f in sorted(funcs, key=str):
        if f.func is sp.sin and sp.cos(f.args[0]) in funcs and not (f.args[0].free_symbols & own):
            pairs.append((f.args[0], f, sp.cos(f.args[0])))
    return pairs
