"""`lnoc flash` and `lnoc board` refuse what they cannot use in one line naming the field and the fix,
before anything is built, sent or started: no port, a port where no bootloader answers (avrdude
really tries: its sync bytes reach the port), a build over budget, an image that reaches into the
bootloader's section, a hex that is not one.  The Intel hex reader against avr-objcopy's writer and
against hostile text; the bootloader image against the boot section.
"""
from __future__ import annotations

import os
import pathlib
import pty
import random
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_tools.board import bootloader, ihex
from host_tools.cli import main
from host_tools.pil import build
from lnoc_codegen import board
from lnoc_codegen.errors import ModelError

ROOT = pathlib.Path(__file__).resolve().parents[1]
TANK = str(ROOT / "tests" / "plants" / "tank_setpoint.py")


def run(capsys, *argv: str) -> tuple[int, str]:
    rc = main(list(argv))
    return rc, capsys.readouterr().err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def write_hex(mem: dict[int, int], path: pathlib.Path) -> pathlib.Path:
    """An Intel hex file (16-byte data records, 04 records above 64 KiB) written independently of ihex.py."""
    def rec(addr: int, kind: int, data: bytes) -> str:
        body = bytes([len(data), addr >> 8 & 0xFF, addr & 0xFF, kind]) + data
        return ":" + (body + bytes([-sum(body) & 0xFF])).hex().upper()

    lines, upper = [], 0
    addrs = sorted(mem)
    i = 0
    while i < len(addrs):
        a = addrs[i]
        if a >> 16 != upper:
            upper = a >> 16
            lines.append(rec(0, 4, bytes([upper >> 8, upper & 0xFF])))
        run_ = [a]
        while i + len(run_) < len(addrs) and len(run_) < 16 and addrs[i + len(run_)] == a + len(run_) \
                and (a + len(run_)) >> 16 == upper:
            run_.append(addrs[i + len(run_)])
        lines.append(rec(a & 0xFFFF, 0, bytes(mem[x] for x in run_)))
        i += len(run_)
    path.write_text("\n".join(lines + [":00000001FF"]) + "\n")
    return path


@pytest.fixture
def silent_port():
    """A serial device nobody answers on: (its path, the fd that sees what was sent to it)."""
    master, slave = pty.openpty()
    os.set_blocking(master, False)
    yield os.ttyname(slave), master
    os.close(master)
    os.close(slave)


def sent(master: int) -> bytes:
    try:
        return os.read(master, 4096)
    except BlockingIOError:
        return b""


# --- the port -----------------------------------------------------------------------------------

