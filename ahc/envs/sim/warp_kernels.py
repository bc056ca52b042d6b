"""The Warp kernels of :class:`~ahc.envs.sim.warp_gpu.WarpSim`'s control step, besides MuJoCo Warp's.

After each ``mujoco_warp.step``: :func:`accumulate_power` (Eq 13 from the actuatorfrc × jointvel
sensors) and :func:`guard` (the capacity guard); after the control step, or for the worlds reset
since, :func:`publish` (the float32 outputs). The actuators' kernels are in
:mod:`ahc.envs.sim.warp_actuator`.
"""

from __future__ import annotations

import warp as wp

# Slots of the guard's statistics array.
PEAK_NEFC, PEAK_NACON, PEAK_NCOLLISION, ITER_CAPPED = range(4)


@wp.kernel
def accumulate_power(
    sensordata: wp.array2d(dtype=wp.float32),
    tau_adr: int,
    vel_adr: int,
    nu: int,
    first: int,
    acc: wp.array(dtype=wp.float32),
):
    """Eq 13 of one substep, P = Σ_i max(τ_i q̇_i, 0), summed over the control step (NaN stays NaN)."""
    w = wp.tid()
    p = float(0.0)  # noqa: UP018 (Warp: a variable mutated in a loop is declared by its type)
    for j in range(nu):
        x = sensordata[w, tau_adr + j] * sensordata[w, vel_adr + j]
        if not (x <= 0.0):  # positive or NaN
            p += x
    if first != 0:
        acc[w] = p
    else:
        acc[w] = acc[w] + p


@wp.kernel
def guard(
    overflow: wp.array(dtype=wp.int32),
    nefc: wp.array(dtype=wp.int32),
    nacon: wp.array(dtype=wp.int32),
    ncollision: wp.array(dtype=wp.int32),
    capacity_bits: int,
    iteration_bit: int,
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    sticky: wp.array(dtype=wp.int32),
    stats: wp.array(dtype=wp.int32),
):
    """After a substep: NaN the worlds whose capacities overflowed, record peaks, clear the bits."""
    w = wp.tid()
    bits = overflow[w]
    lost = bits & capacity_bits
    if lost != 0:
        sticky[w] = sticky[w] | lost
        for i in range(qpos.shape[1]):
            qpos[w, i] = wp.nan
        for i in range(qvel.shape[1]):
            qvel[w, i] = wp.nan
    if (bits & iteration_bit) != 0:
        wp.atomic_add(stats, 3, 1)
    overflow[w] = 0
    wp.atomic_max(stats, 0, nefc[w])
    if w == 0:
        wp.atomic_max(stats, 1, nacon[0])
        wp.atomic_max(stats, 2, ncollision[0])


@wp.kernel
def publish(
    sensordata: wp.array2d(dtype=wp.float32),
    gather: wp.array(dtype=wp.int32),
    trunk_adr: int,
    payload_adr: int,
    tau_adr: int,
    vel_adr: int,
    nu: int,
    power_acc: wp.array(dtype=wp.float32),
    inv_decimation: float,
    only_stale: int,
    stale: wp.array(dtype=wp.bool),
    out: wp.array2d(dtype=wp.float32),
):
    """Sensor readings → the output columns (all worlds after a step, the stale ones after a reset).

    Columns: ``gather`` (torque, foot pos/vel/force, leg forces), then trunk force, then power.
    """
    w = wp.tid()
    if only_stale != 0 and not stale[w]:
        return
    ng = gather.shape[0]
    for j in range(ng):
        out[w, j] = sensordata[w, gather[j]]
    out[w, ng] = sensordata[w, trunk_adr] + sensordata[w, payload_adr]
    if only_stale != 0:
        # A reset state has one sensor evaluation: its Eq 13 is the control step's mean.
        p = float(0.0)  # noqa: UP018 (Warp: a variable mutated in a loop is declared by its type)
        for j in range(nu):
            x = sensordata[w, tau_adr + j] * sensordata[w, vel_adr + j]
            if not (x <= 0.0):
                p += x
        out[w, ng + 1] = p
    else:
        out[w, ng + 1] = power_acc[w] * inv_decimation
    stale[w] = False
