"""Why a capacity trial failed, one definition for `ahc eval` (its CSVs and eval.json) and
`ahc report`, old CSVs included (docs/design.md §9, "Failure modes"). Torch-free: the report
reads CSVs with pandas, the evaluation passes its rows as columns."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

NONE, TORQUE, FALL, SLOW = "none", "torque_limit", "fall", "slow"
NO_PROGRESS, LATERAL, UNRECORDED = "no_progress", "lateral_drift", "unrecorded"
# In the order they are tested: the first that applies is the trial's mode.
MODES = {
    "max_speed": (TORQUE, FALL, SLOW),
    "max_payload": (TORQUE, FALL, NO_PROGRESS, LATERAL, UNRECORDED),
}


def _flag(data, key: str, n: int) -> np.ndarray:
    """Column ``key`` as bools; all False where the data has no such column (an old CSV)."""
    v = data.get(key) if hasattr(data, "get") else None
    return np.zeros(n, dtype=bool) if v is None else np.asarray(v, dtype=float) == 1


def first_mode(masks: Sequence[tuple[np.ndarray, str]], n: int) -> np.ndarray:
    """Per trial, the name of the first mask that is True; ``none`` where none is."""
    out = np.full(n, NONE, dtype=object)
    for mask, name in reversed(masks):
        out[np.asarray(mask, dtype=bool)] = name
    return out


def modes(protocol: str, data: Mapping, moving_speed: float) -> np.ndarray:
    """The failure mode of each trial (row) of ``data``, a protocol's CSV columns by name (a
    DataFrame or a dict of sequences); ``moving_speed`` (m/s) is max_speed's carried speed."""
    n = len(data["trial"])
    torque = _flag(data, "torque_limited", n)
    if protocol == "max_speed":
        fell = _flag(data, "fell", n)
        slow = ~(np.asarray(data["max_speed"], dtype=float) >= moving_speed)
        return first_mode([(torque, TORQUE), (fell, FALL), (slow, SLOW)], n)
    if protocol != "max_payload":
        raise ValueError(f"{protocol}: not a capacity protocol")
    failed = _flag(data, "failed", n)
    recorded = data.get("failure") if hasattr(data, "get") else None
    if recorded is None:  # written before the failure modes: only that it failed
        return first_mode([(torque, TORQUE), (failed, UNRECORDED)], n)
    return np.where(failed, np.asarray(recorded, dtype=object), NONE)


def failed(protocol: str, data: Mapping, moving_speed: float) -> np.ndarray:
    """(n,) bool: the trials that did not carry their payload."""
    return modes(protocol, data, moving_speed) != NONE


def counts(mode: Sequence[str] | np.ndarray, protocol: str) -> dict[str, int]:
    """Trials per mode, ``none`` first, then the protocol's modes in order (zeros included, so
    that every run's counts have the same keys)."""
    trials = np.asarray(mode, dtype=object)
    keys = [m for m in (NONE, *MODES[protocol]) if m != UNRECORDED or (trials == m).any()]
    return {m: int((trials == m).sum()) for m in keys}


def columns(rows: Sequence[Mapping]) -> dict[str, list]:
    """Rows (dicts of one trial each) as columns, for :func:`modes`."""
    return {k: [r[k] for r in rows] for k in (rows[0] if rows else {})}
