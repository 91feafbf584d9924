"""Run the fuzz targets: each binary for a given number of inputs from a fixed seed, in a fresh
corpus directory, and what it says: inputs run, crashes (a failed property or a sanitizer finding
stops the target at its first one; the input is kept as an artifact), sanitizer reports, and
what the inputs reached (accepted frames, refusals by reason).

    fuzz(["cobs", ...], runs=1_000_000, seed=1, work=DIR) -> [FuzzResult, ...]
"""
from __future__ import annotations

import dataclasses
import pathlib
import re
import shutil
import subprocess

from lnoc_codegen.errors import ModelError

from . import build

# What a sanitizer or libFuzzer itself prints for a finding (one line each).
_REPORTS = re.compile(r"ERROR: (AddressSanitizer|UndefinedBehaviorSanitizer|LeakSanitizer|libFuzzer)|"
                      r"runtime error:|lnoc fuzz: property failed")
_RUNS = re.compile(r"stat::number_of_executed_units: (\d+)")
_REACHED = re.compile(r"lnoc fuzz: reached(.*)")


@dataclasses.dataclass
class FuzzResult:
    target: str
    what: str
    inputs: int
    crashes: int
    sanitizer_reports: int
    reached: dict
    exit_code: int
    artifact: str | None
    first_report: str | None

    @property
    def ok(self) -> bool:
        return self.crashes == 0 and self.sanitizer_reports == 0 and self.exit_code == 0


def check_options(targets: list[str], runs: int, seed: int) -> None:
    unknown = [t for t in targets if t not in build.BY_NAME]
    if unknown:
        raise ModelError("--target", f"{unknown[0]!r} is not a fuzz target", f"use one of {', '.join(build.BY_NAME)}")
    if runs < 1:
        raise ModelError("--runs", f"{runs} is not a positive number of inputs", "give e.g. --runs 1000000")
    if not 0 <= seed < 2**31:
        raise ModelError("--seed", f"{seed} is out of range", "give 0 <= seed < 2^31")


def run_target(t: build.Target, binary: pathlib.Path, runs: int, seed: int, work: pathlib.Path) -> FuzzResult:
    corpus = work / t.name / "corpus"
    shutil.rmtree(corpus, ignore_errors=True)   # the same inputs from the same seed
    corpus.mkdir(parents=True)
    for k, seed_input in enumerate(t.seeds):
        (corpus / f"seed{k}").write_bytes(seed_input)
    artifacts = work / t.name / "artifacts"
    artifacts.mkdir(parents=True, exist_ok=True)
    cmd = [str(binary), f"-runs={runs}", f"-seed={seed}", f"-max_len={t.max_len}", "-print_final_stats=1",
           "-detect_leaks=1", f"-artifact_prefix={artifacts}/", str(corpus)]
    p = subprocess.run(cmd, capture_output=True, text=True, errors="replace")
    log = p.stdout + p.stderr
    (work / t.name / "fuzz.log").write_text(log)
    reports = [line for line in log.splitlines() if _REPORTS.search(line)]
    san = [line for line in reports if "property failed" not in line and "ERROR: libFuzzer" not in line]
    m = _RUNS.search(log)
    reached = {}
    for r in _REACHED.findall(log)[-1:]:
        reached = {k: int(v) for k, v in (kv.split("=") for kv in r.split())}
    art = re.search(r"Test unit written to (\S+)", log)
    crashed = p.returncode != 0 or bool(reports)
    return FuzzResult(t.name, t.what, int(m.group(1)) if m else 0, 1 if crashed else 0, len(san), reached,
                      p.returncode, art.group(1) if art else None, reports[0].strip() if reports else None)


def fuzz(targets: list[str], runs: int, seed: int, work: pathlib.Path, progress=None,
         firmware_dir: pathlib.Path = build.FIRMWARE_DIR) -> list[FuzzResult]:
    check_options(targets, runs, seed)
    work.mkdir(parents=True, exist_ok=True)
    results = []
    for name in targets:
        t = build.BY_NAME[name]
        binary = build.build_target(t, work / "bin", firmware_dir)
        if progress:
            progress(f"fuzz {name}: {runs} inputs ...")
        results.append(run_target(t, binary, runs, seed, work))
    return results
