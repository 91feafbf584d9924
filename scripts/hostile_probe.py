"""Hostile input against the host tools, by category (issue 21): every case is a real `lnoc`
command in a child process, judged by what a user would see.

    python scripts/hostile_probe.py [--category report,models,files,tune,logger,options,wire] [--quick]
                                    [--keep DIR] [--verbose]

Per category it prints: cases, tracebacks (a Python traceback on stderr, or an exit code
outside 0/1/2/3/130), silent wrong results (exit 0, or the wrong exit code for what the case
is, with a number that is not the right one, stdout that is not the JSON asked for, or an
error message without its one line, its subject or its fix) and data loss (frames sent but
not logged, a file half-written or left behind).  All must be 0; exit 1 otherwise.  The
cases' own lines say what each found (--verbose: every case).

`wire` runs the firmware side's fuzzing/noise command when the tool has one (`lnoc fuzz`, at
a reduced count) and counts what it reports; until then it is listed with 0 cases.

To probe another checkout: PYTHONPATH=/path/to/it python scripts/hostile_probe.py.
`--quick` skips the cases that take longest (the PIL tunes, generate --all on a full disk,
the sweep).  Takes about 4 minutes in full on a free 2-core machine.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LNOC = [sys.executable, "-m", "host_tools.cli"]
EXIT_CODES = {0, 1, 2, 3, 130}
CATEGORIES = ("report", "models", "files", "tune", "logger", "options", "wire")
TITLES = {"report": "report CSVs", "models": "model files", "files": "files/disk", "tune": "tune",
          "logger": "logger/socket", "options": "CLI options", "wire": "wire (fuzz/noise)"}


@dataclass
class Tally:
    cases: int = 0
    tracebacks: int = 0
    wrong: int = 0
    lost: int = 0
    notes: list = field(default_factory=list)


TALLY: dict[str, Tally] = {c: Tally() for c in CATEGORIES}
VERBOSE = False


def run(argv, cwd=None, timeout=300, env=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env, **kw)


def judge(cat: str, name: str, p, want_codes, check=None, lost: int = 0) -> None:
    """One case: p a CompletedProcess (or (code, stdout, stderr)); want_codes the exit codes that
    are right for it; check(p) -> None when right, else what is wrong (a silent wrong result)."""
    t = TALLY[cat]
    t.cases += 1
    code, out, err = (p.returncode, p.stdout, p.stderr) if hasattr(p, "returncode") else p
    what = []
    if "Traceback (most recent call last)" in (err or "") or code not in EXIT_CODES:
        t.tracebacks += 1
        what.append(f"traceback / exit {code}: {(err or '').strip().splitlines()[-1:]} ")
    elif code not in want_codes:
        t.wrong += 1
        said = (err or "").strip().splitlines()[-1:] or [f"{len(out or '')} characters on stdout"]
        what.append(f"exit {code}, expected {sorted(want_codes)}: {said[0][-200:]}")
    elif check is not None:
        problem = check(p)
        if problem:
            t.wrong += 1
            what.append(problem)
    if lost:
        t.lost += 1
        what.append(f"data lost: {lost}")
    line = f"  {cat}: {name}: " + ("; ".join(what) if what else "ok")
    if what:
        t.notes.append(line)
    if VERBOSE or what:
        print(line, flush=True)


def one_line_error(*words):
    """The check of a refusal: one line on stderr, naming its subject, with a fix."""
    def check(p):
        lines = p.stderr.strip().splitlines()
        if len(lines) != 1:
            return f"{len(lines)} lines on stderr: {p.stderr.strip()[-300:]}"
        if "Fix:" not in lines[0] and "interrupted" not in lines[0]:
            return f"no fix in {lines[0]!r}"
        if "::" in lines[0]:
            return f"an empty subject in {lines[0]!r}"
        missing = [w for w in words if w not in lines[0]]
        return f"{missing} not in {lines[0]!r}" if missing else None
    return check


# --- report CSVs ------------------------------------------------------------------------------------
HEAD = ("t [s],seq [1],tick [ticks],theta [rad],theta_d [rad],u [V],cycles_max [cycles],"
        "flags [bits:running|saturated|fault_nonfinite]")
N, DT, AMP = 400, 0.01, 0.012
TRUE_MEAN_ABS = sum(abs(AMP * math.sin(2 * math.pi * k * DT)) for k in range(N)) / N


def base_rows():
    return [[repr(round(k * DT, 9)), str(k), str(10 * k), repr(0.5 - AMP * math.sin(2 * math.pi * k * DT)), "0.5",
             "1.0", "8000", "1"] for k in range(N)]


def write_csv(path: Path, rows, head=HEAD) -> Path:
    path.write_text(head + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    return path


def measures_check(**expect):
    """exit 0 with the JSON's measures equal to the truth (floats to 1e-9 relative)."""
    def check(p):
        try:
            m = json.loads(p.stdout)["runs"][0]["measures"]
        except (ValueError, KeyError, IndexError):
            return f"stdout is not the report's JSON: {p.stdout[:200]!r}"
        for k, v in expect.items():
            got = m
            for part in k.split("."):
                got = got.get(part) if isinstance(got, dict) else None
            if callable(v):
                if not v(got):
                    return f"{k} = {got!r}"
            elif isinstance(v, float) and isinstance(got, (int, float)):
                if not math.isclose(got, v, rel_tol=1e-9, abs_tol=1e-12):
                    return f"{k} = {got!r}, the right number is {v!r}"
            elif got != v:
                return f"{k} = {got!r}, the right number is {v!r}"
        return None
    return check


