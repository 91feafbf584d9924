"""A generator that scales (issue 23 item 6): the models of any size (lnoc_codegen.scaling), one
lowering per program, the learning updates' sums kept out of sympy's CSE without changing the
code, and `lnoc bench --generator` (a benchmark: it prints times, no test here compares one)."""
from __future__ import annotations

import os
import subprocess
import sys

import jinja2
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


# -- the large-block path (lower.LARGE_BLOCK_DOC) -------------------------------------------

def _block_exprs(block):
    return [e for _, e in block.assigns] + [e for _, e in block.updates]


@pytest.fixture(scope="module")
def chain10():
    return compose(chain(n=10))


def test_a_block_is_large_above_the_threshold_and_no_shipped_block_is(chain10):
    """chain10's auxiliary block (404 distinct subexpressions) is the first chain block above
    LARGE_BLOCK; the largest shipped block (puma_repetitive's network, 301) stays below,
    so their C is sympy's (the golden examples: test_codegen)."""
    sizes = {b.name: lower.dag_size(_block_exprs(b)) for b in chain10.blocks}
    assert sizes["aux"] > lower.LARGE_BLOCK >= sizes["law"]
    assert [lb.name for lb in lower.lowered(chain10) if lb.large] == ["aux"]
    puma = compose(load("puma_repetitive"))
    assert max(lower.dag_size(_block_exprs(b)) for b in puma.blocks) == 301 <= lower.LARGE_BLOCK


@pytest.mark.parametrize("ref", ["chain10", "vessel", "example1", "dc_motor", "ch4_sim", "jaco2_circle"])
def test_linear_cse_gives_back_every_expression_and_each_temporary_is_shared(ref, chain10):
    """The temporaries substituted back (last first) give the block's expressions themselves,
    and each temporary is read at least twice (mutations caught: a product's sign dropped, a
    temporary made of a subexpression used once)."""
    program = chain10 if ref == "chain10" else compose(load(ref))
    for block in program.blocks:
        exprs = _block_exprs(block)
        if not exprs:
            continue
        found, reduced = lower.linear_cse(exprs, sp.numbered_symbols("cse_t", real=True))
        uses = {sym: 0 for sym, _ in found}
        for e in list(reduced) + [e for _, e in found]:
            for node in sp.preorder_traversal(e):
                if node in uses:
                    uses[node] += 1
        assert all(n >= 2 for n in uses.values()), (ref, block.name, [s for s, n in uses.items() if n < 2])
        back = dict(found)
        for sym, _ in reversed(found):
            reduced = [e.xreplace({sym: back[sym]}) for e in reduced]
            back = {s: e.xreplace({sym: back[sym]}) for s, e in back.items()}
        assert reduced == exprs, (ref, block.name)


def test_linear_cse_shares_as_much_as_sympys_cse_on_the_chain(monkeypatch):
    """The FLOPs of the 10- and 20-state chains lowered by linear_cse equal those of sympy's CSE
    (769 and 2,719: the same products shared; mutation caught: without the pairs of factors the
    later passes share them otherwise, 768 and 2,717, share_scaled_factors then taking seconds)."""
    ours = {n: api.flops(chain(n=n))["total"] for n in (10, 20)}
    monkeypatch.setattr(lower, "LARGE_BLOCK", 10**9)
    theirs = {n: api.flops(chain(n=n))["total"] for n in (10, 20)}
    assert ours == theirs == {10: 769, 20: 2719}


def test_linear_cse_names_temporaries_the_block_does_not_read_and_in_walk_order():
    x, y, z, t0 = sp.symbols("x y z t0", real=True)
    exprs = [3.0 * x * y + t0, 3.0 * x * y * z, sp.sin(z + x) * (z + x)]
    found, reduced = lower.linear_cse(exprs, sp.numbered_symbols("t", real=True))
    assert [str(s) for s, _ in found] == ["t1", "t2"]          # t0 is the block's own symbol
    assert found[0][1] == 3.0 * x * y and found[1][1] == x + z
    assert reduced == [sp.Symbol("t1", real=True) + t0, sp.Symbol("t1", real=True) * z,
                       sp.sin(sp.Symbol("t2", real=True)) * sp.Symbol("t2", real=True)]


