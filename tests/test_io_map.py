"""The I/O map (lnoc_codegen/iomap.py): every bad map is one ModelError naming the field and the
fix, raised by compose (so lnoc generate/check/sil/build all refuse it before emitting anything);
the adapter generated from a good map is the firmware's I/O, for the thesis's rig operation for
operation."""
from __future__ import annotations

import dataclasses
import math

import pytest

from lnoc_codegen import iomap
from lnoc_codegen.backends.uno import adapter
from lnoc_codegen.errors import ModelError
from lnoc_codegen.iomap import Analog, DigitalIn, Encoder, HBridge, IoMap, UnipolarPWM, validate_io
from lnoc_codegen.loader import load

ENC = Encoder(cpr=1040)
BRIDGE = HBridge(pwm="D6", direction=("D7", "D8"))

BAD = [
    # (map, field named, word of the fix)
    (IoMap({"theta": ENC}, {"u": HBridge(pwm="D6", direction=("D6", "D8"))}), "io.outputs.u.direction[0]",
     "own pin"),
    (IoMap({"theta": ENC}, {"u": HBridge(pwm="D6", direction=("D7", "D14"))}), "io.outputs.u.direction[1]",
     "D2..D13"),
    (IoMap({"theta": ENC}, {"u": HBridge(pwm="D6", direction=("D1", "D8"))}), "io.outputs.u.direction[0]",
     "UART"),
    (IoMap({"theta": Encoder(pins=("D4", "D5"))}, {"u": BRIDGE}), "io.inputs.theta.pins", "D2"),
    (IoMap({"theta": Analog(channel="A6")}, {"u": BRIDGE}), "io.inputs.theta.channel", "A0..A5"),
    (IoMap({"theta": ENC}, {"u": HBridge(pwm="D9", direction=("D7", "D8"))}), "io.outputs.u.pwm", "D6"),
    (IoMap({"theta": ENC}, {"u": UnipolarPWM(pin="D4")}), "io.outputs.u.pin", "D5"),
    (IoMap({}, {"u": BRIDGE}), "io.inputs.theta", "map every controller input"),
    (IoMap({"theta": ENC}, {}), "io.outputs.u", "map every controller output"),
    (IoMap({"theta": ENC, "omega": ENC}, {"u": BRIDGE}), "io.inputs.omega", "only the controller's inputs"),
    (IoMap({"theta": Encoder(units_per_count=0.0)}, {"u": BRIDGE}), "io.inputs.theta.units_per_count", "non-zero"),
    (IoMap({"theta": Analog(gain=0.0)}, {"u": BRIDGE}), "io.inputs.theta.gain", "non-zero"),
    (IoMap({"theta": ENC}, {"u": HBridge(limits=(3.0, -3.0))}), "io.outputs.u.limits", "lo, hi"),
    (IoMap({"theta": ENC}, {"u": HBridge(limits=(-20.0, 20.0))}), "io.outputs.u.limits", "v_supply"),
    (IoMap({"theta": ENC}, {"u": HBridge(safe=13.0)}), "io.outputs.u.safe", "within the limits"),
    (IoMap({"theta": ENC}, {"u": UnipolarPWM(limits=(-1.0, 5.0))}), "io.outputs.u.limits", "0..full_scale"),
    (IoMap({"theta": ENC}, {"u": BRIDGE}, pwm_hz=1000.0), "io.pwm_hz", "976.562"),
    (IoMap({"theta": Analog(oversample=0)}, {"u": BRIDGE}), "io.inputs.theta.oversample", "1..64"),
    (IoMap({"theta": Analog(channel="A0")}, {"u": BRIDGE}), None, None),          # good: no error
    (IoMap({"theta": DigitalIn(pin="A0")}, {"u": UnipolarPWM(pin="D5")}), None, None),
]


@pytest.mark.parametrize("io,field,fix", BAD)
def test_bad_maps_name_the_field_and_the_fix(io, field, fix):
    if field is None:
        assert validate_io(io, ["theta"], ["u"]) is io
        return
    with pytest.raises(ModelError) as exc:
        validate_io(io, ["theta"], ["u"])
    assert exc.value.field == field, str(exc.value)
    assert fix in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_bad_map_stops_generation_before_anything_is_written(tmp_path):
    from lnoc_codegen.api import generate

    model = load("dc_motor", io=IoMap({"theta": ENC}, {"u": HBridge(pwm="D10")}))
    with pytest.raises(ModelError, match=r"io\.outputs\.u\.pwm: PWM on D10: its timer output OC1B"):
        generate(model, tmp_path / "gen")
    assert not (tmp_path / "gen").exists()


