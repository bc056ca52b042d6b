"""Build the simulated Go2 from `conf/robot` + the `sim` group through one `mujoco.MjSpec` code path.

Either base model (the embedded ``go2.xml`` or Menagerie's ``go2_mjx``) is edited the same way:
names made canonical, meshes and the model's own actuators / sensors / keyframes removed, one
contact model for every collision geom, a welded payload body, PD position actuators that run
inside MuJoCo at the physics rate, and the sensors both simulator backends read. The compiled
model uses only features MuJoCo Warp supports (touch, actuatorfrc, jointvel, framepos,
framelinvel sensors; plane/sphere/capsule/box geoms), so the GPU backend can load the same model.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass, field
from importlib import resources

import mujoco
import numpy as np
from omegaconf import DictConfig

from ahc.errors import ConfigError, brief

LEGS = ("FL", "FR", "RL", "RR")
PARTS = ("hip", "thigh", "calf")
JOINT_NAMES = tuple(f"{leg}_{part}" for leg in LEGS for part in PARTS)
TRUNK = "trunk"
PAYLOAD = "payload"
FLOOR = "floor"

# Collision bits: the robot touches the floor (and itself when self_collision is on), the payload
# touches only the floor, so it never pushes on the legs it sits above.
_WORLD_BIT, _ROBOT_BIT, _PAYLOAD_BIT = 1, 2, 4
# Viewer groups: the payload is drawn with the visible geoms (1); the touch zones (4) are hidden
# by default, like Menagerie's collision geoms (3).
_PAYLOAD_GROUP, _ZONE_GROUP = 1, 4
# Rendering only: an infinite floor plane (its z is the drawn grid spacing) and an overhead sun.
_FLOOR_SIZE = [0.0, 0.0, 0.05]
_SUN_POS, _SUN_DIR = [0.0, 0.0, 3.0], [0.0, 0.0, -1.0]

_ENUMS = {
    "integrator": (mujoco.mjtIntegrator, "mjINT_"),
    "solver": (mujoco.mjtSolver, "mjSOL_"),
    "cone": (mujoco.mjtCone, "mjCONE_"),
}


@dataclass
class RobotModel:
    """A compiled robot plus what the simulator backends and the task need to know about it.

    Arrays follow the simulator conventions (:mod:`ahc.envs.sim.base`): joints FL, FR, RL, RR ×
    hip, thigh, calf; feet FL, FR, RL, RR.
    """

    name: str
    model: mujoco.MjModel
    joint_names: tuple[str, ...]  # also the actuator names
    default_joint_pos: np.ndarray  # (12,) rad, the standing pose (PD targets at rest)
    default_qpos: np.ndarray  # (19,) base at init_height, upright, default joints
    torque_limits: np.ndarray  # (12,) N·m, the actuators' forcerange
    joint_vel_limits: np.ndarray  # (12,) rad/s: enforced by actuator=dc_motor only (its no-load speed)
    joint_range: np.ndarray  # (12, 2) rad, lower and upper limits
    kp: float  # nominal PD stiffness, N·m/rad
    kd: float  # nominal PD damping, N·m·s/rad
    robot_mass: float  # kg, without the payload
    trunk_body_id: int
    payload_body_id: int
    payload_geom_id: int
    payload_pos: np.ndarray  # (3,) nominal payload position in the trunk frame (its CoM at rest)
    payload_half_size: np.ndarray  # (3,) half extents of the payload box, for its inertia
    floor_geom_id: int
    foot_geom_ids: np.ndarray  # (4,)
    foot_radius: float  # m, radius of the foot spheres
    robot_geom_ids: np.ndarray  # every collision geom of the robot, payload included
    foot_site_names: tuple[str, ...]  # (4,) foot sites (centre of each foot sphere)
    zone_site_names: dict[str, tuple[str, ...]]  # touch zones: feet, trunk, payload, thighs, calves
    sensor_slices: dict[str, slice] = field(default_factory=dict)  # into mjData.sensordata

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv


def build_robot(robot_cfg: DictConfig, sim_cfg: DictConfig, *, torque_actuators: bool = False) -> RobotModel:
    """Compile ``robot_cfg``'s base model with the payload, actuators, sensors and sim options.

    ``torque_actuators``: the simulator computes each physics step's torques itself
    (:mod:`ahc.envs.actuators`, ``network`` and ``dc_motor``) and MuJoCo only applies them;
    otherwise the actuators are MuJoCo's PD position servos (``ideal_pd``)."""
    spec = _base_spec(robot_cfg)
    _canonical_names(spec, robot_cfg)
    _strip(spec)
    _ensure_floor(spec, robot_cfg)
    _set_options(spec, sim_cfg)
    _set_contacts(spec, sim_cfg.contact)
    _add_payload(spec, robot_cfg.payload, sim_cfg.contact)
    _add_zone_sites(spec, float(robot_cfg.contact_zone_margin))
    torque_limits = _per_joint(robot_cfg.torque_limits)
    pd = None if torque_actuators else (float(robot_cfg.pd.kp), float(robot_cfg.pd.kd))
    _add_actuators(spec, torque_limits, pd)
    sensor_slices = _add_sensors(spec)
    default_joint_pos = _per_joint(robot_cfg.default_joint_pos)
    default_qpos = np.concatenate(
        [[0.0, 0.0, float(robot_cfg.init_height), 1.0, 0.0, 0.0, 0.0], default_joint_pos]
    )
    spec.add_key(name="home", qpos=default_qpos.tolist(), ctrl=default_joint_pos.tolist())
    model = _compile(spec, robot_cfg)
    _check_layout(model, robot_cfg)

    def body_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def geom_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    trunk_id, payload_id = body_id(TRUNK), body_id(PAYLOAD)
    robot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0 and _collides(model, g)]
    foot_ids = np.array([geom_id(f"{leg}_foot") for leg in LEGS])
    jnt_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    return RobotModel(
        name=str(robot_cfg.name),
        model=model,
        joint_names=JOINT_NAMES,
        default_joint_pos=default_joint_pos,
        default_qpos=default_qpos,
        torque_limits=torque_limits,
        joint_vel_limits=_per_joint(robot_cfg.joint_vel_limits),
        joint_range=model.jnt_range[jnt_ids].copy(),
        kp=float(robot_cfg.pd.kp),
        kd=float(robot_cfg.pd.kd),
        robot_mass=float(model.body_subtreemass[trunk_id] - model.body_mass[payload_id]),
        trunk_body_id=trunk_id,
        payload_body_id=payload_id,
        payload_geom_id=geom_id(PAYLOAD),
        payload_pos=model.body_pos[payload_id].copy(),
        payload_half_size=np.asarray(robot_cfg.payload.half_size, dtype=float),
        floor_geom_id=geom_id(FLOOR),
        foot_geom_ids=foot_ids,
        foot_radius=float(model.geom_size[foot_ids[0], 0]),
        robot_geom_ids=np.array(robot_geoms),
        foot_site_names=tuple(f"{leg}_foot" for leg in LEGS),
        zone_site_names=_ZONES,
        sensor_slices=sensor_slices,
    )


