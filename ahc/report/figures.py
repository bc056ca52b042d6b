"""The report's PNG figures, analogues of the paper's Figs 3, 5, 6 and 7.

Drawn without pyplot, so the report needs no display and keeps the caller's matplotlib backend.
"""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ahc.report import aggregate
from ahc.report.paper import AHC, AHC_WO, WTW
from ahc.report.variants import Variant

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.typing import RcKeyType

# The paper's variants keep one colour in every figure; others take the next free ones.
PAPER_COLOURS = {AHC: "#c0392b", AHC_WO: "#e67e22", WTW: "#2471a3"}
OTHER_COLOURS = ("#27ae60", "#8e44ad", "#7f8c8d", "#16a085", "#d35400", "#2c3e50", "#b7950b")
STYLE: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
}
BAND_ALPHA = 0.2  # mean ± std bands: visible, lines stay readable through them
FAIL_MARKER = "x"
# Heatmaps write each cell's value while they stay legible at the figure's width.
MAX_ANNOTATED_COLUMNS = 14
# Failure crosses of different variants at one payload sit this fraction of the x range apart.
FAIL_DODGE = 0.012
# Fig 3's colour scale tops out at this percentile of all shares (see fig3_velocity_sampling).
SHARE_PERCENTILE = 99.0
FAILED_CELL = "0.88"  # light grey: a failed condition has no RMSE to colour
PANEL_W, PANEL_H = 4.2, 2.6  # inches per panel


