"""The run folder: its paths, its one-writer lock, atomic sealed checkpoints and metrics.csv.

The layout and the rules a checkpoint and metrics.csv must meet: `docs/design.md` §4.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import functools
import hashlib
import io
import logging
import math
import os
import pathlib
import re
import struct
import tempfile
import threading
import time
from collections.abc import Mapping

import torch

from ahc.errors import RunDirError, WriteError, brief

log = logging.getLogger("ahc.run")

LATEST = "latest.pt"
PERIODIC = re.compile(r"iter_(\d+)\.pt")
# A checkpoint without its per-env state (ahc.portable), marked by its entry "portable": True.
PORTABLE = "portable.pt"
LOCK = ".ahc.lock"


def _numbered_name(iteration: int) -> str:
    """A periodic checkpoint's or a curriculum snapshot's file name (PERIODIC reads it back)."""
    return f"iter_{int(iteration):06d}.pt"


def _numbered(folder: pathlib.Path) -> list[tuple[int, pathlib.Path]]:
    """(iteration, path) of the iter_NNNNNN.pt files in ``folder`` (none where it is missing)."""
    if not folder.is_dir():
        return []
    found = [(PERIODIC.fullmatch(p.name), p) for p in folder.iterdir()]
    return [(int(m[1]), p) for m, p in found if m and p.is_file()]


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
    policy = property(lambda self: self.root / "policy.pt")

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

    def checkpoint_path(self, name: str | int | None = None) -> pathlib.Path:
        """``name`` may be None (latest), an iteration number, or a file name in checkpoints/."""
        if name is None or name == "latest":
            return self.checkpoints / LATEST
        if str(name).isdigit():
            return self.checkpoints / _numbered_name(int(name))
        return self.checkpoints / str(name)

    def periodic_checkpoints(self) -> list[tuple[int, pathlib.Path]]:
        """(iteration, path) of every iter_*.pt, newest first."""
        return sorted(_numbered(self.checkpoints), reverse=True)

    def snapshot_path(self, iteration: int) -> pathlib.Path:
        return self.curriculum / _numbered_name(iteration)

    def drop_snapshots_after(self, iteration: int) -> None:
        """Remove the curriculum snapshots of iterations after ``iteration``: a run resumed from
        it drops what was logged after it (as metrics.csv's rows), lest a stretch the checkpoint
        never saw stay among the new one's snapshots."""
        for it, path in _numbered(self.curriculum):
            if it > iteration:
                path.unlink(missing_ok=True)

    def has_checkpoint(self) -> bool:
        return (
            self.checkpoint_path("latest").is_file()
            or bool(self.periodic_checkpoints())
            or self.checkpoint_path(PORTABLE).is_file()
        )

    def holds_run(self) -> str | None:
        """What marks the folder as holding a run already (a file of one), or None."""
        for rel in (".hydra/config.yaml", "metrics.csv"):
            if (self.root / rel).is_file():
                return rel
        if self.checkpoints.is_dir() and any(self.checkpoints.glob("*.pt")):
            return "checkpoints/"
        return None


# What Hydra and Trainer.__init__ put into a fresh run folder before the first iteration.
STUB_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml", "train.log", LOCK)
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


# ---------------------------------------------------------------------- one writer per folder

# Set in the environment of the ranks a job starts (ahc.launch.start_ranks): the folder that job
# holds for them, so that rank 0 writes into it without locking it a second time.
HELD_FOR_RANKS = "AHC_RUN_LOCK_HELD"
# How long a refused writer waits for the holder to write its PID into the lock file (it does so
# right after it takes the lock).
HOLDER_WAIT_S = 0.5


class RunInUse(RunDirError):
    """The run folder is locked by another process."""


class RunLock:
    """The advisory lock (``flock``) on ``RUN/.ahc.lock`` that makes one process the writer of a
    run folder; a second writer is refused with the holder's PID and command (`docs/design.md` §4).

    Re-entrant within one process; a process forked from the holder drops its copy. Use as a
    context manager, or :meth:`release`.
    """

    _held: dict[str, list] = {}  # this process's locks: folder -> [fd, holders]
    _mutex = threading.Lock()

    def __init__(self, key: str | None):
        self._key = key

    @classmethod
    def acquire(cls, root: str | os.PathLike, command: str) -> RunLock:
        """Lock the existing folder ``root`` for ``command`` (e.g. ``ahc eval``), or raise a
        one-line :class:`RunDirError` naming the process that holds it."""
        key = str(pathlib.Path(root).resolve())
        if os.environ.get(HELD_FOR_RANKS) == key:
            return cls(None)  # the job that started this rank holds it
        with cls._mutex:
            if key in cls._held:
                cls._held[key][1] += 1
                return cls(key)
            fd = _lock_file(key)
            if fd is None:
                return cls(None)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} {command}\n".encode(), 0)
            cls._held[key] = [fd, 1]
            return cls(key)

    def release(self) -> None:
        key, self._key = self._key, None
        if key is None:
            return
        with self._mutex:
            entry = self._held.get(key)
            if entry is None:
                return
            entry[1] -= 1
            if entry[1] == 0:
                del self._held[key]
                # Removed while still locked: whoever opened it meanwhile finds it gone after
                # locking it, and opens the new one (_lock_file).
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(key, LOCK))
                os.close(entry[0])  # closing drops the lock

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    @classmethod
    def _forget_in_child(cls) -> None:
        """In a forked child: close the inherited descriptors (without unlocking: the lock belongs
        to the parent's open file), so a child that outlives its parent does not keep the folder."""
        for fd, _ in cls._held.values():
            try:
                os.close(fd)
            except OSError:
                pass
        cls._held = {}
        cls._mutex = threading.Lock()


