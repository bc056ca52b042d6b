"""Which actuator-network file a run trained with: ``RUN/actuator.json``, its path and SHA-256.
The file is the user's and lives outside the run, so a later resume or evaluation could otherwise
read another one at the same path. Torch-free: :func:`ahc.eval.config.run_config` checks it."""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

from ahc.errors import ConfigError, WriteError, os_error

RECORD = "actuator.json"

log = logging.getLogger(__name__)


def file_digest(path) -> str:
    return hashlib.sha256(Path(str(path)).expanduser().read_bytes()).hexdigest()


def record_file(run_root, path, *, iteration: int = 0) -> None:
    """Write ``RUN/actuator.json`` naming network file ``path`` and its SHA-256, unless the run has
    one. ``iteration`` > 0: a run older than the record, which says from when it holds."""
    record = Path(run_root) / RECORD
    if record.exists():
        return
    facts: dict[str, str | int] = {
        "path": str(Path(str(path)).expanduser().resolve()),
        "sha256": file_digest(path),
    }
    if iteration:
        facts["since_iteration"] = int(iteration)
    tmp = record.with_suffix(".tmp")
    try:
        tmp.write_text(json.dumps(facts, indent=1) + "\n")
        tmp.replace(record)
    except OSError as exc:  # a full disk, a read-only folder: one line, as the run's other files
        tmp.unlink(missing_ok=True)
        raise WriteError(f"cannot write the run's {RECORD}: {os_error(exc)}") from None


def check_file(run_root, path, *, explicit: bool) -> None:
    """Compare network file ``path`` with the one ``RUN/actuator.json`` names (a run without the
    record passes). Another file at the run's own path is a ConfigError; one the user named on
    purpose (``explicit``, e.g. to evaluate a policy under another network) is a warning."""
    record = Path(run_root) / RECORD
    if not record.is_file():
        return
    try:
        want = json.loads(record.read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError(f"{record}: unreadable (it names the run's actuator network)") from None
    have = file_digest(path)
    if have == want:
        return
    what = f"actuator.path={str(path)!r} is not the network {Path(run_root).name} trained with "
    what += f"(sha256 {have[:12]}…, {RECORD} records {want[:12]}…)"
    if not explicit:
        raise ConfigError(f"{what}: point actuator.path at the run's own file")
    log.warning("%s: evaluating under another network, as asked", what)
