"""How a controller meets the Arduino UNO: the I/O map of a model.

The controller's inputs (the measured outputs the generated step reads) and
outputs (the inputs u it computes) are the model's; the I/O map says, for each,
which peripheral of the ATmega328P gives or takes it and in what units:

    IoMap(
        inputs={"theta": Encoder(cpr=1040)},                     # D2/D3, rad = count 2 pi / cpr
        outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"), v_supply=12.0)},
        pwm_hz=976.5625)

Inputs: Encoder (quadrature on D2/D3, the INT0/INT1 pins), Analog (ADC channel
A0..A5, value = gain volts + offset, oversampled), DigitalIn (a pin, one value
low and one high).  Outputs: HBridge (PWM magnitude on D5 or D6 with two
direction pins, the sign of u), UnipolarPWM (PWM on D5 or D6, 0..full_scale:
a pump, a heater).  Each output has limits (the firmware clamps to them) and a
safe value (what it is driven to when a fault latches).

The firmware's runtime uses Timer2 for the control tick and Timer1 as the cycle
counter, so only Timer0's two outputs, OC0A = D6 and OC0B = D5, can carry PWM,
both at one frequency; D0/D1 are the UART.

This module is the one place pins are defined: the firmware's generated adapter
(lnoc_codegen/backends/uno), the PIL harness's peripherals and the SIL's
sensor and actuator models are all made from the validated map.  Nothing here
knows a particular plant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

from lnoc_codegen.errors import ModelError

F_CPU = 16_000_000
ADC_BITS = 10
PWM_TOP = 255

# Arduino UNO pin -> (port letter, bit)
PINS = {**{f"D{k}": ("D", k) for k in range(8)}, **{f"D{k}": ("B", k - 8) for k in range(8, 14)},
        **{f"A{k}": ("C", k) for k in range(6)}}
UART_PINS = {"D0": "RX", "D1": "TX"}
ENCODER_PINS = ("D2", "D3")                    # INT0, INT1
PWM_PINS = {"D6": "A", "D5": "B"}              # Timer0 OC0A, OC0B
TIMER_BUSY = {"D3": "OC2B (Timer2 is the control tick)", "D11": "OC2A (Timer2 is the control tick)",
              "D9": "OC1A (Timer1 is the cycle counter)", "D10": "OC1B (Timer1 is the cycle counter)"}
PRESCALERS = (1, 8, 64, 256, 1024)
PWM_FREQUENCIES = {F_CPU / (n * (PWM_TOP + 1)): n for n in PRESCALERS}
ANALOG_CHANNELS = tuple(f"A{k}" for k in range(6))


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass(frozen=True)
class Encoder:
    """Quadrature encoder on D2 (A) / D3 (B), 4x decoding: value = count units_per_count + offset.
    cpr: counts per revolution after 4x decoding; units_per_count defaults to 2 pi / cpr (rad).
    rate_name: the telemetry name of the differentiator's estimate of this signal's rate.
    max_rate: the fastest the measured value moves, in its units per second (a shaft's top speed
    in rad/s): every count is an interrupt, so the cycle budget counts max_rate / units_per_count
    of them a second (lnoc_codegen/budget.py; without it, a declared input range of the measured
    rate, else one a period).

    cpr: the edges, not the lines: a 260-line (260 pulses per revolution) encoder gives 1040.
    units_per_count: what one count is worth, in the signal's unit (default 2 pi / cpr, rad).
    offset: added to count x units_per_count, in the signal's unit.
    pins: (A, B), fixed to D2/D3 (the two external interrupts)."""

    cpr: int = 1040
    units_per_count: Optional[float] = None
    offset: float = 0.0
    pins: tuple = ENCODER_PINS
    rate_name: Optional[str] = None
    max_rate: Optional[float] = None
    kind = "encoder"

    @property
    def scale(self) -> float:
        return float(self.units_per_count) if self.units_per_count is not None else 2 * math.pi / self.cpr


@dataclass(frozen=True)
class Analog:
    """ADC channel A0..A5 (10 bits against vref, AVcc): value = gain volts + offset,
    the mean of `oversample` conversions (each ~1,700 CPU cycles at the ADC's 125 kHz clock).

    channel: "A0" .. "A5".
    gain: the signal's units per volt at the pin.  offset: the signal's value at 0 V, in its unit.
    vref: the ADC's reference, V (AVcc, 5 V on the UNO).
    oversample: conversions averaged per sample (1..64).
    rate_name: the telemetry name of the differentiator's estimate of this signal's rate."""

    channel: str = "A0"
    gain: float = 1.0
    offset: float = 0.0
    vref: float = 5.0
    oversample: int = 1
    rate_name: Optional[str] = None
    kind = "analog"

    @property
    def scale(self) -> float:
        """units per ADC code (of one conversion)"""
        return self.gain * self.vref / (1 << ADC_BITS)


@dataclass(frozen=True)
class DigitalIn:
    """A digital pin: value = high when the pin reads 1, else low.

    pin: D2..D13 or A0..A5.  low, high: the values for a 0 and a 1, in the signal's unit.
    pullup: enable the pin's internal pull-up.
    rate_name: the telemetry name of the differentiator's estimate of this signal's rate."""

    pin: str = "D4"
    low: float = 0.0
    high: float = 1.0
    pullup: bool = False
    rate_name: Optional[str] = None
    kind = "digital"


@dataclass(frozen=True)
class HBridge:
    """PWM magnitude on D6 or D5 (8-bit, duty = |u| / v_supply) and two direction pins:
    u > 0: direction[0] high, direction[1] low; u < 0 the reverse; off: both low, PWM low.
    limits: (lo, hi) the firmware clamps u to (default +-v_supply); safe: the value on a fault.

    pwm: the PWM pin, "D6" or "D5" (Timer0).  direction: the two direction pins.
    v_supply: the bridge's supply, V: |u| = v_supply is 100 % duty."""

    pwm: str = "D6"
    direction: tuple = ("D7", "D8")
    v_supply: float = 12.0
    limits: Optional[tuple] = None
    safe: float = 0.0
    kind = "hbridge"

    def bounds(self) -> tuple:
        return tuple(self.limits) if self.limits is not None else (-self.v_supply, self.v_supply)


@dataclass(frozen=True)
class UnipolarPWM:
    """PWM on D6 or D5, duty = u / full_scale for 0 <= u <= full_scale (a pump, a heater).
    limits default (0, full_scale); safe: the value on a fault (default 0).

    pin: "D6" or "D5" (Timer0).  full_scale: the u of 100 % duty, in u's unit.
    limits: (lo, hi) the firmware clamps u to, within [0, full_scale]."""

    pin: str = "D6"
    full_scale: float = 12.0
    limits: Optional[tuple] = None
    safe: float = 0.0
    kind = "unipolar"

    def bounds(self) -> tuple:
        return tuple(self.limits) if self.limits is not None else (0.0, self.full_scale)


INPUT_KINDS = (Encoder, Analog, DigitalIn)
OUTPUT_KINDS = (HBridge, UnipolarPWM)


@dataclass(frozen=True)
class IoMap:
    """inputs: controller input name -> Encoder | Analog | DigitalIn;
    outputs: controller output name (u, or u_0, u_1 ...) -> HBridge | UnipolarPWM;
    pwm_hz: Timer0's fast-PWM frequency (16 MHz / (256 prescaler)): 62500, 7812.5,
    976.5625 (the default, as analogWrite on D5/D6), 244.140625 or 61.03515625.
    telemetry_ms: one telemetry frame every this many ms on the rig's serial line (None: 10 ms,
    section 3.6's; `--telemetry-period-ms` overrides it): a longer period for a controller whose
    step leaves the line too little time for its frame (the firmware sends between steps).

    doc: free text (not part of the hash)."""

    inputs: dict = field(default_factory=dict)
    outputs: dict = field(default_factory=dict)
    pwm_hz: float = 976.5625
    doc: str = field(default="", compare=False)
    telemetry_ms: Optional[int] = None

    @property
    def prescaler(self) -> int:
        return PWM_FREQUENCIES[min(PWM_FREQUENCIES, key=lambda f: abs(f - self.pwm_hz))]

    def describe(self, units: dict | None = None) -> str:
        """The map in one line; `units` (signal name -> unit, e.g. the telemetry frame's) puts each
        signal's unit on its numbers: "T <- ADC A0 (25 degC per V + 0 degC, x4)"."""
        def u(name: str) -> str:
            unit = (units or {}).get(name) or ""
            return f" {unit}" if unit not in ("", "1") else ""

        def one(name, s):
            if s.kind == "encoder":
                return f"{name} <- encoder {'/'.join(s.pins)} ({s.cpr} counts/rev, {s.scale:.6g}{u(name)} per count)"
            if s.kind == "analog":
                return f"{name} <- ADC {s.channel} ({s.gain:g}{u(name)} per V + {s.offset:g}{u(name)}, x{s.oversample})"
            if s.kind == "digital":
                return f"{name} <- pin {s.pin} ({s.low:g}/{s.high:g}{u(name)})"
            if s.kind == "hbridge":
                return f"{name} -> H-bridge PWM {s.pwm}, direction {'/'.join(s.direction)} ({s.v_supply:g} V)"
            return f"{name} -> PWM {s.pin} (0..{s.full_scale:g}{u(name)})"
        return "; ".join([one(n, s) for n, s in self.inputs.items()] + [one(n, s) for n, s in self.outputs.items()])


def dc_motor_rig(input_name: str = "theta", output_name: str = "u") -> IoMap:
    """The thesis's rig (section 3.6), the default for a one-input, one-output model without a map:
    the I/O map the shipped dc_motor example declares (lnoc_codegen/examples/dc_motor.py IO, the one
    place its pins, counts and supply are written), with the controller's own signal names."""
    from lnoc_codegen.examples.dc_motor import RIG

    (enc,), (bridge,) = RIG.inputs.values(), RIG.outputs.values()
    return IoMap(inputs={input_name: enc}, outputs={output_name: bridge}, pwm_hz=RIG.pwm_hz, doc=RIG.doc)


def _pin(value, where: str) -> str:
    if not isinstance(value, str) or value not in PINS:
        raise ModelError(where, f"{value!r} is not an Arduino UNO pin",
                         "use D2..D13 or A0..A5 (D0/D1 are the UART)")
    if value in UART_PINS:
        raise ModelError(where, f"{value} is the UART's {UART_PINS[value]} pin (telemetry)",
                         "use another pin: D2..D13 or A0..A5")
    return value


def _number(v, where: str, positive=False, nonzero=False) -> float:
    if not _finite(v):
        raise ModelError(where, f"{v!r} is not a finite number", "give a number")
    if positive and not v > 0:
        raise ModelError(where, f"{v!r} must be > 0", "give a positive number")
    if nonzero and v == 0:
        raise ModelError(where, "a unit scale of zero maps every reading to one value", "give a non-zero scale")
    return float(v)


def validate_io(io, input_names, output_names, where: str = "io") -> IoMap:
    """Check `io` against the controller's inputs and outputs; returns it.  Raises
    ModelError naming the field and the fix for: a pin used twice, a pin the UNO lacks,
    an encoder off D2/D3, an ADC channel beyond A5, a PWM without a usable timer output,
    a controller input or output left unmapped (or a map entry for none), a zero scale,
    limits with lo >= hi, a safe value outside the limits, a PWM frequency Timer0 cannot make."""
    if not isinstance(io, IoMap):
        raise ModelError(where, f"{io!r} is not an IoMap", "give io=IoMap(inputs={...}, outputs={...})")
    for what, got, want in (("inputs", io.inputs, list(input_names)), ("outputs", io.outputs, list(output_names))):
        if not isinstance(got, dict):
            raise ModelError(f"{where}.{what}", f"{got!r} is not a dict", f"give {{name: peripheral}} for {want}")
        missing = [n for n in want if n not in got]
        if missing:
            raise ModelError(f"{where}.{what}.{missing[0]}", f"controller {what[:-1]} {missing[0]!r} is not mapped",
                             f"map every controller {what[:-1]} ({', '.join(want)}) to a peripheral")
        extra = [n for n in got if n not in want]
        if extra:
            raise ModelError(f"{where}.{what}.{extra[0]}", f"the controller has no {what[:-1]} {extra[0]!r}",
                             f"map only the controller's {what}: {', '.join(want)}")
    used: dict[str, str] = {}

    def claim(pin: str, field_name: str):
        if pin in used:
            raise ModelError(field_name, f"pin {pin} is already used by {used[pin]}", "give each signal its own pin")
        used[pin] = field_name

    encoders = 0
    for name, s in io.inputs.items():
        f = f"{where}.inputs.{name}"
        if not isinstance(s, INPUT_KINDS):
            raise ModelError(f, f"{s!r} is not an input peripheral", "use Encoder(...), Analog(...) or DigitalIn(...)")
        if s.rate_name is not None and not (isinstance(s.rate_name, str) and s.rate_name.isidentifier()):
            raise ModelError(f"{f}.rate_name", f"{s.rate_name!r} is not an identifier", "give a name like omega_e")
        if isinstance(s, Encoder):
            encoders += 1
            if encoders > 1:
                raise ModelError(f, "a second encoder: the UNO has one pair of external-interrupt pins (D2/D3)",
                                 "read the second sensor through an ADC channel")
            pins = tuple(s.pins) if isinstance(s.pins, (tuple, list)) else (s.pins,)
            for k, p in enumerate(pins):
                _pin(p, f"{f}.pins[{k}]")
            if pins != ENCODER_PINS:
                raise ModelError(f"{f}.pins", f"{pins} is not (D2, D3): the decoder needs the INT0/INT1 pins",
                                 "wire channel A to D2 and channel B to D3")
            if not (isinstance(s.cpr, int) and not isinstance(s.cpr, bool) and s.cpr > 0):
                raise ModelError(f"{f}.cpr", f"{s.cpr!r} is not a positive whole number of counts",
                                 "give the counts per revolution after 4x decoding, e.g. 1040")
            if s.units_per_count is not None:
                _number(s.units_per_count, f"{f}.units_per_count", nonzero=True)
            _number(s.offset, f"{f}.offset")
            if s.max_rate is not None:
                _number(s.max_rate, f"{f}.max_rate", positive=True)
            for p in pins:
                claim(p, f)
        elif isinstance(s, Analog):
            if s.channel not in ANALOG_CHANNELS:
                raise ModelError(f"{f}.channel", f"{s.channel!r} is not an ADC channel of the UNO",
                                 "use A0..A5")
            _number(s.gain, f"{f}.gain", nonzero=True)
            _number(s.offset, f"{f}.offset")
            _number(s.vref, f"{f}.vref", positive=True)
            if not (isinstance(s.oversample, int) and not isinstance(s.oversample, bool) and 1 <= s.oversample <= 64):
                raise ModelError(f"{f}.oversample", f"{s.oversample!r} is not 1..64",
                                 "give a whole number of conversions to average, 1..64")
            claim(s.channel, f)
        else:
            p = _pin(s.pin, f"{f}.pin")
            _number(s.low, f"{f}.low")
            _number(s.high, f"{f}.high")
            claim(p, f)
    for name, s in io.outputs.items():
        f = f"{where}.outputs.{name}"
        if not isinstance(s, OUTPUT_KINDS):
            raise ModelError(f, f"{s!r} is not an output peripheral", "use HBridge(...) or UnipolarPWM(...)")
        pwm = s.pwm if isinstance(s, HBridge) else s.pin
        key = f"{f}.pwm" if isinstance(s, HBridge) else f"{f}.pin"
        _pin(pwm, key)
        if pwm not in PWM_PINS:
            why = f"its timer output {TIMER_BUSY[pwm]} is taken" if pwm in TIMER_BUSY else "it has no timer output"
            raise ModelError(key, f"PWM on {pwm}: {why}", "put the PWM on D6 (OC0A) or D5 (OC0B)")
        claim(pwm, key)
        if isinstance(s, HBridge):
            d = tuple(s.direction) if isinstance(s.direction, (tuple, list)) else ()
            if len(d) != 2:
                raise ModelError(f"{f}.direction", f"{s.direction!r} is not two pins", "give (IN1, IN2), e.g. (D7, D8)")
            for k, p in enumerate(d):
                claim(_pin(p, f"{f}.direction[{k}]"), f"{f}.direction[{k}]")
            full = _number(s.v_supply, f"{f}.v_supply", positive=True)
        else:
            full = _number(s.full_scale, f"{f}.full_scale", positive=True)
        lo_hi = s.bounds()
        if not (isinstance(lo_hi, tuple) and len(lo_hi) == 2 and all(_finite(v) for v in lo_hi) and lo_hi[0] < lo_hi[1]):
            raise ModelError(f"{f}.limits", f"{s.limits!r} is not (lo, hi) with lo < hi", "give limits=(lo, hi)")
        lo, hi = lo_hi
        if isinstance(s, UnipolarPWM) and (lo < 0 or hi > full):
            raise ModelError(f"{f}.limits", f"({lo:g}, {hi:g}) is outside 0..full_scale = {full:g}",
                             "a unipolar PWM gives 0..full_scale: narrow the limits or raise full_scale")
        if isinstance(s, HBridge) and max(-lo, hi) > full:
            raise ModelError(f"{f}.limits", f"({lo:g}, {hi:g}) is beyond the +-{full:g} V supply",
                             "narrow the limits or raise v_supply")
        safe = _number(s.safe, f"{f}.safe")
        if not lo <= safe <= hi:
            raise ModelError(f"{f}.safe", f"{safe:g} is outside the limits ({lo:g}, {hi:g})",
                             "give a safe value within the limits (0 switches the actuator off)")
    if not _finite(io.pwm_hz) or min(abs(fr - io.pwm_hz) / fr for fr in PWM_FREQUENCIES) > 0.01:
        raise ModelError(f"{where}.pwm_hz", f"{io.pwm_hz!r} Hz is not a Timer0 fast-PWM frequency",
                         "use one of " + ", ".join(f"{fr:g}" for fr in sorted(PWM_FREQUENCIES, reverse=True)))
    if io.telemetry_ms is not None and (isinstance(io.telemetry_ms, bool) or not isinstance(io.telemetry_ms, int)
                                        or io.telemetry_ms < 1):
        raise ModelError(f"{where}.telemetry_ms", f"{io.telemetry_ms!r} is not a whole number of ms >= 1",
                         "give telemetry_ms=20 (a frame every 20 ms), or leave it None for 10 ms")
    return io
