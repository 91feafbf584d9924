"""lnoc generate: emit <name>.h/.c, the intermediate form and the interface description."""
from __future__ import annotations

import json

from pathlib import Path

from host_tools.cli.common import add_example, add_json, info, load_model, print_json, stdout
from lnoc_codegen.backends.c import CConfig
from lnoc_codegen.errors import CheckFailed


def register(sub) -> None:
    p = sub.add_parser("generate", help="generate the controller's C code")
    add_example(p, nargs="*")
    p.add_argument("--all", action="store_true", help="every shipped example (instead of MODEL)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default build/<name>/gen; with several models, OUT/<name>)")
    p.add_argument("--real", choices=("float", "double"), default="float",
                   help="default scalar type of LNOC_REAL (default float)")
    p.add_argument("--no-cse", action="store_true", help="disable common-subexpression elimination")
    p.add_argument("--dump", action="store_true", help="print the intermediate form (StepProgram JSON) and stop")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import time

    from lnoc_codegen.errors import ModelError
    from lnoc_codegen.loader import shipped_names

    refs = list(args.example)
    if args.all and refs:
        raise ModelError("MODEL", "both --all and models were given", "give models or --all, not both")
    if args.all:
        refs = list(shipped_names())
    if not refs:
        raise ModelError("MODEL", "no model given", "name a model (a shipped name or path/to/model.py) or --all")
    if len(refs) > 1 and (args.dump or args.json):
        raise ModelError("--dump" if args.dump else "--json", "works with one model", "name one model")
    if len(refs) > 1 and args.sets:
        raise ModelError("--set", "applies to one model's fields, and the models differ", "name one model with --set")
    if len(refs) > 1 and args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ModelError("--out", f"{args.out} is a file; several models go to OUT/<name>", "give a directory")
    t0 = time.perf_counter()
    for ref in refs:
        out = args.out / _stem(ref) if (args.out is not None and len(refs) > 1) else args.out
        code = _generate_one(args, ref, out)
        if code:
            return code
    if len(refs) > 1:
        info(f"generated {len(refs)} models in {time.perf_counter() - t0:.2f} s")
    return 0


def _stem(ref: str) -> str:
    return Path(ref.split(":")[0]).stem


def _generated_system(args, ref: str, model, gen, design) -> int:
    if args.dump:
        print(json.dumps([json.loads(c.json_file.read_text()) for c in gen.codes], indent=1), file=stdout())
        return 0
    if args.json:
        print_json({"example": ref, "model": model.name, "design": design.to_dict(),
                    "controllers": [{"name": c.program.name, "files": [str(c.h_file), str(c.c_file),
                                                                      str(c.interface_file)],
                                     "flops": c.flops, "hash": c.program.meta["hash"]} for c in gen.codes]})
        return 0
    print(f"generated {len(gen.codes)} controllers of {model.name} in {gen.out_dir} (model hash "
          f"{gen.codes[0].program.meta['hash']}):")
    for c in gen.codes:
        print(f"  {c.h_file.name} and {c.c_file.name}: {c.flops['total']} FLOPs per step")
    if len(args.example) <= 1 and not args.all:
        info(design.text())
    return 0


def _generate_one(args, ref: str, out) -> int:
    from lnoc_codegen import api

    from lnoc_codegen.compose import programs

    model = load_model(args, ref)
    progs = programs(model)   # composed once, for the check and the emission
    design = api.check(model, progs)
    if not design.ok:
        raise CheckFailed("design check failed:\n" + design.text())
    gen = api.generate(model, out, config=CConfig(real=args.real, cse=not args.no_cse),
                       out_hint=str(out) if out is not None else None, programs=progs)
    if isinstance(gen, api.GeneratedSystem):   # one controller per agent
        return _generated_system(args, ref, model, gen, design)
    if args.dump:
        print(gen.json_file.read_text(), file=stdout())
        return 0
    if args.json:
        print_json({"example": ref, "model": model.name,
                    "files": [str(gen.h_file), str(gen.c_file), str(gen.interface_file)], "flops": gen.flops,
                    "hash": gen.program.meta["hash"], "design": design.to_dict()})
    else:
        print(f"generated {gen.h_file} and {gen.c_file} (model hash {gen.program.meta['hash']}, "
              f"{gen.flops['total']} FLOPs per step)")
        if len(args.example) <= 1 and not args.all:
            info(design.text())
    return 0
