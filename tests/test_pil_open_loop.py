"""The firmware alone, with a fixed open-loop stand-in for the generated controller
(same contract as docs/generated-c.md), in the PIL: PWM and direction reach the motor
as section 3.6 says, the encoder gives the motor's angle, the loop keeps time with
zero overruns, and the firmware's own share of a step stays small."""
from __future__ import annotations

import math

import numpy as np
import pytest

from host_tools.pil import build, frames, run
from host_tools.pil.replay import replay_avr
from lnoc_codegen.backends.c import interface

pytestmark = pytest.mark.slow

FIRMWARE_CYCLES_MEAN_MAX = 1500   # measured ~1,050: encoder read, checks, PWM, ISRs
FIRMWARE_CYCLES_MAX = 2000
NAN_AT_TICK = 2500

HEADER = r"""
#ifndef DC_MOTOR_H
#define DC_MOTOR_H
#include <stdint.h>
#ifndef LNOC_REAL
#define LNOC_REAL float
#endif
#define DC_MOTOR_H_SECONDS 0.001
#define DC_MOTOR_U_MAX 7.0
typedef struct { LNOC_REAL theta; } dc_motor_inputs_t;
typedef struct { LNOC_REAL u, u_raw, ref0, ref1, ref2, dy1, s; } dc_motor_outputs_t;
typedef struct { uint32_t tick; uint32_t phase0; LNOC_REAL W1_0_0, W2_0_0; } dc_motor_state_t;
typedef struct { LNOC_REAL W1_0_0, W2_0_0; } dc_motor_params_t;
extern const dc_motor_params_t dc_motor_default_params;
#define DC_MOTOR_ESTIMATES(X) X(W1_0_0) X(W2_0_0)
typedef enum { DC_MOTOR_OK = 0, DC_MOTOR_SATURATED = 1u << 0, DC_MOTOR_NONFINITE = 1u << 1 } dc_motor_status_t;
enum { DC_MOTOR_BLOCK_REFERENCE = 0, DC_MOTOR_BLOCK_END = 1 };
const char *dc_motor_status_str(unsigned bit_index);
void dc_motor_init(dc_motor_state_t *s, const dc_motor_params_t *params);
unsigned dc_motor_step(dc_motor_state_t *state, const dc_motor_inputs_t *in, dc_motor_outputs_t *out);
#endif
"""

# u by 250-step segments: 5 V, -3 V, 0.2 V (inside the dead-zone), 10 V (saturates to 7),
# -9 V (to -7), 0 V; from NAN_AT_TICK on, NaN.
SOURCE = r"""
#include "dc_motor.h"
const dc_motor_params_t dc_motor_default_params = {1.5f, -2.5f};
const char *dc_motor_status_str(unsigned bit_index) { return bit_index ? "nonfinite" : "saturated"; }
static const float profile[6] = {5.0f, -3.0f, 0.2f, 10.0f, -9.0f, 0.0f};
void dc_motor_init(dc_motor_state_t *s, const dc_motor_params_t *p)
{
    s->tick = 0; s->phase0 = 0; s->W1_0_0 = p->W1_0_0; s->W2_0_0 = p->W2_0_0;
}
unsigned dc_motor_step(dc_motor_state_t *s, const dc_motor_inputs_t *in, dc_motor_outputs_t *out)
{
    float u = profile[(s->tick / 250u) % 6u];
    if (s->tick >= NAN_AT_TICK) u = __builtin_nanf("");
    out->u_raw = u;
    out->u = u > 7.0f ? 7.0f : (u < -7.0f ? -7.0f : u);
    out->ref0 = in->theta; out->ref1 = out->ref2 = out->dy1 = out->s = 0.0f;
    s->tick++;
    return out->u != out->u_raw ? DC_MOTOR_SATURATED : DC_MOTOR_OK;
}
""".replace("NAN_AT_TICK", str(NAN_AT_TICK))


