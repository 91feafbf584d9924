"""docs/tutorial.md runs as written: in an empty directory outside the repository, its
files are written where it shows them and each `$ command` prints what it shows
(`…` in a line matches anything; a line that is only `…` skips any number of lines)."""
import os
import pathlib
import re
import subprocess
import sys

import pytest

TUTORIAL = pathlib.Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"


def steps(text: str):
    """('file', name, text) and ('run', command, expected output) in document order."""
    for m in re.finditer(r"(<!-- file: (\S+) -->\n)?```(\w+)\n(.*?)```", text, re.S):
        name, lang, body = m.group(2), m.group(3), m.group(4)
        if name:
            yield "file", name, body
        elif lang == "console":
            chunks = re.split(r"^\$ ", body, flags=re.M)
            for chunk in chunks[1:]:
                command, _, output = chunk.partition("\n")
                yield "run", command, output.rstrip("\n")


def matches(expected: str, actual: str) -> bool:
    pattern = ""
    for line in expected.splitlines():
        line = line.rstrip()
        if line == "…":
            pattern += r"(?:[^\n]*\n)*?"
        else:
            pattern += re.escape(line).replace(re.escape("…"), r"[^\n]*") + r"\n"
    actual = "\n".join(ln.rstrip() for ln in actual.splitlines()) + "\n"
    return re.fullmatch(pattern, actual if expected else "\n") is not None or (not expected and not actual.strip())


# figures of wall time in a command's output (frames per second, seconds elapsed): the tutorial
# shows `…` for them, so that what it shows does not depend on the machine's load
WALL_TIME = [(re.compile(r"( *)\b\d+(?:\.\d+)?/s\b"), lambda m: (" " if m.group(1) else "") + "…/s"), (re.compile(r"\(\d+(?:\.\d+)? s wall\)"), "(… s wall)"),
             (re.compile(r"\bafter \d+(?:\.\d+)? s\b"), "after … s"),
             (re.compile(r"^(\s*status: .*?)\s+\d+(?:\.\d+)? s$", re.M), r"\1 … s")]


def mask_wall_time(text: str) -> str:
    for pattern, repl in WALL_TIME:
        text = pattern.sub(repl, text)
    return text


def test_the_tutorial_shows_no_figure_of_wall_time():
    """A fresh `make test` with both cores busy failed here once: 46.2/s printed against the
    46.3/s the tutorial showed.  Its console output shows `…` for every wall-time figure."""
    found = [(command, line) for kind, command, body in steps(TUTORIAL.read_text()) if kind == "run"
             for line in body.splitlines() if mask_wall_time(line) != line]
    assert found == []
    assert mask_wall_time("  status: 200 frames    46.3/s  dropped 0  garbage 1 B     4.3 s") == \
        "  status: 200 frames …/s  dropped 0  garbage 1 B … s"
    assert mask_wall_time("theta [rad/s] after 4 s of 2 s of PIL") == "theta [rad/s] after … s of 2 s of PIL"
    assert mask_wall_time("200 frames (46.3/s) -> run.csv") == "200 frames (…/s) -> run.csv"


def test_the_matcher():
    assert matches("a\n…\nc …", "a\nb\nb\nc 12")
    assert not matches("a\nc", "a\nb\nc")
    assert not matches("a 1.0", "a 1.5")


@pytest.mark.slow
def test_tutorial_commands_print_what_it_shows(tmp_path):
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}", PYTHONUNBUFFERED="1")
    found = list(steps(TUTORIAL.read_text()))
    assert sum(kind == "run" for kind, *_ in found) >= 10
    for kind, what, body in found:
        if kind == "file":
            (tmp_path / what).write_text(body)
            continue
        p = subprocess.run(what, shell=True, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=600)
        assert p.returncode == 0, (what, p.stdout[-3000:])
        assert matches(body, p.stdout), f"`{what}` printed:\n{p.stdout}\n--- the tutorial shows:\n{body}"
