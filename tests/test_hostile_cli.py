"""Every subcommand, driven with hostile values in every option (issue 11): no traceback,
an exit code from the documented set (0 ok, 1 a check failed, 2 bad input, 3 a tool
failed), one line on stderr for an error, and no output file left half-written.

Hypothesis draws the command lines (fixed seed, no example database); the values are
chosen to fail fast, so the rare valid command line is cheap too (tiny runs)."""
import contextlib
import os
import io
import pathlib
import re

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from host_tools.cli import main

EXIT_CODES = {0, 1, 2, 3}
EXAMPLES = int(os.environ.get("LNOC_HOSTILE_EXAMPLES", "2000"))  # CI: 2,000
NUMBERS = ["nan", "inf", "-inf", "-1", "0", "1e300", "-1e300", "1e-300", "abc", "", "0x10", "1,5", " ", "1e12",
           "99999999999999999999", "-0", "0.005", "1e-9"]
INTS = ["0", "-1", "1.5", "abc", "", "99999999999", "65536", "70000", "1e3", "nan", "2"]
BENCH_STEPS = [x for x in INTS if x not in ("65536", "70000", "99999999999")]
WORDS = ["", " ", "..", "/", "\x00x", "é", "a" * 300, "-", "--", "con", "a b", "\\", "%s", "{}", "$(true)"]


def paths(tmp: pathlib.Path):
    """Hostile paths: missing, a directory, a file in a missing directory, /dev/null,
    unwritable, with spaces, a Latin-1 file, an empty file, a binary file."""
    return st.sampled_from([
        str(tmp / "missing.csv"), str(tmp), str(tmp / "no" / "such" / "dir" / "x.csv"), "/dev/null",
        "/proc/forbidden.csv", str(tmp / "with space.csv"), str(tmp / "latin1.csv"), str(tmp / "empty.csv"),
        str(tmp / "binary.bin"), "", "-", str(tmp / "dir.png" / ""), str(tmp / "out.png"), "/",
    ])


def models(tmp: pathlib.Path):
    return st.sampled_from([
        "example1", "dc_motor_pid", "", "nope", "/", "/etc/passwd", "x.py:", "a:b:c", "example1:", ":build",
        str(tmp), str(tmp / "syntax.py"), str(tmp / "raises.py"), str(tmp / "missing.py"), "os:getcwd",
        "lnoc_codegen.model:LnocModel", str(tmp / "latin1.csv"), "é", "example1\x00",
    ])


def sets():
    return st.lists(st.sampled_from([
        "law.T=0", "law.T=nan", "law.T=inf", "law.T=-1", "law.T=abc", "law.T='0.05'", "law=1", "aux.K1=[]",
        "aux.K1=[1e400]", "aux.K1=[nan]", "h=0", "h=1e300", "name=x y", "name=1", "saturation=-7", "x=1", "=", "",
        "aux.W1_0=[1, 2, 3]", "derivatives.1.C=0", "reference=1", "aux.scheme=nope", "aux.lam=1e-300",
        "aux.alpha=[1, -1]", "plant.x0=[nan, 0]", "aux.K1.0=True",
    ]), max_size=2).map(lambda xs: [a for x in xs for a in ("--set", x)])


