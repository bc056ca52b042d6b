"""The simulator interface the task layer is written against: the task lives in torch and never
imports a simulator; ``sim=mujoco`` (:mod:`.mujoco_cpu`) and ``sim=warp`` (:mod:`.warp_gpu`)
implement it (docs/design.md §7, "The two backends")."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:
    from ahc.envs.actuators import Actuator
    from ahc.envs.robots import RobotModel


@dataclass
class SimParams:
    """Per-env physical parameters set at reset (payload curriculum + domain randomisation).

    Each field has a leading dimension matching the ``env_ids`` it is applied to.
    """

    payload_mass: torch.Tensor  # (k,) kg; 0 is allowed
    payload_com: torch.Tensor  # (k, 3) m, offset of the payload's centre of mass from nominal
    friction: torch.Tensor  # (k,) sliding friction of the foot-ground contacts
    contact_damping: torch.Tensor  # (k,) damping ratio of the contacts' solref (restitution proxy)
    kp_factor: torch.Tensor  # (k,) multiplies the nominal PD stiffness
    kd_factor: torch.Tensor  # (k,) multiplies the nominal PD damping
    motor_strength: torch.Tensor  # (k, 12) multiplies the PD torque before the torque limit
    # (k, 12) rad added to the joint target by the torque-computing actuators (actuator=network,
    # dc_motor: a motor's calibration offset); zeros when not given (and in checkpoints before it).
    motor_offset: torch.Tensor | None = None

    def __post_init__(self) -> None:
        if self.motor_offset is None:
            self.motor_offset = torch.zeros_like(self.motor_strength)

    def tensors(self) -> dict[str, torch.Tensor]:
        """The fields by name: these very tensors, not copies."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to(self, device: torch.device | str) -> SimParams:
        return SimParams(**{k: v.to(device) for k, v in self.tensors().items()})

    def index(self, idx: torch.Tensor) -> SimParams:
        return SimParams(**{k: v[idx] for k, v in self.tensors().items()})

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Copies of the fields, for checkpoints (loaded back as ``SimParams(**state)``)."""
        return {k: v.clone() for k, v in self.tensors().items()}


@dataclass
class SimOutputs:
    """State after the last step (or reset): float32 tensors on the simulator's device, (N, …).

    The backend's own buffers, overwritten in place by ``step``, ``reset`` and ``set_params``
    (a captured CUDA graph reads them by address). Read them as the simulator's properties of the
    same names (``sim.qpos``, …): a backend may compute some only when read (:mod:`.warp_gpu`).
    """

    qpos: torch.Tensor  # (N, nq)
    qvel: torch.Tensor  # (N, nv)
    foot_pos: torch.Tensor  # (N, 4, 3) foot positions, world frame
    foot_vel: torch.Tensor  # (N, 4, 3) foot linear velocities, world frame
    foot_force: torch.Tensor  # (N, 4) normal contact force on each foot (N)
    trunk_force: torch.Tensor  # (N,) on the trunk and payload (a fall when > 0: the payload too)
    leg_force: torch.Tensor  # (N, 8) on thighs (4) then calves (4), for the collision penalty
    torque: torch.Tensor  # (N, 12) joint torques applied in the last physics step (after limits)
    power: torch.Tensor  # (N,) Eq 13, Σ_i max(τ_i q̇_i, 0), mean over the control step's substeps
    total_mass: torch.Tensor  # (N,) robot mass plus payload mass (kg)


class Simulator(ABC):
    """N parallel copies of one robot, stepped ``decimation`` physics steps per control step, with
    PD position control at the physics rate; the state is torch tensors on :attr:`device`.

    Every field of :class:`SimOutputs` is a read-only property of the same name. Conventions
    (both backends, both robots):

    - joint / actuator order: FL, FR, RL, RR legs, each hip (abduction), thigh, calf;
    - ``qpos`` = base position (3), base quaternion w, x, y, z (4), 12 joint angles;
      ``qvel`` = base linear velocity in the world frame (3), base angular velocity in the
      base frame (3), 12 joint velocities (MuJoCo's free-joint convention);
    - foot order FL, FR, RL, RR; every tensor's leading dimension is ``num_envs``;
    - ``env_ids`` is a bool mask (N,) or an index tensor (k,); a per-env argument then has either
      N rows (only the selected ones are read) or one row per selected env.
    """

    num_envs: int
    device: torch.device
    dt: float  # physics time step (s)
    decimation: int  # physics steps per control step
    robot: RobotModel  # the compiled model and its facts (default pose, limits, foot radius, …)
    actuator: Actuator  # how targets become torques (the actuator group), set by the backend
    outputs: SimOutputs  # set by the backend; read through the properties
    if TYPE_CHECKING:  # the read-only properties made from SimOutputs' fields below the class
        qpos: torch.Tensor
        qvel: torch.Tensor
        foot_pos: torch.Tensor
        foot_vel: torch.Tensor
        foot_force: torch.Tensor
        trunk_force: torch.Tensor
        leg_force: torch.Tensor
        torque: torch.Tensor
        power: torch.Tensor
        total_mass: torch.Tensor

    @abstractmethod
    def set_params(self, env_ids: torch.Tensor, params: SimParams) -> None:
        """Apply per-env physical parameters (takes effect from the next step)."""

    @abstractmethod
    def reset(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Set the state of ``env_ids`` (also used for pushes: same qpos, changed qvel)."""

    @abstractmethod
    def step(self, q_target: torch.Tensor) -> None:
        """Advance every env by one control step towards joint targets ``q_target`` (N, 12)."""

    def torque_bounds(self, dof_vel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The torques (lo, hi), each (N, 12), that the actuator can apply at joint speeds
        ``dof_vel`` (N, 12): a joint whose :attr:`torque` sits at one of them is at its limit.
        Here the model's symmetric torque limits; an actuator whose envelope depends on speed
        (``actuator=dc_motor``) or saturates below them (``actuator=network``) narrows it."""
        hi = torch.as_tensor(self.robot.torque_limits, dtype=dof_vel.dtype, device=dof_vel.device)
        hi = hi.expand_as(dof_vel)
        return -hi, hi

    @property
    def capturable(self) -> bool:
        """Whether :meth:`step`, :meth:`reset` and :meth:`set_params` may be recorded into a torch
        CUDA graph (device work only, state updated in place); then :meth:`after_replay` must be
        called once per replay of a recorded step."""
        return False

    def after_replay(self) -> None:
        """Host-side bookkeeping of a control step run by replaying a recorded graph."""
        return None  # nothing by default (a simulator that counts steps on the host overrides it)

    @abstractmethod
    def state_dict(self) -> dict:
        """Physics state and per-env parameters (tensors), for checkpoints."""

    @abstractmethod
    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output: the run continues as if never stopped."""

    def _before_read(self, name: str) -> None:
        """Called before output ``name`` is read: a backend that computes some lazily does it here."""
        return None


def _output(name: str) -> property:
    def read(self: Simulator) -> torch.Tensor:
        self._before_read(name)
        return getattr(self.outputs, name)

    return property(read, doc=f"(N, …) :class:`SimOutputs`.{name}")


for _f in fields(SimOutputs):
    setattr(Simulator, _f.name, _output(_f.name))
