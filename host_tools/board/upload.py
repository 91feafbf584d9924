"""`lnoc flash`'s pieces (host_tools.api.flash puts them together): an application through the
UNO's bootloader with avrdude, and avrdude's verify.

The image is a model's firmware (built when needed by host_tools.api.build_firmware: a build
over its budget is refused before anything is sent) or an Intel hex (or an ELF, made into one
as the firmware's Makefile does: avr-objcopy -O ihex -R .eeprom).  Either must leave the boot
section free: the bootloader lives there, and a UNO's lock bits keep it from being written.
The port is checked first (one line, exit 2), the image second, and only then does avrdude run
(lnoc_codegen/data/uno.json, "upload": -p m328p -c arduino -b 115200 -U flash:w:FILE:i); a
bootloader that does not answer is one line (exit 3).  avrdude reads the flash back after
writing it and compares (its verify): the written and verified byte counts are returned.
"""
from __future__ import annotations

import os
import pathlib
import re
import stat
import subprocess

from lnoc_codegen import board
from lnoc_codegen.errors import ModelError, ToolError

from . import ihex

SECONDS_PER_ATTEMPT = 6.0    # avrdude's arduino programmer: ~5.6 s an attempt on a silent port (measured)
UPLOAD_SECONDS_MAX = 120.0   # beyond the attempts: writing and reading back 32 KiB at 115200 baud takes ~7 s
NO_ANSWER = ("not in sync", "not responding", "unable to open programmer")


def check_port(port: str) -> str:
    """A serial device avrdude can open: one line (exit 2) naming what is wrong with it."""
    if "://" in port:
        raise ModelError("--port", f"{port} is a URL; avrdude opens a serial device",
                         "give the device, e.g. /dev/ttyACM0, or the link of `lnoc board MODEL --port LINK`")
    if not os.path.exists(port):
        raise ModelError("--port", f"{port} does not exist",
                         "connect the UNO and give its device (ls /dev/ttyACM* /dev/ttyUSB*), or start a virtual "
                         f"one: lnoc board MODEL --port {port if port.startswith('/tmp/') else '/tmp/uno0'}")
    if not stat.S_ISCHR(os.stat(port).st_mode):
        raise ModelError("--port", f"{port} is not a serial device (not a character device)",
                         "give the UNO's device, e.g. /dev/ttyACM0, or the link of `lnoc board`")
    if not os.access(port, os.R_OK | os.W_OK):
        raise ModelError("--port", f"{port} cannot be opened for reading and writing by this user",
                         "add the user to the device's group (usually dialout: sudo usermod -aG dialout $USER, then "
                         "log in again)")
    return port


def check_image(hex_path: pathlib.Path, field: str = "HEX") -> dict:
    """The image's extent: it must lie in the application section (below the boot section)."""
    mem = ihex.read(hex_path, field)
    lo, hi = ihex.span(mem)
    if not mem:
        raise ModelError(field, f"{hex_path} holds no data", "give the firmware's .hex (lnoc build writes lnoc_fw.hex)")
    if hi > board.APP_FLASH_BYTES:
        raise ModelError(field, f"{hex_path} reaches 0x{hi - 1:04X}, into the bootloader's section at "
                                f"0x{board.BOOT_START:04X} (an application may take {board.APP_FLASH_BYTES:,} bytes)",
                         "build a smaller application; the bootloader must stay")
    return {"bytes": len(mem), "span": [lo, hi]}


def elf_to_hex(elf: pathlib.Path, out_dir: pathlib.Path) -> pathlib.Path:
    """avr-objcopy -O ihex -R .eeprom, as firmware/Makefile makes lnoc_fw.hex."""
    out = out_dir / (elf.stem + ".hex")
    try:
        p = subprocess.run(["avr-objcopy", "-O", "ihex", "-R", ".eeprom", str(elf), str(out)],
                           capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise ToolError(f"avr-objcopy not found ({exc}); run scripts/setup.sh") from exc
    if p.returncode != 0:
        raise ModelError("ELF", f"{elf} is not an AVR ELF avr-objcopy can read ({p.stderr.strip()[-300:]})",
                         "give the firmware's .elf or .hex (lnoc build writes both)")
    return out


def avrdude(hex_path: pathlib.Path, port: str, attempts: int = 3) -> dict:
    """Upload and verify through the bootloader: {"written": bytes, "verified": bytes, "command": [...]}."""
    up = board.UPLOAD
    cmd = [up["tool"], "-p", up["part"], "-c", up["programmer"], "-P", port, "-b", str(up["baud"]),
           "-x", f"attempts={int(attempts)}", "-U", f"flash:w:{hex_path}:i"]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=UPLOAD_SECONDS_MAX + attempts * SECONDS_PER_ATTEMPT)
    except FileNotFoundError as exc:
        raise ToolError(f"{up['tool']} not found ({exc}); run scripts/setup.sh") from exc
    except subprocess.TimeoutExpired:
        raise ToolError(f"--port {port}: avrdude gave no result within "
                        f"{UPLOAD_SECONDS_MAX + attempts * SECONDS_PER_ATTEMPT:.0f} s. Fix: reset the board and retry") from None
    log = p.stdout + p.stderr
    errors = [ln.strip() for ln in log.splitlines() if "error" in ln.lower() or "not in sync" in ln]
    if p.returncode != 0:
        last = next((ln for ln in reversed(errors) if "not in sync" in ln or "not responding" in ln), errors[-1] if errors
                    else log.strip().splitlines()[-1] if log.strip() else f"exit {p.returncode}")
        if any(s in log for s in NO_ANSWER):
            raise ToolError(f"--port {port}: no answer from the bootloader ({last}). Fix: give the UNO's port, close "
                            "any program that holds it open (a serial monitor, lnoc log: opening the port is what "
                            "resets the board into its bootloader), and retry")
        if "verif" in log.lower():
            raise ToolError(f"--port {port}: the flash read back differs from {hex_path} ({last}). Fix: retry; if it "
                            "persists the chip's flash may be worn or its lock bits set")
        raise ToolError(f"--port {port}: avrdude failed ({last}). Fix: check the port and the board, and retry")
    written = re.search(r"(\d+) bytes of flash written", log)
    verified = re.search(r"(\d+) bytes of flash verified", log)
    if not (written and verified):
        raise ToolError(f"--port {port}: avrdude exited 0 without reporting the flash written and verified: "
                        f"{log.strip()[-500:]}")
    return {"written": int(written.group(1)), "verified": int(verified.group(1)), "command": cmd}
