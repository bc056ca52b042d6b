"""state_dict round trips (identical later samples) and devices."""

import io

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.factory import build_curricula, build_payload_curriculum, build_velocity_curriculum
from ahc.curriculum.options import VELOCITY_CURRICULA

DEVICES = [
    "cpu",
    pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")),
]


def roundtrip(state):
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def drive(cur, iterations, seed=0):
    g = torch.Generator(device=cur.device).manual_seed(seed)
    for _ in range(iterations):
        idx, cmd = cur.sample(64)
        cur.record(idx, torch.rand(64, generator=g, device=cur.device) < torch.exp(-cmd[:, 0].abs()))
        cur.update()


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", VELOCITY_CURRICULA)
def test_velocity_roundtrip_gives_identical_later_samples(name, device):
    cfg = compose([f"curriculum={name}"])
    a = build_velocity_curriculum(cfg, device)
    drive(a, 10)
    idx, _ = a.sample(16)  # a half-filled batch is part of the state too
    a.record(idx, torch.ones(16, dtype=torch.bool, device=device))
    state = roundtrip(a.state_dict())
    b = build_velocity_curriculum(cfg, device)
    b.load_state_dict(state)
    for cur in (a, b):
        drive(cur, 5, seed=1)
    ia, ca = a.sample(100)
    ib, cb = b.sample(100)
    assert torch.equal(ia, ib) and torch.equal(ca, cb)
    assert torch.equal(a.probabilities(), b.probabilities())
    for key, value in a.summary().items():
        assert torch.equal(value, b.summary()[key]) or (value.isnan() & b.summary()[key].isnan()).all(), key


def test_payload_and_gate_roundtrip():
    cfg = compose()
    p = build_payload_curriculum(cfg, "cpu")
    batch = {
        "wins": torch.rand(144).double(),
        "games": torch.ones(144).double(),
        "active": torch.rand(144) < 0.5,
    }
    for _ in range(3):
        p.step({"mean_win_rate": torch.tensor(0.9), "max_vx": torch.tensor(1.0)}, batch)
    q = build_payload_curriculum(cfg, "cpu")
    q.load_state_dict(roundtrip(p.state_dict()))
    assert torch.equal(p.sample(50), q.sample(50)) and p.stage == q.stage
    assert p.state_dict()["vmax_history"] == q.state_dict()["vmax_history"]
    assert p.win_statistic() == q.win_statistic() and torch.equal(
        p.state_dict()["task_wins"], q.state_dict()["task_wins"]
    )

    _, _, gate = build_curricula(cfg, num_envs=4, device="cpu")
    gate.accumulate(torch.rand(gate.sums.shape, dtype=torch.float64))
    _, _, other = build_curricula(cfg, num_envs=4, device="cpu")
    other.load_state_dict(roundtrip(gate.state_dict()))
    assert torch.equal(gate.means(), other.means())


def test_mismatched_state_is_refused():
    elo = build_velocity_curriculum(compose(), "cpu")
    grid = build_velocity_curriculum(compose(["curriculum=grid"]), "cpu")
    with pytest.raises(ValueError, match="elo"):
        grid.load_state_dict(elo.state_dict())
    wide = build_velocity_curriculum(compose(["commands.vx_limits=[-2.0,6.0]"]), "cpu")
    with pytest.raises(ValueError, match="grid"):
        wide.load_state_dict(elo.state_dict())


def test_older_state_without_an_optional_tensor_loads():
    """A grid checkpoint from before rule="wtw" has no success_calls; a missing tensor that every
    version saves is an error."""
    a = build_velocity_curriculum(compose(["curriculum=grid"]), "cpu")
    drive(a, 3)
    state = a.state_dict()
    b = build_velocity_curriculum(compose(["curriculum=grid"]), "cpu")
    b.load_state_dict({k: v for k, v in state.items() if k != "success_calls"})
    assert torch.equal(a.probabilities(), b.probabilities())
    with pytest.raises(KeyError, match="weights"):
        b.load_state_dict({k: v for k, v in state.items() if k != "weights"})


@pytest.mark.parametrize("name", VELOCITY_CURRICULA)
def test_one_process_reduce_is_a_no_op_and_the_fingerprint_follows_the_state(name):
    cur = build_velocity_curriculum(compose([f"curriculum={name}"]), "cpu")
    before = cur.fingerprint()
    assert before.dtype == torch.float64 and torch.equal(before, cur.fingerprint())
    idx, _ = cur.sample(64)
    cur.record(idx, torch.ones(64, dtype=torch.bool))
    state = cur.state_dict()
    cur.reduce_()
    for key, value in cur.state_dict().items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, state[key]), key
    cur.update()
    # elo: ratings and active set move; grid: weights; uniform: nothing it shares.
    assert torch.equal(cur.fingerprint(), before) == (name == "uniform")