def report_cases(d: Path) -> None:
    cat = "report"
    truth = dict(samples=N, duration_s=(N - 1) * DT, mean_abs_error=TRUE_MEAN_ABS, log_dropped_frames=0)

    def rep(name, rows, head=HEAD, want=(0,), check=None, extra=()):
        path = write_csv(d / f"{name}.csv", rows, head)
        judge(cat, name, run(LNOC + ["report", str(path), "--json", *extra]), set(want), check)

    rep("a clean log", base_rows(), check=measures_check(nonfinite_samples=0, **truth))
    rows = [r[:5] + ["0.3"] + r[6:] for r in base_rows()]
    rep("a column named twice", rows, HEAD.replace("u [V]", "theta [rad]"), want=(2,),
        check=one_line_error("theta", "twice"))
    rep("t constant", [["1.0"] + r[1:] for r in base_rows()], want=(2,), check=one_line_error("column t"))
    shuffled = base_rows()
    random.Random(3).shuffle(shuffled)
    rep("rows shuffled", shuffled, want=(0, 2), check=lambda p: None if p.returncode == 2 else
        measures_check(**truth)(p))
    rep("rows reversed", base_rows()[::-1], want=(0, 2), check=lambda p: None if p.returncode == 2 else
        measures_check(**truth)(p))
    back = base_rows()
    for r in back[250:]:
        r[0] = repr(round(float(r[0]) - 1.5, 9))
    head_no_tick = HEAD.replace("tick [ticks],", "")
    rep("t steps back while seq goes on", [r[:2] + r[3:] for r in back], head_no_tick, want=(0, 2),
        check=lambda p: None if p.returncode == 2 else measures_check(**truth)(p))
    rows = base_rows()
    rows[100][5], rows[101][5] = "inf", "-inf"
    rep("u infinite", rows, check=measures_check(nonfinite_samples=2, max_abs_u=1.0, mean_abs_error=TRUE_MEAN_ABS,
                                                  warnings=lambda w: any("u: 2" in x for x in w or [])))
    rows = base_rows()
    rows[10][7] = "nan"
    rep("flags nan", rows, check=measures_check(**{"faults.fault_nonfinite.unknown": 1, "nonfinite_samples": 1}))
    rows = base_rows()
    rows[10][7] = "-3"
    rep("flags negative", rows, check=measures_check(**{"faults.fault_nonfinite.unknown": 1}))
    rows = base_rows()
    rows[5][6] = "inf"
    rep("cycles infinite", rows, check=measures_check(cycles_max=8000, nonfinite_samples=1))
    rows = base_rows()
    rows[7][0] = "nan"
    rep("t nan", rows, want=(2,), check=one_line_error("line 9", "column t"))
    rows = base_rows()
    rows[7][1] = "7.5"
    rep("seq not whole", rows, want=(2,), check=one_line_error("column seq"))
    rows = base_rows()
    rows[3][5] = "abc"
    rep("a cell not a number", rows, want=(2,), check=one_line_error("line 5", "column u"))
    rows = base_rows()
    rows[3][5] = "1.0\x00"
    rep("a NUL byte in a cell", rows, want=(2,), check=one_line_error("line 5", "NUL"))
    rows = base_rows()
    rows[50] = rows[50][:4]
    rep("a short row mid-file", rows, want=(2,), check=one_line_error("line 52"))
    rep("no X_d column", [r[:4] + r[5:] for r in base_rows()], HEAD.replace("theta_d [rad],", ""), want=(2,),
        check=one_line_error("columns"))
    (d / "empty.csv").write_text("")
    judge(cat, "an empty file", run(LNOC + ["report", str(d / "empty.csv")]), {2}, one_line_error("empty"))
    (d / "head.csv").write_text(HEAD + "\n")
    judge(cat, "a header alone", run(LNOC + ["report", str(d / "head.csv")]), {2}, one_line_error("no data rows"))
    (d / "bin.csv").write_bytes(bytes(range(256)) * 8)
    judge(cat, "a binary file", run(LNOC + ["report", str(d / "bin.csv")]), {2}, one_line_error())
    (d / "latin1.csv").write_bytes(("t [s],thé [rad],thé_d [rad]\n0,1,1\n").encode("latin-1"))
    judge(cat, "latin-1 text", run(LNOC + ["report", str(d / "latin1.csv")]), {2}, one_line_error("UTF-8"))
    good = write_csv(d / "good.csv", base_rows())
    for plot, words in ((d / "x.txt", ".png"), (d, "directory"), (d / "no" / "x.png", "does not exist")):
        p = run(LNOC + ["report", str(good), "--plot", str(plot)])
        judge(cat, f"--plot {plot.name or plot}", p, {2}, lambda p, w=words: one_line_error("--plot", w)(p) or (
            "a PNG written" if list(d.glob("*.png")) or (d / "x.txt").exists() else None))
    cut = (d / "cut.csv")
    cut.write_text(good.read_text() + "0.5,50,500,0.4")
    rep_p = run(LNOC + ["report", str(cut), "--json"])
    judge(cat, "a last line cut short", rep_p, {0}, measures_check(**truth))


