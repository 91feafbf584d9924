"""Model files that cannot break the tools (issue 21): a model's output never reaches the JSON
on stdout, sys.exit in a model is an error naming the file, Ctrl-C ends a command in one line
with exit 130, names that C cannot take, a Q of the wrong shape and runs shorter than two
steps are refused in one line, a final window longer than the run is not reported as given;
and a full or read-only disk is one line naming the file, with no model directory left
half-written."""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from host_tools.cli import main
from user_models import FRICTION, MOTOR

LNOC = [sys.executable, "-m", "host_tools.cli"]


@pytest.fixture
def models(tmp_path):
    """The user's motor model (tests/user_models.py) and variants of it, in a directory of their own."""
    (tmp_path / "friction.py").write_text(FRICTION)

    def write(name, text=MOTOR, **replace):
        for old, new in replace.items():
            assert old in text, old
            text = text.replace(old, new)
        (tmp_path / name).write_text(text)
        return str(tmp_path / name)
    return write


NOISY = {"def build(": 'print("hello from the import")\n\n\ndef build(',
         "    args.update(overrides)": '    print("hello from build()")\n    import os, subprocess\n'
                                      '    os.write(1, b"raw bytes on fd 1\\n")\n'
                                      '    subprocess.run(["echo", "a child on fd 1"])\n    args.update(overrides)'}


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


# --- stdout is the JSON alone ----------------------------------------------------------------------
def test_a_model_that_prints_leaves_the_json_alone_in_a_real_process(models, tmp_path):
    """print(), a write to file descriptor 1 and a child process writing to it: all on stderr
    while --json is on (before, `lnoc generate --json` printed them into the JSON)."""
    ref = models("noisy.py", **NOISY)
    p = subprocess.run(LNOC + ["generate", ref, "--json", "--out", str(tmp_path / "g")], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["model"] == "my_motor"
    for words in ("hello from the import", "hello from build()", "raw bytes on fd 1", "a child on fd 1"):
        assert words in p.stderr and words not in p.stdout
    # without --json the model's output is the user's to see where it went
    p = subprocess.run(LNOC + ["generate", ref, "--out", str(tmp_path / "g")], capture_output=True, text=True,
                       timeout=300)
    assert "hello from build()" in p.stdout


@pytest.mark.parametrize("argv", [["flops"], ["check"], ["sil", "--seconds", "0.2", "--no-variants"],
                                  ["build", "--allow-overrun"]], ids=lambda a: a[0])
def test_a_model_that_prints_leaves_the_json_alone(argv, models, capsys, tmp_path, monkeypatch):
    # build: --allow-overrun, the user's motor's step and I/O do not fit its 1 ms (lnoc check's budget)
    monkeypatch.chdir(tmp_path)
    ref = models("noisy.py", **{k: v for k, v in NOISY.items() if "import os" not in v},
                 **{"    args.update(overrides)": '    print("hello from build()")\n    args.update(overrides)'})
    code = main([argv[0], ref, *argv[1:], "--json"])
    cap = capsys.readouterr()
    assert code in (0, 1), cap.err
    json.loads(cap.out)                                            # parses: nothing else on stdout
    assert "hello from build()" in cap.err and "hello" not in cap.out


# --- sys.exit, Ctrl-C ------------------------------------------------------------------------------
def test_sys_exit_in_a_model_is_an_error_naming_the_file(models, capsys, tmp_path):
    # before: exit 0 and no output at all
    for name, where, replace in (
            ("exits.py", "build() called sys.exit(0) at exits.py:", {"    args.update(overrides)": "    import sys\n    sys.exit(0)"}),
            ("exits_on_import.py", "importing it called sys.exit(3) at exits_on_import.py:",
             {"def build(": "import sys\nsys.exit(3)\n\n\ndef build("})):
        ref = models(name, **replace)
        assert main(["generate", ref, "--out", str(tmp_path / "g"), "--json"]) == 2
        cap = capsys.readouterr()
        assert cap.out == "" and where in cap.err and len(cap.err.strip().splitlines()) == 1, cap.err
    ref = models("scenario_exits.py", **{"def build(": "def scenario(model):\n    import sys\n    sys.exit(1)\n\n\ndef build("})
    assert main(["sil", ref, "--seconds", "0.2", "--no-variants"]) == 2
    assert "scenario(model) called sys.exit(1) at scenario_exits.py:" in one_error_line(capsys)


HANGS = {"    args.update(overrides)": "    import pathlib\n    pathlib.Path(__file__).with_suffix('.started').touch()\n"
                                      "    while True:\n        pass"}


def _interrupt_when_started(argv, marker: Path, cwd, timeout=60):
    """Run argv in its own process group, wait for the model to start, then Ctrl-C the group
    (as a terminal does): (exit code, stderr)."""
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                         start_new_session=True)
    try:
        deadline = time.monotonic() + timeout
        while not marker.exists():
            assert time.monotonic() < deadline and p.poll() is None, p.communicate()
            time.sleep(0.05)
        time.sleep(0.2)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    return p.returncode, err


