"""The collection step as a CUDA graph (ahc.rl.rollout): the in-place state it relies on (on
Warp's CPU device, in CI), the mode switch, and on CUDA replay against eager stepping with no
host synchronisation."""

import pathlib

import pytest
import torch

pytest.importorskip("mujoco_warp")

from ahc.config import compose  # noqa: E402
from ahc.curriculum.factory import build_curricula  # noqa: E402
from ahc.envs.sim import make_simulator  # noqa: E402
from ahc.envs.task import VelocityTask  # noqa: E402
from ahc.errors import AhcError  # noqa: E402
from ahc.rl.ppo import PPO  # noqa: E402
from ahc.rl.rollout import RolloutStep, graph_wanted, state_addresses  # noqa: E402

# The solver settings of tests/test_sim_warp.py: one set of compiled Warp kernels for both.
SOLVER = ["sim.iterations=50", "sim.ls_iterations=50"]
NET = pathlib.Path(__file__).resolve().parents[2] / "shared" / "actuator_nets" / "unitree_go1.pt"
# The actuators whose law runs inside the recorded step (ahc.envs.sim.warp_actuator), as overrides.
ACTUATORS = {
    "ideal_pd": [],
    "network": ["actuator=network", f"actuator.path={NET}"],
    "network_fused": ["actuator=network", f"actuator.path={NET}", "actuator.fused=true"],
    "dc_motor": ["actuator=dc_motor"],
}


def actuator(name: str) -> list[str]:
    if name.startswith("network") and not NET.is_file():
        pytest.skip(f"no actuator network at {NET} (test data beside the checkout)")
    return ACTUATORS[name]


def build(device: str, n: int = 4, seed: int = 0, solver=SOLVER, extra=()):
    cfg = compose(["sim=warp", f"sim.device={device}", f"env.num_envs={n}", "payload=staged",
                   "algo.num_steps=8", "algo.networks.actor_hidden=[32]", "algo.networks.critic_hidden=[32]",
                   "algo.networks.adaptation_hidden=[16]", *solver, *extra])  # fmt: skip
    sim = make_simulator(cfg, n, device)
    v, p, g = build_curricula(cfg, num_envs=n, device=device)
    task = VelocityTask(cfg, sim, v, p, g, seed=seed)
    ppo = PPO(cfg.algo, task.num_obs, task.num_priv, task.num_actions, n, device, seed=seed)
    return cfg, task, ppo


def collect(rollout, ppo, obs, priv, steps):
    rewards = []
    for t in range(steps):
        tr = rollout(obs, priv)
        r = tr.result
        ppo.store(t, tr)
        rewards.append(r.reward.clone())
        obs, priv = r.obs, r.priv
    return obs, priv, torch.stack(rewards)


@pytest.mark.parametrize("act", ["ideal_pd", "network"])
def test_every_state_tensor_keeps_its_address(act):
    """What a recorded graph needs: steps, the curriculum and PPO updates, a payload stage change
    and checkpoint loads all write into the tensors the step reads, never replace them (the
    actuator network's lag buffer and histories too)."""
    _, task, ppo = build("cpu", extra=actuator(act))
    obs, priv = task.reset()
    before = state_addresses(ppo, task)
    rollout = RolloutStep(ppo, task, mode="auto")
    assert not rollout.use_graph  # CPU: eager
    for _ in range(2):
        obs, priv, _ = collect(rollout, ppo, obs, priv, ppo.num_steps)
        task.velocity.update()
        task.payload._set_stage(task.payload._stage + 1)
        ppo.update(obs, priv)
    for part in (task, task.velocity, task.payload, task.gate, task.sim, ppo):
        part.load_state_dict(part.state_dict())
    after = state_addresses(ppo, task)
    assert after.keys() == before.keys()
    moved = [k for k in before if before[k] != after[k]]
    assert not moved, f"state tensors replaced: {moved}"
    # The fingerprint sees a replaced tensor (what RolloutStep.check re-records on).
    task.cmd = task.cmd.clone()
    assert state_addresses(ppo, task) != after


def test_cuda_graph_mode_switch():
    _, task, ppo = build("cpu", n=2)
    assert graph_wanted("auto", task) is False
    assert graph_wanted(False, task) is False
    with pytest.raises(AhcError, match="train.cuda_graph=true needs"):
        RolloutStep(ppo, task, mode=True)


