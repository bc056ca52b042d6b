"""What the CLI tests share: a tiny training config and a subprocess runner for `ahc`."""

import csv
import os
import pathlib
import subprocess
import sys

# A run of seconds on a 2-core CPU: a handful of envs, one-layer networks, short rollouts.
# Each test adds its own history length and train.* sizes.
TINY = [
    "experiment=quick",
    "env.num_envs=6",
    "algo.networks.actor_hidden=[32]",
    "algo.networks.critic_hidden=[32]",
    "algo.networks.adaptation_hidden=[16]",
    "algo.num_steps=8",
    "algo.num_minibatches=2",
    "sim.threads=1",
]


def run_ahc(*args, cwd, env=None, check=True, timeout=600) -> subprocess.CompletedProcess:
    """``python -m ahc.cli ARGS`` in ``cwd``; with ``check``, a non-zero exit fails with its output."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    proc = subprocess.run(
        [sys.executable, "-m", "ahc.cli", *args], cwd=cwd, env=env, capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip
    if check and proc.returncode != 0:
        raise AssertionError(f"ahc {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    return proc


def only_run(root: pathlib.Path) -> pathlib.Path:
    """The one run folder under ``root`` (asserts there is exactly one)."""
    runs = [p for p in root.iterdir() if p.is_dir()]
    assert len(runs) == 1, runs
    return runs[0]


def rows(run: pathlib.Path) -> list[dict[str, str]]:
    """metrics.csv of a run folder, as dicts of strings."""
    with (run / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def one_line_error(capsys, *args) -> str:
    """``ahc ARGS`` in this process: exit code 2 and a single ``error:`` line on stderr, returned."""
    import pytest

    from ahc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out = capsys.readouterr()
    err = out.err.strip()
    assert exc.value.code == 2, (exc.value.code, out.out, err)
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    return err


def readonly_command(folder: pathlib.Path, *args) -> list[str] | None:
    """A command line running ``ahc ARGS`` with ``folder`` read-only, or None where none can be made.

    As root, permission bits stop nothing, so ``folder`` is bind-mounted read-only in a private
    mount namespace (``unshare -m``), a real read-only mount; otherwise it loses its write bits.
    """
    import shutil

    ahc_cmd = [sys.executable, "-m", "ahc.cli", *args]
    if os.geteuid() != 0:
        folder.chmod(0o555)
        return ahc_cmd
    if shutil.which("unshare") is None:
        return None
    mount = ["unshare", "-m", "sh", "-c", 'mount --bind -o ro "$0" "$0" && exec "$@"', str(folder)]
    probe = subprocess.run([*mount, "true"], capture_output=True)
    return [*mount, *ahc_cmd] if probe.returncode == 0 else None
