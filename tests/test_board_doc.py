"""docs/board.md, the first hour, run as written (issue 24): its model block saved as tank.py in an
empty directory, then every ```sh block, in order, as one bash script (set -euo pipefail), with the
project's `lnoc` first on PATH.  Exit codes and files are checked; no figure that depends on wall
time is compared."""
import json
import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "board.md"
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)


def blocks(kind: str) -> list[str]:
    return [body for k, body in FENCE.findall(DOC.read_text()) if k == kind]


def test_the_doc_has_one_model_and_its_commands():
    assert len(blocks("python")) == 1 and "def build(" in blocks("python")[0]
    script = "".join(blocks("sh"))
    for command in ("lnoc check", "lnoc sil", "lnoc board", "lnoc flash", "lnoc log", "lnoc tune", "lnoc report"):
        assert command in script, command


@pytest.mark.slow
def test_every_command_of_the_first_hour_runs(tmp_path):
    (tmp_path / "tank.py").write_text(blocks("python")[0])
    script = "set -euo pipefail\n" + "".join(blocks("sh"))
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               PYTHONUNBUFFERED="1")
    p = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, (p.stdout[-3000:], p.stderr[-3000:])
    assert "verified by avrdude" in p.stdout and "(through the running lnoc log)" in p.stdout
    assert "lnoc board: stopped (SIGTERM)" in p.stderr
    assert (tmp_path / "run.png").stat().st_size > 10_000 and not (tmp_path / "uno0").exists()
    r = subprocess.run([sys.executable, "-m", "host_tools.cli", "report", str(tmp_path / "run.csv"), "--json"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    result = json.loads(r.stdout)
    s, m = result["settings"], result["runs"][0]["measures"]
    assert s["source"] == f"schema {tmp_path / 'run.schema.json'}" and (s["T"], s["Q"], s["u_max"]) == (0.5, 1.0, 12.0)
    assert [v["revision"] for v in m["revisions"]] == [0, 1] and m["log_dropped_frames"] == 0
