"""docs/families.md runs as written, like the tutorial (tests/test_tutorial.py): in an empty
directory outside the repository its model files are written and each `$ command` (lnoc check,
build and sil of the sliding-mode, state-feedback and model-free models, and the refusals)
prints what it shows."""
import os
import pathlib
import subprocess
import sys

import pytest

from test_tutorial import matches, steps

FAMILIES = pathlib.Path(__file__).resolve().parents[1] / "docs" / "families.md"


def test_every_family_has_a_model_with_an_io_map():
    found = list(steps(FAMILIES.read_text()))
    files = {name: body for kind, name, body in found if kind == "file"}
    for name, aux in (("heater.py", "SlidingModeAux("), ("cart.py", "StateAux("), ("fan.py", "SigmoidNetworkAux(")):
        assert aux in files[name] and "io=IO" in files[name] and "IoMap(" in files[name], name
        for command in ("check", "build", "sil"):
            assert any(kind == "run" and what == f"lnoc {command} {name}" for kind, what, _ in found), (command, name)


@pytest.mark.slow
def test_families_commands_print_what_it_shows(tmp_path):
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}", PYTHONUNBUFFERED="1")
    env.pop("LNOC_BUILD_DIR", None)
    found = list(steps(FAMILIES.read_text()))
    assert sum(kind == "run" for kind, *_ in found) >= 11
    for kind, what, body in found:
        if kind == "file":
            (tmp_path / what).write_text(body)
            continue
        p = subprocess.run(what, shell=True, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, timeout=600)
        assert p.returncode == 0, (what, p.stdout[-3000:])
        assert matches(body, p.stdout), f"`{what}` printed:\n{p.stdout}\n--- docs/families.md shows:\n{body}"
