"""The training loop: collect → curriculum update → payload stage → PPO update → log → checkpoint.

Env, curricula and learner share one device; collection never synchronises with the host
(the per-iteration log row is the one sync). A checkpoint holds everything a resumed run needs
to continue as if never stopped: networks, optimiser, normalisers, curricula, the simulator's
and the task's state, and every random generator.
"""

from __future__ import annotations

import logging
import math
import time

import torch
from omegaconf import DictConfig, OmegaConf

from ahc.curriculum.factory import build_curricula, resolve_device
from ahc.envs.sim import make_simulator
from ahc.envs.task import VelocityTask
from ahc.progress import Progress
from ahc.rl.ppo import PPO
from ahc.rundir import MetricsCSV, RunDir, atomic_save, load_checkpoint

log = logging.getLogger("ahc.train")

CHECKPOINT_VERSION = 1


def training_device(cfg: DictConfig) -> torch.device:
    """``device=auto``: cuda when CUDA is present and the simulator runs there (sim=warp)."""
    if str(cfg.device) == "auto":
        use_cuda = torch.cuda.is_available() and cfg.sim.name == "warp"
        return torch.device("cuda" if use_cuda else "cpu")
    return resolve_device(cfg.device)


class Trainer:
    """Builds the env, curricula and learner from a composed config and trains them."""

    def __init__(self, cfg: DictConfig, run: RunDir):
        self.cfg, self.run = cfg, run.make()
        self.device = device = training_device(cfg)
        torch.set_num_threads(int(cfg.torch_threads))
        torch.manual_seed(int(cfg.seed))
        n = int(cfg.env.num_envs)
        self.sim = make_simulator(cfg, n, device)
        self.velocity, self.payload, self.gate = build_curricula(cfg, num_envs=n, device=device)
        self.task = VelocityTask(cfg, self.sim, self.velocity, self.payload, self.gate, seed=int(cfg.seed))
        self.ppo = PPO(
            cfg.algo,
            self.task.num_obs,
            self.task.num_priv,
            self.task.num_actions,
            n,
            device,
            seed=int(cfg.seed),
        )
        self.iteration = 0
        self.env_steps = 0
        self.obs = self.priv = None

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        return {
            "version": CHECKPOINT_VERSION,
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "ppo": self.ppo.state_dict(),
            "velocity": self.velocity.state_dict(),
            "payload": self.payload.state_dict(),
            "gate": self.gate.state_dict(),
            "task": self.task.state_dict(),
            "sim": self.sim.state_dict(),
            "obs": self.obs,
            "priv": self.priv,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        }

    def load_state_dict(self, ckpt: dict) -> None:
        self.iteration, self.env_steps = int(ckpt["iteration"]), int(ckpt["env_steps"])
        self.ppo.load_state_dict(ckpt["ppo"])
        self.velocity.load_state_dict(ckpt["velocity"])
        self.payload.load_state_dict(ckpt["payload"])
        self.gate.load_state_dict(ckpt["gate"])
        self.sim.load_state_dict(ckpt["sim"])
        self.task.load_state_dict(ckpt["task"])
        self.obs, self.priv = ckpt["obs"].to(self.device), ckpt["priv"].to(self.device)
        torch.set_rng_state(ckpt["torch_rng"])
        if ckpt.get("cuda_rng") is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(ckpt["cuda_rng"])

    def save_checkpoint(self, *, periodic: bool) -> None:
        state = self.state_dict()
        if periodic:
            atomic_save(state, self.run.checkpoint_path(self.iteration))
            keep = int(self.cfg.train.keep_checkpoints)
            old = sorted(self.run.checkpoints.glob("iter_*.pt"))[:-keep] if keep > 0 else []
            for path in old:
                path.unlink(missing_ok=True)
        atomic_save(state, self.run.checkpoint_path("latest"))

    # ------------------------------------------------------------------ the loop
    def train(self, *, resume: bool = False) -> None:
        tc = self.cfg.train
        if resume:
            self.load_state_dict(load_checkpoint(self.run, map_location=self.device))
            log.info("resumed %s at iteration %d", self.run.root, self.iteration)
        else:
            self.obs, self.priv = self.task.reset()
        metrics = MetricsCSV(self.run.metrics, resume_from=self.iteration if resume else None)
        writer = _tensorboard(self.run, purge_step=self.iteration if resume else None)
        steps = int(self.cfg.algo.num_steps)
        total = int(tc.iterations)
        try:
            with (
                _GracefulInterrupt() as stop,
                Progress(total, "train", start=self.iteration, log_every=int(tc.log_every)) as bar,
            ):
                while self.iteration < total:
                    row = self._iteration(steps)
                    metrics.write(row)
                    _write_tb(writer, row)
                    it = self.iteration
                    if it % int(tc.snapshot_every) == 0 or it == total:
                        atomic_save(self._snapshot(), self.run.curriculum / f"iter_{it:06d}.pt")
                    if it % int(tc.checkpoint_every) == 0 or it == total:
                        self.save_checkpoint(periodic=True)
                    if stop.requested:
                        raise KeyboardInterrupt
                    bar.update(
                        it,
                        {
                            "steps/s": row["steps_per_s"],
                            "reward": row["episode_return"],
                            "area": row["active_area"],
                            "rating": row["policy_rating"],
                            "stage": row["payload_stage"],
                        },
                    )
        except KeyboardInterrupt:
            # Ctrl-C: keep what was learned; `ahc train resume=RUN` continues from here. The first
            # Ctrl-C lets the iteration finish, so the checkpoint sits on an iteration boundary and
            # a resumed run continues exactly; a second one stops at once, and the last checkpoint
            # written on a boundary stays the one to resume from.
            latest = self.run.checkpoint_path("latest")
            if self._boundary:
                self.save_checkpoint(periodic=False)
                log.warning("interrupted after iteration %d: checkpoint saved to %s", self.iteration, latest)
            else:
                log.warning("stopped mid-iteration %d: resume from %s", self.iteration + 1, latest)
            raise
        finally:
            if writer is not None:
                writer.close()

    _boundary = True  # False while an iteration is half done (its state is not checkpointable)

    def _iteration(self, steps: int) -> dict[str, float]:
        self._boundary = False
        t0 = time.perf_counter()
        obs, priv = self.obs, self.priv
        for t in range(steps):
            action, log_prob, value = self.ppo.act(obs, priv)
            r = self.task.step(action)
            self.ppo.store(
                t,
                obs,
                priv,
                action,
                log_prob,
                value,
                r.reward,
                r.terminated,
                r.truncated,
                r.final_obs,
                r.final_priv,
            )
            obs, priv = r.obs, r.priv
        self.obs, self.priv = obs, priv
        t_collect = time.perf_counter() - t0

        t1 = time.perf_counter()
        cur = self.velocity.update()
        summary = self.velocity.summary()
        advanced = self.payload.step(summary)
        t_curriculum = time.perf_counter() - t1

        t2 = time.perf_counter()
        learn = self.ppo.update(obs, priv)
        t_learn = time.perf_counter() - t2

        self.iteration += 1
        n_steps = steps * self.task.num_envs
        self.env_steps += n_steps
        env = self.task.stats.pop()
        dt = time.perf_counter() - t0
        row = {
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "steps_per_s": n_steps / dt,
            "collect_s": t_collect,
            "curriculum_s": t_curriculum,
            "learn_s": t_learn,
            **env,
            **{k: _item(v) for k, v in learn.items()},
            "active_area": _item(summary["active_area"]),
            "policy_rating": _item(summary["policy_rating"]),
            "mean_win_rate": _item(summary["mean_win_rate"]),
            "max_vx": _item(summary["max_vx"]),
            "matchups": _item(cur.get("matchups", math.nan)),
            "payload_stage": int(self.payload.stage),
            "payload_advanced": int(bool(advanced)),
        }
        self._boundary = True
        return row

    def _snapshot(self) -> dict:
        snap = self.velocity.snapshot()
        snap["payload_stage"] = int(self.payload.stage)
        snap["env_steps"] = self.env_steps
        return snap


class _GracefulInterrupt:
    """The first SIGINT sets ``requested`` (the loop stops after the iteration); the second
    raises KeyboardInterrupt at once. Only in the main thread (Hydra launchers may run jobs
    elsewhere), otherwise a no-op."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self) -> _GracefulInterrupt:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        log.warning("Ctrl-C: stopping after this iteration (Ctrl-C again to stop now)")

    def __exit__(self, *exc) -> None:
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _item(v) -> float:
    return float(v.item()) if isinstance(v, torch.Tensor) else float(v)


def _tensorboard(run: RunDir, purge_step: int | None):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is a dependency; tolerate a trimmed install
        log.warning("tensorboard is not installed: no TensorBoard events")
        return None
    return SummaryWriter(log_dir=str(run.tensorboard), purge_step=purge_step)


def _write_tb(writer, row: dict[str, float]) -> None:
    if writer is None:
        return
    step = int(row["env_steps"])
    for k, v in row.items():
        if k not in ("iteration", "env_steps") and isinstance(v, int | float) and math.isfinite(v):
            writer.add_scalar(k, v, global_step=int(row["iteration"]))
    writer.add_scalar("env_steps", step, global_step=int(row["iteration"]))
