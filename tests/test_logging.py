"""What a run logs: every reward term per episode, the grouped tags, the rolling reward of the
progress bar, TorchRL's loggers behind `logger=`, and the first lines of `ahc train`."""

import math
import pathlib

import pytest
import torch
from cli_helpers import TINY, one_line_error, only_run
from cli_helpers import run_ahc as ahc
from test_task import make_task, random_actions

from ahc.loggers import grouped, tag
from ahc.rolling_episodes import RollingEpisodes

RUN = [*TINY, "env.history=2", "train.iterations=3", "train.log_every=1"]


def test_every_reward_term_is_summed_per_episode():
    """rew_<term> is the mean over finished episodes of each weighted term's episode sum."""
    task = make_task("env.episode_length_s=0.2", "env.random_initial_episode_time=false")
    names = list(task.reward_fn.scales)
    assert len(names) == 19 and "energy" in names and "feet_clearance" in names
    steps = []
    call = task.reward_fn.__call__

    def recording(x):
        total, terms, raw = call(x)
        steps.append({k: v.clone() for k, v in terms.items()})
        return total, terms, raw

    task.reward_fn = recording
    task.reset()
    running = {k: torch.zeros(task.num_envs) for k in names}
    ended = {k: 0.0 for k in names}
    episodes = 0
    for action in random_actions(25):
        r = task.step(action)
        done = r.terminated | r.truncated
        for k in names:
            running[k] += steps[-1][k]
            ended[k] += float(running[k][done].sum())
            running[k][done] = 0.0
        episodes += int(done.sum())
    out = task.stats.pop()
    assert out["episodes"] == episodes and episodes >= task.num_envs
    for k in names:
        assert out[f"rew_{k}"] == pytest.approx(ended[k] / episodes, rel=1e-5, abs=1e-7), k
    assert math.isnan(task.stats.pop()["rew_energy"]), "no episode since the last pop: NaN, not 0"


def test_grouped_tags_follow_the_fields_conventions():
    assert tag("rew_feet_slip") == "Episode/rew_feet_slip"
    assert tag("active_area") == "Curriculum/area" and tag("payload_stage") == "Curriculum/stage"
    assert tag("payload_win_stat") == "Curriculum/payload_win_stat"
    assert tag("steps_per_s") == "Perf/total_fps" and tag("learn_s") == "Perf/learning_time"
    assert tag("policy_loss") == "Loss/surrogate" and tag("mean_reward") == "Train/mean_reward"
    row = {"iteration": 3, "episode_return": math.nan, "max_vx": 1.5, "lr": 1e-3}
    assert grouped(row) == {"Curriculum/max_vx": 1.5, "Loss/learning_rate": 1e-3}


def test_rolling_reward_is_over_the_last_window_of_episodes_and_never_nan_once_one_ended():
    roll = RollingEpisodes(window=4)
    assert math.isnan(
        roll.add({"episodes": 0, "episode_return": math.nan, "episode_length": math.nan})["mean_reward"]
    )
    roll.add({"episodes": 2, "episode_return": 1.0, "episode_length": 10.0})
    got = roll.add({"episodes": 0, "episode_return": math.nan, "episode_length": math.nan})
    assert got == {"mean_reward": 1.0, "mean_episode_length": 10.0}
    roll.add({"episodes": 3, "episode_return": 2.0, "episode_length": 20.0})
    got = roll.add({"episodes": 2, "episode_return": 4.0, "episode_length": 40.0})
    # The first iteration's 2 episodes fell out: 3 + 2 >= 4 without them.
    assert got["mean_reward"] == pytest.approx((3 * 2.0 + 2 * 4.0) / 5)
    again = RollingEpisodes(window=4)
    again.load_state_dict(roll.state_dict())
    assert again.add({"episodes": 0, "episode_return": 0.0, "episode_length": 0.0}) == got


def test_first_lines_say_folder_preset_device_and_envs(tmp_path):
    proc = ahc("train", *RUN, f"run_root={tmp_path}", cwd=tmp_path)
    run = only_run(tmp_path)
    lines = [ln.split(" - ", 1)[-1] for ln in proc.stdout.splitlines()]
    assert lines[0] == f"run folder {run}", lines[:3]
    assert lines[1].startswith("preset experiment=quick (named on the command line)"), lines[:3]
    assert lines[2].startswith("device cpu, sim mujoco, 6 envs, 3 iterations"), lines[:3]
    assert "reward —" in proc.stdout and "reward nan" not in proc.stdout
    assert (run / "train.log").read_text().splitlines()[0].endswith(f"run folder {run}")


def test_logger_csv_is_one_override(tmp_path):
    ahc("train", *RUN, "logger=csv", f"run_root={tmp_path}", cwd=tmp_path)
    run = only_run(tmp_path)
    scalars = run / "csv" / "scalars"
    for name in ("Curriculum/area", "Perf/total_fps", "Loss/surrogate", "Policy/mean_noise_std"):
        steps = [ln.split(",")[0] for ln in (scalars / f"{name}.csv").read_text().splitlines()]
        assert steps == ["1", "2", "3"], name
    assert not (run / "tb").exists(), "logger=csv writes no TensorBoard events"


def test_logger_wandb_offline_needs_no_network(tmp_path):
    pytest.importorskip("wandb")
    env = {"WANDB_SILENT": "true", "HOME": str(tmp_path / "home")}  # no account, no ~/.netrc
    runs = tmp_path / "runs"
    ahc("train", *RUN, "logger=wandb", "logger.mode=offline", f"run_root={runs}", cwd=tmp_path, env=env)
    run = only_run(runs)
    assert list(run.glob("wandb/offline-run-*/run-*.wandb")), sorted(p.name for p in run.rglob("*"))


def test_logger_without_its_package_is_one_line_before_the_run(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "mlflow" else real(name, *a)
    )
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, "train", *RUN, "logger=mlflow", f"run_root={tmp_path}")
    assert 'pip install -e ".[mlflow]"' in err, err
    assert list(pathlib.Path(tmp_path).iterdir()) == []


def test_tensorboard_resume_purges_the_steps_after_the_checkpoint(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from ahc.loggers import _tensorboard_logger

    logger = _tensorboard_logger(str(tmp_path), None)
    for step in (1, 2, 3):
        logger.log_metrics({"Curriculum/area": float(step)}, step=step)
    logger.close()
    logger = _tensorboard_logger(str(tmp_path), 2)  # resumed from the iteration-2 checkpoint
    logger.log_metrics({"Curriculum/area": 30.0}, step=3)
    logger.close()
    ea = EventAccumulator(str(tmp_path))
    ea.Reload()
    assert [(e.step, e.value) for e in ea.Scalars("Curriculum/area")] == [(1, 1.0), (2, 2.0), (3, 30.0)]


def test_logger_mlflow_records_the_run_in_a_local_store(tmp_path):
    pytest.importorskip("mlflow")
    from mlflow.tracking import MlflowClient

    runs = tmp_path / "runs"
    ahc("train", *RUN, "logger=mlflow", f"run_root={runs}", cwd=tmp_path)
    db = only_run(runs) / "mlflow.db"
    client = MlflowClient(tracking_uri=f"sqlite:///{db}")
    (exp,) = [e for e in client.search_experiments() if e.name == "ahc"]
    (run,) = client.search_runs([exp.experiment_id])
    history = client.get_metric_history(run.info.run_id, "Curriculum/area")
    assert [m.step for m in history] == [1, 2, 3]
    assert run.data.params["env.num_envs"] == "6"
