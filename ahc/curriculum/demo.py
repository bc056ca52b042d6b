"""``ahc curriculum-demo``: the Elo and grid curricula driven by a synthetic learner.

No simulator: a learner whose success probability in a cell falls with speed and rises with
practice (``conf/demo/synthetic.yaml`` defines it), whose matchups reach the curriculum
``demo.settle_delay`` iterations after they are sampled, as training's segments do. Both
curricula train their own copy of it for ``demo.iterations`` iterations; the demo writes the
paper's Fig 3 analogue (marginal of sampled v_x over iterations, per curriculum), Fig 7 right
(command area over iterations), the numbers behind them as CSV, and prints the share of
samples spent on mastered cells.
"""

from __future__ import annotations

import collections
import csv
import math
import pathlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig
from torch import Tensor

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.command_grid import CommandGrid
from ahc.curriculum.factory import (
    VELOCITY_STREAM,
    build_grid,
    build_payload_curriculum,
    elo_schedule,
    segment_iterations,
    velocity_curriculum_from,
)
from ahc.curriculum.payload import PayloadCurriculum
from ahc.generators import make_generator
from ahc.placement import stream_seed

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

# The learner's generator gets its own stream of the run's seed, the stand-in gate another.
LEARNER_STREAM = 2
GATE_STREAM = 3


