"""The Elo update against training's settle delay, on the synthetic learner of `ahc curriculum-demo`.

usage: python benchmarks/elo_delay.py [--seeds 3] [--iterations 3000] [--matchups 394]
       python benchmarks/elo_delay.py --gain        # the loop gain per unit of K (conf: loop_gain)
       python benchmarks/elo_delay.py --gate-share  # the stand-in energy gate's share, at the default K

The table: per Elo update (K, iterations per update) and delay, over seeds, the detrended policy
rating's swing, autocorrelation peak (lag) and whether that is a cycle
(ahc.eval.curriculum_check), the share of samples on mastered cells (p > 0.98) and on hopeless
ones (p < 0.02), the mean command area, the first iteration at which the area reaches 30
m/s·rad/s (of 36), and the payload stage changes. The rating figures are taken after
iteration 500. `auto` is curriculum=elo's K at the study preset's delay.

--gain kicks the policy rating by ±50 points at iteration 1000 without delay and compares with
the same run unkicked (same seed): the kick decays as exp(−g·K·t), and g is the loop gain.
"""

import argparse
import sys

import numpy as np
import torch

from ahc.config import compose
from ahc.curriculum.demo import LEARNER_STREAM, SyntheticLearner, simulate
from ahc.curriculum.factory import (
    VELOCITY_STREAM,
    EloSchedule,
    build_grid,
    build_payload_curriculum,
    elo_schedule,
    segment_iterations,
    velocity_curriculum_from,
)
from ahc.eval import curriculum_check
from ahc.placement import stream_seed

AFTER = 500  # iterations left out of the rating figures (the frontier's first growth)
AREA = 30.0  # m/s·rad/s of the 36 of the grid: "frontier growth" is the iteration reaching it


def _cfg(args, seed, *overrides):
    base = [
        "+demo=synthetic",
        f"demo.envs_per_iteration={args.matchups}",
        f"demo.iterations={args.iterations}",
        f"seed={seed}",
    ]
    return compose([*base, *overrides])


def run(cfg, seed, schedule: EloSchedule | None, delay: int):
    """One run of the Elo curriculum with ``schedule`` (None: the demo's grid baseline)."""
    grid = build_grid(cfg, "cpu")
    node = cfg.curriculum if schedule is not None else cfg.demo.baseline
    cur = velocity_curriculum_from(node, grid, seed=stream_seed(seed, VELOCITY_STREAM), schedule=schedule)
    learner = SyntheticLearner(grid, cfg.demo.learner, seed=stream_seed(seed, LEARNER_STREAM))
    edges = torch.linspace(-2.0, 4.0, 61, dtype=torch.float64)
    payload = build_payload_curriculum(cfg, "cpu", gate_share=float(cfg.demo.gate_share))
    return simulate(cur, learner, cfg.demo, edges, "elo", lambda: None, payload, delay=delay, seed=seed + 100)


def figures(t) -> dict:
    rating = np.array(t.policy_rating[AFTER:])
    c = curriculum_check.rating_cycle(rating) if np.isfinite(rating).all() else None
    area = np.array(t.area)
    stages = [i + 1 for i in range(1, len(t.payload_stage)) if t.payload_stage[i] != t.payload_stage[i - 1]]
    rated = {"swing": None, "ac": None, "lag": None, "cycle": False}
    if c is not None:
        rated = {
            "swing": c["swing"],
            "ac": c["autocorrelation"],
            "lag": c["lag"],
            "cycle": curriculum_check.periodic(c),
        }
    return {
        **rated,
        "mastered": float(np.mean(t.mastered_share)),
        "hopeless": float(np.mean(t.hopeless_share)),
        "mean_area": float(area.mean()),
        "reach": int(np.argmax(area >= AREA)) + 1 if (area >= AREA).any() else None,
        "stages": stages,
    }


def _span(values, fmt="{:.0f}") -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "–"
    lo, hi = min(values), max(values)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}–{fmt.format(hi)}"


def _col(rows, key, fmt="{:.0f}") -> str:
    return _span([r[key] for r in rows], fmt)


