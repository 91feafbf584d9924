"""Stage 0: find the user's model.  A model reference is one of

    dc_motor                     a shipped example (lnoc_codegen/examples/dc_motor.py)
    path/to/plant.py             a file that defines build(seed: int = 0, **overrides) -> LnocModel
    path/to/plant.py:my_builder  another builder in that file
    package.module:function      a builder in an importable module

The model file's directory is on sys.path only while the file is imported and
its builder runs, so `import helper` of a sibling file works, and so does
`from . import helper` (the file is loaded as a module of a package made for
its directory).  Every failure is a ModelError naming the reference and the fix.
"""
from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib
import importlib.util
import inspect
import sys
import traceback
import types
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path

from lnoc_codegen.errors import LnocError, ModelError

SHIPPED_PACKAGE = "lnoc_codegen.examples"


@dataclass(frozen=True)
class ModelSource:
    """Where a model came from: enough to say so in the generated code and to regenerate it."""

    ref: str                 # the reference as the user wrote it
    module: types.ModuleType
    function: str
    path: Path | None        # the model file, when there is one
    file_hash: str           # sha256 of the model file (first 12 hex digits), '' without a file
    seed: int = 0
    sets: tuple[str, ...] = ()

    def command(self, subcommand: str = "generate", out: str | None = None) -> str:
        """The lnoc command line that rebuilds the same model."""
        words = ["lnoc", subcommand, _quote(self.ref)]
        if self.seed:
            words += ["--seed", str(self.seed)]
        for s in self.sets:
            words += ["--set", _quote(s)]
        if out:
            words += ["--out", _quote(out)]
        return " ".join(words)

    def resolve(self, ref: str) -> str:
        """A reference written inside this model (e.g. a variant's example), made absolute:
        a relative file path is relative to the model file's directory."""
        spec, _, func = ref.partition(":")
        if self.path is not None and spec.endswith(".py") and not Path(spec).is_absolute():
            return str(self.path.parent / spec) + (f":{func}" if func else "")
        return ref


def _quote(word: str) -> str:
    import shlex

    return shlex.quote(word)


def shipped_names() -> tuple[str, ...]:
    from lnoc_codegen.examples import NAMES, SYSTEM_NAMES

    return NAMES + tuple(n for n in SYSTEM_NAMES if importlib.util.find_spec(f"{SHIPPED_PACKAGE}.{n}") is not None)


def is_file_ref(spec: str) -> bool:
    return spec.endswith(".py") or "/" in spec or "\\" in spec


def load(ref, seed: int = 0, sets=(), **overrides):
    """The LnocModel a reference names, built with `seed` and the builder's keyword
    `overrides`, then the dotted `sets` ("law.T=0.01") applied; not yet validated.
    `model.source` records where it came from."""
    from lnoc_codegen.model import LnocModel, SystemModel

    if isinstance(ref, (LnocModel, SystemModel)):
        return apply_sets(ref, sets)
    if not isinstance(ref, (str, Path)) or not str(ref).strip():
        raise ModelError("model", f"{ref!r} is not a model reference",
                         "give a shipped example name, path/to/model.py, path/to/model.py:function "
                         "or package.module:function")
    ref = str(ref)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ModelError("--seed", f"{seed!r} is not a non-negative integer", "give a seed >= 0, e.g. 0")
    module, function, path, file_hash = _import_builder(ref)
    builder = getattr(module, function, None)
    if builder is None or not callable(builder):
        where = path.name if path else module.__name__
        raise ModelError(f"model {ref!r}", f"{where} defines no function {function}()",
                         f"define def {function}(seed: int = 0, **overrides) -> LnocModel in it, "
                         f"or name another one as {ref.partition(':')[0]}:FUNCTION")
    with _model_dir_on_path(path):
        try:
            model = _call_builder(builder, seed, overrides)
        except LnocError:
            raise
        except TypeError as exc:
            raise ModelError(f"model {ref!r}", f"{function}(seed={seed}, ...) failed: {user_frame(exc, path)}",
                             f"give it the signature {function}(seed: int = 0, **overrides)") from None
        except SystemExit as exc:      # sys.exit() in the model would end the tool with no word
            raise exit_error(ref, f"{function}()", exc, path) from None
        except Exception as exc:  # noqa: BLE001 - the user's code: report its own line
            raise ModelError(f"model {ref!r}", f"{function}() raised {user_frame(exc, path)}",
                             "correct the model file") from None
    if not isinstance(model, (LnocModel, SystemModel)):
        raise ModelError(f"model {ref!r}", f"{function}() returned {type(model).__name__}, not an LnocModel",
                         "return lnoc_codegen.model.LnocModel(...) from it")
    model.source = ModelSource(ref, module, function, path, file_hash, seed, tuple(sets))
    return apply_sets(model, sets)


