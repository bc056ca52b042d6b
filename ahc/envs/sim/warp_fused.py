"""The ``network`` actuator's physics step as one Warp kernel (``actuator.fused=true``).

One thread per (world, joint) advances the lag buffer and the (q − q*, q̇) histories, runs every
dense layer and activation of the network on activations it keeps to itself (a fixed-size array
per thread: no buffer between layers in global memory), then scales, clips and writes ``ctrl``:
one launch a physics step instead of the layered path's ``2 + layers``
(:mod:`ahc.envs.sim.warp_actuator`). One thread per (world, joint) rather than a tiled matrix
product: the network is ~1,250 multiply-adds a row, its ~5 KB of weights are read by every
thread of a warp at once (a broadcast), and nothing needs shared memory or a block-wide sync; a
tile would change the summation order. Each output is summed in the layered kernels' order
(bias, then inputs in turn), so the two paths agree to within the compiler's choice of fused
multiply-adds. The kernels here are their own Warp modules: the layered kernels' module, its hash
and its compiled code stay as they were.
"""

from __future__ import annotations

import functools

import warp as wp

from ahc.envs.actuator_network import HISTORY, MAX_FUSED_LAYERS
from ahc.envs.sim.warp_actuator import _activate

# The widest layer whose loops are unrolled: WTW's 32 is ~1,250 multiply-adds of straight code a
# thread (~14 s to compile on a 2-core CPU, once); a wider one keeps its loops.
MAX_UNROLL = 64


def _dense_func(n_in: int, n_out: int, width: int, act: int):
    """``y = act(W x + b)`` on one thread's activations (``width`` entries, the first ``n_in``
    read, the first ``n_out`` written); widths and activation are compile-time constants."""

    @wp.func
    def dense(x: wp.array(dtype=wp.float32), w: wp.array2d(dtype=wp.float32), b: wp.array(dtype=wp.float32)):
        y = wp.zeros(shape=(width,), dtype=wp.float32)
        for o in range(n_out):
            s = b[o]
            for i in range(n_in):
                s += w[o, i] * x[i]
            y[o] = _activate(s, act)
        return y

    return dense


@functools.cache
def fused_kernel(shapes: tuple[tuple[int, int], ...], acts: tuple[int, ...]):
    """The kernel for a network of dense layers ``shapes[i] = (out, in)`` with activation codes
    ``acts`` (-1: none), built once per architecture. Unused weight slots get 1 × 1 arrays."""
    depth = len(shapes)
    assert 1 <= depth <= MAX_FUSED_LAYERS and shapes[0][1] == 2 * HISTORY and shapes[-1][0] == 1
    width = max(max(o, i) for o, i in shapes)
    layers = [_dense_func(i, o, width, a) for (o, i), a in zip(shapes, acts, strict=True)]
    layers += [layers[-1]] * (MAX_FUSED_LAYERS - depth)  # never called: a static branch drops them
    f32 = wp.float32

    # Every layer's loops unrolled (up to MAX_UNROLL wide): each thread's activations are then
    # indexed by constants and can live in registers, not in local memory.
    @wp.kernel(enable_backward=False, module="unique", module_options={"max_unroll": min(width, MAX_UNROLL)})
    def fused_network(
        qpos: wp.array2d(dtype=f32),
        qvel: wp.array2d(dtype=f32),
        target: wp.array2d(dtype=f32),
        offset: wp.array2d(dtype=f32),
        strength: wp.array2d(dtype=f32),
        limits: wp.array(dtype=f32),
        w0: wp.array2d(dtype=f32),
        b0: wp.array(dtype=f32),
        w1: wp.array2d(dtype=f32),
        b1: wp.array(dtype=f32),
        w2: wp.array2d(dtype=f32),
        b2: wp.array(dtype=f32),
        w3: wp.array2d(dtype=f32),
        b3: wp.array(dtype=f32),
        lag: wp.array3d(dtype=f32),
        err: wp.array3d(dtype=f32),
        vel: wp.array3d(dtype=f32),
        ctrl: wp.array2d(dtype=f32),
    ):
        w, j = wp.tid()  # type: ignore[misc]  # Warp's stub types tid() as a union of every arity
        # The layered path's _advance, copied: a wp.func shared with it would change that module's
        # hash and compiled code, which the second study keeps; share it once fused is the default.
        n = lag.shape[1]
        for k in range(n - 1):
            lag[w, k, j] = lag[w, k + 1, j]
        lag[w, n - 1, j] = target[w, j]
        tgt = lag[w, 0, j] + offset[w, j]
        for k in range(HISTORY - 1, 0, -1):
            err[w, k, j] = err[w, k - 1, j]
            vel[w, k, j] = vel[w, k - 1, j]
        err[w, 0, j] = qpos[w, 7 + j] - tgt
        vel[w, 0, j] = qvel[w, 6 + j]
        x = wp.zeros(shape=(width,), dtype=f32)
        for k in range(HISTORY):
            x[k] = err[w, k, j]
            x[HISTORY + k] = vel[w, k, j]
        x = wp.static(layers[0])(x, w0, b0)
        if wp.static(depth > 1):
            x = wp.static(layers[1])(x, w1, b1)
        if wp.static(depth > 2):
            x = wp.static(layers[2])(x, w2, b2)
        if wp.static(depth > 3):
            x = wp.static(layers[3])(x, w3, b3)
        ctrl[w, j] = wp.clamp(x[0] * strength[w, j], -limits[j], limits[j])

    return fused_network
