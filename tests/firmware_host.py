"""The firmware's register-level C on the host, for behavioural tests: the generated adapter
(lnoc_io.h/.c), firmware/encoder.c and firmware/uart.c compiled with gcc against the stand-in
AVR headers of tests/avr_host (registers as bytes, an ISR a plain function), loaded with ctypes.
A test writes u, locks, ticks or queues bytes and reads back the pins, the PWM compare value and
the bytes sent, as the PIL harness reads them from simavr (host_tools/pil/pil.c read_actuators)."""
from __future__ import annotations

import ctypes
import hashlib
import pathlib
import subprocess

from host_tools.pil import build, telemetry_files

HERE = pathlib.Path(__file__).resolve().parent / "avr_host"
FIRMWARE = build.FIRMWARE_DIR
SOURCES = ("encoder.c", "uart.c")
REGISTERS = ("PINB", "DDRB", "PORTB", "PIND", "DDRD", "PORTD", "TCCR0A", "OCR0A", "OCR0B", "UCSR0B", "UDR0", "SREG")


class HostFirmware:
    def __init__(self, so: pathlib.Path, io):
        self.lib = ctypes.CDLL(str(so))
        self.io = io
        self.lib.host_io_write.argtypes = [ctypes.c_float]
        self.lib.host_uart_write.argtypes = [ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t]
        self.lib.host_uart_write.restype = ctypes.c_uint8
        self.lib.host_uart_free.restype = ctypes.c_uint8
        self.lib.host_uart_drain.argtypes = [ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t]
        self.lib.host_uart_drain.restype = ctypes.c_size_t
        if hasattr(self.lib, "host_tick"):
            self.lib.host_tick.restype = ctypes.c_uint8
            self.lib.host_encoder_errors_add.argtypes = [ctypes.c_uint16]
        self.lib.host_io_init()

    def const(self, name: str) -> int:
        """host_<name>: a firmware constant (avr_host.c), e.g. tx_ring_size, enc_fault_n."""
        return ctypes.c_uint16.in_dll(self.lib, f"host_{name}").value

    def reg(self, name: str) -> int:
        return ctypes.c_uint8.in_dll(self.lib, name).value

    def pin(self, name: str) -> int:
        """The output level of an Arduino pin Dn (PORTD for D0..D7, PORTB for D8..D13)."""
        n = int(name[1:])
        return self.reg("PORTD") >> n & 1 if n < 8 else self.reg("PORTB") >> (n - 8) & 1

    def bridge_volts(self, bridge) -> float:
        """What an H-bridge applies, from the pins as the PIL harness reads them: the PWM value
        (OCR0A/B while its COM bit drives the pin, else the pin's level) and the direction pins."""
        com_bit, ocr = (7, "OCR0A") if bridge.pwm == "D6" else (5, "OCR0B")
        value = self.reg(ocr) if self.reg("TCCR0A") >> com_bit & 1 else 255 * self.pin(bridge.pwm)
        d1, d2 = (self.pin(p) for p in bridge.direction)
        sign = 0 if d1 == d2 else (1 if d1 else -1)
        return sign * bridge.v_supply * value / 255.0

    def write(self, u: float) -> None:
        self.lib.host_io_write(u)

    def lock(self) -> None:
        self.lib.host_io_lock()

    def tick(self) -> int:
        return self.lib.host_tick()

    def encoder_errors(self, n: int) -> None:
        self.lib.host_encoder_errors_add(n)

    def uart_write(self, data: bytes) -> bool:
        buf = (ctypes.c_uint8 * max(len(data), 1))(*data)
        return bool(self.lib.host_uart_write(buf, len(data)))

    def uart_free(self) -> int:
        return self.lib.host_uart_free()

    def uart_drain(self) -> bytes:
        out = (ctypes.c_uint8 * 4096)()
        n = self.lib.host_uart_drain(out, len(out))
        return bytes(out[:n])


def build_host(model, work: pathlib.Path, firmware_dir: pathlib.Path = FIRMWARE) -> HostFirmware:
    """The model's generated C and adapter (as lnoc build writes them) and the firmware's register
    code, compiled for the host.  A fresh copy of the library each time: ctypes keeps one loaded."""
    gen = build.generate(model, work / "gen")
    name = model.name
    _, io, _ = telemetry_files.emit(gen, name, model)
    srcs = [HERE / "avr_host.c", gen / "lnoc_io.c"] + [firmware_dir / s for s in SOURCES]
    tag = hashlib.sha256(b"".join(p.read_bytes() for p in srcs)).hexdigest()[:10]
    so = work / f"libfw_host_{tag}.so"
    cmd = ["gcc", "-std=gnu99", "-O1", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-fno-toplevel-reorder",
           "-DF_CPU=16000000UL", f"-DLNOC_MODEL={name}", f"-DLNOC_MODEL_UC={name.upper()}",
           f"-DLNOC_MODEL_HEADER={name}.h", f"-DLNOC_TELEMETRY_HEADER={name}_telemetry.h", "-DLNOC_REAL=float",
           f"-I{HERE}", f"-I{firmware_dir}", f"-I{gen}", *map(str, srcs), "-o", str(so)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"host build of the firmware's register code failed:\n{p.stderr[-3000:]}")
    return HostFirmware(so, io)