def commanded(tick: np.ndarray) -> np.ndarray:
    u = np.array([5.0, -3.0, 0.2, 10.0, -9.0, 0.0])[(tick // 250) % 6]
    return np.where(tick >= NAN_AT_TICK, np.nan, u)


def pwm_voltage(u: np.ndarray) -> np.ndarray:
    us = np.clip(u, -7.0, 7.0)
    return np.sign(us) * 12.0 * np.floor(255.0 * np.abs(us) / 12.0) / 255.0


@pytest.fixture(scope="module")
def open_loop(tmp_path_factory):
    gen = tmp_path_factory.mktemp("standin")
    (gen / "dc_motor.h").write_text(HEADER)
    (gen / "dc_motor.c").write_text(SOURCE)
    (gen / "dc_motor.interface.json").write_text(interface.to_json(interface.build(
        "dc_motor", inputs=["theta"], outputs=["u", "u_raw", "ref0", "ref1", "ref2", "dy1", "s"],
        state=[("tick", "uint32_t"), ("phase0", "uint32_t"), "W1_0_0", "W2_0_0"],
        estimates=["W1_0_0", "W2_0_0"], blocks=["reference"], h_seconds=0.001, u_max=7.0)))
    # the stand-in's frame every 10 ms (the shipped dc_motor's I/O map sends one every 20 ms)
    fw = build.build_firmware("dc_motor", gen_dir=gen, build_dir=gen / "build", targets=("all", "replay"),
                              telemetry_period_ms=10)
    r = run.run_pil("dc_motor", 3.0, fw=fw)
    # the stand-in's own step, alone on the chip, to tell the firmware's share apart
    r.step_alone = replay_avr("dc_motor", [{"theta": 0.001 * k} for k in range(NAN_AT_TICK)], fw=fw)
    return r


def test_loop_keeps_time_with_zero_overruns(open_loop):
    f, st = open_loop.frames, open_loop.stats
    assert st["overruns"] == 0 and f.overruns[-1] == 0 and f.dropped[-1] == 0
    assert st["steps"] >= 2998
    assert np.all(np.diff(f.tick.astype(int)) == 10) and f.tick[0] == 0
    assert f.bad_crc == 0 and f.skipped_bytes == 0
    assert np.allclose(f.estimates, [1.5, -2.5])


def test_firmware_share_of_a_step_is_small(open_loop):
    """PIL cycles per step minus the controller step's own cycles (replay build) is what
    the firmware adds: encoder read and conversion, checks, PWM, interrupts meanwhile."""
    st = open_loop.stats
    alone = np.array([r["cycles"] for r in open_loop.step_alone], dtype=float)
    assert 50 < alone.mean() < 3000
    share_mean = st["cycles_mean"] - alone.mean()
    assert 300 < share_mean <= FIRMWARE_CYCLES_MEAN_MAX
    assert st["cycles_max"] - alone.max() <= FIRMWARE_CYCLES_MAX


def test_pwm_and_direction_reach_the_motor(open_loop):
    """Plant row j is at tick j; step j writes the PWM a few us after it, so row j + 1
    sees step j's output."""
    r = open_loop
    ticks = np.arange(0, NAN_AT_TICK - 1)
    seen = r.plant_applied[ticks + 1, 0]
    expected = pwm_voltage(commanded(ticks))
    np.testing.assert_allclose(seen, expected, rtol=0, atol=1e-12)
    assert seen.max() == pytest.approx(12 * 148 / 255) and seen.min() == pytest.approx(-12 * 148 / 255)
    # telemetry reports the saturated voltage
    fu = r.frames.u[r.frames.tick < NAN_AT_TICK]
    np.testing.assert_allclose(fu, np.clip(commanded(r.frames.tick[r.frames.tick < NAN_AT_TICK]), -7, 7))


def test_encoder_gives_the_motor_angle(open_loop):
    r = open_loop
    f = r.frames
    idx = f.tick.astype(int)
    true, speed = r.plant_output[idx], np.abs(r.plant_x[idx, 1])
    count = 2 * math.pi / 1040
    assert np.abs(true).max() > 5                       # the motor really turned
    assert np.all(np.abs(f.y - true) <= count + speed * 20e-6)
    assert not ((f.flags.astype(int) & frames.FLAG["encoder_error"]) != 0).any()


def test_nan_output_latches_fault_and_cuts_the_motor(open_loop):
    r = open_loop
    f = r.frames
    fault = (f.flags.astype(int) & frames.FLAG["fault_nonfinite"]) != 0
    assert not fault[f.tick < NAN_AT_TICK].any() and fault[f.tick >= NAN_AT_TICK].all()
    assert np.all(f.u[f.tick >= NAN_AT_TICK] == 0.0)
    assert np.all(r.plant_applied[NAN_AT_TICK + 1:, 0] == 0.0)
    running = (f.flags.astype(int) & frames.FLAG["running"]) != 0
    assert running[f.tick < NAN_AT_TICK][1:].all() and not running[f.tick >= NAN_AT_TICK].any()
