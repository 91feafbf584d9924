"""The generation-time cycle estimate (lnoc_codegen.budget) and the per-kind operation
counts it rests on (flops.count_program(...)["ops"]): exact counts on a hand-built
program, the budget warning, and the estimate against `lnoc bench` in simavr."""
from __future__ import annotations

import json
import pathlib
import shutil
import subprocess
import sys

import pytest
import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.budget import CALL_CYCLES, OP_CYCLES, budget_findings, estimate_cycles
from lnoc_codegen.compose import compose
from lnoc_codegen.examples import NAMES, load
from lnoc_codegen.flops import count, count_program

TOLERANCE = 0.25  # |estimate / measured - 1| per example
BENCH_STEPS = 200

a, b, c, d, e, f, g, x, s = sp.symbols("a b c d e f g x s", real=True)


def _tiny_program() -> ir.StepProgram:
    """law: y = (a + b + c + d) e f / g (3 additions, 2 multiplications, 1 division) and
    v = sin(a) if a > 0 else a (1 comparison, 1 sin); network: a loop of 5 over a flash
    table w, sigma = 1 / (1 + exp(-w x)), F = sum wo sigma, wo+ = wo - 0.1 sigma s."""
    y, v, F = sp.symbols("y v F_nn", real=True)
    law = ir.Block("law", "hand-built")
    law.assign(y, (a + b + c + d) * e * f / g)
    law.assign(v, sp.Piecewise((sp.sin(a), a > 0), (a, True)))
    w, wo, sig = sp.symbols("w wo sigma", real=True)
    net = ir.LayerBlock("network", "hand-built loop", count=5)
    net.tables = {"w": (w, [0.1, 0.2, 0.3, 0.4, 0.5])}
    net.sigma = sig
    net.body = 1 / (1 + sp.exp(-w * x))
    net.arrays = [ir.LayerArray("wo", wo, [0.0] * 5)]
    net.sums = [(F, wo * sig)]
    net.array_updates = [("wo", wo - sp.Float(0.1) * sig * s)]
    inputs = [ir.Signal(n.name, n) for n in (a, b, c, d, e, f, g, x, s)]
    return ir.StepProgram("tiny", 0.001, inputs, [ir.Signal("y", y), ir.Signal("v", v)], [], [], [law, net],
                          sp.Symbol("k", real=True))


def test_count_by_kind_of_one_expression():
    k = count((a + b + c + d) * e * f / g)
    assert (k.add, k.mul, k.div, k.comparisons, dict(k.functions)) == (3, 2, 1, 0, {})
    assert k.flops == 6
    assert k.ops() == {"add": 3, "mul": 2, "div": 1, "cmp": 0, "calls": {}, "scaled": 0}
    k = count(1 / (x * x) - a)  # 1/(x*x): one multiplication, one division
    assert (k.add, k.mul, k.div) == (1, 1, 1)
    k = count(sp.Piecewise((sp.sin(a) * b, a > 0), (a, True)))
    assert k.ops() == {"add": 0, "mul": 1, "div": 0, "cmp": 1, "calls": {"sin": 1}, "scaled": 0}
    k = count(-4 * a * b + 3 * a)  # -4 a b: two multiplications, one of them by 2^2 (an exponent add)
    assert (k.mul, k.pow2, k.add) == (3, 1, 1)


def test_count_program_ops_per_block_and_per_loop_trip():
    counts = count_program(_tiny_program())
    assert counts["ops"]["law"] == {"add": 3, "mul": 2, "div": 1, "cmp": 1, "calls": {"sin": 1}, "scaled": 0}
    # per iteration: forward w*x, 1 + exp, 1/(...), wo*sigma and its accumulation; learning 0.1*sigma*s, wo - ...
    net = counts["ops"]["network"]
    assert net == {"add": 3 * 5, "mul": 4 * 5, "div": 1 * 5, "cmp": 0, "calls": {"exp": 5}, "scaled": 0,
                   "iterations": 5, "table_reads": 5,
                   "learning": {"add": 5, "mul": 10, "div": 0, "cmp": 0, "calls": {}, "scaled": 0}}
    # the FLOP totals are the per-kind sums
    assert counts["blocks"] == {"law": 6, "network": 40} and counts["total"] == 46
    assert counts["functions"] == {"exp": 5, "sin": 1} and counts["comparisons"] == 1


def test_ops_agree_with_the_flop_totals_on_every_example():
    for name in NAMES:
        counts = count_program(compose(load(name)))
        assert set(counts["ops"]) == set(counts["blocks"])
        for block, ops in counts["ops"].items():
            assert ops["add"] + ops["mul"] + ops["div"] == counts["blocks"][block], (name, block)
        assert sum(o["cmp"] for o in counts["ops"].values()) == counts["comparisons"]
        calls = {}
        for o in counts["ops"].values():
            for fn, n in o["calls"].items():
                calls[fn] = calls.get(fn, 0) + n
        assert calls == counts["functions"], name


