"""Names that reach the generated C: ASCII C identifiers that are not keywords.

Python's str.isidentifier() accepts letters beyond ASCII ("mötor"), which C compilers and
make refuse later, and C's own words ("double"), which the compiler refuses; the generated
header is also included from C++ (an Arduino sketch), so C++'s words are refused too."""
from __future__ import annotations

import re

from lnoc_codegen.errors import ModelError

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

# C11 and C++17 keywords (and the alternative operator spellings of C++)
KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline int
    long register restrict return short signed sizeof static struct switch typedef union unsigned void
    volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert
    _Thread_local alignas alignof and and_eq asm bitand bitor bool catch char16_t char32_t class compl
    constexpr const_cast decltype delete dynamic_cast explicit export false friend mutable namespace new
    noexcept not not_eq nullptr operator or or_eq private protected public reinterpret_cast static_assert
    static_cast template this thread_local throw true try typeid typename using virtual wchar_t xor xor_eq
""".split())


def is_c_identifier(name) -> bool:
    return isinstance(name, str) and _IDENTIFIER.match(name) is not None and name not in KEYWORDS


def check_c_identifier(field: str, name, example: str, lower: bool = False) -> str:
    """`name`, or a ModelError naming `field`: not an ASCII C identifier, a C/C++ keyword, or
    (with `lower`) not lower case."""
    if not isinstance(name, str) or _IDENTIFIER.match(name) is None:
        why = "has letters outside ASCII" if isinstance(name, str) and name.isidentifier() else \
            "is not a C identifier"
        raise ModelError(field, f"{name!r} {why} (C names are [A-Za-z_][A-Za-z0-9_]*)", f"use e.g. {example!r}")
    if name in KEYWORDS:
        raise ModelError(field, f"{name!r} is a C or C++ keyword", f"use another name, e.g. {example!r}")
    if lower and not name.islower():
        raise ModelError(field, f"{name!r} is not lower case", f"use e.g. {example!r}")
    return name
