"""Which actuator-network file a run trained with: ``RUN/actuator.json``, its path and SHA-256.
The file is the user's and lives outside the run, so a later resume or evaluation could otherwise
read another one at the same path. Each function takes the run's ``actuator`` config and does
nothing for an actuator without a file. Torch-free: :func:`ahc.eval.config.run_config` checks it."""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

from ahc.errors import ConfigError, WriteError, os_error
from ahc.eval.files import atomic_write_text

RECORD = "actuator.json"

log = logging.getLogger(__name__)


def digest(actuator) -> str | None:
    """The SHA-256 of the actuator's network file (None: an actuator without one)."""
    if actuator.name != "network":
        return None
    return hashlib.sha256(Path(str(actuator.path)).expanduser().read_bytes()).hexdigest()


def record(run_root, actuator, *, iteration: int = 0) -> None:
    """Write ``RUN/actuator.json`` naming the network file and its SHA-256, unless the run has one.
    ``iteration`` > 0: a run older than the record, which says from when it holds."""
    path = Path(run_root) / RECORD
    if path.exists() or (sha := digest(actuator)) is None:
        return
    facts: dict[str, str | int] = {
        "path": str(Path(str(actuator.path)).expanduser().resolve()),
        "sha256": sha,
    }
    if iteration:
        facts["since_iteration"] = int(iteration)
    try:
        atomic_write_text(path, json.dumps(facts, indent=1) + "\n")
    except OSError as exc:  # a full disk, a read-only folder: one line, as the run's other files
        raise WriteError(f"cannot write the run's {RECORD}: {os_error(exc)}") from None


def check(run_root, actuator, *, explicit: bool) -> None:
    """Compare the network file with the one ``RUN/actuator.json`` names (a run without the record
    passes). Another file at the run's own path is a ConfigError; one the user named on purpose
    (``explicit``, e.g. to evaluate a policy under another network) is a warning."""
    path = Path(run_root) / RECORD
    have = digest(actuator)
    if have is None or not path.is_file():
        return
    try:
        want = json.loads(path.read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError(f"{path}: unreadable (it names the run's actuator network)") from None
    if have == want:
        return
    what = f"actuator.path={str(actuator.path)!r} is not the network {Path(run_root).name} trained with "
    what += f"(sha256 {have[:12]}…, {RECORD} records {want[:12]}…)"
    if not explicit:
        raise ConfigError(f"{what}: point actuator.path at the run's own file")
    log.warning("%s: evaluating under another network, as asked", what)
