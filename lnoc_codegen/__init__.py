"""lnoc: learning and near-optimal control, from a symbolic model to fixed-step C."""

__version__ = "0.1.0"