class SyntheticLearner:
    """Per-cell success probability Φ((b + G·log(1 + x_c/X) − d_c) / T) (see the demo config).

    Φ, the normal CDF, rather than a logistic: its Gaussian tail makes a command well beyond the
    learner's skill a near-certain loss, as a fall or a failed gate is in training, so that
    neighbour expansion follows skill instead of lucky wins.

    ``x_c`` is the practice of cell c: its matchups plus ``spill`` of each neighbour's, each
    weighted by 4p(1 − p) when ``informative_practice`` is on, decayed by ``forgetting`` per
    iteration. Difficulty d_c = |v_x|/D_x + |ω_z|/D_z at the cell centre, plus
    ``payload_cost`` per kg of the matchup's payload. ``ceiling_vx`` (None: no ceiling) caps the
    skill at the level that wins half the matchups at that v_x straight ahead (0 kg): a robot
    that practice cannot take past its top speed.
    """

    def __init__(self, grid: CommandGrid, learner: DictConfig, *, seed: int):
        self.grid = grid
        c = grid.centres
        self.difficulty = c[:, 0].abs() / learner.difficulty_vx + c[:, 1].abs() / learner.difficulty_wz
        self.base, self.gain = float(learner.base_skill), float(learner.learning_gain)
        self.scale, self.temperature = float(learner.practice_scale), float(learner.temperature)
        self.spill, self.forgetting = float(learner.spill), float(learner.forgetting)
        self.payload_cost = float(learner.payload_cost)
        ceiling = learner.get("ceiling_vx")
        self.max_skill = (
            math.inf if ceiling is None else float(ceiling) / float(learner.difficulty_vx) - self.base
        )
        self.informative = bool(learner.informative_practice)
        self.practice = torch.zeros(grid.n_cells, dtype=torch.float64, device=grid.device)
        self.generator = make_generator(seed, grid.device)
        # Neighbour weights of the 3×3 block: 1 for the cell itself, `spill` for the others.
        centre = torch.zeros_like(grid.block_mask)
        centre[:, grid.block_mask.shape[1] // 2] = True
        self._spread = torch.where(centre, 1.0, self.spill).double() * grid.block_mask

    def _skill(self, practice: Tensor) -> Tensor:
        return (self.gain * torch.log1p(practice / self.scale)).clamp(max=self.max_skill)

    def success_probability(self, payload_kg: Tensor | float = 0.0) -> Tensor:
        """(n_cells,) success probability at one payload, or (n,) per cell of ``cell_idx``."""
        skill = self.base + self._skill(self.practice)
        return torch.special.ndtr(
            (skill - self.difficulty - self.payload_cost * payload_kg) / self.temperature
        )

    def play(self, cell_idx: Tensor, payload_kg: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """One matchup per entry (each with its payload, kg): (success (n,) bool, the success
        probability each had)."""
        skill = self.base + self._skill(self.practice[cell_idx])
        load = 0.0 if payload_kg is None else self.payload_cost * payload_kg.double()
        p = torch.special.ndtr((skill - self.difficulty[cell_idx] - load) / self.temperature)
        won = torch.rand(p.shape, generator=self.generator, dtype=torch.float64, device=p.device) < p
        return won, p

    def learn(self, cell_idx: Tensor, p: Tensor) -> None:
        """Practice from matchups on ``cell_idx`` whose success probabilities were ``p``."""
        g = self.grid
        self.practice *= 1.0 - self.forgetting
        # 4p(1 − p): the outcome's variance, 1 at even odds, 0 for a sure win or a sure loss.
        value = 4.0 * p * (1.0 - p) if self.informative else torch.ones_like(p)
        spread = self._spread[cell_idx] * value[:, None]
        self.practice.index_add_(0, g.block[cell_idx].reshape(-1), spread.reshape(-1))


@dataclass
class Trace:
    """Per-iteration record of one curriculum's run."""

    name: str
    vx_counts: list[Tensor] = field(default_factory=list)
    area: list[float] = field(default_factory=list)
    mastered_share: list[float] = field(default_factory=list)
    hopeless_share: list[float] = field(default_factory=list)
    mastered_area: list[float] = field(default_factory=list)
    mean_win_rate: list[float] = field(default_factory=list)
    policy_rating: list[float] = field(default_factory=list)
    max_vx: list[float] = field(default_factory=list)
    payload_stage: list[int] = field(default_factory=list)
    payload_win_stat: list[float] = field(default_factory=list)

    def final_mastered_share(self, fraction: float) -> float:
        return _tail_mean(self.mastered_share, fraction)

    def final_hopeless_share(self, fraction: float) -> float:
        return _tail_mean(self.hopeless_share, fraction)

    def mean_area(self) -> float:
        return sum(self.area) / len(self.area)


def _tail_mean(values: list[float], fraction: float) -> float:
    tail = max(1, round(len(values) * fraction))
    return sum(values[-tail:]) / tail


@dataclass
class DemoResult:
    traces: dict[str, Trace]
    out: pathlib.Path
    files: list[pathlib.Path]
    final_fraction: float

    def summary_rows(self) -> list[dict[str, float | str]]:
        return [
            {
                "curriculum": t.name,
                "final_mastered_share": t.final_mastered_share(self.final_fraction),
                "final_hopeless_share": t.final_hopeless_share(self.final_fraction),
                "final_area": t.area[-1],
                "mean_area": t.mean_area(),
                "final_mastered_area": t.mastered_area[-1],
                "max_vx": t.max_vx[-1],
            }
            for t in self.traces.values()
        ]


def _label(cur: VelocityCurriculum, taken: set[str]) -> str:
    label = cur.name if cur.name not in taken else f"{cur.name} (baseline)"
    taken.add(label)
    return label


def simulate(
    cur: VelocityCurriculum,
    learner: SyntheticLearner,
    demo: DictConfig,
    edges: Tensor,
    label: str,
    tick,
    payload: PayloadCurriculum | None = None,
    *,
    delay: int = 0,
    seed: int = 0,
) -> Trace:
    """Drive one curriculum with its learner for ``demo.iterations`` iterations; ``payload``
    draws each matchup's payload and steps from the curriculum's saturation (Eq 10). Matchups
    reach the curriculum ``delay`` iterations after they are sampled; ``demo.gate_share`` of the
    won ones are lost instead (``seed``: that draw's)."""
    trace = Trace(label)
    n, cell_area, threshold = int(demo.envs_per_iteration), cur.grid.cell_area, float(demo.mastered)
    # Matchups sampled now reach the curriculum `delay` iterations later, as a training
    # segment's verdict comes when the segment ends; the learner practises meanwhile.
    pending: collections.deque[tuple[Tensor, Tensor]] = collections.deque()
    share = float(demo.get("gate_share", 0.0))
    gate = make_generator(seed, cur.device)
    for _ in range(int(demo.iterations)):
        idx, cmd = cur.sample(n)
        won, p = learner.play(idx, None if payload is None else payload.sample(n))
        if share > 0:
            # The energy gate's stand-in: the learner has no energy, so a tracked matchup is
            # rejected at random, as the `follow` gate rejects its share of every band.
            won = won & (torch.rand(n, generator=gate, dtype=torch.float64, device=won.device) >= share)
        pending.append((idx, won))
        if len(pending) > delay:
            cur.record(*pending.popleft())
        learner.learn(idx, p)
        cur.update()
        s = cur.summary()
        if payload is not None:
            payload.step(s, cur.last_batch())
            trace.payload_stage.append(payload.stage)
            trace.payload_win_stat.append(payload.status()["payload_win_stat"])
        bins = (torch.bucketize(cmd[:, 0].double().cpu(), edges, right=True) - 1).clamp_(0, len(edges) - 2)
        trace.vx_counts.append(torch.bincount(bins, minlength=len(edges) - 1).double())
        trace.area.append(float(s["active_area"]))
        trace.mastered_share.append(float((p > threshold).double().mean()))
        trace.hopeless_share.append(float((p < 1.0 - threshold).double().mean()))
        trace.mastered_area.append(float((learner.success_probability() > threshold).sum()) * cell_area)
        trace.mean_win_rate.append(float(s["mean_win_rate"]))
        trace.policy_rating.append(float(s["policy_rating"]))
        trace.max_vx.append(float(s["max_vx"]))
        tick()
    return trace


def demo_delay(cfg: DictConfig) -> int:
    """``demo.settle_delay`` in iterations (``segment``: the preset's, as training's)."""
    d = cfg.demo.settle_delay
    return segment_iterations(cfg) if d == "segment" else int(d)


def _write_csv(
    out: pathlib.Path, traces: dict[str, Trace], edges: Tensor, rows: Tensor
) -> list[pathlib.Path]:
    curves = out / "curves.csv"
    with curves.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "iteration",
                "curriculum",
                "active_area",
                "mastered_share",
                "mastered_area",
                "mean_win_rate",
                "policy_rating",
                "max_vx",
                "payload_stage",
                "payload_win_stat",
            ]
        )
        for t in traces.values():
            staged = len(t.payload_stage) == len(t.area)
            for i in range(len(t.area)):
                w.writerow(
                    [
                        i + 1,
                        t.name,
                        t.area[i],
                        t.mastered_share[i],
                        t.mastered_area[i],
                        t.mean_win_rate[i],
                        t.policy_rating[i],
                        t.max_vx[i],
                        t.payload_stage[i] if staged else "",
                        t.payload_win_stat[i] if staged else "",
                    ]
                )
    marginal = out / "vx_marginal.csv"
    with marginal.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["curriculum", "iteration_start", "iteration_end", "vx_low", "vx_high", "share"])
        for t in traces.values():
            heat = _heat(t, rows)
            for r in range(heat.shape[0]):
                for b in range(heat.shape[1]):
                    w.writerow(
                        [
                            t.name,
                            int(rows[r]) + 1,
                            int(rows[r + 1]),
                            float(edges[b]),
                            float(edges[b + 1]),
                            float(heat[r, b]),
                        ]
                    )
    return [curves, marginal]


