"""The four protocols on real batched envs with a scripted stand-still policy, and their definitions on
synthetic recordings (ahc.eval.protocols, ahc.eval.evaluator)."""

import math

import numpy as np
import pandas as pd
import pytest
import torch
from torch import nn

from ahc.config import compose
from ahc.envs.observations import BEHAVIOUR_KEYS, OBS_DIM, obs_slices
from ahc.envs.robots import build_robot
from ahc.eval.evaluator import Evaluator, Recording, eval_physics
from ahc.eval.protocols import PROTOCOLS

SMALL = [
    "experiment=quick",
    "env.history=2",
    "algo.networks.actor_hidden=[32]",
    "algo.networks.critic_hidden=[32]",
    "algo.networks.adaptation_hidden=[16]",
    "sim.threads=1",
    "eval.trials=2",
    # ~1 s per protocol: enough for a 200 kg load to crush the stance, short enough for CI.
    "eval.max_speed.vx_stop=0.5",
    "eval.max_speed.ramp_rate=1.0",
    "eval.max_speed.hold_s=0.5",
    "eval.max_speed.window_s=0.5",
    "eval.tracking.settle_s=0.4",
    "eval.tracking.measure_s=0.6",
    "eval.energy.settle_s=0.4",
    "eval.energy.measure_s=0.6",
    "eval.max_payload.settle_s=0.4",
    "eval.max_payload.course_s=1.0",
]
# A load no Go2 stands under: a trial that must fall.
CRUSHING_KG = 200.0
# A load the stand-still PD holds up for the protocol's second only at its knees' torque limits.
HOLDING_KG = 60.0


class StandStill(nn.Module):
    """Zero actions: the PD holds the default pose."""

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        return torch.zeros(history.shape[0], 12)


class Spy(StandStill):
    """Stands still and keeps every observation it was given."""

    def __init__(self):
        super().__init__()
        self.seen: list[torch.Tensor] = []

    def forward(self, history):
        self.seen.append(history.clone())
        return super().forward(history)


def config(*extra):
    # A load no Go2 holds, past the bound a config may name: these tests want certain falls.
    return compose([*SMALL, f"eval.payload_limit_kg={CRUSHING_KG}", *extra])


def run(cfg, name, policy=None):
    return PROTOCOLS[name].run(Evaluator(cfg, policy or StandStill(), "cpu"), cfg.eval[name])


def by(rows, **key):
    return [r for r in rows if all(r[k] == v for k, v in key.items())]


def test_max_speed_stand_still_is_zero_and_a_crushing_load_falls():
    # A torque window of 0.2 s: a few of them in the protocol's second.
    cfg = config(
        f"eval.max_speed.payloads_kg=[0,10,{HOLDING_KG},{CRUSHING_KG}]", "eval.torque_limit.window_s=0.2"
    )
    rows = run(cfg, "max_speed")
    assert all(tuple(r) == PROTOCOLS["max_speed"].columns for r in rows)
    assert [(r["payload_kg"], r["trial"]) for r in rows] == [
        (p, k) for p in (0.0, 10.0, HOLDING_KG, CRUSHING_KG) for k in (0, 1)
    ]
    for r in by(rows, payload_kg=0.0) + by(rows, payload_kg=10.0):
        assert abs(r["max_speed"]) < 0.1 and r["fell"] == 0
        # Standing is not carrying, and holding a pose unloaded is far from the torque limits.
        assert r["failure"] == "slow" and r["torque_limited"] == 0 and r["torque_frac"] < 0.1
    # The PD holds 60 kg up for the second of the protocol, its knees at their limits most of
    # the time: the paper's robot would have stopped for protection.
    for r in by(rows, payload_kg=HOLDING_KG):
        assert r["fell"] == 0 and r["torque_limited"] == 1 and r["failure"] == "torque_limit"
        assert r["torque_frac"] > cfg.eval.torque_limit.max_fraction
    # Crushed: its knees at their limits while it collapses, then a fall.
    assert all(r["fell"] == 1 and r["failure"] != "none" for r in by(rows, payload_kg=CRUSHING_KG))


def test_tracking_rmse_of_a_standing_robot_is_the_command():
    cfg = config("eval.tracking.vx_cmd=[0.5,1.5]", f"eval.tracking.payloads_kg=[0,{CRUSHING_KG}]")
    rows = run(cfg, "tracking")
    assert all(tuple(r) == PROTOCOLS["tracking"].columns for r in rows)
    assert len(rows) == 2 * 2 * 2
    for r in by(rows, payload_kg=0.0):
        assert r["rmse"] == pytest.approx(r["vx_cmd"], abs=0.05) and r["fell"] == 0
    assert all(r["fell"] == 1 for r in by(rows, payload_kg=CRUSHING_KG))