def _call_builder(builder, seed, overrides):
    try:
        params = inspect.signature(builder).parameters
    except (TypeError, ValueError):
        params = {}
    if "seed" in params or any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return builder(seed=seed, **overrides)
    if seed or overrides:
        raise ModelError("model", f"{builder.__name__}() takes no seed or overrides",
                         "give it the signature (seed: int = 0, **overrides)")
    return builder()


def _import_builder(ref: str):
    spec, colon, function = ref.partition(":")
    function = function or "build"
    if colon and not function.isidentifier():
        raise ModelError(f"model {ref!r}", f"{function!r} is not a function name", "write FILE.py:function")
    if not colon and spec in shipped_names():
        module = importlib.import_module(f"{SHIPPED_PACKAGE}.{spec}")
        return module, function, Path(module.__file__), _hash_file(Path(module.__file__))
    if is_file_ref(spec):
        path = Path(spec)
        module = _import_file(ref, path)
        return module, function, path.resolve(), _hash_file(path)
    if not colon:
        raise ModelError("model", f"unknown model {ref!r}",
                         f"give a shipped example ({', '.join(shipped_names())}), a model file path/to/model.py, "
                         "or package.module:function")
    try:
        module = importlib.import_module(spec)
    except ModuleNotFoundError as exc:
        raise ModelError(f"model {ref!r}", f"cannot import {spec}: {exc}",
                         "check the module name, or give a file path/to/model.py") from None
    except SystemExit as exc:
        raise exit_error(ref, f"importing {spec}", exc, None) from None
    except Exception as exc:  # noqa: BLE001
        raise ModelError(f"model {ref!r}", f"importing {spec} raised {user_frame(exc, None)}",
                         "correct the module") from None
    path = Path(module.__file__) if getattr(module, "__file__", None) else None
    return module, function, path, _hash_file(path) if path else ""


def _import_file(ref: str, path: Path):
    if not path.exists():
        raise ModelError(f"model {ref!r}", f"{path} does not exist",
                         "give the path of a model file (relative to the current directory) or a shipped example")
    if not path.is_file() or path.suffix != ".py":
        raise ModelError(f"model {ref!r}", f"{path} is not a Python file", "give a .py file that defines build()")
    path = path.resolve()
    package = _package_for(path.parent)
    name = f"{package}.{_identifier(path.stem)}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = package
    sys.modules[name] = module
    with _model_dir_on_path(path):
        try:
            spec.loader.exec_module(module)
        except LnocError:
            sys.modules.pop(name, None)
            raise
        except SyntaxError as exc:
            sys.modules.pop(name, None)
            raise ModelError(f"model {ref!r}", f"syntax error at {Path(exc.filename or path).name}:{exc.lineno}: "
                             f"{exc.msg}", "correct the model file") from None
        except SystemExit as exc:       # a script-like file
            sys.modules.pop(name, None)
            raise exit_error(ref, "importing it", exc, path) from None
        except BaseException as exc:  # noqa: BLE001
            sys.modules.pop(name, None)
            if not isinstance(exc, Exception):      # Ctrl-C, a caller's timeout: not the file's error
                raise
            raise ModelError(f"model {ref!r}", f"importing it raised {user_frame(exc, path)}",
                             "correct the model file") from None
    return module


def exit_error(ref, what: str, exc: SystemExit, path: Path | None) -> ModelError:
    """sys.exit() called by a model file: an error naming the file and the line."""
    where = user_frame(exc, path).partition(" at ")[2] or (path.name if path is not None else str(ref))
    return ModelError(f"model {ref!r}", f"{what} called sys.exit({exc.code!r}) at {where}",
                      "a model file defines build() and returns the model; remove the exit")


def _package_for(directory: Path) -> str:
    """A package named after the directory, so relative imports of siblings work."""
    name = "_lnoc_model_" + hashlib.sha256(str(directory).encode()).hexdigest()[:10]
    if name not in sys.modules:
        pkg = types.ModuleType(name)
        pkg.__path__ = [str(directory)]
        pkg.__package__ = name
        sys.modules[name] = pkg
    return name


def _identifier(stem: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in stem)
    return out if out and not out[0].isdigit() else f"m_{out}"


@contextlib.contextmanager
def _model_dir_on_path(path: Path | None):
    if path is None:
        yield
        return
    d = str(path.parent)
    sys.path.insert(0, d)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(d)


def _hash_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


