"""This layer's config groups: the ``actuator`` group's dataclasses (Hydra structured configs,
registered in its ConfigStore) and the validators of the others (ahc.config.register_validator)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Annotated, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from ahc.config import (
    BadValue,
    boolean,
    get,
    interval,
    non_negative,
    non_negative_int,
    one_of,
    positive,
    positive_int,
    register_validator,
)
from ahc.envs.actuator_network import load_network
from ahc.envs.observations import OBS_DIM
from ahc.errors import ConfigError

ROBOT_SOURCES = ("embedded", "menagerie")
SIM_NAMES = ("mujoco", "warp")
INTEGRATORS = ("euler", "implicitfast", "implicit", "rk4")
SOLVERS = ("newton", "cg")  # the ones MuJoCo Warp implements too
CONES = ("pyramidal", "elliptic")
OVERFLOW_ACTIONS = ("warn", "raise")  # sim=warp: what WarpSim.check() does on a capacity overflow
PARTS = ("hip", "thigh", "calf")
# More threads than any one machine has cores (two 192-core sockets, 2 threads a core: 768):
# each holds a MuJoCo MjData, so a larger count only fills memory.
MAX_THREADS = 1024
INT32_MAX = 2**31 - 1


def _vector(cfg: DictConfig, key: str, n: int) -> list[float]:
    v = get(cfg, key)
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={v!r}: expected a list of {n} numbers") from None
    if len(out) != n:
        raise ConfigError(f"{key}={v!r}: expected {n} numbers, got {len(out)}")
    return out


# --- actuator: how joint targets become torques, at the physics rate (ahc.envs.actuators;
# the three models: docs/design.md, "Actuators") ----------------------------------------------

ActuatorName = Literal["ideal_pd", "network", "dc_motor"]
# A latency past half a second at 200 Hz is no motor's.
MAX_LAG_STEPS = 100


@dataclass
class ActuatorCfg:
    """What every actuator model has: a latency and per-env motor offsets."""

    name: Annotated[str, ActuatorName] = MISSING  # the model (actuator=NAME picks it)
    lag_steps: int = 0  # physics steps between a target and the motor seeing it
    # Per-env, per-joint target offset (rad), uniform in this range at every reset: a motor's
    # calibration error (0 in an evaluation without randomisation).
    motor_offset: list[float] = field(default_factory=lambda: [0.0, 0.0])

    def __post_init__(self) -> None:
        lag = non_negative_int(self, "lag_steps")
        interval(self, "motor_offset", lo=-0.5, hi=0.5)
        if lag > MAX_LAG_STEPS:
            raise BadValue(f"lag_steps={lag}: at most {MAX_LAG_STEPS} physics steps (0.5 s at 200 Hz)")


@dataclass
class IdealPdCfg(ActuatorCfg):
    """The first study's (results/study/): MuJoCo's PD servos with robot.pd's gains, clipped at the
    datasheet's peak torques at any joint speed: stronger than the paper's robot."""

    name: Annotated[str, Literal["ideal_pd"]] = "ideal_pd"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lag_steps or self.motor_offset != [0.0, 0.0]:  # the first study had neither
            raise ConfigError(
                "actuator=ideal_pd is MuJoCo's servos with no latency or offset: use actuator=dc_motor "
                "for a PD law with actuator.lag_steps / actuator.motor_offset"
            )


@dataclass
class TorqueActuatorCfg(ActuatorCfg):
    """A torque computed outside MuJoCo (network, dc_motor), with Walk-These-Ways' latency and
    offsets, so that the two models differ only in the torque law."""

    lag_steps: int = 6  # WTW's lag_timesteps (30 ms at 200 Hz), what its real Go1 was trained with
    motor_offset: list[float] = field(default_factory=lambda: [-0.02, 0.02])  # WTW's motor_offset_range


@dataclass
class NetworkCfg(TorqueActuatorCfg):
    """The paper's (its Fig 4): a network in WTW's file format, × motor strength, clipped to
    robot.torque_limits; the gain factors env.randomize.kp_factor / kd_factor do not apply."""

    name: Annotated[str, Literal["network"]] = "network"
    # The network file (TorchScript): the project ships none. E.g. WTW's
    # resources/actuator_nets/unitree_go1.pt (MIT; a Go1's motors, ~24 N·m at most on every joint).
    path: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        load_network(self.path)  # read here, so that a bad file fails before any run folder exists


@dataclass
class DcMotorCfg(TorqueActuatorCfg):
    """A PD law inside the DC motor's torque-speed envelope (robot.torque_limits,
    robot.joint_vel_limits): the model that enforces the joint speed limits."""

    name: Annotated[str, Literal["dc_motor"]] = "dc_motor"
    kp: float = 20.0  # N·m/rad: unitree_rl_gym's go2 stiffness
    kd: float = 0.5  # N·m·s/rad: its damping

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self, "kp")
        non_negative(self, "kd")


_cs = ConfigStore.instance()
for _option in (IdealPdCfg, NetworkCfg, DcMotorCfg):
    _cs.store(group="actuator", name=_option.name, node=_option)


@register_validator
def validate_robot(cfg: DictConfig) -> None:
    """conf/robot: the model source, PD gains, limits, pose and payload geometry."""
    if "robot" not in cfg:
        return
    source = one_of(cfg, "robot.model.source", ROBOT_SOURCES)
    if source == "embedded":
        file = get(cfg, "robot.model.file")
        if not isinstance(file, str) or not file.endswith(".xml"):
            raise ConfigError(f"robot.model.file={file!r}: expected the name of an MJCF file (*.xml)")
    else:
        for key in ("robot.model.robot", "robot.model.entry"):
            if not isinstance(get(cfg, key), str) or not get(cfg, key):
                raise ConfigError(f"{key}={get(cfg, key)!r}: expected a Menagerie name")
    for key in ("trunk", "body", "joint", "foot_geom"):
        if not isinstance(get(cfg, f"robot.model.names.{key}"), str):
            raise ConfigError(f"robot.model.names.{key}: expected a name (or a {{leg}}/{{part}} pattern)")
    positive(cfg, "robot.pd.kp")
    non_negative(cfg, "robot.pd.kd")
    for part in PARTS:
        positive(cfg, f"robot.torque_limits.{part}")
        positive(cfg, f"robot.joint_vel_limits.{part}")
        angle = get(cfg, f"robot.default_joint_pos.{part}")
        if isinstance(angle, bool) or not isinstance(angle, int | float):
            raise ConfigError(f"robot.default_joint_pos.{part}: expected an angle in rad")
    positive(cfg, "robot.init_height")
    half = _vector(cfg, "robot.payload.half_size", 3)
    if min(half) <= 0:
        raise ConfigError(f"robot.payload.half_size={half}: every half extent must be > 0")
    _vector(cfg, "robot.payload.pos", 3)
    non_negative(cfg, "robot.payload.nominal_mass")
    limit = positive(cfg, "robot.payload.max_mass")
    if float(get(cfg, "robot.payload.nominal_mass")) > limit:
        raise ConfigError(f"robot.payload.nominal_mass: above robot.payload.max_mass={limit:g} kg")
    rgba = _vector(cfg, "robot.payload.rgba", 4)
    if not all(0.0 <= c <= 1.0 for c in rgba):
        raise ConfigError(f"robot.payload.rgba={rgba}: components must be in [0, 1]")
    positive(cfg, "robot.contact_zone_margin")


def _validate_warp(cfg: DictConfig) -> None:
    """sim=warp: device, capacities, graph capture and the overflow check."""
    device = get(cfg, "sim.device")
    if not isinstance(device, str) or not re.fullmatch(r"cpu|cuda(:\d+)?", device):
        raise ConfigError(f"sim.device={device!r}: must be cuda, cuda:N or cpu")
    for key in ("sim.nconmax", "sim.njmax"):
        if positive_int(cfg, key) > INT32_MAX:  # MuJoCo Warp's sizes are int32
            raise ConfigError(f"{key}={get(cfg, key)}: at most {INT32_MAX} (MuJoCo Warp sizes are int32)")
    every = get(cfg, "sim.overflow_check_every")
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise ConfigError(
            f"sim.overflow_check_every={every!r}: must be an integer >= 0 (0: only explicit checks)"
        )
    one_of(cfg, "sim.on_overflow", OVERFLOW_ACTIONS)
    boolean(cfg, "sim.graph")
    boolean(cfg, "sim.compile")
    boolean(cfg, "sim.deterministic")
    boolean(cfg, "sim.verbose")


@register_validator
def validate_sim(cfg: DictConfig) -> None:
    """conf/sim: backend name, time step, decimation, threads (mujoco) or device and capacities (warp),
    solver and contact settings."""
    if "sim" not in cfg:
        return
    name = one_of(cfg, "sim.name", SIM_NAMES)
    dt = positive(cfg, "sim.dt")
    positive_int(cfg, "sim.decimation")
    if name == "mujoco":
        threads = get(cfg, "sim.threads")
        if isinstance(threads, bool) or not isinstance(threads, int) or not 0 <= threads <= MAX_THREADS:
            raise ConfigError(
                f"sim.threads={threads!r}: must be an integer from 0 (every core) to {MAX_THREADS}"
            )
    else:
        _validate_warp(cfg)
    one_of(cfg, "sim.integrator", INTEGRATORS)
    one_of(cfg, "sim.solver", SOLVERS)
    one_of(cfg, "sim.cone", CONES)
    for key in ("sim.iterations", "sim.ls_iterations"):
        if positive_int(cfg, key) > INT32_MAX:  # mjOption's fields are C ints
            raise ConfigError(f"{key}={get(cfg, key)}: at most {INT32_MAX} (a MuJoCo option is a C int)")
    positive(cfg, "sim.tolerance")
    positive(cfg, "sim.impratio")
    condim = get(cfg, "sim.contact.condim")
    if condim not in (1, 3, 4, 6):
        raise ConfigError(f"sim.contact.condim={condim!r}: must be one of 1, 3, 4, 6")
    friction = _vector(cfg, "sim.contact.friction", 3)
    if min(friction) < 0 or friction[0] <= 0:
        raise ConfigError(f"sim.contact.friction={friction}: sliding must be > 0, the others >= 0")
    timeconst, dampratio = _vector(cfg, "sim.contact.solref", 2)
    if timeconst < 2 * dt:
        raise ConfigError(
            f"sim.contact.solref[0]={timeconst:g}: the contact time constant must be >= 2 dt = {2 * dt:g}"
        )
    if dampratio <= 0:
        raise ConfigError(f"sim.contact.solref[1]={dampratio:g}: the damping ratio must be > 0")
    solimp = _vector(cfg, "sim.contact.solimp", 5)
    if not (0 < solimp[0] < 1 and 0 < solimp[1] < 1 and solimp[2] > 0):
        raise ConfigError(f"sim.contact.solimp={solimp}: need 0 < dmin, dmax < 1 and width > 0")
    non_negative(cfg, "sim.contact.margin")
    boolean(cfg, "sim.contact.self_collision")


# Where a config names training's payload masses (kg). The evaluation's have a guard of their
# own, eval.payload_limit_kg (ahc.eval.config): its grids go past where every policy fails.
PAYLOAD_KEYS = ("payload.range",)


@register_validator
def validate_payload_masses(cfg: DictConfig) -> None:
    """No training payload above robot.payload.max_mass (its comment says why): a mass of 500 kg
    on a 15 kg robot trains without complaint, and means nothing."""
    if "robot" not in cfg or "payload" not in cfg:
        return
    limit = float(get(cfg, "robot.payload.max_mass"))
    named = [(key, OmegaConf.select(cfg, key)) for key in PAYLOAD_KEYS]
    stages = OmegaConf.select(cfg, "payload.stages")
    if OmegaConf.is_list(stages):
        named += [
            (f"payload.stages.{i}.ranges", OmegaConf.select(cfg, f"payload.stages.{i}.ranges"))
            for i in range(len(stages))
        ]
    for key, value in named:
        masses = [m for m in _flatten(value) if isinstance(m, int | float) and not isinstance(m, bool)]
        if masses and max(masses) > limit:
            raise ConfigError(
                f"{key}: {max(masses):g} kg is above robot.payload.max_mass={limit:g} kg "
                f"(twice the robot's own mass; conf/robot/{get(cfg, 'robot.name')}.yaml says why)"
            )


def _flatten(value):
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    if isinstance(value, list | tuple):
        for v in value:
            yield from _flatten(v)
    elif value is not None:
        yield value


# Memory per env besides the learner's (the simulator's buffers, the task's state and the
# curricula's per-env draws): 210 kB, the peak resident memory of `ahc train experiment=quick`
# at 16 to 1024 envs on a CPU, less the learner's share (docs/benchmarks.md, "Memory per env").
ENV_BYTES = 210_000


# Float64 numbers of the Go2's MuJoCo state that sim=mujoco keeps for every physics substep of a
# control step (mj_stateSize of its full physics state, rounded up).
STATE_NUMBERS = 64


def env_bytes(cfg: DictConfig, num_envs: int) -> int:
    """Memory of ``num_envs`` envs (simulator, task) besides the learner: :data:`ENV_BYTES` each,
    the observation history (``env.history`` float32 observations) and the simulator's state of
    every substep (``sim.decimation``)."""
    substeps = 8 * STATE_NUMBERS * int(cfg.sim.decimation)  # sim=mujoco's rollout output
    return int(num_envs) * (ENV_BYTES + 4 * OBS_DIM * int(cfg.env.history) + substeps)
