"""Stop signals: a training run stops at the next iteration boundary, with a checkpoint."""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

log = logging.getLogger("ahc.train")

# Signals that stop a run at the next iteration boundary with a checkpoint: Ctrl-C; SIGTERM, how
# Slurm (at pre-emption and at the time limit), Kubernetes and `timeout` stop a job; SIGUSR1 and
# SIGUSR2, the warning Slurm's `--signal` sends before the time limit (submitit's is USR2).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2)

# What `signal.signal` takes and returns: a handler, SIG_DFL / SIG_IGN, or None (one not set from Python).
_Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None


class Interrupted(KeyboardInterrupt):
    """A run stopped by a stop signal (``signum``); the exit code is 128 + signum, as a shell's."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class GracefulInterrupt:
    """The first stop signal sets ``requested`` (the loop stops after the iteration); a second
    Ctrl-C raises at once (a second SIGTERM or USR signal changes nothing: the stop is on its way).
    The previous handlers come back on exit (submitit's among them: it requeues the job). Only in
    the main thread (Hydra launchers may run jobs elsewhere), otherwise a no-op."""

    def __init__(self):
        self.requested = False
        self.signum: int | None = None
        self._old: dict[int, _Handler] = {}

    def __enter__(self) -> GracefulInterrupt:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested:
            if signum == signal.SIGINT:
                raise Interrupted(signum)
            log.warning("%s: already stopping after this iteration", signal.Signals(signum).name)
            return
        self.requested, self.signum = True, signum
        again = " (Ctrl-C again to stop now)" if signum == signal.SIGINT else ""
        log.warning(
            "%s: stopping after this iteration with a checkpoint%s", signal.Signals(signum).name, again
        )

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
