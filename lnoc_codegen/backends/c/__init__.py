"""The C99 backend: float or double through LNOC_REAL, avr-gcc and gcc."""
from lnoc_codegen.backends.c.config import CConfig
from lnoc_codegen.backends.c.emit import emit

__all__ = ["CConfig", "emit"]
