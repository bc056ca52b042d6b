"""``ahc portable RUN``: the run's checkpoint less its per-env state (``checkpoints/portable.pt``),
small enough to carry the run to another machine; ``resume=`` goes on from it with every env reset
(docs/design.md §4; sizes in docs/history.md, "Portable checkpoints")."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence

from ahc import fingerprint
from ahc.curriculum.gate import SuccessGate
from ahc.envs.task import VelocityTask
from ahc.errors import ConfigError
from ahc.rundir import PORTABLE, RunDir, find_checkpoint, is_portable, own, owns_runs, save_checkpoint

# Per-env entries of a training checkpoint: the simulator, the privileged observation, and the
# other ranks' local states of a data-parallel run. The task and the gate keep a part
# (:func:`strip`).
PER_ENV = ("sim", "priv", "ranks")


def strip(ckpt: dict, path: pathlib.Path | str = "checkpoint") -> dict:
    """The portable checkpoint of training checkpoint ``ckpt`` (itself if it is one), or a
    one-line :class:`RunDirError` naming ``path`` if ``ckpt`` lacks what resuming reads."""
    if is_portable(ckpt):
        return ckpt
    fingerprint.check_entries(ckpt, path)
    out = {k: v for k, v in ckpt.items() if k not in PER_ENV}
    out["task"] = VelocityTask.portable_state(ckpt["task"])
    out["gate"] = SuccessGate.shared_state(ckpt["gate"])
    out["portable"] = True
    return out


@owns_runs
def write_portable(run_dir: str | os.PathLike, overrides: Sequence[str] = ()) -> dict:
    """Write RUN/checkpoints/portable.pt from checkpoint ``checkpoint=`` (latest by default);
    returns {"path", "source", "iteration", "bytes", "source_bytes", "written"}."""
    name = None
    for o in overrides:
        key, sep, value = o.partition("=")
        if key != "checkpoint" or not sep or not value:
            raise ConfigError(f"{o}: ahc portable takes only checkpoint=latest|N|file")
        name = value
    run = RunDir(run_dir).require()
    source, ckpt = find_checkpoint(run, name, map_location="cpu")
    out = run.checkpoint_path(PORTABLE)
    info = {"path": out, "source": source, "iteration": int(ckpt["iteration"]),
            "source_bytes": source.stat().st_size}  # fmt: skip
    if is_portable(ckpt) and source.resolve() == out.resolve():
        return {**info, "bytes": out.stat().st_size, "written": False}
    state = strip(ckpt, source)
    own(run.root, "ahc portable")  # one writer of the run folder at a time
    save_checkpoint(state, out)
    return {**info, "bytes": out.stat().st_size, "written": True}


def describe(info: dict) -> str:
    """The line ``ahc portable`` prints."""
    path, source = pathlib.Path(info["path"]), pathlib.Path(info["source"])
    mb = info["bytes"] / 1e6
    if not info["written"]:
        return f"{path}: portable already (iteration {info['iteration']}, {mb:.1f} MB), nothing to write"
    return (
        f"wrote {path}: iteration {info['iteration']}, {mb:.1f} MB "
        f"({source.name}, {info['source_bytes'] / 1e6:.1f} MB, less its per-env state)"
    )
