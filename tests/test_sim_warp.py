"""The MuJoCo Warp backend on Warp's CPU device (how CI runs it): parity with sim=mujoco, the
mass-derived constants, per-world parameters, masks, NaN isolation, graph replay, capacity
overflows, checkpoints, and the task on top.

The first Warp step of a process compiles MuJoCo Warp's kernels: ~65 s on a 2-core machine
with an empty ~/.cache/warp, then a few seconds; every test here shares one set of kernels
(one solver configuration), so the module pays that once.
"""

import copy
import logging

import mujoco
import numpy as np
import pytest
import torch
from menagerie import require_menagerie
from omegaconf import OmegaConf
from sim_helpers import random_params, robot_config

mujoco_warp = pytest.importorskip("mujoco_warp")

from ahc.config import compose, validate_groups  # noqa: E402
from ahc.curriculum.factory import build_curricula  # noqa: E402
from ahc.envs.config import MujocoCfg, SimCfg, WarpCfg  # noqa: E402
from ahc.envs.robots import box_inertia, build_robot  # noqa: E402
from ahc.envs.sim import make_simulator  # noqa: E402
from ahc.envs.sim.base import SimParams  # noqa: E402
from ahc.envs.sim.mujoco_cpu import MujocoCpuSim  # noqa: E402
from ahc.envs.sim.payload_inertia import PayloadInertia  # noqa: E402
from ahc.envs.sim.warp_gpu import BATCHED_FIELDS, SimulationError, WarpSim  # noqa: E402
from ahc.envs.task import VelocityTask  # noqa: E402
from ahc.errors import ConfigError  # noqa: E402

N = 3
# The physics keys both backends read (SimCfg's), made identical for the parity test.
PHYSICS_KEYS = ("dt", "decimation", "integrator", "solver", "iterations", "ls_iterations", "tolerance",
                "cone", "impratio", "contact")  # fmt: skip
# Parity needs both solvers converged: the CPU's rollout restarts Newton from zero every control
# step, and at 20 iterations it is still off in the touch-down (1.6 cm from its own 50-iteration
# run after 0.2 s); Warp at 20 matches 50 bit for bit. At 50 both are converged, so what differs
# is float32 vs float64 (Warp's tolerance floor, 1e-6, is used by both).
PARITY_ITERATIONS = 50
# Worst differences measured over the 1 s below (3 envs, 0/8/16 kg): qpos 1.4e-4, qvel 5.2e-3,
# foot force 0.023 N (of ~120 N), power 0.019 W (of ~120 W), torque 6e-3 N·m, foot position
# 3e-5 m. Tolerances keep ~10× margin for other float orderings; a model mismatch is far above
# them: leaving body_invweight0 at its payload-free value (no mj_setConst) gives 2e-2 in qpos and
# 106 N in foot force.
PARITY_ATOL = {
    "qpos": 2e-3, "qvel": 5e-2, "foot_pos": 5e-4, "foot_vel": 5e-2, "foot_force": 0.5, "trunk_force": 0.5,
    "leg_force": 0.5, "torque": 0.1, "power": 0.5,
}  # fmt: skip
OUTPUTS = tuple(PARITY_ATOL)


def warp_sim_cfg(**overrides):
    return OmegaConf.merge(OmegaConf.structured(WarpCfg(device="cpu")), overrides)


def load_cfg(robot: str = "go2", **overrides):
    robot_cfg = robot_config(robot)
    return OmegaConf.create({"robot": robot_cfg, "sim": warp_sim_cfg(**overrides)})


@pytest.fixture(scope="module")
def cfg():
    # One solver configuration for every Warp test (one kernel compilation): the parity one.
    return load_cfg(iterations=PARITY_ITERATIONS, ls_iterations=PARITY_ITERATIONS)


@pytest.fixture(scope="module")
def robot(cfg):
    return build_robot(cfg.robot, cfg.sim)


def targets(robot, steps: int, n: int = N, seed: int = 0, amp: float = 0.3, hz: float = 1.5):
    """A sinusoidal joint-target pattern around the default pose, phase-shifted per env and joint."""
    g = torch.Generator().manual_seed(seed)
    q0 = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32)
    phase = torch.rand(n, 12, generator=g) * 2 * torch.pi
    dt = 0.02
    return [q0 + amp * torch.sin(phase + 2 * torch.pi * hz * k * dt) for k in range(steps)]


