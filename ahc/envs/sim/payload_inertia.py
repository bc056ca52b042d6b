"""The mass-derived model constants as a function of the payload, in batched torch (``sim=warp``).

MuJoCo's ``mj_setConst`` recomputes them on the CPU after a change of mass; ``mujoco_warp``'s
``set_const`` costs hundreds of launches. A payload welded to the free trunk changes them in
closed form (:class:`PayloadInertia`), which :class:`~ahc.envs.sim.warp_gpu.WarpSim` evaluates
at every reset, inside the captured step.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
import torch

from ahc.envs.robots.builder import RobotModel
from ahc.errors import ConfigError


def _skew(v: torch.Tensor) -> torch.Tensor:
    """(…, 3) → (…, 3, 3) with skew(v) @ u = v × u."""
    z = torch.zeros_like(v[..., 0])
    x, y, w = v.unbind(-1)
    return torch.stack([z, -w, y, w, z, -x, -y, x, z], dim=-1).unflatten(-1, (3, 3))


def spd_inverse(a: torch.Tensor) -> torch.Tensor:
    """Inverse of a batch (…, n, n) of symmetric positive definite matrices by Gauss-Jordan
    elimination without pivoting (SPD pivots are positive). Plain tensor ops: unlike
    torch.linalg, which may call a solver library that synchronises, it can be recorded in a
    CUDA graph, and for 6×6 it is as accurate."""
    n = a.shape[-1]
    eye = torch.eye(n, dtype=a.dtype, device=a.device).expand_as(a)
    m = torch.cat([a, eye], dim=-1)
    for k in range(n):
        row = m[..., k : k + 1, :] / m[..., k : k + 1, k : k + 1]
        m = m - m[..., :, k : k + 1] * row
        m[..., k : k + 1, :] = row
    return m[..., n:]


class PayloadInertia:
    """``mj_setConst``'s mass-derived constants as a function of the payload, batched in torch.

    MuJoCo evaluates them at qpos0: ``dof_invweight0`` from diag(M⁻¹) (a free joint's 3
    translations and 3 rotations averaged), ``body_invweight0`` from diag(J M⁻¹ Jᵀ) at each body's
    centre of mass (translation and rotation rows averaged), ``body_subtreemass``. They set the
    contacts' and joint limits' softness (the constraint regularisation scales with invweight0),
    so they must follow the payload, as ``mj_setConst`` makes them do in the CPU backend.

    The payload is welded to the trunk, whose free joint owns dofs 0–5, so it only adds a 6×6
    block to the mass matrix at qpos0: M = [[A + ΔA, B], [Bᵀ, C]], ΔA = Gᵀ diag(m I, I_c) G with
    G = [[I, −[r]× R], [0, R]] (r: trunk origin → payload CoM, R: trunk orientation, I_c: the
    payload's rotational inertia in the world frame). With the Schur complement S = A + ΔA − B C⁻¹ Bᵀ
    (6×6 per env) everything follows from S⁻¹ and constants; G is also the payload's Jacobian.
    """

    def __init__(self, robot: RobotModel, device: torch.device):
        m = robot.model
        pid, tid = robot.payload_body_id, robot.trunk_body_id
        model = copy.copy(m)
        model.body_mass[pid] = 0.0
        model.body_inertia[pid] = 0.0
        d = mujoco.MjData(model)
        d.qpos[:] = model.qpos0
        mujoco.mj_forward(model, d)
        nv = model.nv
        full = np.zeros((nv, nv))
        mujoco.mj_fullM(model, d, full)
        A, B, C = full[:6, :6], full[:6, 6:], full[6:, 6:]
        c_inv = np.linalg.inv(C)
        K = B @ c_inv  # (6, nv-6)

        # Body Jacobians at their CoMs (qpos0; none depends on the payload but the payload's own).
        jac = np.zeros((model.nbody, 6, nv))
        jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
        for b in range(1, model.nbody):
            mujoco.mj_jacBodyCom(model, d, jp, jr, b)
            jac[b, :3], jac[b, 3:] = jp, jr
        ja, jc = jac[:, :, :6], jac[:, :, 6:]
        u = ja - jc @ K.T  # (nbody, 6, 6)
        e = np.einsum("bkj,jl,bkl->bk", jc, c_inv, jc)  # (nbody, 6)
        # Bodies without dofs of their own path to the world (the world, static bodies): weight 0.
        static = model.body_weldid == 0

        f64: dict[str, Any] = dict(device=device, dtype=torch.float64)
        t = lambda x: torch.tensor(np.asarray(x, dtype=np.float64), **f64)  # noqa: E731
        self.s0 = t(A - K @ B.T)
        self.c_inv_diag = t(np.diag(c_inv))
        self.e = t(e)
        # The quadratic forms of S⁻¹ with constant matrices, diag(Kᵀ S⁻¹ K) and each body's
        # diag(U S⁻¹ Uᵀ), as one matmul of the flattened S⁻¹: w[(j, l), out] = a[out, j] a[out, l].
        quad = np.concatenate([np.einsum("jo,lo->jlo", K, K).reshape(36, -1),
                               np.einsum("bkj,bkl->jlbk", u, u).reshape(36, -1)], axis=1)  # fmt: skip
        self.quad = t(quad)
        self.static = torch.as_tensor(static, device=device)
        self.pid = pid
        rot = d.xmat[tid].reshape(3, 3)
        self.rot = t(rot)
        self.xpos_rel = t(d.xpos[pid] - d.xpos[tid])  # payload frame origin, from the trunk origin
        self.xmat_p = t(d.xmat[pid].reshape(3, 3))
        imat = np.zeros(9)
        mujoco.mju_quat2Mat(imat, model.body_iquat[pid])
        # Rᵀ R_i: the payload's principal axes in the trunk frame, so that Rᵀ I_c R = Q diag(I) Qᵀ.
        self.q = t(rot.T @ d.xmat[pid].reshape(3, 3) @ imat.reshape(3, 3))
        self.ipos0 = t(m.body_ipos[pid])
        self.half_size = t(robot.payload_half_size)
        ancestors, b = [], pid
        while True:
            ancestors.append(b)
            if b == 0:
                break
            b = int(model.body_parentid[b])
        self.subtree_base = t(model.body_subtreemass)
        self.subtree_step = torch.zeros(model.nbody, **f64)
        self.subtree_step[ancestors] = 1.0
        jnt_type = model.jnt_type[model.dof_jntid]
        self.free_dofs = [int(i) for i in np.flatnonzero(jnt_type == mujoco.mjtJoint.mjJNT_FREE)]
        if self.free_dofs != list(range(6)) or int(model.body_weldid[pid]) != tid:
            raise ConfigError("sim=warp expects the payload welded to a trunk whose free joint owns dofs 0-5")

    def box_inertia(self, mass: torch.Tensor) -> torch.Tensor:
        a2 = (2.0 * self.half_size) ** 2
        return mass[:, None] / 12.0 * torch.stack([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])

    def __call__(self, mass: torch.Tensor, com: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-env (N,) mass and (N, 3) CoM offset → inertia, ipos and the derived constants.

        Products with constant 3×3 matrices are written as broadcast sums, not matmuls, so that
        sim.compile fuses them into its kernels (the launches a step: docs/benchmarks.md, "Raw
        physics and collection")."""
        mass, com = mass.to(torch.float64), com.to(torch.float64)
        n = mass.shape[0]
        inertia = self.box_inertia(mass)
        ipos = self.ipos0 + com
        r = self.xpos_rel + (ipos[:, None, :] * self.xmat_p).sum(-1)  # trunk origin → payload CoM, world
        # ΔA = Gᵀ diag(m I, I_c) G in closed form, with r' = Rᵀ r ([r]× R = R [r']×, R orthonormal):
        # [[m I, -m R [r']×], [m [r']×ᵀ Rᵀ, m (|r'|² I - r' r'ᵀ) + Q diag(I) Qᵀ]].
        rp = (r[:, :, None] * self.rot).sum(1)
        m3 = mass[:, None, None]
        eye3 = torch.eye(3, dtype=torch.float64, device=mass.device)
        x = -(self.rot[None, :, :, None] * _skew(rp)[:, None, :, :]).sum(2)  # -R [r']×
        top = m3 * x
        rot_i = (inertia[:, None, None, :] * (self.q[:, None, :] * self.q[None, :, :])).sum(-1)
        bottom = m3 * ((rp * rp).sum(-1)[:, None, None] * eye3 - rp[:, :, None] * rp[:, None, :]) + rot_i
        delta = torch.cat([torch.cat([m3 * eye3, top], 2), torch.cat([top.transpose(1, 2), bottom], 2)], 1)
        s_inv = spd_inverse(self.s0 + delta)
        s_inv = 0.5 * (s_inv + s_inv.transpose(1, 2))

        diag_a = torch.diagonal(s_inv, dim1=1, dim2=2)  # (N, 6)
        quad = s_inv.flatten(1) @ self.quad  # (N, nv-6 + nbody·6)
        nc = self.c_inv_diag.numel()
        diag_c = self.c_inv_diag + quad[:, :nc]
        trans, rot = diag_a[:, :3].mean(1, keepdim=True), diag_a[:, 3:].mean(1, keepdim=True)
        dof = torch.cat([trans.expand(n, 3), rot.expand(n, 3), diag_c], dim=1)

        body = self.e + quad[:, nc:].unflatten(1, self.e.shape)  # (N, nbody, 6)
        # The payload's own Jacobian is G = [[I, -R [r']×], [0, R]]: diag(G S⁻¹ Gᵀ).
        g = torch.cat([torch.cat([eye3.expand(n, 3, 3), x], 2),
                       torch.cat([torch.zeros_like(x), self.rot.expand(n, 3, 3)], 2)], 1)  # fmt: skip
        body_p = (g[:, :, :, None] * s_inv[:, None, :, :] * g[:, :, None, :]).sum((2, 3))
        body = body.clone()
        body[:, self.pid] = body_p
        body_w = torch.stack([body[..., :3].mean(-1), body[..., 3:].mean(-1)], dim=-1)
        body_w = torch.where(self.static[None, :, None], torch.zeros_like(body_w), body_w)
        subtree = self.subtree_base + mass[:, None] * self.subtree_step
        return {"inertia": inertia, "ipos": ipos, "dof_invweight0": dof, "body_invweight0": body_w,
                "body_subtreemass": subtree}  # fmt: skip