# --- base models ---------------------------------------------------------------------------


def _base_spec(robot_cfg: DictConfig) -> mujoco.MjSpec:
    src = robot_cfg.model
    if src.source == "embedded":
        ref = resources.files("ahc.envs.robots").joinpath(str(src.file))
        if not ref.is_file():
            raise ConfigError(f"robot.model.file={src.file!r}: no such model in ahc/envs/robots/")
        with resources.as_file(ref) as path:
            return mujoco.MjSpec.from_file(str(path))
    if src.source == "menagerie":
        import mujoco_menagerie

        menagerie_model(robot_cfg)
        try:
            return mujoco_menagerie.get(str(src.robot)).spec(str(src.entry))
        except mujoco_menagerie.MenagerieError as exc:
            raise ConfigError(f"robot={robot_cfg.name}: {exc}") from None
    raise ConfigError(f"robot.model.source={src.source!r}: must be one of embedded, menagerie")


def menagerie_model(robot_cfg: DictConfig) -> pathlib.Path:
    """The Menagerie model's folder: MENAGERIE_ROOT's copy, the cached download, or a download now.

    Offline without a copy this is one line that says how to get one, before anything is built.
    """
    import mujoco_menagerie

    name = str(robot_cfg.model.robot)
    try:
        return mujoco_menagerie.get(name).path()
    except mujoco_menagerie.DownloadError as exc:
        raise ConfigError(
            f"robot={robot_cfg.name}: Menagerie's {name} is not cached and could not be downloaded "
            f"({brief(exc)}); set MENAGERIE_ROOT to a local copy of mujoco_menagerie, or use robot=go2"
        ) from None
    except mujoco_menagerie.MenagerieError as exc:
        raise ConfigError(f"robot={robot_cfg.name}: {brief(exc)}") from None