def make_sim(robot, cfg, n: int = N, seed: int = 1, **overrides) -> WarpSim:
    sim_cfg = OmegaConf.merge(cfg.sim, overrides) if overrides else cfg.sim
    sim = WarpSim(robot, sim_cfg, n, "cpu")
    sim.set_params(torch.arange(n), random_params(n, seed))
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32).expand(n, -1)
    sim.reset(torch.arange(n), qpos, torch.zeros(n, robot.nv))
    return sim


def cpu_twin(cfg, n: int = N) -> MujocoCpuSim:
    """The CPU backend on the same model: sim=mujoco with the Warp config's physics keys."""
    sim_cfg = OmegaConf.merge(OmegaConf.structured(MujocoCfg), {k: cfg.sim[k] for k in PHYSICS_KEYS})
    return MujocoCpuSim(build_robot(cfg.robot, sim_cfg), sim_cfg, n, "cpu")


def outputs(sim) -> dict[str, torch.Tensor]:
    return {name: getattr(sim, name).clone() for name in OUTPUTS}


def model_fields(sim: WarpSim) -> dict[str, torch.Tensor]:
    return {f: sim._m[f].clone() for f in BATCHED_FIELDS}


# ----------------------------------------------------------------------------- without kernels


@pytest.mark.parametrize(
    ("robot_name", "compiled"), [("go2", False), ("go2_menagerie", False), ("go2", True)]
)
def test_mass_derived_constants_match_mj_setconst(robot_name, compiled):
    """body_invweight0 / dof_invweight0 / body_subtreemass of any payload, as mj_setConst gives;
    ``compiled``: through sim.compile's fused kernels (~20 s of compile on a CPU core)."""
    if robot_name == "go2_menagerie":
        require_menagerie()
    c = load_cfg(robot_name)
    robot = build_robot(c.robot, c.sim)
    inertia = PayloadInertia(robot, torch.device("cpu"))
    if compiled:
        inertia = torch.compile(inertia.__call__)
    rng = np.random.default_rng(0)
    mass, com = rng.uniform(0.0, 25.0, 4), rng.uniform(-0.05, 0.05, (4, 3))
    got = inertia(torch.from_numpy(mass), torch.from_numpy(com))
    pid = robot.payload_body_id
    for i in range(4):
        m = copy.copy(robot.model)
        m.body_mass[pid] = mass[i]
        m.body_inertia[pid] = box_inertia(mass[i], robot.payload_half_size)
        m.body_ipos[pid] += com[i]
        mujoco.mj_setConst(m, mujoco.MjData(m))
        for key in ("body_invweight0", "dof_invweight0", "body_subtreemass"):
            np.testing.assert_allclose(
                got[key][i].numpy(), getattr(m, key), rtol=1e-9, atol=1e-12, err_msg=key
            )
        np.testing.assert_allclose(got["inertia"][i].numpy(), m.body_inertia[pid], rtol=1e-12)


