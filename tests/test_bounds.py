"""Bounds before work: every number means something, every value resolves, every path fits the
file system, the memory a run needs is there, and the folders it writes can be written; a disk
that fills or a folder that turns read-only mid-run ends the run with one `error:` line and its
last good checkpoint intact."""

import copy
import math

import pytest
from omegaconf import OmegaConf

from ahc.config import _UNBOUNDED, _keys, _load_validators, compose, validate, validate_numbers
from ahc.errors import ConfigError


@pytest.fixture(scope="module")
def base():
    _load_validators()
    return compose(["experiment=quick", "+demo=synthetic"])


def numeric_keys(cfg):
    """Every number of the config, list items included (``key.i``)."""
    out = []
    for key in _keys(cfg):
        v = OmegaConf.select(cfg, key)
        if OmegaConf.is_list(v):
            out += [
                f"{key}.{i}"
                for i, x in enumerate(v)
                if isinstance(x, int | float) and not isinstance(x, bool)
            ]
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append(key)
    return out


def refused(cfg, key, value) -> str:
    """validate()'s first check (the number walk) on ``cfg`` with ``key`` set to ``value``."""
    old = OmegaConf.select(cfg, key)
    OmegaConf.update(cfg, key, value, force_add=False)
    try:
        with pytest.raises(ConfigError) as exc:
            validate_numbers(cfg)
    finally:
        OmegaConf.update(cfg, key, old, force_add=False)
    return str(exc.value)


def test_every_number_of_every_group_is_checked_finite(base):
    keys = numeric_keys(base)
    assert len(keys) > 150, keys  # every group's numbers, not a hand-picked few
    for key in keys:
        assert key in refused(base, key, math.nan), key
        if not any(key == k or key.startswith(f"{k}.") for k in _UNBOUNDED):
            for inf in (math.inf, -math.inf):
                err = refused(base, key, inf)
                assert key in err and "finite" in err, (key, err)


def test_numbers_past_float32_and_int64_are_refused(base):
    for key in numeric_keys(base):
        huge = 10**20 if isinstance(OmegaConf.select(base, key), int) else 1e300
        err = refused(base, key, huge)
        assert key in err and "out of range" in err, (key, err)


def test_infinity_is_accepted_where_it_means_off(base):
    assert {"algo.max_grad_norm", "env.action.clip"} <= _UNBOUNDED
    cfg = copy.deepcopy(base)
    for key in sorted(_UNBOUNDED):
        OmegaConf.update(cfg, key, math.inf)
    validate(cfg)


def test_a_duration_is_bounded_by_its_step_counter(base):
    # 1e30 s is a float32 number, but 5e31 control steps overflow the int64 episode counter.
    err = refused(base, "eval.tracking.measure_s", 1e30)
    assert "eval.tracking.measure_s" in err and "control steps" in err, err


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("seed=${oc.env:AHC_NO_SUCH_VARIABLE}", "AHC_NO_SUCH_VARIABLE"),
        ("run_root=${run_root}", "Recursive interpolation"),
        ("curriculum.k=${nosuch.key}", "nosuch"),
    ],
)
def test_interpolations_that_do_not_resolve_are_one_line(capsys, tmp_path, monkeypatch, override, fragment):
    from cli_helpers import one_line_error

    monkeypatch.chdir(tmp_path)
    for command in ("show", "train"):
        err = one_line_error(capsys, command, "experiment=quick", override)
        key = override.split("=", 1)[0]
        assert f"{key}=" in err and "cannot be resolved" in err and fragment in err, err
    assert list(tmp_path.iterdir()) == []


def test_curriculum_k_inf_is_refused_before_a_run_folder(capsys, tmp_path, monkeypatch):
    from cli_helpers import TINY, one_line_error

    monkeypatch.chdir(tmp_path)
    for override in ("curriculum.k=inf", "env.episode_length_s=1e999", "eval.tracking.measure_s=inf"):
        err = one_line_error(capsys, "train", *TINY, override, f"run_root={tmp_path}")
        assert override.split("=")[0] in err and "finite" in err, err
    assert list(tmp_path.iterdir()) == []