def test_estimate_prices_the_operations_at_the_measured_costs():
    p = _tiny_program()
    est = estimate_cycles(p)
    law = est["detail"]["law"]
    assert law["ops"] == 3 * OP_CYCLES["add"] + 2 * OP_CYCLES["mul"] + OP_CYCLES["div"] + OP_CYCLES["cmp"]
    assert law["calls"] == CALL_CYCLES["sin"]
    assert est["detail"]["network"]["calls"] == 5 * CALL_CYCLES["exp"]
    assert 0 < est["detail"]["network"]["learning"] < est["blocks"]["network"]
    assert est["step"] == sum(est["blocks"].values()) + est["overhead"]
    assert est["period_cycles"] == 16000 and est["load"] == pytest.approx(est["step"] / 16000)
    assert est["costliest"] == "network"
    assert estimate_cycles(p, count_program(p)) == est


def test_budget_warns_when_the_step_exceeds_80_percent_of_the_period():
    program = compose(load("dc_motor_nn", h=0.0005))
    est = estimate_cycles(program)
    assert est["period_cycles"] == 8000 and est["step"] > 0.8 * 8000
    found = budget_findings(program)
    assert len(found) == 1
    w = found[0]
    assert w.level == "warning" and w.what
    assert est["costliest"] == "network" and "network" in w.message
    assert f"{est['step']:,}" in w.message and "8,000" in w.message
    # the same model at a period it fits in, and a light example at 1 kHz: no warning
    assert budget_findings(compose(load("dc_motor_nn", h=0.02))) == []
    assert budget_findings(compose(load("dc_motor"))) == []
    # the threshold is the caller's
    light = compose(load("dc_motor"))
    assert budget_findings(light, fraction=0.1)[0].level == "warning"


def _lnoc() -> str | None:
    beside = pathlib.Path(sys.executable).with_name("lnoc")
    if beside.exists():
        return str(beside)
    return shutil.which("lnoc")


# models whose step branches (a Piecewise) where the bench takes the cheap branch: the estimate
# (the costlier branch) bounds the measurement from above, by at most this factor: dc_motor_nn's
# sigmoid costs 2 operations on its linear piece (every step of this reference) and an expf and a
# division on the estimate's path (measured 2.25x)
WORST_PATH = {"dc_motor_nn": 2.5}


@pytest.mark.slow
def test_estimate_within_25_percent_of_the_bench(tmp_path, capsys):
    lnoc = _lnoc()
    if lnoc is None or shutil.which("avr-gcc") is None:
        pytest.skip("needs the lnoc script and avr-gcc/simavr")
    out = tmp_path / "bench.json"
    proc = subprocess.run([lnoc, "bench", *NAMES, "--json", "--steps", str(BENCH_STEPS), "--out", str(out)],
                          capture_output=True, text=True, timeout=1800)
    doc = json.loads(out.read_text())
    measured = {r["example"]: r for r in doc["results"]}
    # a step longer than its period (vessel, dc_motor_nn at 1 kHz) is the chip failing the model: exit 3,
    # one line naming each
    over = [n for n, r in measured.items() if r["step"]["max"] > r["period_cycles"]]
    assert proc.returncode == (3 if over else 0), proc.stderr[-3000:]
    if over:
        line = [ln for ln in proc.stderr.splitlines() if ln.startswith("lnoc bench: a step overran")]
        assert len(line) == 1 and all(f"{n} " in line[0] for n in over), proc.stderr[-3000:]
    not_fit = {r["example"] for r in doc["does_not_fit"]}
    assert set(measured) | not_fit == set(NAMES) and measured
    rows, bad = [], []
    for name, r in measured.items():
        est = estimate_cycles(compose(load(name)))
        m = r["step"]["mean"]
        # the mean step: a gated block (dc_motor's learning, every 2nd step) on its share of the steps
        err = est["step_mean"] / m - 1.0
        rows.append(f"{name:<14}{est['step_mean']:>10,}{m:>12,.0f}{100 * err:>+9.1f} %   {est['costliest']}")
        if name in WORST_PATH:
            # the estimate counts the costlier branch of a Piecewise (lnoc_codegen/flops.py): the
            # network's sigmoid takes 1/2 + x/4 below |x| = 2^-7, the cubic below 1/32, expf beyond,
            # and on this reference every step takes the linear piece -- the estimate is an upper
            # bound here, not a prediction
            if not (m <= est["step_mean"] <= WORST_PATH[name] * m):
                bad.append(f"{name}: estimate {est['step_mean']} is not an upper bound within {WORST_PATH[name]}x of {m}")
        elif abs(err) > TOLERANCE:
            bad.append(f"{name}: estimate {est['step_mean']} vs measured {m} ({100 * err:+.1f} %)")
    table = "\n".join([f"{'example':<14}{'estimate':>10}{'measured':>12}{'error':>11}   costliest block", *rows])
    with capsys.disabled():
        print(f"\ncycles per step, estimate vs `lnoc bench` mean over {BENCH_STEPS} steps "
              f"(not measured: {', '.join(sorted(not_fit)) or 'none'})\n{table}")
    assert not bad, "\n".join(bad)
