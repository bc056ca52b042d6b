"""Walk-These-Ways' actuator-network file (a TorchScript MLP) read into plain weights: the model
of the ``network`` actuator (:mod:`ahc.envs.actuators`), read when its config is built."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ahc.errors import ConfigError, brief

# Activations of Walk-These-Ways' actuator-network file format that the kernels implement, with
# their ids there (-1: none, after the last layer).
ACTIVATIONS = {"softsign": 0, "tanh": 1, "elu": 2, "relu": 3, "leaky_relu": 4}
HISTORY = 3  # physics steps of (q − q*, q̇) the network reads: now and the two before
# Dense layers the fused kernel (actuator.fused) takes: a fixed signature; WTW's files have 3.
MAX_FUSED_LAYERS = 4


@dataclass(frozen=True)
class NetworkWeights:
    """An actuator network's dense layers, float32: ``layers[i] = (W (out, in), b (out,))``."""

    layers: tuple[tuple[np.ndarray, np.ndarray], ...]
    activation: str
    path: str

    @property
    def widths(self) -> tuple[int, ...]:
        return tuple(w.shape[0] for w, _ in self.layers)


def load_network(path) -> NetworkWeights:
    """Read a Walk-These-Ways actuator network: Linear layers with one activation module between
    them (its ``act`` attribute names it), 6 inputs, 1 output. Any other file is a ConfigError."""
    if path is None or str(path) in ("", "None", "null"):
        raise ConfigError("actuator=network needs actuator.path: the actuator network file (TorchScript)")
    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise ConfigError(f"actuator.path={str(path)!r}: no such file")
    try:
        module = torch.jit.load(str(p), map_location="cpu")
    except Exception as exc:  # a truncated or foreign file: torch's own message, briefly
        raise ConfigError(
            f"actuator.path={str(path)!r}: not a TorchScript file ({brief(exc).split('. ')[0]})"
        ) from None
    layers, acts = [], set()
    for _, child in module.named_children():
        kind = getattr(child, "original_name", type(child).__name__)
        params = dict(child.named_parameters())
        if {"weight", "bias"} <= set(params) and params["weight"].dim() == 2:
            w = params["weight"].detach().float().numpy().copy()
            b = params["bias"].detach().float().numpy().copy()
            layers.append((w, b))
        elif not params:
            act = _activation_name(child, kind)
            if act is None:
                raise ConfigError(
                    f"actuator.path={str(path)!r}: unsupported layer {kind!r} (supported activations: "
                    f"{', '.join(ACTIVATIONS)})"
                )
            acts.add(act)
        else:
            raise ConfigError(f"actuator.path={str(path)!r}: unsupported layer {kind!r} with parameters")
    if not layers or len(acts) != 1 and len(layers) > 1:
        raise ConfigError(
            f"actuator.path={str(path)!r}: expected Linear layers with one activation between them, "
            f"found {len(layers)} linear and activations {sorted(acts)}"
        )
    widths_in = [w.shape[1] for w, _ in layers]
    widths_out = [w.shape[0] for w, _ in layers]
    if widths_in[0] != 2 * HISTORY or widths_out[-1] != 1 or widths_in[1:] != widths_out[:-1]:
        raise ConfigError(
            f"actuator.path={str(path)!r}: expected {2 * HISTORY} inputs and 1 output in a chain, "
            f"got layers {list(zip(widths_in, widths_out, strict=True))}"
        )
    return NetworkWeights(layers=tuple(layers), activation=acts.pop() if acts else "softsign", path=str(p))


def _activation_name(child, kind: str) -> str | None:
    """The activation a parameterless module computes: WTW's ``Act`` names it in ``act``."""
    act = getattr(child, "act", None)
    if isinstance(act, str):
        return act if act in ACTIVATIONS else None
    by_module = {
        "Softsign": "softsign",
        "Tanh": "tanh",
        "ELU": "elu",
        "ReLU": "relu",
        "LeakyReLU": "leaky_relu",
    }
    return by_module.get(kind)