def test_a_large_block_prints_in_sympys_internal_order(chain10):
    """print_plain gives what sympy's printer gives with order="none" (the lines of chain10,
    1,500 seeded sums and products, and 600 seeded nested sums, products, powers and functions
    of them, with negative floats below the smallest double; mutations caught: 1.0 x printed as
    x, the sign of -3.8e-445 taken from its double's comparison, a sum inside a product not
    parenthesized)."""
    import random

    from lnoc_codegen.backends.c.printer import LnocCPrinter

    names = {i.symbol: f"in->{i.name}" for i in chain10.inputs} | {s.symbol: f"state->{s.name}" for s in chain10.states}
    printer = LnocCPrinter(names, order="none")
    exprs = [ln.expr for lb in lower.lowered(chain10) for ln in lb.lines]
    rng = random.Random(11)
    syms = list(sp.symbols("a b x1 x10 W_0_1 aux_t3", real=True))
    nums = [sp.S.One, sp.S.NegativeOne, sp.Integer(2), sp.Integer(-3), sp.Float(0.03), sp.Float(-0.5), sp.Float(-2.0),
            sp.Float(1.0), sp.Float(-1.0), sp.Float(0.25), sp.Rational(1, 3), sp.Float(-1024.0)]
    for _ in range(1500):
        terms = [sp.Mul(*rng.sample(syms, rng.randint(0, 3)), rng.choice(nums)) for _ in range(rng.randint(1, 4))]
        exprs.append(sp.Add(*terms))
    nums += [sp.Float("-3.8e-445"), sp.Float("2e-400"), sp.Rational(-2, 5), sp.Float(4.0), sp.Integer(0)]

    def nested(depth):
        kind = rng.random()
        if depth == 0 or kind < 0.25:
            return rng.choice(syms) if rng.random() < 0.7 else rng.choice(nums)
        if kind < 0.5:
            return sp.Add(*[nested(depth - 1) for _ in range(rng.randint(2, 4))])
        if kind < 0.8:
            return sp.Mul(*[nested(depth - 1) for _ in range(rng.randint(2, 4))])
        if kind < 0.9:
            return sp.Pow(nested(depth - 1), rng.choice([2, 3, -1, sp.S.Half]))
        return rng.choice([sp.sin, sp.exp, sp.tanh])(nested(depth - 1))
    a, b = syms[:2]
    exprs += [sp.Float("-3.8e-445") * a * (b + 2), -2 * a * (a + b) ** 2, 4.0 * a * sp.sin(b) * (1 - b)]
    for _ in range(600):
        e = nested(3)
        if e.is_finite is not False and not e.has(sp.zoo, sp.nan):
            exprs.append(e)
    assert [printer.print_plain(e) for e in exprs] == [printer._print(e) for e in exprs]
    with pytest.raises(ValueError, match="order='none'"):
        LnocCPrinter(names).print_plain(exprs[0])


@pytest.mark.parametrize("ref", ["lnoc_codegen.scaling:chain10", "vessel", "dc_motor", "ch4_sim"])
def test_the_large_block_path_equals_the_python_reference(ref, tmp_path, monkeypatch):
    """Every block lowered by linear_cse and printed in sympy's internal order (LARGE_BLOCK = 0;
    chain10 as it is): the C double build within 1e-9 of each signal's peak of the Python
    reference over a 0.3 s closed loop (mutation caught: a temporary's product built without
    its coefficient)."""
    from host_tools.sil.build import generate
    from host_tools.sil.run import max_rel_error, replay, run_closed_loop

    if ref != "lnoc_codegen.scaling:chain10":
        monkeypatch.setattr(lower, "LARGE_BLOCK", 0)
    model = load(ref)
    gen = generate(model, tmp_path / "gen")
    assert any(lb.large for lb in lower.lowered(gen.program))
    traj = run_closed_loop(model, 0.3, gen=gen)
    ref_o, ref_s = replay(gen, traj.inputs, "py")
    dbl_o, dbl_s = replay(gen, traj.inputs, "double")
    err, which = max_rel_error({**dbl_o, **dbl_s}, {**ref_o, **ref_s})
    assert err <= 1e-9, (err, which)


