"""Per-step observation o_t and its history (paper §III-D; docs/design.md §7).

o_t = [projected gravity (3), command v_x, v_y, ω_z (3), behaviour b (7), joint positions
relative to the default pose (12), joint velocities (12), last action (12), gait clock (4)],
53 numbers. The policy sees the last H of them, oldest first, flattened.
"""

from __future__ import annotations

import torch

BEHAVIOUR_KEYS = (
    "body_height",
    "step_frequency",
    "pitch",
    "roll",
    "swing_height",
    "stance_length",
    "stance_width",
)

# (name, width) in the order they appear in o_t; the layout the export JSON documents.
LAYOUT = (
    ("projected_gravity", 3),
    ("command", 3),
    ("behaviour", 7),
    ("dof_pos", 12),
    ("dof_vel", 12),
    ("last_action", 12),
    ("clock", 4),
)
OBS_DIM = sum(w for _, w in LAYOUT)
# z_p, the privileged vector the adaptation module estimates (docs/design.md §7).
PRIVILEGED_KEYS = ("friction", "contact_damping", "payload_mass", "v_x", "v_y")


def obs_slices() -> dict[str, slice]:
    """Where each component sits inside one o_t."""
    out, start = {}, 0
    for name, width in LAYOUT:
        out[name] = slice(start, start + width)
        start += width
    return out


class ObservationBuilder:
    """Scales, noises and stacks o_t; keeps the (N, H, D) history."""

    def __init__(self, cfg, history: int, num_envs: int, device: torch.device, generator: torch.Generator):
        s = cfg.scales
        self.cmd_scale = torch.tensor([s.lin_vel, s.lin_vel, s.ang_vel], device=device)
        self.behaviour_scale = torch.tensor([s[k] for k in BEHAVIOUR_KEYS], device=device)
        self.dof_pos_scale, self.dof_vel_scale = float(s.dof_pos), float(s.dof_vel)
        n = cfg.noise
        noise = torch.zeros(OBS_DIM, device=device)
        sl = obs_slices()
        noise[sl["projected_gravity"]] = n.gravity
        noise[sl["dof_pos"]] = n.dof_pos * self.dof_pos_scale
        noise[sl["dof_vel"]] = n.dof_vel * self.dof_vel_scale
        self.noise = noise * float(n.level)
        # Decided once: `if tensor.any()` every step would wait for the GPU.
        self.has_noise = bool(self.noise.any())
        self.generator = generator
        self.history = torch.zeros(num_envs, history, OBS_DIM, device=device)

    def draw(self) -> torch.Tensor | None:
        """The noise's uniforms for one o_t of every env (None without noise), drawn apart from
        :meth:`build` so that its arithmetic can be compiled."""
        if not self.has_noise:
            return None
        return torch.rand(
            (self.history.shape[0], OBS_DIM), device=self.history.device, generator=self.generator
        )

    def build(
        self, *, gravity, cmd, behaviour, dof_pos_rel, dof_vel, last_action, clock, noise=None
    ) -> torch.Tensor:
        """o_t, scaled, with noise from ``noise``: :meth:`draw`'s uniforms, needed when the
        builder has noise."""
        obs = torch.cat(
            [
                gravity,
                cmd * self.cmd_scale,
                behaviour * self.behaviour_scale,
                dof_pos_rel * self.dof_pos_scale,
                dof_vel * self.dof_vel_scale,
                last_action,
                clock,
            ],
            dim=1,
        )
        if self.has_noise:
            obs = obs + (2.0 * noise - 1.0) * self.noise
        return obs

    def push(self, obs: torch.Tensor) -> torch.Tensor:
        """Append o_t to every env's history; returns the flattened history."""
        self.history.copy_(torch.cat([self.history[:, 1:], obs[:, None]], dim=1))
        return self.flat()

    def refill(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Envs in ``mask`` (just reset) restart with a history of H copies of ``obs``."""
        filled = obs[:, None].expand_as(self.history)
        self.history.copy_(torch.where(mask[:, None, None], filled, self.history))
        return self.flat()

    def flat(self) -> torch.Tensor:
        """(N, H·D) copy of the history (a copy: the history itself changes in place)."""
        return self.history.reshape(self.history.shape[0], -1).clone()
