"""A generator that scales (issue 23 item 6): the models of any size (lnoc_codegen.scaling), one
lowering per program, the learning updates' sums kept out of sympy's CSE without changing the
code, and `lnoc bench --generator` (a benchmark: it prints times, no test here compares one)."""
from __future__ import annotations

import subprocess
import sys

import pytest
import sympy as sp

from lnoc_codegen import api, lower
from lnoc_codegen.compose import compose
from lnoc_codegen.examples import load
from lnoc_codegen.scaling import chain

from host_tools import genbench


def test_the_chain_is_issue_23s_model():
    m = chain(n=4)
    x1, x2, x3, x4 = m.plant.states
    u = m.plant.inputs[0]
    xdot = [sp.expand(f + sum(g * u for g in row)) for f, row in zip(m.plant.f, m.plant.g)]
    assert xdot == [x2, -x1 - x2 + x3 + u, -x3 + x1, -x4 + x1]
    assert [sp.expand(f + sum(g * u for g in row)) for f, row in zip(chain(n=2).plant.f, chain(n=2).plant.g)] \
        == [m.plant.states[1], -x1 - x2 + u]
    program = compose(m)
    assert len(program.estimates()) == 4 * 4 + 4      # every element of Wf^ (n x n) and Wg^ (n x 1)
    by_ref = load("lnoc_codegen.scaling:chain4")
    assert by_ref.name == "chain4" and by_ref.plant.f == m.plant.f
    assert load("lnoc_codegen.scaling:network10").aux.wo_0.__len__() == 10
    with pytest.raises(ValueError, match="n = 1"):
        chain(n=1)


def test_a_program_is_lowered_once_and_again_after_it_changes():
    program = compose(load("linear"))
    first = lower.lowered(program)
    assert lower.lowered(program) is first                       # the budget, the counts and the C share it
    assert lower.lowered(program, cse=False) is not first
    law = program.block("law")
    sym, expr = law.assigns[-1]
    law.assigns[-1] = (sym, expr + 1)                             # a program changed after it was lowered
    again = lower.lowered(program)
    assert again is not first
    assert [str(ln.expr) for ln in again[1].lines] != [str(ln.expr) for ln in first[1].lines]


@pytest.mark.parametrize("ref", ["linear", "vessel", "example1", "ch4_sim", "lnoc_codegen.scaling:chain5"])
def test_the_learning_updates_kept_out_of_cse_give_the_same_code(ref, monkeypatch):
    """_wrap_increments only spares sympy work: the lowered lines are those of sympy's CSE over the
    whole block (mutation caught: wrapping every sum x + ... changes ch4_sim's)."""
    program = compose(load(ref))
    fast = [(ln.target, ln.kind, ln.expr) for b in lower.lower(program) for ln in b.lines]
    monkeypatch.setattr(lower, "_wrap_increments", lambda exprs, states: exprs)
    plain = [(ln.target, ln.kind, ln.expr) for b in lower.lower(program) for ln in b.lines]
    assert [(t, k, sp.srepr(e)) for t, k, e in fast] == [(t, k, sp.srepr(e)) for t, k, e in plain]


def test_generate_once_reports_the_command_and_its_flops(tmp_path):
    r = genbench.generate_once("lnoc_codegen.scaling:chain2", tmp_path / "gen")
    assert r["flops"] == api.flops(chain(n=2))["total"]
    assert r["wall_s"] > 0 and r["cpu_s"] > 0 and r["peak_rss_mib"] > 10


def test_bench_generator_refuses_options_of_the_chip_bench():
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "bench", "--generator", "--steps", "3"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--steps" in lines[0] and "--generator" in lines[0]
