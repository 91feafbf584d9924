"""`lnoc fuzz` at a reduced count (the documented run is 10^6 inputs a target, docs/telemetry.md):
every target built with clang under ASan + UBSan runs its inputs with no crash and no sanitizer
report, and its inputs reach past the CRC; and the fuzzer does find the bug it is there for: the
old 8-bit bound of the COBS decoder put back into a copy of firmware/wire.c is reported as a
heap-buffer-overflow within a few thousand inputs."""
from __future__ import annotations

import json
import pathlib
import shutil

from host_tools.cli import main
from host_tools.fuzz import build
from host_tools.fuzz.run import fuzz

CI_RUNS = 5_000
WORK = pathlib.Path("build/fuzz-test")   # the binaries are kept between runs (rebuilt when a source changes)


def test_every_target_runs_clean_and_reaches_the_deep_checks(capsys):
    assert main(["fuzz", "--runs", str(CI_RUNS), "--work", str(WORK), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [t["target"] for t in out["targets"]] == [t.name for t in build.TARGETS]
    for t in out["targets"]:
        assert t["inputs"] == CI_RUNS and t["crashes"] == 0 and t["sanitizer_reports"] == 0, t
    reached = {t["target"]: t["reached"] for t in out["targets"]}
    # from its seed corpus (host_tools/fuzz/build.py _PARAM_SEEDS) the fuzzer works at the deep checks:
    # 481 field-id refusals and 437 accepted frames in 5,000 inputs; from an empty corpus 0 to 5
    assert reached["params"].get("accepted", 0) >= 100 and reached["params"].get("field", 0) >= 100, reached
    assert reached["net_small"]["encoded_and_taken"] > 0 and reached["cobs"]["decoded"] > 0
    assert out["inputs"] == CI_RUNS * len(build.TARGETS) and out["ok"]


def test_the_fuzzer_finds_the_old_8_bit_bound_of_the_cobs_decoder(tmp_path):
    fw = tmp_path / "firmware"
    fw.mkdir()
    src = (build.FIRMWARE_DIR / "wire.c").read_text()
    fixed = "if (code == 0u || (uint16_t)in + code > n) return WIRE_COBS_BAD;"
    assert fixed in src
    (fw / "wire.c").write_text(src.replace(fixed, "if (code == 0u || (uint8_t)(in + code) > n) return WIRE_COBS_BAD;"))
    shutil.copy(build.FIRMWARE_DIR / "wire.h", fw / "wire.h")
    (r,) = fuzz(["cobs"], runs=50_000, seed=1, work=tmp_path / "fuzz", firmware_dir=fw)
    assert r.crashes == 1 and r.sanitizer_reports >= 1 and "heap-buffer-overflow" in (r.first_report or "") + \
        (tmp_path / "fuzz" / "cobs" / "fuzz.log").read_text()
    assert r.artifact and pathlib.Path(r.artifact).exists()


def test_an_unknown_target_is_one_line_naming_the_option(capsys):
    assert main(["fuzz", "--target", "nope", "--runs", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--target" in err and "cobs" in err
