"""What ``ahc train`` tells its user: the end-of-run lines, how to go on, and the one-line errors
of a run that diverged or whose writes were refused."""

from __future__ import annotations

import math
import pathlib

from ahc.errors import RunDirError, WriteError, os_error
from ahc.rundir import RunDir


def shown(path) -> str:
    """``path`` as a command line would name it: relative to the working folder when inside it."""
    p = pathlib.Path(path).absolute()
    try:
        return str(p.relative_to(pathlib.Path.cwd()))
    except ValueError:
        return str(p)


def resume_hint(run: RunDir) -> str:
    return f"continue with `ahc train resume={shown(run.root)}`"


def already_trained(run: RunDir, iteration: int, total: int) -> str:
    """resume= of a run that has trained its train.iterations: nothing to do, and how to go on."""
    return (
        f"{shown(run.root)} has trained its {iteration} iterations (train.iterations={total}): nothing "
        f"to train; to train further: ahc train resume={shown(run.root)} train.iterations={2 * max(total, 1)}"
    )


def finished(run: RunDir, row: dict, trained: int, seconds: float) -> list[str]:
    """The lines a finished run ends with: its final figures, its folder and the next commands."""
    minutes, secs = divmod(round(seconds), 60)
    took = f"{seconds:.1f} s" if seconds < 60 else f"{minutes} min {secs} s"
    reward = row["mean_reward"]
    figures = [
        f"reward {reward:.3g}" if math.isfinite(reward) else "no episode finished yet",
        f"command area {row['active_area']:.3g}",
        *([f"policy rating {row['policy_rating']:.0f}"] if math.isfinite(row["policy_rating"]) else []),
        f"payload stage {int(row['payload_stage'])}",
    ]
    where = shown(run.root)
    return [
        f"done: {trained} iterations in {took} ({int(row['env_steps']):,} env steps in all): "
        + ", ".join(figures),
        f"run folder {where}",
        f"next: `ahc eval {where}` (the paper's protocols), `ahc report {shown(run.root.parent)}` (tables "
        f"and figures over the runs there), `ahc play {where}` (watch it)",
        f"train further: `ahc train resume={where} train.iterations={2 * int(row['iteration'])}`",
    ]


# The learner's losses: finite in any run that still learns (NaN weights make every one NaN).
FINITE_LOSSES = ("policy_loss", "value_loss")


def diverged(row: dict, run: RunDir, checkpointed: int | None) -> None:
    """Stop a run whose losses are no longer numbers (a setting outside what learning can take:
    a huge reward or observation scale, a learning rate), before its NaN weights are saved."""
    bad = {k: row[k] for k in FINITE_LOSSES if k in row and not math.isfinite(row[k])}
    if not bad:
        return
    kept = (
        "no checkpoint was written"
        if checkpointed is None
        else f"its checkpoint of iteration {checkpointed} is kept"
    )
    said = ", ".join(f"{k}={v}" for k, v in bad.items())
    raise RunDirError(
        f"{run.root}: training diverged in iteration {int(row['iteration'])} ({said}); {kept}: check the "
        "settings this run changed (reward and observation scales, learning rates, PD gains)"
    )


def write_failed(exc: OSError | WriteError, run: RunDir, iteration: int, checkpointed: int | None) -> str:
    """The one line a run stopped by a refused write ends with: what, where it stopped, what is
    safe and how to go on."""
    if checkpointed is None:
        kept = "no checkpoint was written yet; free space (or make the folder writable) and train again"
    else:
        kept = (
            f"its checkpoint of iteration {checkpointed} is intact: free space (or make the folder "
            f"writable), then `ahc train resume={run.root}`"
        )
    what = exc if isinstance(exc, WriteError) else f"{os_error(exc)} (writing {shown(run.root)})"
    return f"{what}; training stopped after iteration {iteration}, {kept}"