def _canonical_names(spec: mujoco.MjSpec, robot_cfg: DictConfig) -> None:
    """Rename the trunk, leg bodies, leg joints and foot geoms to the names the task uses."""
    names = robot_cfg.model.names

    def find(kind: str, name: str):
        element = getattr(spec, kind)(name)
        if element is None:
            raise ConfigError(f"robot={robot_cfg.name}: the model has no {kind} named {name!r}")
        return element

    find("body", str(names.trunk)).name = TRUNK
    for leg in LEGS:
        for part in PARTS:
            find("body", str(names.body).format(leg=leg, part=part)).name = f"{leg}_{part}"
            find("joint", str(names.joint).format(leg=leg, part=part)).name = f"{leg}_{part}"
        find("geom", str(names.foot_geom).format(leg=leg)).name = f"{leg}_foot"


def _strip(spec: mujoco.MjSpec) -> None:
    """Remove what the offline copy lacks (meshes) and what this builder re-adds its own way."""
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
    for element in [*spec.meshes, *spec.actuators, *spec.sensors, *spec.sites, *spec.keys]:
        spec.delete(element)
    for texture in list(spec.textures):  # file textures would need files the offline copy lacks
        if texture.file:
            spec.delete(texture)


def _ensure_floor(spec: mujoco.MjSpec, robot_cfg: DictConfig) -> None:
    if spec.geom(FLOOR) is None:
        floor = spec.worldbody.add_geom(name=FLOOR, type=mujoco.mjtGeom.mjGEOM_PLANE, size=_FLOOR_SIZE)
        floor.rgba = list(robot_cfg.floor_rgba)
    if not spec.lights:
        spec.worldbody.add_light(
            name="sun", pos=_SUN_POS, dir=_SUN_DIR, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        )


def _enum(key: str, value: str):
    enum, prefix = _ENUMS[key]
    return getattr(enum, prefix + str(value).upper())


def _set_options(spec: mujoco.MjSpec, sim_cfg: DictConfig) -> None:
    """Physics options from the sim group, replacing the base model's own (one setting for both robots)."""
    opt = spec.option
    opt.timestep = float(sim_cfg.dt)
    opt.integrator = _enum("integrator", sim_cfg.integrator)
    opt.solver = _enum("solver", sim_cfg.solver)
    opt.cone = _enum("cone", sim_cfg.cone)
    opt.iterations = int(sim_cfg.iterations)
    opt.ls_iterations = int(sim_cfg.ls_iterations)
    opt.tolerance = float(sim_cfg.tolerance)
    opt.impratio = float(sim_cfg.impratio)
    # Menagerie's MJX variant disables Euler damping for speed; start from MuJoCo's defaults so
    # both robots run under the same flags.
    opt.disableflags = 0
    opt.enableflags = 0


def _contact_params(geom, contact: DictConfig) -> None:
    geom.condim = int(contact.condim)
    geom.friction = list(contact.friction)
    geom.solref = list(contact.solref)
    geom.solimp = list(contact.solimp)
    geom.margin = float(contact.margin)
    geom.priority = 0  # no geom overrides another's parameters: contacts mix identical values


def _set_contacts(spec: mujoco.MjSpec, contact: DictConfig) -> None:
    robot_affinity = _WORLD_BIT | (_ROBOT_BIT if contact.self_collision else 0)
    for geom in spec.geoms:
        if geom.name == FLOOR:
            geom.contype, geom.conaffinity = _WORLD_BIT, _ROBOT_BIT | _PAYLOAD_BIT
        elif geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = _ROBOT_BIT, robot_affinity
        else:
            continue
        _contact_params(geom, contact)


