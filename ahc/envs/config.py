"""This layer's config groups as dataclasses (Hydra structured configs, registered in its
ConfigStore): ``actuator``, ``sim`` and the schema of ``robot``; and its rule across groups, training's
payloads within the robot's guard (a validator, ahc.config.register_validator)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Annotated, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from ahc.config import (
    BadValue,
    config_error,
    get,
    interval,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
    register_validator,
)
from ahc.envs.actuator_network import MAX_FUSED_LAYERS, load_network
from ahc.envs.observations import OBS_DIM
from ahc.errors import ConfigError

PARTS = ("hip", "thigh", "calf")
# More threads than any one machine has cores (two 192-core sockets, 2 threads a core: 768):
# each holds a MuJoCo MjData, so a larger count only fills memory.
MAX_THREADS = 1024
INT32_MAX = 2**31 - 1


def _vector(cfg, key: str, n: int) -> list[float]:
    v = get(cfg, key)
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise config_error(cfg, f"{key}={v!r}: expected a list of {n} numbers") from None
    if len(out) != n:
        raise config_error(cfg, f"{key}={v!r}: expected {n} numbers, got {len(out)}")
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
    # The whole network in one Warp kernel a physics step (sim=warp; ahc.envs.sim.warp_fused), the
    # same law: the second study's runs keep the layered kernels; to become the default after it.
    fused: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        net = load_network(self.path)  # read here, so that a bad file fails before any run folder exists
        if self.fused and len(net.layers) > MAX_FUSED_LAYERS:
            raise BadValue(
                f"fused=true takes at most {MAX_FUSED_LAYERS} dense layers; {net.path} has {len(net.layers)}"
            )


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


# --- robot: the schema of conf/robot/<name>.yaml, whose values are the robot's facts (each with
# its reason there); built into the MuJoCo model with the sim group (ahc.envs.robots.build_robot) ---


@dataclass
class RobotNamesCfg:
    """How the base model names things; the builder renames them to the canonical names the task
    uses. A name or a pattern of {leg} (FL FR RL RR) and {part} (hip thigh calf)."""

    trunk: str = MISSING
    body: str = MISSING
    joint: str = MISSING
    foot_geom: str = MISSING


@dataclass
class RobotModelCfg:
    """Where the base model comes from."""

    source: Annotated[str, Literal["embedded", "menagerie"]] = MISSING


@dataclass
class EmbeddedModelCfg(RobotModelCfg):
    """An MJCF file shipped as package data (ahc/envs/robots/)."""

    source: Annotated[str, Literal["embedded"]] = "embedded"
    file: str = MISSING  # under ahc/envs/robots/
    names: RobotNamesCfg = MISSING

    def __post_init__(self) -> None:
        if not self.file.endswith(".xml"):
            raise BadValue(f"file={self.file!r}: expected the name of an MJCF file (*.xml)")


@dataclass
class MenagerieModelCfg(RobotModelCfg):
    """A MuJoCo Menagerie model, through the mujoco-menagerie package."""

    source: Annotated[str, Literal["menagerie"]] = "menagerie"
    robot: str = MISSING  # mujoco_menagerie.get(robot)
    entry: str = MISSING  # .spec(entry)
    names: RobotNamesCfg = MISSING

    def __post_init__(self) -> None:
        for key in ("robot", "entry"):
            if not get(self, key):
                raise BadValue(f"{key}='': expected a Menagerie name")


@dataclass
class PdCfg:
    """PD position control at the physics rate: τ = kp (q* − q) − kd q̇, then the torque limit."""

    kp: float = MISSING  # N·m/rad
    kd: float = MISSING  # N·m·s/rad

    def __post_init__(self) -> None:
        positive(self, "kp")
        non_negative(self, "kd")


@dataclass
class JointsCfg:
    """One value per joint of a leg (the same on the four legs)."""

    hip: float = MISSING
    thigh: float = MISSING
    calf: float = MISSING


@dataclass
class RobotPayloadCfg:
    """The payload box welded on top of the trunk, its mass and centre-of-mass offset set per env
    at every reset; its inertia is a solid box's of the current mass."""

    half_size: list[float] = MISSING  # half extents (m)
    pos: list[float] = MISSING  # centre (m, trunk frame)
    nominal_mass: float = MISSING  # mass at compile time (kg); set_params writes the per-env mass
    max_mass: float = MISSING  # the heaviest payload training may ask for (kg)
    rgba: list[float] = MISSING

    def __post_init__(self) -> None:
        half = _vector(self, "half_size", 3)
        if min(half) <= 0:
            raise BadValue(f"half_size={half}: every half extent must be > 0")
        _vector(self, "pos", 3)
        nominal = non_negative(self, "nominal_mass")
        limit = positive(self, "max_mass")
        if nominal > limit:
            raise BadValue(f"nominal_mass={nominal:g}: above max_mass={limit:g} kg")
        rgba = _vector(self, "rgba", 4)
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise BadValue(f"rgba={rgba}: components must be in [0, 1]")


