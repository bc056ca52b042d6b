"""The collection step as a CUDA graph (ahc.rl.rollout): the in-place state it relies on (on
Warp's CPU device, in CI), the mode switch, and on CUDA replay against eager stepping with no
host synchronisation."""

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


def build(device: str, n: int = 4, seed: int = 0, solver=SOLVER):
    cfg = compose(["sim=warp", f"sim.device={device}", f"env.num_envs={n}", "payload=staged",
                   "algo.num_steps=8", "algo.networks.actor_hidden=[32]", "algo.networks.critic_hidden=[32]",
                   "algo.networks.adaptation_hidden=[16]", *solver])  # fmt: skip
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
        ppo.store(t, tr.obs, tr.priv, tr.action, tr.log_prob, tr.value, r.reward, r.terminated,
                  r.truncated, r.final_obs, r.final_priv)  # fmt: skip
        rewards.append(r.reward.clone())
        obs, priv = r.obs, r.priv
    return obs, priv, torch.stack(rewards)


def test_every_state_tensor_keeps_its_address():
    """What a recorded graph needs: steps, the curriculum and PPO updates, a payload stage change
    and checkpoint loads all write into the tensors the step reads, never replace them."""
    _, task, ppo = build("cpu")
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


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
def test_graph_replay_matches_eager_and_never_synchronises():
    n, steps = 64, 40
    # The shipped solver settings, deterministic: without it the contact order of a CUDA run, and
    # so the rounding, differs between two sims (seen on an H100: 2 of 512 rewards 3e-4 apart).
    solver = ("sim.deterministic=true",)
    _, eager_task, eager_ppo = build("cuda", n=n, solver=solver)
    _, graph_task, graph_ppo = build("cuda", n=n, solver=solver)
    eager = RolloutStep(eager_ppo, eager_task, mode=False)
    graph = RolloutStep(graph_ppo, graph_task, mode=True, warmup=3)
    eo, ep = eager_task.reset()
    go, gp = graph_task.reset()
    torch.testing.assert_close(eo, go, rtol=0, atol=0)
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
        torch.testing.assert_close(gr, er, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(go, eo, rtol=1e-5, atol=1e-4)
        for key in ("obs", "action", "reward", "terminated", "truncated"):
            torch.testing.assert_close(graph_ppo.storage[key], eager_ppo.storage[key], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(graph_task.velocity._games, eager_task.velocity._games, rtol=0, atol=0)
    torch.testing.assert_close(graph_task.sim.qpos, eager_task.sim.qpos, rtol=1e-5, atol=1e-4)
