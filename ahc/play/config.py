"""The ``play`` config group, the settings of ``ahc play``, as dataclasses (Hydra's structured
configs, in its ConfigStore), its rule across groups, and the run's config for play.

Torch-free on purpose, like :mod:`ahc.eval.config`: validating a config imports no viewer code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, ListConfig

from ahc.config import (
    BadValue,
    config_error,
    get,
    in_range,
    non_negative,
    positive,
    positive_int,
    register_validator,
)
from ahc.errors import ConfigError
from ahc.eval.config import run_config

# play.command's entries and the config ranges their sliders span.
COMMAND_RANGES = (
    ("v_x", "commands.vx_limits"),
    ("v_y", "commands.vy_range"),
    ("ω_z", "commands.wz_limits"),
)


def _numbers(cfg, key: str, n: int) -> list[float]:
    v = get(cfg, key)
    ok = isinstance(v, ListConfig | list) and len(v) == n
    ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
    if not ok or not all(math.isfinite(float(x)) for x in v):
        raise config_error(cfg, f"{key}={v!r}: expected a list of {n} numbers")
    return [float(x) for x in v]


@dataclass
class PlayCameraCfg:
    """The camera looks at the followed robot; the view follows it (the world drawn shifted under
    it) unless the GUI's follow box is cleared."""

    distance: float = 2.0  # m
    # Degrees from +x, counter-clockwise seen from above: 180 looks along +x from behind an
    # unturned robot.
    azimuth: float = 225.0
    elevation: float = 20.0  # degrees above the horizon

    def __post_init__(self) -> None:
        positive(self, "distance")
        in_range(self, "elevation", -90.0, 90.0)


@dataclass
class PlayFloorCfg:
    """The floor grid: the patch kept under the followed robot."""

    cell_m: float = 0.5  # line spacing (m)
    size_m: float = 20.0  # the patch's size (m)

    def __post_init__(self) -> None:
        cell = positive(self, "cell_m")
        size = positive(self, "size_m")
        if size < cell:
            raise BadValue(f"size_m={size:g}: must be >= floor.cell_m={cell:g}")


@dataclass
class PlayCfg:
    """``ahc play RUN``: watch and steer a run's policy live in a browser (viser; the `play`
    extra). The run's config, then run_overrides, then the command line; the envs run at `ahc
    eval`'s physics (eval.domain_randomization, pushes, init_noise, observation_noise, seed) with
    the deterministic policy, one control step per sim.dt × sim.decimation of wall time × 1 /
    speed; episodes never time out, a fall resets the env and is counted; `checkpoint=` as for
    `ahc eval`."""

    # Before the command line's: CPU MuJoCo whatever the run trained on, so that a GPU run's
    # checkpoint plays on a laptop (`ahc play RUN sim=warp device=cuda` plays it on the GPU).
    run_overrides: list[str] = field(default_factory=lambda: ["sim=mujoco", "device=auto"])
    num_envs: int = 1  # side by side; the readouts and the camera follow one of them (the GUI picks)
    env_spacing: float = 2.0  # m apart along y: each env is its own world at the origin
    # Where the page is served: 127.0.0.1 this machine only (forward the port: `ssh -L
    # 8080:localhost:8080 SERVER`), 0.0.0.0 every interface.
    host: str = "127.0.0.1"
    # 0: any free port (the printed URL names it); a port in use is an error, not a silent move.
    port: int = 8080
    # Simulated seconds per wall-clock second at start (the speed slider goes up to max_speed);
    # a machine that cannot keep up shows the real factor.
    speed: float = 1.0
    max_speed: float = 4.0
    # Commands at start, v_x (m/s), v_y (m/s), ω_z (rad/s): inside the run's command ranges, which
    # the sliders span (the behaviour sliders span env.behaviour's and start at its nominal).
    command: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Payload at start and the slider's top (kg); a change applies live to every env (the welded
    # box's mass and inertia) and stays for the resets after a fall.
    payload_kg: float = 0.0
    payload_max_kg: float = 25.0
    # The push buttons' planar base velocity (m/s) in the robot's frame, like training's random
    # pushes (env.randomize.push_max_vel) but aimed.
    push_speed: float = 1.0
    # Readouts (measured velocities, power Eq 13) are means over window_s (a trot surges each
    # step), refreshed readout_hz times a second; the scene redrawn at most fps times a second.
    window_s: float = 0.5
    readout_hz: float = 5.0
    fps: float = 30.0
    camera: PlayCameraCfg = field(default_factory=PlayCameraCfg)
    floor: PlayFloorCfg = field(default_factory=PlayFloorCfg)

    def __post_init__(self) -> None:
        if not all("=" in o for o in self.run_overrides):
            raise BadValue(f"run_overrides={self.run_overrides!r}: expected a list of key=value overrides")
        positive_int(self, "num_envs")
        non_negative(self, "env_spacing")
        if not self.host.strip():
            raise BadValue(f"host={self.host!r}: expected a host name or address")
        if not 0 <= self.port <= 65535:
            raise BadValue(f"port={self.port!r}: expected an integer in [0, 65535] (0: any free port)")
        top = positive(self, "max_speed")
        in_range(self, "speed", 0.0, top, open_lo=True)
        _numbers(self, "command", 3)
        heaviest = positive(self, "payload_max_kg")
        in_range(self, "payload_kg", 0.0, heaviest)
        non_negative(self, "push_speed")
        positive(self, "window_s")
        positive(self, "readout_hz")
        positive(self, "fps")


ConfigStore.instance().store(group="play", name="default", node=PlayCfg)


@register_validator
def validate_play(cfg: DictConfig) -> None:
    """The rule across groups: the commands at start lie inside the run's command ranges."""
    if "play" not in cfg:
        return
    command = _numbers(cfg, "play.command", 3)
    for (name, key), value in zip(COMMAND_RANGES, command, strict=True):
        lo, hi = _numbers(cfg, key, 2)
        if not lo <= value <= hi:
            raise ConfigError(f"play.command: {name} = {value:g} is outside {key} [{lo:g}, {hi:g}]")


def play_config(run, overrides: Sequence[str] = ()) -> DictConfig:
    """:func:`~ahc.eval.config.run_config` with ``play.run_overrides`` before ``overrides``.

    ``play.run_overrides`` is read first (the run's own, today's default or the command line's),
    from a composition without the other overrides: those may name keys that exist only after
    it (``sim.threads`` on a GPU run, whose saved sim=warp has none).
    """
    own = [o for o in overrides if o.partition("=")[0].lstrip("+~") == "play.run_overrides"]
    pre = [str(o) for o in run_config(run, own).play.run_overrides]
    return run_config(run, [*pre, *overrides])
