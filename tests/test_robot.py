"""Robot models: both compile offline, agree on names and order, stand under payloads, weigh right."""

import os
import pathlib

import mujoco
import numpy as np
import pytest
import torch
from menagerie import require_menagerie
from omegaconf import OmegaConf
from sim_helpers import robot_config

from ahc.envs.config import MujocoCfg
from ahc.envs.robots import JOINT_NAMES, build_robot
from ahc.envs.sim.base import SimParams
from ahc.envs.sim.mujoco_cpu import MujocoCpuSim

CONF = pathlib.Path(__file__).resolve().parents[1] / "conf"
# Every option of the robot group: a robot added to conf/robot/ is held to these tests too.
ROBOTS = tuple(sorted(p.stem for p in (CONF / "robot").glob("*.yaml")))


def load_cfg(robot: str, **sim_overrides):
    """The robot group and the default MuJoCo sim group, the other groups left out."""
    sim = OmegaConf.structured(MujocoCfg)
    sim.merge_with(sim_overrides)
    return OmegaConf.create({"robot": robot_config(robot), "sim": sim})


def make_robot(name: str):
    cfg = load_cfg(name)
    if cfg.robot.model.source == "menagerie":
        require_menagerie()
    return build_robot(cfg.robot, cfg.sim)


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return make_robot(request.param)


@pytest.fixture(scope="module")
def both():
    return {name: make_robot(name) for name in ("go2", "go2_menagerie")}


def names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) for i in range(count)]


def test_compiles_offline_without_meshes(robot):
    m = robot.model
    assert (m.nq, m.nv, m.nu) == (19, 18, 12)
    assert m.nmesh == 0 and not (m.geom_type == mujoco.mjtGeom.mjGEOM_MESH).any()
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert m.geom_type[robot.floor_geom_id] == mujoco.mjtGeom.mjGEOM_PLANE
    # The payload is welded: a child of the trunk with no joint, and it never touches the robot.
    pid = robot.payload_body_id
    assert m.body_parentid[pid] == robot.trunk_body_id and m.body_jntnum[pid] == 0
    pg = robot.payload_geom_id
    for g in robot.robot_geom_ids:
        if g != pg:
            assert not (
                m.geom_contype[g] & m.geom_conaffinity[pg] or m.geom_contype[pg] & m.geom_conaffinity[g]
            )
    # Go2 published facts: ~15.2 kg, torque limits on the actuators.
    assert robot.robot_mass == pytest.approx(15.2, abs=0.1)
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], [23.7, 23.7, 45.43] * 4)


def test_both_robots_share_names_and_order(both):
    go2, men = both["go2"].model, both["go2_menagerie"].model
    for m in (go2, men):
        assert names(m, mujoco.mjtObj.mjOBJ_JOINT, m.njnt)[1:] == list(JOINT_NAMES)
        assert names(m, mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu) == list(JOINT_NAMES)
        np.testing.assert_array_equal(m.actuator_trnid[:, 0], np.arange(1, 13))
    for obj, n in [(mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_SITE, "nsite")]:
        assert names(go2, obj, getattr(go2, n)) == names(men, obj, getattr(men, n))
    assert names(go2, mujoco.mjtObj.mjOBJ_SENSOR, go2.nsensor) == names(
        men, mujoco.mjtObj.mjOBJ_SENSOR, men.nsensor
    )
    assert both["go2"].sensor_slices == both["go2_menagerie"].sensor_slices
    for body in [
        "trunk",
        "payload",
        *(f"{leg}_{p}" for leg in ("FL", "FR", "RL", "RR") for p in ("thigh", "calf")),
    ]:
        assert mujoco.mj_name2id(go2, mujoco.mjtObj.mjOBJ_BODY, body) >= 0


def test_menagerie_config_is_the_embedded_one_but_for_the_model():
    a, b = (OmegaConf.to_container(robot_config(r)) for r in ("go2", "go2_menagerie"))
    for cfg in (a, b):
        del cfg["name"], cfg["model"]
    assert a == b


def test_compiled_model_is_mujoco_warp_compatible(robot):
    """The GPU backend must load the same model: put_model rejects unsupported features."""
    mjw = pytest.importorskip("mujoco_warp")
    import warp as wp

    with wp.ScopedDevice("cpu"):
        mjw.put_model(robot.model)


def _standing_sim(robot, payloads):
    n = len(payloads)
    sim = MujocoCpuSim(robot, load_cfg("go2").sim, n)
    params = SimParams(
        payload_mass=torch.tensor(payloads, dtype=torch.float32),
        payload_com=torch.zeros(n, 3),
        friction=torch.ones(n),
        contact_damping=torch.ones(n),
        kp_factor=torch.ones(n),
        kd_factor=torch.ones(n),
        motor_strength=torch.ones(n, 12),
    )
    sim.set_params(torch.arange(n), params)
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32).expand(n, -1)
    sim.reset(torch.arange(n), qpos, torch.zeros(n, 18))
    return sim


