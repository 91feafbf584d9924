"""Firmware safety in PIL (real avr-gcc, real simavr; the thesis's dc_motor_thesis, whose step and
10 ms frame the timings below were measured on): persistent overruns and encoder noise
latch faults that lock the drive off and are reported in telemetry; a watchdog reset
leaves the plant running and is counted; the cycle sums do not wrap at 2^32.

Faults that need a test build of the firmware (a step that slows down, a loop that stops
kicking the watchdog, sums that start near 2^32) come from host_tools.pil.run.Faults:
the production ELF has none of that code (tested below)."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from host_tools.pil import build, frames, run

pytestmark = pytest.mark.slow

H = 1e-3
PERIOD = 16_000
COUNT = 2 * np.pi / 1040
FRAME_TICKS = 10
OVERRUN_FAULT_N = 5          # firmware/config.h defaults
ENC_ERR_FAULT_N = 8
SLOW_FROM = 1.5              # s: tick 1500


@pytest.fixture(scope="module")
def fw():
    return build.build_firmware("dc_motor_thesis")


def _flag(f, name):
    return (f.flags.astype(int) & frames.FLAG[name]) != 0


def _tick_time(r, k, boot=0):
    """Harness time of the firmware's tick k after its boot-th start of Timer2."""
    return (r.harness["timer_starts"][boot] + (k + 1) * PERIOD) / build.F_CPU


def _row(r, t):
    """Plant-log row at harness time t (rows are one period apart, on the 10 us grid)."""
    return int(np.searchsorted(r.plant_t, t - 5e-6))


def _frames_alive(f, until_tick):
    assert f.bad_crc == 0 and f.lost == 0
    assert np.all(np.diff(f.seq.astype(int)) == 1)
    assert np.all(np.diff(f.tick.astype(int)) >= FRAME_TICKS)
    assert f.tick[-1] >= until_tick - 2 * FRAME_TICKS


# --- persistent overrun -------------------------------------------------------------------

@pytest.fixture(scope="module")
def slow(fw):
    """Every step from tick 1500 on takes 10 ms more (the issue's case)."""
    return run.run_pil("dc_motor_thesis", 2.5, fw=fw, faults=run.Faults(slow_step=(SLOW_FROM, 0.010)))


@pytest.mark.parametrize("n", [2, OVERRUN_FAULT_N])
def test_persistent_overrun_locks_the_drive_within_n_plus_1_periods(fw, slow, n):
    r = slow if n == OVERRUN_FAULT_N else run.run_pil(
        "dc_motor_thesis", 2.0, fw=fw, faults=run.Faults(slow_step=(SLOW_FROM, 0.010), defines=(f"LNOC_OVERRUN_FAULT_N={n}",)))
    k0 = round(SLOW_FROM / H)                      # the first slow step starts at tick k0
    u = np.abs(r.plant_applied[:, 0])
    first_off = _row(r, _tick_time(r, k0 + n + 1))
    # driven up to the n-th overrun (the slow step holds the previous step's voltage) ...
    assert np.all(u[_row(r, _tick_time(r, k0 - 1)):_row(r, _tick_time(r, k0 + n - 1)) + 1] > 0)
    # ... and off from N + 1 periods after the slow step began, for good
    assert np.all(u[first_off:] == 0.0)
    assert r.stats["faults"] == ["fault_overrun"]
    assert r.stats["overrun_run_max"] >= n


def test_persistent_overrun_is_reported_and_telemetry_goes_on(slow):
    f, st = slow.frames, slow.stats
    _frames_alive(f, 2500)
    fault = _flag(f, "fault_overrun")
    assert not fault[f.tick < 1500].any()
    first = int(f.tick[fault][0])
    assert first <= 1500 + FRAME_TICKS             # the slow step's own frame, or the next
    assert fault[f.tick >= first].all()            # latched
    assert not _flag(f, "running")[f.tick >= first].any()
    assert np.all(f.u[f.tick >= first] == 0.0)
    # one frame a telemetry period to the end, and the last one tells the true count
    # (before: the last frame said overruns=100 while the chip had counted 998)
    gaps = np.diff(f.tick[f.tick >= first].astype(int))
    assert FRAME_TICKS <= gaps[0] <= FRAME_TICKS + 2 and np.all(gaps[1:] == FRAME_TICKS)   # after the slow step
    assert int(f.overruns[-1]) == st["overruns"]
    assert f.dropped[-1] == 0
    # the controller is not run again after the fault: steps stop at the slow one
    assert st["steps"] == 1501


