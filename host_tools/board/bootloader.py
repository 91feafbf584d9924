"""The UNO's bootloader for the virtual UNO: optiboot from Debian's arduino-core-avr
(lnoc_codegen/data/uno.json, "bootloader").

The shipped hex is used when it fits the boot section (every byte in BOOT_START .. the end of
flash, no address given twice).  Debian 12's rebuild of arduino-core-avr (1.8.7+dfsg-1~deb12u1,
avr-gcc 5.4) ships one that does not: 532 bytes of code from 0x7E00, so 20 of them lie past the
end of the 32 KiB flash (0x8000 .. 0x8013, where a real chip's program counter wraps to 0), and
the version word at 0x7FFE is written over watchdogConfig's first store.  Then the bootloader is
built from the optiboot.c beside the hex, with the package's own Makefile and one more option,
-fno-inline-functions-called-once, which gives 500 bytes (the size of Arduino's own build of
optiboot 4.4), into build/board/optiboot.
"""
from __future__ import annotations

import dataclasses
import pathlib
import shutil
import subprocess

from lnoc_codegen import board
from lnoc_codegen.errors import ModelError, ToolError

from . import ihex

SOURCES = ("optiboot.c", "boot.h", "pin_defs.h", "stk500.h", "Makefile")


@dataclasses.dataclass(frozen=True)
class Bootloader:
    image: bytes            # the boot section, BOOT_START .. the end of flash (0xFF where nothing)
    source: pathlib.Path    # the hex it came from
    note: str | None        # why it is not the shipped hex, when it is not


def problem(mem: dict[int, int], overlaps: list[int]) -> str | None:
    """What keeps an image out of the boot section, or None when it fits."""
    lo, hi = ihex.span(mem)
    if not mem:
        return "has no data"
    if lo < board.BOOT_START or hi > board.FLASH_BYTES:
        past = sum(1 for a in mem if a >= board.FLASH_BYTES)
        return (f"spans 0x{lo:04X} .. 0x{hi - 1:04X}: " + (f"{past} bytes past the end of the {board.FLASH_BYTES:,}-byte "
                f"flash" if past else f"below the boot section at 0x{board.BOOT_START:04X}"))
    if overlaps:
        return f"gives {len(overlaps)} address(es) two different bytes (the first: 0x{overlaps[0]:04X})"
    return None


def _load(hex_path: pathlib.Path) -> tuple[dict[int, int], str | None]:
    overlaps: list[int] = []
    mem = ihex.read(hex_path, "bootloader", overlaps)
    return mem, problem(mem, overlaps)


def _rebuild(src_dir: pathlib.Path, out_dir: pathlib.Path) -> pathlib.Path:
    """optiboot built from its source with the package's Makefile (make TARGET OPTIMIZE=...)."""
    target = board.BOOTLOADER["make_target"]
    out = out_dir / f"optiboot_{target}.hex"
    sources = [src_dir / name for name in SOURCES]
    if out.exists() and all(out.stat().st_mtime >= s.stat().st_mtime for s in sources if s.exists()):
        return out
    out_dir.mkdir(parents=True, exist_ok=True)
    for s in sources:
        if not s.exists():
            raise ToolError(f"bootloader: {s} is missing, so optiboot cannot be rebuilt; reinstall arduino-core-avr "
                            "(scripts/setup.sh)")
        shutil.copy2(s, out_dir / s.name)
    cmd = ["make", "-s", "-C", str(out_dir), target, f"OPTIMIZE={board.BOOTLOADER['make_optimize']}"]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise ToolError(f"bootloader build: make not found ({exc}); run scripts/setup.sh") from exc
    if p.returncode != 0 or not out.exists():
        raise ToolError(f"bootloader build failed ({' '.join(cmd)}):\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
    return out


def bootloader(build_dir: pathlib.Path) -> Bootloader:
    """The boot section's bytes: the shipped hex when it fits, else optiboot rebuilt in build_dir."""
    src_dir = pathlib.Path(board.BOOTLOADER["dir"])
    shipped = src_dir / board.BOOTLOADER["hex"]
    if not shipped.exists():
        raise ToolError(f"bootloader: {shipped} not found; install Debian's {board.BOOTLOADER['package']} "
                        "(scripts/setup.sh)")
    mem, why = _load(shipped)
    source, note = shipped, None
    if why is not None:
        source = _rebuild(src_dir, pathlib.Path(build_dir) / "optiboot")
        mem, still = _load(source)
        if still is not None:
            raise ToolError(f"bootloader: {shipped} {why}, and optiboot rebuilt from its source {still}")
        lo, hi = ihex.span(mem)
        note = (f"{shipped} {why}; optiboot rebuilt from its optiboot.c (make {board.BOOTLOADER['make_target']} "
                f"OPTIMIZE='{board.BOOTLOADER['make_optimize']}'): {len(mem)} bytes in 0x{lo:04X} .. 0x{hi - 1:04X}")
    try:
        image = ihex.image(mem, board.BOOT_START, board.FLASH_BYTES - board.BOOT_START)
    except ValueError as exc:   # problem() has ruled this out
        raise ModelError("bootloader", str(exc), "give a bootloader within the boot section") from None
    return Bootloader(image, source, note)
