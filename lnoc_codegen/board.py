"""The board's facts, read from one data file: lnoc_codegen/data/uno.json.

The Arduino UNO (ATmega328P at 16 MHz) is the only board so far.  Its clock, the timer the
control tick takes and how it can divide the clock, and the cycles the chip measured for the
float routines and the firmware's I/O (written by the measuring command the file names, which
runs the probes in simavr) are data there, not constants scattered through the modules that
use them: lnoc_codegen/tick.py plans the tick from them, lnoc_codegen/budget.py prices a
step and its I/O with them.  Its chip, its memory, its bootloader (where it comes from, where it
lives on the chip) and how a host uploads through it are data there too: the firmware's flash
and RAM budgets, the virtual UNO (`lnoc board`) and the upload (`lnoc flash`) read them from here.
"""
from __future__ import annotations

import json
from importlib import resources

DATA_FILE = "data/uno.json"


def _load() -> dict:
    return json.loads(resources.files("lnoc_codegen").joinpath(DATA_FILE).read_text())


FACTS = _load()
NAME = FACTS["board"]
MCU = FACTS["mcu"]
F_CPU = int(FACTS["f_cpu"])
FLASH_BYTES = int(FACTS["memory"]["flash"])
SRAM_BYTES = int(FACTS["memory"]["sram"])
FLASH_PAGE_BYTES = int(FACTS["memory"]["flash_page"])
BOOTLOADER = FACTS["bootloader"]
BOOT_START = int(BOOTLOADER["boot_start"])   # the boot section: BOOT_START .. FLASH_BYTES - 1
APP_FLASH_BYTES = BOOT_START                 # what an application may take (32,768 - 512)
UPLOAD = FACTS["upload"]
SIMAVR_MCU = FACTS["simavr"]["mcu"]
TICK = FACTS["tick"]
