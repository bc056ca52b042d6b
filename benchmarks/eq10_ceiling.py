"""Eq 10's win-rate side against the robot's capability, on the synthetic learner of `ahc curriculum-demo`.

usage: python benchmarks/eq10_ceiling.py [--seeds 3] [--iterations 3000] [--matchups 394]
       python benchmarks/eq10_ceiling.py --hold   # a slow learner: held while it improves?

The study_v2 settings: K auto, ΔT 200, the stand-in gate at a 0.1 share (c scaled to 0.45), the
settle delay of training. Per capability ceiling (`demo.learner.ceiling_vx`: none, 3 and 1.5 m/s)
and per statistic driving the stages (`payload.advance.statistic`), over seeds: the iteration at
which Eq 10's ε test first holds (window filled), each statistic's value there and 500
iterations later (all computed on the same run, the driving one's in the stage column), and the
stage changes. "core p": the learner's mean success probability (0 kg) over the cells it can
win at its ceiling (p > 0.5 at its capped skill) at the first stage change, or at the end.

--hold: the same with a learner 100x slower to practise (`practice_scale` 30000) under the 1.5
m/s ceiling: its frontier stalls while its core is still far from mastered.
"""

import argparse
import sys

import torch
from elo_delay import _span  # this folder is the script's, first on sys.path

from ahc.config import compose
from ahc.curriculum.demo import LEARNER_STREAM, SyntheticLearner, demo_delay, simulate
from ahc.curriculum.factory import (
    VELOCITY_STREAM,
    build_grid,
    build_payload_curriculum,
    elo_schedule,
    velocity_curriculum_from,
)
from ahc.curriculum.options import STAGE_STATISTICS
from ahc.placement import stream_seed

SHADOWS = tuple(s for s in STAGE_STATISTICS if s != "eq10")
LATER = 500  # iterations after ε first holds at which the statistics are read again


class Shadowed:
    """The driving payload curriculum, with the other statistics stepped beside it on the same
    batches (they never change a stage), and the per-iteration saturation record."""

    def __init__(self, driver, shadows):
        self.driver, self.shadows = driver, shadows
        self.stats = {name: [] for name in (driver.statistic, *shadows)}
        self.eps = []

    def sample(self, n):
        return self.driver.sample(n)

    @property
    def stage(self):
        return self.driver.stage

    def status(self):
        return self.driver.status()

    def step(self, summary, batch):
        advanced = self.driver.step(summary, batch)
        self.stats[self.driver.statistic].append(self.driver.win_statistic())
        for name, p in self.shadows.items():
            p.step(summary, batch)
            self.stats[name].append(p.win_statistic())
        # An advance clears the window, so the ε test that allowed it is read as held.
        self.eps.append(advanced or self.driver.saturated()[1])
        return advanced


def run(args, seed: int, ceiling, statistic: str, *overrides):
    base = [
        "+demo=synthetic",
        f"demo.envs_per_iteration={args.matchups}",
        f"demo.iterations={args.iterations}",
        "demo.gate_share=0.1",
        "payload.advance.window=200",
        f"demo.learner.ceiling_vx={'null' if ceiling is None else ceiling}",
        f"seed={seed}",
        *overrides,
    ]
    cfgs = {name: compose([*base, f"payload.advance.statistic={name}"]) for name in SHADOWS}
    cfg = cfgs[statistic]
    grid = build_grid(cfg, "cpu")
    schedule = elo_schedule(cfg.curriculum, cfg)
    cur = velocity_curriculum_from(
        cfg.curriculum, grid, seed=stream_seed(seed, VELOCITY_STREAM), schedule=schedule
    )
    learner = SyntheticLearner(grid, cfg.demo.learner, seed=stream_seed(seed, LEARNER_STREAM))
    share = float(cfg.demo.gate_share)
    payloads = {name: build_payload_curriculum(c, "cpu", gate_share=share) for name, c in cfgs.items()}
    payload = Shadowed(payloads.pop(statistic), payloads)
    # The cells the learner can win at its ceiling, and its progress on them at each iteration.
    capped = learner.max_skill + learner.base
    core = torch.special.ndtr((capped - learner.difficulty) / learner.temperature) > 0.5
    core_p = []

    def tick():
        core_p.append(float(learner.success_probability()[core].mean()))

    edges = torch.linspace(-2.0, 4.0, 61, dtype=torch.float64)
    trace = simulate(
        cur, learner, cfg.demo, edges, statistic, tick, payload, delay=demo_delay(cfg), seed=seed + 100
    )
    return trace, payload, core_p, int(core.sum())


def figures(trace, payload, core_p):
    eps = payload.eps
    first = next((i for i, e in enumerate(eps) if e), None)
    stages = [
        i + 1
        for i in range(1, len(trace.payload_stage))
        if trace.payload_stage[i] != trace.payload_stage[i - 1]
    ]
    at = lambda i: {n: v[i] for n, v in payload.stats.items()} if i is not None and i < len(eps) else {}  # noqa: E731
    later = None if first is None else min(first + LATER, len(eps) - 1)
    change = stages[0] - 1 if stages else len(core_p) - 1
    return {
        "eps": None if first is None else first + 1,
        "at_eps": at(first),
        "later": at(later),
        "end": at(len(eps) - 1),
        "stages": stages,
        "core_p": core_p[change],
        "core_end": core_p[-1],
        "max_vx": trace.max_vx[-1],
        "area": trace.area[-1],
    }


def _fmt(rows, key, name=None, fmt="{:.2f}"):
    return _span([r[key].get(name) if name else r[key] for r in rows], fmt)


def table(args, ceilings, overrides=()):
    head = (
        "ceiling | driving | ε holds at | "
        + " | ".join(f"{n} at ε / +{LATER} / end" for n in SHADOWS)
        + " | max v_x | area | core p at stage 2 (end) | stages"
    )
    print(head)
    for ceiling in ceilings:
        for statistic in SHADOWS:
            rows = []
            for s in range(args.seeds):
                trace, payload, core_p, n_core = run(args, s, ceiling, statistic, *overrides)
                rows.append(figures(trace, payload, core_p))
            stats = " | ".join(
                f"{_fmt(rows, 'at_eps', n)} / {_fmt(rows, 'later', n)} / {_fmt(rows, 'end', n)}"
                for n in SHADOWS
            )
            cells = [
                "none" if ceiling is None else ceiling, statistic, _fmt(rows, "eps", fmt="{:.0f}"), stats,
                _fmt(rows, "max_vx"), _fmt(rows, "area", fmt="{:.1f}"),
                f"{_fmt(rows, 'core_p')} ({_fmt(rows, 'core_end')}; {n_core} cells)",
                "; ".join("/".join(map(str, r["stages"])) or "none" for r in rows),
            ]  # fmt: skip
            print(" | ".join(map(str, cells)), flush=True)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for flag, default in (("--seeds", 3), ("--iterations", 3000), ("--matchups", 394)):
        p.add_argument(flag, type=int, default=default)
    p.add_argument("--hold", action="store_true")
    p.add_argument("--ceilings", default="none,3,1.5", help="comma-separated m/s, `none`: no ceiling")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    ceilings = [None if c == "none" else float(c) for c in args.ceilings.split(",")]
    if args.hold:
        table(args, [1.5], ["demo.learner.practice_scale=30000"])
    else:
        table(args, ceilings)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
