"""The velocity task over the CPU simulator: observations, rewards, resets, determinism, blow-ups."""

import math

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.factory import build_curricula
from ahc.envs.observations import OBS_DIM, obs_slices
from ahc.envs.rewards import TERMS, RewardConstants, RewardInputs
from ahc.envs.sim import make_simulator
from ahc.envs.task import VelocityTask

N = 6


def make_task(*overrides, n=N, seed=0):
    cfg = compose([f"env.num_envs={n}", *overrides])
    sim = make_simulator(cfg, n, "cpu")
    v, p, g = build_curricula(cfg, num_envs=n, device="cpu")
    return VelocityTask(cfg, sim, v, p, g, seed=seed)


def random_actions(steps, n=N, seed=1):
    g = torch.Generator().manual_seed(seed)
    return [0.3 * torch.randn(n, 12, generator=g) for _ in range(steps)]


def test_standing_observation_layout():
    task = make_task("env.observation.noise.level=0", "env.random_initial_episode_time=false")
    task.randomize = False
    task.fixed_behaviour = task.behaviour_nominal
    task.fixed_command = torch.tensor([0.5, 0.0, 0.0])
    obs, priv = task.reset()
    assert obs.shape == (N, task.num_obs) and task.num_obs == 30 * OBS_DIM
    assert priv.shape == (N, 5)
    hist = obs.view(N, 30, OBS_DIM)
    assert torch.equal(hist[:, 0], hist[:, -1]), "a fresh history is H copies of the first o_t"
    o, sl = hist[:, -1], obs_slices()
    torch.testing.assert_close(o[:, sl["projected_gravity"]], torch.tensor([[0.0, 0.0, -1.0]] * N))
    scales = task.cfg.observation.scales
    torch.testing.assert_close(o[:, sl["command"]], torch.tensor([[0.5 * scales.lin_vel, 0.0, 0.0]] * N))
    assert torch.all(o[:, sl["dof_pos"]] == 0) and torch.all(o[:, sl["dof_vel"]] == 0)
    assert torch.all(o[:, sl["last_action"]] == 0)
    # Gait phase 0: FL/RR sit half a cycle ahead, sin(π) = sin(0) = 0.
    torch.testing.assert_close(o[:, sl["clock"]], torch.zeros(N, 4), atol=1e-6, rtol=0)
    b = torch.tensor(list(task.cfg.behaviour.nominal))
    assert torch.allclose(o[:, sl["behaviour"]], b * task.obs.behaviour_scale)
    # z_p = (friction, contact damping, payload mass, v_x, v_y) with nominal physics at rest.
    assert torch.allclose(priv[:, 3:], torch.zeros(N, 2))
    assert torch.all(priv[:, 2] >= 0)


def _inputs(**kw):
    n = 2
    z = lambda *s: torch.zeros(n, *s)  # noqa: E731
    base = dict(
        cmd=z(3),
        behaviour=torch.tensor([[0.0, 3.0, 0.0, 0.0, 0.08, 0.4, 0.25]] * n),
        base_pos=torch.tensor([[0.0, 0.0, 0.30]] * n),
        base_quat=torch.tensor([[1.0, 0, 0, 0]] * n),
        lin_vel=z(3),
        ang_vel=z(3),
        gravity=torch.tensor([[0.0, 0.0, -1.0]] * n),
        dof_pos=z(12),
        dof_vel=z(12),
        last_dof_vel=z(12),
        torque=z(12),
        action=z(12),
        last_action=z(12),
        last_last_action=z(12),
        foot_pos=z(4, 3),
        foot_vel=z(4, 3),
        foot_force=z(4),
        leg_force=z(8),
        foot_phase=z(4),
        desired_contact=torch.ones(n, 4),
        r_en=z(),
    )
    base.update(kw)
    return RewardInputs(**base)


CONSTANTS = RewardConstants(
    dt=0.02,
    tracking_sigma=0.25,
    gait_force_sigma=100.0,
    gait_vel_sigma=10.0,
    base_height_target=0.30,
    contact_force=1.0,
    collision_force=0.1,
    foot_radius=0.022,
    dof_lower=-torch.ones(12),
    dof_upper=torch.ones(12),
    front_sign=torch.tensor([1.0, 1.0, -1.0, -1.0]),
    left_sign=torch.tensor([1.0, -1.0, 1.0, -1.0]),
)


