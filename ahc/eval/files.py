"""Atomic file writes for RUN/eval/ and RUN/export/: a reader never sees a torn file."""

from __future__ import annotations

import os
import pathlib
import tempfile
from collections.abc import Callable


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: pathlib.Path, write: Callable[[pathlib.Path], object]) -> None:
    """``write(tmp)`` into a temp file beside ``path``, then rename it over ``path``.

    The temp file gets the permissions a plain ``open(path, "w")`` would (mkstemp's are 0600).
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = pathlib.Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
    finally:
        tmp_path.unlink(missing_ok=True)


def atomic_write_text(path: pathlib.Path, text: str) -> None:
    atomic_write(path, lambda p: p.write_text(text))