def assert_close_in_most_worlds(actual, expected, env_dim, what, atol, rtol=1e-5, max_frac=0.1):
    """Worlds are independent: a replay that read a stale or replaced tensor would be off in
    (nearly) every world, while a rounding difference grows into a visible one only in a world
    near a contact switch."""
    off = ~torch.isclose(actual, expected, rtol=rtol, atol=atol)
    off_worlds = off.movedim(env_dim, 0).flatten(1).any(1)
    n = off_worlds.numel()
    assert off_worlds.sum() <= max_frac * n, (
        f"{what}: {int(off_worlds.sum())} of {n} worlds differ beyond atol={atol} "
        f"(max |diff| {float((actual - expected).abs().max()):.3g})"
    )


def test_most_worlds_check_fails_when_every_world_is_off():
    ref = torch.zeros(8, 64)
    one_off = ref.clone()
    one_off[6, 54] = 3e-4
    assert_close_in_most_worlds(one_off, ref, 1, "rewards", atol=1e-5)
    with pytest.raises(AssertionError, match="64 of 64 worlds"):
        assert_close_in_most_worlds(ref + 3e-4, ref, 1, "rewards", atol=1e-5)
    with pytest.raises(AssertionError, match="7 of 64 worlds"):
        assert_close_in_most_worlds(ref.index_fill(1, torch.arange(7), 1.0), ref, 1, "rewards", atol=1e-5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
@pytest.mark.parametrize(
    ("step", "act"),
    [
        ("eager", "ideal_pd"),
        ("compiled", "ideal_pd"),
        ("compiled", "network"),
        ("compiled", "network_fused"),
        ("eager", "dc_motor"),
    ],
)
def test_graph_replay_matches_eager_and_never_synchronises(step, act):
    """40 steps, replayed and eager, agree in at least 90 % of the worlds. All of them would, but
    on one H100 world 54 drifted at step 6 by 2.9e-4 in its reward, the same in two runs, with
    and without sim.deterministic: rounding in the graph's kernels, grown by a contact event.
    ``compiled``: the replayed step holds env.compile's, sim.compile's and algo.compile's (the
    policy's pass) fused kernels."""
    n, steps = 64, 40
    # The shipped solver settings: the kernels the GPU benchmark and training compile anyway.
    _, eager_task, eager_ppo = build("cuda", n=n, solver=(), extra=actuator(act))
    extra = ["env.compile=true", "sim.compile=true", "algo.compile=true"] if step == "compiled" else []
    _, graph_task, graph_ppo = build("cuda", n=n, solver=(), extra=[*extra, *actuator(act)])
    eager = RolloutStep(eager_ppo, eager_task, mode=False)
    graph = RolloutStep(graph_ppo, graph_task, mode=True, warmup=3)
    eo, ep = eager_task.reset()
    go, gp = graph_task.reset()
    # Inductor's fused kernels round differently from the eager ops: 1.2e-7 in 6.7 % of the
    # reset's observations on an H100, so the compiled step's is held to a few ulps, not zero.
    exact = dict(rtol=0, atol=0) if step == "eager" else dict(rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(eo, go, **exact)
    for block in range(steps // eager_ppo.num_steps):
        eo, ep, er = collect(eager, eager_ppo, eo, ep, eager_ppo.num_steps)
        if block == 0:
            go, gp, gr = collect(graph, graph_ppo, go, gp, graph_ppo.num_steps)  # warm-up + record
            assert graph.recorded
        else:
            torch.cuda.synchronize()
            torch.cuda.set_sync_debug_mode("error")
            try:
                go, gp, gr = collect(graph, graph_ppo, go, gp, graph_ppo.num_steps)
            finally:
                torch.cuda.set_sync_debug_mode("default")
        assert_close_in_most_worlds(gr, er, 1, f"block {block} rewards", atol=1e-5)
        assert_close_in_most_worlds(go, eo, 0, f"block {block} obs", atol=1e-4)
        for key in ("obs", "action", "reward", "terminated", "truncated"):
            s_g, s_e = graph_ppo.storage.data[key], eager_ppo.storage.data[key]
            assert_close_in_most_worlds(s_g.float(), s_e.float(), 1, f"block {block} stored {key}", atol=1e-4)
    games_g, games_e = graph_task.velocity._games.sum(), eager_task.velocity._games.sum()
    assert abs(float(games_g - games_e)) <= 0.1 * n, (games_g, games_e)
    assert_close_in_most_worlds(graph_task.sim.qpos, eager_task.sim.qpos, 0, "final qpos", atol=1e-4)
