"""Input saturation (3.19): u = sat(u_raw) with |u| <= u_max."""
from __future__ import annotations

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import clamp, real


def build(u_raw, u_max: float):
    block = ir.Block("saturation", f"saturation (3.19), |u| <= {u_max:g}")
    u = block.assign(real("u"), clamp(u_raw, float(u_max)))
    return block, u