def test_ctrl_c_ends_a_command_in_one_line_with_exit_130(models, tmp_path):
    # before: a KeyboardInterrupt traceback
    ref = models("hangs.py", **HANGS)
    code, err = _interrupt_when_started(LNOC + ["generate", ref, "--out", str(tmp_path / "g")],
                                        tmp_path / "hangs.started", tmp_path)
    assert code == 130 and err.strip() == "lnoc generate: interrupted (Ctrl-C)", err


@pytest.mark.slow
def test_ctrl_c_ends_a_sweep_in_one_line_with_exit_130(models, tmp_path):
    """The sweep's worker processes get the terminal's SIGINT too: they ignore it, the sweep
    stops its cluster (before: a traceback from every worker).  Port 8787 (distributed's
    default) is held meanwhile, as another cluster on the machine holds it: the one line stays
    one (before: distributed's "Port 8787 is already in use" warning above it)."""
    held = socket.socket()
    with contextlib.suppress(OSError):          # in use already: by another cluster, the same case
        held.bind(("127.0.0.1", 8787))
        held.listen()
    text = MOTOR.replace("def build(", "import multiprocessing\n\n\ndef build(")
    ref = models("hangs_on_workers.py", text=text, **{"    args.update(overrides)": (
        "    if multiprocessing.current_process().name != 'MainProcess':\n" + HANGS["    args.update(overrides)"]
        .replace("    ", "        ") + "\n    args.update(overrides)")})
    code, err = _interrupt_when_started(LNOC + ["sweep", ref, "--seconds", "0.2", "--workers", "1", "--no-progress",
                                                "--out", str(tmp_path / "s.csv")], tmp_path / "hangs_on_workers.started",
                                        tmp_path, timeout=120)
    held.close()
    assert code == 130 and err.strip() == "lnoc sweep: interrupted (Ctrl-C)", err


# --- what the generated C cannot take, and runs too short to measure -------------------------------
@pytest.mark.parametrize("replace, field, words", [
    ({'name="my_motor"': 'name="mötor"'}, "name", "has letters outside ASCII"),      # before: build's UnicodeDecodeError
    ({'name="my_motor"': 'name="int"'}, "name", "is a C or C++ keyword"),
    ({'output_name="theta"': 'output_name="thé"'}, "output_name", "has letters outside ASCII"),
    ({'output_name="theta"': 'output_name="double"'}, "output_name", "is a C or C++ keyword"),   # before: make failed, exit 3
    ({"LnocLaw(T=0.01, Q=1000": "LnocLaw(T=0.01, Q=[1, 2]"}, "law.Q", "has 2 weights for the plant's 1 output"),
    ({'LnocLaw(T=0.01, Q=1000, regularisation="floor")': "LnocLaw(T=0.01, Q=[1])"}, "law.Q",
     "the single-output law (3.13) takes one number"),                               # before: a TypeError in law.py
], ids=["non-ascii-name", "keyword-name", "non-ascii-output", "keyword-output", "Q-two", "Q-list"])
def test_names_and_weights_the_c_cannot_take_are_refused(replace, field, words, models, capsys, tmp_path):
    ref = models("bad.py", **replace)
    assert main(["generate", ref, "--out", str(tmp_path / "g")]) == 2
    err = one_error_line(capsys)
    assert f"error: {field}: " in err and words in err and "Fix:" in err
    assert not (tmp_path / "g").exists()                           # refused before anything is emitted


def test_a_run_shorter_than_two_steps_is_refused(models, capsys):
    ref = models("motor.py")
    # before: "1 steps ... within tolerance"
    assert main(["sil", ref, "--seconds", "0.0015"]) == 2
    assert "--seconds: 0.0015 s is shorter than two control periods (h = 0.001 s)" in one_error_line(capsys)
    assert main(["sweep", ref, "--seconds", "0.001", "--no-progress"]) == 2
    assert "shorter than two control periods" in one_error_line(capsys)
    bad = models("bad_scenario.py", **{"final_window=1.0)": "final_window=5.0)"})
    assert main(["sil", bad]) == 2
    assert "scenario.final_window: 5 s is longer than the run (4 s)" in one_error_line(capsys)


def test_a_final_window_longer_than_the_run_is_the_run(models, capsys):
    """The model's final window is 1 s; a 0.5 s run: the final-window measures are over the 0.5 s
    it had, and a warning says so (before: reported as "(1 s)")."""
    ref = models("motor.py")
    assert main(["sil", ref, "--seconds", "0.5", "--no-variants", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["tracking"]["final_window_seconds"] == pytest.approx(0.5)
    assert r["tracking"]["final_window_max_abs_error"] == r["tracking"]["max_abs_error"]
    assert any(f["what"] == "scenario.final_window" and "longer than the run (--seconds 0.5)" in f["message"]
               for f in r["design"]["findings"])
    assert main(["sil", ref, "--seconds", "0.5", "--no-variants"]) == 0
    out = capsys.readouterr().out
    assert "final-window max |e| (0.5 s)" in out and "WARNING: scenario.final_window" in out


# --- a full disk, a read-only one ------------------------------------------------------------------
def _can_mount_tmpfs() -> bool:
    if shutil.which("unshare") is None:
        return False
    p = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                        "mount -t tmpfs -o size=64k tmpfs /mnt && touch /mnt/x"], capture_output=True)
    return p.returncode == 0


