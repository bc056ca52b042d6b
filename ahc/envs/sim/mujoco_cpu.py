"""``sim=mujoco``: N Go2 envs on the CPU, one model copy each, stepped in parallel by
``mujoco.rollout`` on a thread pool (docs/design.md §7, "The two backends")."""

from __future__ import annotations

import copy
import os

import mujoco
import numpy as np
import torch
from mujoco import rollout
from omegaconf import DictConfig

from ahc.envs.actuators import Actuator, ActuatorState, check_actuators, default_actuator, torque_bounds
from ahc.envs.robots.builder import RobotModel, box_inertia
from ahc.envs.sim.base import SimOutputs, SimParams, Simulator

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
_CTRL = mujoco.mjtState.mjSTATE_CTRL.value


def resolve_threads(threads: int) -> int:
    """``threads: 0`` means every core this process may run on."""
    if threads > 0:
        return int(threads)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class MujocoCpuSim(Simulator):
    """The CPU backend. Outputs are float32 tensors on ``device`` (the Warp backend's dtype)."""

    def __init__(
        self,
        robot: RobotModel,
        sim_cfg: DictConfig,
        num_envs: int,
        device: torch.device | str = "cpu",
        actuator: Actuator | None = None,
    ):
        self.robot = robot
        self.actuator = actuator = actuator or default_actuator(robot)
        check_actuators(actuator, robot)
        self.num_envs = n = int(num_envs)
        self.device = torch.device(device)
        self.dt = float(sim_cfg.dt)
        self.decimation = dec = int(sim_cfg.decimation)
        self.nthread = resolve_threads(int(sim_cfg.threads))

        template = copy.copy(robot.model)
        template.opt.timestep = self.dt
        # Keep a diverged state (NaN) visible instead of silently resetting to qpos0: the task
        # detects it and resets that env. Set here, not in the shared model: Warp lacks the flag.
        template.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.models = [copy.copy(template) for _ in range(n)]
        self._datas = [mujoco.MjData(template) for _ in range(self.nthread)]
        self._pool = rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        self._scratch = self._datas[0]  # for mj_setConst / mj_forward outside the rollout

        nq, nv, nu = template.nq, template.nv, template.nu
        self.nstate = nstate = mujoco.mj_stateSize(template, _FULL)
        self._state0 = np.zeros((n, nstate))  # state at the start of the next step (time, qpos, qvel, …)
        self._state = np.zeros((n, dec, nstate))  # rollout output, every substep
        self._sensor = np.zeros((n, dec, template.nsensordata))
        self._ctrl = np.zeros((n, dec, nu))
        # Torque-computing actuators step the physics one step at a time (the torque depends on
        # the state at each step's start): one-step rollout buffers, the targets, the law's state.
        self._torque_mode = actuator.applies_torque
        if self._torque_mode:
            self._target = np.zeros((n, nu))
            self._target[:] = robot.default_joint_pos
            self._act_state = ActuatorState(actuator, n, robot.default_joint_pos)
            self._state1 = np.zeros((n, 1, nstate))
            self._sensor1 = np.zeros((n, 1, template.nsensordata))
            self._ctrl1 = np.zeros((n, 1, nu))

        # Float64 views of the rollout buffers, and the float32 outputs. The conversion runs in
        # numpy: torch's intra-op threads would compete with the rollout pool for the cores
        # (docs/history.md, "Torch threads").
        sl = robot.sensor_slices
        self._tau, self._jvel = self._sensor[..., sl["actuator_force"]], self._sensor[..., sl["joint_vel"]]
        self._power_tmp = np.zeros((n, dec, nu))
        last = self._sensor[:, -1]
        self._src = {
            "qpos": self._state0[:, 1 : 1 + nq],
            "qvel": self._state0[:, 1 + nq : 1 + nq + nv],
            "foot_pos": last[:, sl["foot_pos"]].reshape(n, 4, 3),
            "foot_vel": last[:, sl["foot_vel"]].reshape(n, 4, 3),
            "foot_force": last[:, sl["foot_touch"]],
            "torque": last[:, sl["actuator_force"]],
        }
        self._trunk_zones = [sl["trunk_touch"], sl["payload_touch"]]
        self._leg_zones = [sl["thigh_touch"], sl["calf_touch"]]
        shapes = {
            "qpos": (nq,), "qvel": (nv,), "foot_pos": (4, 3), "foot_vel": (4, 3), "foot_force": (4,),
            "trunk_force": (), "leg_force": (8,), "torque": (nu,), "power": (),
        }  # fmt: skip
        self._np32 = {k: np.zeros((n, *shape), dtype=np.float32) for k, shape in shapes.items()}
        self._cpu32 = cpu = {k: torch.from_numpy(v) for k, v in self._np32.items()}  # zero-copy
        on_device = cpu if self.device.type == "cpu" else {k: v.to(self.device) for k, v in cpu.items()}
        total_mass = torch.zeros(n, dtype=torch.float32, device=self.device)
        self.outputs = SimOutputs(**on_device, total_mass=total_mass)

        # Nominal model values that set_params scales or offsets.
        pid = robot.payload_body_id
        self._payload_ipos0 = template.body_ipos[pid].copy()
        self._friction_geoms = np.append(robot.foot_geom_ids, robot.floor_geom_id)
        self._solref_geoms = np.append(robot.robot_geom_ids, robot.floor_geom_id)
        self.params = SimParams(
            payload_mass=torch.full((n,), float(template.body_mass[pid])),
            payload_com=torch.zeros(n, 3),
            friction=torch.full((n,), float(template.geom_friction[robot.floor_geom_id, 0])),
            contact_damping=torch.full((n,), float(template.geom_solref[robot.floor_geom_id, 1])),
            kp_factor=torch.ones(n),
            kd_factor=torch.ones(n),
            motor_strength=torch.ones(n, nu),
        )
        self.set_params(torch.arange(n), self.params)

        qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float64).expand(n, -1)
        self._ctrl[:] = 0.0 if self._torque_mode else robot.default_joint_pos
        self.reset(torch.arange(n), qpos, torch.zeros(n, nv, dtype=torch.float64))

    # ------------------------------------------------------------------ parameters
    def set_params(self, env_ids: torch.Tensor, params: SimParams) -> None:
        ids = self._ids(env_ids)
        if ids.size == 0:
            return
        p = {name: self._rows(env_ids, ids, value) for name, value in params.tensors().items()}
        robot = self.robot
        pid = robot.payload_body_id
        inertia = box_inertia(p["payload_mass"], robot.payload_half_size)
        kp = robot.kp * p["kp_factor"][:, None] * p["motor_strength"]
        kd = robot.kd * p["kd_factor"][:, None] * p["motor_strength"]
        for k, i in enumerate(ids):
            m = self.models[i]
            m.body_mass[pid] = p["payload_mass"][k]
            m.body_inertia[pid] = inertia[k]
            m.body_ipos[pid] = self._payload_ipos0 + p["payload_com"][k]
            m.geom_friction[self._friction_geoms, 0] = p["friction"][k]
            m.geom_solref[self._solref_geoms, 1] = p["contact_damping"][k]
            if not self._torque_mode:
                # τ = strength · (kp (q* − q) − kd q̇), clipped to the torque limit afterwards.
                m.actuator_gainprm[:, 0] = kp[k]
                m.actuator_biasprm[:, 1] = -kp[k]
                m.actuator_biasprm[:, 2] = -kd[k]
            # Masses changed: recompute the derived constants (subtree masses, the inverse
            # weights that scale constraint softness) as compiling would have.
            mujoco.mj_setConst(m, self._scratch)
        for name, dst in self.params.tensors().items():
            dst[torch.from_numpy(ids)] = torch.from_numpy(p[name]).to(torch.float32)
        self.outputs.total_mass.copy_((robot.robot_mass + self.params.payload_mass).to(self.device))

    # ------------------------------------------------------------------ state
    def reset(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        ids = self._ids(env_ids)
        if ids.size == 0:
            return
        # The whole state row is rewritten (time, act, … zeroed), so nothing of a diverged env
        # survives its reset (rollout starts every env's step from a zero warmstart).
        self._state0[ids] = 0.0
        self._src["qpos"][ids] = self._rows(env_ids, ids, qpos)
        self._src["qvel"][ids] = self._rows(env_ids, ids, qvel)
        if self._torque_mode:
            idx = torch.from_numpy(ids)
            q, qd = torch.from_numpy(self._src["qpos"][ids, 7:]), torch.from_numpy(self._src["qvel"][ids, 6:])
            offset = self.params.motor_offset
            assert offset is not None  # SimParams.__post_init__ fills it
            self._act_state.reset(idx, q, qd, offset[idx].to(torch.float64))
        # Sensors of the new state, as if it had been reached by a step holding the last targets.
        d = self._scratch
        for i in ids:
            m = self.models[i]
            mujoco.mj_setState(m, d, self._state0[i], _FULL)
            d.ctrl[:] = self._ctrl[i, -1]
            d.qacc_warmstart[:] = 0.0
            mujoco.mj_forward(m, d)
            self._sensor[i] = d.sensordata
        self._publish(ids)

    def step(self, q_target: torch.Tensor) -> None:
        t0 = self._state0[:, 0].copy()
        if self._torque_mode:
            self._target[:] = q_target.detach().to("cpu", torch.float64).numpy()
            self._step_torques()
        else:
            self._ctrl[:] = q_target.detach().to("cpu", torch.float64).numpy()[:, None, :]
            self._step_servos()
        # rollout stops stepping an env at a MuJoCo warning and repeats its last state: its clock
        # fell behind. Mark it diverged so the task resets it.
        stalled = self._state0[:, 0] < t0 + (self.decimation - 0.5) * self.dt
        if stalled.any():
            self._state0[stalled, 1:] = np.nan
        self._publish(None)

    def _step_servos(self) -> None:
        """MuJoCo's servos: the whole control step in one rollout."""
        self._pool.rollout(
            self.models,
            self._datas,
            self._state0,
            self._ctrl,
            control_spec=_CTRL,
            skip_checks=True,
            nstep=self.decimation,
            state=self._state,
            sensordata=self._sensor,
        )
        np.copyto(self._state0, self._state[:, -1])

    def _step_torques(self) -> None:
        """The actuator's torque law before each physics step, then one rollout step (its
        warmstart restarts from zero each step, as it does each control step for the servos)."""
        nq = self.robot.nq
        nv = self.robot.nv
        q = torch.from_numpy(self._state0[:, 8 : 1 + nq])  # views: they follow _state0 in place
        qd = torch.from_numpy(self._state0[:, 7 + nq : 1 + nq + nv])
        p = {k: v.to(torch.float64) for k, v in self.params.tensors().items()}
        target = torch.from_numpy(self._target)
        law = self._act_state.torque
        for k in range(self.decimation):
            tau = law(q, qd, target, p["motor_offset"], p["motor_strength"], p["kp_factor"], p["kd_factor"])
            self._ctrl1[:, 0] = tau.numpy()
            self._pool.rollout(
                self.models, self._datas, self._state0, self._ctrl1, control_spec=_CTRL, skip_checks=True,
                nstep=1, state=self._state1, sensordata=self._sensor1,
            )  # fmt: skip
            self._state[:, k] = self._state1[:, 0]
            self._sensor[:, k] = self._sensor1[:, 0]
            self._ctrl[:, k] = tau
            np.copyto(self._state0, self._state1[:, 0])

    def _publish(self, rows: np.ndarray | None) -> None:
        """Convert the float64 buffers into the float32 outputs (all envs, or ``rows``)."""
        sel = slice(None) if rows is None else rows
        out = self._np32
        for key, value in self._src.items():
            out[key][sel] = value[sel]
        last = self._sensor[sel, -1]
        out["trunk_force"][sel] = sum(last[:, z].sum(1) for z in self._trunk_zones)
        out["leg_force"][sel] = np.concatenate([last[:, z] for z in self._leg_zones], axis=1)
        # Eq 13 per substep, then the mean over the control step.
        tmp = self._power_tmp[sel]
        np.multiply(self._tau[sel], self._jvel[sel], out=tmp)
        np.maximum(tmp, 0.0, out=tmp)
        out["power"][sel] = tmp.sum(axis=2).mean(axis=1)
        if self.device.type != "cpu":
            for key, src in self._cpu32.items():
                dst = getattr(self.outputs, key)
                if rows is None:
                    dst.copy_(src)
                else:
                    idx = torch.from_numpy(rows)
                    dst[idx.to(self.device)] = src[idx].to(self.device)

    # ------------------------------------------------------------------ env_ids helpers
    def _ids(self, env_ids: torch.Tensor) -> np.ndarray:
        """Indices from a bool mask (N,) or an index tensor (k,)."""
        env_ids = torch.as_tensor(env_ids).detach().cpu()
        if env_ids.dtype == torch.bool:
            return env_ids.nonzero().flatten().numpy()
        return env_ids.to(torch.int64).flatten().numpy()

    def _rows(self, env_ids: torch.Tensor, ids: np.ndarray, value: torch.Tensor) -> np.ndarray:
        """The rows of ``value`` for ``ids``: ``value`` holds all N envs (bool mask) or one row per id."""
        value = torch.as_tensor(value).detach().to("cpu", torch.float64)
        is_mask = torch.as_tensor(env_ids).dtype == torch.bool
        if is_mask and value.shape[0] == self.num_envs:
            value = value[torch.from_numpy(ids)]
        if value.shape[0] != ids.size:
            raise ValueError(
                f"expected {ids.size} rows (or {self.num_envs} with a mask), got {value.shape[0]}"
            )
        return value.numpy()

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Physics state and per-env parameters, enough to continue bit for bit."""
        state = {
            "state": torch.from_numpy(self._state0.copy()),
            "ctrl": torch.from_numpy(self._ctrl[:, -1].copy()),
            "params": self.params.state_dict(),
        }
        if self._torque_mode:
            state["actuator"] = {
                "target": torch.from_numpy(self._target.copy()),
                **self._act_state.state_dict(),
            }
        return state

    def load_state_dict(self, state: dict) -> None:
        everyone = torch.arange(self.num_envs)
        self.set_params(everyone, SimParams(**state["params"]))
        self._ctrl[:] = state["ctrl"].numpy()[:, None, :]
        nq, nv = self.robot.nq, self.robot.nv
        s = state["state"].numpy()
        self.reset(everyone, torch.from_numpy(s[:, 1 : 1 + nq]), torch.from_numpy(s[:, 1 + nq : 1 + nq + nv]))
        np.copyto(self._state0, s)
        if self._torque_mode:
            if "actuator" not in state:
                raise ValueError(
                    f"not an actuator={self.actuator.name} state: resume with the actuator it was saved with"
                )
            self._target[:] = state["actuator"]["target"].numpy()
            self._act_state.load_state_dict(state["actuator"])

    def torque_bounds(self, dof_vel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return torque_bounds(self.actuator, dof_vel, self.params.motor_strength.to(dof_vel.device))

    def close(self) -> None:
        """Stop the thread pool (also done at interpreter exit)."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
