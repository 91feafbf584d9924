"""Blocks: the shared pieces of every LNOC controller.

Each block module has one `build(...)` that returns an `ir.Block` (signals and
next-state expressions).  The Python reference and the C are both derived from
those expressions, so the two cannot disagree about what a block computes.
"""