# --- model files ------------------------------------------------------------------------------------
def model_text():
    sys.path.insert(0, str(ROOT / "tests"))
    import user_models   # noqa: E402 - the model files the tests use: a user's motor

    return user_models.FRICTION, user_models.MOTOR


def model_cases(d: Path, quick: bool) -> None:
    cat = "models"
    friction, motor = model_text()
    (d / "friction.py").write_text(friction)

    def write(name, **replace):
        text = motor
        for old, new in replace.items():
            text = text.replace(old, new)
        (d / name).write_text(text)
        return str(d / name)

    noisy = write("noisy.py", **{"def build(": 'print("hello from the import")\n\n\ndef build(',
                                 "    args.update(overrides)": '    print("hello from build()")\n'
                                 '    import os\n    os.write(1, b"fd 1\\n")\n    args.update(overrides)'})

    def parses(p):
        try:
            json.loads(p.stdout)
        except ValueError:
            return f"stdout is not JSON: {p.stdout[:120]!r}"
        return None if "hello from build()" in p.stderr else "the model's print went nowhere"

    for argv in (["generate", noisy, "--out", str(d / "g")], ["flops", noisy], ["check", noisy],
                 ["sil", noisy, "--seconds", "0.2", "--no-variants"],
                 ["build", noisy, "--allow-overrun"]):        # its step and I/O do not fit 1 ms
        judge(cat, f"print() in the model: {argv[0]} --json", run(LNOC + argv + ["--json"], cwd=d), {0, 1}, parses)
    exits = write("exits.py", **{"    args.update(overrides)": "    import sys\n    sys.exit(0)"})
    judge(cat, "sys.exit(0) in build()", run(LNOC + ["generate", exits, "--out", str(d / "g")]), {2},
          one_line_error("exits.py", "sys.exit(0)"))
    exits2 = write("exits2.py", **{"def build(": "import sys\nsys.exit(0)\n\n\ndef build("})
    judge(cat, "sys.exit(0) on import", run(LNOC + ["sil", exits2, "--seconds", "0.2"]), {2},
          one_line_error("exits2.py", "sys.exit(0)"))
    for name, replace, words in (
            ("mötor", {'name="my_motor"': 'name="mötor"'}, ("name", "ASCII")),
            ("int", {'name="my_motor"': 'name="int"'}, ("name", "keyword")),
            ("thé", {'output_name="theta"': 'output_name="thé"'}, ("output_name", "ASCII")),
            ("double", {'output_name="theta"': 'output_name="double"'}, ("output_name", "keyword")),
            ("Q=[1, 2]", {"LnocLaw(T=0.01, Q=1000": "LnocLaw(T=0.01, Q=[1, 2]"}, ("law.Q",)),
            ("Q=[1] tikhonov", {'LnocLaw(T=0.01, Q=1000, regularisation="floor")': "LnocLaw(T=0.01, Q=[1])"},
             ("law.Q",)),
            ("raises", {"    args.update(overrides)": "    raise RuntimeError('mine')"}, ("RuntimeError",)),
            ("syntax", {"def build(": "def build(:"}, ("syntax error",)),
            ("returns None", {"    return LnocModel(**args)": "    return None"}, ("not an LnocModel",)),
            ("scenario raises", {"def build(": "def scenario(model):\n    raise ValueError('x')\n\n\ndef build("},
             ("scenario",))):
        ref = write(f"bad_{abs(hash(name)) % 10**6}.py", **replace)
        argv = ["sil", ref, "--seconds", "0.2", "--no-variants"] if name == "scenario raises" else \
            ["generate", ref, "--out", str(d / f"g_{abs(hash(name)) % 10**6}")]
        judge(cat, f"model {name}", run(LNOC + argv), {2}, one_line_error(*words))
    motor_ref = write("motor.py")
    judge(cat, "--seconds below two steps", run(LNOC + ["sil", motor_ref, "--seconds", "0.0005"]), {2},
          one_line_error("--seconds", "two control periods"))

    def window(p):
        r = json.loads(p.stdout)
        fw = r["tracking"]["final_window_seconds"]
        return None if abs(fw - 0.5) < 1e-9 else f"final window reported as {fw} s of a 0.5 s run"
    judge(cat, "final window longer than the run", run(LNOC + ["sil", motor_ref, "--seconds", "0.5", "--no-variants",
                                                               "--json"]), {0}, window)
    long_window = write("long_window.py", **{"final_window=1.0)": "final_window=9.0)"})
    judge(cat, "SCENARIO final window longer than its run", run(LNOC + ["sil", long_window]), {2},
          one_line_error("scenario.final_window"))
    hangs = write("hangs.py", **{"    args.update(overrides)": "    import pathlib\n    pathlib.Path(__file__)"
                                 ".with_suffix('.started').touch()\n    while True:\n        pass"})
    judge(cat, "Ctrl-C in an endless build()", interrupt(LNOC + ["generate", hangs, "--out", str(d / "gh")],
                                                         d / "hangs.started", d), {130},
          lambda p: None if p[2].strip() == "lnoc generate: interrupted (Ctrl-C)" else f"stderr {p[2].strip()!r}")
    judge(cat, "sweep of an endless build()", run(LNOC + ["sweep", hangs, "--cell-timeout", "1", "--no-progress",
                                                          "--out", str(d / "sw.csv")], cwd=d), {2},
          one_line_error("did not return within 1 s"))
    if not quick:
        on_workers = write("hangs_on_workers.py", **{
            "def build(": "import multiprocessing\n\n\ndef build(",
            "    args.update(overrides)": "    if multiprocessing.current_process().name != 'MainProcess':\n"
                                         "        while True:\n            pass\n    args.update(overrides)"})
        out = d / "cells.csv"
        p = run(LNOC + ["sweep", on_workers, "--seconds", "0.2", "--workers", "1", "--cell-timeout", "3",
                        "--no-progress", "--out", str(out)], cwd=d)

        def timed_out(p):
            rows = list(csv.DictReader(out.open())) if out.exists() else []
            return None if len(rows) == 1 and rows[0]["error"].startswith("CellTimeout") else f"rows {rows}"
        judge(cat, "a cell past --cell-timeout", p, {1}, timed_out)


