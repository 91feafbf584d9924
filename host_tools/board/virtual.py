"""The virtual UNO: the PIL harness (host_tools/pil/pil.c) in its --boot mode, with the model's
plant (its scenario's, else its own) behind the I/O map's peripherals, the UNO's bootloader in the
boot section, and UART0 on a pty in the place of the board's USB-serial bridge.

To a host it is a USB-connected UNO: opening the port resets the chip (the UNO's auto-reset on
DTR; on a pty, the slave's first open -- pil.c, "The virtual UNO", says how it is seen), the
bootloader answers avrdude for about a second, then the application runs and its telemetry comes
out of the port.  It runs paced to real time until stopped; a new upload replaces the application
and stays across resets (and across runs with a flash file).

    b = start("tests/plants/tank_setpoint.py", port="/tmp/uno0")
    ... avrdude / lnoc flash / lnoc log on b.port ...
    summary = b.stop()          # SIGTERM: the board's counters
"""
from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import select
import signal
import subprocess
import tempfile

from lnoc_codegen import board
from lnoc_codegen.errors import ModelError, ToolError
from lnoc_codegen.loader import load

from host_tools.pil import build

from .bootloader import bootloader

READY_TIMEOUT_S = 30.0   # for the harness to create its pty (it has been built by then)


@dataclasses.dataclass
class VirtualBoard:
    proc: subprocess.Popen
    ready: dict              # the harness's first line: {"pty": ..., "link": ..., "plant": ...}
    model: str
    io: str                  # the I/O map the plant sits behind
    bootloader_note: str | None
    _stderr: object

    @property
    def port(self) -> str:
        """What a host opens: the link when one was asked for, else the pty's slave."""
        return self.ready["link"] if self.ready["link"] != "-" else self.ready["pty"]

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 30.0) -> dict:
        """Stop the board (SIGTERM or SIGINT) and return its summary."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout: float | None = None) -> dict:
        """The summary once the harness has ended (on a signal or after its --seconds)."""
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise ToolError(f"the virtual UNO did not stop within {timeout:g} s (killed)") from None
        self._stderr.seek(0)
        err = self._stderr.read().decode(errors="replace")
        self._stderr.close()
        lines = [line for line in out.splitlines() if line.startswith("{")]
        if self.proc.returncode != 0 or not lines:
            raise ToolError(f"the virtual UNO failed (exit {self.proc.returncode}): {err.strip()[-2000:] or 'no message'}")
        return json.loads(lines[-1])


def check_link(port: str | os.PathLike | None) -> pathlib.Path | None:
    """The path to link the pty at: new, or a symlink (a board's that was killed) it may replace."""
    if port is None:
        return None
    link = pathlib.Path(port)
    if "://" in str(port):
        raise ModelError("--port", f"{port} is a URL; the virtual UNO makes a device (a pty) and links it at a path",
                         "give a path, e.g. --port /tmp/uno0")
    if link.exists() and not link.is_symlink() or link.is_dir():
        raise ModelError("--port", f"{port} exists and is not a link (a device or a file of its own)",
                         "give a new path, e.g. --port /tmp/uno0; the board links its pty there")
    if not link.parent.is_dir():
        raise ModelError("--port", f"{link.parent} is not a directory", "give a path in an existing directory")
    return link.absolute()


def check_flash_file(path: str | os.PathLike | None) -> pathlib.Path | None:
    """A flash file to persist the application in: new, or one a board wrote (the application section)."""
    if path is None:
        return None
    p = pathlib.Path(path)
    if p.is_dir():
        raise ModelError("--flash-file", f"{path} is a directory", "give a file name, e.g. uno-flash.bin")
    if p.exists() and p.stat().st_size != board.APP_FLASH_BYTES:
        raise ModelError("--flash-file", f"{path} has {p.stat().st_size:,} bytes, not the {board.APP_FLASH_BYTES:,} "
                         "of the application section a board writes", "give a new file, or one `lnoc board` wrote")
    if not p.parent.is_dir():
        raise ModelError("--flash-file", f"{p.parent} is not a directory", "give a path in an existing directory")
    return p.absolute()


def start(model, port=None, flash_file=None, seconds: float | None = None, seed: int = 0, sets=(),
          build_dir: pathlib.Path | None = None) -> VirtualBoard:
    """Build the harness for `model`'s plant and start the board; returns once its port exists.
    port: a path to link the pty at (None: only the pty's own /dev/pts/N).  seconds: stop after
    that much simulated time (None: run until stopped)."""
    link, flash = check_link(port), check_flash_file(flash_file)
    if seconds is not None and not seconds > 0:
        raise ModelError("--seconds", f"{seconds} is not positive", "give S > 0, or leave it out to run until stopped")
    m = load(model, seed=seed, sets=sets)
    _, io, _, _ = build.harness_plant(m)
    harness = build.build_harness(model=m, io=io)
    work = pathlib.Path(build_dir or build.DEFAULT_BUILD / "board").resolve()
    boot = bootloader(work)
    work.mkdir(parents=True, exist_ok=True)
    boot_bin = work / "boot_section.bin"
    if not boot_bin.exists() or boot_bin.read_bytes() != boot.image:
        boot_bin.write_bytes(boot.image)
    cmd = [str(harness), "--boot", str(boot_bin), "--boot-start", str(board.BOOT_START), "--mcu", board.SIMAVR_MCU,
           "--pty", str(link) if link else "-"]
    if flash is not None:
        cmd += ["--flash-file", str(flash)]
    if seconds is not None:
        cmd += ["--seconds", repr(float(seconds))]
    err = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
    # the harness prints its first line once the pty exists (one write), or exits
    line = proc.stdout.readline() if select.select([proc.stdout], [], [], READY_TIMEOUT_S)[0] else ""
    if not line.startswith("{"):
        proc.kill()
        proc.wait()
        err.seek(0)
        raise ToolError(f"the virtual UNO did not start (exit {proc.returncode}): "
                        f"{err.read().decode(errors='replace').strip()[-2000:] or 'no message'}")
    return VirtualBoard(proc, json.loads(line), m.name, io.describe(), boot.note, err)