def colours(variants: list[Variant]) -> dict[str, str]:
    out, free = {}, iter(OTHER_COLOURS * (len(variants) // len(OTHER_COLOURS) + 1))
    for v in variants:
        out[v.name] = PAPER_COLOURS.get(v.name) or next(free)
    return out


def _no_data(ax, text: str) -> None:
    ax.set_axis_off()
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4", wrap=True)


def _with_style(draw):
    """Run ``draw`` under STYLE: rcParams apply when artists are created, not when saved."""

    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return draw(*args, **kwargs)

    wrapper.__doc__, wrapper.__name__ = draw.__doc__, draw.__name__
    return wrapper


def _band(ax, x, mean, std, colour, label, **kw):
    (line,) = ax.plot(x, mean, color=colour, label=label, lw=1.6, **kw)
    std = np.nan_to_num(np.asarray(std, dtype=float), nan=0.0)
    ax.fill_between(x, mean - std, mean + std, color=colour, alpha=BAND_ALPHA, lw=0)
    return line


def _fig(w: float, h: float) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


def _save(fig: Figure, path: pathlib.Path, dpi: int) -> None:
    fig.savefig(path, dpi=dpi, facecolor="white")


@_with_style
def fig3_velocity_sampling(variants: list[Variant], path: pathlib.Path, dpi: int) -> None:
    """Share of sampled v_x per training window, one heatmap per variant (paper Fig 3)."""
    maps = {v.name: aggregate.sampling_heatmap(v) for v in variants}
    data = {k: d for k, d in maps.items() if d is not None}
    fig = _fig(PANEL_W * 1.6, max(1, len(data)) * PANEL_H * 0.9)
    if not data:
        _no_data(fig.add_subplot(), "no curriculum snapshots found")
        _save(fig, path, dpi)
        return
    axes = fig.subplots(len(data), 1, sharex=True, squeeze=False)[:, 0]
    # One colour scale for all panels, topped at a high percentile: the first windows sample one
    # or two cells and would otherwise wash out the rest of the picture.
    shares = np.concatenate([d.share.ravel() for d in data.values()])
    vmax = float(np.nanpercentile(shares, SHARE_PERCENTILE)) if np.isfinite(shares).any() else 1.0
    vmax = vmax if vmax > 0 else 1.0
    for ax, (name, hm) in zip(axes, data.items(), strict=True):
        vx_edges = hm.vx_edges
        mesh = ax.pcolormesh(
            hm.it_edges, vx_edges, hm.share.T, cmap="magma", vmin=0.0, vmax=vmax, shading="flat"
        )
        variant = next(v for v in variants if v.name == name)
        for stage, it in aggregate.stage_changes(variant).items():
            ax.axvline(it, color="white", ls="--", lw=0.9, alpha=0.8)
            ax.text(
                it,
                vx_edges[-1],
                f" stage {stage}",
                color="white",
                va="top",
                ha="left",
                fontsize=7,
                clip_on=True,
            )
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{name}  ({len(variant.runs)} run{'s' * (len(variant.runs) > 1)})", loc="left")
        ax.set_ylabel(r"$v_x^{cmd}$ (m/s)")
        ax.grid(False)
    axes[-1].set_xlabel("training iteration")
    fig.colorbar(mesh, ax=list(axes), label="share of sampled commands", shrink=0.9, extend="max")
    _save(fig, path, dpi)


def _fail_marks(ax, x, colour, slot: int = 0, slots: int = 1) -> None:
    """Failed conditions: crosses on the x axis (the paper's ×), side by side per variant."""
    if len(x):
        x = np.asarray(x, dtype=float)
        span = max(float(np.ptp(x)) if len(x) > 1 else 0.0, 1.0)
        x = x + (slot - (slots - 1) / 2) * FAIL_DODGE * span
        ax.plot(x, np.zeros(len(x)), FAIL_MARKER, color=colour, ms=6, mew=1.5, clip_on=False, zorder=5)


# Payloads shown past the heaviest any variant carried, where the grid goes on far beyond it.
FAILED_TAIL_KG = 5.0


def _shown_end(max_speed: pd.DataFrame) -> float | None:
    """An evaluation with no ceiling runs on far past what any policy carries (to 60 kg): Fig 5
    ends a few kg past the heaviest payload carried and says every heavier one failed. None:
    the whole grid is shown."""
    carried = max_speed.loc[~max_speed["failed"].astype(bool), "payload_kg"]
    top = float(max_speed["payload_kg"].max())
    if carried.empty or top <= float(carried.max()) + FAILED_TAIL_KG:
        return None
    return float(carried.max()) + FAILED_TAIL_KG


@_with_style
def fig5_agility(
    variants: list[Variant],
    max_speed: pd.DataFrame,
    tracking: pd.DataFrame,
    path: pathlib.Path,
    dpi: int,
    moving_speed: float,
) -> None:
    """Top: max forward speed vs payload (mean ± std over seeds, × where most trials did not
    sustain ``moving_speed``).
    Bottom: tracking RMSE over (v_x^cmd, payload), one heatmap per variant (paper Fig 5)."""
    col = colours(variants)
    names = [v.name for v in variants if v.name in set(tracking["variant"])]
    ncol = max(1, len(names))
    fig = _fig(max(PANEL_W * 1.5, PANEL_W * 0.95 * ncol), PANEL_H * 2.3)
    # The stubs type subfigures() as one SubFigure or an array, whatever the grid: two here.
    top, bottom = fig.subfigures(2, 1, height_ratios=[1, 1.15])  # type: ignore[misc]
    ax = top.subplots()
    if max_speed.empty:
        _no_data(ax, "no max_speed.csv results (run `ahc eval`)")
    else:
        end = _shown_end(max_speed)
        for i, v in enumerate(variants):
            t = max_speed[max_speed["variant"] == v.name].sort_values("payload_kg")
            if t.empty:
                continue
            ok = t[~t["failed"]]
            _band(
                ax,
                ok["payload_kg"],
                ok["max_speed_mean"],
                ok["max_speed_std"],
                col[v.name],
                v.name,
                marker="o",
                ms=3,
            )
            fails = t.loc[t["failed"], "payload_kg"]
            _fail_marks(ax, fails if end is None else fails[fails <= end], col[v.name], i, len(variants))
        ax.set_xlabel("payload (kg)")
        ax.set_ylabel("max forward speed (m/s)")
        ax.set_ylim(bottom=0)
        if end is not None:
            top_kg = float(max_speed["payload_kg"].max())
            ax.annotate(f"× every payload on to {top_kg:g} kg", xy=(0.99, 0.1), xycoords="axes fraction",
                        ha="right", fontsize="small", color="0.35")  # fmt: skip
        ax.legend(frameon=False, ncol=min(4, len(variants)))
        ax.set_title(
            f"Maximum forward velocity  (×: most trials never sustained {moving_speed:g} m/s)", loc="left"
        )
    if not names:
        _no_data(bottom.subplots(), "no tracking.csv results (run `ahc eval`)")
    else:
        axes = bottom.subplots(1, ncol, sharey=True, squeeze=False)[0]
        finite = tracking.loc[~tracking["failed"].astype(bool), "rmse_mean"].to_numpy(dtype=float)
        vmax = float(np.nanmax(finite)) if np.isfinite(finite).any() else 1.0
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad=FAILED_CELL)
        for ax, name in zip(axes, names, strict=True):
            t = tracking[tracking["variant"] == name]
            rmse = t.pivot(index="vx_cmd", columns="payload_kg", values="rmse_mean")
            failed = t.pivot(index="vx_cmd", columns="payload_kg", values="failed").astype(bool)
            shown = np.where(failed.to_numpy(), np.nan, rmse.to_numpy(dtype=float))
            im = ax.imshow(
                np.ma.masked_invalid(shown),
                origin="lower",
                aspect="auto",
                cmap=cmap,
                vmin=0.0,
                vmax=vmax if vmax > 0 else 1.0,
            )
            _ticks(ax, rmse.columns, rmse.index)
            annotate = rmse.shape[1] <= MAX_ANNOTATED_COLUMNS
            for (i, j), value in np.ndenumerate(rmse.to_numpy(dtype=float)):
                if failed.iloc[i, j]:
                    ax.text(j, i, "×", ha="center", va="center", color="0.35", fontsize=10, weight="bold")
                elif annotate and np.isfinite(value):
                    dark = value > 0.6 * im.norm.vmax
                    ax.text(
                        j, i, f"{value:.2f}", ha="center", va="center", fontsize=6, color="k" if dark else "w"
                    )
            ax.set_title(name, loc="left")
            ax.set_xlabel("payload (kg)")
            ax.grid(False)
        axes[0].set_ylabel(r"$v_x^{cmd}$ (m/s)")
        bottom.colorbar(im, ax=list(axes), label="tracking RMSE (m/s)", shrink=0.95)
    _save(fig, path, dpi)


def _ticks(ax, columns, index) -> None:
    ax.set_xticks(range(len(columns)), [f"{c:g}" for c in columns], fontsize=7)
    ax.set_yticks(range(len(index)), [f"{i:g}" for i in index], fontsize=7)
    step = max(1, len(columns) // MAX_ANNOTATED_COLUMNS + 1)
    for k, lab in enumerate(ax.get_xticklabels()):
        lab.set_visible(k % step == 0)


@_with_style
def fig6_energy(variants: list[Variant], energy: pd.DataFrame, speeds, path: pathlib.Path, dpi: int) -> None:
    """CoT (top) and power (bottom) vs payload at each energy speed, mean ± std (paper Fig 6)."""
    col = colours(variants)
    present = sorted(set(energy["vx_cmd"].round(aggregate.KEY_DECIMALS))) if len(energy) else []
    cols = [s for s in speeds if any(np.isclose(s, present))] or present
    fig = _fig(PANEL_W * max(1, len(cols) or len(speeds)) * 0.85, PANEL_H * 1.9)
    if not cols:
        _no_data(fig.add_subplot(), "no energy.csv results (run `ahc eval`)")
        _save(fig, path, dpi)
        return
    axes = fig.subplots(2, len(cols), sharex=True, squeeze=False)
    for j, speed in enumerate(cols):
        at = energy[np.isclose(energy["vx_cmd"], speed)]
        for row, (metric, label) in enumerate((("cot", "CoT"), ("power_w", "power (W)"))):
            ax = axes[row, j]
            for i, v in enumerate(variants):
                t = at[at["variant"] == v.name].sort_values("payload_kg")
                if t.empty:
                    continue
                ok = t[~t["failed"]]
                ax.errorbar(
                    ok["payload_kg"],
                    ok[f"{metric}_mean"],
                    yerr=np.nan_to_num(ok[f"{metric}_std"].to_numpy(dtype=float)),
                    color=col[v.name],
                    label=v.name,
                    marker="o",
                    ms=3,
                    lw=1.4,
                    capsize=2,
                )
                _fail_marks(ax, t.loc[t["failed"], "payload_kg"], col[v.name], i, len(variants))
            ax.set_ylim(bottom=0)
            if j == 0:
                ax.set_ylabel(label)
            if row == 0:
                ax.set_title(rf"$v_x^{{cmd}}$ = {speed:g} m/s", loc="left")
            else:
                ax.set_xlabel("payload (kg)")
    _figure_legend(fig, axes.ravel())
    _save(fig, path, dpi)


@_with_style
def fig7_training(variants: list[Variant], training: pd.DataFrame, path: pathlib.Path, dpi: int) -> None:
    """Mean episode return and command area vs iteration, mean ± std over seeds (paper Fig 7)."""
    col = colours(variants)
    fig = _fig(PANEL_W * 2, PANEL_H * 1.1)
    axes = fig.subplots(1, 2)
    if training.empty:
        for ax in axes:
            _no_data(ax, "no training metrics")
        _save(fig, path, dpi)
        return
    panels = (("reward", "mean episode return"), ("command_area", "command area (m/s · rad/s)"))
    for ax, (metric, label) in zip(axes, panels, strict=True):
        for v in variants:
            t = training[training["variant"] == v.name]
            if t[f"{metric}_mean"].notna().any():
                _band(ax, t["iteration"], t[f"{metric}_mean"], t[f"{metric}_std"], col[v.name], v.name)
        ax.set_xlabel("training iteration")
        ax.set_ylabel(label)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if not ax.lines:
            ax.text(
                0.5,
                0.5,
                f"no finite {label} yet",
                ha="center",
                va="center",
                transform=ax.transAxes,
                color="0.4",
            )
    _figure_legend(fig, axes)
    _save(fig, path, dpi)


def _figure_legend(fig: Figure, axes) -> None:
    """One legend above all panels (per-panel legends would hide data)."""
    handles: dict[str, Artist] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    if handles:
        fig.legend(
            list(handles.values()),
            list(handles),
            loc="outside upper center",
            ncol=len(handles),
            frameon=False,
        )
