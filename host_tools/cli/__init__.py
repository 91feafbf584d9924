"""The `lnoc` console script.

Each subcommand lives in its own module `cmd_<name>.py` in this package and
exposes `register(subparsers)`, which adds its parser and sets `func`.
`func(args)` returns the process exit code.  Data goes to stdout,
diagnostics to stderr.

Exit codes: 0 success, 1 a check or budget failed, 2 bad input (model or
option), 3 a tool (compiler, simulator, serial port) or a file failed, 130
interrupted (Ctrl-C).

With --json (and generate's --dump) stdout carries the JSON alone: whatever else
writes to it while the command runs (a model file's print(), a tool's output) goes
to stderr (host_tools.cli.common.json_stdout).
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import pkgutil
import sys
import traceback
from pathlib import Path

from host_tools.cli.common import SYSTEM_COMMANDS, json_stdout
from lnoc_codegen.errors import LnocError, ModelError

EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_TOOL_FAILED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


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
    command = argv[0] if argv and not argv[0].startswith("-") else None
    try:
        parser = build_parser(command)
        args = parser.parse_args(argv)
        command = args.command
        with json_stdout(bool(getattr(args, "json", False) or getattr(args, "dump", False))):
            try:
                if args.command not in SYSTEM_COMMANDS:
                    refuse_system_models(args)
                return int(args.func(args) or 0)
            except SystemExit as exc:    # no command exits: user code (a model's callback) did
                raise ModelError("model", f"its code called sys.exit({exc.code!r}) at {_caller(exc)} while "
                                 f"`lnoc {command}` ran", "remove the exit from the model file") from None
    except LnocError as exc:
        print(f"lnoc {command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:   # the reader of stdout stopped (`lnoc report x.csv | head`): not an error
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # a file or device the command was given: one line, not a traceback
        print(f"lnoc {command}: error: {os_error_text(exc)}", file=sys.stderr)
        return EXIT_TOOL_FAILED
    except KeyboardInterrupt:
        print(f"{'lnoc ' + command if command else 'lnoc'}: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED


def _caller(exc: BaseException) -> str:
    """file:line of the frame that raised `exc` (for sys.exit, its caller)."""
    frames = traceback.extract_tb(exc.__traceback__)
    return f"{Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else "an unknown place"


# what an OSError means, and the fix that is true for it (no permissions hint for a full disk)
_OS_FIXES = {
    errno.ENOSPC: ("no space left on its device", "free space there, or write elsewhere"),
    errno.EDQUOT: ("the disk quota is exceeded", "free space in your quota, or write elsewhere"),
    errno.EROFS: ("is on a read-only file system", "write elsewhere"),
    errno.EACCES: ("permission denied", "check its permissions, or choose another path"),
    errno.EPERM: ("operation not permitted", "check its permissions, or choose another path"),
    errno.ENOENT: ("does not exist", "check the path"),
    errno.ENOTDIR: ("a part of the path is not a directory", "check the path"),
    errno.EISDIR: ("is a directory", "give a file name"),
    errno.ENAMETOOLONG: ("the name is too long", "give a shorter path"),
    errno.EIO: ("input/output error", "check the device or the disk"),
}


def os_error_text(exc: OSError) -> str:
    """One line naming the file, what went wrong and a fix that is true for it."""
    what, fix = _OS_FIXES.get(exc.errno, (exc.strerror or str(exc), "check the path and the device"))
    subject = exc.filename if exc.filename else "a file or device"
    extra = f" -> {exc.filename2}" if getattr(exc, "filename2", None) else ""
    return f"{subject}{extra}: {what}. Fix: {fix}"


def refuse_system_models(args) -> None:
    """A command for one controller given a shipped multi-agent or manipulator model: one line
    naming the commands that take it."""
    refs = getattr(args, "example", None)
    refs = refs if isinstance(refs, list) else [refs] if refs else []
    from lnoc_codegen.examples import NAMES

    for ref in refs:
        if not isinstance(ref, str) or ref in NAMES or ref.lower().endswith((".hex", ".elf")):   # lnoc flash's images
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
