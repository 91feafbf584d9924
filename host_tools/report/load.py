"""Read a telemetry CSV (`lnoc log`, SIL or PIL) into arrays."""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import FLAG_BITS

KNOWN = {"t", "seq", "tick", "theta", "theta_d", "omega_e", "u", "cycles_last", "cycles_max", "overruns",
         "dropped_frames", "flags"}
_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[(.*)\])?\s*$")


@dataclass
class Run:
    name: str
    path: str
    t: np.ndarray
    cols: dict[str, np.ndarray]
    units: dict[str, str]
    flag_bits: tuple[str, ...] = FLAG_BITS
    estimates: list[str] = field(default_factory=list)

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = theta_d - theta (the thesis's sign, section 3.6)."""
        return self.cols["theta_d"] - self.cols["theta"]


def load_run(path: str | Path, tick_period_s: float = 0.001) -> Run:
    """Columns are `name [unit]`; time is `t`, else tick * tick_period_s."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise ModelError(str(path), f"cannot read the log ({exc})", "pass a CSV written by lnoc log") from exc
    if not rows:
        raise ModelError(str(path), "the file is empty", "pass a CSV written by lnoc log")
    names, units = [], {}
    for cell in rows[0]:
        m = _HEADER.match(cell)
        name = m.group(1) if m else cell.strip()
        names.append(name)
        units[name] = (m.group(2) or "") if m else ""
    body = [r for r in rows[1:] if len(r) == len(names)]
    if not body:
        raise ModelError(str(path), "no data rows", "log for longer, or check that frames were decoded")
    try:
        data = np.array(body, dtype=float)
    except ValueError as exc:
        raise ModelError(str(path), f"a cell is not a number ({exc})", "pass a CSV written by lnoc log") from exc
    cols = {n: data[:, i] for i, n in enumerate(names)}
    for need in ("theta", "theta_d"):
        if need not in cols:
            raise ModelError(f"{path}: column {need}", "missing", "the report needs theta and theta_d (and u)")
    if "t" in cols:
        t = cols["t"]
    elif "tick" in cols:
        t = cols["tick"] * tick_period_s
    else:
        raise ModelError(f"{path}: column t", "missing (and no tick column)", "log with a schema that has tick")
    bits = FLAG_BITS
    if units.get("flags", "").startswith("bits:"):
        bits = tuple(units["flags"][5:].split("|"))
    estimates = [n for n in names if n not in KNOWN]
    return Run(name=path.stem, path=str(path), t=t, cols=cols, units=units, flag_bits=bits, estimates=estimates)
