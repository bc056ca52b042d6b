"""Energy-gate calibration from a segment log (ahc.eval.gate_calibration, ahc.curriculum.gate.SegmentLog)."""

import torch
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.curriculum.gate import SIGNALS, SegmentLog
from ahc.eval.gate_calibration import BANDS, calibrate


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


def test_calibration_recovers_the_power_law_and_rejects_the_asked_share_at_every_speed():
    cfg = compose()
    seg = synthetic_log()
    # Falls and untracked segments are not what the energy term decides.
    seg["fell"][:100] = 1
    seg["r_vx"][100:200] = 0.5
    # Judged against the uncalibrated factors the gate started from (λ_z = 1, ε = 0.1).
    gate = OmegaConf.merge(cfg.gate, {"lambda_x": 1.0, "lambda_z": 1.0, "epsilon": 0.1, "gamma_en": 0.35})
    out = calibrate(seg, gate, cfg.success, quantile=0.5)
    assert out["tracked"] == 3800
    f = out["fit"]
    assert (
        abs(f["a"] - 0.3 * 1.02) < 0.03
        and abs(f["b"] - 0.6 * 1.02) < 0.03
        and abs(f["c"] - 0.2 * 1.02) < 0.03
    )
    p = out["proposed"]
    assert abs(p["epsilon"] - 0.5) < 0.06 and abs(p["lambda_z"] - 1 / 3) < 0.05 and p["lambda_x"] == 1.0
    # γ_en is the lowest band's median: that band loses half, none loses more.
    bands = out["bands"]
    assert len(bands) == len(BANDS) - 1
    assert abs(max(b["rejected_proposed"] for b in bands) - 0.5) < 0.01
    assert 0.4 < out["rejected_proposed"] <= 0.5
    # The proposed factors judge every speed band alike; the defaults (ε = 0.1, λ_z = 1) do not.
    assert all(0.35 < b["rejected_proposed"] < 0.65 for b in bands)
    spread = {
        k: max(b[k] for b in bands) - min(b[k] for b in bands)
        for k in ("rejected_current", "rejected_proposed")
    }
    assert spread["rejected_proposed"] < 0.05
    # Eq 12 with ε = 0.1 allows a slow segment far less than its standing power: it is the slow
    # segments the default factors reject.
    assert bands[0]["rejected_current"] > 5 * max(bands[-1]["rejected_current"], 0.01)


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
    assert "gate.gamma_en=" in capsys.readouterr().out
