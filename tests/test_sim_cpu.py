"""The MuJoCo CPU backend: Eq 13 power from MuJoCo's own data, determinism, NaN isolation,
per-env parameters, masks vs indices, checkpoints, the factory and the validators."""

import mujoco
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from sim_helpers import random_params, robot_config

from ahc.config import validate_groups
from ahc.envs.config import MujocoCfg
from ahc.envs.robots import build_robot
from ahc.envs.sim import make_simulator
from ahc.envs.sim.mujoco_cpu import MujocoCpuSim
from ahc.errors import ConfigError

N = 4


def load_cfg(robot: str = "go2"):
    return OmegaConf.create(
        {
            "robot": robot_config(robot),
            "sim": OmegaConf.structured(MujocoCfg),
        }
    )


@pytest.fixture(scope="module")
def cfg():
    return load_cfg()


@pytest.fixture(scope="module")
def robot(cfg):
    return build_robot(cfg.robot, cfg.sim)


def targets(robot, steps: int, n: int = N, seed: int = 0) -> list[torch.Tensor]:
    """A trotting-like wiggle around the default pose, different per env."""
    g = torch.Generator().manual_seed(seed)
    q0 = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32)
    phase = torch.rand(n, 12, generator=g) * 6.28
    return [q0 + 0.3 * torch.sin(phase + 0.5 * k) for k in range(steps)]


def make_sim(robot, cfg, n: int = N, seed: int = 1) -> MujocoCpuSim:
    sim = MujocoCpuSim(robot, cfg.sim, n)
    sim.set_params(torch.arange(n), random_params(n, seed))
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32).expand(n, -1)
    sim.reset(torch.arange(n), qpos, torch.zeros(n, robot.nv))
    return sim


def test_power_is_eq13_from_mujocos_own_data(robot, cfg):
    """Replay env i with mj_step on its own model: Σ_i max(τ_i q̇_i, 0) per substep, averaged."""
    sim = make_sim(robot, cfg)
    i = 2
    m = sim.models[i]
    d = mujoco.MjData(m)
    state = np.array(sim._state0[i])  # the exact float64 start state
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    for q in targets(robot, 10):
        sim.step(q)
        d.ctrl[:] = q[i].double().numpy()
        d.qacc_warmstart[:] = 0.0  # rollout starts every control step from a zero warmstart
        powers, torques = [], None
        for _ in range(sim.decimation):
            qvel = d.qvel[6:].copy()  # the velocity this substep's forces act at
            mujoco.mj_step(m, d)
            torques = d.qfrc_actuator[6:].copy()
            powers.append(np.maximum(torques * qvel, 0.0).sum())
        assert float(sim.power[i]) == pytest.approx(np.mean(powers), rel=1e-5, abs=1e-6)
        np.testing.assert_allclose(sim.torque[i].numpy(), torques, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(sim.qpos[i].numpy(), d.qpos, rtol=1e-6, atol=1e-6)
    assert float(sim.power[i]) > 0.0  # the wiggle does positive work


def test_same_inputs_same_rollout(robot, cfg):
    a, b = make_sim(robot, cfg), make_sim(robot, cfg)
    for q in targets(robot, 25):
        a.step(q)
        b.step(q)
    for name in ("qpos", "qvel", "power", "foot_pos", "foot_force", "torque"):
        assert torch.equal(getattr(a, name), getattr(b, name)), name


def test_nan_env_is_isolated_and_reset_clean(robot, cfg, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its divergence warnings to ./MUJOCO_LOG.TXT
    ref, sim = make_sim(robot, cfg), make_sim(robot, cfg)
    qs = targets(robot, 12)
    for q in qs[:4]:
        ref.step(q)
        sim.step(q)
    # Blow env 1 up: a joint speed far beyond anything physical.
    bad = sim.qvel.clone()
    bad[1, 6:] = 1e12
    sim.reset(torch.tensor([1]), sim.qpos.clone()[1:2], bad[1:2])
    for q in qs[4:8]:
        ref.step(q)
        sim.step(q)
    assert not torch.isfinite(sim.qpos[1]).all()  # visible to the task, not auto-reset by MuJoCo
    others = torch.tensor([0, 2, 3])
    assert torch.equal(sim.qpos[others], ref.qpos[others]) and torch.equal(
        sim.power[others], ref.power[others]
    )
    # Reset env 1 in both: afterwards it is clean and evolves exactly like the reference.
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32)[None]
    for s in (ref, sim):
        s.reset(torch.tensor([1]), qpos, torch.zeros(1, robot.nv))
    for name in ("qpos", "qvel", "foot_pos", "foot_vel", "foot_force", "trunk_force", "leg_force", "torque"):
        assert torch.isfinite(getattr(sim, name)[1]).all(), name
    for q in qs[8:]:
        ref.step(q)
        sim.step(q)
    assert torch.equal(sim.qpos, ref.qpos) and torch.equal(sim.qvel, ref.qvel)
    assert torch.equal(sim.power, ref.power)


def test_env_stopped_by_a_mujoco_warning_is_flagged(robot, cfg, tmp_path, monkeypatch):
    """rollout stops an env at any MuJoCo warning (here a NaN target); it must not look healthy."""
    monkeypatch.chdir(tmp_path)
    ref, sim = make_sim(robot, cfg), make_sim(robot, cfg)
    q = targets(robot, 1)[0]
    bad = q.clone()
    bad[0, 0] = float("nan")
    ref.step(q)
    sim.step(bad)
    assert not torch.isfinite(sim.qpos[0]).any()
    assert torch.equal(sim.qpos[1:], ref.qpos[1:])


def _fields(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    keys = ("body_mass", "body_ipos", "body_inertia", "geom_friction", "geom_solref", "actuator_gainprm")
    return {k: getattr(m, k).copy() for k in (*keys, "actuator_biasprm")}


def test_set_params_changes_only_that_env(robot, cfg):
    sim = make_sim(robot, cfg)
    before = [_fields(m) for m in sim.models]
    p = random_params(1, seed=7)
    sim.set_params(torch.tensor([2]), p)
    for i, m in enumerate(sim.models):
        after = _fields(m)
        changed = {k for k in after if not np.array_equal(after[k], before[i][k])}
        assert changed == (set(after) if i == 2 else set()), (i, changed)
    m, pid = sim.models[2], robot.payload_body_id
    assert m.body_mass[pid] == pytest.approx(float(p.payload_mass[0]))
    np.testing.assert_allclose(
        m.body_ipos[pid], p.payload_com[0].numpy(), atol=1e-7
    )  # nominal CoM: the box centre
    assert m.geom_friction[robot.floor_geom_id, 0] == pytest.approx(float(p.friction[0]))
    assert (m.geom_friction[robot.foot_geom_ids, 0] == m.geom_friction[robot.floor_geom_id, 0]).all()
    assert m.geom_solref[robot.robot_geom_ids, 1] == pytest.approx(float(p.contact_damping[0]))
    kp = robot.kp * p.kp_factor[0] * p.motor_strength[0]
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], kp.numpy(), rtol=1e-6)
    np.testing.assert_allclose(m.actuator_biasprm[:, 1], -kp.numpy(), rtol=1e-6)
    assert float(sim.total_mass[2]) == pytest.approx(robot.robot_mass + float(p.payload_mass[0]), rel=1e-6)
    assert float(sim.params.payload_mass[2]) == pytest.approx(float(p.payload_mass[0]))