def test_dc_motor_declares_the_thesis_rig():
    # the thesis's rig; the designed dc_motor sends its frame every 20 ms (issue 25), the thesis's
    # setting every 10 ms (telemetry_ms None)
    assert load("dc_motor_thesis").io == iomap.dc_motor_rig()
    m = load("dc_motor")
    assert m.io.telemetry_ms == 20 and dataclasses.replace(m.io, telemetry_ms=None) == iomap.dc_motor_rig()
    assert m.io.prescaler == 64 and math.isclose(m.io.inputs["theta"].scale, 2 * math.pi / 1040)


def test_thesis_rig_adapter_is_the_old_firmware_arithmetic():
    """The constants the firmware had before the I/O map (COUNTS_TO_RAD, 255/V_SUPPLY) in the same form,
    so the float results are the same bit for bit."""
    from lnoc_codegen.telemetry import rig_signals

    iface = {"prefix": "m", "structs": {"inputs": {"fields": [{"name": "theta", "unit": "rad"}]},
                                        "outputs": {"fields": [{"name": n} for n in ("u", "ref0", "dy1")]}},
             "signals": {"u": ["u"], "ref0": ["ref0"], "y": ["theta"]}}
    io = iomap.dc_motor_rig()
    files = adapter.render("m", io, rig_signals(iface, {"theta": "omega_e"}))
    h = files["lnoc_io.h"]
    assert "(float)encoder_count() * (6.28318530718f / (float)1040L)" in h
    assert "(int16_t)(u * (255.0f / 12.0f))" in h
    assert "#define LNOC_PWM_PRESCALER 64" in h and "#define LNOC_IO_STALL_CHECK 1" in h
    c = files["lnoc_io.c"]
    assert "t->theta = lnoc_io_last_in.theta;" in c and "t->omega_e = out->dy1;" in c
    assert "t->u = faulted ? 0.0f : lnoc_io_applied[0];" in c


def test_unipolar_and_analog_adapter():
    from lnoc_codegen.telemetry import rig_signals

    io = IoMap({"level": Analog(channel="A3", gain=0.1, offset=0.01, oversample=4)},
               {"u": UnipolarPWM(pin="D5", full_scale=12.0, safe=2.0)}, pwm_hz=7812.5)
    validate_io(io, ["level"], ["u"])
    iface = {"prefix": "t", "structs": {"inputs": {"fields": [{"name": "level", "unit": "m"}]},
                                        "outputs": {"fields": [{"name": n} for n in ("u", "ref0")]}},
             "signals": {"u": ["u"], "ref0": ["ref0"], "y": ["level"]}}
    files = adapter.render("t", io, rig_signals(iface))
    h, c = files["lnoc_io.h"], files["lnoc_io.c"]
    assert "adc_read(3)" in h and "k < 4" in h
    # 4 conversions summed: units per code / 4
    assert f"{0.1 * 5.0 / 1024 / 4!r}f" in h and "+ 0.01f" in h
    assert "pwm_write_b(value)" in h and "#define LNOC_PWM_PRESCALER 8" in h
    assert "pwm_write_b(42);" in h            # safe 2 V of 12 V: floor(255 * 2 / 12) = 42
    assert "#define LNOC_IO_ENCODER 0" in h and "#define LNOC_IO_SLOW_READ 1" in h
    assert "#define LNOC_IO_ADC_MASK 0x08u" in h
    assert "t->u = faulted ? 2.0f : lnoc_io_applied[0];" in c


def test_json_round_trip():
    io = IoMap({"level": Analog(channel="A1", gain=0.2)}, {"u": UnipolarPWM(pin="D6")})
    assert adapter.from_json(adapter.to_json(io)) == io
    assert adapter.from_json(adapter.to_json(iomap.dc_motor_rig())) == iomap.dc_motor_rig()
