"""``ahc portable RUN``: a run's checkpoint less its per-env state, small enough to carry the run
to another machine, as ``RUN/checkpoints/portable.pt``.

A training checkpoint (:meth:`ahc.training.Trainer.state_dict`) holds everything the next
iteration reads, most of it per env: the simulator's state and parameters, the task's buffers and
observation history, the episode and gate segment sums. At ``experiment=study_v2``'s 8192 envs
that is ~67 MB of a ~97 MB file (docs/history.md, "Portable checkpoints"). The portable one keeps
the rest: the networks with their normalisers, the optimiser, the learning rate, both curricula,
the gate's thresholds and histogram, the gate's segment log, every random generator of rank 0,
the iteration and env-step counters, the episode window and the logger's identity, under the
same fingerprint and the same SHA-256 seal as every checkpoint.

``ahc train resume=RUN`` resumes from it where it is the newest checkpoint of the folder (or the
only one): every env starts a fresh episode, so the run goes on, not bit for bit
(:meth:`ahc.training.Trainer.load_state_dict`). ``env.num_envs`` must still be the run's: the
curricula, the minibatches and the run's recorded config all assume it.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence

from ahc.errors import ConfigError
from ahc.rundir import PORTABLE, RunDir, find_checkpoint, is_portable, own, owns_runs, save_checkpoint

# Per-env entries of a training checkpoint: the simulator, the privileged observation, and the
# other ranks' local states of a data-parallel run. The task and the gate keep a part
# (:func:`strip`).
PER_ENV = ("sim", "priv", "ranks")


def strip(ckpt: dict, path: pathlib.Path | str = "checkpoint") -> dict:
    """The portable checkpoint of training checkpoint ``ckpt`` (itself if it is one), or a
    one-line :class:`RunDirError` naming ``path`` if ``ckpt`` lacks what resuming reads."""
    from ahc import fingerprint
    from ahc.curriculum.gate import SuccessGate
    from ahc.envs.task import VelocityTask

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