def table(args) -> None:
    cfg0 = _cfg(args, 0)
    d = segment_iterations(cfg0)
    auto = elo_schedule(cfg0.curriculum, cfg0)
    settings = [
        ("64, every iteration", EloSchedule(64.0, 1), d),
        ("64, no delay", EloSchedule(64.0, 1), 0),
        ("32", EloSchedule(32.0, 1), d),
        ("16", EloSchedule(16.0, 1), d),
        ("12", EloSchedule(12.0, 1), d),
        ("8", EloSchedule(8.0, 1), d),
        (f"auto ({auto.k:.2f})", auto, d),
        (f"64, every {d} iterations", EloSchedule(64.0, d), d),
        (f"256, every {d} iterations", EloSchedule(256.0, d), d),
        ("grid curriculum (baseline)", None, d),
    ]
    print(f"{args.matchups} matchups per iteration, delay {d} iterations, seeds 0-{args.seeds - 1}")
    head = "K, update | delay | swing | autocorr. (lag) | cycle | mastered | hopeless | mean area | area 30 at | stages"
    print(head)
    for label, schedule, delay in settings:
        rows = [figures(run(_cfg(args, s), s, schedule, delay)) for s in range(args.seeds)]
        col = lambda key, fmt="{:.0f}", rows=rows: _col(rows, key, fmt)  # noqa: E731
        stages = "; ".join("/".join(map(str, r["stages"])) or "–" for r in rows)
        print(
            f"{label} | {delay} | {col('swing')} | {col('ac', '{:.2f}')} ({col('lag')}) | "
            f"{sum(r['cycle'] for r in rows)}/{len(rows)} | {col('mastered', '{:.0%}')} | "
            f"{col('hopeless', '{:.0%}')} | {col('mean_area', '{:.1f}')} | {col('reach')} | {stages}",
            flush=True,
        )


def _kicked(args, k: float, seed: int, kick: float, at: int = 1000, horizon: int = 12) -> np.ndarray:
    """The policy rating's gap to the active tasks' mean for ``horizon`` iterations after a
    ``kick`` at iteration ``at`` (no delay)."""
    cfg = _cfg(args, seed, f"curriculum.k={k}")
    grid = build_grid(cfg, "cpu")
    cur = velocity_curriculum_from(cfg.curriculum, grid, seed=stream_seed(seed, VELOCITY_STREAM))
    learner = SyntheticLearner(grid, cfg.demo.learner, seed=stream_seed(seed, LEARNER_STREAM))
    payload = build_payload_curriculum(cfg, "cpu", gate_share=0.0)
    n, gaps = int(cfg.demo.envs_per_iteration), []
    for it in range(at + horizon):
        if it == at:
            cur.ratings[-1] += kick
            cur._refresh_probabilities()
        idx, _ = cur.sample(n)
        won, p = learner.play(idx, payload.sample(n))
        cur.record(idx, won)
        learner.learn(idx, p)
        cur.update()
        payload.step(cur.summary(), cur.last_batch())
        if it >= at:
            gaps.append(float(cur.ratings[-1] - cur.task_ratings[cur.active].mean()))
    return np.array(gaps)


def _decay(x: np.ndarray, k: float, n: int = 7) -> float:
    """The decay rate per iteration and unit of K of a kick's response over its first n updates."""
    return -np.polyfit(np.arange(n), np.log(np.clip(x[:n], 1e-6, None)), 1)[0] / k


def gain(args) -> None:
    print("K | loop gain g per iteration and unit of K: fit to the mean response (range over seeds)")
    for k in (4.0, 8.0):
        responses = []
        for seed in range(args.seeds):
            base = _kicked(args, k, seed, 0.0)
            responses.append(np.mean([(_kicked(args, k, seed, q) - base) / q for q in (50.0, -50.0)], axis=0))
        each = [_decay(x, k) for x in responses]
        mean = _decay(np.mean(responses, axis=0), k)
        print(f"{k:g} | {mean:.4f} ({min(each):.4f}–{max(each):.4f})", flush=True)


def gate_share(args) -> None:
    cfg0 = _cfg(args, 0)
    d, auto = segment_iterations(cfg0), elo_schedule(cfg0.curriculum, cfg0)
    print(f"K {auto.k:.2f}, delay {d}: a share of the won matchups lost at random (the gate's stand-in)")
    print("share | mastered | hopeless | mean area | area 30 at | stages")
    for q in (0.0, 0.1, 0.25, 0.5):
        rows = [figures(run(_cfg(args, s, f"demo.gate_share={q}"), s, auto, d)) for s in range(args.seeds)]
        col = lambda key, fmt="{:.0f}", rows=rows: _col(rows, key, fmt)  # noqa: E731
        stages = "; ".join("/".join(map(str, r["stages"])) or "none" for r in rows)
        print(
            f"{q:g} | {col('mastered', '{:.0%}')} | {col('hopeless', '{:.0%}')} | "
            f"{col('mean_area', '{:.1f}')} | {col('reach')} | {stages}",
            flush=True,
        )


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--iterations", type=int, default=3000)
    p.add_argument("--matchups", type=int, default=394)
    p.add_argument("--gain", action="store_true")
    p.add_argument("--gate-share", action="store_true")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    if args.gain:
        gain(args)
    elif args.gate_share:
        gate_share(args)
    else:
        table(args)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
