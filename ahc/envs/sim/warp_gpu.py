"""``sim=warp``: N Go2 envs as the worlds of one MuJoCo Warp model, state shared with torch, one
control step one replay of a captured graph (docs/design.md §7, "The two backends")."""

from __future__ import annotations

import logging
from contextlib import ExitStack

import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp
from omegaconf import DictConfig
from tensordict import TensorDict

from ahc.envs.actuators import Actuator, check_actuators, default_actuator, torque_bounds
from ahc.envs.robots.builder import RobotModel
from ahc.envs.sim import warp_kernels as kernels
from ahc.envs.sim.base import SimOutputs, SimParams, Simulator
from ahc.envs.sim.payload_inertia import PayloadInertia
from ahc.envs.sim.warp_actuator import WarpActuator
from ahc.errors import AhcError
from ahc.inplace import load_tree, masked_copy_
from ahc.placement import warp_device

log = logging.getLogger("ahc.sim.warp")

# Model fields with one row per world; every other field is shared by all worlds.
BATCHED_FIELDS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "geom_friction",
    "geom_solref",
    "actuator_gainprm",
    "actuator_biasprm",
)
# Overflows that make a world's physics wrong: dropped constraint rows or contacts.
ROW_BITS = int(mjw.OverflowType.NEFC | mjw.OverflowType.NJMAX_NNZ)
CONTACT_BITS = int(mjw.OverflowType.BROADPHASE | mjw.OverflowType.NARROWPHASE | mjw.OverflowType.CCD)
CAPACITY_BITS = ROW_BITS | CONTACT_BITS
ITERATION_BIT = int(mjw.OverflowType.ITERATIONS)  # the solver stopped at its cap: expected, counted

# Sensor output columns (one packed float32 array; the SimOutputs fields are views of it).
_OUT = {
    "torque": (12,),
    "foot_pos": (4, 3),
    "foot_vel": (4, 3),
    "foot_force": (4,),
    "leg_force": (8,),
    "trunk_force": (),
    "power": (),
}


class SimulationError(AhcError):
    """The simulation cannot go on as configured (e.g. a contact capacity overflowed)."""


# ---------------------------------------------------------------------------------- backend


