"""The torque-computing actuators (``actuator=network``, ``dc_motor``) as Warp kernels.

The law is :class:`ahc.envs.actuators.ActuatorState`'s; here it runs before every
``mujoco_warp.step`` inside the simulator's control step, so that it is recorded in the step's
graph (Warp's own or the whole training step's torch CUDA graph) like the physics. One physics
step's torque is: a kernel that advances the lag buffer and the (q − q*, q̇) histories and, for
the network, writes its inputs; the network's dense layers, one kernel each; a kernel that
scales, clips and writes ``ctrl`` (the torque motors' input); with ``actuator.fused`` the network's
step is one kernel instead (:mod:`ahc.envs.sim.warp_fused`). Every buffer is a Warp array shared
with torch (``wp.to_torch`` views), persistent and updated in place.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from ahc.envs.actuator_network import ACTIVATIONS, HISTORY, MAX_FUSED_LAYERS
from ahc.envs.actuators import Actuator

_NONE = -1  # no activation (the output layer)


@wp.func
def _activate(x: float, act: int) -> float:
    if act == 0:  # softsign
        return x / (1.0 + wp.abs(x))
    if act == 1:
        return wp.tanh(x)
    if act == 2:  # elu
        if x > 0.0:
            return x
        return wp.exp(x) - 1.0
    if act == 3:  # relu
        return wp.max(x, 0.0)
    if act == 4:  # leaky_relu, slope 0.01
        if x > 0.0:
            return x
        return 0.01 * x
    return x


@wp.kernel
def _advance(
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    target: wp.array2d(dtype=wp.float32),
    offset: wp.array2d(dtype=wp.float32),
    lag: wp.array3d(dtype=wp.float32),
    err: wp.array3d(dtype=wp.float32),
    vel: wp.array3d(dtype=wp.float32),
    write_inputs: int,
    x: wp.array2d(dtype=wp.float32),
    delayed: wp.array2d(dtype=wp.float32),
):
    """World w, joint j: the target enters the lag buffer (oldest first), the one ``lag_steps``
    physics steps old comes out (+ the motor offset); the histories shift (newest first)."""
    w, j = wp.tid()  # type: ignore[misc]  # Warp's stub types tid() as a union of every arity
    n = lag.shape[1]
    for k in range(n - 1):
        lag[w, k, j] = lag[w, k + 1, j]
    lag[w, n - 1, j] = target[w, j]
    tgt = lag[w, 0, j] + offset[w, j]
    delayed[w, j] = tgt
    q = qpos[w, 7 + j]
    qd = qvel[w, 6 + j]
    for k in range(err.shape[1] - 1, 0, -1):
        err[w, k, j] = err[w, k - 1, j]
        vel[w, k, j] = vel[w, k - 1, j]
    err[w, 0, j] = q - tgt
    vel[w, 0, j] = qd
    if write_inputs != 0:
        r = w * 12 + j
        h = err.shape[1]
        for k in range(h):
            x[r, k] = err[w, k, j]
            x[r, h + k] = vel[w, k, j]


@wp.kernel
def _dense(
    x: wp.array2d(dtype=wp.float32),
    weight: wp.array2d(dtype=wp.float32),
    bias: wp.array(dtype=wp.float32),
    act: int,
    y: wp.array2d(dtype=wp.float32),
):
    r, o = wp.tid()  # type: ignore[misc]  # Warp's stub types tid() as a union of every arity
    s = bias[o]
    for i in range(x.shape[1]):
        s += weight[o, i] * x[r, i]
    y[r, o] = _activate(s, act)


@wp.kernel
def _network_torque(
    y: wp.array2d(dtype=wp.float32),
    strength: wp.array2d(dtype=wp.float32),
    limits: wp.array(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
):
    w, j = wp.tid()  # type: ignore[misc]  # Warp's stub types tid() as a union of every arity
    tau = y[w * 12 + j, 0] * strength[w, j]
    ctrl[w, j] = wp.clamp(tau, -limits[j], limits[j])


@wp.kernel
def _dc_motor_torque(
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    delayed: wp.array2d(dtype=wp.float32),
    kp: float,
    kd: float,
    kp_factor: wp.array(dtype=wp.float32),
    kd_factor: wp.array(dtype=wp.float32),
    strength: wp.array2d(dtype=wp.float32),
    limits: wp.array(dtype=wp.float32),
    vel_limits: wp.array(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
):
    w, j = wp.tid()  # type: ignore[misc]  # Warp's stub types tid() as a union of every arity
    q = qpos[w, 7 + j]
    qd = qvel[w, 6 + j]
    tau = strength[w, j] * (kp * kp_factor[w] * (delayed[w, j] - q) - kd * kd_factor[w] * qd)
    lim = limits[j]
    ratio = qd / vel_limits[j]
    hi = wp.clamp(lim * (1.0 - ratio), -lim, lim)
    lo = wp.clamp(lim * (-1.0 - ratio), -lim, lim)
    ctrl[w, j] = wp.min(wp.max(tau, lo), hi)


class WarpActuator:
    """The actuator's buffers for ``n`` worlds and the launches of one physics step's torque.

    ``params`` is the simulator's :class:`~ahc.envs.sim.base.SimParams` (float32 tensors on the
    device, updated in place): the kernels read motor offset, strength and gain factors from it.
    """

    def __init__(self, act: Actuator, n: int, default_q: np.ndarray, device: torch.device, params):
        self.act, self.n = act, n
        f32 = wp.float32
        self.target = wp.zeros((n, 12), dtype=f32)  # the policy's targets
        self.lag = wp.zeros((n, act.lag_steps + 1, 12), dtype=f32)
        self.err = wp.zeros((n, HISTORY, 12), dtype=f32)
        self.vel = wp.zeros((n, HISTORY, 12), dtype=f32)
        self.delayed = wp.zeros((n, 12), dtype=f32)
        self.limits: wp.array = wp.array(act.torque_limits.astype(np.float32), dtype=f32)
        self.vel_limits: wp.array = wp.array(act.vel_limits.astype(np.float32), dtype=f32)
        # One per dense layer: (weight, bias, activation code, output).
        self.layers: list[tuple[wp.array, wp.array, int, wp.array]] = []
        rows = n * 12
        self._fused: wp.Kernel | None = None
        if act.name == "network" and act.fused:
            from ahc.envs.sim.warp_fused import fused_kernel

            net = act.network
            assert net is not None  # every network actuator has its weights
            self.x = wp.zeros((1, 2 * HISTORY), dtype=f32)  # the layered path's inputs: none here
            codes = [ACTIVATIONS[net.activation]] * (len(net.layers) - 1) + [_NONE]
            self._fused = fused_kernel(tuple(w.shape for w, _ in net.layers), tuple(codes))
            self._weights: list[wp.array] = [wp.array(a, dtype=f32) for layer in net.layers for a in layer]
            for _ in range(MAX_FUSED_LAYERS - len(net.layers)):  # the kernel's unused slots
                self._weights += [wp.zeros((1, 1), dtype=f32), wp.zeros(1, dtype=f32)]
        elif act.name == "network":
            net = act.network
            assert net is not None  # every network actuator has its weights
            self.x = wp.zeros((rows, 2 * HISTORY), dtype=f32)
            for i, (w, b) in enumerate(net.layers):
                last = i == len(net.layers) - 1
                self.layers.append((
                    wp.array(w, dtype=f32), wp.array(b, dtype=f32),
                    _NONE if last else ACTIVATIONS[net.activation], wp.zeros((rows, w.shape[0]), dtype=f32),
                ))  # fmt: skip
        else:
            self.x = wp.zeros((1, 2 * HISTORY), dtype=f32)
        # Warp views of the simulator's parameters (updated in place: a recorded graph keeps them).
        self._p = {k: wp.from_torch(getattr(params, k)) for k in ("motor_offset", "motor_strength", "kp_factor",
                                                                  "kd_factor")}  # fmt: skip
        self._params = params
        view = wp.to_torch
        self.target_t, self.lag_t, self.err_t, self.vel_t = (
            view(a) for a in (self.target, self.lag, self.err, self.vel)
        )
        self.default_q = torch.as_tensor(default_q, dtype=torch.float32, device=device)
        self.target_t.copy_(self.default_q)
        self.lag_t.copy_(self.default_q.expand_as(self.lag_t))

    def persistent(self) -> dict[str, torch.Tensor]:
        """What a checkpoint holds, under its keys: views of the Warp arrays."""
        return {"target": self.target_t, "lag": self.lag_t, "err": self.err_t, "vel": self.vel_t}

    def reset_(self, mask: torch.Tensor, q: torch.Tensor, qd: torch.Tensor) -> None:
        """Envs in ``mask`` start held steady (as :meth:`ActuatorState.reset`); torch ops, masked."""
        m3 = mask[:, None, None]
        offset = self._params.motor_offset
        self.lag_t.copy_(torch.where(m3, self.default_q.expand_as(self.lag_t), self.lag_t))
        self.err_t.copy_(
            torch.where(m3, (q - self.default_q - offset)[:, None, :].expand_as(self.err_t), self.err_t)
        )
        self.vel_t.copy_(torch.where(m3, qd[:, None, :].expand_as(self.vel_t), self.vel_t))

    def launch(self, d) -> None:
        """One physics step's torques into ``d.ctrl``, from the state ``d`` holds now."""
        p, n, act = self._p, self.n, self.act
        if self._fused is not None:
            wp.launch(
                self._fused,
                dim=(n, 12),
                inputs=[d.qpos, d.qvel, self.target, p["motor_offset"], p["motor_strength"], self.limits,
                        *self._weights],
                outputs=[self.lag, self.err, self.vel, d.ctrl],
            )  # fmt: skip
            return
        wp.launch(
            _advance,
            dim=(n, 12),
            inputs=[d.qpos, d.qvel, self.target, p["motor_offset"], self.lag, self.err, self.vel,
                    int(act.name == "network")],
            outputs=[self.x, self.delayed],
        )  # fmt: skip
        if act.name == "network":
            x = self.x
            for w, b, a, y in self.layers:
                wp.launch(_dense, dim=(y.shape[0], y.shape[1]), inputs=[x, w, b, a], outputs=[y])
                x = y
            wp.launch(_network_torque, dim=(n, 12), inputs=[x, p["motor_strength"], self.limits],
                      outputs=[d.ctrl])  # fmt: skip
        else:
            wp.launch(
                _dc_motor_torque,
                dim=(n, 12),
                inputs=[d.qpos, d.qvel, self.delayed, float(act.kp), float(act.kd), p["kp_factor"], p["kd_factor"],
                        p["motor_strength"], self.limits, self.vel_limits],
                outputs=[d.ctrl],
            )  # fmt: skip
