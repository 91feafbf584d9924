"""The UNO firmware builds with avr-gcc -Werror and fits the budgets; bad telemetry
settings are rejected with the byte budget."""
from __future__ import annotations

import subprocess

import pytest

from host_tools.pil import build
from lnoc_codegen.errors import ModelError

# Done means of issue 3 for the DC-motor firmware.
DC_MOTOR_FLASH_MAX = 16 * 1024
DC_MOTOR_STATIC_RAM_MAX = 1024


@pytest.fixture(scope="module")
def dc_motor_fw():
    return build.build_firmware("dc_motor", targets=("all", "replay", "bench"))


def test_makefile_builds_with_warnings_as_errors(dc_motor_fw):
    dry = subprocess.run(["make", "-n", "-B", "-C", str(build.FIRMWARE_DIR), f"GEN_DIR={dc_motor_fw.gen_dir}",
                          f"BUILD={dc_motor_fw.build_dir}/dry"], capture_output=True, text=True, check=True).stdout
    compiles = [line for line in dry.splitlines() if line.startswith("avr-gcc") and " -c " in line]
    # the runtime's seven files (main, encoder, adc, params, wire, uart, timing), the generated controller,
    # packer and adapter
    assert len(compiles) == 10
    assert sorted(c.split(" -c ")[1].split()[0].rsplit("/", 1)[-1] for c in compiles) == sorted(
        ["main.c", "encoder.c", "adc.c", "params.c", "wire.c", "uart.c", "timing.c", "dc_motor.c", "dc_motor_telemetry.c",
         "lnoc_io.c"])
    for line in compiles:
        for flag in ("-mmcu=atmega328p", "-DF_CPU=16000000UL", "-Os", "-Werror", "-Wall", "-Wextra", "-std=c99"):
            assert flag in line.split(), (flag, line)


def test_all_three_builds_exist(dc_motor_fw):
    for elf in (dc_motor_fw.elf, dc_motor_fw.replay_elf, dc_motor_fw.bench_elf):
        assert elf.stat().st_size > 1000
    assert dc_motor_fw.elf.with_suffix(".hex").read_text().startswith(":")


def test_dc_motor_fits_budgets(dc_motor_fw):
    s = build.sizes(dc_motor_fw.elf, dc_motor_fw.obj_dir)
    assert 2000 < s["flash_bytes"] <= DC_MOTOR_FLASH_MAX
    assert 100 < s["static_ram_bytes"] <= DC_MOTOR_STATIC_RAM_MAX
    # the deepest path goes through the controller's step into libm (its output part, then its
    # update: dc_motor's step defines DC_MOTOR_OUTPUT_FIRST, the learning every 2nd step)
    assert "main" == s["main_path"][0] and s["main_path"][1] in ("dc_motor_step", "dc_motor_output", "dc_motor_update")
    assert 60 < s["stack_bytes"] and s["static_ram_bytes"] + s["stack_bytes"] <= build.SRAM_BUDGET
    assert not s["lower_bound"]
    assert build.check_budgets(s) == []


def test_budget_check_reports_each_excess():
    s = {"flash_bytes": 40000, "static_ram_bytes": 1900, "stack_bytes": 200}
    problems = build.check_budgets(s)
    assert problems == ["flash 40000 B > 32256 B", "static RAM 1900 B + stack 200 B = 2100 B > 2048 B"]


def test_uart_budget_accepts_the_shipped_settings(dc_motor_fw):
    # dc_motor: 5 estimates, a frame every 20 ms (its I/O map's telemetry_ms)
    assert dc_motor_fw.schema.wire_len == 58 and dc_motor_fw.telemetry_period_ms == 20
    info = build.uart_info(dc_motor_fw)
    assert info["frame_bytes"] == 58
    assert info["byte_budget_per_period"] == 230     # 11,520 B/s at 8N1, 20 ms
    assert info["line_load"] == pytest.approx(58 / 230)
    # the thesis's: the COBS frame of docs/telemetry.md, 3 estimates, every 10 ms
    info = build.check_uart(50, 10, 115200)
    assert info["byte_budget_per_period"] == 115 and info["line_load"] == pytest.approx(50 / 115)


def test_uart_budget_rejects_a_period_too_short():
    with pytest.raises(ModelError) as exc:
        build.check_uart(50, 3, 115200)
    msg = str(exc.value)
    assert "--telemetry-period-ms" in msg and "only 34 bytes per period" in msg and "4.3 ms" in msg


def test_uart_rejects_a_baud_rate_16mhz_cannot_make():
    with pytest.raises(ModelError) as exc:
        build.check_uart(47, 10, 230400)      # UBRR 8 gives 222,222 baud: -3.5 %
    assert "--baud" in str(exc.value) and "-3.5%" in str(exc.value)


def test_cli_build_rejects_bad_telemetry_with_exit_2(capsys):
    from host_tools.cli import main

    assert main(["build", "dc_motor", "--telemetry-period-ms", "2"]) == 2
    assert "23 bytes per period" in capsys.readouterr().err


def test_cli_build_json(capsys):
    import json

    from host_tools.cli import main

    assert main(["build", "dc_motor", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["fits"] and r["flash_budget"] == 32256 and r["sram_budget"] == 2048
    assert r["flash_bytes"] <= DC_MOTOR_FLASH_MAX and r["telemetry"]["byte_budget_per_period"] == 230
    assert r["telemetry"]["period_ms"] == 20 and "warning" not in r["telemetry"]


def test_cli_build_fails_with_exit_1_over_budget(monkeypatch, capsys):
    from host_tools.cli import main

    monkeypatch.setattr(build, "FLASH_BUDGET", 4096)     # a smaller part than the UNO's
    assert main(["build", "dc_motor"]) == 1
    err = capsys.readouterr().err
    assert "over budget" in err and "> 4096 B" in err
