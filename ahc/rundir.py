"""The run directory: its layout, atomic checkpoints and the per-iteration metrics CSV.

RUN/
  .hydra/            composed config, overrides (written by Hydra)
  train.log          log lines (Hydra's job logging)
  metrics.csv        one row per iteration
  segments.pt        the last finished command segments (gate calibration), with each checkpoint
  tb/                TensorBoard events
  curriculum/        snapshots of the curriculum state over training
  checkpoints/       iter_XXXXXX.pt (periodic) and latest.pt, each written atomically
  eval/              `ahc eval` results
"""

from __future__ import annotations

import csv
import io
import math
import os
import pathlib
import tempfile
from collections.abc import Mapping

import torch

from ahc.errors import RunDirError, WriteError, brief

LATEST = "latest.pt"


class RunDir:
    """Paths inside one run folder."""

    def __init__(self, root: str | os.PathLike):
        self.root = pathlib.Path(root)

    checkpoints = property(lambda self: self.root / "checkpoints")
    curriculum = property(lambda self: self.root / "curriculum")
    metrics = property(lambda self: self.root / "metrics.csv")
    segments = property(lambda self: self.root / "segments.pt")
    tensorboard = property(lambda self: self.root / "tb")
    eval = property(lambda self: self.root / "eval")
    hydra = property(lambda self: self.root / ".hydra")

    def require(self) -> RunDir:
        """The folder exists and is a folder, or a one-line :class:`RunDirError`."""
        if self.root.exists() and not self.root.is_dir():
            raise RunDirError(
                f"{self.root}: a file, not a run folder (the folder ahc train wrote: runs/<run>)"
            )
        if not self.root.is_dir():
            raise RunDirError(f"{self.root}: no such run folder")
        return self

    def make(self) -> RunDir:
        for d in (self.checkpoints, self.curriculum):  # tb/ is the TensorBoard logger's
            d.mkdir(parents=True, exist_ok=True)
        return self

    def checkpoint_path(self, name: str | None = None) -> pathlib.Path:
        """``name`` may be None (latest), an iteration number, or a file name in checkpoints/."""
        if name is None or name == "latest":
            return self.checkpoints / LATEST
        if str(name).isdigit():
            return self.checkpoints / f"iter_{int(name):06d}.pt"
        return self.checkpoints / str(name)


# What Hydra and Trainer.__init__ put into a fresh run folder before the first iteration.
STUB_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml", "train.log")
STUB_DIRS = (".hydra", "checkpoints", "curriculum", "tb")


def remove_stub(root: str | os.PathLike) -> None:
    """Remove a run folder that a failed start left with nothing of a run in it.

    Only a folder holding nothing but what a start makes (Hydra's files, train.log, empty folders,
    an empty TensorBoard file) is removed; one with anything else, a user's file included, stays
    as it is.
    """
    root = pathlib.Path(root)
    if not root.is_dir():
        return
    entries = sorted(root.rglob("*"), key=lambda p: len(p.parts), reverse=True)
    for p in entries:
        rel = p.relative_to(root).as_posix()
        stub = rel in STUB_FILES or rel in STUB_DIRS or rel.startswith("tb/events.out.tfevents.")
        if not stub:
            return
    for p in entries:  # deepest first: files, then the folders they emptied
        p.rmdir() if p.is_dir() else p.unlink()
    root.rmdir()


def atomic_save(obj, path: pathlib.Path) -> None:
    """torch.save into a temp file in the same folder, fsync, then rename over ``path``.

    A crash at any point leaves either the old file or the new one, never a torn one. The bytes
    are serialised first, so that a write the file system refuses (a full disk, a folder made
    read-only) is a :class:`WriteError` naming the OS's reason, not torch's "unexpected pos".
    """
    buf = io.BytesIO()
    torch.save(obj, buf)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getbuffer())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None:
            pathlib.Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise WriteError(f"{path}: cannot write ({exc.strerror or brief(exc)})") from None
        raise


def load_checkpoint(run: RunDir, name: str | None = None, map_location="cpu") -> dict:
    """Load a checkpoint of ``run`` or raise a one-line :class:`RunDirError`."""
    run.require()
    path = run.checkpoint_path(name)
    if not path.is_file():
        raise RunDirError(
            f"{run.root}: no checkpoint {path.name} in {run.checkpoints.relative_to(run.root)}/"
        )
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as exc:  # torch raises many types for a torn or foreign file
        raise RunDirError(f"{path}: corrupt checkpoint ({brief(exc)})") from None
    if not isinstance(ckpt, dict) or "iteration" not in ckpt:
        raise RunDirError(f"{path}: not an ahc checkpoint")
    return ckpt


class MetricsCSV:
    """Append-only metrics.csv; on resume, rows after the checkpoint's iteration are dropped."""

    def __init__(self, path: pathlib.Path, *, resume_from: int | None = None):
        self.path = path
        self.fields: list[str] | None = None
        if resume_from is not None and path.is_file():
            header, kept = _complete_rows(path, resume_from)
            self.fields = header
            tmp = path.with_suffix(".csv.tmp")
            with tmp.open("w", newline="") as f:
                if header:
                    w = csv.writer(f)
                    w.writerow(header)
                    w.writerows(kept)
            os.replace(tmp, path)
        elif path.is_file():
            path.unlink()

    def write(self, row: Mapping[str, float]) -> None:
        new = self.fields is None
        if new:
            self.fields = list(row.keys())
        text = io.StringIO(newline="")
        w = csv.DictWriter(text, fieldnames=self.fields, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow({k: _fmt(row.get(k, math.nan)) for k in self.fields})
        append_whole(self.path, text.getvalue().encode())


def append_whole(path: pathlib.Path, data: bytes) -> None:
    """Append ``data`` to ``path`` whole or not at all: a write the file system refuses part way
    (a full disk) is cut off again, and raised as a :class:`WriteError`."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as exc:
        raise WriteError(f"{path}: cannot write ({exc.strerror or brief(exc)})") from None
    try:
        start = os.lseek(fd, 0, os.SEEK_END)
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(fd, view) :]
        except OSError as exc:
            os.ftruncate(fd, start)  # no torn row: the file ends where it ended
            raise WriteError(f"{path}: cannot write ({exc.strerror or brief(exc)})") from None
    finally:
        os.close(fd)


def _complete_rows(path: pathlib.Path, last: int) -> tuple[list[str] | None, list[list[str]]]:
    """The header and the whole rows up to iteration ``last``, as written.

    A process killed (``kill -9``, OOM, a node lost) while appending leaves a torn last line, and
    rows after its last checkpoint: both go, so the resumed run appends to a well-formed file.
    """
    with path.open(newline="") as f:
        text = f.read()
    text = text[: text.rfind("\n") + 1]  # only lines the writer finished
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows or "iteration" not in rows[0]:
        return None, []
    header, col = rows[0], rows[0].index("iteration")
    kept = []
    for r in rows[1:]:
        try:
            whole = len(r) == len(header) and int(float(r[col])) <= last
        except ValueError:
            whole = False
        if whole:
            kept.append(r)
    return header, kept


def remove_temp_files(run: RunDir) -> None:
    """Temp files of atomic writes that a killed process left (``.latest.pt.*.tmp``, …)."""
    for folder in (run.checkpoints, run.curriculum):
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
    run.metrics.with_suffix(".csv.tmp").unlink(missing_ok=True)


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else str(v))
    return str(v)
