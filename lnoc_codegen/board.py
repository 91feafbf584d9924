"""The board's facts, read from one data file: lnoc_codegen/data/uno.json.

The Arduino UNO (ATmega328P at 16 MHz) is the only board so far.  Its clock, the timer the
control tick takes and how it can divide the clock, and the cycles the chip measured for the
float routines and the firmware's I/O (written by the measuring command the file names, which
runs the probes in simavr) are data there, not constants scattered through the modules that
use them: lnoc_codegen/tick.py plans the tick from them, lnoc_codegen/budget.py prices a
step and its I/O with them.
"""
from __future__ import annotations

import json
from importlib import resources

DATA_FILE = "data/uno.json"


def _load() -> dict:
    return json.loads(resources.files("lnoc_codegen").joinpath(DATA_FILE).read_text())


FACTS = _load()
F_CPU = int(FACTS["f_cpu"])
TICK = FACTS["tick"]
