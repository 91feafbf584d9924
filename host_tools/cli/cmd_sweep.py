"""lnoc sweep: a grid of closed-loop runs on a Dask cluster, summarised per controller.

    lnoc sweep dc_motor-study [--draws 500] [--reference thesis|gentle] [--out results.csv] [--plot fig.png]
    lnoc sweep MODEL [MODEL ...] [--grid FIELD=V1,V2,...] [--set FIELD=VALUE] [--draws N] [--seeds 0-9]

The DC-motor study (host_tools/sweep/study.py) runs six controllers on the perturbed
reference motor, on one of two references (--reference thesis|gentle); a MODEL sweep runs each model at every point of the --grid (the
cartesian product of its values) on the nominal plant and --draws perturbed motors (when
the model's scenario runs the reference motor).  Each run is a row of the CSV, written as
it completes; a rerun with the same --out skips the rows already there.  The cluster is
a local one (one single-threaded worker process per core, or --workers N) unless
--scheduler tcp://HOST:PORT names an existing one.  Exit code 1 when a run raised (its
row has the error), 2 on a bad option.  See docs/sweep.md.
"""
from __future__ import annotations

import contextlib
import itertools
import math
import signal
import sys
import threading

from host_tools.cli import EXIT_TOOL_FAILED
from host_tools.cli.common import SYSTEM_COMMANDS, add_json, shipped_help, info, non_negative_int, positive, positive_float, print_json
from host_tools.sweep.engine import CELL_TIMEOUT_S, CellTimeout
from lnoc_codegen.errors import ModelError


def register(sub) -> None:
    from host_tools.sweep import STUDY, STUDY_DRAWS

    p = sub.add_parser("sweep", help="a grid of closed-loop runs on a Dask cluster: distributions per controller")
    p.add_argument("targets", nargs="+", metavar="STUDY|MODEL",
                   help=f"{STUDY} (the DC-motor robustness study) or one or more models: {shipped_help('sweep')} or "
                        "path/to/model.py[:function]")
    p.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="sweep a model field over values (repeatable: the cartesian product), e.g. "
                        "--grid law.T=0.001,0.01 --grid derivatives.1.C=100,1000; commas inside [...] stay in a value")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a model field in every run (repeatable), as for lnoc sil")
    p.add_argument("--draws", type=non_negative_int, default=None, metavar="N",
                   help=f"random perturbed motors beside the nominal one (integer >= 0; default {STUDY_DRAWS} for "
                        f"{STUDY}, 0 for a MODEL)")
    p.add_argument("--draw-seed", type=non_negative_int, default=0, metavar="S",
                   help="seed of the plant draws (integer >= 0, default 0)")
    p.add_argument("--seeds", default="0", metavar="LIST",
                   help="model seeds (the initial estimates of models that draw them): 0,1,2 or 0-9 (default 0)")
    p.add_argument("--seconds", type=positive_float, default=None, metavar="S",
                   help="simulated seconds per run (> 0; default the model's scenario's, 8 s for the DC motor)")
    p.add_argument("--real", default="float", choices=("float", "double"),
                   help="the controller's arithmetic (default float, the chip's)")
    p.add_argument("--target", default="sil", choices=("sil", "pil"),
                   help="sil: the C closed loop (default); pil: the firmware in simavr, nominal motor only (--draws 0)")
    p.add_argument("--out", default=None, metavar="FILE.csv",
                   help="the results table (default build/sweep/NAME.csv); an existing one is resumed")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="an existing Dask scheduler (default: a local cluster started for the sweep)")
    p.add_argument("--workers", type=positive(int), default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--plot", default=None, metavar="FIG.png", help="write the distributions per controller")
    p.add_argument("--cell-timeout", type=positive_float, default=None, metavar="S",
                   help=f"seconds a run may take, its code generation and compilation included (> 0; default "
                        f"{CELL_TIMEOUT_S:g}); a run that takes longer is a row with the error, and a model whose "
                        f"build() does not return within S is refused before the cluster starts")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--reference", default=None, choices=("thesis", "gentle"),
                   help="the study only: thesis (section 3.6's 2 sin(4 pi t) + 1 rad, the default) or gentle "
                        "(1 - cos(2 pi t) rad, inside the actuator's capacity); every controller keeps its gains")
    p.add_argument("--nmpc", type=non_negative_int, default=0, metavar="K",
                   help="the study only: also the receding-horizon optimum (NMPC, CasADi/Ipopt, the draw's own motor "
                        "and the true state) on draws 0..K-1, in this process, beside the embedded controllers "
                        "(seconds a run)")
    add_json(p)
    p.set_defaults(func=run)


def split_values(text: str) -> list[str]:
    """V1,V2,... split at the commas outside brackets and parentheses."""
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return out + [cur]


