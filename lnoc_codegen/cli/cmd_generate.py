"""lnoc generate: emit <name>.h/.c (and the intermediate form) for an example."""
from __future__ import annotations

from pathlib import Path

from lnoc_codegen.backends.c import CConfig
from lnoc_codegen.cli.common import add_example, add_json, info, print_json
from lnoc_codegen.design import check
from lnoc_codegen.errors import CheckFailed
from lnoc_codegen.examples import load


def register(sub) -> None:
    p = sub.add_parser("generate", help="generate the controller's C code")
    add_example(p)
    p.add_argument("--out", type=Path, default=None, help="output directory (default build/<example>/gen)")
    p.add_argument("--real", choices=("float", "double"), default="float",
                   help="default scalar type of LNOC_REAL (default float)")
    p.add_argument("--no-cse", action="store_true", help="disable common-subexpression elimination")
    p.add_argument("--dump", action="store_true", help="print the intermediate form (StepProgram JSON) and stop")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.sil.build import generate

    model = load(args.example, seed=args.seed)
    design = check(model)
    if not design.ok:
        raise CheckFailed("design check failed:\n" + design.text())
    gen = generate(model, args.out, CConfig(real=args.real, cse=not args.no_cse))
    if args.dump:
        print((gen.out_dir / f"{model.name}.json").read_text())
        return 0
    if args.json:
        print_json({"example": args.example, "files": [str(gen.h_file), str(gen.c_file)], "flops": gen.flops,
                    "hash": gen.program.meta["hash"], "design": design.to_dict()})
    else:
        print(f"generated {gen.h_file} and {gen.c_file} (model hash {gen.program.meta['hash']}, "
              f"{gen.flops['total']} FLOPs per step)")
        info(design.text())
    return 0
