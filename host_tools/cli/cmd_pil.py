"""`lnoc pil`: run the firmware in simavr against the model's own plant, through its I/O map.
A consensus model (family "consensus") runs as the ten-board PIL: every agent's firmware on its own
simulated ATmega328P, on a simulated network (host_tools/pil/network, docs/network-pil.md).  A
chapter-6 manipulator (family "projection") runs as one such board with no neighbours, in closed
loop with the true arm the harness simulates (docs/network-pil.md, "The manipulator board")."""
from __future__ import annotations

import json
import pathlib
import sys

from host_tools.cli import EXIT_TOOL_FAILED
from host_tools.cli.common import add_example, non_negative_int, positive, positive_float, stdout


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "pil", help="processor-in-the-loop: the firmware on a simulated ATmega328P",
        description="Build EXAMPLE's firmware, run the unmodified ELF in simavr (16 MHz) against the "
                    "model's own plant (its scenario's: the sympy plant as C, or a registered plant such as the "
                    "reference DC motor) coupled through the I/O map's peripherals, decode its telemetry and report cycles per step, CPU load, "
                    "overruns, flash/RAM/stack, tracking, and the comparison with the SIL.  A consensus model "
                    "(consensus10) runs as the ten-board PIL: one ATmega328P per agent, their frames routed by a hub "
                    "with --loss, --seed seeding both the model and the losses (docs/network-pil.md).  A manipulator "
                    "(puma_minnorm, puma_repetitive, puma_d6_jump, puma_d6_wear, jaco2_circle) runs on one board "
                    "networked with the true arm: sensor frames of theta and r in, u out, beside the SIL.")
    add_example(p)
    p.add_argument("--seconds", type=positive_float, default=None,
                   help="simulated seconds, 0 < S <= 600 (default 8; 30 for a consensus model; the model's "
                        "seconds, 20, for a manipulator; 0.1 <= S for both)")
    p.add_argument("--gen-dir", type=pathlib.Path, help="use already generated C from this directory")
    p.add_argument("--telemetry-period-ms", type=positive(int), default=None,
                   help="one telemetry frame every this many ms (default: the I/O map's telemetry_ms, else 10, "
                        "section 3.6)")
    p.add_argument("--no-sil", action="store_true", help="skip the SIL comparison")
    p.add_argument("--loss", type=float, default=None,
                   help="consensus models: probability that a neighbour frame is lost, 0 <= P < 1 (default 0), "
                        "drawn per neighbour frame from --seed")
    p.add_argument("--rx-noise", type=non_negative_int, default=None, metavar="SEED",
                   help="single board with tunables: random bytes on UART0's receive line at its full rate for the "
                        "whole run (20 bytes from SEED, then 0x00, over and over); prints the frames they made, "
                        "refused by reason or applied, beside the overruns and the telemetry sent (docs/tuning.md)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.cli.common import load_model

    # with --gen-dir the single-board path takes a plain name of generated files (no model behind them)
    model = None if args.gen_dir is not None else load_model(args)
    if args.rx_noise is not None and getattr(model, "family", None) in ("consensus", "projection"):
        from lnoc_codegen.errors import ModelError

        raise ModelError("--rx-noise", f"{args.example} runs on the network PIL, whose boards' lines the harness drives",
                         "use --rx-noise with a single-board model that has tunables")
    if getattr(model, "family", None) == "consensus":
        return run_network(args, model)
    if args.loss is not None:
        from lnoc_codegen.errors import ModelError

        raise ModelError("--loss", f"{args.example} is one board: it has no network to lose frames on",
                         "drop --loss (it is for consensus models, e.g. consensus10)")
    if getattr(model, "family", None) == "projection":
        return run_manipulator(args, model)
    return run_single(args)


def run_network(args, model) -> int:
    """The ten-board PIL: per board cycles, overruns, sizes, frames and ages; the consensus reached."""
    from host_tools.pil.network import run as net_run

    seconds = 30.0 if args.seconds is None else args.seconds
    loss = 0.0 if args.loss is None else args.loss
    net_run.validate_options(seconds, loss, 0.0, args.seed)
    s = net_run.pil_network(model, seconds, loss=loss, seed=args.seed, compare_sil=not args.no_sil)
    return _print(args, s, format_network)


def _print(args, summary: dict, formatter) -> int:
    """The summary as JSON (--json) or as the formatter's lines; 3 (the board failed, one line on
    stderr) when a board overran."""
    over = summary["overruns"] or 0
    summary["ok"] = not over
    summary.setdefault("example", args.example)   # the MODEL argument, as a single board's summary has it
    if args.json:
        from host_tools.cli.common import print_json

        print_json(summary)
    else:
        print("\n".join(formatter(summary)))
    if over:
        boards = [f"a{b['agent']} {b['overruns']}" for b in summary.get("boards", []) if b.get("overruns")]
        print(f"lnoc pil: board failed: {summary['model']}: {over} overruns"
              + (f" (by board: {', '.join(boards)})" if boards else ""), file=sys.stderr)
        return EXIT_TOOL_FAILED
    return 0


def format_network(s: dict) -> list[str]:
    net = s["network"]
    lines = [f"{s['model']}: {s['seconds']:g} s of {len(s['boards'])}-board PIL in simavr ({s['sim_wall_seconds']:.1f} s wall), "
             f"{len(s['boards'])} ATmega328P, {net['baud']} baud links, neighbour-frame loss {s['loss']:.1%} "
             f"(seed {s['seed']})",
             "  board  cycles/step min/mean/max  overruns  flash/SRAM/stack B  frames sent/recv/lost/bad  "
             "age min/mean/max  estimates"]
    for b in s["boards"]:
        c, f, a = b["cycles_per_step"], b["frames"], b["age_periods"]
        est = " ".join(f"{k}={v:.3g}" for k, v in b["estimates"].items())
        lines.append(f"  a{b['agent']:<5} {c['min']:>6} {c['mean']:>7.0f} {c['max']:>6} of {s['period_cycles']}"
                     f"  {b['overruns']:>4}  {b['flash_bytes']:>6} {b['static_ram_bytes']:>4} {b['stack_bytes']:>4}"
                     f"  {f['sent']:>6} {f['received']:>6} {f['lost']:>5} {f['corrupted']:>3}"
                     f"  {a['min']} {a['mean']:.3f} {a['max']}  {est}")
    sp = s["spread"]
    at = "".join(f"{t} s {v:.4g}; " for t, v in sp["at"].items())
    lines.append(f"  spread max_i x_i - min_i x_i: initial {sp['initial']:.4g}; {at}final ({sp['final_t']:g} s) "
                 f"{sp['final']:.4g}; consensus value {s['consensus_value']:.4g}")
    lines.append(f"  overruns, all boards: {s['overruns']}")
    if "sil" in s:
        sil = s["sil"]
        lines.append(f"  SIL (C float) final spread: links at once {sil['delay0']['spread_final']:.4g}, a period late "
                     f"{sil['delay1']['spread_final']:.4g}; PIL / SIL {s['pil_vs_sil_spread_ratio']:.3f}; "
                     f"estimates PIL - SIL max {sil['delay0']['estimates_max_abs_diff']:.3g} (at once), "
                     f"{sil['delay1']['estimates_max_abs_diff']:.3g} (a period late)")
    return lines


def run_manipulator(args, model) -> int:
    """One board with the true arm: cycles, overruns, sizes, frames, tracking and estimates, the SIL beside."""
    from host_tools.pil.network import manipulator

    seconds = float(model.seconds) if args.seconds is None else args.seconds
    s = manipulator.pil_manipulator(model, seconds, compare_sil=not args.no_sil)
    return _print(args, s, format_manipulator)


def format_manipulator(s: dict) -> list[str]:
    c, f, tr, tm = s["cycles_per_step"], s["frames"], s["tracking"], s["timing_seconds"]
    lines = [f"{s['model']}: {s['seconds']:g} s of PIL in simavr ({s['sim_wall_seconds']:.1f} s wall), one ATmega328P "
             f"at {s['rate_hz']:g} Hz with the true arm on a {s['network']['baud']}-baud line, {s['steps']} steps",
             f"  cycles/step  min {c['min']}  mean {c['mean']:.0f}  max {c['max']}  of {s['period_cycles']}"
             f"  (CPU load {s['cpu_load']:.1%}, worst {s['cpu_load_worst']:.1%})",
             f"  overruns     {s['overruns']}",
             f"  flash {s['flash_bytes']} B of {s['budgets']['flash_bytes']}, static RAM {s['static_ram_bytes']} B, "
             f"stack {s['stack_bytes']} B (of {s['budgets']['static_ram_bytes']} B SRAM)",
             f"  frames       sent {f['sent']}, received by the harness {f['hub_received']} (bad {f['hub_bad']}); "
             f"sensor frames received {f['sensor_received']}, stale {f['sensor_stale']}, late {f['sensor_late']}",
             f"  timing       sensors sampled {tm['sampled_before_tick'] * 1e3:.2f} ms before the tick, u applied "
             f"{tm['u_applied_after_tick']['mean'] * 1e3:.2f} ms after it",
             f"  tracking     ||r - r_d||: final {tr['final_window_seconds']:g} s max "
             f"{tr['final_window_max_abs_error']:.4g} m, overall max {tr['max_abs_error']:.4g} m (t = 0: {tr['initial_error']:.4g} m)",
             "  estimates    " + ", ".join(f"{k} = {v:.5g} (true {s['true_values'][k]:.5g})"
                                          for k, v in s["estimates"].items())]
    if "sil" in s:
        sil = s["sil"]
        lines.append(f"  SIL (C float) final-window max error {sil['tracking']['final_window_max_abs_error']:.4g} m: "
                     f"PIL / SIL {s['pil_vs_sil_final_error_ratio']:.4f}; estimates PIL - SIL max "
                     f"{sil['estimates_max_abs_diff']:.3g}")
        lines.append(f"  SIL with the PIL's timing {sil['timed_tracking']['final_window_max_abs_error']:.4g} m: "
                     f"PIL / it {s['pil_vs_timed_sil_final_error_ratio']:.6f}; estimates PIL - it max "
                     f"{sil['timed_estimates_max_abs_diff']:.3g}")
    return lines


def run_single(args) -> int:
    from host_tools.api import pil

    seconds = 8.0 if args.seconds is None else args.seconds
    s = pil(args.example, seconds, gen_dir=args.gen_dir, compare_sil=not args.no_sil, seed=args.seed,
            sets=args.sets, telemetry_period_ms=args.telemetry_period_ms, rx_noise_seed=args.rx_noise)
    if args.json:
        print(json.dumps(s, indent=2), file=stdout())
    else:
        print("\n".join(format_single(s)))
    return board_exit("pil", s)


def board_exit(command: str, s: dict) -> int:
    """0 for a clean run; 3 (the board failed) with one line on stderr naming what happened."""
    if s.get("ok", True):
        return 0
    print(f"lnoc {command}: board failed: {s['example']}: {s['board_failure']}", file=sys.stderr)
    return EXIT_TOOL_FAILED


def format_single(s: dict) -> list[str]:
    c = s["cycles_per_step"]
    tr = s["tracking"]
    units = s.get("units") or {"y": "1", "u": "1"}
    lines = [f"{s['example']}: {s['seconds']:g} s of PIL in simavr ({s['sim_wall_seconds']:.1f} s wall), {s['steps']} steps",
             f"  cycles/step  min {c['min']}  mean {c['mean']:.0f}  max {c['max']}  of {s['period_cycles']}"
             f"  (CPU load {s['cpu_load']:.1%}, worst {s['cpu_load_worst']:.1%})",
             f"  busiest      {s['busy_cycles_max']:,} of {s['period_cycles']:,} cycles "
             f"({s['busy_cycles_max'] / s['period_cycles']:.0%}: a period's step, I/O and telemetry)",
             f"  overruns     {s['overruns']}"]
    plant = "its own sympy plant" if s.get("plant") == "symbolic" else f"the {s.get('plant')} plant"
    lines.append(f"  plant        {plant}; I/O: {s.get('io')}")
    if s["overrun_risk"]:
        lines.append(f"  OVERRUN RISK: worst step {c['max']} cycles, with telemetry {s['busy_cycles_max']}; "
                     f"achievable rate {s['achievable_rate_hz']:.0f} Hz")
    lines.append(f"  flash {s['flash_bytes']} B, static RAM {s['static_ram_bytes']} B, stack {s['stack_bytes']} B")
    if tr is None:
        lines.append("  tracking     no telemetry frame: nothing measured")
    else:
        final = (f"max|e| of the whole {tr['final_window_seconds']:g} s run (the final window is as long)"
                 if tr.get("final_window_is_whole_run") else f"final {tr['final_window_seconds']:g} s max|e|")
        lines.append(f"  tracking     max|e| {tr['max_abs_error']:.4f}  mean|e| {tr['mean_abs_error']:.4f}  "
                     f"{final} {tr['final_window_max_abs_error']:.4f} {units['y']}")
    if "pil_vs_sil" in s:
        v = s["pil_vs_sil"]
        line = (f"  PIL vs SIL   mean|e| ratio {v['mean_abs_error_ratio']:.3f} (SIL mean|e| {v['sil_mean_abs_error']:.4f})")
        if "sil_with_pil_delay_ratio" in v:
            line += (f"; vs SIL with the PIL's {v['pil_delay_seconds'] * 1e3:.2f} ms input delay "
                     f"{v['sil_with_pil_delay_ratio']:.3f} (mean|e| {v['sil_with_pil_delay_mean_abs_error']:.4f})")
        lines.append(line)
    flags = ", ".join(s["flags_final"]) or "-"
    lines.append(f"  flags        {flags};  max|u| " + (f"{s['max_abs_u']:.2f} {units['u']}" if s["max_abs_u"] is not None
                                                     else "-"))
    if "rx_noise" in s:
        n = s["rx_noise"]
        lines.append(f"  telemetry    {s['frames']} frames sent, {n['telemetry_lost']} lost, {s['frames_dropped']} dropped")
        lines.append(f"  rx noise     {n['t1'] - n['t0']:g} s of random bytes at {n['bytes_per_second']:,.0f} B/s (seed "
                     f"{n['seed']}): {n['bytes']:,} bytes, {n['frames']:,} frames received; receiver FIFO full "
                     f"{n['receiver_fifo_full']} times")
        lines.append(f"  refusals     {n['refused_total']:,} (" + ", ".join(f"{k} {v:,}" for k, v in n["refused"].items())
                     + f"), applied {n['applied']}, unaccounted {n['unaccounted']}; loop busy at most "
                     f"{s['busy_cycles_max']} of {s['period_cycles']} cycles")
    if not s.get("ok", True):
        lines.append(f"  BOARD FAILED {s['board_failure']}")
    return lines
