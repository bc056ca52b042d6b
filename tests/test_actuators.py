"""The actuator models (the actuator group, ahc.envs.actuators): the network's torques on both backends
held to the TorchScript file evaluated directly on the same state histories, dc_motor's
torque-speed envelope on scripted joint speeds, the file checks, and the first study's ideal PD
unchanged.

The network tests need Walk-These-Ways' Go1 network beside the checkout
(../shared/actuator_nets/unitree_go1.pt, as in CI); without it they skip, saying so.
"""

import pathlib

import numpy as np
import pytest
import torch
from cli_helpers import run_ahc

from ahc.config import compose
from ahc.envs.actuator_network import load_network
from ahc.envs.actuators import envelope
from ahc.envs.sim import make_simulator
from ahc.envs.sim.base import SimParams
from ahc.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[1]
NET = ROOT.parent / "shared" / "actuator_nets" / "unitree_go1.pt"
needs_net = pytest.mark.skipif(
    not NET.is_file(), reason=f"no actuator network at {NET} (test data beside the checkout)"
)
N = 4
# sim=mujoco; sim=warp on Warp's CPU device (CI); sim=warp on CUDA (the GPU machine).
BACKENDS = ["mujoco", "warp", "warp_cuda"]


def _cfg(actuator: str, backend: str, *extra: str):
    sim = "mujoco" if backend == "mujoco" else "warp"
    ov = [f"actuator={actuator}", f"sim={sim}", "sim.decimation=1", *extra]
    if actuator == "network":
        ov.append(f"actuator.path={NET}")
    if backend.endswith("_fused"):  # the network's physics step as one Warp kernel
        backend = backend.removesuffix("_fused")
        ov.append("actuator.fused=true")
    if sim == "warp":
        pytest.importorskip("mujoco_warp")
        if backend == "warp_cuda" and not torch.cuda.is_available():
            pytest.skip("no CUDA")
        dev = "cuda" if backend == "warp_cuda" else "cpu"
        ov += [f"sim.device={dev}", f"device={dev}"]
    return compose(ov)


def _device(backend: str) -> str:
    return "cuda" if backend.startswith("warp_cuda") else "cpu"


def _params(n: int, gen: torch.Generator, offset: float) -> SimParams:
    u = lambda lo, hi, *s: lo + (hi - lo) * torch.rand(*s, generator=gen)  # noqa: E731
    return SimParams(
        payload_mass=u(0.0, 10.0, n),
        payload_com=torch.zeros(n, 3),
        friction=torch.full((n,), 1.0),
        contact_damping=torch.full((n,), 1.0),
        kp_factor=u(0.9, 1.1, n),
        kd_factor=u(0.9, 1.1, n),
        motor_strength=u(0.9, 1.1, n, 12),
        motor_offset=u(-offset, offset, n, 12),
    )


@needs_net
@pytest.mark.parametrize("backend", [*BACKENDS, "warp_fused", "warp_cuda_fused"])
def test_network_torques_match_the_torchscript_file_on_the_same_histories(backend):
    """One physics step per control step: after each, the applied torque must be the file's own
    output for (q − q*_lagged − o) now and the two steps before, q̇ likewise, × strength, clipped."""
    lag = 3
    cfg = _cfg("network", backend, f"actuator.lag_steps={lag}")
    sim = make_simulator(cfg, N, _device(backend))
    gen = torch.Generator().manual_seed(0)
    everyone = torch.ones(N, dtype=torch.bool)
    params = _params(N, gen, 0.02)
    sim.set_params(everyone.to(sim.device), params.to(sim.device))
    q0 = torch.as_tensor(sim.robot.default_qpos, dtype=torch.float32).repeat(N, 1)
    q0[:, 7:] += 0.05 * torch.randn(N, 12, generator=gen)
    sim.reset(everyone.to(sim.device), q0.to(sim.device), torch.zeros(N, sim.robot.nv, device=sim.device))
    net = torch.jit.load(str(NET), map_location="cpu")
    default = torch.as_tensor(sim.robot.default_joint_pos, dtype=torch.float32)
    limits = torch.as_tensor(sim.robot.torque_limits, dtype=torch.float32)
    offset, strength = params.motor_offset, params.motor_strength

    # The reset holds the joints: lagged targets at the default pose, histories at the reset state.
    targets = [default.expand(N, 12)] * lag
    errs = [sim.qpos[:, 7:].cpu() - default - offset] * 2
    vels = [sim.qvel[:, 6:].cpu().clone()] * 2
    worst = 0.0
    for t in range(40):
        q, qd = sim.qpos[:, 7:].cpu().clone(), sim.qvel[:, 6:].cpu().clone()
        target = default + 0.3 * torch.randn(N, 12, generator=gen)
        targets.append(target)
        err = q - targets[-1 - lag] - offset
        errs.insert(0, err)
        vels.insert(0, qd)
        x = torch.stack([errs[0], errs[1], errs[2], vels[0], vels[1], vels[2]], dim=-1)
        with torch.no_grad():
            want = (net(x.reshape(-1, 6)).reshape(N, 12) * strength).clamp(-limits, limits)
        sim.step(target.to(sim.device))
        got = sim.torque.cpu()
        worst = max(worst, float((got - want).abs().max()))
        assert torch.allclose(got, want, atol=2e-3, rtol=1e-4), (t, (got - want).abs().max())
    assert worst < 2e-3
    assert sim.torque.abs().max() > 1.0  # the targets moved the joints: not a trivially zero check