def test_streams_are_independent_and_seeded():
    a = build_curricula(compose(["seed=5"]), device="cpu")
    b = build_curricula(compose(["seed=5"]), device="cpu")
    c = build_curricula(compose(["seed=6"]), device="cpu")
    assert torch.equal(a.velocity.sample(32)[1], b.velocity.sample(32)[1])
    assert not torch.equal(a.velocity.sample(32)[1], c.velocity.sample(32)[1])
    # The payload generator is not the velocity one replayed.
    assert a.velocity.generator.initial_seed() != a.payload.generator.initial_seed()


@pytest.mark.parametrize("device", DEVICES)
def test_everything_stays_on_the_device(device):
    v, p, gate = build_curricula(compose(), num_envs=8, device=device)
    idx, cmd = v.sample(8)
    assert idx.device.type == device and cmd.device.type == device
    v.record(idx, torch.ones(8, dtype=torch.bool, device=device))
    out = v.update()
    assert all(t.device.type == device for t in out.values())
    assert all(t.device.type == device for t in v.summary().values())
    assert v.probabilities().device.type == device
    assert p.sample(8).device.type == device
    gate.accumulate(torch.rand(gate.sums.shape, device=device))
    success, means = gate.finish(torch.ones(8, dtype=torch.bool, device=device), total_mass=20.0)
    assert success.device.type == device and means.device.type == device
    assert all(t.device.type == "cpu" for t in v.snapshot().values() if isinstance(t, torch.Tensor))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA")
@pytest.mark.parametrize("name", VELOCITY_CURRICULA)
def test_hot_path_never_synchronises_on_cuda(name):
    v, _, gate = build_curricula(compose([f"curriculum={name}"]), num_envs=256, device="cuda")
    v.sample(256)  # first call may allocate / initialise
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(3):
            idx, cmd = v.sample(256)
            gate.accumulate(torch.rand(gate.sums.shape, device="cuda"))
            mass = torch.full((256,), 20.0, device="cuda")
            success, _ = gate.finish(torch.rand(256, device="cuda") < 0.5, total_mass=mass)
            v.record(idx, success, mask=torch.rand(256, device="cuda") < 0.5)
            v.update()
            gate.update()
            v.summary()
    finally:
        torch.cuda.set_sync_debug_mode("default")


def test_payload_counts_keep_their_storage_through_steps_and_loads():
    """The staged curriculum's per-task counts exist before the first step (a CUDA graph
    recorded then sees them) and keep that storage through steps and a checkpoint load."""
    cfg = compose()
    velocity, p, _ = build_curricula(cfg, num_envs=4, device="cpu")
    n = velocity.grid.n_cells
    assert p.state_dict()["task_wins"].shape == (n,)
    ptrs = (p._task_wins.data_ptr(), p._task_games.data_ptr())
    batch = {"wins": torch.rand(n).double(), "games": torch.ones(n).double(), "active": torch.rand(n) < 0.5}
    for _ in range(3):
        p.step({"mean_win_rate": torch.tensor(0.9), "max_vx": torch.tensor(1.0)}, batch)
    saved = roundtrip(p.state_dict())
    _, q, _ = build_curricula(cfg, num_envs=4, device="cpu")
    q_ptrs = (q._task_wins.data_ptr(), q._task_games.data_ptr())
    q.load_state_dict(saved)
    assert (p._task_wins.data_ptr(), p._task_games.data_ptr()) == ptrs
    assert (q._task_wins.data_ptr(), q._task_games.data_ptr()) == q_ptrs
    assert torch.equal(q._task_wins, p._task_wins) and q.win_statistic() == p.win_statistic()


def test_a_windowed_elo_update_roundtrips_mid_window():
    cfg = compose(["curriculum.update_every=4"])
    a = build_velocity_curriculum(cfg, "cpu")
    drive(a, 6)  # two iterations into the second window
    assert a.state_dict()["window_games"].sum() > 0
    b = build_velocity_curriculum(cfg, "cpu")
    b.load_state_dict(roundtrip(a.state_dict()))
    for cur in (a, b):
        drive(cur, 5, seed=1)  # across the window's end
    assert torch.equal(a.ratings, b.ratings) and torch.equal(a.probabilities(), b.probabilities())
    # A checkpoint from before windowed updates (no window tensors) loads with empty windows.
    old = {k: v for k, v in a.state_dict().items() if not k.startswith("window_")}
    c = build_velocity_curriculum(cfg, "cpu")
    c.load_state_dict(old)
    assert c.state_dict()["window_games"].sum() == 0
