"""Behaviour of the firmware's register-level code, compiled for the host with stand-in registers
(tests/firmware_host.py): what the H-bridge applies for each u and on a fault, how the encoder's
error bucket rates illegal transitions, and that the transmit ring never loses a byte it took.
The adapter tests of test_io_map.py check the generated text; these check what it does.

Mutations each test was run against (and failed on):
- adapter.py, the H-bridge's direction pins swapped (u > 0 sets IN2): test_the_bridge_applies_u_with_its_sign;
- adapter.py safe_of, `if v == 0` -> `if v <= 0` (a negative safe value treated as off):
  test_a_fault_drives_the_bridge_to_its_safe_value_with_its_sign;
- encoder.c, the bucket drains 1 instead of LNOC_ENC_ERR_FAULT_N a tick:
  test_the_encoder_error_rate_latches_above_n_per_window_only;
- uart.c, the free space off by one (LNOC_TX_RING_SIZE - used: a full ring wraps to empty):
  test_the_transmit_ring_takes_size_minus_one_bytes_and_sends_them_all;
- iomap.py, the H-bridge limits checked on the positive side only (`hi > full`):
  test_bridge_limits_beyond_the_supply_on_either_side_are_refused.
"""
from __future__ import annotations

import math

import pytest

from firmware_host import build_host
from lnoc_codegen.errors import ModelError
from lnoc_codegen.iomap import Encoder, HBridge, IoMap, validate_io
from lnoc_codegen.loader import load

V = 12.0


def rig(**bridge):
    return IoMap(inputs={"theta": Encoder(cpr=1040)},
                 outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"), v_supply=V, **bridge)})


@pytest.fixture(scope="module")
def motor(tmp_path_factory):
    return build_host(load("dc_motor", io=rig()), tmp_path_factory.mktemp("host_fw"))


def quantised(u: float) -> float:
    """What the bridge applies for u: clamped to +-V, sign(u) floor(255 |u| / V) / 255 of V."""
    u = max(-V, min(V, u))
    return math.copysign(V * math.floor(255 * abs(u) / V) / 255, u) if abs(u) >= V / 255 else 0.0


def test_the_bridge_applies_u_with_its_sign(motor):
    bridge = motor.io.outputs["u"]
    for u in (-20.0, -12.0, -7.3, -3.0, -0.05, 0.0, 0.05, 1.0, 3.0, 7.3, 12.0, 20.0):
        motor.write(u)
        assert motor.bridge_volts(bridge) == pytest.approx(quantised(u), abs=1e-9), u
        d7, d8 = motor.pin("D7"), motor.pin("D8")
        assert (d7, d8) == ((1, 0) if quantised(u) > 0 else (0, 1) if quantised(u) < 0 else (0, 0)), u


@pytest.mark.parametrize("safe", [-3.0, 0.0, 2.5])
def test_a_fault_drives_the_bridge_to_its_safe_value_with_its_sign(tmp_path, safe):
    fw = build_host(load("dc_motor", io=rig(safe=safe)), tmp_path)
    bridge = fw.io.outputs["u"]
    want = math.copysign(V * math.trunc(abs(safe) * 255 / V) / 255, safe) if safe else 0.0
    fw.lock()
    assert fw.bridge_volts(bridge) == pytest.approx(want, abs=1e-9)
    fw.write(9.0)                       # locked: a write changes nothing
    assert fw.bridge_volts(bridge) == pytest.approx(want, abs=1e-9)
    assert want == 0.0 or (want < 0) == (safe < 0)


def test_the_encoder_error_rate_latches_above_n_per_window_only(tmp_path):
    n, window = (build_host(load("dc_motor", io=rig()), tmp_path / "consts").const(k)
                 for k in ("enc_fault_n", "enc_window_ticks"))

    def run(per_window: int, windows: int, burst: bool) -> int | None:
        """Tick at which the fault latches (None: never) for `per_window` errors every window,
        all at its first tick (burst) or one every window / per_window ticks."""
        fw = build_host(load("dc_motor", io=rig()), tmp_path / f"r{per_window}{burst}")
        for k in range(windows * window):
            if burst and k % window == 0:
                fw.encoder_errors(per_window)
            elif not burst and k % (window // per_window) == 0 and (k % window) // (window // per_window) < per_window:
                fw.encoder_errors(1)
            if fw.tick():
                return k
        return None

    assert run(n, 40, burst=True) is None and run(n, 40, burst=False) is None    # N a window, sustained: never
    assert run(n + 1, 1, burst=True) == 0                                        # a burst of N + 1: at once
    assert run(n + 1, 40, burst=False) is not None                               # N + 1 a window, sustained


def test_the_transmit_ring_takes_size_minus_one_bytes_and_sends_them_all(motor):
    size = motor.const("tx_ring_size")
    assert motor.uart_drain() == b"" and motor.uart_free() == size - 1
    sent = bytes((7 * k + 1) % 251 + 1 for k in range(size - 1))
    assert not motor.uart_write(sent + b"\x01")               # one more than it can hold: refused whole
    for k in range(0, len(sent), 10):
        assert motor.uart_write(sent[k:k + 10])
    assert motor.uart_free() == 0 and not motor.uart_write(b"\x02")
    assert motor.uart_drain() == sent                          # every byte, in order, none lost
    assert motor.uart_free() == size - 1
    assert motor.uart_write(b"xyz") and motor.uart_drain() == b"xyz"   # and across the ring's end


@pytest.mark.parametrize("limits", [(-15.0, 10.0), (-10.0, 15.0), (-12.5, 12.5)])
def test_bridge_limits_beyond_the_supply_on_either_side_are_refused(limits):
    with pytest.raises(ModelError) as e:
        validate_io(rig(limits=limits), ["theta"], ["u"])
    assert e.value.field == "io.outputs.u.limits" and "beyond the +-12 V supply" in str(e.value)
    assert validate_io(rig(limits=(-12.0, 6.0)), ["theta"], ["u"]) is not None