def test_compiled_set_params_and_reset_match_the_eager_ones(cfg, robot):
    """sim.compile: the masked parameter writes (mass-derived constants included) and the masked
    state reset through torch.compile's fused kernels, as the eager ones write them, to rounding."""
    sims = {c: WarpSim(robot, OmegaConf.merge(cfg.sim, {"compile": c, "graph": False}), N, "cpu")
            for c in (True, False)}  # fmt: skip
    before = model_fields(sims[False])
    g = torch.Generator().manual_seed(0)
    for k, mask in enumerate((torch.tensor([False, True, True]), torch.tensor([True, False, False]))):
        params = random_params(N, seed=10 + k)
        qpos = sims[False].qpos.clone() + 0.01 * torch.rand(N, robot.nq, generator=g)
        qvel = 0.1 * torch.randn(N, robot.nv, generator=g)
        for sim in sims.values():
            sim.set_params(mask, params)
            sim.reset(mask, qpos, qvel)
    fused, eager = sims[True], sims[False]
    for f in BATCHED_FIELDS:
        torch.testing.assert_close(
            model_fields(fused)[f], model_fields(eager)[f], rtol=1e-6, atol=1e-7, msg=f
        )
        assert not torch.equal(model_fields(eager)[f], before[f]), f  # the writes happened
    for name in ("qpos", "qvel", "total_mass"):
        torch.testing.assert_close(getattr(fused, name), getattr(eager, name), rtol=1e-6, atol=1e-7, msg=name)
    assert torch.equal(fused._stale_t, eager._stale_t) and fused._maybe_stale and eager._maybe_stale


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("sim.device", "gpu", "sim.device"),
        ("sim.nconmax", 0, "sim.nconmax"),
        ("sim.njmax", -4, "sim.njmax"),
        ("sim.overflow_check_every", -1, "sim.overflow_check_every"),
        ("sim.on_overflow", "ignore", "sim.on_overflow"),
        ("sim.graph", "maybe", "sim.graph"),
        ("sim.compile", "fast", "sim.compile"),
        ("sim.deterministic", 0.5, "sim.deterministic"),
        ("sim.cone", "round", "sim.cone"),
    ],
)
def test_warp_settings_reject_bad_values_in_one_line(key, value, fragment):
    with pytest.raises(ConfigError) as info:
        compose(["sim=warp", f"{key}={value}"])
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_shipped_warp_config_validates_and_composes():
    c = OmegaConf.create({"robot": robot_config("go2"),
                          "sim": OmegaConf.structured(WarpCfg)})  # fmt: skip
    validate_groups(c)
    composed = compose(["sim=warp"])
    assert composed.sim.name == "warp" and composed.sim.device == "cuda"
    assert set(PHYSICS_KEYS) <= set(OmegaConf.structured(SimCfg)), "the physics keys are both backends'"


def test_device_mismatch_is_a_config_error(cfg, robot):
    with pytest.raises(ConfigError, match="same device"):
        WarpSim(robot, cfg.sim, 2, "meta")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="CUDA is not available"):
            WarpSim(robot, OmegaConf.merge(cfg.sim, {"device": "cuda"}), 2, "cpu")


# ----------------------------------------------------------------------------- physics


@pytest.mark.slow
def test_parity_with_mujoco_cpu_over_one_second(cfg, robot):
    """Same model, start, parameters and targets: sim=warp tracks sim=mujoco within PARITY_ATOL.

    3 envs (0 / 8 / 16 kg, CoM offsets, different friction, damping, gains, motor strengths):
    0.2 s of touch-down and standing, then 0.8 s of ±0.2 rad sinusoidal targets.
    """
    cpu = cpu_twin(cfg)
    warp = WarpSim(robot, cfg.sim, N, "cpu")
    p = SimParams(
        payload_mass=torch.tensor([0.0, 8.0, 16.0]),
        payload_com=torch.tensor([[0.0, 0.0, 0.0], [0.03, -0.02, 0.01], [-0.04, 0.03, -0.01]]),
        friction=torch.tensor([1.0, 0.6, 1.3]),
        contact_damping=torch.tensor([1.0, 0.7, 0.9]),
        kp_factor=torch.tensor([1.0, 0.95, 1.05]),
        kd_factor=torch.tensor([1.0, 1.1, 0.9]),
        motor_strength=1.0 + 0.05 * torch.randn(N, 12, generator=torch.Generator().manual_seed(0)),
    )
    everyone = torch.ones(N, dtype=torch.bool)
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32).expand(N, -1)
    for s in (cpu, warp):
        s.set_params(everyone, p)
        s.reset(everyone, qpos, torch.zeros(N, robot.nv))
    assert torch.equal(warp.total_mass, cpu.total_mass)
    stand = [torch.as_tensor(robot.default_joint_pos, dtype=torch.float32).expand(N, 12)] * 10
    worst = dict.fromkeys(OUTPUTS, 0.0)
    for q in stand + targets(robot, 40, amp=0.2):
        cpu.step(q)
        warp.step(q)
        for name in OUTPUTS:
            a, b = getattr(warp, name), getattr(cpu, name)
            assert a.dtype == torch.float32 and a.shape == b.shape, name
            worst[name] = max(worst[name], float((a - b).abs().max()))
    assert all(worst[k] <= PARITY_ATOL[k] for k in OUTPUTS), worst
    assert float(cpu.power.max()) > 1.0 and float(cpu.foot_force.max()) > 50.0  # a non-trivial motion


