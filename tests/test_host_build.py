"""The host build of a generation (host_tools/sil/build.py): the library a GeneratedCode loads is
built from exactly the C that generation wrote, whatever happened to its directory since.

The order-dependent failure of test_consensus.py's continuous-time comparison (max |dx| 1.16
in the full suite, < 1e-2 alone): generate(model, None) writes into build/<name>/gen, a
directory named by the model's name, which every variant of the model shares; compile_host read
the C back from that directory (so a GeneratedCode whose files another generation had
overwritten built the other generation's step), named the library by the .c text alone (so a
library built against another .h was reused) and loaded it by a relative path (which dlopen
matches by name against a library loaded from another working directory)."""
from __future__ import annotations

import numpy as np

from host_tools.sil.build import CController, compile_host
from lnoc_codegen.api import generate
from lnoc_codegen.loader import load
from lnoc_codegen.pyref import ReferenceStep

STEPS = 50   # before the synthetic inputs drive the law to its large values (step 74: u ~ 955)


def _inputs(program, k):
    return {i.name: 0.3 * np.sin(0.01 * k + j) for j, i in enumerate(program.inputs)}


def _run(ctrl, program):
    ctrl.reset()
    return [ctrl.step(_inputs(program, k))["u"] for k in range(STEPS)]


def test_a_generation_whose_directory_was_overwritten_still_runs_its_own_step(tmp_path):
    a = generate(load("example1"), tmp_path)
    b = generate(load("example1", sets=["law.T=0.05"]), tmp_path)   # same name, same directory
    assert a.c_file == b.c_file and a.program.meta["hash"] != b.program.meta["hash"]
    ref_a, ref_b = _run(ReferenceStep(a.program), a.program), _run(ReferenceStep(b.program), b.program)
    assert np.max(np.abs(np.subtract(ref_a, ref_b))) > 1e-3          # the two steps differ
    c_a = _run(CController(a, "double"), a.program)
    np.testing.assert_allclose(c_a, ref_a, rtol=1e-9, atol=1e-12)    # a's step, not b's
    c_b = _run(CController(b, "double"), b.program)
    np.testing.assert_allclose(c_b, ref_b, rtol=1e-9, atol=1e-12)


def test_the_library_of_a_default_directory_is_loaded_by_its_absolute_path(tmp_path, monkeypatch):
    """generate(model, None) writes build/<name>/gen under the working directory: the library is
    loaded by its absolute path, so a library of the same relative name loaded from another
    working directory (a test that changed into its tmp_path) is not the one dlopen returns."""
    monkeypatch.chdir(tmp_path)
    gen = generate(load("example1"), None)
    assert not gen.out_dir.is_absolute()
    so = compile_host(gen, "double")
    assert so.is_absolute() and so.exists() and so.is_relative_to(tmp_path.resolve())
    assert compile_host(gen, "double") == so and compile_host(gen, "float") != so
