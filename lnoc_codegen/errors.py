"""Errors that reach the user.  Every message names the field and the fix."""
from __future__ import annotations


class LnocError(Exception):
    """Base class; `exit_code` is what the CLI returns."""

    exit_code = 2


class ModelError(LnocError):
    """A model or option is wrong.  Raised before anything is emitted."""

    def __init__(self, field: str, problem: str, fix: str):
        self.field, self.problem, self.fix = field, problem, fix
        super().__init__(f"{field}: {problem}. Fix: {fix}")


class ToolError(LnocError):
    """An external tool (gcc, avr-gcc, simavr, a serial port) failed."""

    exit_code = 3


class CheckFailed(LnocError):
    """A design check or a budget failed."""

    exit_code = 1