def user_frame(exc: BaseException, path: Path | None) -> str:
    """`Kind: message at file.py:line` with the deepest frame in the user's directory
    (the model file's own line, not lnoc's)."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = ""
    if path is not None:
        mine = [f for f in frames if Path(f.filename).resolve().parent == path.parent]
        if mine:
            f = mine[-1]
            where = f" at {Path(f.filename).name}:{f.lineno}" + (f" ({f.line.strip()})" if f.line else "")
    elif frames:
        f = frames[-1]
        where = f" at {Path(f.filename).name}:{f.lineno}"
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}{': ' + msg if msg else ''}{where}"


# --set FIELD=VALUE ----------------------------------------------------------------


def parse_set(text: str) -> tuple[list[str], object]:
    """'law.T=0.01' -> (['law', 'T'], 0.01).  Values are Python literals (numbers,
    lists, True/False, None, quoted strings); a bare word is a string."""
    if not isinstance(text, str) or "=" not in text:
        raise ModelError("--set", f"{text!r} is not FIELD=VALUE", "write e.g. --set law.T=0.01")
    key, _, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ModelError("--set", f"{text!r} names no field", "write e.g. --set law.T=0.01")
    if raw == "":
        raise ModelError(f"--set {key}", "has no value", f"write {key}=VALUE")
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        if not raw.replace("_", "").replace("-", "").isalnum():
            raise ModelError(f"--set {key}", f"{raw!r} is not a number, a list or a word",
                             "give a Python literal, e.g. 0.01, [4, 9], implicit") from None
        value = raw
    return parts, value


def apply_sets(model, sets):
    """Apply dotted overrides to a built model, in place; returns the model."""
    for text in sets or ():
        parts, value = parse_set(text)
        _set(model, parts, value, ".".join(parts))
    return model


def _set(obj, parts, value, key):
    *path, last = parts
    for i, part in enumerate(path):
        obj = _child(obj, part, ".".join(parts[: i + 1]), key)
    current = _child(obj, last, key, key)
    _check_type(key, current, value)
    if isinstance(obj, dict):
        obj[_dict_key(obj, last)] = value
    elif isinstance(obj, list):
        obj[int(last)] = value
    else:
        setattr(obj, last, value)


def _dict_key(d: dict, part: str):
    if part in d:
        return part
    if part.lstrip("-").isdigit() and int(part) in d:
        return int(part)
    return None


def _child(obj, part, where, key):
    if isinstance(obj, dict):
        k = _dict_key(obj, part)
        if k is None:
            raise ModelError(f"--set {key}", f"{where} names no field (there are {sorted(map(str, obj))})",
                             f"use one of {', '.join(sorted(map(str, obj)))}")
        return obj[k]
    if isinstance(obj, (list, tuple)):
        if not (part.isdigit() and int(part) < len(obj)):
            raise ModelError(f"--set {key}", f"{where}: index {part} is outside 0..{len(obj) - 1}",
                             f"give an index below {len(obj)}")
        if isinstance(obj, tuple):
            raise ModelError(f"--set {key}", f"{where} is a fixed tuple", "set the whole field instead")
        return obj[int(part)]
    if is_dataclass(obj):
        names = [f.name for f in fields(obj) if f.name not in ("doc", "source")]
        if part not in names:
            raise ModelError(f"--set {key}", f"{type(obj).__name__} has no field {part!r}",
                             f"use one of {', '.join(names)}")
        return getattr(obj, part)
    raise ModelError(f"--set {key}", f"{where.rsplit('.', 1)[0]} is a value, not a group of fields",
                     "set it as a whole")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_type(key, current, value):
    import sympy as sp

    if current is None or isinstance(current, sp.Basic) and current.is_number:
        if current is None or _is_number(value):
            return
    if _is_number(current):
        if not _is_number(value):
            raise ModelError(f"--set {key}", f"expects a number, got {value!r}", f"write e.g. {key}={current!r}")
    elif isinstance(current, bool):
        if not isinstance(value, bool):
            raise ModelError(f"--set {key}", f"expects True or False, got {value!r}", f"write {key}=True")
    elif isinstance(current, str):
        if not isinstance(value, str):
            raise ModelError(f"--set {key}", f"expects a word, got {value!r}", f"write e.g. {key}={current}")
    elif isinstance(current, (list, tuple)):
        if not isinstance(value, (list, tuple)):
            raise ModelError(f"--set {key}", f"expects a list of {len(current)}, got {value!r}",
                             f"write e.g. {key}={list(current)!r}".replace(" ", ""))
    elif isinstance(current, dict) or is_dataclass(current) or isinstance(current, sp.Basic):
        raise ModelError(f"--set {key}", f"is a {type(current).__name__}, which --set cannot write",
                         "set one of its fields (FIELD.SUBFIELD=VALUE), or change the model file")