# -- the other fast paths: each gives what the general path gives ------------------------------

def test_factor_common_returns_a_sum_without_shared_factors_as_the_general_path_builds_it():
    """factor_common hands back a sum that shares no factor as it is only when building it again
    would give it: a power of 2..4 is still unrolled, a 1.0 coefficient still dropped (mutation
    caught: every such sum returned as it is)."""
    x, y, z = sp.symbols("x y z", real=True)
    for expr in (x + 2.5 * y, x ** 2 + y, sp.Float(1.0) * x + y * z, -x * y + z ** 5 + 3, x * sp.sin(y) - z):
        general = lower._factor_sum([lower._factors(t) for t in expr.args])
        assert sp.srepr(lower.factor_common(expr)) == sp.srepr(general), expr


def test_the_dump_text_keeps_each_floats_precision_and_sign():
    """dump_text's text of a Float is remembered per value and precision (mutation caught: by
    value alone, which prints 0.5 at 30 digits as at 15), a negative number's sign is its value's."""
    from lnoc_codegen.ir import dump_text

    x = sp.Symbol("x", real=True)
    assert dump_text(sp.Float(0.5, 15) * x) == "0.500000000000000*x"
    assert dump_text(sp.Float(0.5, 30) * x) == "0.500000000000000000000000000000*x"
    assert dump_text(sp.Float(-2.5, 17) * x) == "-2.5000000000000000*x" and dump_text(-x) == "-x"
    assert dump_text(sp.Mul(x, sp.Float(-2.5, 17), evaluate=False)) == "x*(-2.5000000000000000)"
    assert dump_text(x ** sp.Rational(-1, 2)) == "x**(-1/2)"


def test_function_names_in_one_walk():
    from lnoc_codegen.backends.c.printer import function_names

    x, y = sp.symbols("x y", real=True)
    shared = sp.Abs(x) + 1
    assert function_names([sp.sqrt(x) + sp.sin(shared), shared * y, x ** 5]) == {"sqrt", "sin", "fabs", "pow"}
    assert function_names([sp.Piecewise((1.0, sp.Abs(x) < 2.0), (0.0, True)), y ** 3]) == set()   # |x| < c: no fabs


def test_compiled_templates_are_kept_between_processes(tmp_path):
    """A second `lnoc generate` finds the templates compiled by the first in
    $XDG_CACHE_HOME/lnoc/templates and compiles none (mutation caught: no bytecode cache)."""
    code = ("import jinja2, sys; n = []; c = jinja2.Environment.compile\n"
            "jinja2.Environment.compile = lambda self, *a, **k: n.append(1) or c(self, *a, **k)\n"
            "from lnoc_codegen import api\n"
            f"api.generate(api.load('example1'), {str(tmp_path / 'gen')!r}); print(len(n))")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop("LNOC_TEMPLATE_CACHE", None)
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout
            for _ in range(2)]
    assert [int(r) for r in runs] == [4, 0]
    assert len(list((tmp_path / "cache" / "lnoc" / "templates").iterdir())) == 4


def test_the_template_cache_turns_off_rather_than_failing(tmp_path, monkeypatch):
    import lnoc_codegen.backends.c.emit   # noqa: F401 (the module: the package exports its emit function)

    emit_module = sys.modules["lnoc_codegen.backends.c.emit"]
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("LNOC_TEMPLATE_CACHE", "0")
    assert emit_module._bytecode_cache() is None
    monkeypatch.delenv("LNOC_TEMPLATE_CACHE")
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))           # a directory cannot be made here
    assert emit_module._bytecode_cache() is None
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    cache = emit_module._bytecode_cache()
    assert cache is not None
    (tmp_path / "cache" / "lnoc" / "templates").rmdir()                      # gone before the write
    bucket = jinja2.bccache.Bucket(jinja2.Environment(), "t", "checksum")
    bucket.code = compile("x = 1", "t", "exec")
    cache.dump_bytecode(bucket)                                              # no error: no cache