os.register_at_fork(after_in_child=RunLock._forget_in_child)


_owned = threading.local()


def owns_runs(fn):
    """Decorator of a command's function: the folders it locks with :func:`own` are released
    when it returns or raises (held from the point each is taken, after its input is checked)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        stack = _owned.__dict__.setdefault("stack", [])
        held: list[RunLock] = []
        stack.append(held)
        try:
            return fn(*args, **kwargs)
        finally:
            stack.remove(held)
            for lock in reversed(held):
                lock.release()

    return wrapper


def own(root: str | os.PathLike, command: str) -> RunLock:
    """Lock run folder ``root`` for ``command`` until the :func:`owns_runs` function calling this ends."""
    stack = _owned.__dict__.get("stack")
    if not stack:
        raise RuntimeError("ahc.rundir.own() outside a function decorated with @owns_runs")
    lock = RunLock.acquire(root, command)
    stack[-1].append(lock)
    return lock


def _lock_file(folder: str) -> int | None:
    """A descriptor of ``folder``/LOCK, locked; None where the file system has no locks;
    :class:`RunInUse` if another process holds it."""
    path = os.path.join(folder, LOCK)
    for _ in range(100):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RunDirError(
                f"{folder}: cannot write there: {exc.strerror} (its lock file {LOCK})"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                # A file system without locks (some network mounts): the folder cannot be
                # guarded, which is no reason to refuse the work.
                log.warning("%s: cannot lock %s (%s): a second writer would not be stopped", folder, LOCK,
                            exc.strerror)  # fmt: skip
                os.close(fd)
                return None
            holder = _holder(fd)
            os.close(fd)
            raise RunInUse(
                f"{folder}: in use by {holder}; one process writes a run folder at a time: wait for it "
                "to finish, or stop it (Ctrl-C) and run again"
            ) from None
        try:
            mine = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            mine = False
        if mine:
            return fd
        os.close(fd)  # the holder before removed it as it let go: lock the file there now
    raise RunDirError(f"{folder}: cannot take its lock file {LOCK} (it keeps being replaced)")


def _holder(fd: int) -> str:
    """``ahc train, PID 123`` from a held lock file, or ``another process``."""
    deadline = time.monotonic() + HOLDER_WAIT_S
    while True:
        try:
            text = os.pread(fd, 4096, 0).decode(errors="replace").strip()
        except OSError:
            text = ""
        pid, _, command = text.partition(" ")
        if pid.isdigit():
            return f"{command or 'a process'}, PID {pid}"
        if time.monotonic() > deadline:
            return "another process"
        time.sleep(0.05)


def held_for_this_rank(root: str | os.PathLike) -> bool:
    """Is ``root`` the folder that the job which started this rank holds for it?"""
    return os.environ.get(HELD_FOR_RANKS) == str(pathlib.Path(root).resolve())


def claim_new_folder(
    path: str | os.PathLike, command: str, *, suffix: bool, sweep: bool = False
) -> tuple[pathlib.Path, RunLock]:
    """Create (or take, if it holds no run) the folder of a new run, or of a sweep's runs
    (``sweep``), and lock it.

    ``suffix``: the name was generated (a timestamp), so a folder of that name already taken
    gives ``NAME_2``, ``NAME_3``, … instead; otherwise the user named it, and a folder that holds
    a run already is refused (one-line :class:`RunDirError`: continue it with ``resume=``).
    """
    base = pathlib.Path(path)
    for n in range(1, 10_000):
        folder = base if n == 1 else base.with_name(f"{base.name}_{n}")
        if suffix:
            try:
                folder.mkdir(parents=True)
            except FileExistsError:
                continue
        else:
            _refuse_a_run(folder, sweep)
            folder.mkdir(parents=True, exist_ok=True)
        try:
            lock = RunLock.acquire(folder, command)
        except RunInUse:
            if suffix:  # taken by another start between our mkdir and the lock
                continue
            raise
        if _run_in(folder, sweep) is None:
            return folder, lock
        lock.release()
        if not suffix:
            _refuse_a_run(folder, sweep)
    raise RunDirError(f"{base}: every name up to {base.name}_9999 is taken")


def _run_in(folder: pathlib.Path, sweep: bool) -> tuple[pathlib.Path, str] | None:
    """(a run folder, what marks it) in ``folder`` (a sweep's: in it or in a subfolder), or None."""
    if not folder.is_dir():
        return None
    found = RunDir(folder).holds_run()
    if found is not None:
        return folder, found
    if sweep:
        for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
            found = RunDir(sub).holds_run()
            if found is not None:
                return sub, found
    return None


def _refuse_a_run(folder: pathlib.Path, sweep: bool) -> None:
    hit = _run_in(folder, sweep)
    if hit is None:
        return
    run, found = RunDir(hit[0]), hit[1]
    if sweep:
        hint = "a new sweep needs a new folder: choose another hydra.sweep.dir"
    elif run.has_checkpoint():
        hint = f"continue it with `ahc train resume={folder}`, or choose another folder"
    else:
        hint = "it has no checkpoint to continue from: remove it, or choose another folder"
    raise RunDirError(f"{run.root}: holds a run already ({found}); {hint}")


# ---------------------------------------------------------------------- checkpoints


def atomic_save(obj, path: pathlib.Path, *, seal: bool = False) -> None:
    """torch.save into a temp file in the same folder, fsync, then rename over ``path``.

    A crash at any point leaves either the old file or the new one, never a torn one. ``seal``:
    end the file with its SHA-256 (:func:`_seal`), as checkpoints are. A write the file system
    refuses (a full disk, a read-only folder) is a :class:`WriteError` naming the OS's reason.
    """
    buf = io.BytesIO()
    torch.save(obj, buf)
    if seal:
        _seal(buf)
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


def save_checkpoint(state: dict, path: pathlib.Path) -> None:
    """Write a checkpoint atomically, sealed with its content hash."""
    atomic_save(state, path, seal=True)


# A checkpoint (a zip archive, torch's format) carries the SHA-256 of all its bytes before the
# hash as the archive's comment, which zip readers, torch's among them, skip: one flipped byte
# anywhere in the file is found before anything is unpickled.
SEAL_TAG = b"ahc-sha256:"
SEAL_LEN = len(SEAL_TAG) + 64
EOCD = struct.Struct("<4s4H2LH")  # zip's end-of-central-directory record, 22 bytes
EOCD_SIG = b"PK\x05\x06"
# Checkpoints from this version on are sealed (older ones load unchecked).
SEALED_SINCE_VERSION = 2
CHUNK = 1 << 20


def _seal(f) -> None:
    """Give the zip archive just written to ``f`` (empty comment) the comment SEAL_TAG + hex
    SHA-256 of every byte before it (its comment length included)."""
    f.flush()
    size = f.seek(0, os.SEEK_END)
    f.seek(size - EOCD.size)
    record = f.read(EOCD.size)
    if record[:4] != EOCD_SIG or record[-2:] != b"\0\0":
        raise RuntimeError("torch.save did not end the checkpoint with a zip record without comment")
    f.seek(size - 2)
    f.write(struct.pack("<H", SEAL_LEN))
    f.seek(0)
    digest = hashlib.sha256()
    while chunk := f.read(CHUNK):
        digest.update(chunk)
    f.write(SEAL_TAG + digest.hexdigest().encode())


def _check_seal(path: pathlib.Path) -> bool:
    """True if ``path`` carries a seal that matches its bytes, False if it carries none; a
    :class:`RunDirError` if the seal and the bytes differ (a damaged file)."""
    with path.open("rb") as f:
        size = f.seek(0, os.SEEK_END)
        if size < EOCD.size + SEAL_LEN:
            return False
        f.seek(size - SEAL_LEN - EOCD.size)
        record, tail = f.read(EOCD.size), f.read(SEAL_LEN)
        if not tail.startswith(SEAL_TAG):
            return False
        if record[:4] != EOCD_SIG or record[-2:] != struct.pack("<H", SEAL_LEN):
            raise RunDirError(
                f"{path}: damaged checkpoint (its zip record is not the one it was sealed with)"
            )
        digest, left = hashlib.sha256(), size - SEAL_LEN
        f.seek(0)
        while left > 0:
            chunk = f.read(min(CHUNK, left))
            if not chunk:
                break
            digest.update(chunk)
            left -= len(chunk)
    if digest.hexdigest().encode() != tail[len(SEAL_TAG) :]:
        raise RunDirError(
            f"{path}: damaged checkpoint (its bytes do not match the SHA-256 it was written with)"
        )
    return True


def read_checkpoint(path: pathlib.Path, map_location="cpu") -> dict:
    """One checkpoint file, its seal checked, or a one-line :class:`RunDirError`."""
    if not path.is_file():
        raise RunDirError(f"{path}: no such checkpoint")
    try:
        sealed = _check_seal(path)
        ckpt = torch.load(path, map_location=map_location, weights_only=False)
    except RunDirError:
        raise
    except Exception as exc:  # torch raises many types for a torn or foreign file
        raise RunDirError(f"{path}: corrupt checkpoint ({brief(exc)})") from None
    if not isinstance(ckpt, dict) or "iteration" not in ckpt:
        raise RunDirError(f"{path}: not an ahc checkpoint")
    version = ckpt.get("version", 0)
    if not sealed and isinstance(version, int) and version >= SEALED_SINCE_VERSION:
        raise RunDirError(f"{path}: damaged checkpoint (the SHA-256 it was written with is missing)")
    if isinstance(ckpt["iteration"], bool) or not isinstance(ckpt["iteration"], int) or ckpt["iteration"] < 0:
        raise RunDirError(f"{path}: damaged checkpoint (iteration {ckpt['iteration']!r})")
    return ckpt


def is_portable(ckpt: Mapping) -> bool:
    """Whether ``ckpt`` is a portable checkpoint (ahc.portable): no per-env state."""
    return ckpt.get("portable") is True


def find_checkpoint(
    run: RunDir, name: str | None = None, map_location="cpu", *, quiet: bool = False
) -> tuple[pathlib.Path, dict]:
    """(path, checkpoint) of checkpoint ``name`` of ``run``, or a one-line :class:`RunDirError`.

    ``latest`` (or None) is the newest complete checkpoint, portable.pt included, by the rules of
    `docs/design.md` §4; a fallback from latest.pt is said in one line (``quiet``: not said).
    """
    run.require()
    if name is not None and name != "latest":
        path = run.checkpoint_path(name)
        if not path.is_file():
            raise RunDirError(
                f"{run.root}: no checkpoint {path.name} in {run.checkpoints.relative_to(run.root)}/"
            )
        return path, read_checkpoint(path, map_location)
    notes: list[str] = []
    portable = run.checkpoint_path(PORTABLE)
    found: tuple[pathlib.Path, dict] | None
    carried: dict | None
    try:
        found = _newest_whole(run, map_location, notes)
    except RunDirError as exc:
        if not portable.is_file():
            raise
        found, carried = None, read_checkpoint(portable, map_location)
        if run.checkpoint_path("latest").is_file() or run.periodic_checkpoints():
            notes = [f"{exc}; using {PORTABLE} (iteration {carried['iteration']})"]
    else:
        carried = None
        if portable.is_file():
            try:
                newer = read_checkpoint(portable, map_location)
            except RunDirError as exc:
                notes.append(f"{exc}; not used")
            else:
                if newer["iteration"] > found[1]["iteration"]:
                    carried, notes = newer, []
    if not quiet:
        for note in notes:
            log.warning("%s", note)
    if carried is not None:
        return portable, carried
    assert found is not None  # set wherever portable.pt is not what was carried
    return found


def _newest_whole(run: RunDir, map_location, notes: list[str]) -> tuple[pathlib.Path, dict]:
    """The newest of latest.pt and the iter_*.pt that loads (:func:`find_checkpoint`); what the
    choice skipped goes to ``notes``."""
    latest = run.checkpoint_path("latest")
    periodic = run.periodic_checkpoints()
    try:
        ckpt = read_checkpoint(latest, map_location)
    except RunDirError as exc:
        if not latest.is_file() and not periodic:
            raise RunDirError(
                f"{run.root}: no checkpoint {LATEST} in {run.checkpoints.relative_to(run.root)}/"
            ) from None
        problem = "missing" if not latest.is_file() else str(exc).removeprefix(f"{latest}: ")
        first_error = None
        for _, path in periodic:
            try:
                found = read_checkpoint(path, map_location)
            except RunDirError as err:
                first_error = first_error or err
                continue
            notes.append(
                f"{latest}: {problem}; using {path.name} (iteration {found['iteration']}), "
                "the newest complete checkpoint"
            )
            return path, found
        if not latest.is_file():
            raise RunDirError(
                f"{run.root}: no complete checkpoint: {LATEST} is missing and {first_error}"
            ) from None
        raise exc from None
    for iteration, path in periodic:
        if iteration <= ckpt["iteration"]:
            break
        try:
            found = read_checkpoint(path, map_location)
        except RunDirError:
            continue
        notes.append(f"{latest}: at iteration {ckpt['iteration']}, {path.name} is newer; using it")
        return path, found
    return latest, ckpt


def load_checkpoint(run: RunDir, name: str | None = None, map_location="cpu", *, quiet: bool = False) -> dict:
    """Load a checkpoint of ``run`` (:func:`find_checkpoint`) or raise a one-line :class:`RunDirError`."""
    return find_checkpoint(run, name, map_location, quiet=quiet)[1]


class MetricsCSV:
    """Append-only metrics.csv; on resume, made to hold exactly the rows up to the checkpoint's
    iteration (:func:`metrics_upto`)."""

    def __init__(self, path: pathlib.Path, *, resume_from: int | None = None):
        self.path = path
        self.fields: list[str] | None = None
        if resume_from is not None:
            header, kept, twice = metrics_upto(path, resume_from)
            if twice:
                log.warning("%s: %d row(s) written twice, kept once", path, twice)
            self.fields = header
            if path.is_file():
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
        if self.fields is None:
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


def metrics_upto(path: pathlib.Path, last: int) -> tuple[list[str] | None, list[list[str]], int]:
    """(header, rows of iterations 1…``last`` as written, rows found twice) of metrics.csv, or a
    one-line :class:`RunDirError` when those rows are not all there, whole.

    What follows row ``last`` is dropped (it is written again); a hole before it is an error
    (`docs/design.md` §4, "metrics.csv on resume").
    """
    where = f"the checkpoint is at iteration {last}"
    if not path.is_file():
        if last == 0:
            return None, [], 0
        raise RunDirError(
            f"{path}: missing, but {where}: its rows are lost (restore the file, or start a new run)"
        )
    lines = path.read_bytes().split(b"\n")[:-1]  # the last piece: a torn line or nothing
    if not lines:
        if last == 0:
            return None, [], 0
        raise RunDirError(f"{path}: empty, but {where}")
    header = _csv_line(path, 1, lines[0])
    if "iteration" not in header:
        raise RunDirError(f"{path}: line 1 is not a header of ahc's metrics (no iteration column)")
    col, twice = header.index("iteration"), 0
    kept: list[list[str]] = []
    for number, raw in enumerate(lines[1:], start=2):
        expected = len(kept) + 1
        if expected > last:
            break
        row = _csv_line(path, number, raw, before=where)
        if len(row) != len(header):
            raise RunDirError(
                f"{path}: line {number} has {len(row)} fields, the header {len(header)} ({where})"
            )
        for name, value in zip(header, row, strict=True):
            try:
                float(value)
            except ValueError:
                raise RunDirError(
                    f"{path}: line {number}: {name}={value!r} is not a number ({where})"
                ) from None
        iteration = int(float(row[col])) if float(row[col]).is_integer() else None
        if iteration is not None and 1 <= iteration < expected:
            if row == kept[iteration - 1]:
                twice += 1
                continue
            raise RunDirError(
                f"{path}: line {number}: iteration {iteration} a second time, with other values "
                "(two runs wrote this file?)"
            )
        if iteration != expected:
            raise RunDirError(
                f"{path}: line {number}: iteration {row[col]} where {expected} was due ({where})"
            )
        kept.append(row)
    if len(kept) < last:
        held = f"iterations 1-{len(kept)}" if kept else "no rows"
        raise RunDirError(f"{path}: holds {held}, but {where}: rows {len(kept) + 1}-{last} are missing")
    return header, kept, twice


def _csv_line(path: pathlib.Path, number: int, raw: bytes, *, before: str = "") -> list[str]:
    when = f" ({before})" if before else ""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RunDirError(f"{path}: line {number} is not UTF-8 text{when}") from None
    if "\0" in text:
        raise RunDirError(f"{path}: line {number} holds NUL bytes{when}")
    try:
        return next(csv.reader([text]), [])
    except csv.Error as exc:
        raise RunDirError(f"{path}: line {number}: {exc}{when}") from None


def remove_temp_files(run: RunDir) -> None:
    """Temp files of atomic writes that a killed process left (``.latest.pt.*.tmp``, …)."""
    for folder in (run.checkpoints, run.curriculum):
        for tmp in folder.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
    for tmp in run.root.glob(f".{run.policy.name}.*.tmp"):
        tmp.unlink(missing_ok=True)
    run.metrics.with_suffix(".csv.tmp").unlink(missing_ok=True)


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else str(v))
    return str(v)
