"""`lnoc bench`: cycles per block on the simulated ATmega328P, flash and RAM, per example."""
from __future__ import annotations

import json
import pathlib
import sys

from host_tools.cli import EXIT_TOOL_FAILED
from host_tools.cli.common import positive, shipped_help, stdout
from lnoc_codegen.scaling import NEURONS, STATES

BENCH_STEPS = 500
# the chip's replay holds every step's inputs and records on the host and runs them in simavr
# (65,536 steps of dc_motor_pid take ~90 s): a bound, so a typo is a refusal, not a 745 GiB allocation
MAX_STEPS = 100_000


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench", help="cycles per block in simavr, flash and RAM, for every shipped example",
        description="For each shipped example: generate, build the firmware's bench build (LNOC_BLOCK_HOOK "
                    "reads Timer1), replay a recorded closed-loop input sequence on the simulated ATmega328P "
                    "and report cycles per block (mean, max) and per step, CPU load at h, and flash/RAM of "
                    "the replay build.  A benchmark, not a check: exit 3 when a tool fails or when a "
                    "replayed step took longer than its period (the model does not run at its h on the chip).")
    p.add_argument("examples", nargs="*", metavar="MODEL",
                   help=f"models to bench: {shipped_help('bench')}, path/to/model.py[:function] (default: the shipped examples)")
    p.add_argument("--steps", type=positive(int), default=BENCH_STEPS,
                   help=f"steps replayed per example (default {BENCH_STEPS})")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="JSON file to write (default build/bench.json; build/bench_generator.json with --generator)")
    p.add_argument("--json", action="store_true", help="print the JSON on stdout instead of the table")
    p.add_argument("--host", action="store_true",
                   help="instead of the chip: the host paths (lnoc replay end to end, the SIL closed loop), each "
                        "against the implementation it replaced, on the first MODEL (default dc_motor)")
    p.add_argument("--generator", action="store_true",
                   help="instead of the chip: the generator's time and peak memory against the model's size, one "
                        "fresh `lnoc generate` per model (example1, the n-state chain of lnoc_codegen.scaling for "
                        f"n in {', '.join(map(str, STATES))}, ch4_sim with N neurons for N in "
                        f"{', '.join(map(str, NEURONS))}; docs/generated-c.md)")
    p.add_argument("--vs", choices=["casadi"], default=None,
                   help="also measure an anchor on the same inputs: casadi, the same step as a CasADi SX "
                        "function in CasADi's generated C (docs/casadi-anchor.md); default: none")
    p.set_defaults(func=run)


def bench_example(ref, steps: int, vs: str | None = None, anchor=None) -> dict:
    """The bench result of one model; with vs="casadi" also a `casadi` object: the CasADi anchor
    (`anchor`, else made here) against the generated step on the same replayed inputs."""
    from host_tools.pil import build
    from host_tools.sil.equivalence import as_float32
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.loader import load

    model = load(ref)
    name = model.name
    fw = build.build_firmware(model, targets=("replay", "bench"))
    traj = run_closed_loop(model, seconds=steps * float(model.h), controller="double")
    inputs = as_float32(traj.inputs[:steps])
    result = bench_program(name, fw, inputs)
    if vs == "casadi":
        from host_tools.pil.casadi_anchor import compare

        result["casadi"] = compare(model, fw, inputs, anchor)
        # what the anchor is spared: the harness passes it the reference's sin/cos
        result["casadi"]["lnoc_reference_block_mean"] = result["blocks"].get("reference", {}).get("mean")
    return result


def bench_system(ref, steps: int) -> list[dict]:
    """The bench result of every controller of a SystemModel, on the inputs its closed loop
    records (host_tools/sil/<family>.py `bench_inputs(model, steps, gen)`)."""
    import importlib

    from host_tools.pil import build
    from host_tools.sil.build import generate
    from host_tools.sil.equivalence import as_float32
    from lnoc_codegen.loader import load

    model = load(ref)
    gen = generate(model, build.DEFAULT_BUILD / "firmware" / model.name / "gen")
    inputs = importlib.import_module(f"host_tools.sil.{model.family}").bench_inputs(model, steps, gen)
    out = []
    for code in gen.codes:
        name = code.program.name
        fw = build.build_firmware(name, gen_dir=code.out_dir, build_dir=build.DEFAULT_BUILD / "firmware" / name,
                                  targets=("replay", "bench"))
        out.append(bench_program(name, fw, as_float32(inputs[name])) | {"system": model.name})
    return out


