"""Input saturation (3.19): u = sat(u_raw) with |u| <= u_max."""
from __future__ import annotations

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import clamp, fmt, param, real


def build(u_raw, u_max):
    """u_max: a number, or a tunable's symbol (the bound then read from the state)."""
    block = ir.Block("saturation", f"saturation (3.19), |u| <= {fmt(u_max)}")
    limit = float(u_max) if isinstance(u_max, (int, float)) else param(block, "limit", u_max)
    u = block.assign(real("u"), clamp(u_raw, limit))
    return block, u


def build_vector(u_raw, limits):
    """Per-input saturation (2.29), |u_i| <= beta_i."""
    block = ir.Block("saturation", f"saturation (2.29), beta = {list(limits)}")
    return block, [block.assign(real(f"u_{i}"), clamp(r, float(b))) for i, (r, b) in enumerate(zip(u_raw, limits))]
