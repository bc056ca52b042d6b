"""A TorchRL :class:`~torchrl.envs.EnvBase` view of :class:`~ahc.envs.task.VelocityTask`.

Batch size [N]; keys ``policy`` (H·D history), ``privileged`` (z_p), ``action`` (12 joint-target
offsets), ``reward``, ``done``/``terminated``/``truncated``. Partial resets follow TorchRL's
``_reset`` mask. The training loop drives the task directly (fewer copies); this view lets
tests/test_task.py run TorchRL's ``check_env_specs`` and a rollout on the task's step contract.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from ahc.envs.task import VelocityTask


class VelocityEnv(EnvBase):
    """TorchRL wrapper; the task auto-resets ended envs inside ``step`` as TorchRL expects
    from a vectorised env, and ``_reset`` with a mask returns the current observations."""

    def __init__(self, task: VelocityTask):
        super().__init__(device=task.device, batch_size=torch.Size([task.num_envs]))
        self.task = task
        n = task.num_envs
        clip = float(task.cfg.action.clip)
        self.observation_spec = Composite(
            policy=Unbounded(shape=(n, task.num_obs), device=self.device),
            privileged=Unbounded(shape=(n, task.num_priv), device=self.device),
            shape=(n,),
        )
        self.action_spec = Bounded(-clip, clip, shape=(n, task.num_actions), device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), device=self.device)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,))
        self._obs: torch.Tensor | None = None
        self._priv: torch.Tensor | None = None

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if self._obs is None or tensordict is None or "_reset" not in tensordict.keys():
            self._obs, self._priv = self.task.reset()
        # Envs flagged in `_reset` already restarted inside the task's step (auto-reset).
        n = self.task.num_envs
        false = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        return TensorDict(
            {
                "policy": self._obs,
                "privileged": self._priv,
                "done": false,
                "terminated": false.clone(),
                "truncated": false.clone(),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        r = self.task.step(tensordict["action"])
        self._obs, self._priv = r.obs, r.priv
        term, trunc = r.terminated[:, None], r.truncated[:, None]
        # The returned observation is the one the next action sees (post-reset for ended envs),
        # TorchRL's convention for auto-resetting batched envs; the pre-reset one is kept too.
        return TensorDict(
            {
                "policy": r.obs,
                "privileged": r.priv,
                "reward": r.reward[:, None],
                "done": term | trunc,
                "terminated": term,
                "truncated": trunc,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.task.generator.manual_seed(int(seed))
