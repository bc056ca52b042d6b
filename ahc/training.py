"""The training loop: collect → curriculum update → payload stage → PPO update → log → checkpoint.

A checkpoint holds all a resumed run needs to go on as if never stopped (`docs/design.md` §4);
what each data-parallel rank owns and what all share: §6.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import time

import torch
from omegaconf import DictConfig, OmegaConf

from ahc import actuator_record, distributed, launch, preflight
from ahc.curriculum.factory import PAYLOAD_STREAM, VELOCITY_STREAM, build_curricula
from ahc.envs.sim import make_simulator
from ahc.envs.task import VelocityTask
from ahc.errors import ConfigError, RunDirError, WriteError, brief
from ahc.fingerprint import fingerprint
from ahc.loggers import grouped, logger_state, make_logger
from ahc.phase_clock import PhaseClock
from ahc.placement import Placement
from ahc.progress import Progress, Silent
from ahc.rl import policy_file
from ahc.rl.ppo import PPO
from ahc.rl.rollout import RolloutStep
from ahc.rolling_episodes import RollingEpisodes
from ahc.rundir import (
    MetricsCSV,
    RunDir,
    atomic_save,
    find_checkpoint,
    is_portable,
    remove_temp_files,
    save_checkpoint,
)
from ahc.stop_signals import GracefulInterrupt, Interrupted
from ahc.train_messages import already_trained, diverged, finished, resume_hint, write_failed

log = logging.getLogger("ahc.train")


class TimeLimit(Exception):
    """train.time_limit_s is spent: the run stops on an iteration boundary with a checkpoint."""


# 2: sealed with its SHA-256 and carrying the fingerprint of its config (ahc.fingerprint).
CHECKPOINT_VERSION = 2


def run(cfg: DictConfig, out, *, resume: bool = False, preset: str | None = None) -> None:
    """Train ``cfg`` into the run folder ``out`` in this process (a rank of its own under
    torchrun); ``preset``: the ``experiment`` preset the config was composed with, for the log."""
    if launch.spawns(cfg):
        raise ConfigError(
            "distributed=true: this process is not a rank; start the ranks with "
            "`ahc train distributed=true ...` or `torchrun --nproc_per_node=K -m ahc.cli train ...`"
        )
    launch.init()
    place = Placement.of(cfg)
    if place.device.type == "cuda":  # a CPU run's memory was checked before Hydra started
        preflight.check_training_memory(cfg, place.device, place.num_envs)
    if place.main:
        _announce(cfg, out, resume, preset, place)
    Trainer(cfg, RunDir(out), place).train(resume=resume)


def _announce(cfg: DictConfig, out, resume: bool, preset: str | None, place: Placement) -> None:
    """The first lines of a run: where it writes, which preset and why, where it runs."""
    log.info("run folder %s%s", out, " (resuming)" if resume else "")
    reason = "the run's own" if resume else os.environ.get("AHC_PRESET_REASON", "named on the command line")
    if preset:
        log.info("preset experiment=%s (%s)", preset, reason)
    else:
        log.info("no preset (experiment=null): conf/config.yaml's sizes")
    ranks = place.world
    sim = f"sim {cfg.sim.name}" + (f" on {cfg.sim.device}" if cfg.sim.name == "warp" else "")
    log.info(
        "device %s, %s, %d envs%s, %d iterations of %d steps, logger %s",
        place.device,
        sim,
        int(cfg.env.num_envs),
        f" over {ranks} ranks" if ranks > 1 else "",
        int(cfg.train.iterations),
        int(cfg.algo.num_steps),
        cfg.logger.name,
    )


class Trainer:
    """Builds the env, curricula and learner from a composed config and trains them, on this
    process's ``place`` (its device, seed and share of the envs)."""

    def __init__(self, cfg: DictConfig, run: RunDir, place: Placement):
        self._started = time.monotonic()  # train.time_limit_s counts from here
        self.place = place
        # Rank 0 alone creates and writes the run folder.
        self.cfg, self.run = cfg, (run.make() if place.main else run)
        device, n = place.device, place.num_envs
        torch.set_num_threads(int(cfg.torch_threads))
        # Each rank its own random streams (rank 0: `seed`, as a one-process run); ranks > 0 draw
        # commands and payloads from their own too (the curricula's state, not their draws, is
        # what all ranks share).
        torch.manual_seed(place.seed)
        self.sim = make_simulator(cfg, n, device)
        self.velocity, self.payload, self.gate = build_curricula(
            cfg, num_envs=n, device=device, seed=place.seed
        )
        self.task = VelocityTask(cfg, self.sim, self.velocity, self.payload, self.gate, seed=place.seed)
        self.ppo = PPO(
            cfg.algo,
            self.task.num_obs,
            self.task.num_priv,
            self.task.num_actions,
            n,
            device,
            seed=place.seed,
        )
        # One network on every rank: rank 0's initialisation.
        distributed.broadcast_module_(self.ppo.ac)
        tc = cfg.train
        self.rollout = RolloutStep(self.ppo, self.task, mode=tc.cuda_graph, warmup=int(tc.cuda_graph_warmup))
        self._clock = PhaseClock(device)
        self.iteration = 0
        self.env_steps = 0
        # Set by train(), from a reset or the checkpoint.
        self.obs: torch.Tensor | None = None
        self.priv: torch.Tensor | None = None
        self.episodes = RollingEpisodes(int(tc.reward_window))
        self.logger = None
        self._logger_saved: dict | None = None  # the checkpoint's logger entry, on resume

    # ------------------------------------------------------------------ persistence
    def _local_state(self, ppo_generator: dict) -> dict:
        """What differs between ranks: envs, simulator, gate sums, curricula (their generators
        and any batch in progress) and the random streams (``ppo_generator``: the learner's)."""
        return {
            "velocity": self.velocity.state_dict(),
            "payload": self.payload.state_dict(),
            "gate": self.gate.state_dict(),
            "task": self.task.state_dict(),
            "sim": self.sim.state_dict(),
            # Not the observation: it is the task's history, flattened (saved with the task).
            "priv": self.priv,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
            "ppo_generator": ppo_generator,
            # What every rank must agree on (curricula, networks): equal across ranks' entries.
            "shared_fingerprint": self._shared_fingerprint().cpu(),
        }

    def _shared_fingerprint(self) -> torch.Tensor:
        """A float64 vector of what every rank must agree on: the curricula (each names its
        shared state), then the sum of every network parameter and normaliser buffer."""
        ac = self.ppo.ac
        net = torch.stack([t.detach().double().sum() for t in [*ac.parameters(), *ac.buffers()]])
        cur = [self.velocity.fingerprint(), self.payload.fingerprint(), self.gate.fingerprint()]
        return torch.cat([*cur, net.to(self.place.device)])

    def state_dict(self) -> dict:
        """The checkpoint. Collective in data-parallel training (every rank calls it; rank 0's
        result holds every rank's local state: its own at the top level, as in a one-process
        checkpoint, the others' in ``ranks``)."""
        ppo = self.ppo.state_dict()
        local = self._local_state(ppo["generator"])
        state = {
            "version": CHECKPOINT_VERSION,
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "fingerprint": fingerprint(self.cfg, self.place.world),
            "ppo": ppo,
            "world_size": self.place.world,
            "episode_window": self.episodes.state_dict(),
            "logger": logger_state(self.logger),
            **{k: v for k, v in local.items() if k != "ppo_generator"},
        }
        if self.place.world > 1:
            gathered = distributed.gather_to_main(distributed.to_cpu(local))
            if gathered is not None:
                state["ranks"] = gathered[1:]
        return state

    def load_state_dict(self, ckpt: dict) -> None:
        self.iteration, self.env_steps = int(ckpt["iteration"]), int(ckpt["env_steps"])
        self.episodes.load_state_dict(ckpt.get("episode_window", []))
        self._logger_saved = ckpt.get("logger")
        saved_world = int(ckpt.get("world_size", 1))
        rank = self.place.rank
        portable = is_portable(ckpt)
        same = saved_world == self.place.world and not portable
        local = (ckpt if rank == 0 else ckpt["ranks"][rank - 1]) if same else None
        ppo = ckpt["ppo"]
        if local is not None and rank > 0:  # a rank > 0 keeps its own noise/shuffle stream
            ppo = {**ppo, "generator": local["ppo_generator"]}
        self.ppo.load_state_dict(ppo)
        if same:
            assert local is not None  # set wherever same is
            self._load_local(local)
            return
        # A portable checkpoint, or another number of ranks: the shared state (networks,
        # optimiser, curricula) carries over; every rank's envs start afresh.
        if portable:
            log.warning(
                "portable checkpoint (no per-env state): networks, optimiser, curricula and random "
                "streams restored, every env reset to a fresh episode (the run continues, not bit for bit)"
            )
        else:
            log.warning(
                "checkpoint of %d rank(s) resumed with %d: networks, optimiser and curricula restored, "
                "envs reset (the run continues, not bit for bit)",
                saved_world,
                self.place.world,
            )
        self.velocity.load_state_dict(ckpt["velocity"])
        self.payload.load_state_dict(ckpt["payload"])
        self.gate.load_shared_state_dict(ckpt["gate"])
        if portable and self.place.main:
            # Rank 0's state is the checkpoint's top level: its streams go on from there.
            self.task.load_portable_state_dict(ckpt["task"])
            self._load_rng(ckpt)
        else:
            self._reseed()
        self.obs, self.priv = self.task.reset()

    def _reseed(self) -> None:
        """This rank's streams re-seeded for this iteration (its envs start afresh from them)."""
        self.place = self.place.reseeded(int(self.cfg.seed) + self.iteration)
        torch.manual_seed(self.place.seed)
        if not self.place.main:  # rank 0's curricula draw on from the checkpoint's generators
            for cur, stream in ((self.velocity, VELOCITY_STREAM), (self.payload, PAYLOAD_STREAM)):
                cur.seed = self.place.stream_seed(stream)
                cur.generator.manual_seed(cur.seed)
        self.task.generator.manual_seed(self.place.seed)
        self.ppo.generator.manual_seed(self.place.seed)

    def _load_local(self, local: dict) -> None:
        self.velocity.load_state_dict(local["velocity"])
        self.payload.load_state_dict(local["payload"])
        self.gate.load_state_dict(local["gate"])
        self.sim.load_state_dict(local["sim"])
        self.task.load_state_dict(local["task"])
        # Older checkpoints also hold "obs", the same tensor as this one: it is not read.
        self.obs, self.priv = self.task.obs.flat(), local["priv"].to(self.place.device)
        self._load_rng(local)

    @staticmethod
    def _load_rng(local: dict) -> None:
        # map_location moved the RNG states to the device; they are set from CPU byte tensors.
        torch.set_rng_state(local["torch_rng"].cpu())
        if local.get("cuda_rng") is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all([s.cpu() for s in local["cuda_rng"]])

    def save_checkpoint(self, *, periodic: bool) -> None:
        """Collective in data-parallel training; rank 0 writes."""
        state = self.state_dict()
        if not self.place.main:
            return
        if periodic:
            save_checkpoint(state, self.run.checkpoint_path(self.iteration))
            keep = int(self.cfg.train.keep_checkpoints)
            old = sorted(self.run.checkpoints.glob("iter_*.pt"))[:-keep] if keep > 0 else []
            for path in old:
                path.unlink(missing_ok=True)
        save_checkpoint(state, self.run.checkpoint_path("latest"))
        self._checkpointed = self.iteration
        # latest.pt's policy alone: what results/ keeps of a run (ahc.rl.policy_file).
        policy_file.save(
            self.run.policy, self.ppo.ac, self.cfg, iteration=self.iteration, env_steps=self.env_steps
        )
        # Rank 0's finished segments, for calibrating the gate (small; a checkpoint is not).
        atomic_save(self.task.segment_log.export(), self.run.segments)

    # ------------------------------------------------------------------ the loop
    def train(self, *, resume: bool = False) -> None:
        tc = self.cfg.train
        if resume:
            path, ckpt = find_checkpoint(self.run, map_location=self.place.device, quiet=not self.place.main)
            try:
                self.load_state_dict(ckpt)
            except (KeyError, IndexError, TypeError, ValueError, RuntimeError) as exc:
                # What ahc.fingerprint.check could not see before the run started.
                raise RunDirError(f"{path}: does not fit this run ({brief(exc)})") from None
            self._checkpointed = self.iteration
            log.info("resumed %s at iteration %d", self.run.root, self.iteration)
        else:
            self.obs, self.priv = self.task.reset()
        metrics = self.logger = None
        if self.place.main:
            remove_temp_files(self.run)
            # The network file's record; a run older than it records from this iteration on.
            actuator_record.record(self.run.root, self.cfg.actuator, iteration=self.iteration)
            start = self.iteration if resume else None
            metrics = MetricsCSV(self.run.metrics, resume_from=start)
            if resume:
                self.run.drop_snapshots_after(self.iteration)
            self.logger = make_logger(self.cfg, self.run.root, resume_from=start, state=self._logger_saved)
        steps = int(self.cfg.algo.num_steps)
        total = int(tc.iterations)
        first, t_start, row = self.iteration, time.perf_counter(), None
        if resume and self.iteration >= total and self.place.main:
            log.info(already_trained(self.run, self.iteration, total))
        try:
            with (
                GracefulInterrupt() as stop,
                _progress(self.place.main, total, start=self.iteration, log_every=int(tc.log_every)) as bar,
            ):
                while self.iteration < total:
                    row = self._iteration(steps)
                    row.update(self.episodes.add(row))
                    diverged(row, self.run, self._checkpointed)
                    if self.place.main:
                        assert metrics is not None  # rank 0's, made above
                        metrics.write(row)
                        if self.logger is not None:
                            self.logger.log_metrics(grouped(row), step=int(row["iteration"]))
                    it = self.iteration
                    if it % int(tc.snapshot_every) == 0 or it == total:
                        # Data-parallel: stop at once if the ranks' shared state ever diverged.
                        distributed.check_same(self._shared_fingerprint(), "the curricula and networks")
                        if self.place.main:
                            atomic_save(self._snapshot(), self.run.snapshot_path(it))
                    if it % int(tc.checkpoint_every) == 0 or it == total:
                        self.save_checkpoint(periodic=True)
                    # Every rank stops after the same iteration (a signal may reach one first).
                    if distributed.any_rank(stop.requested):
                        raise Interrupted(stop.signum or signal.SIGINT)
                    if self._past_time_limit() and it < total:
                        raise TimeLimit
                    bar.update(
                        it,
                        {
                            "steps/s": row["steps_per_s"],
                            # No episode has ended yet in the first iterations of a run.
                            "reward": row["mean_reward"] if math.isfinite(row["mean_reward"]) else "—",
                            "area": row["active_area"],
                            "rating": row["policy_rating"],
                            "stage": row["payload_stage"],
                        },
                    )
            launch.finish()
            if self.place.main and row is not None:
                for line in finished(self.run, row, self.iteration - first, time.perf_counter() - t_start):
                    log.info(line)
        except TimeLimit:
            self.save_checkpoint(periodic=False)
            launch.finish()
            if self.place.main:
                log.warning(
                    "train.time_limit_s=%g: stopped after iteration %d of %d, checkpoint saved to %s; %s",
                    float(tc.time_limit_s),
                    self.iteration,
                    total,
                    self.run.checkpoint_path("latest"),
                    resume_hint(self.run),
                )
        except (WriteError, OSError) as exc:
            # A full disk, a folder made read-only (our writes, or a logger's): one line, the last
            # checkpoint left whole.
            raise RunDirError(write_failed(exc, self.run, self.iteration, self._checkpointed)) from None
        except KeyboardInterrupt as exc:
            # A stop signal (Ctrl-C, SIGTERM, SIGUSR1/2): keep what was learned; `ahc train
            # resume=RUN` continues from here. The first signal lets the iteration finish, so the
            # checkpoint sits on an iteration boundary and a resumed run continues exactly; a second
            # Ctrl-C stops at once, and the last checkpoint written on a boundary stays the one to
            # resume from.
            signum = getattr(exc, "signum", signal.SIGINT)
            name = signal.Signals(signum).name
            latest = self.run.checkpoint_path("latest")
            if self._boundary:
                self.save_checkpoint(periodic=False)
                launch.finish()
                if not self.place.main:
                    raise Interrupted(signum) from None
                log.warning(
                    "%s: stopped after iteration %d, checkpoint saved to %s; %s",
                    name,
                    self.iteration,
                    latest,
                    resume_hint(self.run),
                )
            else:
                log.warning(
                    "%s: stopped mid-iteration %d: %s (from %s)",
                    name,
                    self.iteration + 1,
                    resume_hint(self.run),
                    latest,
                )
            raise Interrupted(signum) from None
        finally:
            if self.logger is not None:
                close_logger(self.logger)

    def _past_time_limit(self) -> bool:
        """Is train.time_limit_s spent (on any rank: all stop after the same iteration)?"""
        limit = self.cfg.train.get("time_limit_s")
        if limit is None:
            return False
        return distributed.any_rank(time.monotonic() - self._started >= float(limit))

    _boundary = True  # False while an iteration is half done (its state is not checkpointable)
    _checkpointed: int | None = None  # the iteration of the newest checkpoint written or loaded

    def _iteration(self, steps: int) -> dict[str, float]:
        self._boundary = False
        t0 = time.perf_counter()
        self._clock.start()
        obs, priv = self.obs, self.priv
        assert obs is not None and priv is not None  # train() sets them before the first iteration
        self.rollout.check()
        for t in range(steps):
            tr = self.rollout(obs, priv)
            self.ppo.store(t, tr)
            obs, priv = tr.result.obs, tr.result.priv
        self.obs, self.priv = obs, priv
        self._clock.mark()
        # Data-parallel: every rank updates the curricula from all ranks' matchups (the payload
        # curriculum steps from the velocity summary, then the same on every rank).
        self.velocity.reduce_()
        cur = self.velocity.update()
        self.gate.reduce_()
        self.gate.update()
        summary = self.velocity.summary()
        advanced = self.payload.step(summary, self.velocity.last_batch())
        self._clock.mark()
        learn = self.ppo.update(obs, priv)
        self._clock.mark()
        t_collect, t_curriculum, t_learn = self._clock.durations()

        self.iteration += 1
        n_steps = steps * self.task.num_envs * self.place.world  # over all ranks
        self.env_steps += n_steps
        self.task.stats.reduce_()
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
            **self.payload.status(),
            **self.gate.status(),
        }
        self._boundary = True
        return row

    def _snapshot(self) -> dict:
        snap = self.velocity.snapshot()
        snap["payload_stage"] = int(self.payload.stage)
        # The envs' payloads now, in 1 kg bins from 0: the stage's mixture as training sees it.
        mass = self.task.params.payload_mass.float()
        top = max(1, math.ceil(float(mass.max())) + 1)
        snap["payload_kg_hist"] = torch.histc(mass, bins=top, min=0.0, max=float(top)).cpu()
        snap["env_steps"] = self.env_steps
        return snap


def close_logger(logger) -> None:
    """Close the logger; on a full disk its last flush fails too, and what stopped the run (being
    raised) is what to say."""
    try:
        logger.close()
    except OSError:
        log.debug("the logger's last flush failed", exc_info=True)


def _progress(main: bool, total: int, *, start: int, log_every: int):
    """Rank 0 shows and logs the run's progress; the other ranks show nothing."""
    return Progress(total, "train", start=start, log_every=log_every) if main else Silent()


def _item(v) -> float:
    return float(v.item()) if isinstance(v, torch.Tensor) else float(v)