def test_stands_on_default_targets_under_payload(robot):
    """2 s on the default PD targets at 0, 12 and 20 kg: on its feet, upright, trunk in the band.

    Band: the default pose puts the trunk at 0.333 m (leg 0.311 m + foot radius 0.022 m); PD sag
    under 20 kg lowers it by ~3 cm (docs/history.md, "PD gains"). Below 0.27 m the knees are near the
    ground; above 0.34 m the feet would have to be off it.
    """
    payloads = [0.0, 12.0, 20.0]
    sim = _standing_sim(robot, payloads)
    target = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32).expand(len(payloads), -1)
    steps = round(2.0 / (sim.dt * sim.decimation))
    for _ in range(steps):
        sim.step(target)
        assert (sim.trunk_force == 0).all() and (sim.leg_force == 0).all()
    z = sim.qpos[:, 2]
    assert ((z > 0.27) & (z < 0.34)).all(), z
    print(f"{robot.name}: trunk height at {payloads} kg: {z.tolist()}")
    assert (z[0] > z[1]) and (z[1] > z[2])  # heavier sits lower
    # Upright: the trunk's z axis within ~10° of vertical.
    x, y = sim.qpos[:, 4], sim.qpos[:, 5]
    assert (1 - 2 * (x**2 + y**2) > np.cos(np.radians(10))).all()
    # The feet carry the whole weight and stay put: the trunk only rocks over them (the pitch
    # mode of a loaded PD stance decays over seconds), it does not slide or walk away.
    np.testing.assert_allclose(sim.foot_force.sum(1), sim.total_mass * 9.81, rtol=0.1)
    assert sim.qpos[:, :2].norm(dim=1).max() < 0.1


def test_zero_kg_payload_is_clean(robot):
    sim = _standing_sim(robot, [0.0])
    target = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32)[None]
    for _ in range(10):
        sim.step(target)
    assert torch.isfinite(sim.qpos).all() and torch.isfinite(sim.power).all()
    assert sim.models[0].body_mass[robot.payload_body_id] == 0.0


def test_total_mass_includes_the_payload(robot):
    payloads = [0.0, 7.5, 20.0]
    sim = _standing_sim(robot, payloads)
    for i, mp in enumerate(payloads):
        m = sim.models[i].__copy__()
        d = mujoco.MjData(m)
        mujoco.mj_setConst(m, d)
        assert m.body_subtreemass[robot.trunk_body_id] == pytest.approx(robot.robot_mass + mp)
        assert float(sim.total_mass[i]) == pytest.approx(m.body_subtreemass[robot.trunk_body_id], rel=1e-6)


RENDER_CHECK = """
import mujoco, numpy as np
from omegaconf import OmegaConf
from ahc.envs.robots import build_robot
from ahc.envs.config import MujocoCfg
from ahc.config import compose
robot, sim = compose(["robot={robot}"], check=False).robot, OmegaConf.structured(MujocoCfg)
r = build_robot(robot, sim)
d = mujoco.MjData(r.model)
d.qpos[:] = r.default_qpos
mujoco.mj_forward(r.model, d)
cam = mujoco.MjvCamera()
cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = d.qpos[:3], 1.2, 135.0, -20.0
opt = mujoco.MjvOption()
opt.geomgroup[:] = 1  # collision geoms (group 3) are the only geometry
try:
    ren = mujoco.Renderer(r.model, 240, 320)
except Exception as exc:  # no offscreen GL: the only failure that is a skip
    print(exc)
    raise SystemExit(3)
with ren:
    ren.update_scene(d, cam, scene_option=opt)
    img = ren.render().astype(int)
orange = (img[..., 0] > 180) & (img[..., 1] > 70) & (img[..., 1] < 170) & (img[..., 2] < 80)
dark = img.sum(-1) < 200  # the grey/black robot against the blue-grey floor
print(orange.mean(), dark.mean())
"""


@pytest.mark.parametrize("name", ROBOTS)
def test_renders_offscreen_with_the_payload_in_view(name):
    """One offscreen frame (EGL) shows the payload box and the robot; skipped where no GL works."""
    import subprocess
    import sys

    if robot_config(name).model.source == "menagerie":
        require_menagerie()
    code = RENDER_CHECK.replace("{robot}", name)
    env = {**os.environ, "MUJOCO_GL": "egl"}
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    if run.returncode == 3:
        pytest.skip(f"no offscreen GL here: {run.stdout.strip().splitlines()[-1:]}")
    assert run.returncode == 0, run.stderr.strip().splitlines()[-1:]
    orange, dark = map(float, run.stdout.split()[-2:])
    assert orange > 0.002 and dark > 0.002, (orange, dark)  # a few hundred pixels each