def parse_grid(specs: list[str]) -> list[tuple[str, list[str]]]:
    grid = []
    for spec in specs:
        field, eq, values = spec.partition("=")
        parts = [v.strip() for v in split_values(values)]
        if not eq or not field.strip() or not all(parts):
            raise ModelError("--grid", f"{spec!r} is not FIELD=V1,V2,...", "give e.g. --grid law.T=0.001,0.01")
        grid.append((field.strip(), parts))
    return grid


def parse_seeds(text: str) -> list[int]:
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            if hi - lo >= MAX_SEEDS:
                raise ModelError("--seeds", f"{hi - lo + 1:,} seeds", f"give at most {MAX_SEEDS:,}")
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise ModelError("--seeds", f"{text!r} is not a list of seeds >= 0", "give e.g. --seeds 0,1,2 or --seeds 0-9")
    if len(seeds) > MAX_SEEDS:
        raise ModelError("--seeds", f"{len(seeds):,} seeds", f"give at most {MAX_SEEDS:,}")
    return seeds


MAX_SEEDS, MAX_DRAWS, MAX_SECONDS = 10_000, 100_000, 3600.0


def _check(args) -> None:
    """The options that cannot go together, before anything is loaded."""
    from host_tools.sweep import study

    if args.draws is not None and args.draws > MAX_DRAWS:
        raise ModelError("--draws", f"{args.draws:,} draws", f"give at most {MAX_DRAWS:,} (split a larger study)")
    if args.seconds is not None and args.seconds > MAX_SECONDS:
        raise ModelError("--seconds", f"{args.seconds:g} s a run", f"give at most {MAX_SECONDS:g} s")
    if args.scheduler and args.workers:
        raise ModelError("--workers", "sizes the local cluster, and --scheduler names an existing one",
                         "give one of --scheduler and --workers")
    if args.scheduler and not args.scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise ModelError("--scheduler", f"{args.scheduler!r} is not a scheduler address", "give tcp://HOST:PORT")
    if study.NAME in args.targets:
        if len(args.targets) > 1:
            raise ModelError("STUDY|MODEL", f"{study.NAME} runs its own controllers", f"give {study.NAME} alone")
        if args.grid or args.sets:
            raise ModelError("--grid" if args.grid else "--set", f"{study.NAME}'s controllers are fixed",
                             "sweep a MODEL to vary its fields")
        if args.target == "pil":
            raise ModelError("--target", f"{study.NAME} runs perturbed motors, which the PIL does not simulate",
                             "use --target sil")
    if args.target == "pil" and (args.draws or 0) > 0:
        raise ModelError("--draws", "the PIL simulates the nominal reference motor only", "give --draws 0 with pil")
    if args.target == "pil" and args.seconds is not None and not 0.1 <= args.seconds <= 600:
        raise ModelError("--seconds", f"{args.seconds:g} s is out of the PIL's range", "give 0.1 <= S <= 600")
    if args.plot:
        from host_tools.cli.common import check_output_file

        check_output_file("--plot", args.plot, ".png")


def _model_cells(args, seeds) -> list:
    """Every model x grid point x draw x seed; each model loaded once here, so a reference
    or field that does not exist is refused before the cluster starts."""
    from host_tools.scenario import check_seconds, scenario_of
    from host_tools.sweep.engine import Cell, Controller
    from host_tools.sweep.motor import draw_motor
    from lnoc_codegen.loader import load
    from lnoc_codegen.model import SystemModel

    grid = parse_grid(args.grid)
    points = list(itertools.product(*[[f"{field}={v}" for v in values] for field, values in grid]))
    cells = []
    for ref in args.targets:
        for point in points:
            sets = tuple(args.sets) + tuple(point)
            with _within(_timeout(args), f"model {ref!r}", "its build()"):
                model = load(ref, seed=seeds[0], sets=sets)
            if isinstance(model, SystemModel):
                raise ModelError(f"model {ref!r}", f"is a {type(model).__name__} ({model.family} family); `lnoc "
                                 "sweep` runs one plant under one controller",
                                 f"use lnoc {', '.join(SYSTEM_COMMANDS)} with it")
            sc = scenario_of(model)
            seconds = check_seconds(model, args.seconds) if args.seconds is not None else float(sc.seconds)
            draws = args.draws or 0
            if sc.plant != "reference_dc_motor" and draws:
                raise ModelError("--draws", f"{ref}'s scenario plant is {sc.plant!r}, not the reference motor the "
                                 "draws perturb", "give --draws 0 (its own plant)")
            plants = [draw_motor(i, seed=args.draw_seed) for i in range(draws + 1)] \
                if sc.plant == "reference_dc_motor" and args.target == "sil" else [None]
            label = " ".join([ref, *point]) if point else ref
            c = Controller(label, ref, sets)
            cells += [Cell(c, d, s, seconds, args.real, args.target, "grid", args.draw_seed) for d in plants
                      for s in seeds]
    return cells


def _timeout(args) -> float:
    return CELL_TIMEOUT_S if args.cell_timeout is None else args.cell_timeout