def _deep_network(path: pathlib.Path) -> pathlib.Path:
    """A network unlike WTW's: four dense layers of uneven widths and tanh (every kernel slot)."""
    torch.manual_seed(5)
    layers = [torch.nn.Linear(6, 16), torch.nn.Tanh(), torch.nn.Linear(16, 24), torch.nn.Tanh(),
              torch.nn.Linear(24, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1)]  # fmt: skip
    for layer in layers[::2]:  # weights large enough for tanh to saturate
        torch.nn.init.normal_(layer.weight, std=1.0)
    torch.jit.script(torch.nn.Sequential(*layers)).save(path)
    return path


@needs_net
@pytest.mark.parametrize("device", ["cpu", "cuda"])
@pytest.mark.parametrize("net", ["wtw", "deep"])
def test_fused_network_kernel_matches_the_layered_kernels_on_random_states(device, net, tmp_path):
    """actuator.fused: one kernel a physics step against the layered kernels on random lag
    buffers, histories, joint states, offsets and strengths (6,144 joints × 4 steps, some clipped).
    The lag buffer and histories are copies and one subtraction: equal. The torques sum the same
    terms in the same order, so they differ at most by where the compiler fuses a multiply-add (one
    float32 rounding, ~6e-8 relative, per term of 32-term sums over three layers): rtol 1e-5, and
    atol 1e-4 N·m for outputs that cancel to near 0."""
    import dataclasses
    import types

    pytest.importorskip("mujoco_warp")
    import warp as wp

    from ahc.envs.actuators import build_actuator
    from ahc.envs.robots import build_robot
    from ahc.envs.sim.warp_actuator import WarpActuator

    if device == "cuda" and not torch.cuda.is_available():
        pytest.skip("no CUDA")
    path = NET if net == "wtw" else _deep_network(tmp_path / "deep.pt")
    cfg = compose(["actuator=network", f"actuator.path={path}", "sim=warp", f"sim.device={device}"])
    robot = build_robot(cfg.robot, cfg.sim)
    layered = build_actuator(cfg.actuator, robot)
    n, gen = 512, torch.Generator().manual_seed(2)
    u = lambda lo, hi, *s: (lo + (hi - lo) * torch.rand(*s, generator=gen)).to(device)  # noqa: E731
    params = _params(n, gen, 0.02).to(device)
    wp.init()
    with wp.ScopedDevice(device):
        a = WarpActuator(layered, n, robot.default_joint_pos, torch.device(device), params)
        b = WarpActuator(dataclasses.replace(layered, fused=True), n, robot.default_joint_pos,
                         torch.device(device), params)  # fmt: skip
        assert b._fused is not None and not b.layers and a._fused is None
        for key, scale in (("lag_t", 1.5), ("err_t", 2.0), ("vel_t", 30.0)):
            state = u(-scale, scale, *getattr(a, key).shape)
            getattr(a, key).copy_(state)
            getattr(b, key).copy_(state)
        clipped = 0.0
        for _ in range(4):
            qpos, qvel = u(-2.0, 2.0, n, robot.nq).contiguous(), u(-30.0, 30.0, n, robot.nv).contiguous()
            target = u(-1.5, 1.5, n, 12)
            a.target_t.copy_(target)
            b.target_t.copy_(target)
            ctrl = []
            for law in (a, b):
                d = types.SimpleNamespace(qpos=wp.from_torch(qpos), qvel=wp.from_torch(qvel),
                                          ctrl=wp.zeros((n, 12), dtype=wp.float32))  # fmt: skip
                law.launch(d)
                ctrl.append(wp.to_torch(d.ctrl).cpu())
            for key in ("lag_t", "err_t", "vel_t"):
                assert torch.equal(getattr(a, key), getattr(b, key)), key
            torch.testing.assert_close(ctrl[1], ctrl[0], rtol=1e-5, atol=1e-4)
            limits = torch.as_tensor(robot.torque_limits, dtype=torch.float32)
            clipped = max(clipped, float((ctrl[0].abs() >= limits).float().mean()))
            assert ctrl[0].std() > 1.0  # torques of every size, not a trivially equal zero
    assert 0.0 < clipped < 0.5 if net == "wtw" else clipped == 0.0  # the deep one peaks near 1 N·m


