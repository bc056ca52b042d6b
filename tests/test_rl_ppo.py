"""PPO end to end on the toy point-mass task: learning, adaptation, resume, shapes, export."""

import dataclasses
import io
import subprocess
import sys

import pytest
import torch
from omegaconf import OmegaConf
from point_mass import PointMassTask, collect

from ahc.envs.task import StepResult
from ahc.errors import ConfigError
from ahc.rl.config import PpoCfg
from ahc.rl.loss import NoSyncClipPPOLoss
from ahc.rl.ppo import PPO, STATS
from ahc.rl.storage import Transition

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def small_cfg(**overrides):
    """algo=ppo with what the toy task needs; everything else as shipped."""
    cfg = OmegaConf.structured(PpoCfg)
    # Networks small enough for CPU tests.
    cfg.networks.actor_hidden = [64, 64]
    cfg.networks.critic_hidden = [64, 64]
    cfg.networks.adaptation_hidden = [64]
    # Exploration scaled to the toy's action range [-1, 1] (the shipped value is tuned for the
    # Go2's PD targets); it also excites the dynamics enough for the hidden gain to show.
    cfg.init_noise_std = 1.0
    for key, value in overrides.items():
        OmegaConf.update(cfg, key, value)
    return cfg


def make(num_envs=64, *, seed=0, task_seed=1, device="cpu", **overrides):
    task = PointMassTask(num_envs, seed=task_seed, device=device)
    ppo = PPO(
        small_cfg(**overrides), task.obs_dim, task.PRIV_DIM, task.ACTION_DIM, num_envs, device, seed=seed
    )
    return ppo, task


@pytest.fixture(scope="module")
def trained():
    """25 seeded iterations at 256 envs (a few seconds): per-iteration returns and stats."""
    ppo, task = make(256, seed=0, task_seed=0)
    obs, priv = task.observe()
    returns, history = [], []
    for _ in range(25):
        obs, priv = collect(ppo, task, obs, priv)
        history.append(ppo.update(obs, priv))
        returns.append(task.pop_episode_stats()[0])
    return ppo, task, returns, history


def test_ppo_learns_the_point_mass_task(trained):
    _, _, returns, _ = trained
    early, late = sum(returns[1:3]) / 2, sum(returns[-5:]) / 5
    # A random policy scores ~5 of a possible ~48 (reward ≤ 1 per step, 48-step episodes);
    # reaching and holding the target scores ~40.
    assert early < 15.0, returns
    assert late > 30.0 and late > early + 20.0, returns


def test_adaptation_module_learns_z_p_from_history(trained):
    ppo, task, _, history = trained
    mse = [h["adaptation_mse"] for h in history]
    # Normalised targets: predicting the mean scores ~1; the history determines z_p.
    assert min(mse[1:4]) > 0.2, mse
    assert max(mse[-3:]) < 0.1, mse
    # The hidden gain itself (not just the velocity, which is in the history) is estimated.
    obs, priv = task.observe()
    with torch.no_grad():
        est = ppo.ac.estimate_priv(obs)
    gain, gain_hat = priv[:, 0], est[:, 0]
    r2 = 1 - (gain - gain_hat).square().mean() / gain.var(correction=0)
    assert r2 > 0.5, r2


def test_update_returns_every_stat_as_float(trained):
    stats = trained[3][-1]
    assert set(stats) == {*STATS, "lr", "action_std"}
    assert all(isinstance(v, float) for v in stats.values())
    assert 0.0 <= stats["clip_fraction"] <= 1.0 and stats["approx_kl"] >= 0.0
    assert 1e-5 <= stats["lr"] <= 1e-2


def _params(ppo):
    return {k: v.clone() for k, v in ppo.ac.state_dict().items()}


