"""Every command's help names the shipped models from the registry (lnoc_codegen.examples), so
the list in the help cannot drift from what ships."""
from __future__ import annotations

import argparse
import pathlib
import pkgutil
import re

import pytest

import lnoc_codegen.examples as examples
from host_tools.cli import SYSTEM_COMMANDS, build_parser

REGISTRY = examples.NAMES + examples.SYSTEM_NAMES
# the commands that take a model reference: a MODEL positional, --example MODEL, --model MODEL
# or the sweep's STUDY|MODEL; the others read a CSV, a port or a capture
MODEL_METAVARS = ("MODEL", "STUDY|MODEL")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _takes_model(p: argparse.ArgumentParser) -> bool:
    return any(a.metavar in MODEL_METAVARS for a in p._actions)


def test_the_registry_is_the_examples_package():
    """Every module of lnoc_codegen/examples (not a _private helper) is in the registry, and no
    name of the registry is missing a module."""
    modules = {m.name for m in pkgutil.iter_modules(examples.__path__) if not m.name.startswith("_")}
    assert modules == set(REGISTRY), f"lnoc_codegen/examples/__init__.py NAMES/SYSTEM_NAMES: {modules ^ set(REGISTRY)}"


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_command_help_lists_every_shipped_model(command, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    p = _subparsers()[command]
    if not _takes_model(p):
        pytest.skip(f"lnoc {command} takes no model")
    text = " ".join(p.format_help().split())
    words = set(re.findall(r"[a-z][a-z0-9_]*", text))
    missing = [n for n in REGISTRY if n not in words]
    assert not missing, f"lnoc {command} --help does not list {missing}"
    # the one-plant commands say that they do not take the multi-agent/manipulator models
    if command not in SYSTEM_COMMANDS:
        assert "not the consensus and manipulator models" in text, text


def test_the_model_taking_commands_are_found():
    """The test above is not vacuous: the commands that take a model are these."""
    taking = {c for c, p in _subparsers().items() if _takes_model(p)}
    assert {"check", "sil", "pil", "build", "generate", "bench", "demo", "report", "sweep", "replay"} <= taking
