"""Energy-gate calibration from a segment log (ahc.eval.gate_calibration, ahc.curriculum.gate.SegmentLog)."""

import dataclasses
import pathlib

import pytest
import torch
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.curriculum.gate import SIGNALS, GateParams, SegmentLog, band_index, decide, tracked
from ahc.eval.gate_calibration import calibrate, load, pooled

REPO = pathlib.Path(__file__).resolve().parents[1]


def synthetic_log(n=4000, seed=0):
    """A policy whose power is m g (0.3 + 0.6 |v_x| + 0.2 |ω_z|) times lognormal noise."""
    g = torch.Generator().manual_seed(seed)
    vx = torch.rand(n, generator=g) * 3.5
    wz = torch.rand(n, generator=g) * 1.5
    mass = 15.0 + 12.0 * torch.rand(n, generator=g)
    noise = torch.exp(0.2 * torch.randn(n, generator=g))
    power = mass * 9.81 * (0.3 + 0.6 * vx + 0.2 * wz) * noise
    ones = torch.ones(n)
    return {
        "power": power, "abs_vx": vx, "abs_wz": wz, "total_mass": mass, "cmd_vx": vx, "cmd_wz": wz,
        "r_vx": 0.9 * ones, "r_wz": 0.9 * ones, "r_en": ones, "won": ones, "fell": 0 * ones, "steps": 500 * ones,
    }  # fmt: skip


BANDS = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)


def _params(cfg, **gate):
    """GateParams of ``cfg`` with ``gate`` changes (the runs' gate of a log)."""
    return dataclasses.replace(GateParams.from_cfg(cfg), **gate)


def test_calibration_recovers_the_power_law_and_rejects_the_asked_share_in_every_band():
    cfg = compose()
    seg = synthetic_log()
    # Falls and untracked segments are not what the energy term decides.
    seg["fell"][:100] = 1
    seg["r_vx"][100:200] = 0.5
    # Judged against the uncalibrated factors the gate started from (λ_z = 1, ε = 0.1).
    gate = _params(cfg, lambda_z=1.0, epsilon=0.1, gamma_en=(0.35,), bands=(0.0,), statistic="segment")
    out = calibrate(seg, gate, 0.5, statistic="segment", bands=BANDS, min_segments=50)
    assert out["tracked"] == 3800
    f = out["fit"]
    assert (
        abs(f["a"] - 0.3 * 1.02) < 0.03
        and abs(f["b"] - 0.6 * 1.02) < 0.03
        and abs(f["c"] - 0.2 * 1.02) < 0.03
    )
    p = out["proposed"]
    assert abs(p.epsilon - 0.5) < 0.06 and abs(p.lambda_z - 1 / 3) < 0.05 and p.lambda_x == 1.0
    # The round trip: the gate's own decide() with the proposal rejects half of every band.
    bands = out["bands"]
    assert len(bands) == len(BANDS) and all(b["n"] > 100 for b in bands)
    for b in bands:
        assert abs(b["rejected_proposed"] - 0.5) <= 1.0 / b["n"] + 1e-9, b
    # The old factors (ε = 0.1, λ_z = 1) and one γ_en reject the slow segments, not the fast.
    assert bands[0]["rejected_current"] > 5 * max(bands[-1]["rejected_current"], 0.01)


@pytest.mark.skipif(not (REPO / "results/study/ahc_wo_gate_s0").is_dir(), reason="no committed study")
def test_the_shipped_gate_is_the_tools_proposal_from_ahc_wo_and_rejects_its_share_per_band():
    """gate=on's factors and `fixed` thresholds are what the tool proposes from the
    study's AHC w/o logs at gate.reject_share; applied by the gate's own code to those logs,
    they reject that share of every band's tracked segments."""
    cfg = compose()
    runs = [REPO / f"results/study/ahc_wo_gate_s{s}" for s in range(3)]
    loaded = [load(r) for r in runs]
    gate = GateParams.from_cfg(loaded[0][1])
    assert gate.statistic == "step_mean" and not gate.in_success  # ungated, the first study's
    share = float(cfg.gate.reject_share)
    seg = pooled([s for s, _ in loaded])
    out = calibrate(seg, gate, share, statistic="segment", bands=list(cfg.gate.bands), min_segments=50)
    p = out["proposed"]
    assert round(p.lambda_z, 3) == cfg.gate.lambda_z and round(p.epsilon, 2) == cfg.gate.epsilon
    assert [round(g, 3) for g in p.gamma_en] == list(cfg.gate.gamma_en)
    for b in out["bands"]:
        assert b["n"] >= 50 and abs(b["rejected_proposed"] - share) <= 1.0 / b["n"] + 1e-9, b
    # The shipped config itself (its rounded values), through the gate the trainer builds, on
    # the same segments: still the share, within the rounding's reach.
    shipped = GateParams.from_cfg(compose(["gate.threshold=fixed"]))
    means, fell, mass = SegmentLog.as_means(seg)
    win = decide(means, fell, shipped, total_mass=mass)
    ok = tracked(means, fell, gate)
    band = band_index(means[:, 4], torch.tensor(shipped.bands, dtype=torch.float64))
    for i in range(len(shipped.bands)):
        sel = ok & (band == i)
        assert abs(float((~win[sel]).double().mean()) - share) < 0.02, i
    # The first study's gate on the same logs: its statistic and γ_en rejected ~1 %.
    first = decide(means, fell, dataclasses.replace(gate, in_success=True), total_mass=mass)
    assert float((~first[ok]).double().mean()) < 0.02


def test_segment_log_is_a_ring_buffer_in_finish_order():
    log = SegmentLog(capacity=5)
    n = 3
    cmd = torch.zeros(n, 3)
    for step in range(4):
        means = torch.zeros(n, len(SIGNALS))
        means[:, 3] = torch.arange(n) + 10 * step  # power: 10·step + env
        mask = torch.tensor([True, step % 2 == 0, False])
        log.record(
            mask,
            means,
            20.0,
            cmd,
            torch.zeros(n, dtype=torch.bool),
            torch.zeros(n, dtype=torch.bool),
            torch.ones(n),
        )
    out = log.export()
    # Finished, in order: 0, 1 (step 0), 10, 20, 21, 30: the first is overwritten by the sixth.
    assert out["recorded"] == 6
    assert out["power"].tolist() == [1.0, 10.0, 20.0, 21.0, 30.0]
    assert out["total_mass"].tolist() == [20.0] * 5
    other = SegmentLog(capacity=5)
    other.load_state_dict(log.state_dict())
    assert other.export()["power"].tolist() == out["power"].tolist()


def test_calibration_cli_errors_are_one_line(tmp_path, capsys):
    from ahc.eval.gate_calibration import main

    assert main([str(tmp_path)]) == 2
    assert capsys.readouterr().out.startswith("error:")
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(compose(), run / ".hydra" / "config.yaml")
    seg = synthetic_log(n=5)
    torch.save(seg, run / "segments.pt")
    assert main([str(run)]) == 2
    assert "too few" in capsys.readouterr().out
    torch.save(synthetic_log(), run / "segments.pt")
    assert main([str(run)]) == 0
    assert "gate.gamma_en=[" in capsys.readouterr().out
    assert main([str(run), "--share", "1.5"]) == 2
    assert capsys.readouterr().out.startswith("error: --share=1.5")
