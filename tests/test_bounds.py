"""Bounds before work: every number means something, every value resolves, every path fits the
file system, the memory a run needs is there, and the folders it writes can be written; a disk
that fills or a folder that turns read-only mid-run ends the run with one `error:` line and its
last good checkpoint intact."""

import copy
import math
import pathlib
import re

import pytest
from omegaconf import OmegaConf
from omegaconf.errors import ValidationError

from ahc.config import _UNBOUNDED, _keys, compose, load_config_modules, one_line, validate, validate_numbers
from ahc.errors import ConfigError


@pytest.fixture(scope="module")
def base():
    load_config_modules()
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
    """The error of ``cfg`` with ``key`` set to ``value``: its type's where a group's dataclass types
    it as an integer (an int holds no NaN), else validate()'s first check (the number walk)."""
    old = OmegaConf.select(cfg, key)
    try:
        OmegaConf.update(cfg, key, value, force_add=False)
    except ValidationError as exc:
        err = re.sub(r"\[(\d+)\]", r".\1", one_line(exc))  # list items as the walk names them
        assert "expected an integer" in err, err
        return err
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
                assert key in err and ("finite" in err or "expected an integer" in err), (key, err)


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


# --- memory, paths and folders, before work ---------------------------------------------------


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A 1-iteration run folder (tests take copies)."""
    from cli_helpers import TINY, only_run, run_ahc

    root = tmp_path_factory.mktemp("trained")
    run_ahc(
        "train", *TINY, "env.history=2", "train.iterations=1", "logger=none", f"run_root={root}", cwd=root
    )
    return only_run(root)


@pytest.mark.parametrize(
    "override, named",
    [
        ("env.num_envs=10000000000", "env.num_envs=10000000000"),
        ("gate.log_segments=1000000000000", "gate.log_segments=1000000000000"),
        ("algo.num_steps=1000000000", "algo.num_steps=1000000000"),
        ("algo.networks.critic_hidden=[100000000000]", "algo.networks"),
    ],
)
def test_a_run_larger_than_the_memory_is_refused_with_the_figure(
    capsys, tmp_path, monkeypatch, override, named
):
    from cli_helpers import TINY, one_line_error

    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, "train", *TINY, override, f"run_root={tmp_path}")
    assert named in err and "of memory" in err and "available on this machine" in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_memory_figure_scales_with_envs_history_and_steps():
    from ahc.preflight import training_parts

    cfg = compose(["experiment=quick"])
    envs = lambda c, n: next(iter(training_parts(c, n).values()))  # noqa: E731
    assert envs(cfg, 2000) == pytest.approx(2 * envs(cfg, 1000), rel=1e-6)
    longer = compose(["experiment=quick", "env.history=30", "algo.num_steps=48"])
    assert envs(longer, 1000) > 2 * envs(cfg, 1000)
    # What experiment=quick's 256 envs need on a CPU: 100-200 MB (peak RSS above the interpreter's
    # ~460 MB measured at 549 MB: docs/benchmarks.md, "Memory per env").
    assert 50e6 < sum(training_parts(cfg, 256).values()) < 200e6


def test_a_machine_with_less_memory_refuses_what_fits_here(monkeypatch, capsys, tmp_path):
    from cli_helpers import TINY, one_line_error

    from ahc import preflight

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(
        preflight, "available_memory", lambda device: (50_000_000, "available on this machine")
    )
    err = one_line_error(capsys, "train", *TINY, "env.num_envs=1000", f"run_root={tmp_path}")
    fit = int(err.split("about ")[-1].split(" envs")[0])
    assert "env.num_envs=1000" in err and 0 < fit < 1000, err


def test_eval_refuses_a_batch_larger_than_the_memory(trained, tmp_path, capsys):
    import shutil

    from cli_helpers import one_line_error

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    for override in ("eval.trials=1000000000", "eval.tracking.measure_s=100000000"):
        err = one_line_error(capsys, "eval", str(run), override)
        assert "eval." in err and "of memory" in err, err
    assert not (run / "eval").exists()


def test_paths_past_the_file_systems_limits_are_one_line(capsys, tmp_path, monkeypatch):
    from cli_helpers import TINY, one_line_error

    monkeypatch.chdir(tmp_path)
    long_name = "a" * 300
    err = one_line_error(capsys, "train", *TINY, f"run_root={long_name}")
    assert "run_root=" in err and "300 bytes" in err and "255" in err, err
    deep = "/".join(["b" * 200] * 21)  # every name fits, the path (4200 bytes) does not
    err = one_line_error(capsys, "train", *TINY, f"hydra.run.dir={deep}")
    assert "hydra.run.dir=" in err and "too long" in err, err
    for command in ("eval", "export", "report"):  # reading such a path: the OS's answer, one line
        err = one_line_error(capsys, command, str(tmp_path / long_name))
        assert "File name too long" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_read_only_checkpoints_folder_is_found_before_resume_trains(trained, tmp_path):
    import shutil
    import subprocess

    from cli_helpers import readonly_command

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    for folder in ("checkpoints", "curriculum"):
        cmd = readonly_command(run / folder, "train", f"resume={run}", "train.iterations=2")
        if cmd is None:
            pytest.skip("no read-only folder can be made here (root without unshare -m)")
        try:
            proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        finally:
            (run / folder).chmod(0o755)
        err = proc.stderr.strip()
        assert proc.returncode == 2 and err.startswith("error:") and "\n" not in err, (proc.returncode, err)
        assert f"{folder}/" in err and "cannot write there" in err, err
        assert "resumed" not in proc.stdout + proc.stderr
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before, "resume= touched the run"


# --- a full disk or a refused write mid-run -----------------------------------------------------


def complete_rows(run) -> list[list[str]]:
    """metrics.csv's rows; asserts none is torn (every line ends, every row has the header's width)."""
    import csv

    text = (run / "metrics.csv").read_text()
    assert text.endswith("\n"), "a torn last row"
    rows = list(csv.reader(text.splitlines()))
    assert all(len(r) == len(rows[0]) for r in rows), "a torn row"
    return rows


def checkpoint_iteration(path) -> int:
    import torch

    return int(torch.load(path, map_location="cpu", weights_only=False)["iteration"])


def test_metrics_rows_are_appended_whole_or_not_at_all(tmp_path, monkeypatch):
    import errno
    import os

    from ahc import rundir
    from ahc.errors import WriteError

    m = rundir.MetricsCSV(tmp_path / "metrics.csv")
    m.write({"iteration": 1, "x": 0.5})
    before = (tmp_path / "metrics.csv").read_bytes()
    real = os.write

    def half_then_full(fd, data):  # the disk fills part way through the row
        if len(data) > 4:
            return real(fd, bytes(data[:4]))
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(rundir.os, "write", half_then_full)
    with pytest.raises(WriteError, match="No space left on device"):
        m.write({"iteration": 2, "x": 0.25})
    assert (tmp_path / "metrics.csv").read_bytes() == before


def test_a_checkpoint_the_disk_refuses_leaves_the_last_one_whole(tmp_path, monkeypatch):
    import errno
    import io
    import os

    from ahc import rundir
    from ahc.errors import WriteError

    path = tmp_path / "latest.pt"
    rundir.atomic_save({"iteration": 1}, path)
    real_fdopen = os.fdopen

    class FullDisk(io.RawIOBase):
        def __init__(self, fd):
            self.f = real_fdopen(fd, "wb")

        def write(self, b):
            self.f.write(bytes(b[: len(b) // 2]))
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def close(self):
            self.f.close()

    monkeypatch.setattr(rundir.os, "fdopen", lambda fd, mode: FullDisk(fd))
    with pytest.raises(WriteError, match=r"latest\.pt: cannot write \(No space left on device\)"):
        rundir.atomic_save({"iteration": 2}, path)
    assert checkpoint_iteration(path) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest.pt"], "the temp file stayed"


@pytest.mark.parametrize("code", ["ENOSPC", "EACCES"])
def test_a_write_refused_mid_run_ends_in_one_line_with_the_checkpoint_intact(
    tmp_path, monkeypatch, capsys, code
):
    """The disk fills (or the folder turns read-only) at the second checkpoint of a run."""
    import errno
    import os
    import tempfile

    from cli_helpers import TINY, one_line_error, only_run

    from ahc import rundir

    monkeypatch.chdir(tmp_path)
    real, calls = tempfile.mkstemp, []

    def mkstemp(*args, **kwargs):
        if str(kwargs.get("dir", "")).endswith("checkpoints"):
            calls.append(1)
            if len(calls) > 2:  # iteration 1's iter_000001.pt and latest.pt went through
                err = getattr(errno, code)
                raise OSError(err, os.strerror(err))
        return real(*args, **kwargs)

    monkeypatch.setattr(rundir.tempfile, "mkstemp", mkstemp)
    args = ("train", *TINY, "env.history=2", "train.iterations=4", "train.checkpoint_every=1", "logger=none")
    err = one_line_error(capsys, *args, f"run_root={tmp_path}")
    run = only_run(tmp_path)
    assert os.strerror(getattr(errno, code)) in err and "iter_000002.pt" in err, err
    assert "after iteration 2" in err and "iteration 1 is intact" in err and f"resume={run}" in err, err
    assert checkpoint_iteration(run / "checkpoints" / "latest.pt") == 1
    assert len(complete_rows(run)) == 1 + 2
    assert not list((run / "checkpoints").glob(".*.tmp"))


def _tmpfs_command(mount: pathlib.Path, size: int, *args) -> list[str] | None:
    """``ahc ARGS`` with a tmpfs of ``size`` bytes at ``mount`` (a private mount namespace), or
    None where none can be made (not root, no unshare)."""
    import os
    import shutil
    import subprocess
    import sys

    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return None
    script = 'mount -t tmpfs -o size="$1" tmpfs "$0" && shift && exec "$@"'
    mount_cmd = ["unshare", "-m", "sh", "-c", script, str(mount), str(size)]
    if subprocess.run([*mount_cmd, "true"], capture_output=True).returncode != 0:
        return None
    return [*mount_cmd, "sh", "-c", f'"$@"; rc=$?; cp -a "{mount}/." "{mount}.copy"; exit $rc', "-",
            sys.executable, "-m", "ahc.cli", *args]  # fmt: skip


def test_a_disk_that_fills_mid_run_on_a_real_file_system(trained, tmp_path):
    """A tmpfs that holds two checkpoints and a bit, not four: the run stops at its second."""
    import subprocess

    from cli_helpers import TINY, only_run, run_ahc

    size = (trained / "checkpoints" / "latest.pt").stat().st_size
    disk = tmp_path / "disk"
    disk.mkdir()
    args = ("train", *TINY, "env.history=2", "train.iterations=6", "train.checkpoint_every=1", "logger=none")
    cmd = _tmpfs_command(disk, int(3.5 * size) + (64 << 10), *args, f"run_root={disk}/runs")
    if cmd is None:
        pytest.skip("no tmpfs can be mounted here (not root, or no unshare -m)")
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and err.startswith("error:") and "\n" not in err, (proc.returncode, err)
    assert "No space left on device" in err and "is intact" in err and "resume=" in err, err
    run = only_run(tmp_path / "disk.copy" / "runs")
    latest = checkpoint_iteration(run / "checkpoints" / "latest.pt")
    assert latest >= 1 and len(complete_rows(run)) >= 1 + latest
    # Space again (the folder copied to this disk): the run resumes from that checkpoint.
    run_ahc("train", f"resume={run}", cwd=tmp_path)
    assert checkpoint_iteration(run / "checkpoints" / "latest.pt") == 6
    assert [int(r[0]) for r in complete_rows(run)[1:]] == list(range(1, 7))


def test_a_run_whose_losses_stop_being_numbers_stops_before_saving_them(tmp_path, monkeypatch, capsys):
    from cli_helpers import TINY, one_line_error

    monkeypatch.chdir(tmp_path)
    # A float32 reward scale: finite, but its returns overflow the value loss.
    huge = "env.rewards.scales.tracking_lin_vel=1e38"
    err = one_line_error(
        capsys, "train", *TINY, huge, "train.iterations=3", "logger=none", f"run_root={tmp_path}"
    )
    assert "diverged in iteration 1" in err and "value_loss=inf" in err, err
    # Nothing of the run was kept: no checkpoint of NaN weights, no stub folder either.
    assert not list(tmp_path.rglob("*.pt")) and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "override",
    [
        "torch_threads=100000",
        "sim.threads=100000",
        "sim.iterations=4294967296",
        "algo.networks.align_inputs=4096",
        "eval.video.width=1000000",
        "eval.video.font_size=100000",
        "eval.export.check_samples=1000000000000",
        "report.dpi=1000000000000",
    ],
)
def test_counts_past_what_the_libraries_take_are_refused(base, override):
    key, value = override.split("=")
    assert key in refused_by_validate(base, key, int(value))


def refused_by_validate(cfg, key, value) -> str:
    bad = copy.deepcopy(cfg)
    OmegaConf.update(bad, key, value)
    with pytest.raises(ConfigError) as exc:
        validate(bad)
    return str(exc.value)


def test_a_loggers_write_refused_mid_run_is_one_line_too(tmp_path, monkeypatch, capsys):
    """TensorBoard's writer on a full disk: an OSError at the next write, and again at close."""
    import errno
    import os

    from cli_helpers import TINY, one_line_error, only_run

    from ahc import training

    class FullLogger:
        def __init__(self):
            self.calls = 0

        def log_metrics(self, metrics, step):
            self.calls += 1
            if self.calls == 3:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def close(self):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def state_dict(self):
            return {}

    monkeypatch.setattr(training, "make_logger", lambda *a, **k: FullLogger())
    monkeypatch.chdir(tmp_path)
    args = ("train", *TINY, "env.history=2", "train.iterations=5", "train.checkpoint_every=1")
    err = one_line_error(capsys, *args, f"run_root={tmp_path}")
    assert (
        "No space left on device" in err and "after iteration 3" in err and "iteration 2 is intact" in err
    ), err
    assert checkpoint_iteration(only_run(tmp_path) / "checkpoints" / "latest.pt") == 2


def test_a_writer_threads_oserror_prints_nothing_but_other_errors_do():
    import threading

    from ahc.hydra_app import quiet_writer_threads

    old, passed_on = threading.excepthook, []
    try:
        threading.excepthook = lambda args: passed_on.append(args.exc_type)
        quiet_writer_threads()
        for exc in (OSError(28, "No space left on device"), ValueError("a bug")):

            def boom(exc=exc):
                raise exc

            t = threading.Thread(target=boom)
            t.start()
            t.join()
    finally:
        threading.excepthook = old
    assert passed_on == [ValueError], "only the OSError is kept quiet"
