"""lnoc demo: the main job, end to end, on the thesis's DC-motor experiment.

generate -> compile (gcc float and double, avr-gcc) -> FLOPs -> design check
-> SIL (LNOC beside PID), then the firmware and a PIL run in simavr logged through
pyserial with its report (host_tools.pil.demo), when the AVR tools are installed; the
last lines name every file written.
"""
from __future__ import annotations

import sys
from pathlib import Path

from host_tools.cli import EXIT_TOOL_FAILED
from host_tools.cli.common import info, shipped_help, non_negative_int, positive, positive_float


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the DC-motor pipeline end to end and print the reports")
    p.add_argument("--example", default="dc_motor", metavar="MODEL",
                   help=f"model to run: {shipped_help('demo')} or path/to/model.py[:function] (default dc_motor)")
    p.add_argument("--seconds", type=positive_float, default=None,
                   help="simulated seconds of the SIL (default: the model's scenario)")
    p.add_argument("--out", type=Path, default=Path("build/demo"), help="where results go (default build/demo)")
    p.add_argument("--telemetry-period-ms", type=positive(int), default=None,
                   help="one telemetry frame every this many ms in the firmware (default: the I/O map's "
                        "telemetry_ms, else 10, section 3.6)")
    p.add_argument("--draws", type=non_negative_int, default=100,
                   help="perturbed motors of the robustness study run by the demo for dc_motor (default 100; 0 skips "
                        "it; the full study: lnoc sweep dc_motor-study --draws 500, docs/sweep.md)")
    p.set_defaults(func=run)


def section(title: str) -> None:
    print(f"\n=== {title} " + "=" * max(0, 70 - len(title)))
    sys.stdout.flush()


def run(args) -> int:
    from host_tools.sil.build import compile_avr, compile_host, generate
    from host_tools.sil.report import format_report, plot, sil_report
    from lnoc_codegen.api import check
    from lnoc_codegen.loader import load

    if args.seconds is not None and args.seconds > 600:
        from lnoc_codegen.errors import ModelError

        raise ModelError("--seconds", f"{args.seconds:g} s is out of range", "give 0 < S <= 600")
    if args.draws > 10_000:
        from lnoc_codegen.errors import ModelError

        raise ModelError("--draws", f"{args.draws:,} draws in the demo", "give at most 10,000 (or lnoc sweep)")
    model = load(args.example)
    args.board_failure = None
    args.out.mkdir(parents=True, exist_ok=True)
    section(f"codegen: {args.example}")
    args.model = model
    gen = generate(model)
    print(f"model {model.name} (hash {gen.program.meta['hash']}): {len(gen.program.blocks)} blocks "
          f"({' -> '.join(b.name for b in gen.program.blocks)}), {len(gen.program.states)} states, "
          f"inputs {[i.name for i in gen.program.inputs]}")
    print(f"wrote {gen.h_file}, {gen.c_file}")
    for real in ("float", "double"):
        print(f"gcc   LNOC_REAL={real:<6} -> {_here(compile_host(gen, real))}")
    print(f"avr-gcc -mmcu=atmega328p -Os  -> {compile_avr(gen)}")

    section("FLOPs per step (section 2.4.4)")
    for block, n in gen.flops["blocks"].items():
        print(f"  {block:<16}{n:>6}")
    print(f"  {'total':<16}{gen.flops['total']:>6}   math calls: "
          + ", ".join(f"{k} x{v}" for k, v in gen.flops["functions"].items()))

    section("design-time check")
    print(check(model).text())

    section("SIL")
    report, traj = sil_report(model, args.seconds)
    print(format_report(report))
    png = args.out / f"sil_{model.name}.png"
    plot(traj, report, str(png))
    print(f"  plot: {png}")
    files = {"SIL plot (PNG)": png}
    if model.name == "dc_motor" and args.draws > 0:
        files.update(_robustness(args))

    for stage in _later_stages():
        files.update(stage(args) or {})

    section("results")
    width = max(len(k) for k in files)
    for label, path in files.items():
        print(f"  {label:<{width}}  {Path(path).resolve()}")
    sys.stdout.flush()
    failure = getattr(args, "board_failure", None)   # the PIL stage's: overruns, a latched fault
    if failure:
        print(f"lnoc demo: board failed: {failure}", file=sys.stderr)
        return EXIT_TOOL_FAILED
    return 0


def _robustness(args) -> dict:
    """The DC-motor study on `args.draws` perturbed motors (host_tools/sweep), its table and the
    one-line verdicts: which controller wins on the nominal motor, which over the draws."""
    from host_tools.sweep import study
    from host_tools.sweep.engine import run_sweep
    from host_tools.sweep.summary import format_summary, summarise

    section(f"robustness: {args.draws} perturbed motors (lnoc sweep dc_motor-study, docs/sweep.md)")
    cells, notes = study.cells(draws=args.draws)
    out = args.out / f"sweep_dc_motor_{args.draws}.csv"
    run = run_sweep(cells, out, progress=False)
    summary = summarise(run.rows)
    print(format_summary(summary))
    for note in notes:
        print(f"  {note}")
    print()
    for line in study.verdict_lines(summary, args.draws):
        print(f"  VERDICT {line}")
    return {"robustness table (CSV)": out}


def _later_stages():
    """Stages owned by the firmware and logger modules, when they are present."""
    stages = []
    try:
        from host_tools.pil.demo import demo_stage as pil_stage

        stages.append(pil_stage)
    except ImportError as exc:
        info(f"(PIL stage not available: {exc})")
    return stages


def _here(path: Path) -> Path:
    """path relative to the working directory when it is under it (the library's path is absolute)."""
    try:
        return path.relative_to(Path.cwd())
    except ValueError:
        return path
