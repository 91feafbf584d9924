"""The CasADi anchor of `lnoc bench --vs casadi` (host_tools/pil/casadi_anchor.py).

Host (fast): the StepProgram translated to a CasADi SX function, CasADi's C compiled with gcc in
double, equals the Python reference (pyref, double) within 1e-9 of each signal's peak over 300
recorded closed-loop steps: dc_motor and example1 (phase tables: sin/cos passed in), dc_motor_nn
(a LayerBlock, unrolled) and vanderpol (stored states that are never updated: `p`).  A model the
anchor cannot express is refused with a ModelError naming the block.

simavr (slow): `lnoc bench --vs casadi dc_motor` on 200 steps: the anchor's float outputs equal
the generated step's within the equivalence's float tolerance, and both were timed.
"""
from __future__ import annotations

import dataclasses
import json

import pytest
import sympy as sp

from host_tools.pil import casadi_anchor
from host_tools.sil.equivalence import as_float32
from host_tools.sil.run import max_rel_error, replay, run_closed_loop
from lnoc_codegen.errors import ModelError

STEPS = 300
DOUBLE_RTOL = 1e-9           # the C-double-vs-reference bound of tests/test_equivalence.py
# The anchor's call against the generated step's, both on the chip: the same ~35 FLOPs of float
# arithmetic (dc_motor: 30-500 cycles each, the bulk of the ~6,700-cycle step), so neither can be
# 3x cheaper than the other; 5x above would mean the harness times something else (the UART).
RATIO_BOUNDS = (0.3, 5.0)


def _recorded(gen_cache, name: str):
    model, gen = gen_cache(name)
    traj = run_closed_loop(model, STEPS * float(model.h), gen=gen, controller="py")
    return model, gen, as_float32(traj.inputs[:STEPS])


@pytest.mark.parametrize("name", ["dc_motor", "example1", "dc_motor_nn", "vanderpol"])
def test_translation_equals_pyref_in_double(name, gen_cache, tmp_path):
    model, gen, inputs = _recorded(gen_cache, name)
    anchor = casadi_anchor.translate(gen.program)
    outs, states = casadi_anchor.HostAnchor(anchor, tmp_path).run(inputs)
    ref_o, ref_s = replay(gen, inputs, "py")
    assert len(inputs) == STEPS and set(outs) == set(ref_o)
    err, worst = max_rel_error(outs, ref_o)
    assert err <= DOUBLE_RTOL, (worst, err)
    assert set(states) <= set(ref_s)                         # every state the anchor carries, by name
    x_err, x_worst = max_rel_error(states, {n: ref_s[n] for n in states})
    assert x_err <= DOUBLE_RTOL, (x_worst, x_err)
    assert max(abs(v).max() for v in outs.values()) > 0      # the run did something


def test_what_the_harness_passes(gen_cache):
    """dc_motor's reference reads its phase's table: the anchor takes sin and cos as inputs;
    dc_motor_nn's exact phase reads split tables: sin and cos too; vanderpol's p holds its constant states."""
    names = {n: casadi_anchor.translate(gen_cache(n)[1].program) for n in ("dc_motor", "dc_motor_nn", "vanderpol")}
    assert names["dc_motor"].inputs == ["theta", "sin_phase0", "cos_phase0"]
    assert names["dc_motor_nn"].inputs == ["theta", "sin_phase0", "cos_phase0"]   # its split tables (ir.SPLIT_DOC)
    assert len(names["dc_motor_nn"].states) == 4 + 2 * 10     # 4 scalars, two learnt arrays of 10 neurons
    assert names["vanderpol"].held and names["dc_motor"].held == []


def test_an_operation_casadi_lacks_is_refused(gen_cache):
    program = gen_cache("dc_motor")[1].program
    law = program.block("law")
    sym, expr = law.assigns[0]
    bad = dataclasses.replace(law, assigns=[(sym, sp.gamma(expr))] + law.assigns[1:])
    program = dataclasses.replace(program, blocks=[bad if b is law else b for b in program.blocks])
    with pytest.raises(ModelError, match=r"^law block: gamma .* has no CasADi counterpart"):
        casadi_anchor.translate(program)


def test_too_many_inputs_for_a_replay_request_is_refused(gen_cache):
    anchor = casadi_anchor.translate(gen_cache("dc_motor")[1].program)
    wide = dataclasses.replace(anchor, inputs=[f"in{i}" for i in range(15)])
    with pytest.raises(ModelError, match=r"^inputs: the anchor takes 15 values a step"):
        casadi_anchor.build_avr(wide)


@pytest.mark.slow
def test_bench_vs_casadi_on_the_chip(tmp_path, capsys, monkeypatch):
    from host_tools.cli import main
    from host_tools.pil import build

    monkeypatch.setattr(build, "DEFAULT_BUILD", tmp_path / "build")
    out = tmp_path / "bench.json"
    assert main(["bench", "dc_motor", "--vs", "casadi", "--steps", "200", "--out", str(out)]) == 0
    assert "CasADi/lnoc" in capsys.readouterr().out
    c = json.loads(out.read_text())["results"][0]["casadi"]
    assert c["steps"] == 200 and c["harness_passes"] == ["sin_phase0", "cos_phase0"]
    assert c["tolerance"] >= 1e-3
    assert c["max_output_rel_diff"] <= c["tolerance"], c
    assert c["max_state_rel_diff"] <= 1e-4, c              # measured ~8e-7: the same float arithmetic
    lnoc, cas = c["lnoc_step_no_hooks"]["mean"], c["casadi_step"]["mean"]
    assert 1000 < lnoc < 16000                              # within one 1 ms period at 16 MHz
    assert RATIO_BOUNDS[0] * lnoc <= cas <= RATIO_BOUNDS[1] * lnoc, c
    assert c["casadi_step"]["min"] > 0 and c["casadi_flash_bytes"] > 1000


def test_a_named_model_the_anchor_cannot_hold_is_refused_before_a_build(capsys, tmp_path):
    """ch4_sim's 256 neurons unroll to 514 states: `lnoc bench --vs casadi ch4_sim` exits 2
    naming the field, before any firmware is built."""
    from host_tools.cli import main

    out = tmp_path / "bench.json"
    assert main(["bench", "ch4_sim", "--vs", "casadi", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "error: states: 514 states and 11 outputs" in err and "Fix: bench this model without --vs casadi" in err
    assert not out.exists()