def test_reset_sensors_match_mujoco_forward(cfg, robot):
    """After a masked reset, the reset env's sensor outputs are MuJoCo's at the new state (held by
    the last targets, like the CPU backend's); the other envs' outputs are untouched."""
    params = random_params(N, seed=4)
    warp = make_sim(robot, cfg)
    warp.set_params(torch.arange(N), params)
    cpu = cpu_twin(cfg)
    cpu.set_params(torch.arange(N), params)
    qs = targets(robot, 6)
    for q in qs:
        warp.step(q)
        cpu.step(q)
    before = outputs(warp)
    # Env 1 back to a standing state whose feet press into the floor: non-zero touch forces.
    qpos = warp.qpos.clone()
    qpos[1] = torch.as_tensor(robot.default_qpos, dtype=torch.float32)
    qpos[1, 2] = 0.325
    qvel = torch.zeros_like(warp.qvel)
    mask = torch.tensor([False, True, False])
    warp.reset(mask, qpos, qvel)
    cpu.reset(torch.tensor([1]), qpos[1:2], qvel[1:2])
    after = outputs(warp)
    for name in OUTPUTS:
        assert torch.equal(after[name][[0, 2]], before[name][[0, 2]]), name
        torch.testing.assert_close(after[name][1], getattr(cpu, name)[1], atol=1e-3, rtol=1e-4, msg=name)
    assert float(after["foot_force"][1].sum()) > 50.0  # the feet carry the robot
    assert torch.equal(warp.qpos[1], qpos[1]) and torch.equal(warp.qvel[1], qvel[1])


def test_set_params_changes_only_that_world(cfg, robot):
    sim = make_sim(robot, cfg)
    before = model_fields(sim)
    p = random_params(1, seed=7)
    sim.set_params(torch.tensor([2]), p)
    after = model_fields(sim)
    for f in BATCHED_FIELDS:
        assert torch.equal(after[f][:2], before[f][:2]), f
        assert not torch.equal(after[f][2], before[f][2]), f  # every batched field follows the payload
    m, pid = sim._m, robot.payload_body_id
    assert float(m["body_mass"][2, pid]) == pytest.approx(float(p.payload_mass[0]))
    torch.testing.assert_close(m["body_ipos"][2, pid], p.payload_com[0] + torch.as_tensor(
        robot.model.body_ipos[pid], dtype=torch.float32))  # fmt: skip
    feet = list(robot.foot_geom_ids) + [robot.floor_geom_id]
    assert torch.allclose(m["geom_friction"][2, feet, 0], p.friction[0].expand(5))
    assert torch.allclose(m["geom_solref"][2, list(robot.robot_geom_ids), 1], p.contact_damping[0])
    kp = robot.kp * p.kp_factor[0] * p.motor_strength[0]
    torch.testing.assert_close(m["actuator_gainprm"][2, :, 0], kp)
    torch.testing.assert_close(m["actuator_biasprm"][2, :, 1], -kp)
    assert float(sim.total_mass[2]) == pytest.approx(robot.robot_mass + float(p.payload_mass[0]), rel=1e-6)
    assert float(sim.params.payload_mass[2]) == pytest.approx(float(p.payload_mass[0]))


def test_masks_and_indices_agree(cfg, robot):
    """The task passes bool masks with N-row tensors; indices with k rows do the same."""
    a, b = make_sim(robot, cfg), make_sim(robot, cfg)
    full = random_params(N, seed=3)
    mask = torch.tensor([False, True, True])
    a.set_params(mask, full)
    b.set_params(mask.nonzero().flatten(), full.index(mask))
    assert all(torch.equal(a._m[f], b._m[f]) for f in BATCHED_FIELDS)
    qpos = a.qpos.clone()
    qpos[:, 2] += 0.02
    qvel = torch.randn(N, robot.nv, generator=torch.Generator().manual_seed(0)) * 0.1
    a.reset(mask, qpos, qvel)
    b.reset(torch.tensor([1, 2]), qpos[mask], qvel[mask])
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.qvel, b.qvel)
    for q in targets(robot, 3):
        a.step(q)
        b.step(q)
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.total_mass, b.total_mass)
    assert torch.equal(a.power, b.power)