def _add_payload(spec: mujoco.MjSpec, payload: DictConfig, contact: DictConfig) -> None:
    """A box welded on top of the trunk: a child body with no joint, mass set per env at reset."""
    body = spec.body(TRUNK).add_body(name=PAYLOAD, pos=list(payload.pos))
    body.explicitinertial = True
    body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]  # CoM at the box centre
    body.mass = float(payload.nominal_mass)
    body.inertia = box_inertia(
        float(payload.nominal_mass), np.asarray(payload.half_size, dtype=float)
    ).tolist()
    geom = body.add_geom(name=PAYLOAD, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(payload.half_size))
    geom.rgba = list(payload.rgba)
    geom.group = _PAYLOAD_GROUP
    geom.contype, geom.conaffinity = _PAYLOAD_BIT, _WORLD_BIT
    _contact_params(geom, contact)


def box_inertia(mass: float | np.ndarray, half_size: np.ndarray) -> np.ndarray:
    """Principal inertia of a solid box (…, 3) from its mass (…) and half extents (3,)."""
    a2 = (2.0 * np.asarray(half_size)) ** 2
    return np.asarray(mass)[..., None] / 12.0 * np.array([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])


# --- touch zones -----------------------------------------------------------------------------

_ZONES = {
    "feet": tuple(f"{leg}_foot" for leg in LEGS),
    "trunk": ("trunk_zone",),
    "payload": ("payload_zone",),
    "thighs": tuple(f"{leg}_thigh_zone" for leg in LEGS),
    "calves": tuple(f"{leg}_calf_zone" for leg in LEGS),
}


def _add_zone_sites(spec: mujoco.MjSpec, margin: float) -> None:
    """Touch-sensor zones sized from the compiled collision geometry, so that both robots get them.

    Feet: a sphere around each foot sphere (its centre is also the foot position sensor's site).
    Trunk, payload, thighs, calves: the body-frame bounding box of the body's collision geoms,
    grown by ``margin``; a calf's box stops short of its foot zone so a foot contact (whose geom
    belongs to the calf body) is never counted as a shin contact.
    """
    probe = spec.compile()

    def bid(name: str) -> int:
        return mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_BODY, name)

    def box_site(body: str, site: str, lo: np.ndarray, hi: np.ndarray) -> None:
        spec.body(body).add_site(
            name=site,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=((lo + hi) / 2).tolist(),
            size=((hi - lo) / 2).tolist(),
            group=_ZONE_GROUP,
        )

    box_site(TRUNK, "trunk_zone", *_body_aabb(probe, bid(TRUNK), margin))
    box_site(PAYLOAD, "payload_zone", *_body_aabb(probe, bid(PAYLOAD), margin))
    for leg in LEGS:
        foot = mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot")
        foot_pos, foot_r = probe.geom_pos[foot], probe.geom_size[foot, 0] + margin
        spec.body(f"{leg}_calf").add_site(
            name=f"{leg}_foot",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=foot_pos.tolist(),
            size=[foot_r, 0, 0],
            group=_ZONE_GROUP,
        )
        box_site(f"{leg}_thigh", f"{leg}_thigh_zone", *_body_aabb(probe, bid(f"{leg}_thigh"), margin))
        lo, hi = _body_aabb(probe, bid(f"{leg}_calf"), margin, exclude=(foot,))
        lo[2] = max(lo[2], foot_pos[2] + foot_r)
        if not lo[2] < hi[2]:
            raise ConfigError(
                f"{leg}_calf: no room for a shin contact zone above the foot (margin too large?)"
            )
        box_site(f"{leg}_calf", f"{leg}_calf_zone", lo, hi)


def _collides(model: mujoco.MjModel, g: int) -> bool:
    return bool(model.geom_contype[g] or model.geom_conaffinity[g])