def test_energy_of_a_standing_robot():
    cfg = config("eval.energy.vx_cmd=[1.0]", f"eval.energy.payloads_kg=[5,{CRUSHING_KG}]")
    rows = run(cfg, "energy")
    assert all(tuple(r) == PROTOCOLS["energy"].columns for r in rows)
    robot = build_robot(cfg.robot, cfg.sim)
    g = float(np.linalg.norm(robot.model.opt.gravity))
    for r in by(rows, payload_kg=5.0):
        assert r["fell"] == 0
        assert 0.0 < r["power_w"] < 100.0  # holding a pose costs little positive work
        assert abs(r["mean_speed"]) < 0.05
        # Eq 14 over one window: ∫P dt / (m g ∫v_x dt) = P̄ / (m g v̄), m = robot + payload.
        m = robot.robot_mass + 5.0
        expected = r["power_w"] / (m * g * r["mean_speed"]) if r["mean_speed"] > 0 else math.inf
        assert r["cot"] == pytest.approx(expected, rel=1e-4)
    assert all(r["fell"] == 1 for r in by(rows, payload_kg=CRUSHING_KG))


def test_max_payload_standing_still_fails_the_course_and_a_fall_fails_too():
    cfg = config(f"eval.max_payload.payloads_kg=[13,{CRUSHING_KG}]")
    rows = run(cfg, "max_payload")
    assert all(tuple(r) == PROTOCOLS["max_payload"].columns for r in rows)
    for r in by(rows, payload_kg=13.0):
        assert abs(r["mean_speed"]) < 0.05
        # It never covers half the commanded distance.
        assert r["failed"] == 1 and r["failure"] == "no_progress" and abs(r["progress_m"]) < 0.05
    assert all(r["failed"] == 1 and r["failure"] == "fall" for r in by(rows, payload_kg=CRUSHING_KG))


def test_the_policy_sees_the_ramp_nominal_behaviour_and_zero_lateral_commands():
    # A lead of 100 m/s never caps the ramp: the open-loop ramp is what the policy sees.
    cfg = config("eval.max_speed.payloads_kg=[0]", "eval.trials=1", "eval.max_speed.lead_mps=100")
    spy = Spy()
    run(cfg, "max_speed", spy)
    sl = obs_slices()
    latest = [h.view(h.shape[0], -1, OBS_DIM)[:, -1] for h in spy.seen]  # o_t, the newest step
    s = cfg.env.observation.scales
    cmd = torch.stack([o[0, sl["command"]] for o in latest]) / torch.tensor([s.lin_vel, s.lin_vel, s.ang_vel])
    ev = cfg.eval.max_speed
    dt = cfg.sim.dt * cfg.sim.decimation
    # The action of step t sees the command of step t − 1 (the ramp value reached at its end);
    # the first one, the reset's, that of step 0.
    expected = [min(ev.vx_start + ev.ramp_rate * dt * max(t, 1), ev.vx_stop) for t in range(len(latest))]
    assert cmd[:, 0].tolist() == pytest.approx(expected, abs=1e-5)
    assert cmd[:, 1:].abs().max().item() == 0.0
    behaviour = torch.stack([o[0, sl["behaviour"]] for o in latest])
    nominal = torch.tensor(list(cfg.env.behaviour.nominal)) * torch.tensor([s[k] for k in BEHAVIOUR_KEYS])
    assert torch.allclose(behaviour, nominal.expand_as(behaviour), atol=1e-6)


