"""One collection step, the policy's act then the task's step: eager, or replayed as a CUDA graph,
physics included, since an eager step on a GPU is bound by its hundreds of kernel launches
(docs/design.md §5: what replaying requires, and how a moved tensor is caught)."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator

import torch
from tensordict import TensorDictBase

from ahc.errors import AhcError
from ahc.rl.cuda_graph import CapturedStep
from ahc.rl.storage import Transition

log = logging.getLogger("ahc.rollout")


def _state_owners(ppo, task) -> list:
    """The objects whose tensors a step reads or writes."""
    return [
        task,
        task.gait,
        task.obs,
        task.stats,
        task.gate,
        task.velocity,
        task.payload,
        task.params,
        task.sim,
        task.sim.params,
        task.sim.outputs,
        ppo.ac,
    ]


def _tensors(obj) -> Iterator[tuple[str, torch.Tensor]]:
    if isinstance(obj, torch.nn.Module):
        yield from obj.named_parameters()
        yield from obj.named_buffers()
        return
    items = (
        {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        if dataclasses.is_dataclass(obj)
        else vars(obj)
    )
    for name, value in items.items():
        if isinstance(value, torch.Tensor):
            yield name, value
        elif isinstance(value, (dict, TensorDictBase)):
            # A TensorDict holds an owner's persistent tensors (nested ones under "a.b" names).
            flat = value.flatten_keys(".") if isinstance(value, TensorDictBase) else value
            for key, v in flat.items():
                if isinstance(v, torch.Tensor):
                    yield f"{name}.{key}", v


def state_addresses(ppo, task) -> dict[str, int]:
    """``{owner.attribute: data_ptr}`` of every tensor the step may touch (a cheap host walk)."""
    out = {}
    for i, owner in enumerate(_state_owners(ppo, task)):
        for name, t in _tensors(owner):
            out[f"{i}:{type(owner).__name__}.{name}"] = t.data_ptr()
    return out


def _generators(ppo, task) -> list[torch.Generator]:
    found = {}
    for owner in (*_state_owners(ppo, task), ppo):
        for value in vars(owner).values():
            if isinstance(value, torch.Generator):
                found[id(value)] = value
    return list(found.values())


def graph_wanted(mode, task) -> bool:
    """``train.cuda_graph``: auto (when the simulator can be recorded), true (required) or false."""
    if mode is False:
        return False
    able = task.device.type == "cuda" and task.sim.capturable
    if mode is True and not able:
        raise AhcError(
            f"train.cuda_graph=true needs a simulator that can be recorded on CUDA (sim=warp on a GPU); "
            f"this run has {type(task.sim).__name__} on {task.device}: use train.cuda_graph=auto or false"
        )
    return able


class RolloutStep:
    """``step(obs, priv) -> Transition`` (what :meth:`PPO.store` takes) for the training loop.

    With the graph on, the first ``warmup`` calls run eagerly (on the stream the graph is
    recorded on, so lazy initialisation happens outside the capture), the next one records and
    every later one replays. Outputs of a replay are the graph's own tensors: valid until the
    next call (the trainer copies them into the rollout storage at once, from the Transition,
    not from the ``obs`` it passed in: that tensor may be the previous replay's output, which
    this replay has overwritten).
    """

    def __init__(self, ppo, task, *, mode="auto", warmup: int = 3):
        self.ppo, self.task = ppo, task
        self.required = mode is True
        self.use_graph = graph_wanted(mode, task)
        self._graph = CapturedStep(task.device, warmup) if self.use_graph else None

    @property
    def recorded(self) -> bool:
        return self._graph is not None and self._graph.recorded

    def _eager(self, obs, priv) -> Transition:
        action, log_prob, value = self.ppo.act(obs, priv)
        return Transition(obs, priv, action, log_prob, value, self.task.step(action))

    def __call__(self, obs: torch.Tensor, priv: torch.Tensor) -> Transition:
        if not self.use_graph:
            return self._eager(obs, priv)
        graph = self._graph
        assert graph is not None  # use_graph: made in __init__, kept when the graph is dropped
        if not graph.recorded:
            if graph.warming:
                return graph.warm_up(lambda: self._eager(obs, priv))
            if not self._record(obs, priv):
                return self._eager(obs, priv)
        if obs.data_ptr() != self._obs_in.data_ptr():
            self._obs_in.copy_(obs)
        if priv.data_ptr() != self._priv_in.data_ptr():
            self._priv_in.copy_(priv)
        graph.replay()
        self.task.sim.after_replay()
        action, log_prob, value, loc, result = graph.outputs
        self.ppo.replayed_act(loc)
        return Transition(self._obs_in, self._priv_in, action, log_prob, value, result)

    def _recorded_step(self):
        action, log_prob, value = self.ppo.act(self._obs_in, self._priv_in)
        return action, log_prob, value, self.ppo.act_loc, self.task.step(action)

    def _record(self, obs, priv) -> bool:
        """Record one step into a CUDA graph (nothing runs); False (eager from now) if it fails."""
        self._obs_in, self._priv_in = obs.clone(), priv.clone()
        assert self._graph is not None  # called only with use_graph on
        try:
            self._graph.record(
                self._recorded_step,
                generators=_generators(self.ppo, self.task),
                capture_error_mode="thread_local",
            )
        except Exception as exc:
            if self.required:
                raise AhcError(f"train.cuda_graph=true: recording the collection step failed: {exc}") from exc
            log.warning("recording the collection step as a CUDA graph failed (%s); stepping eagerly", exc)
            self.use_graph = False
            return False
        self._addresses = state_addresses(self.ppo, self.task)
        log.info("collection step recorded as a CUDA graph (%d envs)", self.task.num_envs)
        return True

    def check(self) -> None:
        """Once per iteration: re-record if a state tensor was replaced since the recording."""
        graph = self._graph
        if graph is None or not graph.recorded:
            return
        now = state_addresses(self.ppo, self.task)
        if now != self._addresses:
            moved = sorted(k.split(":", 1)[1] for k in now.keys() | self._addresses.keys()
                           if now.get(k) != self._addresses.get(k))  # fmt: skip
            log.warning("state tensors replaced since the CUDA graph was recorded (%s): re-recording",
                        ", ".join(moved[:6]))  # fmt: skip
            graph.drop()  # warm already: record at the next step