def test_resume_from_state_dict_gives_an_identical_next_update():
    a, task_a = make(seed=0)
    b, task_b = make(seed=0)
    obs_a, priv_a = task_a.observe()
    obs_b, priv_b = task_b.observe()
    for _ in range(2):
        obs_a, priv_a = collect(a, task_a, obs_a, priv_a)
        a.update(obs_a, priv_a)
        obs_b, priv_b = collect(b, task_b, obs_b, priv_b)
        b.update(obs_b, priv_b)
    buf = io.BytesIO()
    torch.save(b.state_dict(), buf)
    buf.seek(0)
    # A learner built with another seed: everything that matters must come from the checkpoint.
    c = make(seed=123)[0]
    c.load_state_dict(torch.load(buf))
    obs_a, priv_a = collect(a, task_a, obs_a, priv_a)
    stats_a = a.update(obs_a, priv_a)
    obs_b, priv_b = collect(c, task_b, obs_b, priv_b)
    stats_c = c.update(obs_b, priv_b)
    pa, pc = _params(a), _params(c)
    assert pa.keys() == pc.keys()
    for k in pa:
        assert torch.equal(pa[k], pc[k]), k
    assert stats_a == stats_c
    assert torch.equal(a.lr, c.lr)
    # The same continuation without the checkpoint diverges: the comparison above can fail.
    d, task_d = make(seed=123)
    obs_d, priv_d = collect(d, task_d, *task_d.observe())
    d.update(obs_d, priv_d)
    assert not torch.equal(_params(d)["actor.net.0.weight"], pa["actor.net.0.weight"])


@pytest.mark.parametrize("device", DEVICES)
def test_shapes_dtypes_and_devices(device):
    n = 32
    ppo, task = make(n, device=device)
    obs, priv = task.observe()
    action, log_prob, value = ppo.act(obs, priv)
    assert action.shape == (n, 2) and log_prob.shape == (n,) and value.shape == (n,)
    for x in (action, log_prob, value):
        assert x.device.type == device and x.dtype == torch.float32
    s = ppo.storage.data
    assert s.batch_size == (ppo.num_steps, n)
    assert s["obs"].shape == (ppo.num_steps, n, task.obs_dim) and s["terminated"].dtype == torch.bool
    obs, priv = collect(ppo, task, obs, priv)
    stats = ppo.update(obs, priv)
    assert all(v == v for v in stats.values())  # no NaN
    assert all(p.device.type == device for p in ppo.ac.parameters())
    assert ppo.lr.device.type == device


def test_stored_log_probs_are_the_behaviour_policy_at_update_time():
    """Normalisers are frozen during a rollout: the loss's first ratios are exactly 1."""
    ppo, task = make()
    obs, priv = collect(ppo, task, *task.observe())
    ppo.update(obs, priv)  # non-trivial normaliser statistics from here on
    collect(ppo, task, obs, priv)
    s = ppo.storage.data.reshape(-1)
    with torch.no_grad():
        loc = ppo.ac.policy_mean(s["obs"])
        lp = ppo._dist(loc).log_prob(s["action"])
    torch.testing.assert_close(lp, s["action_log_prob"], rtol=1e-5, atol=1e-4)
    torch.testing.assert_close(loc, s["loc"], rtol=1e-5, atol=1e-5)


def test_policy_inference_equals_the_deterministic_action_and_exports():
    ppo, task = make()
    obs, priv = collect(ppo, task, *task.observe())
    ppo.update(obs, priv)
    with torch.no_grad():
        ppo.ac.actor.log_std.fill_(-30.0)  # std ~1e-13: act() returns its mean
    action, _, _ = ppo.act(obs, priv)
    policy = ppo.policy_inference().eval()
    with torch.no_grad():
        mean = policy(obs)
    torch.testing.assert_close(mean, action, rtol=0, atol=1e-6)
    exported = torch.export.export(policy, (obs,)).module()
    torch.testing.assert_close(exported(obs), mean)
    # Plain tensors in, plain tensors out: nothing from tensordict or torch.distributions.
    assert type(mean) is torch.Tensor