class WarpSim(Simulator):
    """The MuJoCo Warp backend. Outputs are float32 torch tensors on ``device`` (views, no copies)."""

    def __init__(
        self,
        robot: RobotModel,
        sim_cfg: DictConfig,
        num_envs: int,
        device: torch.device | str = "cuda",
        actuator: Actuator | None = None,
    ):
        self.robot = robot
        self.actuator = actuator = actuator or default_actuator(robot)
        check_actuators(actuator, robot)
        self._torque_mode = actuator.applies_torque
        self.num_envs = n = int(num_envs)
        self.device = warp_device(str(sim_cfg.device), device)
        self.dt = float(sim_cfg.dt)
        self.decimation = int(sim_cfg.decimation)
        self.check_every = int(sim_cfg.overflow_check_every)
        self.on_overflow = str(sim_cfg.on_overflow)
        if not bool(sim_cfg.verbose):
            wp.config.log_level = wp.LOG_WARNING  # no line per compiled kernel module
        wp.init()  # before wp.stream_from_torch
        self._wp_device = wp.get_device(str(self.device))

        mjm = robot.model  # compiled with sim_cfg's options (build_robot), timestep included
        self.nconmax, self.njmax = int(sim_cfg.nconmax), int(sim_cfg.njmax)
        with wp.ScopedDevice(self._wp_device):
            self.model = mjw.put_model(mjm, batch_sizes={f: n for f in BATCHED_FIELDS})
            # We report overflows ourselves (check()); kernel printf per world and step would flood.
            self.model.opt.warn_overflow = 0
            # Stable contact and constraint order and order-invariant atomics (sim.deterministic).
            self.model.opt.deterministic = bool(sim_cfg.deterministic)
            self.data = mjw.make_data(mjm, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
            self._power_acc = wp.zeros(n, dtype=wp.float32)
            self._sticky = wp.zeros(n, dtype=wp.int32)
            self._stats = wp.zeros(4, dtype=wp.int32)
            self._stale = wp.zeros(n, dtype=wp.bool)
            self._ncols = sum(int(np.prod(s)) for s in _OUT.values())
            self._out = wp.zeros((n, self._ncols), dtype=wp.float32)
            self._gather: wp.array = wp.array(self._gather_index(), dtype=wp.int32)
        # Those arrays were filled on Warp's own stream; from here on, Warp runs on torch's.
        wp.synchronize_device(self._wp_device)
        self._streams: dict[int, wp.Stream] = {}

        d, mw = self.data, self.model
        view = wp.to_torch
        self._qpos, self._qvel, self._ctrl = view(d.qpos), view(d.qvel), view(d.ctrl)
        self._warm, self._time, self._act = view(d.qacc_warmstart), view(d.time), view(d.act)
        self._stale_t, self._out_t = view(self._stale), view(self._out)
        sensors, col = {}, 0
        for name, shape in _OUT.items():
            k = int(np.prod(shape))
            v = self._out_t[:, col : col + k]
            sensors[name] = v.unflatten(1, shape) if len(shape) > 1 else (v if shape else v[:, 0])
            col += k
        total_mass = torch.zeros(n, dtype=torch.float32, device=self.device)
        self.outputs = SimOutputs(qpos=self._qpos, qvel=self._qvel, **sensors, total_mass=total_mass)
        # What a checkpoint holds besides the parameters, under its keys: views of Warp's arrays,
        # saved as copies and loaded in place (a captured graph keeps reading the same memory).
        self._persistent = TensorDict(
            {"qpos": self._qpos, "qvel": self._qvel, "act": self._act, "qacc_warmstart": self._warm,
             "time": self._time, "ctrl": self._ctrl, "outputs": self._out_t, "stale": self._stale_t},
            batch_size=[n],
        )  # fmt: skip
        self._m = {f: view(getattr(mw, f)) for f in BATCHED_FIELDS}

        pid = robot.payload_body_id
        self._pid = pid
        self._friction_geoms = torch.as_tensor(
            np.append(robot.foot_geom_ids, robot.floor_geom_id), device=self.device
        )
        self._solref_geoms = torch.as_tensor(
            np.append(robot.robot_geom_ids, robot.floor_geom_id), device=self.device
        )
        self._inertia = PayloadInertia(robot, self.device)
        # sim.compile: set_params and reset, which the task calls every step with masks, are
        # ~40 small kernels (the mass-derived constants in float64 among them); fused into few.
        compiled = bool(sim_cfg.compile)
        self._set_params = torch.compile(self._set_params_eager) if compiled else self._set_params_eager
        self._reset = torch.compile(self._reset_eager) if compiled else self._reset_eager
        self.params = SimParams(
            payload_mass=torch.full((n,), float(mjm.body_mass[pid]), device=self.device),
            payload_com=torch.zeros(n, 3, device=self.device),
            friction=torch.full((n,), float(mjm.geom_friction[robot.floor_geom_id, 0]), device=self.device),
            contact_damping=torch.full(
                (n,), float(mjm.geom_solref[robot.floor_geom_id, 1]), device=self.device
            ),
            kp_factor=torch.ones(n, device=self.device),
            kd_factor=torch.ones(n, device=self.device),
            motor_strength=torch.ones(n, mjm.nu, device=self.device),
        )
        # network / dc_motor: the torque law's kernels and buffers, launched before each physics step.
        self._actuator = None
        if self._torque_mode:
            with wp.ScopedDevice(self._wp_device):
                self._actuator = WarpActuator(actuator, n, robot.default_joint_pos, self.device, self.params)
            wp.synchronize_device(self._wp_device)
            self._persistent["actuator"] = TensorDict(self._actuator.persistent(), batch_size=[n])
        self._maybe_stale = False
        self._steps = 0
        everyone = torch.ones(n, dtype=torch.bool, device=self.device)
        self.set_params(everyone, self.params)
        if self._torque_mode:
            self._ctrl.zero_()  # the motors' torques; the targets live in the actuator's buffer
        else:
            self._ctrl.copy_(torch.as_tensor(robot.default_joint_pos, dtype=torch.float32))
        qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32, device=self.device).expand(n, -1)
        self.reset(everyone, qpos, torch.zeros(n, mjm.nv, device=self.device))

        self._external_graphs: list = []  # Warp's records of captures into torch graphs
        self.use_graph = bool(sim_cfg.graph)
        self._step_graph = self._refresh_graph = None
        if self.use_graph:
            self._capture()

    # ------------------------------------------------------------------ warp plumbing
    def _gather_index(self) -> np.ndarray:
        sl = self.robot.sensor_slices
        groups = ("actuator_force", "foot_pos", "foot_vel", "foot_touch", "thigh_touch", "calf_touch")
        idx = np.concatenate([np.arange(sl[g].start, sl[g].stop) for g in groups])
        if idx.size + 2 != sum(int(np.prod(s)) for s in _OUT.values()):
            raise AssertionError("output layout and sensor groups disagree")
        return idx.astype(np.int32)

    def _scope(self):
        """Warp launches on this device and on torch's current stream (ordered with torch's ops)."""
        stack = ExitStack()
        stack.enter_context(wp.ScopedDevice(self._wp_device))
        if self.device.type == "cuda":
            stack.enter_context(wp.ScopedStream(self._warp_stream(torch.cuda.current_stream(self.device)),
                                                sync_enter=False))  # fmt: skip
        return stack

    def _warp_stream(self, stream: torch.cuda.Stream) -> wp.Stream:
        """Warp's handle on a torch stream (cached: one per stream the caller uses)."""
        key = stream.cuda_stream
        if key not in self._streams:
            self._streams[key] = wp.stream_from_torch(stream)
        return self._streams[key]

    def _launch_publish(self, only_stale: bool) -> None:
        sl = self.robot.sensor_slices
        wp.launch(
            kernels.publish,
            dim=self.num_envs,
            inputs=[
                self.data.sensordata, self._gather, sl["trunk_touch"].start, sl["payload_touch"].start,
                sl["actuator_force"].start, sl["joint_vel"].start, self.robot.model.nu, self._power_acc,
                1.0 / self.decimation, int(only_stale), self._stale,
            ],
            outputs=[self._out],
        )  # fmt: skip

    def _substeps(self) -> None:
        """One control step of Warp work: what the step graph holds."""
        d, m, sl = self.data, self.model, self.robot.sensor_slices
        for k in range(self.decimation):
            if self._actuator is not None:
                self._actuator.launch(d)
            mjw.step(m, d)
            wp.launch(
                kernels.accumulate_power,
                dim=self.num_envs,
                inputs=[d.sensordata, sl["actuator_force"].start, sl["joint_vel"].start, m.nu, int(k == 0)],
                outputs=[self._power_acc],
            )
            wp.launch(
                kernels.guard,
                dim=self.num_envs,
                inputs=[d.overflow, d.nefc, d.nacon, d.ncollision, CAPACITY_BITS, ITERATION_BIT],
                outputs=[d.qpos, d.qvel, self._sticky, self._stats],
            )
        self._launch_publish(only_stale=False)

    def _refresh_work(self) -> None:
        mjw.forward(self.model, self.data)
        self._launch_publish(only_stale=True)

    def _capture(self) -> None:
        """Record the step and refresh work as graphs; plain launches if this device cannot."""
        try:
            self._step_graph = self._record(self._substeps)
            self._refresh_graph = self._record(self._refresh_work)
        except Exception as exc:  # e.g. CUDA without memory pools: mujoco_warp allocates in step
            log.warning(
                "MuJoCo Warp: graph capture failed on %s (%s); using plain launches", self.device, exc
            )
            self.use_graph = False
            self._step_graph = self._refresh_graph = None

    def _record(self, fn):
        if self.device.type == "cuda":
            # CUDA cannot capture on the legacy default stream: record on a side stream; the graph
            # is then launched on torch's current stream.
            side = torch.cuda.Stream(self.device)
            side.wait_stream(torch.cuda.current_stream(self.device))
            with torch.cuda.stream(side), wp.ScopedDevice(self._wp_device):
                with wp.ScopedStream(wp.stream_from_torch(side), sync_enter=False), wp.ScopedCapture() as cap:
                    fn()
            torch.cuda.current_stream(self.device).wait_stream(side)
        else:
            with wp.ScopedDevice(self._wp_device), wp.ScopedCapture() as cap:
                fn()
        return cap.graph

    def _run(self, graph, fn) -> None:
        with self._scope():
            if self._torch_capturing():
                self._run_in_torch_capture(fn)
            elif graph is not None:
                wp.capture_launch(graph)
            else:
                fn()

    def _torch_capturing(self) -> bool:
        return self.device.type == "cuda" and torch.cuda.is_current_stream_capturing()

    def _run_in_torch_capture(self, fn) -> None:
        """The caller is recording a torch CUDA graph (the whole training step, ahc.rl.rollout):
        issue the plain launches into it, with Warp told of the external capture so that its
        allocations are capture-safe. The Warp graph object keeps those allocations alive."""
        stream = self._warp_stream(torch.cuda.current_stream(self.device))
        wp.capture_begin(stream=stream, external=True)
        try:
            fn()
        finally:
            self._external_graphs.append(wp.capture_end(stream=stream))

    def _refresh(self) -> None:
        """Sensor outputs of the envs reset since the last step (one batched forward)."""
        if self._maybe_stale:
            self._run(self._refresh_graph, self._refresh_work)
            self._maybe_stale = False

    # ------------------------------------------------------------------ env_ids helpers
    def _mask_rows(
        self, env_ids: torch.Tensor, value: torch.Tensor, current: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(mask (N,), N rows) from a mask with N rows, or ids / a mask with one row per env."""
        env_ids = torch.as_tensor(env_ids, device=self.device)
        value = torch.as_tensor(value).detach().to(self.device, current.dtype)
        n = self.num_envs
        if env_ids.dtype == torch.bool:
            if value.shape[0] == n:
                return env_ids, value
            env_ids = env_ids.nonzero().flatten()  # k rows for a mask: a host sync, never in the task
        ids = env_ids.to(torch.int64).flatten()
        if value.shape[0] != ids.numel():
            raise ValueError(f"expected {ids.numel()} rows (or {n} with a mask), got {value.shape[0]}")
        mask = torch.zeros(n, dtype=torch.bool, device=self.device)
        mask[ids] = True
        full = current.clone()
        full[ids] = value
        return mask, full

    # ------------------------------------------------------------------ parameters
    def set_params(self, env_ids: torch.Tensor, params: SimParams) -> None:
        self._set_params(env_ids, params)

    def _set_params_eager(self, env_ids: torch.Tensor, params: SimParams) -> None:
        mask: torch.Tensor | None = None
        for name, cur in self.params.tensors().items():
            m, full = self._mask_rows(env_ids, getattr(params, name), cur)
            mask = m
            masked_copy_(cur, m, full)
        assert mask is not None  # SimParams has fields, and every one gives the same mask
        p, robot, fm, pid = self.params, self.robot, self._m, self._pid
        derived = self._inertia(p.payload_mass, p.payload_com)
        f32 = lambda x: x.to(torch.float32)  # noqa: E731
        masked_copy_(fm["body_mass"][:, pid], mask, f32(p.payload_mass))
        masked_copy_(fm["body_inertia"][:, pid], mask, f32(derived["inertia"]))
        masked_copy_(fm["body_ipos"][:, pid], mask, f32(derived["ipos"]))
        masked_copy_(fm["body_subtreemass"], mask, f32(derived["body_subtreemass"]))
        masked_copy_(fm["body_invweight0"], mask, f32(derived["body_invweight0"]))
        masked_copy_(fm["dof_invweight0"], mask, f32(derived["dof_invweight0"]))
        for key, geoms, col, value in (("geom_friction", self._friction_geoms, 0, p.friction),
                                       ("geom_solref", self._solref_geoms, 1, p.contact_damping)):  # fmt: skip
            old = fm[key][:, geoms, col]  # a copy (index list): merged, then written back
            fm[key][:, geoms, col] = torch.where(mask[:, None], value[:, None], old)
        if not self._torque_mode:
            # τ = strength · (kp (q* − q) − kd q̇), clipped to the torque limit afterwards.
            kp = robot.kp * p.kp_factor[:, None] * p.motor_strength
            kd = robot.kd * p.kd_factor[:, None] * p.motor_strength
            masked_copy_(fm["actuator_gainprm"][:, :, 0], mask, kp)
            masked_copy_(fm["actuator_biasprm"][:, :, 1], mask, -kp)
            masked_copy_(fm["actuator_biasprm"][:, :, 2], mask, -kd)
        self.outputs.total_mass.copy_(robot.robot_mass + p.payload_mass)

    # ------------------------------------------------------------------ state
    def reset(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        self._reset(env_ids, qpos, qvel)
        self._maybe_stale = True

    def _reset_eager(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        mask, qpos = self._mask_rows(env_ids, qpos, self._qpos)
        _, qvel = self._mask_rows(env_ids, qvel, self._qvel)
        masked_copy_(self._qpos, mask, qpos)
        masked_copy_(self._qvel, mask, qvel)
        # Nothing of a diverged world's solver or clock survives its reset (as on the CPU).
        for buf in (self._warm, self._time, self._act):
            if buf.numel():
                masked_copy_(buf, mask, torch.zeros_like(buf))
        if self._actuator is not None:
            self._actuator.reset_(mask, self._qpos[:, 7:], self._qvel[:, 6:])
        self._stale_t.logical_or_(mask)

    def step(self, q_target: torch.Tensor) -> None:
        (self._ctrl if self._actuator is None else self._actuator.target_t).copy_(q_target.detach())
        self._run(self._step_graph, self._substeps)
        self._maybe_stale = False  # the publish kernel rewrote every world's outputs
        if not self._torch_capturing():
            self.after_replay()

    @property
    def capturable(self) -> bool:
        return self.device.type == "cuda"

    def after_replay(self) -> None:
        """Host-side bookkeeping of one control step: counts it and, every
        ``overflow_check_every`` steps, checks the overflow record. :meth:`step` calls it; a
        caller replaying a captured step calls it once per replay."""
        self._steps += 1
        if self.check_every and self._steps % self.check_every == 0:
            self.check()

    # ------------------------------------------------------------------ overflow
    def check(self) -> dict:
        """Read (one host sync) and clear the overflow record since the last check.

        Returns counts: worlds NaN-ed per overflowed capacity, peak contacts / broadphase pairs
        (all worlds) and constraint rows (one world) against their capacities, and the number of
        world-substeps whose solver stopped at ``iterations`` (normal with a small cap). Logs a
        warning, or raises :class:`SimulationError` with ``sim.on_overflow=raise``, on an overflow.
        """
        with self._scope():
            sticky = self._sticky.numpy().copy()  # CPU arrays: numpy() is a view, zeroed below
            stats = self._stats.numpy().copy()
            self._sticky.zero_()
            self._stats.zero_()
        report = {
            "worlds_nefc_overflow": int(((sticky & ROW_BITS) != 0).sum()),
            "worlds_contact_overflow": int(((sticky & CONTACT_BITS) != 0).sum()),
            "peak_nefc": int(stats[kernels.PEAK_NEFC]),
            "njmax": self.njmax,
            "peak_contacts": int(stats[kernels.PEAK_NACON]),
            "peak_broadphase_pairs": int(stats[kernels.PEAK_NCOLLISION]),
            "naconmax": int(self.data.naconmax),
            "iteration_capped_substeps": int(stats[kernels.ITER_CAPPED]),
        }
        if report["worlds_nefc_overflow"] or report["worlds_contact_overflow"]:
            msg = (
                f"MuJoCo Warp capacity overflow, the affected envs were reset as blow-ups: "
                f"{report['worlds_nefc_overflow']} envs over sim.njmax={self.njmax} constraint rows "
                f"(peak {report['peak_nefc']}), {report['worlds_contact_overflow']} envs lost contacts "
                f"(peak {report['peak_contacts']} contacts / {report['peak_broadphase_pairs']} broadphase "
                f"pairs of {report['naconmax']} = sim.nconmax={self.nconmax} × {self.num_envs} envs); "
                "raise sim.njmax / sim.nconmax"
            )
            if self.on_overflow == "raise":
                raise SimulationError(msg)
            log.warning(msg)
        return report

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Physics state, solver warmstart, controls, outputs and per-env parameters (tensors)."""
        return {**self._persistent.clone().to_dict(), "params": self.params.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        missing = {"qpos", "qvel", "qacc_warmstart", "ctrl", "params"} - set(state)
        if self._torque_mode and "actuator" not in state:
            raise ValueError(
                f"not an actuator={self.actuator.name} state: resume with the actuator it was saved with"
            )
        if missing:
            raise ValueError(
                f"not a sim=warp state (missing {', '.join(sorted(missing))}): resume with the sim it was saved from"
            )
        everyone = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        self.set_params(everyone, SimParams(**state["params"]))
        load_tree(self._persistent, state, "sim state")
        self._maybe_stale = True  # conservative: recomputes only the envs marked stale

    def torque_bounds(self, dof_vel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return torque_bounds(self.actuator, dof_vel, self.params.motor_strength.to(dof_vel.device))

    # ------------------------------------------------------------------ outputs
    def _before_read(self, name: str) -> None:
        if name in _OUT:  # a sensor output: those of envs reset since the last step are stale
            self._refresh()

    def close(self) -> None:
        """Nothing to stop (the CPU backend's has a thread pool); for interface symmetry."""