def _body_aabb(model: mujoco.MjModel, body: int, margin: float, exclude=()) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box in the body frame around the body's collision geoms."""
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or g in exclude or not _collides(model, g):
            continue
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, model.geom_quat[g])
        local = centre + signs * half  # (8, 3) in the geom frame
        corners.append(model.geom_pos[g] + local @ mat.reshape(3, 3).T)
    if not corners:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        raise ConfigError(f"body {name!r} has no collision geom to put a contact zone around")
    pts = np.concatenate(corners)
    return pts.min(axis=0) - margin, pts.max(axis=0) + margin


# --- actuators and sensors -----------------------------------------------------------------


def _per_joint(by_part: DictConfig) -> np.ndarray:
    """A {hip, thigh, calf} mapping expanded to the 12 joints."""
    return np.array([float(by_part[part]) for _ in LEGS for part in PARTS])


def _add_actuators(spec: mujoco.MjSpec, torque_limits: np.ndarray, pd: tuple[float, float] | None) -> None:
    """One actuator a joint, its force clipped to ±limit. ``pd`` = (kp, kd): PD position servos,
    τ = clip(kp (ctrl − q) − kd q̇, ±limit), evaluated every physics step; None: torque motors,
    τ = ctrl (its range clipped too, so ctrl and the applied force read alike)."""
    for name, limit in zip(JOINT_NAMES, torque_limits, strict=True):
        if pd is None:
            law = dict(gainprm=[1.0] + [0.0] * 9, biastype=mujoco.mjtBias.mjBIAS_NONE,
                       ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[-limit, limit])  # fmt: skip
        else:
            kp, kd = pd
            law = dict(gainprm=[kp] + [0.0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                       biasprm=[0.0, -kp, -kd] + [0.0] * 7, ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE)  # fmt: skip
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            forcerange=[-limit, limit],
            **law,
        )


def _add_sensors(spec: mujoco.MjSpec) -> dict[str, slice]:
    """Sensors in a fixed order; returns each group's slice of ``sensordata``."""
    S, Obj = mujoco.mjtSensor, mujoco.mjtObj
    groups = [
        ("actuator_force", S.mjSENS_ACTUATORFRC, Obj.mjOBJ_ACTUATOR, JOINT_NAMES, 1),
        ("joint_vel", S.mjSENS_JOINTVEL, Obj.mjOBJ_JOINT, JOINT_NAMES, 1),
        ("foot_pos", S.mjSENS_FRAMEPOS, Obj.mjOBJ_SITE, _ZONES["feet"], 3),
        ("foot_vel", S.mjSENS_FRAMELINVEL, Obj.mjOBJ_SITE, _ZONES["feet"], 3),
        ("foot_touch", S.mjSENS_TOUCH, Obj.mjOBJ_SITE, _ZONES["feet"], 1),
        ("trunk_touch", S.mjSENS_TOUCH, Obj.mjOBJ_SITE, _ZONES["trunk"], 1),
        ("payload_touch", S.mjSENS_TOUCH, Obj.mjOBJ_SITE, _ZONES["payload"], 1),
        ("thigh_touch", S.mjSENS_TOUCH, Obj.mjOBJ_SITE, _ZONES["thighs"], 1),
        ("calf_touch", S.mjSENS_TOUCH, Obj.mjOBJ_SITE, _ZONES["calves"], 1),
    ]
    slices, adr = {}, 0
    for group, stype, otype, objects, dim in groups:
        for obj in objects:
            spec.add_sensor(name=f"{group}:{obj}", type=stype, objtype=otype, objname=obj)
        slices[group] = slice(adr, adr + dim * len(objects))
        adr += dim * len(objects)
    return slices


def _compile(spec: mujoco.MjSpec, robot_cfg: DictConfig) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo's compile errors: a bad model or config value
        raise ConfigError(f"robot={robot_cfg.name}: MuJoCo could not compile the model: {exc}") from None


def _check_layout(model: mujoco.MjModel, robot_cfg: DictConfig) -> None:
    """The simulator conventions assume a free base then the 12 leg joints in canonical order."""
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in JOINT_NAMES]
    if model.nq != 19 or model.nv != 18 or adr != list(range(7, 19)):
        raise ConfigError(f"robot={robot_cfg.name}: expected a free base then 12 leg joints FL, FR, RL, RR")
    if model.nu != 12 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        raise ConfigError(f"robot={robot_cfg.name}: expected 12 actuators and a free base joint")
