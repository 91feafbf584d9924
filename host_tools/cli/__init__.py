"""The `lnoc` console script.

Each subcommand lives in its own module `cmd_<name>.py` in this package and
exposes `register(subparsers)`, which adds its parser and sets `func`.
`func(args)` returns the process exit code.  Data goes to stdout,
diagnostics to stderr.

Exit codes: 0 success, 1 a check or budget failed, 2 bad input (model or
option), 3 a tool (compiler, simulator, serial port) failed.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from lnoc_codegen.errors import LnocError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_TOOL_FAILED = 0, 1, 2, 3

# the commands that take a SystemModel (several controllers, or a manipulator); the others take
# one plant under one controller and refuse it before anything runs
SYSTEM_COMMANDS = ("generate", "flops", "check", "sil", "pil", "bench")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of `command` alone when it names one: only its
    module is imported then (the others import heavy packages, e.g. sympy, that a replay of
    an unchanged model does not need)."""
    parser = argparse.ArgumentParser(prog="lnoc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    package = sys.modules[__name__]
    names = sorted(m.name for m in pkgutil.iter_modules(package.__path__) if m.name.startswith("cmd_"))
    if f"cmd_{command}" in names:
        names = [f"cmd_{command}"]
    for name in names:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv and not argv[0].startswith("-") else None)
    args = parser.parse_args(argv)
    try:
        if args.command not in SYSTEM_COMMANDS:
            refuse_system_models(args)
        return int(args.func(args) or 0)
    except LnocError as exc:
        print(f"lnoc {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except OSError as exc:  # a file or device the command was given: one line, not a traceback
        where = f" {exc.filename}" if exc.filename else ""
        print(f"lnoc {args.command}: error:{where}: {exc.strerror or exc}. Fix: check the path and its permissions",
              file=sys.stderr)
        return EXIT_TOOL_FAILED


def refuse_system_models(args) -> None:
    """A command for one controller given a shipped multi-agent or manipulator model: one line
    naming the commands that take it."""
    from lnoc_codegen.errors import ModelError

    refs = getattr(args, "example", None)
    refs = refs if isinstance(refs, list) else [refs] if refs else []
    from lnoc_codegen.examples import NAMES

    for ref in refs:
        if not isinstance(ref, str) or ref in NAMES:
            continue
        from lnoc_codegen.loader import load
        from lnoc_codegen.model import SystemModel

        model = load(ref, seed=getattr(args, "seed", 0), sets=getattr(args, "sets", ()))
        if isinstance(model, SystemModel):
            raise ModelError(f"model {ref!r}", f"is a {type(model).__name__} ({model.family} family); `lnoc "
                             f"{args.command}` takes one plant under one controller",
                             f"use lnoc {', '.join(SYSTEM_COMMANDS)} with it")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
