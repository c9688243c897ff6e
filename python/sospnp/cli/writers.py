"""Output files that never lose data. A result is written to a temporary file in the output's
folder, flushed to disk (fsync) and then renamed over the output (os.replace, atomic on POSIX and
Windows): a failed or interrupted write leaves the previous file as it was. An output that is the
input, or that exists (without ``--force``), is refused before anything is solved; the name is
used exactly as given (``np.savez(path)`` would append ``.npz`` to ``OUT.NPZ``)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable

from .errors import Failure, UsageError


def _same_file(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)  # hard links, case-insensitive file systems
    except OSError:  # one of them does not exist
        return False


def check_output(out: Path, inputs: list[Path], force: bool) -> None:
    """Refuse ``out`` if it is one of ``inputs``, a folder, in a missing folder, or exists
    without ``force`` (a UsageError naming it)."""
    for i in inputs:
        if i is not None and _same_file(out, i):
            raise UsageError(
                f"{out}: the output is the input file {i}; writing it would replace "
                "the problems with the results: choose another output name"
            )
    if out.is_dir():
        raise UsageError(f"{out}: is a folder; give the output file's name")
    parent = out.parent
    if not parent.is_dir():
        raise UsageError(f"{out}: the output folder {parent} does not exist")
    if out.exists() and not force:
        raise UsageError(f"{out}: exists; pass --force to replace it")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(out: Path, write: Callable[[BinaryIO], None]) -> None:
    """``write(f)`` into a temporary file next to ``out``, fsync, then rename it to ``out``; on
    any error (or Ctrl-C) the temporary file is removed and ``out`` is untouched. A failed write
    is a Failure naming ``out``."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent)
    except OSError as exc:  # a read-only folder, ...
        raise Failure(f"{out}: cannot write in {out.parent} ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 -> what open() would have made
        os.replace(tmp, out)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise Failure(
                f"{out}: cannot write it ({exc.strerror or exc}); the previous "
                "file, if any, is unchanged"
            ) from None
        raise
    if hasattr(os, "O_DIRECTORY"):  # the rename itself on disk (POSIX)
        try:
            dfd = os.open(out.parent, os.O_RDONLY | os.O_DIRECTORY)
        except OSError:
            return
        try:
            os.fsync(dfd)
        except OSError:
            pass
        finally:
            os.close(dfd)