def test_final_observations_bootstrap_time_outs():
    ppo, task = make()
    obs, priv = task.observe()
    collect(ppo, task, obs, priv, final=True)
    s = ppo.storage.data
    trunc = s["truncated"] & ~s["terminated"]
    assert trunc.any()
    boot = ppo.storage.bootstrap_values(ppo.value)
    with torch.no_grad():
        v_final = ppo.value(s["final_obs"][trunc], s["final_priv"][trunc])
    torch.testing.assert_close(boot[trunc], v_final)
    torch.testing.assert_close(boot[~trunc], s["state_value"][~trunc])
    assert not torch.allclose(boot[trunc], s["state_value"][trunc])


@pytest.mark.parametrize(
    ("schedule", "desired_kl", "expected_lr"),
    [("adaptive", 1e3, 1e-2), ("adaptive", 1e-12, 1e-5), ("fixed", 1e-12, 1e-3)],
)
def test_update_applies_the_lr_schedule(schedule, desired_kl, expected_lr):
    # A huge KL target: every minibatch's KL is "small", lr climbs to lr_max; a tiny one: it
    # falls to lr_min (20 minibatches are enough for both from 1e-3); fixed: it stays.
    ppo, task = make(schedule=schedule, desired_kl=desired_kl)
    obs, priv = collect(ppo, task, *task.observe())
    stats = ppo.update(obs, priv)
    assert stats["lr"] == pytest.approx(expected_lr, rel=1e-5)


def test_store_requires_a_preceding_act():
    ppo, task = make()
    obs, priv = task.observe()
    z = torch.zeros(obs.shape[0])
    with pytest.raises(RuntimeError, match="act"):
        result = StepResult(obs, priv, z, z.bool(), z.bool(), final_obs=None, final_priv=None)
        ppo.store(0, Transition(obs, priv, torch.zeros(obs.shape[0], 2), z, z, result))


def test_a_replayed_act_stands_for_act():
    """The CUDA-graph rollout replays act(): the loc it hands over is what store() records."""
    ppo, task = make()
    obs, priv = task.observe()
    action, log_prob, value = ppo.act(obs, priv)
    assert ppo.act_loc is not None and ppo.act_loc.shape == action.shape
    z = torch.zeros(obs.shape[0])
    tr = Transition(
        obs, priv, action, log_prob, value, StepResult(obs, priv, z, z.bool(), z.bool(), None, None)
    )
    ppo.store(0, tr)
    assert ppo.act_loc is None
    loc = torch.full_like(action, 0.25)
    ppo.replayed_act(loc)
    ppo.store(1, tr)
    assert torch.equal(ppo.storage.data["loc"][1], loc) and ppo.act_loc is None


def test_entropy_override_matches_torchrl():
    loc, scale = torch.randn(5, 3), torch.rand(5, 3) + 0.1
    from torchrl.modules import IndependentNormal
    from torchrl.objectives import ClipPPOLoss

    dist = IndependentNormal(loc, scale)
    ref = ClipPPOLoss._get_entropy(None, dist, torch.Size([5]))
    torch.testing.assert_close(NoSyncClipPPOLoss._get_entropy(None, dist, torch.Size([5])), ref)