def test_reward_terms_have_the_right_sign():
    good = _inputs(cmd=torch.tensor([[1.0, 0, 0]] * 2), lin_vel=torch.tensor([[1.0, 0, 0]] * 2))
    bad = _inputs(cmd=torch.tensor([[1.0, 0, 0]] * 2), lin_vel=torch.tensor([[0.0, 0, 0]] * 2))
    assert torch.allclose(TERMS["tracking_lin_vel"](good, CONSTANTS), torch.ones(2))
    assert torch.allclose(TERMS["tracking_lin_vel"](bad, CONSTANTS), torch.full((2,), math.exp(-1 / 0.25)))
    # Penalties are zero at the reference and positive away from it (negative scales).
    for name, kw in {
        "lin_vel_z": dict(lin_vel=torch.tensor([[0.0, 0, 0.5]] * 2)),
        "ang_vel_xy": dict(ang_vel=torch.tensor([[0.3, 0.2, 0]] * 2)),
        "torques": dict(torque=torch.ones(2, 12)),
        "collision": dict(leg_force=torch.ones(2, 8)),
        "base_height": dict(base_pos=torch.tensor([[0.0, 0, 0.2]] * 2)),
        "dof_pos_limits": dict(dof_pos=torch.full((2, 12), 1.5)),
        "orientation_control": dict(gravity=torch.tensor([[0.3, 0.0, -0.95]] * 2)),
        "action_rate": dict(action=torch.ones(2, 12)),
    }.items():
        assert torch.all(TERMS[name](_inputs(), CONSTANTS) == 0), name
        assert torch.all(TERMS[name](_inputs(**kw), CONSTANTS) > 0), name
    # WTW's contact-schedule terms: force in a swing, or speed in a stance, is penalised (≤ 0).
    swing = _inputs(desired_contact=torch.zeros(2, 4), foot_force=torch.full((2, 4), 50.0))
    assert torch.all(TERMS["tracking_contacts_shaped_force"](swing, CONSTANTS) < 0)
    stance_slip = _inputs(foot_vel=torch.full((2, 4, 3), 1.0))
    assert torch.all(TERMS["tracking_contacts_shaped_vel"](stance_slip, CONSTANTS) < 0)
    assert torch.all(TERMS["tracking_contacts_shaped_vel"](_inputs(), CONSTANTS) == 0)