def test_telemetry_keeps_its_slot_while_steps_run_back_to_back(fw):
    """Steps of 1.7 ms, every tick an overrun, the fault held off (N = 255): a frame still
    goes out every telemetry period, none dropped, and the overrun count in them grows."""
    r = run.run_pil("dc_motor_thesis", 2.0, fw=fw, faults=run.Faults(slow_step=(SLOW_FROM, 0.0012),
                                                                defines=("LNOC_OVERRUN_FAULT_N=255",)))
    f = r.frames
    late = (f.tick >= 1500) & ~_flag(f, "fault_overrun")
    assert late.sum() >= 20                        # 255 ticks of back-to-back steps
    gaps = np.diff(f.tick[late].astype(int))
    assert gaps.min() >= FRAME_TICKS and gaps.max() <= FRAME_TICKS + 2
    assert np.all(np.diff(f.overruns[late].astype(int)) >= FRAME_TICKS - 1)
    assert f.dropped[-1] == 0 and f.lost == 0 and f.bad_crc == 0
    assert r.stats["overrun_run_max"] == 255 and r.stats["faults"] == ["fault_overrun"]


def test_transient_overruns_are_counted_not_latched(fw):
    """One step in 100 takes 1.5 ms more: two or three overruns in a row each time, and the
    loop catches up; counted, never latched."""
    r = run.run_pil("dc_motor_thesis", 2.5, fw=fw, faults=run.Faults(slow_step=(SLOW_FROM, 0.0015, 0.1)))
    st, f = r.stats, r.frames
    assert 2 <= st["overrun_run_max"] < OVERRUN_FAULT_N
    assert st["overruns"] >= 10 * 2
    assert st["faults"] == []
    assert _flag(f, "running")[1:].all() and f.dropped[-1] == 0
    assert np.abs(r.plant_applied[r.plant_t > 2.4, 0]).max() > 0


# --- encoder noise ------------------------------------------------------------------------

def test_encoder_noise_latches_the_encoder_fault(fw):
    """The issue's 0.5 s noise burst: before, a -17 rad offset with the motor still driven;
    now the fault latches within a few ms of the burst and the motor stays off."""
    r = run.run_pil("dc_motor_thesis", 3.0, fw=fw, faults=run.Faults(noise=(2.0, 0.5, 12345)))
    f = r.frames
    _frames_alive(f, 3000)
    err = _flag(f, "encoder_error")
    assert not err[f.tick < 2000].any()
    first = int(f.tick[err][0])
    # the next frame shows it; the burst's interrupts lengthen the steps, so that frame may go a
    # period or a few later (frames_deferred) -- the fault itself latched within ms (the plant below)
    assert first <= 2000 + 2 * FRAME_TICKS
    assert err[f.tick >= first].all()
    assert not _flag(f, "running")[f.tick >= first].any() and np.all(f.u[f.tick >= first] == 0.0)
    u = np.abs(r.plant_applied[:, 0])
    assert u[(r.plant_t > 1.9) & (r.plant_t < 2.0)].max() > 0
    assert np.all(u[r.plant_t >= 2.005] == 0.0)
    # the motor is not driven against the corrupted count: it coasts to a stop, no farther
    # than its viscous decay alone would carry it (omega / c1, c1 = 5 1/s)
    k = _row(r, 2.005)
    assert abs(r.plant_output[-1] - r.plant_output[k]) <= abs(r.plant_x[k, 1]) / 5.0 + 0.01
    assert abs(r.harness["x"][1]) < 0.05           # rad/s: at rest (driven, it turns at ~100)
    assert r.stats["faults"] == ["encoder_error"] and r.stats["encoder_errors"] > ENC_ERR_FAULT_N


