"""Menagerie's Go2 for the tests that load it: a local copy (MENAGERIE_ROOT), the download cache,
or a download. With none of them (offline, no copy) those tests skip, all with one reason."""

import functools
import os
import pathlib

import pytest
from omegaconf import OmegaConf

CONF = pathlib.Path(__file__).resolve().parents[1] / "conf"
SKIP_REASON = (
    "Menagerie's Go2 is not available: no MENAGERIE_ROOT, not cached, no network "
    "(MENAGERIE_ROOT=/path/to/mujoco_menagerie runs these tests offline)"
)


@functools.cache
def _problem() -> tuple[str, str] | None:
    """None when the model loads; ("skip", why) offline without a copy; ("fail", why) for a
    MENAGERIE_ROOT that does not hold it (a broken set-up is not a missing one)."""
    import mujoco_menagerie

    name = str(OmegaConf.load(CONF / "robot" / "go2_menagerie.yaml").model.robot)
    try:
        mujoco_menagerie.get(name).path(progress=None)
    except mujoco_menagerie.DownloadError:
        return "skip", SKIP_REASON
    except mujoco_menagerie.MenagerieError as exc:
        return "fail", f"MENAGERIE_ROOT={os.environ.get('MENAGERIE_ROOT')}: {exc}"
    return None


def require_menagerie() -> None:
    """Skip (or fail, see :func:`_problem`) unless Menagerie's Go2 can be loaded here."""
    problem = _problem()
    if problem is None:
        return
    kind, why = problem
    pytest.skip(why) if kind == "skip" else pytest.fail(why)