@pytest.mark.parametrize("blow_up", ["nan", "huge"])
def test_diverged_world_is_isolated_and_reset_clean(cfg, robot, blow_up):
    """A NaN world stays NaN and touches no other world. A huge joint speed (1e12 rad/s) does not
    turn into NaN in MuJoCo Warp as it does on the CPU: the state stays finite and absurd
    (the task's max-speed test catches it as a blow-up)."""
    ref, sim = make_sim(robot, cfg), make_sim(robot, cfg)
    qs = targets(robot, 12)
    for q in qs[:4]:
        ref.step(q)
        sim.step(q)
    bad = sim.qvel.clone()
    bad[1, 6:] = float("nan") if blow_up == "nan" else 1e12
    sim.reset(torch.tensor([1]), sim.qpos.clone()[1:2], bad[1:2])
    for q in qs[4:8]:
        ref.step(q)
        sim.step(q)
    if blow_up == "nan":
        # All NaN but the quaternion, which MuJoCo Warp's normalisation turns into (0, 0, 0, 1)
        # (and the torques, clamped to the limits; no contact is found).
        assert not torch.isfinite(sim.qvel[1]).any() and not torch.isfinite(sim.qpos[1, :3]).any()
    else:
        assert not torch.isfinite(sim.qvel[1]).all() or float(sim.qvel[1].abs().max()) > 1e6
    others = torch.tensor([0, 2])
    for name in ("qpos", "qvel", *OUTPUTS):
        assert torch.equal(getattr(sim, name)[others], getattr(ref, name)[others]), name
    qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32)[None]
    for s in (ref, sim):
        s.reset(torch.tensor([1]), qpos, torch.zeros(1, robot.nv))
    for name in OUTPUTS:
        assert torch.isfinite(getattr(sim, name)[1]).all(), name
    for q in qs[8:]:
        ref.step(q)
        sim.step(q)
    assert torch.equal(sim.qpos, ref.qpos) and torch.equal(sim.qvel, ref.qvel)
    assert torch.equal(sim.power, ref.power)


def test_graph_replay_matches_plain_launches(cfg, robot):
    graph, plain = make_sim(robot, cfg), make_sim(robot, cfg, graph=False)
    if not graph.use_graph:
        # Warp captures graphs on the CPU with its bundled C++ compiler, which the GPU image's
        # Warp lacks (the CUDA capture is tested in test_rollout.py there).
        pytest.skip("this Warp cannot capture CPU graphs (no CPU compiler)")
    assert not plain.use_graph
    qs = targets(robot, 6)
    for k, q in enumerate(qs):
        graph.step(q)
        plain.step(q)
        if k == 2:
            for s in (graph, plain):
                s.reset(torch.tensor([False, True, False]), s.qpos.clone(), torch.zeros(N, robot.nv))
    for name in ("qpos", "qvel", *OUTPUTS):
        assert torch.equal(getattr(graph, name), getattr(plain, name)), name


def test_deterministic_mode_sorts_and_keeps_the_physics(cfg, robot):
    """sim.deterministic turns on every MuJoCo Warp determinism mode: the contact and constraint
    sorts run (and repeat exactly), and the physics is the same as without them."""
    plain = make_sim(robot, cfg)
    a, b = make_sim(robot, cfg, deterministic=True), make_sim(robot, cfg, deterministic=True)
    assert plain.model.opt.deterministic == 0
    assert a.model.opt.deterministic == int(mujoco_warp.DeterminismType.ALL)
    for q in targets(robot, 25):
        for s in (plain, a, b):
            s.step(q)
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.qvel, b.qvel)
    assert int(a.data.nacon.numpy()[0]) > 0  # feet on the ground: the contact sort had work
    torch.testing.assert_close(a.qpos, plain.qpos, rtol=0, atol=1e-4)