def test_a_few_illegal_transitions_do_not_latch(fw):
    """A 0.5 ms burst gives 5 illegal transitions (<= LNOC_ENC_ERR_FAULT_N): counted, no fault."""
    r = run.run_pil("dc_motor_thesis", 2.5, fw=fw, faults=run.Faults(noise=(2.0, 0.0005, 1)))
    assert 1 <= r.stats["encoder_errors"] <= ENC_ERR_FAULT_N
    assert r.stats["faults"] == []
    assert not _flag(r.frames, "encoder_error").any()
    assert _flag(r.frames, "running")[1:].all()


# --- watchdog reset -----------------------------------------------------------------------

def _segments(f):
    """Index ranges of the frames of each boot (the sequence number restarts)."""
    cuts = [0, *(np.nonzero(np.diff(f.seq.astype(int)) < 0)[0] + 1), len(f)]
    return [slice(a, b) for a, b in zip(cuts[:-1], cuts[1:])]


@pytest.fixture(scope="module")
def wdt(fw):
    return run.run_pil("dc_motor_thesis", 4.0, fw=fw, faults=run.Faults(wdt_hang=SLOW_FROM))


def test_watchdog_reset_the_plant_keeps_running(wdt):
    r = wdt
    assert len(r.harness["resets"]) == 1 and len(r.harness["timer_starts"]) == 2
    t_reset = r.harness["resets"][0] / build.F_CPU
    assert SLOW_FROM + 0.02 < t_reset < SLOW_FROM + 0.05      # WDTO_30MS after the last kick
    # the plant log goes on to the end, and the motor is driven again after the reboot
    assert r.plant_t[-1] > 3.99 and np.all(np.diff(r.plant_t) < 1.1e-3)
    u = np.abs(r.plant_applied[:, 0])
    assert u[(r.plant_t > t_reset + 0.005) & (r.plant_t < t_reset + 0.1)].max() > 0
    # the hang itself was safe before the watchdog fired: the overrun fault locked the drive
    hang = _row(r, _tick_time(r, round(SLOW_FROM / H) + OVERRUN_FAULT_N + 1))
    assert np.all(u[hang:_row(r, t_reset)] == 0.0)


def test_watchdog_reset_is_reported_and_the_run_continues(wdt):
    r, f = wdt, wdt.frames
    before, after = _segments(f)
    assert f.bad_crc == 0 and f.lost == 0
    assert not _flag(f, "wdt_reset")[before].any()
    assert _flag(f, "wdt_reset")[after].all()
    assert r.stats["wdt_resets"] == 1
    # no false stall (before: the harness's motor stopped at the reset and the firmware latched
    # fault_stall), no fault at all; frames to the end of the run
    fa = f.tick[after]
    assert r.stats["faults"] == [] and _flag(f, "running")[after].all()
    assert fa[-1] * H >= 4.0 - (r.harness["timer_starts"][1] / build.F_CPU) - 0.02
    # the encoder reads the live plant after the reboot (its count starts at 0 there)
    # (the plant log keeps the first boot's tick grid: interpolate at the second boot's ticks)
    t = np.array([_tick_time(r, int(k), boot=1) for k in fa])
    true = np.interp(t, r.plant_t, r.plant_output)
    offset = f.y[after][0] - true[0]
    speed = np.abs(np.interp(t, r.plant_t, r.plant_x[:, 1]))
    assert np.all(np.abs(f.y[after] - true - offset) <= 2 * COUNT + speed * 30e-6)
    assert np.ptp(true) > 1.0                      # and the plant really moves
    # and the controller tracks again
    assert np.mean(np.abs(f.y_d[after] - f.y[after])[fa >= 500]) < 0.5


def test_watchdog_resets_are_counted_across_resets(fw):
    """The count lives in .noinit: two hangs, two resets, three boots; the last says 2."""
    r = run.run_pil("dc_motor_thesis", 4.5, fw=fw, faults=run.Faults(wdt_hang=SLOW_FROM, defines=("LNOC_TEST_WDT_HANGS=2",)))
    assert len(r.harness["resets"]) == 2
    assert len(_segments(r.frames)) == 3
    assert r.stats["wdt_resets"] == 2 and r.stats["faults"] == []
    assert r.plant_t[-1] > 4.49