def test_compiled_step_matches_the_eager_step():
    """env.compile: the same rollout with the step's arithmetic fused by torch.compile gives the
    same rewards, observations, terminations, gate sums, matchups, segment log and episode sums
    to rounding (the compile, ~60 s on one CPU core, is paid on the first step). Episodes of 10
    steps and a push every 3 take the resets and the pushes through their fused code too."""
    runs = []
    for compiled in (False, True):
        task = make_task(f"env.compile={str(compiled).lower()}", "env.episode_length_s=0.2",
                         "env.randomize.push_interval_s=0.06", seed=7)  # fmt: skip
        task.reset()
        out = [task.step(a) for a in random_actions(16)]
        runs.append({
            "reward": torch.stack([r.reward for r in out]),
            "obs": torch.stack([r.obs for r in out]),
            "done": torch.stack([r.terminated | r.truncated for r in out]),
            "gate": task.gate.sums.clone(),
            "games": task.velocity._games.clone(),
            "log": task.segment_log.rows.clone(),
            "stats": torch.tensor(list(task.stats.pop().values()), dtype=torch.float64),
            "qvel": task.sim.qvel.clone(),
            "params": torch.cat([t.reshape(N, -1) for t in task.params.tensors().values()], 1),
        })  # fmt: skip
    eager, fused = runs
    assert eager["reward"].abs().max() > 0, "a rollout that earned nothing compares nothing"
    assert eager["done"].any(), "episodes of 10 steps end within 16"
    torch.testing.assert_close(fused["reward"], eager["reward"], rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(fused["obs"], eager["obs"], rtol=1e-5, atol=1e-5)
    assert torch.equal(fused["done"], eager["done"])
    torch.testing.assert_close(fused["gate"], eager["gate"], rtol=1e-5, atol=1e-6)
    assert torch.equal(fused["games"], eager["games"])
    assert eager["log"].abs().sum() > 0, "finished segments were logged"
    torch.testing.assert_close(fused["log"], eager["log"], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(fused["stats"], eager["stats"], rtol=1e-5, atol=1e-6, equal_nan=True)
    torch.testing.assert_close(fused["qvel"], eager["qvel"], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(fused["params"], eager["params"], rtol=1e-6, atol=1e-7)


def test_masked_reset_resets_only_those_envs():
    task = make_task()
    task.reset()
    for a in random_actions(10):
        task.step(a)
    before_q, before_v = task.sim.qpos.clone(), task.sim.qvel.clone()
    mask = torch.zeros(N, dtype=torch.bool)
    mask[2] = True
    task._reset_envs(mask)
    q, v = task.sim.qpos, task.sim.qvel
    assert torch.equal(q[~mask], before_q[~mask]) and torch.equal(v[~mask], before_v[~mask])
    assert not torch.equal(q[2], before_q[2])
    assert task.episode_step[2] == 0 and torch.all(task.episode_step[~mask] > 0)


def test_episode_reset_zeroes_exactly_the_masked_envs():
    """The per-episode buffers and episode sums are reset in one masked fill: the masked envs' rows
    are zero, every other row is as it was."""
    task = make_task()
    task.reset()
    for a in random_actions(5):
        task.step(a)
    per_episode = ("episode_step", "action", "last_action", "last_last_action", "last_dof_vel")
    before = {k: getattr(task, k).clone() for k in per_episode}
    sums = task.stats.sums.clone()
    mask = torch.tensor([False, True, False, False, True, False])
    task._reset_envs(mask)
    for k in per_episode:
        now = getattr(task, k)
        assert torch.all(now[mask] == 0), k
        assert torch.equal(now[~mask], before[k][~mask]), k
    for k, v in task.stats.sums.items():
        assert torch.all(v[mask] == 0) and torch.equal(v[~mask], sums[k][~mask]), k


def _assert_same(a, b, path="state"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), path
    else:
        assert a == b, path


def test_state_dict_round_trip_in_place():
    """Save, step on, load: the state is back, every tensor in its own storage (a captured
    graph's addresses); a state of the wrong shape is refused before anything is written."""
    task = make_task()
    task.reset()
    for a in random_actions(4):
        task.step(a)
    saved = task.state_dict()
    ptrs = [v.data_ptr() for v in task._persistent.values(include_nested=True, leaves_only=True)]
    for a in random_actions(3, seed=2):
        task.step(a)
    task.load_state_dict(saved)
    _assert_same(task.state_dict(), saved)
    assert [v.data_ptr() for v in task._persistent.values(include_nested=True, leaves_only=True)] == ptrs
    bad = task.state_dict()
    bad["episode_step"] = bad["episode_step"] + 5  # written before cmd if loading were eager
    bad["cmd"] = torch.ones(N + 1, 3)
    with pytest.raises(ValueError, match="task state 'cmd' has shape"):
        task.load_state_dict(bad)
    _assert_same(task.state_dict(), saved)


def test_stats_load_a_state_from_before_the_per_term_sums():
    """Older checkpoints lack the per-term sums: those start at 0, the rest loads."""
    task = make_task()
    task.reset()
    for a in random_actions(3):
        task.step(a)
    state = task.stats.state_dict()
    fresh = make_task().stats
    fresh.load_state_dict({k: v for k, v in state.items() if k != "term_sums"})
    assert torch.equal(fresh.sums["ret"], state["ret"]) and torch.all(fresh.sums["term_sums"] == 0)
    assert torch.equal(fresh.step_sums["steps"], state["step_sums"]["steps"])


def test_same_seed_same_rollout():
    runs = []
    for _ in range(2):
        task = make_task(seed=7)
        obs, _ = task.reset()
        out = [obs]
        for a in random_actions(15):
            r = task.step(a)
            out += [r.obs, r.reward]
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        assert torch.equal(a, b)


def test_nan_in_one_env_resets_it_and_leaves_the_others():
    ref, hit = make_task(seed=3), make_task(seed=3)
    ref.reset()
    hit.reset()
    acts = random_actions(8)
    for a in acts[:4]:
        ref.step(a)
        hit.step(a)
    mask = torch.zeros(N, dtype=torch.bool)
    mask[1] = True
    bad_q = hit.sim.qpos.clone()
    bad_q[1, 7] = float("nan")
    hit.sim.reset(mask, bad_q, hit.sim.qvel.clone())
    r_ref, r_hit = ref.step(acts[4]), hit.step(acts[4])
    assert (
        bool(r_hit.terminated[1]) and torch.isfinite(r_hit.obs).all() and torch.isfinite(r_hit.reward).all()
    )
    assert r_hit.reward[1] == 0
    assert hit.stats.totals["blowups"] == 1
    others = ~mask
    assert torch.equal(r_ref.obs[others], r_hit.obs[others])
    assert torch.equal(r_ref.reward[others], r_hit.reward[others])
    r = hit.step(acts[5])
    assert torch.isfinite(r.obs).all() and torch.isfinite(hit.sim.qpos).all()


def test_finished_segments_reach_the_curriculum():
    # Resample every 0.1 s (5 control steps): each env finishes a matchup every 5 steps.
    task = make_task("env.resample_s=0.1", "env.random_initial_episode_time=false")
    task.reset()
    for a in random_actions(10):
        task.step(a)
    games = task.velocity._games.sum().item()
    ended = task.stats.totals["episodes"].item()
    # Two resamples per env, plus at most one extra per episode that ended early.
    assert 2 * N <= games <= 2 * N + ended


def test_power_and_mass_reach_the_gate():
    task = make_task()
    task.reset()
    task.step(torch.zeros(N, 12))
    assert torch.all(task.sim.total_mass >= task.sim.robot.robot_mass)
    assert torch.all(task.gate.steps == 1)
    assert torch.all(task.gate.sums[:, 2] > 0) and torch.all(task.gate.sums[:, 2] <= 1)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_torchrl_env_passes_check_env_specs():
    from torchrl.envs.utils import check_env_specs
    from torchrl_env import VelocityEnv

    env = VelocityEnv(make_task(n=4))
    check_env_specs(env, seed=0)
    # The rollout's random policy draws from the global RNG (check_env_specs restores it): seeded,
    # so that no env falls within the 5 steps, which would end the rollout early.
    torch.manual_seed(0)
    td = env.rollout(5)
    assert td.batch_size == torch.Size([4, 5])
    assert td["next", "policy"].shape == (4, 5, env.task.num_obs)
