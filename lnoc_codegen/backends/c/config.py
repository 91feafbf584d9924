"""Options of the C backend."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CConfig:
    """real: default scalar type of LNOC_REAL ("float" or "double"; a build can
    still override it with -DLNOC_REAL=...).  cse: common-subexpression
    elimination per block.  tables_in_flash: const tables as PROGMEM on the AVR."""

    real: str = "float"
    cse: bool = True
    tables_in_flash: bool = True

    def __post_init__(self):
        from lnoc_codegen.errors import ModelError

        if self.real not in ("float", "double"):
            raise ModelError("real", f"unknown scalar type {self.real!r}", "use 'float' or 'double'")