def test_import_is_warning_free():
    # As installed, and as on torch 2.11 (the GPU image), where TorchRL warns at import that
    # support for torch<2.13 is deprecated: ahc.rl drops exactly that message.
    codes = [
        "import ahc.rl.ppo, ahc.envs.task",
        "import torch; torch.__version__ = '2.11.0'; import ahc.rl.ppo",
    ]
    procs = [
        subprocess.Popen(
            [sys.executable, "-W", "always", "-c", c],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for c in codes
    ]
    for proc in procs:
        _, err = proc.communicate()
        assert proc.returncode == 0 and err == "", err


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_no_host_sync_in_act_store_and_minibatch_loop():
    # The eager minibatch loop (recording a graph synchronises once, by design).
    ppo, task = make(256, device="cuda", cuda_graph=False)
    obs, priv = task.observe()
    torch.cuda.synchronize()
    optimise = ppo._optimise

    def checked(data):
        torch.cuda.set_sync_debug_mode("error")
        try:
            return optimise(data)
        finally:
            torch.cuda.set_sync_debug_mode(0)

    ppo._optimise = checked
    for t in range(ppo.num_steps):
        torch.cuda.set_sync_debug_mode("error")
        try:
            action, log_prob, value = ppo.act(obs, priv)
        finally:
            torch.cuda.set_sync_debug_mode(0)
        r = task.step(action)  # the toy task itself may sync
        r = dataclasses.replace(r, final_obs=None, final_priv=None)
        torch.cuda.set_sync_debug_mode("error")
        try:
            ppo.store(t, Transition(obs, priv, action, log_prob, value, r))
        finally:
            torch.cuda.set_sync_debug_mode(0)
        obs, priv = r.obs, r.priv
    ppo.update(obs, priv)


def test_update_graph_needs_cuda():
    with pytest.raises(ConfigError, match="algo.cuda_graph=true needs CUDA"):
        make(8, cuda_graph=True)
    ppo, _ = make(8)  # auto: eager on a CPU
    assert not ppo.use_update_graph


def test_compiled_forward_and_loss_match_the_eager_update():
    """algo.compile: the same update through torch.compile's fused kernels, statistics equal to
    rounding. Its first update pays the compile (~40 s on one CPU core)."""
    runs = {}
    for compiled in (True, False):
        ppo, task = make(256, seed=0, task_seed=0, compile=compiled)
        obs, priv = collect(ppo, task, *task.observe())
        runs[compiled] = (ppo.update(obs, priv), _params(ppo))
    (c_stats, c_params), (e_stats, e_params) = runs[True], runs[False]
    assert c_stats.keys() == e_stats.keys()
    for k in e_stats:
        assert c_stats[k] == pytest.approx(e_stats[k], rel=1e-4, abs=1e-6), k
    for k in e_params:
        torch.testing.assert_close(c_params[k], e_params[k], rtol=1e-3, atol=1e-4, msg=k)
    # The reference moved: equal parameters are not the initial ones left untouched.
    assert not torch.equal(
        e_params["actor.net.0.weight"], _params(make(256, seed=0)[0])["actor.net.0.weight"]
    )


def test_an_update_over_aligned_inputs_matches_the_plain_update():
    """algo.networks.align_inputs=8 pads the first layers' matmuls: the same update, to rounding."""
    runs = {}
    for align in (8, 0):
        ppo, task = make(256, seed=0, task_seed=0, **{"networks.align_inputs": align})
        obs, priv = collect(ppo, task, *task.observe())
        runs[align] = (ppo.update(obs, priv), _params(ppo))
    (a_stats, a_params), (p_stats, p_params) = runs[8], runs[0]
    assert a_params.keys() == p_params.keys()
    for k in p_stats:
        assert a_stats[k] == pytest.approx(p_stats[k], rel=1e-4, abs=1e-6), k
    for k in p_params:
        torch.testing.assert_close(a_params[k], p_params[k], rtol=1e-3, atol=1e-4, msg=k)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
@pytest.mark.parametrize(("compiled", "align"), [(False, 0), (True, 0), (False, 8)])
def test_graphed_update_matches_eager_update(compiled, align):
    """Three updates (warm-up, recording, replays) with the minibatch step as a CUDA graph give the
    parameters, optimiser state, lr and statistics of the same updates stepped eagerly (with
    algo.compile, the graph holds the fused kernels; with align 8, the padded first layers)."""
    runs = {}
    for graph in (True, False):
        ppo, task = make(
            256,
            device="cuda",
            cuda_graph=graph,
            matmul_precision="highest",
            compile=compiled,
            **{"networks.align_inputs": align},
        )
        obs, priv = task.observe()
        stats = []
        for _ in range(3):
            obs, priv = collect(ppo, task, obs, priv)
            stats.append(ppo.update(obs, priv))
        runs[graph] = (ppo, stats)
    (g, g_stats), (e, e_stats) = runs[True], runs[False]
    assert g._update_graph is not None and g._update_graph.recorded and e._update_graph is None
    for (name, a), (_, b) in zip(g.ac.state_dict().items(), e.ac.state_dict().items(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5, msg=name)
    for a, b in zip(g_stats, e_stats, strict=True):
        assert a.keys() == b.keys()
        for k in a:
            assert a[k] == pytest.approx(b[k], rel=1e-3, abs=1e-5), k
    assert float(g.lr) == pytest.approx(float(e.lr), rel=1e-6)


def test_loss_terms_are_rsl_rl_formulas():
    """Through the TorchRL loss (and its sync-free overrides): the rsl_rl PPO objective terms."""
    ppo, _ = make()
    cfg, gen = ppo.cfg, torch.Generator().manual_seed(3)
    b, obs_dim = 50, ppo.ac.obs_dim
    rnd = lambda *s: torch.randn(*s, generator=gen)  # noqa: E731
    obs_n, priv_n, loc, action = rnd(b, obs_dim), rnd(b, 3), rnd(b, 2), rnd(b, 2)
    scale = ppo.ac.actor.std.detach().expand(b, 2)
    with torch.no_grad():
        old_lp = ppo._dist(loc).log_prob(action) + 0.3 * rnd(b)  # ratios away from 1
    old_v, adv, ret = rnd(b, 1), rnd(b, 1), rnd(b, 1)
    from tensordict import TensorDict

    td = TensorDict(
        obs_n=obs_n, priv_n=priv_n, loc=loc, scale=scale, action=action, action_log_prob=old_lp,
        state_value=old_v, advantage=adv, value_target=ret, batch_size=[b],
    )  # fmt: skip
    out = ppo.loss(td)
    eps = cfg.clip_param
    ratio = (ppo._dist(loc).log_prob(action) - old_lp).exp()[:, None]
    surrogate = torch.max(-adv * ratio, -adv * ratio.clamp(1 - eps, 1 + eps)).mean()
    with torch.no_grad():
        v = ppo.ac.critic(obs_n, priv_n)
    v_clipped = old_v + (v - old_v).clamp(-eps, eps)
    value_loss = torch.max((v - ret).square(), (v_clipped - ret).square()).mean()
    entropy = ppo._dist(loc).entropy().mean()
    torch.testing.assert_close(out["loss_objective"], surrogate)
    torch.testing.assert_close(out["loss_critic"].detach(), cfg.value_loss_coef * value_loss)
    torch.testing.assert_close(out["loss_entropy"].detach(), -cfg.entropy_coef * entropy)
    assert 0 < out["clip_fraction"].item() < 1 and 0 < out["value_clip_fraction"].item() < 1


def test_compiled_act_matches_the_eager_act():
    """algo.compile also fuses act's network pass and its sampling tail: the same actions,
    log-probs and values from the same generator, to rounding, over several steps."""
    out = {}
    for compiled in (True, False):
        ppo, task = make(64, seed=0, task_seed=0, compile=compiled)
        obs, priv = task.observe()
        steps = []
        for _ in range(3):
            action, log_prob, value = ppo.act(obs, priv)
            steps.append((action, log_prob, value, ppo.act_loc))
            r = task.step(action)
            obs, priv = r.obs, r.priv
        out[compiled] = steps
    for c, e in zip(out[True], out[False], strict=True):
        for a, b in zip(c, e, strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
    # Distinct steps: a test that compared one frozen output three times would pass vacuously.
    assert not torch.equal(out[False][0][0], out[False][1][0])