def _heat(trace: Trace, rows: Tensor) -> Tensor:
    """(n_rows, n_bins): share of the samples of each block of iterations in each v_x bin."""
    counts = torch.stack(trace.vx_counts)
    blocks = torch.stack([counts[int(a) : int(b)].sum(0) for a, b in zip(rows[:-1], rows[1:], strict=True)])
    return blocks / blocks.sum(1, keepdim=True).clamp(min=1)


def _plot(
    out: pathlib.Path,
    traces: dict[str, Trace],
    edges: Tensor,
    rows: Tensor,
    demo: DictConfig,
    grid: CommandGrid,
) -> list[pathlib.Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style: dict[RcKeyType, Any] = {
        "font.size": 9,
        "axes.titlesize": 10,
        "axes.labelsize": 9,
        "savefig.dpi": 200,
        "axes.spines.top": False,
        "axes.spines.right": False,
    }
    files = []
    with plt.rc_context(style):
        heats = {k: _heat(t, rows) for k, t in traces.items()}
        vmax = max(float(h.max()) for h in heats.values())
        fig, axes = plt.subplots(
            1, len(traces), figsize=(3.4 * len(traces) + 0.8, 3.0), sharey=True, constrained_layout=True
        )
        for ax, (name, heat) in zip(axes, heats.items(), strict=True):
            mesh = ax.pcolormesh(
                rows.numpy(),
                edges.numpy(),
                heat.T.numpy(),
                cmap="magma",
                vmin=0.0,
                vmax=vmax,
                shading="flat",
                rasterized=True,
            )
            ax.set_title(f"{name}")
            ax.set_xlabel("iteration")
            ax.set_xlim(0, int(rows[-1]))
            ax.set_ylim(float(grid.vx_edges[0]), float(grid.vx_edges[-1]))
        axes[0].set_ylabel(r"sampled $v_x^{cmd}$ (m/s)")
        cbar = fig.colorbar(mesh, ax=axes, shrink=0.9, pad=0.02)
        cbar.set_label(f"share of samples per {float(demo.vx_bin):g} m/s")
        fig.suptitle("Marginal distribution of sampled $v_x$ (cf. paper Fig 3)", fontsize=10)
        path = out / "fig3_velocity_sampling.png"
        fig.savefig(path)
        plt.close(fig)
        files.append(path)

        fig, (ax_a, ax_m) = plt.subplots(1, 2, figsize=(7.2, 2.8), constrained_layout=True)
        colours = dict(zip(traces, ("#c0392b", "#2c3e50", "#7f8c8d"), strict=False))
        total = grid.n_cells * grid.cell_area
        for name, t in traces.items():
            it = range(1, len(t.area) + 1)
            ax_a.plot(it, t.area, color=colours[name], lw=1.6, label=f"{name}: command area")
            ax_a.plot(
                it, t.mastered_area, color=colours[name], lw=1.0, ls="--", label=f"{name}: mastered area"
            )
            ax_m.plot(
                it, _smooth(t.mastered_share, int(rows[1] - rows[0])), color=colours[name], lw=1.4, label=name
            )
            # Payload stage changes (Eq 10 saturation), one dotted line each.
            for i in range(1, len(t.payload_stage)):
                if t.payload_stage[i] != t.payload_stage[i - 1]:
                    ax_a.axvline(i + 1, color=colours[name], lw=0.8, ls=":")
                    ax_a.text(i + 1, total * 0.02, f" {t.payload_stage[i]}", color=colours[name], fontsize=6)
        ax_a.axhline(total, color="0.6", lw=0.8, ls=":")
        ax_a.set(
            xlabel="iteration",
            ylabel=r"area (m/s $\cdot$ rad/s)",
            title="Command area (cf. paper Fig 7 right)",
            ylim=(0, total * 1.05),
        )
        ax_m.set(
            xlabel="iteration",
            ylabel="share",
            title=f"Samples on mastered cells (p > {float(demo.mastered):g})",
            ylim=(0, 1),
        )
        ax_a.legend(frameon=False, fontsize=7, loc="lower right")
        ax_m.legend(frameon=False, fontsize=8)
        path = out / "fig7_command_area.png"
        fig.savefig(path)
        plt.close(fig)
        files.append(path)
    return files


def _smooth(values: list[float], width: int) -> list[float]:
    """Trailing mean over ``width`` iterations (the per-iteration share is a noisy proportion)."""
    x = torch.tensor(values, dtype=torch.float64)
    c = torch.cat([torch.zeros(1, dtype=torch.float64), x.cumsum(0)])
    i = torch.arange(1, len(values) + 1)
    lo = (i - max(1, width)).clamp(min=0)
    return ((c[i] - c[lo]) / (i - lo)).tolist()


def run_demo(cfg: DictConfig, *, console=None, progress: bool = True) -> DemoResult:
    """Run the demo on a composed config with ``+demo=synthetic``; returns the traces and files."""
    # Tensors of a few hundred entries: intra-op threads only add hand-offs, and on a busy
    # machine their spin-waits made the demo ~15× slower. Restored afterwards.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _run_demo(cfg, console=console, progress=progress)
    finally:
        torch.set_num_threads(threads)


def _run_demo(cfg: DictConfig, *, console, progress: bool) -> DemoResult:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    console = console or Console()
    demo = cfg.demo
    grid = build_grid(cfg, torch.device("cpu"))
    out = pathlib.Path(str(demo.out))
    out.mkdir(parents=True, exist_ok=True)
    seed = stream_seed(cfg.seed, VELOCITY_STREAM)
    schedule = elo_schedule(cfg.curriculum, cfg) if cfg.curriculum.name == "elo" else None
    curricula = [
        velocity_curriculum_from(cfg.curriculum, grid, seed=seed, schedule=schedule),
        velocity_curriculum_from(demo.baseline, grid, seed=seed),
    ]
    delay = demo_delay(cfg)
    vx_lo, vx_hi = float(grid.vx_edges[0]), float(grid.vx_edges[-1])
    n_bins = max(1, round((vx_hi - vx_lo) / float(demo.vx_bin)))
    edges = torch.linspace(vx_lo, vx_hi, n_bins + 1, dtype=torch.float64)
    iterations = int(demo.iterations)
    rows = torch.linspace(0, iterations, min(int(demo.rows), iterations) + 1).round().long()

    traces: dict[str, Trace] = {}
    taken: set[str] = set()
    columns = (TextColumn("{task.description:<18}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console, disable=not progress, transient=False) as bar:
        for cur in curricula:
            label = _label(cur, taken)
            task = bar.add_task(label, total=iterations)
            learner = SyntheticLearner(grid, demo.learner, seed=stream_seed(cfg.seed, LEARNER_STREAM))
            # Eq 10's c scaled by the stand-in gate's share, as training's by its gate's.
            payload = build_payload_curriculum(cfg, torch.device("cpu"), gate_share=float(demo.gate_share))
            traces[label] = simulate(
                cur, learner, demo, edges, label, lambda t=task: bar.advance(t), payload,
                delay=delay, seed=stream_seed(cfg.seed, GATE_STREAM),
            )  # fmt: skip

    files = _write_csv(out, traces, edges, rows) + _plot(out, traces, edges, rows, demo, grid)
    result = DemoResult(traces, out, files, float(demo.final_fraction))

    table = Table(title=f"curriculum demo: {iterations} iterations × {int(demo.envs_per_iteration)} matchups")
    table.add_column("curriculum")
    last = f"(last {float(demo.final_fraction):.0%})"
    table.add_column(f"share on mastered cells\n{last}", justify="right")
    table.add_column(f"on hopeless cells\n{last}", justify="right")
    table.add_column("command area\nfinal / mean", justify="right")
    table.add_column("mastered area\nfinal", justify="right")
    table.add_column("max sampled v_x", justify="right")
    for row in result.summary_rows():
        table.add_row(
            str(row["curriculum"]),
            f"{row['final_mastered_share']:.1%}",
            f"{row['final_hopeless_share']:.1%}",
            f"{row['final_area']:.2f} / {row['mean_area']:.2f}",
            f"{row['final_mastered_area']:.2f}",
            f"{row['max_vx']:.2f} m/s",
        )
    console.print(table)
    console.print(
        f"mastered: learner success probability > {float(demo.mastered):g}, hopeless: < "
        f"{1 - float(demo.mastered):.2g}; area in m/s·rad/s (grid total {grid.n_cells * grid.cell_area:g})"
    )
    for path in files:
        console.print(f"wrote {path}")
    return result
