"""Options and output helpers shared by the subcommands."""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys

from lnoc_codegen.examples import NAMES, SYSTEM_NAMES

# the commands that take a SystemModel (several controllers, or a manipulator); the others take
# one plant under one controller and refuse it before anything runs
SYSTEM_COMMANDS = ("generate", "flops", "check", "sil", "pil", "bench")

MODEL_FILE_HELP = ("path/to/model.py (a file defining build(seed=0, **overrides)), path/to/model.py:function or "
                   "package.module:function")


def shipped_help(command: str) -> str:
    """The shipped models a command takes, from the registry (lnoc_codegen.examples), for every
    command's help: the one-plant examples, and the multi-agent and manipulator models either as
    taken or as refused with the commands that take them."""
    systems = ", ".join(SYSTEM_NAMES)
    if command in SYSTEM_COMMANDS:
        return f"a shipped example ({', '.join(NAMES)}) or consensus or manipulator model ({systems})"
    return (f"a shipped example ({', '.join(NAMES)}; not the consensus and manipulator models {systems}, "
            f"which lnoc {', '.join(SYSTEM_COMMANDS)} take)")


def model_help(command: str) -> str:
    return f"the model: {shipped_help(command)}, {MODEL_FILE_HELP}"


def add_example(parser: argparse.ArgumentParser, seed: bool = True, nargs=None, metavar: str = "MODEL",
                help: str | None = None) -> None:
    """The model reference, --seed and --set (the name `example` is kept for the scripts that read args)."""
    parser.add_argument("example", metavar=metavar, help=help or model_help(parser.prog.split()[-1]),
                        **({"nargs": nargs} if nargs else {}))
    if seed:
        parser.add_argument("--seed", type=non_negative_int, default=0,
                            help="seed of the random initial estimates (integer >= 0, default 0)")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a model field before validation, e.g. --set law.T=0.01 "
                             "--set derivatives.1.C=1000 --set aux.K1=[4] (repeatable)")


def load_model(args, ref=None):
    """The LnocModel the command's MODEL, --seed and --set name (ModelError on any problem)."""
    from lnoc_codegen.loader import load

    return load(ref if ref is not None else args.example, seed=getattr(args, "seed", 0), sets=args.sets)


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def positive(kind=float):
    """An argparse type: a finite number of `kind` (float or int) above zero."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {kind.__name__}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value

    return parse


positive_float = positive(float)


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if hasattr(obj, "item"):
        return _clean(obj.item())
    return obj


_DATA = None        # while json_stdout is on: the real stdout, where the JSON goes


def stdout():
    """Where a command's data goes: the real stdout (sys.stdout is stderr while json_stdout is on)."""
    return _DATA if _DATA is not None else sys.stdout


@contextlib.contextmanager
def json_stdout(on: bool = True):
    """While `on`: sys.stdout is stderr, and so is file descriptor 1 (a model file's print(), a
    C library or a subprocess writing to it), so that stdout() carries the command's JSON alone."""
    global _DATA
    if not on or _DATA is not None:
        yield
        return
    real = sys.stdout
    real.flush()
    try:
        fd = real.fileno()
    except (AttributeError, OSError, ValueError):     # a capture object (pytest): Python level only
        fd = None
    saved = data = None
    if fd == 1:
        saved = os.dup(1)
        os.dup2(2, 1)
        data = open(saved, "w", encoding=getattr(real, "encoding", None) or "utf-8", closefd=False)
    _DATA, sys.stdout = (data or real), sys.stderr
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stdout, _DATA = real, None
        if saved is not None:
            data.flush()
            data.close()
            os.dup2(saved, 1)
            os.close(saved)


def print_json(obj) -> None:
    out = stdout()
    json.dump(_clean(obj), out, indent=2)
    out.write("\n")
    out.flush()


def info(msg: str) -> None:
    print(msg, file=sys.stderr)


def check_output_file(option: str, path, suffix: str | None = None):
    """An output file path that can be written: not a directory, its parent creatable."""
    from pathlib import Path

    from lnoc_codegen.errors import ModelError

    p = Path(path)
    if p.is_dir() or str(path).endswith(("/", "\\")):
        raise ModelError(option, f"{path} is a directory", f"give a file name, e.g. {Path(path) / ('out' + (suffix or ''))}")
    if suffix and p.suffix.lower() != suffix:
        raise ModelError(option, f"{path} does not end in {suffix}", f"give e.g. {p.with_suffix(suffix)}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(option, f"cannot create {p.parent}: {exc.strerror}", "give a writable directory") from None
    return p


def _step_line(b: dict) -> str:
    if b["source"] is None:
        return "  step        not checked (no model, no lnoc bench measurement)"
    cycles = b.get("cycles_max", b.get("cycles_estimate"))
    how = "measured max" if b["source"] == "measured" else "estimated"
    cb = b["costliest_block"]
    return (f"  step        {cycles:6,d} / {b['period_cycles']:,} cycles ({b.get('step_share', b['share']):.0%} of the "
            f"period, {how}" + (f"; costliest {cb['name']} {cb['cycles']:,}" if cb else "") + ")")


def budget_lines(b: dict) -> list[str]:
    """The period's budget: the step, its I/O, their sum against the limit, the worst case."""
    from lnoc_codegen.budget import io_phrase   # lazy: the CLI imports only the command it runs

    lines = [_step_line(b)]
    if b["source"] is None or "io_cycles" not in b:
        return lines
    lines.append(f"  I/O cycles  {b['io_cycles']:6,d} ({io_phrase(b)})")
    lines.append(f"  budget      {b['total_cycles']:6,d} / {b['period_cycles']:,} cycles ({b['share']:.0%} of the "
                 f"period, step and I/O; limit {b['share_max']:.0%})" + ("  OVERRUN ALLOWED" if b["allowed_overrun"] else ""))
    if b.get("worst_case_cycles") is not None:
        lines.append(f"  worst case  {b['worst_case_cycles']:6,d} cycles ({b['worst_case_share']:.0%}: the step's bound "
                     f"{b['step_bound_cycles']:,}, every float routine at its slowest, and the I/O)")
    return lines