needs_tmpfs = pytest.mark.skipif(not _can_mount_tmpfs(), reason="cannot mount a tmpfs in a user namespace here "
                                 "(unshare --user --map-root-user --mount)")


def in_small_disk(tmp_path, size: str, script: str, read_only: bool = False) -> subprocess.CompletedProcess:
    """`script` (sh) with $DISK a tmpfs of `size` (its own mount namespace: nothing outside sees
    it), read-only if asked; $LNOC runs lnoc."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = f"mount -t tmpfs -o size={size} tmpfs {disk}" + (f" && mount -o remount,ro {disk}" if read_only else "")
    lnoc = " ".join(LNOC)
    return subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c",
                           f"{mount} && DISK={disk} LNOC='{lnoc}' && {script}"], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1])))


@needs_tmpfs
def test_generate_all_on_a_full_disk_names_the_file_and_leaves_whole_directories(tmp_path):
    """200 KiB hold the first shipped models' directories, not all: the next one fails.
    Before: `error:: No space left on device. Fix: check ... permissions` and 11 half-written
    directories."""
    p = in_small_disk(tmp_path, "200k", '$LNOC generate --all --out $DISK/gen; echo "exit $?"; '
                      'for d in $DISK/gen/* $DISK/gen/.*; do [ -d "$d" ] && echo "dir $(basename $d) $(ls $d | wc -l)"; done')
    err = [ln for ln in p.stderr.splitlines() if ln.startswith("lnoc generate: error")]
    assert "exit 3" in p.stdout, (p.stdout, p.stderr)
    assert len(err) == 1 and ": no space left on its device. Fix: free space there, or write elsewhere" in err[0], err
    assert "/disk/gen/" in err[0] and "permissions" not in err[0] and "::" not in err[0]
    dirs = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("dir ") and ln.split()[1] not in (".", "..")]
    assert dirs and all(n == "4" for _, _, n in dirs), dirs          # each whole: .h, .c, .json, .interface.json
    assert not [d for _, d, _ in dirs if d.startswith(".")]          # no temporary left behind
    failed = err[0].split("/disk/gen/")[1].split("/")[0]
    assert failed not in [d for _, d, _ in dirs]                     # the model that did not fit: absent


@needs_tmpfs
def test_a_full_disk_under_the_logger_and_the_report(tmp_path):
    from host_tools.logger.sim_device import synthetic_frame
    from lnoc_codegen.telemetry import dc_motor_schema

    schema = dc_motor_schema()
    (tmp_path / "big.bin").write_bytes(b"".join(synthetic_frame(schema, k, 10 * k) for k in range(20000)))
    (tmp_path / "run.csv").write_text("t [s],seq [1],theta [rad],theta_d [rad]\n" +
                                      "".join(f"{k / 100},{k},0,0.5\n" for k in range(50)))
    p = in_small_disk(tmp_path, "64k", f'$LNOC log --replay {tmp_path}/big.bin --out $DISK/x.csv; echo "exit $?"; '
                      f'tail -c 1 $DISK/x.csv | od -c | head -1; '
                      f'$LNOC report {tmp_path}/run.csv --plot $DISK/x.png; echo "exit $?"')
    lines = p.stderr.strip().splitlines()
    assert p.stdout.count("exit 3") == 2, (p.stdout, p.stderr)
    assert lines[0].endswith("/disk/x.csv: no space left on its device. Fix: free space there, or write elsewhere")
    assert lines[1].startswith("lnoc report: error: ") and "/disk/x.png: no space left" in lines[1]
    assert "\\n" in p.stdout.splitlines()[1]                        # the CSV ends at a whole row
    assert len(lines) == 2 and "permissions" not in p.stderr


@needs_tmpfs
def test_a_read_only_disk_is_one_line_naming_the_file(models, tmp_path):
    ref = models("motor.py")
    p = in_small_disk(tmp_path, "64k", f'$LNOC generate {ref} --out $DISK/g; echo "exit $?"', read_only=True)
    assert "exit 3" in p.stdout
    err = p.stderr.strip()
    assert len(err.splitlines()) == 1 and "/disk/g" in err and "is on a read-only file system. Fix: write elsewhere" \
        in err, err


@pytest.mark.parametrize("target", ["host-double", "python"])
def test_a_nul_byte_in_a_replay_input_is_refused(target, tmp_path, capsys):
    """Before, the C pass read `0.2<NUL>5` as 0.2 (strtod stops at the NUL) with exit 0."""
    inputs = tmp_path / "in.csv"
    inputs.write_bytes(b"t,theta\n0.0,0.1\n0.001,0.2\x005\n0.002,0.3\n")
    assert main(["replay", "dc_motor", "--inputs", str(inputs), "--out", str(tmp_path / "out.csv"),
                 "--target", target]) == 2
    err = one_error_line(capsys)
    assert "--inputs: line 3 of" in err and ("NUL byte" in err or "not numeric" in err)
    assert not (tmp_path / "out.csv").exists()