@pytest.mark.parametrize("backend", BACKENDS)
def test_dc_motor_torque_follows_the_envelope_at_scripted_joint_speeds(backend):
    """Targets far above and below every joint saturate the PD law: the applied torque must be
    the envelope's bound at the joint speed the step started from, for speeds across ±2 q̇_max."""
    cfg = _cfg("dc_motor", backend, "actuator.lag_steps=0", "actuator.motor_offset=[0,0]")
    ratios = torch.tensor([-2.0, -1.0, -0.5, 0.0, 0.5, 0.9, 1.0, 1.5, 2.5])
    n = ratios.numel()
    sim = make_simulator(cfg, n, _device(backend))
    dev = sim.device
    vmax = torch.as_tensor(sim.robot.joint_vel_limits, dtype=torch.float32)
    limits = torch.as_tensor(sim.robot.torque_limits, dtype=torch.float32)
    everyone = torch.ones(n, dtype=torch.bool)
    default = torch.as_tensor(sim.robot.default_joint_pos, dtype=torch.float32)
    qpos = torch.as_tensor(sim.robot.default_qpos, dtype=torch.float32).repeat(n, 1)
    for sign in (1.0, -1.0):
        qvel = torch.zeros(n, sim.robot.nv)
        qvel[:, 6:] = ratios[:, None] * vmax
        sim.reset(everyone.to(dev), qpos.to(dev), qvel.to(dev))
        sim.step((default + sign * 10.0).expand(n, 12).to(dev))  # kp 20 asks 200 N·m, past every bound
        lo, hi = envelope(qvel[:, 6:], limits, vmax)
        want = hi if sign > 0 else lo
        assert torch.allclose(sim.torque.cpu(), want, atol=1e-3), (sign, sim.torque.cpu() - want)
    # The envelope itself: full torque at rest, none forward at the no-load speed, braking past it.
    lo, hi = envelope(torch.tensor([0.0, 1.0, 2.0]) * 15.7, torch.tensor(45.43), torch.tensor(15.7))
    assert hi.tolist() == pytest.approx([45.43, 0.0, -45.43])
    assert lo.tolist() == pytest.approx([-45.43, -45.43, -45.43])
    lo, hi = sim.torque_bounds(qvel[:, 6:].to(dev))
    assert torch.allclose(hi.cpu(), envelope(qvel[:, 6:], limits, vmax)[1])


def test_ideal_pd_is_still_mujocos_servo_with_the_first_studys_gains():
    """The default actuator leaves the first study's physics alone: position servos, kp 80, kd 1."""
    cfg = compose(["sim.decimation=1"])
    assert cfg.actuator.name == "ideal_pd"
    sim = make_simulator(cfg, 2, "cpu")
    m = sim.models[0]
    assert np.allclose(m.actuator_gainprm[:, 0], 80.0) and np.allclose(m.actuator_biasprm[:, 2], -1.0)
    target = torch.as_tensor(sim.robot.default_joint_pos, dtype=torch.float32).repeat(2, 1) + 0.1
    q, qd = sim.qpos[:, 7:].clone(), sim.qvel[:, 6:].clone()
    sim.step(target)
    want = (80.0 * (target - q) - 1.0 * qd).clamp(-torch.as_tensor(sim.robot.torque_limits, dtype=torch.float32),
                                                  torch.as_tensor(sim.robot.torque_limits, dtype=torch.float32))  # fmt: skip
    assert torch.allclose(sim.torque, want, atol=1e-4)