def bench_program(name: str, fw, inputs: list[dict]) -> dict:
    """Replay `inputs` through the bench build `fw` of the generated step `name` on the simulated
    chip: cycles per block and per step, CPU load at h, flash and RAM."""
    import numpy as np

    from host_tools.api import record_bench
    from host_tools.pil import build
    from host_tools.pil.replay import replay_avr

    rows = replay_avr(name, inputs, fw=fw, bench=True)
    sizes = build.sizes(fw.replay_elf, fw.build_dir / "replay")
    period = round(build.F_CPU * fw.header.h_seconds)
    blocks = {}
    for b in rows[0]["block_cycles"]:
        c = np.array([r["block_cycles"][b] for r in rows])
        blocks[b] = {"mean": round(float(c.mean()), 1), "max": int(c.max())}
    total = np.array([r["cycles"] for r in rows], dtype=np.int64)
    # the chip's counters are 16-bit: a step over 65,535 cycles wraps.  Each block is
    # shorter than that, so the step is the blocks' sum plus what lies outside them,
    # which is positive and short: recover it modulo 2^16.
    inside = np.sum([[r["block_cycles"][b] for b in blocks] for r in rows], axis=1).astype(np.int64)
    total = inside + np.mod(total - inside, 65536)
    problems = build.check_budgets(sizes)
    result = {
        "example": name, "steps": len(rows), "h_seconds": fw.header.h_seconds, "period_cycles": period,
        "blocks": blocks,
        "step": {"min": int(total.min()), "mean": round(float(total.mean()), 1), "max": int(total.max())},
        # outside every block: call and prologue, code before the first hook, the copy-out
        # and status checks after the END hook, and the hooks themselves
        "outside_blocks_mean": round(float(total.mean()) - sum(b["mean"] for b in blocks.values()), 1),
        "cpu_load": round(float(total.mean()) / period, 4),
        "overrun_risk": bool(total.max() > period),
        "achievable_rate_hz": round(build.F_CPU / int(total.max()), 1),
        "flash_bytes": sizes["flash_bytes"], "static_ram_bytes": sizes["static_ram_bytes"],
        "stack_bytes": sizes["stack_bytes"], "fits_uno": not problems,
    }
    record_bench(fw, result)  # for `lnoc build`'s cycle check of exactly this generated code
    return result


def run(args) -> int:
    from lnoc_codegen.examples import NAMES

    from lnoc_codegen.errors import ModelError, ToolError

    if args.steps > MAX_STEPS:
        raise ModelError("--steps", f"{args.steps:,} steps", f"give at most {MAX_STEPS:,} (the default is {BENCH_STEPS})")
    if args.generator:
        return _generator(args)
    args.out = args.out or pathlib.Path("build/bench.json")
    if args.host:
        from host_tools.sil.hostbench import closed_loop_bench, format_host, replay_bench
        from lnoc_codegen.errors import ModelError

        if args.vs:
            raise ModelError("--vs", "compares cycles on the chip, --host the host paths", "give one of --host and --vs")
        if args.steps != BENCH_STEPS:
            raise ModelError("--steps", "sets the chip's replay, --host runs 1e6 replay steps and 2e6 closed-loop "
                                        "steps", "leave --steps out with --host")

        ref = args.examples[0] if args.examples else "dc_motor"
        r = {"replay": replay_bench(ref), "closed_loop": closed_loop_bench(ref)}
        print(json.dumps(r, indent=2) if args.json else format_host(r), file=stdout())
        return 0
    names = args.examples or list(NAMES)
    anchors, refused = _anchors(names, explicit=bool(args.examples)) if args.vs == "casadi" else ({}, {})
    results, skipped = [], []
    for name in names:
        print(f"lnoc bench: {name} ...", file=sys.stderr)
        try:
            if _is_system(name):
                results += bench_system(name, args.steps)
            elif name in refused:
                results.append(bench_example(name, args.steps) | {"casadi": {"refused": refused[name]}})
            else:
                results.append(bench_example(name, args.steps, args.vs, anchors.get(name)))
        except ToolError as exc:
            if "not within region" not in str(exc):
                raise
            # the linker says it does not fit the chip's RAM or flash: report it, go on
            reason = next((ln.split(": ", 1)[-1] for ln in str(exc).splitlines() if "not within region" in ln), "")
            skipped.append({"example": name, "fits_uno": False, "reason": reason.strip()})
    doc = {"target": "atmega328p @ 16 MHz (simavr)", "cycles": "Timer1, prescaler 1, hook cost excluded",
           "results": results, "does_not_fit": skipped}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2))
    if args.json:
        print(json.dumps(doc, indent=2), file=stdout())
        return overrun_exit(results)
    order = ["reference", "differentiator", "law", "saturation", "aux"]
    seen = {b for r in results for b in r["blocks"]}
    block_names = [b for b in order if b in seen] + sorted(seen - set(order))
    head = f"{'example':<14}" + "".join(f"{b[:14]:>15}" for b in block_names) + f"{'outside':>9}{'step mean/max':>16}{'load':>7}" \
           f"{'flash':>7}{'RAM':>6}{'stack':>6}"
    print(head)
    for r in results:
        cells = "".join(f"{r['blocks'][b]['mean']:>15.0f}" if b in r["blocks"] else f"{'-':>15}" for b in block_names)
        step = f"{r['step']['mean']:.0f}/{r['step']['max']}"
        print(f"{r['example']:<14}{cells}{r['outside_blocks_mean']:>9.0f}{step:>16}{r['cpu_load']:>7.1%}{r['flash_bytes']:>7}"
              f"{r['static_ram_bytes']:>6}{r['stack_bytes']:>6}"
              + ("" if r["fits_uno"] else "  DOES NOT FIT")
              + (f"  OVERRUN RISK: {r['achievable_rate_hz']:.0f} Hz achievable" if r["overrun_risk"] else ""))
    for r in skipped:
        print(f"{r['example']:<14}DOES NOT FIT the ATmega328P (link: {r['reason']})")
    print(f"(cycles per block: mean over {args.steps} replayed steps; written to {args.out})")
    if args.vs == "casadi":
        _print_casadi(results)
    return overrun_exit(results)