@contextlib.contextmanager
def _within(seconds: float, field: str, what: str):
    """A model's own code run here, in the main thread, for at most `seconds` (SIGALRM): a
    build() that never returns is refused in one line instead of hanging the sweep."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def expired(signum, frame):
        raise CellTimeout()

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    except CellTimeout:
        raise ModelError(field, f"{what} did not return within {seconds:g} s (--cell-timeout)",
                         "correct the model file (a loop that never ends?), or give a longer --cell-timeout") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run(args) -> int:
    from pathlib import Path

    from host_tools.sweep import study, summary
    from host_tools.sweep.engine import BOARD_FAILED, run_sweep

    _check(args)
    if args.nmpc and study.NAME not in args.targets:
        raise ModelError("--nmpc", "runs on the DC-motor study's draws only", f"use it with {study.NAME}")
    if args.reference is not None and study.NAME not in args.targets:
        raise ModelError("--reference", "chooses the DC-motor study's reference only",
                         f"use it with {study.NAME}, or --set reference=... for a MODEL")
    reference = args.reference or "thesis"
    draws = study.DRAWS if args.draws is None else args.draws
    if args.nmpc > draws + 1:
        raise ModelError("--nmpc", f"{args.nmpc} draws asked, the sweep has {draws + 1} (the nominal and {draws})",
                         f"give --nmpc {draws + 1} or fewer (about 30 s each)")
    seeds = parse_seeds(args.seeds)
    if study.NAME in args.targets:
        name = study.NAME
        cells, notes = study.cells(study.DRAWS if args.draws is None else args.draws,
                                   8.0 if args.seconds is None else args.seconds, seeds, args.draw_seed, args.real,
                                   reference=reference)
    else:
        name = Path(args.targets[0].partition(":")[0]).stem or "sweep"
        cells, notes = _model_cells(args, seeds), []
    from host_tools.cli.common import check_output_file

    out = check_output_file("--out", args.out or Path("build") / "sweep" / f"{name}.csv", ".csv")
    for note in notes:
        info(note)
    r = run_sweep(cells, out, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress,
                  cell_timeout=_timeout(args))
    s = summary.summarise(r.rows)
    rate = r.computed / r.wall_seconds if r.computed and r.wall_seconds > 0 else math.nan
    info(f"{len(r.rows)} runs in {out}: {r.computed} computed ({r.workers} workers, {r.scheduler}), {r.skipped} "
         f"already there; {r.wall_seconds:.1f} s wall, {rate:.1f} runs/s")
    if args.plot:
        summary.plot(r.rows, args.plot, f"{name}: {len(r.rows)} runs")
        info(f"wrote {args.plot}")
    errors = sum(bool(row.get("error")) for row in r.rows)
    # where learning beats a fixed-gain PID: the shipped LNOC against each tuned PID, draw by draw
    pairs = [p for b in study.PID_BASELINES if (p := study.paired(r.rows, study.SHIPPED, b))] \
        if study.NAME in args.targets else []
    nmpc = []
    if args.nmpc:
        from host_tools.sweep.nmpc_draws import ESTIMATORS, nmpc_draw, table

        nmpc = [nmpc_draw(k, 8.0 if args.seconds is None else args.seconds, draw_seed=args.draw_seed,
                          reference=reference, estimator=est) for est in ESTIMATORS for k in range(args.nmpc)]
    if args.json:
        print_json({"sweep": name, "out": str(out), "runs": len(r.rows), "computed": r.computed, "skipped": r.skipped,
                    "wall_seconds": r.wall_seconds, "runs_per_second": rate, "workers": r.workers,
                    "scheduler": r.scheduler, "errors": errors, "notes": notes, "summary": s, "nmpc": nmpc,
                    **({"reference": reference, "paired": pairs, "goal": study.goal_lines(s)}
                       if study.NAME in args.targets else {})})
    else:
        print(summary.format_summary(s))
        if study.NAME in args.targets:
            print()
            for line in (study.verdict_lines(s, draws) + study.goal_lines(s)
                         + [ln for p in pairs for ln in study.paired_lines(p)]):
                print(line)
        if nmpc:
            print(f"\nthe receding-horizon optimum on draws 0..{args.nmpc - 1} (host_tools/sweep/nmpc_draws.py)")
            print(table(nmpc, r.rows))
    failed = [row for row in r.rows if str(row.get("error") or "").startswith(BOARD_FAILED)]
    if failed:
        first = failed[0]
        print(f"lnoc sweep: board failed in {len(failed)} of {len(r.rows)} PIL runs (rows in {out}); the first, "
              f"{first.get('key')}: {first['error'][len(BOARD_FAILED):]}", file=sys.stderr)
        return EXIT_TOOL_FAILED
    if errors:
        info(f"{errors} runs raised: their rows in {out} have the error")
    return 1 if errors else 0