@needs_net
def test_network_checkpoint_round_trip_continues_the_same_torques():
    """The lag buffer and histories are simulator state: a reload continues exactly."""
    cfg = _cfg("network", "mujoco")
    a, b = make_simulator(cfg, N, "cpu"), make_simulator(cfg, N, "cpu")
    gen = torch.Generator().manual_seed(1)
    default = torch.as_tensor(a.robot.default_joint_pos, dtype=torch.float32)
    for _ in range(5):
        a.step(default + 0.2 * torch.randn(N, 12, generator=gen))
    b.load_state_dict(a.state_dict())
    for _ in range(5):
        target = default + 0.2 * torch.randn(N, 12, generator=gen)
        a.step(target)
        b.step(target)
        assert torch.equal(a.torque, b.torque) and torch.equal(a.qpos, b.qpos)
    with pytest.raises(ValueError, match="actuator"):
        make_simulator(_cfg("network", "mujoco", "actuator.lag_steps=2"), N, "cpu").load_state_dict(
            a.state_dict()
        )


def test_malformed_network_files_are_one_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_network(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torchscript archive")
    with pytest.raises(ConfigError, match="not a TorchScript file"):
        load_network(junk)
    wrong = tmp_path / "wrong.pt"
    torch.jit.script(torch.nn.Sequential(torch.nn.Linear(5, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))).save(
        wrong
    )
    with pytest.raises(ConfigError, match="expected 6 inputs"):
        load_network(wrong)
    odd = tmp_path / "odd.pt"
    torch.jit.script(torch.nn.Sequential(torch.nn.Linear(6, 8), torch.nn.GELU(), torch.nn.Linear(8, 1))).save(
        odd
    )
    with pytest.raises(ConfigError, match="unsupported layer"):
        load_network(odd)
    good = tmp_path / "good.pt"
    torch.jit.script(torch.nn.Sequential(torch.nn.Linear(6, 8), torch.nn.ELU(), torch.nn.Linear(8, 1))).save(
        good
    )
    assert load_network(good).activation == "elu"


def test_fused_network_refuses_more_layers_than_its_kernel_takes(tmp_path):
    """The fused kernel has MAX_FUSED_LAYERS weight slots: a deeper file is one ConfigError when
    composed with actuator.fused=true, and still runs on the layered kernels."""
    from ahc.envs.actuator_network import MAX_FUSED_LAYERS

    deep = tmp_path / "deep.pt"
    layers = [torch.nn.Linear(6, 8)]
    for _ in range(MAX_FUSED_LAYERS - 1):
        layers += [torch.nn.Tanh(), torch.nn.Linear(8, 8)]
    torch.jit.script(torch.nn.Sequential(*layers, torch.nn.Tanh(), torch.nn.Linear(8, 1))).save(deep)
    with pytest.raises(ConfigError, match=f"fused=true takes at most {MAX_FUSED_LAYERS} dense layers"):
        compose(["actuator=network", f"actuator.path={deep}", "actuator.fused=true"])
    assert compose(["actuator=network", f"actuator.path={deep}"]).actuator.fused is False


def test_network_without_a_file_is_refused_before_any_run_folder(tmp_path):
    r = run_ahc("train", "actuator=network", f"run_root={tmp_path / 'runs'}", cwd=tmp_path, check=False)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("error: actuator=network needs actuator.path")
    assert not (tmp_path / "runs").exists()


def test_torque_budget_knee_torque_is_the_weight_times_its_lever():
    """benchmarks/torque_budget.py's Jᵀ F, checked by hand: half the weight on a stance foot times
    the horizontal distance from the knee axis to the foot."""
    import mujoco
    from bench_helpers import load_benchmark

    budget = load_benchmark("torque_budget")
    cfg = compose([])
    from ahc.envs.robots import build_robot

    robot = build_robot(cfg.robot, cfg.sim)
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.default_qpos
    mujoco.mj_forward(m, d)
    knee = d.xanchor[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "FL_calf")]
    foot = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, robot.foot_site_names[0])]
    for payload in (0.0, 12.0, 30.0):
        weight = (robot.robot_mass + payload) * 9.81
        tau = budget.stance_torques(robot, payload)
        assert abs(tau[0, 2]) == pytest.approx(weight / 2 * abs(foot[0] - knee[0]), rel=1e-3)
    assert abs(budget.stance_torques(robot, 0.0)[0, 2]) == pytest.approx(10.1, abs=0.1)