@dataclass
class RobotCfg:
    """A robot of conf/robot/: its model, PD gains, limits, pose and payload geometry."""

    name: str = MISSING  # the file's name (robot=NAME picks it)
    model: RobotModelCfg = MISSING
    pd: PdCfg = MISSING
    torque_limits: JointsCfg = MISSING  # N·m, the actuators' forcerange
    joint_vel_limits: JointsCfg = MISSING  # rad/s, for the task's penalties
    default_joint_pos: JointsCfg = MISSING  # rad: the PD targets at rest
    init_height: float = MISSING  # base height (m) at reset
    payload: RobotPayloadCfg = MISSING
    # Touch zones (sites) around the bodies are their collision geometry grown by this margin (m).
    contact_zone_margin: float = MISSING
    floor_rgba: list[float] = MISSING  # the floor plane's colour when the base model has none

    def __post_init__(self) -> None:
        for part in PARTS:
            positive(self, f"torque_limits.{part}")
            positive(self, f"joint_vel_limits.{part}")
        positive(self, "init_height")
        positive(self, "contact_zone_margin")


@dataclass
class EmbeddedRobotCfg(RobotCfg):
    model: EmbeddedModelCfg = MISSING


@dataclass
class MenagerieRobotCfg(RobotCfg):
    model: MenagerieModelCfg = MISSING


# The schemas a conf/robot/<name>.yaml names first in its defaults list (`schema/embedded@_here_`).
_cs.store(group="robot/schema", name="embedded", node=EmbeddedRobotCfg)
_cs.store(group="robot/schema", name="menagerie", node=MenagerieRobotCfg)


# --- sim: the physics backend (ahc.envs.sim; docs/design.md §7) -------------------------------

Integrator = Literal["euler", "implicitfast", "implicit", "rk4"]
Solver = Literal["newton", "cg"]  # the ones MuJoCo Warp implements too
Cone = Literal["pyramidal", "elliptic"]
OverflowAction = Literal["warn", "raise"]  # sim=warp: what WarpSim.check() does on a capacity overflow


def _int32(cfg, key: str, what: str) -> None:
    if positive_int(cfg, key) > INT32_MAX:
        raise config_error(cfg, f"{key}={get(cfg, key)}: at most {INT32_MAX} ({what})")


@dataclass
class ContactCfg:
    """One contact model for every collision geom (robot, payload, floor), replacing the base
    model's."""

    # Sliding friction only (3): the feet are spheres; torsional/rolling friction (4, 6) would add
    # constraint rows per contact for little effect on a point foot.
    condim: Annotated[int, Literal[1, 3, 4, 6]] = 3
    # Sliding, torsional, rolling. Sliding 1.0 is legged_gym's nominal ground friction; domain
    # randomisation sets the foot and floor values per env. The other two are MuJoCo's defaults.
    friction: list[float] = field(default_factory=lambda: [1.0, 0.005, 0.0001])
    # (time constant s, damping ratio): MuJoCo's default; the time constant must be >= 2 sim.dt.
    # The damping ratio is what domain randomisation varies per env.
    solref: list[float] = field(default_factory=lambda: [0.02, 1.0])
    # MuJoCo's default impedance.
    solimp: list[float] = field(default_factory=lambda: [0.9, 0.95, 0.001, 0.5, 2.0])
    margin: float = 0.0  # contacts only when geoms touch: no early, force-free contacts
    # Legs can hit each other (WTW simulates self-collisions); parent/child bodies never collide.
    self_collision: bool = True

    def __post_init__(self) -> None:
        friction = _vector(self, "friction", 3)
        if min(friction) < 0 or friction[0] <= 0:
            raise BadValue(f"friction={friction}: sliding must be > 0, the others >= 0")
        if _vector(self, "solref", 2)[1] <= 0:
            raise BadValue(f"solref[1]={self.solref[1]:g}: the damping ratio must be > 0")
        solimp = _vector(self, "solimp", 5)
        if not (0 < solimp[0] < 1 and 0 < solimp[1] < 1 and solimp[2] > 0):
            raise BadValue(f"solimp={solimp}: need 0 < dmin, dmax < 1 and width > 0")
        non_negative(self, "margin")