def test_max_speed_command_never_runs_more_than_the_lead_ahead_of_the_robot():
    cfg = config(
        "eval.max_speed.payloads_kg=[0]", "eval.max_speed.vx_stop=3.0", "eval.max_speed.ramp_rate=3.0"
    )
    ev = Evaluator(cfg, StandStill(), "cpu")
    pcfg = cfg.eval.max_speed
    T = ev.steps(1.5)
    ramp = torch.linspace(0.0, 3.0, T)[:, None].expand(T, 2)
    rec = ev.rollout(
        torch.zeros(2), ramp, label="t", lead=float(pcfg.lead_mps), lead_window_s=float(pcfg.window_s)
    )
    # A robot that stands still is commanded at most the lead (plus its few cm/s of sway).
    assert rec.cmd_vx.max().item() <= float(pcfg.lead_mps) + 0.05
    assert rec.cmd_vx[: T // 10].tolist() == ramp[: T // 10].tolist()  # below the lead: the ramp itself


def test_trials_differ_by_initial_state_and_match_without_noise():
    noisy = run(
        config("eval.tracking.vx_cmd=[1.0]", "eval.tracking.payloads_kg=[0]", "eval.trials=3"), "tracking"
    )
    assert len({round(r["rmse"], 9) for r in noisy}) == 3
    still = config(
        "eval.tracking.vx_cmd=[1.0]",
        "eval.tracking.payloads_kg=[0]",
        "eval.trials=3",
        "eval.init_noise=false",
        "eval.observation_noise=false",
    )
    assert len({r["rmse"] for r in run(still, "tracking")}) == 1


def test_eval_physics_switches_off_randomisation_without_touching_the_config():
    cfg = config()
    before = list(cfg.env.randomize.friction)
    off = eval_physics(config("eval.pushes=false", "eval.init_noise=false", "eval.observation_noise=false"))
    r = off.env.randomize
    mid = sum(before) / 2
    assert (
        list(r.friction) == [mid, mid]
        and list(r.kp_factor) == [1.0, 1.0]
        and list(r.payload_com) == [0, 0, 0]
    )
    assert r.push_max_vel == 0 and r.init_joint_noise == 0 and r.init_base_vel == 0 and not r.init_random_yaw
    assert off.env.observation.noise.level == 0 and off.env.random_initial_episode_time is False
    assert list(cfg.env.randomize.friction) == before, "the caller's config is left as it was"
    on = eval_physics(config("eval.domain_randomization=true", "eval.pushes=true"))
    assert list(on.env.randomize.friction) == before and on.env.randomize.push_max_vel > 0


def test_the_torque_rule_reads_mujoco_warp_as_it_reads_mujoco():
    """Simulator.torque_bounds and the torques of both backends: the stand-still PD under 60 kg
    is held at its knees' limits on either, unloaded on neither."""
    small = [o for o in SMALL if not o.startswith("sim.threads")]  # a sim=mujoco key
    over = [f"eval.payload_limit_kg={CRUSHING_KG}", f"eval.max_speed.payloads_kg=[0,{HOLDING_KG}]",
            "eval.torque_limit.window_s=0.2", "eval.trials=1"]  # fmt: skip
    got = {}
    for backend in (["sim.threads=1"], ["sim=warp", "sim.device=cpu", "device=cpu"]):
        rows = run(compose([*small, *over, *backend]), "max_speed")
        got[backend[0]] = [(r["failure"], r["torque_limited"]) for r in rows]
    assert got["sim=warp"] == got["sim.threads=1"] == [("slow", 0), ("torque_limit", 1)]


def test_eval_physics_leaves_torch_compile_to_training():
    # A paper run's config fuses the task step; each protocol condition's fresh task would
    # compile it anew for seconds of stepping.
    paper = compose(["experiment=paper", "device=cpu", "sim.device=cpu"])
    assert paper.env.compile and paper.sim.compile
    cfg = eval_physics(paper)
    assert cfg.env.compile is False and cfg.sim.compile is False and paper.env.compile is True
    assert "compile" not in eval_physics(config()).sim  # sim=mujoco has no such switch


# ---------------------------------------------------------------- definitions on synthetic data


class Scripted:
    """An Evaluator stand-in whose rollout returns a scripted recording of the commands it gets."""

    dt = 0.02
    moving_speed = 0.2  # report.moving_speed's default

    def __init__(self, script, gravity=9.81, robot_kg=15.0, trials=1):
        self.script, self.gravity, self.robot_kg, self.k = script, gravity, robot_kg, trials

    def trials(self, pcfg):
        return self.k

    def steps(self, seconds):
        return max(0, round(float(seconds) / self.dt))

    def rollout(self, payload_kg, cmd_vx, *, label, lead=None, lead_window_s=1.0):
        vx, vy, power, fell_at = self.script(cmd_vx)
        return Recording(vx, vy, cmd_vx, power, fell_at, self.robot_kg + payload_kg, self.dt, self.gravity)


def test_max_payload_fig5_is_resolved_to_one_kg_and_a_fall_is_not_carried():
    """A scripted robot that runs at 2 m/s up to 17.5 kg and falls (after running) above: the
    default 1 kg grid and the shared definition give 17 kg, in `ahc eval` and `ahc report`."""
    from ahc.eval.summary import capacity
    from ahc.report.aggregate import _per_run
    from ahc.report.aggregate import capacity as report_capacity
    from ahc.report.discovery import PROTOCOLS as REPORT_PROTOCOLS

    cfg = compose(["experiment=quick", "eval.trials=2"])

    class ByPayload(Scripted):
        def rollout(self, payload_kg, cmd_vx, *, label, lead=None, lead_window_s=1.0):
            T, n = cmd_vx.shape
            vx = cmd_vx.clamp(max=2.0)
            fell_at = torch.where(payload_kg > 17.5, T - 5, T)
            return Recording(
                vx, torch.zeros(T, n), cmd_vx, torch.zeros(T, n), fell_at, 15.0 + payload_kg, self.dt, 9.81
            )

    rows = PROTOCOLS["max_speed"].run(ByPayload(None, trials=2), cfg.eval.max_speed)
    assert sorted({r["payload_kg"] for r in rows}) == [float(p) for p in range(61)]
    # The trials above 17.5 kg reached 2 m/s before falling: still not carried.
    assert all(r["max_speed"] > 1.9 for r in rows)
    r = cfg.report
    assert capacity(rows, "max_speed", r.failure_fraction, r.moving_speed) == 17.0
    df = pd.DataFrame(rows)
    t = _per_run(df, REPORT_PROTOCOLS["max_speed"], r.moving_speed)
    t["failed"] = t["failure_rate"] > r.failure_fraction
    assert report_capacity(t) == 17.0


def test_max_speed_counts_windows_before_the_fall_only():
    cfg = config(
        "eval.max_speed.payloads_kg=[0,5]",
        "eval.max_speed.window_s=0.2",
        "eval.max_speed.vx_stop=2.0",
        "eval.max_speed.hold_s=0",
    )

    def script(cmd):  # tracks the ramp exactly; env 1 falls at step 30
        T, n = cmd.shape
        return cmd.clone(), torch.zeros(T, n), torch.zeros(T, n), torch.tensor([T, 30])

    rows = PROTOCOLS["max_speed"].run(Scripted(script), cfg.eval.max_speed)
    # Windows of 10 steps over a 1 m/s² ramp, v_t = 0.02 (t + 1): env 0's best is its last,
    # steps 90-99, mean 0.02 · 95.5; env 1's last full window before its fall, steps 20-29.
    assert rows[0]["max_speed"] == pytest.approx(0.02 * 95.5) and rows[0]["fell"] == 0
    assert rows[1]["max_speed"] == pytest.approx(0.02 * 25.5) and rows[1]["fell"] == 1


def test_energy_definitions_on_a_scripted_walk():
    cfg = config("eval.energy.vx_cmd=[1.0]", "eval.energy.payloads_kg=[5]")

    def script(cmd):
        T, n = cmd.shape
        return torch.full((T, n), 0.8), torch.zeros(T, n), torch.full((T, n), 120.0), torch.full((n,), T)

    (r,) = PROTOCOLS["energy"].run(Scripted(script), cfg.eval.energy)
    assert r["power_w"] == pytest.approx(120.0) and r["mean_speed"] == pytest.approx(0.8)
    # Eq 14 over the 0.6 s window: 120 W / ((15 + 5) kg · 9.81 · 0.8 m/s).
    assert r["cot"] == pytest.approx(120.0 / (20.0 * 9.81 * 0.8)) and r["fell"] == 0


def test_max_payload_course_failures():
    cfg = config("eval.max_payload.payloads_kg=[13,14,15,16]", "eval.max_payload.max_lateral_m=0.1")

    def script(cmd):  # a good walk, a slow one, a sideways drift, a fall
        T, n = cmd.shape
        vx = torch.tensor([1.0, 0.3, 1.0, 1.0]).expand(T, n).clone()
        vy = torch.tensor([0.0, 0.0, 0.5, 0.0]).expand(T, n).clone()
        return vx, vy, torch.zeros(T, n), torch.tensor([T, T, T, T - 1])

    rows = PROTOCOLS["max_payload"].run(Scripted(script), cfg.eval.max_payload)
    assert [r["failed"] for r in rows] == [0, 1, 1, 1]
    assert [r["failure"] for r in rows] == ["none", "no_progress", "lateral_drift", "fall"]
    # 0.6 s after settling: 0.6 m forward at 1 m/s, 0.3 m sideways at 0.5 m/s.
    assert [r["progress_m"] for r in rows[:3]] == pytest.approx([0.6, 0.18, 0.6])
    assert rows[2]["lateral_m"] == pytest.approx(0.3)
    assert [r["mean_speed"] for r in rows] == pytest.approx([1.0, 0.3, 1.0, 1.0])
    assert not any(math.isnan(r["mean_speed"]) for r in rows)