def command_lines(tmp: pathlib.Path):
    p, m, n, i = paths(tmp), models(tmp), st.sampled_from(NUMBERS), st.sampled_from(INTS)
    word = st.sampled_from(WORDS)
    seeds = st.sampled_from([[], ["--seed", "-1"], ["--seed", "x"], ["--seed", "3"], ["--seed", "1e9"]])
    opt = lambda *xs: st.one_of(st.just([]), st.tuples(*xs).map(list))  # noqa: E731
    return st.one_of(
        st.tuples(st.just(["generate"]), m, seeds, sets(), opt(st.just("--out"), p),
                  opt(st.just("--real"), word)).map(_flat),
        st.tuples(st.just(["flops"]), m, seeds, sets()).map(_flat),
        st.tuples(st.just(["check"]), m, seeds, sets()).map(_flat),
        st.tuples(st.just(["sil", "--no-variants"]), m, sets(), st.tuples(st.just("--seconds"), n).map(list),
                  opt(st.just("--plot"), p)).map(_flat),
        st.tuples(st.just(["replay"]), m, st.tuples(st.just("--inputs"), p, st.just("--out"), p).map(list),
                  opt(st.just("--target"), st.sampled_from(["host-float", "avr", "", "python"]))).map(_flat),
        st.tuples(st.just(["build"]), m, st.tuples(st.just("--baud"), i).map(list),
                  opt(st.just("--telemetry-period-ms"), i), opt(st.just("--build-dir"), p)).map(_flat),
        st.tuples(st.just(["pil"]), m, st.tuples(st.just("--seconds"), n).map(list),
                  opt(st.just("--telemetry-period-ms"), i)).map(_flat),
        # bench's steps: INTS but the large valid counts (65,536 steps was a ~90 s simavr replay, 90 %
        # of this test's CPU); --steps 2 is the valid case drawn here
        st.tuples(st.just(["bench"]), m, st.tuples(st.just("--steps"), st.sampled_from(BENCH_STEPS)).map(list),
                  opt(st.just("--out"), p)).map(_flat),
        st.tuples(st.just(["soak"]), m, st.tuples(st.just("--hours"), n).map(list),
                  opt(st.just("--window-s"), n)).map(_flat),
        st.tuples(st.just(["log"]), st.sampled_from([["--port", "/dev/ttyNOPE"], ["--port", "socket://127.0.0.1:1"],
                                                      ["--port", ""], ["--port", "nope://x"], ["--replay"]]),
                  opt(p), st.just("--out"), p, opt(st.just("--seconds"), n), opt(st.just("--frames"), i),
                  opt(st.just("--schema"), p), opt(st.just("--baud"), i)).map(_flat),
        st.tuples(st.just(["report"]), st.lists(p, min_size=1, max_size=2), opt(st.just("--plot"), p),
                  opt(st.just("--T"), n), opt(st.just("--Q"), n), opt(st.just("--u-max"), n),
                  opt(st.just("--tick-period"), n), opt(st.just("--model"), m)).map(_flat),
        st.tuples(st.just(["export", "arduino"]), m, opt(st.just("--name"), word), opt(st.just("--version"), word),
                  st.just("--out"), p).map(_flat),
        # demo's valid runs take a real-time PIL: only invalid durations here
        st.tuples(st.just(["demo"]), st.just("--seconds"), st.sampled_from(["nan", "inf", "-1", "0", "abc", ""]),
                  opt(st.just("--example"), m),
                  opt(st.just("--telemetry-period-ms"), i)).map(_flat),
    )


def _flat(parts):
    out = []
    for p in parts:
        out.extend(p if isinstance(p, list) else [p])
    return [str(x) for x in out]


def make_fixtures(tmp: pathlib.Path) -> None:
    (tmp / "latin1.csv").write_bytes("t,theta\n0,caf\xe9\n".encode("latin-1"))
    (tmp / "empty.csv").write_text("")
    (tmp / "binary.bin").write_bytes(bytes(range(256)) * 4)
    (tmp / "syntax.py").write_text("def build(seed=0:\n")
    (tmp / "raises.py").write_text("def build(seed=0, **kw):\n    raise RuntimeError('boom')\n")


TRACEBACK = re.compile(r"Traceback \(most recent call last\)")


@pytest.mark.slow
def test_hostile_command_lines(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hostile")
    make_fixtures(tmp)
    snapshot = {p: p.read_bytes() for p in tmp.rglob("*") if p.is_file()}
    counts: dict[str, int] = {}

    @seed(20261215)
    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(command_lines(tmp))
    def check(argv):
        counts[argv[0]] = counts.get(argv[0], 0) + 1
        if os.environ.get("LNOC_HOSTILE_TRACE"):
            print(argv, flush=True)
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: usage error
                code = exc.code
        text = err.getvalue()
        assert code in EXIT_CODES, (argv, code, text[-2000:])
        assert not TRACEBACK.search(text), (argv, text[-3000:])
        if code == 2:
            assert "error" in text, (argv, text)
        # fixtures are inputs: no command may overwrite or truncate them
        for path, data in snapshot.items():
            assert path.read_bytes() == data, (argv, path)

    check()
    print("hostile command lines per subcommand:", dict(sorted(counts.items())), "total", sum(counts.values()))
    assert sum(counts.values()) >= EXAMPLES


@pytest.mark.parametrize("argv, field", [
    (["sweep", "dc_motor", "--seeds", "0-100000000"], "--seeds"),
    (["sweep", "dc_motor", "--draws", "100000000"], "--draws"),
    (["sweep", "dc_motor-study", "--seconds", "1e9"], "--seconds"),
    (["demo", "--draws", "100000"], "--draws"),
    (["bench", "--host", "--vs", "casadi"], "--vs"),
    (["bench", "--host", "--steps", "10"], "--steps"),
    (["bench", "example1", "--steps", "99999999999"], "--steps"),   # a 745 GiB allocation before
    (["generate", "--all", "--set", "law.T=0.5"], "--set"),
])
def test_this_sessions_options_refuse_hostile_values_in_one_line(argv, field, capsys):
    # each before anything runs (mutation caught: any of the bounds removed: a MemoryError, an
    # hour-long run or an option silently ignored)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"error: {field}" in err and "Fix:" in err