@dataclass
class SimCfg:
    """What both backends read: the time step, MuJoCo's solver options and the contact model (one
    builder compiles the model for both: ahc.envs.robots.build_robot)."""

    name: Annotated[str, Literal["mujoco", "warp"]] = MISSING  # the backend (sim=NAME picks it)
    # Physics step (s) and physics steps per control step: 0.005 s × 4 = 50 Hz policy.
    dt: float = 0.005
    decimation: int = 4
    # implicitfast integrates the PD damping (kd q̇ in the actuator bias) and the joint damping
    # implicitly, so stiffer gains or lighter links stay stable at dt = 5 ms, for Euler's cost.
    integrator: Annotated[str, Integrator] = "implicitfast"
    solver: Annotated[str, Solver] = "newton"
    # Newton stops at the tolerance (~3 iterations per step on average); the cap bounds the rare
    # hard steps: 4 diverged, 20 leaves margin over the worst seen (docs/history.md, "Newton iterations").
    iterations: int = 20
    ls_iterations: int = 20
    tolerance: float = 1.0e-8  # MuJoCo's default: iterations stop early once converged
    # Elliptic cones with impratio 10 hold a 20 kg stance that pyramidal ones let slide (MuJoCo's
    # contacts are soft), for ~20 % fewer physics steps/s (docs/history.md, "Friction cones").
    cone: Annotated[str, Cone] = "elliptic"
    impratio: float = 10.0
    contact: ContactCfg = field(default_factory=ContactCfg)

    def __post_init__(self) -> None:
        dt = positive(self, "dt")
        positive_int(self, "decimation")
        for key in ("iterations", "ls_iterations"):
            _int32(self, key, "a MuJoCo option is a C int")
        positive(self, "tolerance")
        positive(self, "impratio")
        if self.contact.solref[0] < 2 * dt:
            raise BadValue(
                f"contact.solref[0]={self.contact.solref[0]:g}: the contact time constant must be >= 2 dt = {2 * dt:g}"
            )


@dataclass
class MujocoCfg(SimCfg):
    """MuJoCo on the CPU (docs/design.md §7): num_envs copies stepped in parallel on a persistent
    thread pool (mujoco.rollout), each env with its own MjModel so that payload, friction, contact
    damping, PD gains and motor strength vary per env."""

    name: Annotated[str, Literal["mujoco"]] = "mujoco"
    threads: int = 0  # worker threads; 0 takes every core this process may run on

    def __post_init__(self) -> None:
        super().__post_init__()
        threads = self.threads
        if not 0 <= threads <= MAX_THREADS:
            raise BadValue(f"threads={threads!r}: must be an integer from 0 (every core) to {MAX_THREADS}")


@dataclass
class WarpCfg(SimCfg):
    """MuJoCo Warp (docs/design.md §7): all num_envs envs as the worlds of one batched model on one
    device, per-world model fields for payload, friction, contact damping, PD gains and motor
    strength, the control step replayed as a captured graph, state and outputs shared with torch."""

    name: Annotated[str, Literal["warp"]] = "warp"
    # Where the worlds live; it must be the envs' torch device (`device=`, cuda under `auto`).
    # cpu runs MuJoCo Warp on Warp's CPU device, slowly (tests, CI).
    device: str = "cuda"
    # Warp carries the solver warmstart across control steps (the CPU's rollout restarts it), so
    # fewer iterations converge: 8 keep the converged physics, 4 are faster (docs/history.md,
    # "Newton iterations"; benchmarks/sim_gpu.py times both); each is a pass of the whole batch.
    iterations: int = 8
    # 10 converge the Newton steps (a cap of 4 let 4 iterations slide under 20 kg); unused costs nothing.
    ls_iterations: int = 10
    tolerance: float = 1.0e-6  # MuJoCo Warp computes in float32 and raises any tolerance below 1e-6 to it
    # Capacities, fixed when the simulator is built; an overflow drops contacts or constraint rows,
    # NaNs the affected envs (reset as blow-ups) and is reported (docs/history.md, "Contact capacities").
    # Contacts (and broadphase candidates) per world, pooled over the worlds: 3.5× the worst average.
    nconmax: int = 16
    # Constraint rows per world (not pooled): 38 contacts' worth, past the peak measured; the solver
    # loops over the rows in use, so the cap costs memory (tens of kB per world), not time.
    njmax: int = 128
    # Replay the control step as one captured graph (a CUDA graph; Warp's C++ replay on the CPU,
    # 14× faster there); false: plain launches (also the fallback, with a warning, when capture fails).
    graph: bool = True
    # torch.compile set_params and reset (~100 small float64 kernels of masked writes and the
    # payload's mass-derived constants, fused into a few); on in experiment=paper
    # (docs/benchmarks.md, "Raw physics and collection").
    compile: bool = False
    # MuJoCo Warp's determinism modes: off, since on an H100 they slow stepping 48× and training 20×,
    # and a CUDA run is not bit-exact even with them (docs/benchmarks.md, "GPU reproducibility").
    deterministic: bool = False
    # Every N control steps read the overflow record (one host sync), 250 = 5 s at 50 Hz; 0: only
    # when WarpSim.check() is called.
    overflow_check_every: int = 250
    on_overflow: Annotated[str, OverflowAction] = "warn"  # log a warning with the peak counts, or raise
    verbose: bool = False  # Warp's log line per compiled kernel module (hundreds on the first run)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not re.fullmatch(r"cpu|cuda(:\d+)?", self.device):
            raise BadValue(f"device={self.device!r}: must be cuda, cuda:N or cpu")
        for key in ("nconmax", "njmax"):
            _int32(self, key, "MuJoCo Warp sizes are int32")
        if self.overflow_check_every < 0:
            raise BadValue(
                f"overflow_check_every={self.overflow_check_every!r}: must be an integer >= 0 (0: only explicit checks)"
            )


for _sim_option in (MujocoCfg, WarpCfg):
    _cs.store(group="sim", name=_sim_option.name, node=_sim_option)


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
