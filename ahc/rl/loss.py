"""The clipped PPO loss: TorchRL's ClipPPOLoss on this learner's Gaussian head and critic.

The actor's forward pass (normalise → adapt → MLP) runs in :meth:`ahc.rl.ppo.PPO.update`, which
needs its mean for the KL and ẑ_p for the adaptation loss: the loss gets the distribution head
only and builds the Gaussian from the ``loc``/``scale`` entries it is given.
"""

from __future__ import annotations

import torch

from ahc.rl._torchrl import ClipPPOLoss, IndependentNormal, ProbabilisticTensorDictModule, ValueOperator


class NoSyncClipPPOLoss(ClipPPOLoss):
    """TorchRL's ClipPPOLoss without its two per-minibatch host syncs on CUDA.

    1. ``PPOLoss._get_entropy`` tests ``entropy.isfinite().all()`` in Python on every call, to
       fall back to a Monte-Carlo estimate. The policy here is a diagonal Gaussian whose
       analytic entropy is finite for any finite log std: the check and fallback are dropped.
    2. ``PPOLoss.loss_critic`` tests ``if self.clip_value:``, a 0-dim tensor buffer on the
       device. The threshold is kept as a Python float instead (``clamp`` takes either).

    Everything else (ratio clip, entropy bonus, clipped value loss, statistics) is TorchRL's.
    """

    def __init__(self, *args, clip_value: float | None = None, **kwargs):
        super().__init__(*args, clip_value=clip_value, **kwargs)
        if clip_value is not None:
            del self._buffers["clip_value"]
            self.clip_value = float(clip_value)

    def _get_entropy(self, dist, adv_shape):
        return dist.entropy().unsqueeze(-1)


def make_loss(critic: torch.nn.Module, cfg, device: torch.device) -> NoSyncClipPPOLoss:
    """The loss over ``critic`` (``critic(obs_n, priv_n)``), with the ``algo`` settings ``cfg``."""
    head = ProbabilisticTensorDictModule(
        in_keys=["loc", "scale"],
        out_keys=["action"],
        distribution_class=IndependentNormal,
        # torch.distributions' argument checks are a host sync each.
        distribution_kwargs={"validate_args": False},
    )
    value = ValueOperator(critic, in_keys=["obs_n", "priv_n"], out_keys=["state_value"])
    loss = NoSyncClipPPOLoss(
        head,
        value,
        clip_epsilon=float(cfg.clip_param),
        entropy_bonus=True,
        entropy_coeff=float(cfg.entropy_coef),
        critic_coeff=float(cfg.value_loss_coef),
        # rsl_rl's squared error (TorchRL's default is smooth L1).
        loss_critic_type="l2",
        # Standardised once over the whole rollout in update() instead (rsl_rl).
        normalize_advantage=False,
        clip_value=float(cfg.clip_param) if cfg.clip_value_loss else None,
        # Plain modules: Adam steps the learner's parameters directly.
        functional=False,
        device=device,
    )
    loss.set_keys(
        action="action", sample_log_prob="action_log_prob", value="state_value", advantage="advantage"
    )
    return loss
