"""Options and output helpers shared by the subcommands."""
from __future__ import annotations

import argparse
import json
import math
import sys

from lnoc_codegen.examples import NAMES


def add_example(parser: argparse.ArgumentParser, seed: bool = True) -> None:
    parser.add_argument("example", help=f"a shipped example: {', '.join(NAMES)}")
    if seed:
        parser.add_argument("--seed", type=int, default=0,
                            help="seed of the random initial estimates (default 0)")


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


def print_json(obj) -> None:
    json.dump(_clean(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")


def info(msg: str) -> None:
    print(msg, file=sys.stderr)