def test_no_port_is_one_line_before_anything_is_built(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, err = run(capsys, "flash", TANK, "--port", str(tmp_path / "ttyACM9"))
    line = one_line(err)
    assert rc == 2 and "--port" in line and "does not exist" in line and "lnoc board MODEL --port" in line, line
    assert not (tmp_path / "build").exists()   # nothing generated or built
    rc, err = run(capsys, "flash", TANK, "--port", "socket://localhost:1234")
    assert rc == 2 and "is a URL; avrdude opens a serial device" in one_line(err)
    (tmp_path / "notatty").write_text("")
    rc, err = run(capsys, "flash", TANK, "--port", str(tmp_path / "notatty"))
    assert rc == 2 and "not a serial device" in one_line(err)
    assert not (tmp_path / "build").exists()


@pytest.mark.slow
def test_a_port_where_no_bootloader_answers(capsys, tmp_path, silent_port):
    """avrdude's STK_GET_SYNC (0x30 0x20) reaches the port, nothing answers: exit 3, one line."""
    port, master = silent_port
    image = write_hex({a: a & 0xFF for a in range(64)}, tmp_path / "app.hex")
    rc, err = run(capsys, "flash", str(image), "--port", port, "--attempts", "1")
    line = one_line(err)
    assert rc == 3 and f"--port {port}: no answer from the bootloader" in line and "Fix:" in line, line
    assert b"\x30\x20" in sent(master)


@pytest.mark.slow
def test_a_build_over_budget_is_refused_and_nothing_is_sent(capsys, silent_port, monkeypatch):
    port, master = silent_port
    # the tank at 1 ms, not its 2 ms: its step and I/O are priced at 96 % of the period, above the
    # 95 % lnoc build holds: refused in lnoc build's line (exit 2), nothing sent
    rc, err = run(capsys, "flash", TANK, "--set", "h=0.001", "--port", port)
    line = one_line(err)
    assert rc == 2 and "15,313 cycles, but the period is 16,000 cycles" in line and "pass --allow-overrun" in line, line
    assert sent(master) == b""
    monkeypatch.setattr(build, "FLASH_BUDGET", 1000)
    rc, err = run(capsys, "flash", TANK, "--port", port)                     # at its own 2 ms: fits
    line = one_line(err)
    assert rc == 1 and "tank_sp is over budget, nothing flashed" in line and "> 1000 B" in line, line
    assert "STEP_OPT=-Os lnoc flash" in line and sent(master) == b""


# --- the image ----------------------------------------------------------------------------------

def test_an_image_into_the_boot_section_is_refused(capsys, tmp_path, silent_port):
    port, master = silent_port
    image = write_hex({board.BOOT_START - 2: 1, board.BOOT_START - 1: 2, board.BOOT_START: 3}, tmp_path / "big.hex")
    rc, err = run(capsys, "flash", str(image), "--port", port)
    line = one_line(err)
    assert rc == 2 and line.startswith("lnoc flash: error: HEX: ") and "reaches 0x7E00, into the bootloader's " \
        "section at 0x7E00" in line and "32,256 bytes" in line, line
    assert sent(master) == b""


@pytest.mark.parametrize("text, why", [
    (":0400000001020304F1\n", "wrong checksum"),
    (":04000000010203\n:00000001FF\n", "the record says 4 data bytes and has 2"),
    (":0400000001020304F2\n", "no end-of-file record"),
    (":02000000AAAAAA\n:01000000BB44\n:00000001FF\n", "address 0x0000 given twice"),
    ("hello\n", "not an Intel hex record"),
])
def test_a_hex_that_is_not_one_is_refused(capsys, tmp_path, silent_port, text, why):
    port, master = silent_port
    (tmp_path / "bad.hex").write_text(text)
    rc, err = run(capsys, "flash", str(tmp_path / "bad.hex"), "--port", port)
    line = one_line(err)
    assert rc == 2 and "HEX: " in line and why in line and "Fix:" in line, line
    assert sent(master) == b""


def test_the_reader_agrees_with_avr_objcopy(tmp_path):
    """A binary placed at 0x100 by avr-objcopy (the firmware Makefile's tool) reads back byte for byte."""
    data = random.Random(7).randbytes(3000)
    (tmp_path / "a.bin").write_bytes(data)
    subprocess.run(["avr-objcopy", "-I", "binary", "-O", "ihex", "--change-addresses", "0x100", str(tmp_path / "a.bin"),
                    str(tmp_path / "a.hex")], check=True)
    mem = ihex.read(tmp_path / "a.hex")
    assert ihex.span(mem) == (0x100, 0x100 + len(data)) and ihex.image(mem, 0x100, len(data)) == data


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.integers(0, 0x3FFFF), st.integers(0, 255), max_size=300))
def test_the_reader_reads_what_was_written(tmp_path_factory, mem):
    path = write_hex(mem, tmp_path_factory.mktemp("hex") / "x.hex")
    assert ihex.read(path) == mem


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=":0123456789ABCDEFabcdef\n \x00g", max_size=200))
def test_hostile_text_is_a_model_error_naming_the_field(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("hex") / "x.hex"
    path.write_text(text)
    try:
        ihex.read(path, "HEX")
    except ModelError as exc:
        assert exc.field == "HEX" and str(path) in exc.problem


# --- the bootloader -----------------------------------------------------------------------------

def test_what_keeps_an_image_out_of_the_boot_section():
    start, end = board.BOOT_START, board.FLASH_BYTES
    assert bootloader.problem({start: 1, end - 1: 2}, []) is None
    assert "20 bytes past the end" in bootloader.problem({a: 0 for a in range(start, end + 20)}, [])
    assert "below the boot section" in bootloader.problem({start - 1: 0, start: 0}, [])
    assert "two different bytes (the first: 0x7FFE)" in bootloader.problem({start: 0}, [end - 2])
    assert bootloader.problem({}, []) == "has no data"


def test_the_virtual_unos_bootloader_fits_the_boot_section(tmp_path):
    """Debian's optiboot as shipped when it fits, else rebuilt from its optiboot.c: every byte in
    0x7E00 .. 0x7FFF, the code (everything below the version word at 0x7FFE) within 510 bytes."""
    b = bootloader.bootloader(tmp_path)
    assert len(b.image) == board.FLASH_BYTES - board.BOOT_START == 512
    overlaps = []
    mem = ihex.read(b.source, "bootloader", overlaps)
    assert bootloader.problem(mem, overlaps) is None
    shipped = pathlib.Path(board.BOOTLOADER["dir"]) / board.BOOTLOADER["hex"]
    assert (b.source == shipped) == (b.note is None)
    assert b.image[:4] == bytes([0x11, 0x24, 0x84, 0xB7])   # optiboot's first words: clr r1; in r24, MCUSR


# --- lnoc board's own refusals ------------------------------------------------------------------

def test_board_refuses_a_port_or_flash_file_it_cannot_use(capsys, tmp_path):
    rc, err = run(capsys, "board", TANK, "--port", "/dev/null")
    assert rc == 2 and "--port: /dev/null exists and is not a link" in one_line(err)
    rc, err = run(capsys, "board", TANK, "--port", "socket://localhost:1")
    assert rc == 2 and "--port: socket://localhost:1 is a URL" in one_line(err)
    (tmp_path / "f.bin").write_bytes(b"\0" * 100)
    rc, err = run(capsys, "board", TANK, "--port", str(tmp_path / "uno"), "--flash-file", str(tmp_path / "f.bin"))
    line = one_line(err)
    assert rc == 2 and "--flash-file" in line and "100 bytes, not the 32,256" in line, line
    assert not (tmp_path / "uno").exists()