def test_masks_and_indices_agree(robot, cfg):
    """The task passes bool masks with N-row tensors; indices with k rows do the same."""
    a, b = make_sim(robot, cfg), make_sim(robot, cfg)
    full = random_params(N, seed=3)
    mask = torch.tensor([False, True, False, True])
    a.set_params(mask, full)
    b.set_params(mask.nonzero().flatten(), full.index(mask))
    qpos = a.qpos.clone()
    qpos[:, 2] += 0.02
    qvel = torch.randn(N, robot.nv, generator=torch.Generator().manual_seed(0)) * 0.1
    a.reset(mask, qpos, qvel)
    b.reset(torch.tensor([1, 3]), qpos[mask], qvel[mask])
    q = targets(robot, 3)
    for step in q:
        a.step(step)
        b.step(step)
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.total_mass, b.total_mass)


def test_state_dict_resumes_bit_for_bit(robot, cfg):
    a = make_sim(robot, cfg)
    qs = targets(robot, 10)
    for q in qs[:5]:
        a.step(q)
    saved = a.state_dict()
    b = MujocoCpuSim(robot, cfg.sim, N)
    b.load_state_dict(saved)
    for q in qs[5:]:
        a.step(q)
        b.step(q)
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.power, b.power)


def test_make_simulator_dispatches_on_sim_name(cfg):
    sim = make_simulator(cfg, 2, "cpu")
    assert isinstance(sim, MujocoCpuSim) and sim.qpos.shape == (2, 19) and sim.qpos.dtype == torch.float32
    bad = cfg.copy()
    bad.sim.name = "bullet"
    with pytest.raises(ConfigError, match="sim.name"):
        make_simulator(bad, 2, "cpu")


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("sim.dt", 0.0, "sim.dt"),
        ("sim.decimation", 0, "sim.decimation"),
        ("sim.threads", -1, "sim.threads"),
        ("sim.name", "bullet", "sim.name"),
        ("sim.cone", "round", "sim.cone"),
        ("sim.contact.solref", [0.004, 1.0], "time constant"),
        ("robot.torque_limits.calf", 0.0, "robot.torque_limits.calf"),
        ("robot.payload.half_size", [0.1, 0.0, 0.1], "robot.payload.half_size"),
        ("robot.model.source", "web", "robot.model.source"),
        ("robot.pd.kp", -1.0, "robot.pd.kp"),
    ],
)
def test_validators_reject_bad_values_in_one_line(cfg, key, value, fragment):
    bad = cfg.copy()
    OmegaConf.update(bad, key, value)
    with pytest.raises(ConfigError) as info:
        validate_groups(bad)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_validators_accept_the_shipped_configs():
    for robot in ("go2", "go2_menagerie"):
        c = load_cfg(robot)
        validate_groups(c)
