"""Writing the generated files: each model's directory appears whole or not at all.

`atomic_dir(final)` gives a temporary directory beside `final` to write into; when the block
ends without an error it becomes `final` by a rename (files already in an existing `final`
that this generation did not write are kept), else it is removed and `final` is left as it
was: a full disk or an interrupted run never leaves a half-written model directory.  An
OSError names the file as it would have been in `final`."""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path


@contextlib.contextmanager
def naming(path):
    """An OSError inside the block names `path` when it names no file: a full disk fails when
    buffered bytes are written (at a flush or a close), where Python's error has no file name."""
    try:
        yield
    except OSError as exc:
        if not exc.filename:
            exc.filename = str(path)
        raise


def write_text(path: Path, text: str) -> None:
    """path.write_text(text), an OSError naming the file."""
    with naming(path):
        Path(path).write_text(text)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_dir(final: Path):
    final = Path(final)
    tmp = None
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".part", dir=final.parent))
        os.chmod(tmp, (final.stat().st_mode & 0o7777) if final.is_dir() else 0o777 & ~_umask())
        yield tmp
        _install(tmp, final)
        tmp = None
    except OSError as exc:
        if tmp is not None and exc.filename and str(exc.filename).startswith(str(tmp)):
            exc.filename = str(final) + str(exc.filename)[len(str(tmp)):]
        elif exc.filename is None or (tmp is None and ".part" in str(exc.filename)):
            exc.filename = str(final)
        raise
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _install(tmp: Path, final: Path) -> None:
    if not final.exists():
        os.rename(tmp, final)
        return
    if not final.is_dir():
        raise NotADirectoryError(20, "Not a directory", str(final))
    old = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
    os.rmdir(old)
    os.rename(final, old)
    os.rename(tmp, final)
    for entry in old.iterdir():              # what the directory held that this generation did not write
        if not (final / entry.name).exists():
            os.rename(entry, final / entry.name)
    shutil.rmtree(old, ignore_errors=True)