def overrun_exit(results: list[dict]) -> int:
    """0, or 3 with one line naming every model whose worst step overran its period (a benchmark
    prints numbers; a step longer than h is the chip failing the model, as in lnoc pil)."""
    over = [r for r in results if r["step"]["max"] > r["period_cycles"]]
    if not over:
        return 0
    print("lnoc bench: a step overran its period: " + "; ".join(
        f"{r['example']} {r['step']['max']:,} cycles > {r['period_cycles']:,} (h = {r['h_seconds'] * 1e3:g} ms)"
        for r in over), file=sys.stderr)
    return EXIT_TOOL_FAILED


def _generator(args) -> int:
    """--generator: generation time and memory against the number of states and neurons."""
    from host_tools import genbench
    from lnoc_codegen.errors import ModelError

    for given, name in ((args.examples, "MODEL"), (args.host, "--host"), (args.vs, "--vs"),
                        (args.steps != BENCH_STEPS, "--steps")):
        if given:
            raise ModelError(name, "does not apply to --generator, which times its own models",
                             f"leave {name} out with --generator")
    doc = genbench.run(progress=lambda m: print(f"lnoc bench --generator: {m} ...", file=sys.stderr))
    out = args.out or pathlib.Path("build/bench_generator.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2))
    print(json.dumps(doc, indent=2) if args.json else genbench.format_table(doc), file=stdout())
    return 0


def _is_system(ref: str) -> bool:
    from lnoc_codegen.examples import NAMES

    if ref in NAMES:
        return False
    from lnoc_codegen.loader import load
    from lnoc_codegen.model import SystemModel

    return isinstance(load(ref), SystemModel)


def _anchors(names: list[str], explicit: bool) -> tuple[dict, dict]:
    """({name: CasADi anchor}, {name: why not}), translated before anything is built.  A model
    named on the command line that the anchor cannot express is refused (ModelError) up front;
    of the default list (every shipped example) such a model is benched without its anchor."""
    from host_tools.pil.casadi_anchor import prepare
    from lnoc_codegen.errors import ModelError
    from lnoc_codegen.loader import load

    anchors, refused = {}, {}
    for name in names:
        try:
            anchors[name] = prepare(load(name))
        except ModelError as exc:
            if explicit:
                raise
            refused[name] = str(exc)
    return anchors, refused


def _print_casadi(results: list[dict]) -> None:
    """The second table of --vs casadi: both steps without block hooks, on the same inputs."""
    rows = [r for r in results if "casadi" in r and "refused" not in r["casadi"]]
    for r in results:
        if "refused" in r.get("casadi", {}):
            print(f"{r['example']}: no CasADi anchor ({r['casadi']['refused']})")
    if not rows:
        return
    print(f"\nCasADi {rows[0]['casadi']['casadi_version']} anchor: the same step as an SX function, CasADi's C "
          "(casadi_real float, casadi_int int), the firmware's flags; cycles of the call, no block hooks")
    print(f"{'example':<14}{'lnoc mean/max':>16}{'CasADi mean/max':>18}{'CasADi/lnoc':>13}{'lnoc ref.':>10}"
          f"{'flash lnoc/CasADi':>19}{'max |dy|/peak':>15}{'tolerance':>11}  harness passes")
    for r in rows:
        c = r["casadi"]
        lnoc = f"{c['lnoc_step_no_hooks']['mean']:.0f}/{c['lnoc_step_no_hooks']['max']}"
        cas = f"{c['casadi_step']['mean']:.0f}/{c['casadi_step']['max']}"
        ref = "-" if c["lnoc_reference_block_mean"] is None else f"{c['lnoc_reference_block_mean']:.0f}"
        flash = f"{c['lnoc_flash_bytes']}/{c['casadi_flash_bytes']}"
        verdict = "" if c["outputs_equal"] else "  OUTPUTS DIFFER"
        print(f"{r['example']:<14}{lnoc:>16}{cas:>18}{c['ratio_mean']:>13.3f}{ref:>10}{flash:>19}"
              f"{c['max_output_rel_diff']:>15.1e}{c['tolerance']:>11.1e}  {', '.join(c['harness_passes']) or '-'}"
              f"{verdict}")
    print("(lnoc ref.: the generated step's reference block, mean cycles with hooks, which computes the sin/cos "
          "the harness passes the anchor; flash: the whole replay build of each; max |dy|/peak: CasADi's outputs "
          "against the generated step's, each output by its peak; docs/casadi-anchor.md)")