def test_contact_overflow_nans_the_worlds_and_is_reported(cfg, robot, caplog):
    """One contact per world for standing robots (4 feet down): every world loses contacts."""
    sim = make_sim(robot, cfg, nconmax=1, overflow_check_every=0)
    q0 = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32).expand(N, 12)
    for _ in range(10):
        sim.step(q0)
    # Every world has non-finite state (the task's blow-up test; MuJoCo Warp renormalises the
    # NaN quaternion to a finite one).
    assert not (torch.isfinite(sim.qpos).all(1) & torch.isfinite(sim.qvel).all(1)).any()
    with caplog.at_level(logging.WARNING, logger="ahc.sim.warp"):
        report = sim.check()
    assert report["worlds_contact_overflow"] == N
    assert report["peak_broadphase_pairs"] > report["naconmax"] >= report["peak_contacts"]  # nacon is capped
    assert "sim.nconmax" in caplog.text
    assert sim.check()["worlds_contact_overflow"] == 0  # the record was cleared
    raising = make_sim(robot, cfg, nconmax=1, overflow_check_every=5, on_overflow="raise")
    with pytest.raises(SimulationError, match="sim.nconmax"):
        for _ in range(10):
            raising.step(q0)


def test_capacities_hold_for_the_shipped_defaults(cfg, robot):
    sim = make_sim(robot, cfg, overflow_check_every=0)
    for q in targets(robot, 20, amp=0.5, hz=3.0):
        sim.step(q)
    report = sim.check()
    assert report["worlds_contact_overflow"] == 0 and report["worlds_nefc_overflow"] == 0
    assert 0 < report["peak_nefc"] <= report["njmax"] and 0 < report["peak_contacts"] <= report["naconmax"]


def test_state_dict_resumes_bit_for_bit(cfg, robot):
    a = make_sim(robot, cfg)
    qs = targets(robot, 10)
    for q in qs[:5]:
        a.step(q)
    a.reset(torch.tensor([False, False, True]), a.qpos.clone(), torch.zeros(N, robot.nv))
    saved = a.state_dict()
    b = WarpSim(robot, cfg.sim, N, "cpu")
    b.load_state_dict(saved)
    for name in OUTPUTS:
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    for q in qs[5:]:
        a.step(q)
        b.step(q)
    for name in ("qpos", "qvel", *OUTPUTS):
        assert torch.equal(getattr(a, name), getattr(b, name)), name


# ----------------------------------------------------------------------------- the task on top


def test_task_runs_on_warp_and_make_simulator_dispatches():
    n = 4
    over = ["sim=warp", "sim.device=cpu", f"env.num_envs={n}",
            f"sim.iterations={PARITY_ITERATIONS}", f"sim.ls_iterations={PARITY_ITERATIONS}"]  # fmt: skip
    cfg = compose(over)
    sim = make_simulator(cfg, n, "cpu")
    assert isinstance(sim, WarpSim) and sim.qpos.shape == (n, 19) and sim.qpos.dtype == torch.float32
    v, p, g = build_curricula(cfg, num_envs=n, device="cpu")
    task = VelocityTask(cfg, sim, v, p, g, seed=0)
    obs, priv = task.reset()
    gen = torch.Generator().manual_seed(1)
    for _ in range(15):
        r = task.step(0.3 * torch.randn(n, 12, generator=gen))
        assert torch.isfinite(r.obs).all() and torch.isfinite(r.reward).all()
    assert torch.equal(sim.params.payload_mass, task.params.payload_mass)
    assert torch.allclose(sim.total_mass, sim.robot.robot_mass + task.params.payload_mass)


def test_spd_inverse_matches_linalg():
    """The graph-safe 6×6 inverse of the payload constants against LAPACK, well and badly scaled."""
    from ahc.envs.sim.payload_inertia import spd_inverse

    g = torch.Generator().manual_seed(3)
    x = torch.randn(64, 6, 6, generator=g, dtype=torch.float64)
    scale = torch.logspace(-3, 2, 6, dtype=torch.float64)  # inertias ~1e-3 next to masses ~1e2
    a = scale[:, None] * (x @ x.transpose(1, 2) + 0.05 * torch.eye(6, dtype=torch.float64)) * scale
    ref = torch.linalg.inv(a)
    err = (spd_inverse(a) - ref).abs().amax((1, 2)) / ref.abs().amax((1, 2))
    assert err.max() < 1e-9
    with pytest.raises(AssertionError):  # the check has teeth: a perturbed inverse fails it
        bad = spd_inverse(a + 1e-6 * torch.eye(6, dtype=torch.float64))
        assert ((bad - ref).abs().amax((1, 2)) / ref.abs().amax((1, 2))).max() < 1e-9