# --- statistics ---------------------------------------------------------------------------

def test_cycle_sums_do_not_wrap_at_2_to_the_32(fw):
    start = 2**32 - 1000
    r = run.run_pil("dc_motor_thesis", 1.0, fw=fw, faults=run.Faults(defines=(f"LNOC_TEST_SUMS_START={start}ULL",)))
    st = r.stats
    assert st["cycles_sum"] > 2**32 and st["latency_sum"] > 2**32
    mean = (st["cycles_sum"] - start) / st["steps"]
    assert st["cycles_min"] <= mean <= st["cycles_max"]
    assert (st["latency_sum"] - start) / st["steps"] == pytest.approx(mean)


def test_parse_stats_layout_matches_the_firmware(fw):
    _addr, size = build.symbol_address(fw.elf, "lnoc_stats")
    assert size == struct.calcsize(run.STATS_FORMAT)
    raw = struct.pack(run.STATS_FORMAT, 10_000_000, 7_300 * 10_000_000, 5_400, 8_000, 7_000, 3, 16_000 & 0xFFFF,
                      12_000, 8_000, 7_300 * 10_000_000, 17, 6, frames.FLAG["fault_overrun"], 2, 11, 4_950,
                      254, frames.FLAG["fault_overrun"])
    st = run.parse_stats(raw, 16_000)
    assert st["frames_deferred"] == 11 and st["frame_cycles_max"] == 4_950
    assert st["fault_tick"] == 254 and st["fault_first"] == ["fault_overrun"]
    no_tick = raw[:-5]         # an ELF from before the first fault's tick
    assert run.parse_stats(no_tick, 16_000)["fault_tick"] is None and run.parse_stats(no_tick, 16_000)["frame_cycles_max"] == 4_950
    before = raw[:-9]          # an ELF from before the two telemetry counters
    assert run.parse_stats(before, 16_000)["frames_deferred"] == 0 and run.parse_stats(before, 16_000)["wdt_resets"] == 2
    assert st["cycles_mean"] == 7_300 and st["latency_mean"] == 7_300      # 7.3e10: past 2^32
    assert st["faults"] == ["fault_overrun"] and st["wdt_resets"] == 2
    assert st["encoder_errors"] == 17 and st["overrun_run_max"] == 6
    legacy = struct.pack("<IIHHHHHHHI", 100, 700_000, 5_400, 8_000, 7_000, 0, 16_000, 12_000, 8_000, 700_000)
    assert run.parse_stats(legacy, 16_000)["cycles_mean"] == 7_000


def test_nominal_run_has_no_fault_and_no_test_code(fw):
    r = run.run_pil("dc_motor_thesis", 3.0, fw=fw)
    st = r.stats
    assert st["faults"] == [] and st["overruns"] == 0 and st["overrun_run_max"] == 0
    assert st["encoder_errors"] == 0 and st["wdt_resets"] == 0 and r.harness["resets"] == []
    syms = build._run(["avr-nm", str(fw.elf)], "avr-nm")
    assert "test_slow_step" not in syms and "lnoc_stats" in syms
    test = run.fault_build(fw, run.Faults(slow_step=(1.0, 0.001)).build_defines(H))
    assert test.elf != fw.elf and "test_slow_step" in build._run(["avr-nm", str(test.elf)], "avr-nm")


@pytest.mark.parametrize("define, message", [
    ("LNOC_OVERRUN_FAULT_N=0", "LNOC_OVERRUN_FAULT_N must be 1..255"),
    ("LNOC_OVERRUN_FAULT_N=256", "LNOC_OVERRUN_FAULT_N must be 1..255"),
    ("LNOC_ENC_ERR_WINDOW_MS=10000", "must stay below 65,535"),
])
def test_fault_settings_out_of_range_do_not_build(fw, define, message):
    from lnoc_codegen.errors import ToolError

    with pytest.raises(ToolError) as exc:
        run.fault_build(fw, [define])
    assert message in str(exc.value)