def interrupt(argv, marker: Path, cwd, timeout=120):
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while not marker.exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        os.killpg(p.pid, signal.SIGINT)
        out, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
    return p.returncode, out, err


# --- files and disks --------------------------------------------------------------------------------
def small_disk(d: Path, size: str, script: str, read_only=False):
    disk = d / f"disk{len(list(d.glob('disk*')))}"
    disk.mkdir()
    mount = f"mount -t tmpfs -o size={size} tmpfs {disk}" + (f" && mount -o remount,ro {disk}" if read_only else "")
    lnoc = " ".join(LNOC)
    return run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                f"{mount} && DISK={disk} LNOC='{lnoc}' && {script}"], cwd=d, timeout=600), disk


def files_cases(d: Path, quick: bool) -> None:
    cat = "files"
    from host_tools.logger.sim_device import synthetic_frame
    from lnoc_codegen.telemetry import dc_motor_schema

    schema = dc_motor_schema()
    (d / "big.bin").write_bytes(b"".join(synthetic_frame(schema, k, 10 * k) for k in range(20000)))
    write_csv(d / "run.csv", base_rows())
    can = run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", "mount -t tmpfs tmpfs /mnt"]).returncode == 0
    disk_words = ("no space left", )
    if can:
        p, disk = small_disk(d, "64k", "$LNOC generate dc_motor --out $DISK/gen")
        judge(cat, "generate on a full disk", p, {3}, lambda p: one_line_error(*disk_words, "/gen/")(p) or (
            "permissions hint" if "permission" in p.stderr else None))
        p, disk = small_disk(d, "64k", f'$LNOC log --replay {d}/big.bin --out $DISK/x.csv; echo "exit $?"; '
                             'tail -c 1 $DISK/x.csv | od -An -c')
        code = 3 if "exit 3" in p.stdout else 0
        ends = p.stdout.strip().splitlines()[-1].strip() if p.stdout.strip() else ""
        judge(cat, "lnoc log on a full disk", subprocess.CompletedProcess([], code, p.stdout, p.stderr), {3},
              lambda q: one_line_error(*disk_words, "x.csv")(q) or (None if ends == "\\n" else
                                                                     f"the CSV ends mid-row ({ends!r})"))
        p, disk = small_disk(d, "16k", f"$LNOC report {d}/run.csv --plot $DISK/x.png")
        judge(cat, "report --plot on a full disk", p, {3}, one_line_error(*disk_words, "x.png"))
        p, disk = small_disk(d, "64k", "$LNOC generate dc_motor --out $DISK/gen", read_only=True)
        judge(cat, "generate on a read-only disk", p, {3}, one_line_error("read-only", "/gen"))
        if not quick:
            p, disk = small_disk(d, "600k", '$LNOC generate --all --out $DISK/gen; echo "exit $?"; '
                                 'for x in $DISK/gen/* $DISK/gen/.[!.]*; do [ -d "$x" ] && echo "dir $(basename $x) '
                                 '$(ls $x | wc -l)"; done')
            dirs = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("dir ")]
            half = [x for x in dirs if x[2] != "4" or x[1].startswith(".")]
            code = 3 if "exit 3" in p.stdout else 0
            judge(cat, "generate --all on a full disk", (code, p.stdout, p.stderr), {3},
                  lambda p: None if not half and dirs else f"directories {dirs}", lost=len(half))
    else:
        print("  files: cannot mount a tmpfs here (unshare --user --map-root-user --mount): the full-disk cases "
              "are skipped")
    for name, argv, words in (
            ("log --out a directory", ["log", "--port", "loop://", "--out", str(d), "--seconds", "0.1"], ("--out",)),
            ("log --out in a missing directory", ["log", "--port", "loop://", "--out", str(d / "no" / "x.csv"),
                                                  "--seconds", "0.1"], ("--out",)),
            ("report of a directory", ["report", str(d)], ()),
            ("report of a missing file", ["report", str(d / "missing.csv")], ()),
            ("sil --plot a directory", ["sil", "dc_motor", "--seconds", "0.2", "--plot", str(d)], ("--plot",)),
            ("sweep --out a directory", ["sweep", "dc_motor", "--out", str(d)], ("--out",)),
            ("generate --out a file", ["generate", "dc_motor", "--out", str(d / "run.csv")], ())):
        judge(cat, name, run(LNOC + argv), {2, 3}, one_line_error(*words))
    (d / "nul_in.csv").write_bytes(b"t,theta\n0.0,0.1\n0.001,0.2\x005\n0.002,0.3\n")
    for target in ("host-double", "python"):
        judge(cat, f"replay input with a NUL byte ({target})",
              run(LNOC + ["replay", "dc_motor", "--inputs", str(d / "nul_in.csv"), "--out", str(d / "nul_out.csv"),
                          "--target", target]), {2}, one_line_error("line 3"))


