"""`lnoc bench` on one example: the per-block cycles (LNOC_BLOCK_HOOK reading Timer1 on
the simulated chip) add up to the step's cycles, less the hooks' own cost."""
from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow

OUTSIDE_BLOCKS_MAX = 1500     # measured ~800: prologue, phase angle, copy-out, status, hooks


def test_bench_blocks_add_up_to_the_step(tmp_path, capsys):
    from host_tools.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "dc_motor", "--steps", "200", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "dc_motor" in table and "reference" in table
    r = json.loads(out.read_text())["results"][0]
    assert r["example"] == "dc_motor" and r["steps"] == 200 and r["period_cycles"] == 16000
    # learn: the estimates' update, a block of its own (every 2nd step: its mean is half its max)
    assert set(r["blocks"]) == {"reference", "differentiator", "law", "saturation", "aux", "learn"}
    blocks = sum(b["mean"] for b in r["blocks"].values())
    assert r["outside_blocks_mean"] == pytest.approx(r["step"]["mean"] - blocks, abs=0.2)
    assert 0 < r["outside_blocks_mean"] <= OUTSIDE_BLOCKS_MAX
    assert r["blocks"]["reference"]["mean"] < 1000          # a flash sine table, not sinf + cosf (~3,500 cycles)
    assert r["cpu_load"] == pytest.approx(r["step"]["mean"] / 16000, abs=1e-4)
    assert r["overrun_risk"] == (r["step"]["max"] > 16000)
    assert r["fits_uno"] and r["flash_bytes"] < 32256