# --- tune --------------------------------------------------------------------------------------------
def tune_cases(d: Path, quick: bool) -> None:
    cat = "tune"
    for name, argv, words in (("--baud 0", ["--baud", "0"], ("--baud",)), ("--baud -1", ["--baud", "-1"], ("--baud",)),
                              ("--timeout 0", ["--timeout", "0"], ("--timeout",)),
                              ("--timeout nan", ["--timeout", "nan"], ("--timeout",))):
        p = run(LNOC + ["tune", "--port", "loop://", *argv, "law.T=0.02"])
        judge(cat, name, p, {2}, lambda p, w=words: None if all(x in p.stderr for x in w) else p.stderr[-200:])
    judge(cat, "no such port", run(LNOC + ["tune", "--port", str(d / "nothing"), "law.T=0.02"]), {3},
          one_line_error("--port"))
    if quick:
        return
    from host_tools.pil import build
    from host_tools.pil.run import parse_params
    from lnoc_codegen.loader import load

    model = load("dc_motor", tunable={"law.T": (0.001, 0.05), "saturation": (1.0, 12.0)})
    fw = build.build_firmware(model, build_dir=d / "fw", telemetry_period_ms=20)
    harness = build.build_harness(model=fw.model, io=fw.io)
    addr, size = build.symbol_address(fw.elf, "lnoc_params")

    def pil(link, seconds):
        proc = subprocess.Popen([str(harness), "--elf", str(fw.elf), "--seconds", str(seconds), "--pty", str(link),
                                 "--period-cycles", "16000", "--dump", f"{addr},{size}"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        while not link.exists() and proc.poll() is None:
            time.sleep(0.01)
        return proc

    def applied(proc):
        out, _ = proc.communicate(timeout=60)
        return parse_params(bytes.fromhex(json.loads(out.strip().splitlines()[-1])["dumps"][0]))["revision"]

    link = d / "uart0"
    proc = pil(link, 5)
    tunes = [subprocess.Popen(LNOC + ["tune", "--port", str(link), f"law.T=0.0{k + 1}"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for k in range(4)]
    done = [(t.wait(60), *t.communicate()) for t in tunes]
    board = applied(proc)
    ok = sum(rc == 0 for rc, _, _ in done)
    for k, (rc, out, err) in enumerate(done):
        judge(cat, f"four tunes at once: tune {k + 1}", (rc, out, err), {0, 3},
              lambda p: None if ok == board else f"{ok} exits 0 but the board applied {board}")
    link2 = d / "uart1"
    proc = pil(link2, 3)
    sys.path.insert(0, str(ROOT))
    holder = subprocess.Popen(LNOC + ["log", "--port", str(link2), "--out", str(d / "held.csv"), "--quiet"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    p = run(LNOC + ["tune", "--port", str(link2), "law.T=0.02", "--timeout", "0.5"])
    holder.send_signal(signal.SIGTERM)
    holder.communicate(timeout=30)
    board = applied(proc)
    judge(cat, "a tune while lnoc log holds the port", p, {3},
          lambda p: one_line_error("another program has the port")(p) or (
              f"the board applied {board}" if board else None))


# --- logger and sockets -----------------------------------------------------------------------------
def serve(payload: bytes, linger: float = 0.0):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def go():
        conn, _ = srv.accept()
        conn.sendall(payload)
        time.sleep(linger)
        conn.close()
        srv.close()
    threading.Thread(target=go, daemon=True).start()
    return f"socket://127.0.0.1:{srv.getsockname()[1]}"


def logged_seqs(path: Path) -> list[int]:
    if not path.exists():
        return []
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    k = rows[0].index("seq [1]")
    return [int(r[k]) for r in rows[1:]]


def logger_cases(d: Path, quick: bool) -> None:
    cat = "logger"
    from host_tools.logger.sim_device import PacedDevice, synthetic_frame
    from lnoc_codegen.telemetry import dc_motor_schema

    schema = dc_motor_schema()
    (d / "s.json").write_text(schema.to_json())
    for n, linger, name in ((60_000, 0.0, "socket: 60,000 frames at once, then close"),
                            (400, 0.5, "socket: a device streaming before the logger connects")):
        data = b"".join(synthetic_frame(schema, k, 10 * k) for k in range(n))
        url = serve(data, linger)
        out = d / f"sock{n}.csv"
        p = run(LNOC + ["log", "--port", url, "--out", str(out), "--schema", str(d / "s.json"), "--seconds", "60",
                        "--quiet"])
        seqs = logged_seqs(out)
        judge(cat, name, p, {0}, lambda p: None if seqs == list(range(n)) else f"{len(seqs)} of {n} logged",
              lost=n - len(seqs))
    dev = PacedDevice(schema, rate_hz=1000.0, frames=100).start()
    while dev.sent < 100:
        time.sleep(0.01)
    out = d / "pty.csv"
    p = run(LNOC + ["log", "--port", dev.port, "--out", str(out), "--schema", str(d / "s.json"), "--seconds", "1",
                    "--quiet"])
    seqs = logged_seqs(out)
    judge(cat, "pty: 100 frames waiting before the logger opens", p, {0},
          lambda p: None if seqs == list(range(100)) else f"{len(seqs)} of 100", lost=100 - len(seqs))
    dev2 = PacedDevice(schema, rate_hz=100.0).start()
    first = subprocess.Popen(LNOC + ["log", "--port", dev2.port, "--out", str(d / "one.csv"), "--schema",
                                     str(d / "s.json"), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(1.5)
    second = run(LNOC + ["log", "--port", dev2.port, "--out", str(d / "two.csv"), "--schema", str(d / "s.json"),
                         "--seconds", "1"])
    time.sleep(0.5)
    sent = dev2.stop()
    time.sleep(0.3)
    first.send_signal(signal.SIGTERM)
    first.communicate(timeout=30)
    dev.close()
    dev2.close()
    seqs = logged_seqs(d / "one.csv")
    judge(cat, "a second logger on the same port", second, {3},
          lambda p: one_line_error("another program has the port")(p))
    judge(cat, "the first logger keeps every frame", (0, "", ""), {0},
          lambda p: None if seqs == list(range(sent)) else f"{len(seqs)} of {sent}", lost=sent - len(seqs))
    judge(cat, "--baud 0", run(LNOC + ["log", "--port", "loop://", "--out", str(d / "x.csv"), "--baud", "0"]), {2},
          lambda p: None if "--baud" in p.stderr else p.stderr[-200:])


# --- options -----------------------------------------------------------------------------------------
def option_cases(d: Path) -> None:
    cat = "options"
    cases = [
        (["sil", "dc_motor", "--seconds", v], "--seconds") for v in ("nan", "inf", "-1", "0", "abc")] + [
        (["sweep", "dc_motor", "--cell-timeout", v], "--cell-timeout") for v in ("0", "-1", "nan", "inf")] + [
        (["log", "--port", "loop://", "--out", str(d / "x.csv"), "--frames", v], "--frames") for v in ("0", "-5")] + [
        (["report", str(d / "r.csv"), "--T", v], "--T") for v in ("0", "nan", "-1")] + [
        (["generate", "dc_motor", "--seed", "-1"], "--seed"),
        (["generate", "dc_motor", "--set", "law.T=-1"], "law.T"),
        (["generate", "dc_motor", "--set", "law.nosuch=1"], "law.nosuch"),
        (["sil", "dc_motor", "--real", "half"], "--real"),
        (["tune", "--port", "loop://", "--baud", "0", "law.T=1"], "--baud"),
        (["sweep", "dc_motor", "--seeds", "a,b"], "--seeds"),
        (["pil", "dc_motor", "--telemetry-period-ms", "0"], "--telemetry-period-ms"),
        (["generate", "nope"], "unknown model"),
        (["generate", "dc_motor", "--frobnicate"], "unrecognized"),
    ]
    write_csv(d / "r.csv", base_rows())
    for argv, words in cases:
        p = run(LNOC + argv)
        judge(cat, " ".join(argv[:1] + argv[-2:]), p, {2},
              lambda p, w=words: None if w in p.stderr and "Traceback" not in p.stderr else p.stderr.strip()[-200:])


# --- wire: the firmware side's fuzzing / noise command, when the tool has one ------------------------
def wire_cases(quick: bool) -> None:
    """`lnoc fuzz --runs N --json` (the firmware side's libFuzzer + ASan + UBSan targets) at a
    reduced count: a target's crashes and sanitizer reports count as tracebacks."""
    cat = "wire"
    help_text = run(LNOC + ["--help"]).stdout
    if "fuzz" not in help_text.split():
        print("  wire: no `lnoc fuzz` in this tool yet: its cases come with the firmware side's command")
        return
    runs = 2_000 if quick else 20_000
    p = run(LNOC + ["fuzz", "--runs", str(runs), "--json"], timeout=3600)
    try:
        r = json.loads(p.stdout)
    except ValueError:
        judge(cat, "lnoc fuzz --json", p, {0}, lambda p: f"not JSON: {p.stdout[-200:]!r}")
        return
    targets = r.get("targets") or []
    for res in targets if isinstance(targets, list) else [dict(v, target=k) for k, v in targets.items()]:
        bad = int(res.get("crashes", 0) or 0) + int(res.get("sanitizer_reports", 0) or 0)
        code = p.returncode if p.returncode not in (0, 1) else (0 if not bad else 134)
        judge(cat, f"lnoc fuzz {res.get('target')}: {res.get('inputs', '?')} inputs", (code, "", ""), {0})


def main() -> int:
    global VERBOSE
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default=",".join(CATEGORIES), help="comma-separated: " + ",".join(CATEGORIES))
    ap.add_argument("--quick", action="store_true", help="skip the slowest cases (PIL tunes, generate --all, sweeps)")
    ap.add_argument("--keep", type=Path, default=None, help="work in this directory and keep it")
    ap.add_argument("--verbose", action="store_true", help="a line for every case, not only for the wrong ones")
    args = ap.parse_args()
    VERBOSE = args.verbose
    wanted = [c.strip() for c in args.category.split(",") if c.strip()]
    bad = [c for c in wanted if c not in CATEGORIES]
    if bad:
        ap.error(f"unknown --category {bad}: use {', '.join(CATEGORIES)}")
    base = Path(tempfile.mkdtemp(prefix="lnoc_probe_")) if args.keep is None else args.keep
    base.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("XDG_CACHE_HOME", str(base / "cache"))
    t0 = time.monotonic()
    try:
        for cat in wanted:
            d = base / cat
            d.mkdir(exist_ok=True)
            {"report": lambda: report_cases(d), "models": lambda: model_cases(d, args.quick),
             "files": lambda: files_cases(d, args.quick), "tune": lambda: tune_cases(d, args.quick),
             "logger": lambda: logger_cases(d, args.quick), "options": lambda: option_cases(d),
             "wire": lambda: wire_cases(args.quick)}[cat]()
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)
    print(f"\n{'category':<20}{'cases':>7}{'tracebacks':>12}{'silent wrong':>14}{'data loss':>11}")
    total = Tally()
    for cat in wanted:
        t = TALLY[cat]
        print(f"{TITLES[cat]:<20}{t.cases:>7}{t.tracebacks:>12}{t.wrong:>14}{t.lost:>11}")
        total.cases += t.cases
        total.tracebacks += t.tracebacks
        total.wrong += t.wrong
        total.lost += t.lost
    print(f"{'total':<20}{total.cases:>7}{total.tracebacks:>12}{total.wrong:>14}{total.lost:>11}"
          f"   ({time.monotonic() - t0:.0f} s)")
    return 1 if total.tracebacks or total.wrong or total.lost else 0


if __name__ == "__main__":
    sys.exit(main())
