"""The success gate (paper §III-C, Eqs 11–12): per step :meth:`SuccessGate.rewards` and
:meth:`~SuccessGate.accumulate`, at a segment's end :meth:`~SuccessGate.finish`'s win or loss.
The success tests: docs/design.md §2; the energy threshold and its bands: docs/gate.md."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, cast

import torch
from torch import Tensor

from ahc import distributed
from ahc.curriculum.options import ENERGY_STATISTICS, THRESHOLD_RULES
from ahc.inplace import load_into

# Column order of the (n, 3) Eq 11–12 rewards, and the first three of the accumulated signals.
R_VX, R_WZ, R_EN = 0, 1, 2
# Every per-step signal a segment accumulates: Eqs 11–12, the Eq 13 power and measured |v_x|,
# |ω_z| (what Eq 12 divides by: the gate's calibration reads them), then WTW's four kernels.
SIGNALS = (
    "r_vx",
    "r_wz",
    "r_en",
    "power",
    "abs_vx",
    "abs_wz",
    "tracking_lin_vel",
    "tracking_ang_vel",
    "tracking_contacts_shaped_force",
    "tracking_contacts_shaped_vel",
)
POWER, ABS_VX, ABS_WZ = 3, 4, 5
WTW_TERMS = SIGNALS[6:]
WTW_COLUMNS = range(6, len(SIGNALS))


def tracking_reward(measured: Tensor, commanded: Tensor, sigma: float) -> Tensor:
    """Eq 11: exp(−|v − v^cmd| / σ)."""
    return torch.exp(-(measured - commanded).abs() / sigma)


def positive_power(torque: Tensor, joint_velocity: Tensor) -> Tensor:
    """Eq 13 / Eq 12's numerator: Σ_i max(τ_i q̇_i, 0) over the last (joint) axis, in W."""
    return (torque * joint_velocity).clamp(min=0.0).sum(-1)


def energy_reward(
    power: Tensor,
    total_mass: Tensor | float,
    vx: Tensor,
    wz: Tensor,
    *,
    lambda_x: float,
    lambda_z: float,
    epsilon: float,
    gravity: float,
) -> Tensor:
    """Eq 12 with ε added: exp(−P / ((m + m_p)(λ_x|v_x| + λ_z|ω_z| + ε) g)), measured velocities.

    ``total_mass`` is m + m_p (robot plus payload) per env or one number. ε > 0 keeps a robot
    standing still finite; the paper's Eq 12 has none (docs/design.md §2).
    """
    denom = total_mass * (lambda_x * vx.abs() + lambda_z * wz.abs() + epsilon) * gravity
    return torch.exp(-power / denom)


@dataclass(frozen=True)
class GateParams:
    """Constants of Eqs 11–12 and the thresholds (``cfg.success`` and ``cfg.gate``)."""

    sigma_x: float
    sigma_z: float
    gamma_v: float
    gamma_w: float
    gamma_en: float | tuple[float, ...]  # one per band after __post_init__
    in_success: bool
    lambda_x: float
    lambda_z: float
    epsilon: float
    gravity: float
    rule: str = "ahc"
    # WTW's thresholds on its four kernels (order of WTW_TERMS) and the nominal segment length.
    wtw_thresholds: tuple[float, float, float, float] = (0.8, 0.7, 0.9, 0.9)
    segment_steps: int = 1
    # The energy test. The defaults are the first study's gate (the mean of per-step r_en against
    # one γ_en at every speed), which a run's config from before these keys reads as.
    statistic: str = "step_mean"
    # Lower edges of the measured-|v_x| bands (m/s), from 0; the last is open-ended. ``gamma_en``:
    # one number for every band, or one per band.
    bands: tuple[float, ...] = (0.0,)
    threshold: str = "fixed"
    reject_share: float = 0.5
    follow_segments: int = 400
    follow_min_segments: int = 50
    follow_bins: int = 1000

    def __post_init__(self):
        if self.statistic not in ENERGY_STATISTICS:
            raise ValueError(f"statistic={self.statistic!r}: must be one of {', '.join(ENERGY_STATISTICS)}")
        if self.threshold not in THRESHOLD_RULES:
            raise ValueError(f"threshold={self.threshold!r}: must be one of {', '.join(THRESHOLD_RULES)}")
        bands = tuple(float(b) for b in self.bands)
        gamma = self.gamma_en
        gamma = (float(gamma),) * len(bands) if isinstance(gamma, int | float) else tuple(map(float, gamma))
        if len(gamma) != len(bands):
            raise ValueError(f"gamma_en has {len(gamma)} values for {len(bands)} |v_x| bands")
        object.__setattr__(self, "bands", bands)
        object.__setattr__(self, "gamma_en", gamma)

    @classmethod
    def from_cfg(cls, cfg) -> GateParams:
        s, g = cfg.success, cfg.gate
        control_dt = float(cfg.sim.dt) * int(cfg.sim.decimation)
        follow = g.get("follow", {}) or {}
        gamma = g.gamma_en
        optional = {
            k: v
            for k, v in {
                "statistic": g.get("statistic"),
                "bands": None if g.get("bands") is None else tuple(g.bands),
                "threshold": g.get("threshold"),
                "reject_share": g.get("reject_share"),
                "follow_segments": follow.get("segments"),
                "follow_min_segments": follow.get("min_segments"),
                "follow_bins": follow.get("bins"),
            }.items()
            if v is not None
        }
        return cls(
            rule=str(s.rule),
            wtw_thresholds=cast(
                "tuple[float, float, float, float]", tuple(float(s.wtw[k]) for k in WTW_TERMS)
            ),
            # The task's own rounding of resample_s into control steps.
            segment_steps=max(1, round(float(cfg.env.resample_s) / control_dt)),
            sigma_x=float(s.sigma_x),
            sigma_z=float(s.sigma_z),
            gamma_v=float(s.gamma_v),
            gamma_w=float(s.gamma_w),
            gamma_en=gamma if isinstance(gamma, int | float) else tuple(gamma),
            in_success=bool(g.in_success),
            lambda_x=float(g.lambda_x),
            lambda_z=float(g.lambda_z),
            epsilon=float(g.epsilon),
            gravity=float(g.gravity),
            **optional,
        )


def energy_statistic(means: Tensor, params: GateParams, total_mass: Tensor | float | None = None) -> Tensor:
    """(n,) what the energy test compares with γ_en, from segment means (n, K) over :data:`SIGNALS`.

    ``segment``: Eq 12 of the segment's mean power and mean measured |v_x|, |ω_z| (needs
    ``total_mass``, m + m_p): the segment's energy per distance and weight, as a cost of transport
    is. ``step_mean``: the mean of the per-step r_en (column R_EN). Only the first can be
    recomputed from a segment log under other factors (ahc.eval.gate_calibration).
    """
    if params.statistic == "step_mean":
        return means[:, R_EN]
    if total_mass is None:
        raise ValueError("the segment energy statistic needs the segments' total mass")
    return energy_reward(
        means[:, POWER],
        total_mass,
        means[:, ABS_VX],
        means[:, ABS_WZ],
        lambda_x=params.lambda_x,
        lambda_z=params.lambda_z,
        epsilon=params.epsilon,
        gravity=params.gravity,
    )


def band_index(abs_vx: Tensor, edges: Tensor) -> Tensor:
    """(n,) long: the |v_x| band of each segment (``edges``: the bands' lower edges, from 0; nan
    falls in the last band, where its nan statistic fails anyway)."""
    return torch.bucketize(abs_vx.to(edges.dtype).contiguous(), edges[1:], right=True).clamp_(
        max=edges.numel() - 1
    )


def tracked(means: Tensor, fell: Tensor, params: GateParams, nominal: Tensor | None = None) -> Tensor:
    """(n,) bool: the segments the success test passes without its energy term (see :func:`decide`)."""
    if params.rule == "wtw":
        if nominal is None:
            raise ValueError("the wtw success rule needs the sums over the nominal segment length")
        win = ~fell & torch.isfinite(means[:, R_VX])
        for col, threshold in zip(WTW_COLUMNS, params.wtw_thresholds, strict=True):
            v = nominal[:, col]
            win = win & ((v > threshold) | torch.isnan(v))
    else:
        win = (means[:, R_VX] >= params.gamma_v) & (means[:, R_WZ] >= params.gamma_w) & ~fell
    return win


def decide(
    means: Tensor,
    fell: Tensor,
    params: GateParams,
    nominal: Tensor | None = None,
    *,
    total_mass: Tensor | float | None = None,
    thresholds: Tensor | None = None,
    edges: Tensor | None = None,
) -> Tensor:
    """(n,) bool win of segments with means (n, K) over the columns of :data:`SIGNALS` (at least
    [r̄_vx, r̄_ωz, r̄_en] for the ``ahc`` rule); a fall is a loss, and so is a segment with no
    steps (nan means compare false). ``nominal`` (n, K): sums over the nominal segment length,
    which the ``wtw`` rule reads (WTW's strict ``>``; a term it does not compute is nan there and
    passes, as WTW skips a term whose reward scale is 0). With ``in_success``, the energy test:
    :func:`energy_statistic` (``total_mass`` for the ``segment`` statistic) at or above the
    threshold of the segment's |v_x| band, ``thresholds`` (n_bands,) or ``params.gamma_en``
    (``edges``: ``params.bands`` as a tensor, passed by a caller that must not create one)."""
    win = tracked(means, fell, params, nominal)
    if params.in_success:
        if thresholds is None:
            thresholds = torch.tensor(params.gamma_en, dtype=torch.float64, device=means.device)
        if edges is None:
            edges = torch.tensor(params.bands, dtype=torch.float64, device=means.device)
        # One band needs no speed (a caller may pass only Eq 11–12's three columns).
        gamma = thresholds[band_index(means[:, ABS_VX], edges)] if edges.numel() > 1 else thresholds[0]
        win = win & (energy_statistic(means, params, total_mass) >= gamma)
    return win


class SuccessGate:
    """Eqs 11–12 per step, a per-env segment accumulator (sums and step counts) and the energy
    thresholds per |v_x| band.

    State: ``sums`` (num_envs, len(SIGNALS)) float64 and ``steps`` (num_envs,) long, this rank's
    segments; ``thresholds`` (n_bands,) float64, γ_en per band, and for the ``follow`` rule the
    histogram of the energy statistic of the tracked segments per band (``bins`` over [0, 1],
    decayed so that each band holds about ``follow_segments`` of them), the same on every rank;
    this iteration's histogram, summed over ranks by :meth:`reduce_` before :meth:`update`. No
    randomness. Every method but :meth:`update` and :meth:`status` is vectorised over envs and
    free of host syncs.
    """

    def __init__(self, params: GateParams, num_envs: int, device: torch.device | str = "cpu"):
        self.params = params
        self.num_envs = int(num_envs)
        self.device = torch.device(device)
        self.sums = torch.zeros((self.num_envs, len(SIGNALS)), dtype=torch.float64, device=self.device)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        f64: dict[str, Any] = dict(dtype=torch.float64, device=self.device)
        self.edges = torch.tensor(params.bands, **f64)
        # ``follow`` starts at 0 (rejects nothing) until a band has its minimum of segments.
        start = params.gamma_en if params.threshold == "fixed" else (0.0,) * len(params.bands)
        self.thresholds = torch.tensor(start, **f64)
        shape = (len(params.bands), params.follow_bins)
        self.histogram = torch.zeros(shape, **f64)
        # This iteration's tracked segments (histogram) and how many of them the test rejected.
        self.batch = torch.zeros(shape, **f64)
        self.batch_rejected = torch.zeros(len(params.bands), **f64)
        self._last = torch.zeros((2, len(params.bands)), **f64)  # last update's tracked, rejected

    def rewards(
        self,
        vx: Tensor,
        wz: Tensor,
        vx_cmd: Tensor,
        wz_cmd: Tensor,
        power: Tensor,
        total_mass: Tensor | float,
    ) -> Tensor:
        """(n, 3) per-step [r_vx, r_ωz, r_en] (Eqs 11–12); measured v_x, ω_z in the body frame."""
        p = self.params
        return torch.stack(
            [
                tracking_reward(vx, vx_cmd, p.sigma_x),
                tracking_reward(wz, wz_cmd, p.sigma_z),
                energy_reward(
                    power,
                    total_mass,
                    vx,
                    wz,
                    lambda_x=p.lambda_x,
                    lambda_z=p.lambda_z,
                    epsilon=p.epsilon,
                    gravity=p.gravity,
                ),
            ],
            dim=1,
        )

    @staticmethod
    def signals(rewards: Tensor, power: Tensor, vx: Tensor, wz: Tensor, wtw: dict[str, Tensor]) -> Tensor:
        """(n, len(SIGNALS)) one step's signals: the Eq 11–12 ``rewards`` (n, 3), power, measured
        |v_x| and |ω_z|, and WTW's four unscaled kernels from ``wtw`` (the contact-schedule terms
        as 1 + term, WTW's ``scale + reward``; nan for a term not given)."""
        cols = [wtw[k] if k in wtw else torch.full_like(power, math.nan) for k in WTW_TERMS]
        cols[2:] = [1.0 + c for c in cols[2:]]
        extra = torch.stack([power, vx.abs(), wz.abs(), *cols], dim=1)
        return torch.cat([rewards.to(extra.dtype), extra], dim=1)

    def accumulate(self, signals: Tensor) -> None:
        """Add one step's (num_envs, len(SIGNALS)) signals to every env's segment."""
        if signals.shape != self.sums.shape:
            raise ValueError(f"signals {tuple(signals.shape)}: expected {tuple(self.sums.shape)}")
        self.sums += signals.to(torch.float64)
        self.steps += 1

    def step(self, vx, wz, vx_cmd, wz_cmd, power, total_mass, wtw: dict[str, Tensor] | None = None) -> Tensor:
        """:meth:`rewards` then :meth:`accumulate`; returns the rewards (the env reuses r_en)."""
        r = self.rewards(vx, wz, vx_cmd, wz_cmd, power, total_mass)
        self.accumulate(self.signals(r, power, vx, wz, wtw or {}))
        return r

    def means(self) -> Tensor:
        """(num_envs, len(SIGNALS)) segment means so far (nan for an env with no steps)."""
        steps = self.steps.to(torch.float64)[:, None]
        return torch.where(steps > 0, self.sums / steps.clamp(min=1.0), math.nan)

    def nominal_means(self) -> Tensor:
        """Sums over the nominal segment length (the ``wtw`` rule's mean), nan with no steps."""
        steps = self.steps.to(torch.float64)[:, None]
        return torch.where(steps > 0, self.sums / float(self.params.segment_steps), math.nan)

    def finish(
        self, env_mask: Tensor, fell: Tensor | None = None, total_mass: Tensor | float | None = None
    ) -> tuple[Tensor, Tensor]:
        """End the segments of the envs in ``env_mask`` (num_envs,) bool.

        Returns ``(success (num_envs,) bool, means (num_envs, len(SIGNALS)))``: the verdict and means of
        the finished envs (success is False, means are those so far, elsewhere), and resets the
        finished envs' sums and counts. ``fell`` (num_envs,) bool marks segments that ended by a
        fall, which are losses. ``total_mass`` (m + m_p, per env or one number): what the
        ``segment`` statistic needs. The finished tracked segments enter this iteration's histogram.
        """
        p = self.params
        env_mask = env_mask.to(device=self.device, dtype=torch.bool)
        fell = torch.zeros_like(env_mask) if fell is None else fell.to(device=self.device, dtype=torch.bool)
        means = self.means()
        nominal = self.nominal_means() if p.rule == "wtw" else None
        ok = tracked(means, fell, p, nominal) & env_mask
        stat = energy_statistic(means, p, total_mass)
        band = band_index(means[:, ABS_VX], self.edges)
        passed = stat >= self.thresholds[band]
        success = ok & passed if p.in_success else ok
        bins = p.follow_bins
        cell = band * bins + torch.nan_to_num(stat * bins, nan=0.0).long().clamp_(0, bins - 1)
        self.batch.view(-1).index_add_(0, cell, ok.to(torch.float64))
        self.batch_rejected.index_add_(0, band, (ok & ~passed).to(torch.float64))
        self.reset(env_mask)
        return success, means

    def reset(self, env_mask: Tensor) -> None:
        """Drop the current segments of the envs in ``env_mask`` without a verdict."""
        keep = ~env_mask.to(device=self.device, dtype=torch.bool)
        self.sums *= keep[:, None]
        self.steps *= keep

    # --- the thresholds, once per iteration -------------------------------------------------------

    def reduce_(self) -> None:
        """Data-parallel training, before :meth:`update`: this iteration's histogram and rejected
        counts summed over ranks, in place (a no-op in one process)."""
        distributed.sum_in_place_([self.batch, self.batch_rejected])

    def update(self) -> None:
        """Fold this iteration's tracked segments into the ``follow`` histogram and move each band's
        γ_en to its ``reject_share`` quantile (0 while a band holds fewer than
        ``follow_min_segments``); then clear the batch. Both rules keep the counts for :meth:`status`."""
        p = self.params
        self._last[0].copy_(self.batch.sum(1))
        self._last[1].copy_(self.batch_rejected)
        if p.threshold == "follow":
            # Each band keeps about its last `follow_segments` tracked segments: the old mass is
            # scaled down by the share this iteration's segments take of that budget.
            keep = (1.0 - self._last[0] / p.follow_segments).clamp(min=0.0)
            self.histogram.mul_(keep[:, None]).add_(self.batch)
            self.thresholds.copy_(
                histogram_quantile(self.histogram, p.reject_share, min_mass=p.follow_min_segments)
            )
        self.batch.zero_()
        self.batch_rejected.zero_()

    def status(self) -> dict[str, float]:
        """The last update's share of tracked segments the energy test rejected (nan if none
        was tracked) and the thresholds, for the iteration's metrics row (one host copy)."""
        last = self._last.sum(1).tolist()
        out = {"gate_tracked": last[0], "gate_rejected_share": last[1] / last[0] if last[0] else math.nan}
        out |= {f"gate_gamma_en_{i}": v for i, v in enumerate(self.thresholds.tolist())}
        return out

    def fingerprint(self) -> Tensor:
        """A float64 vector that changes with the state every rank shares (thresholds, histogram)."""
        w = torch.arange(1, self.histogram.numel() + 1, dtype=torch.float64, device=self.device)
        return torch.stack([self.thresholds.sum(), (self.histogram.reshape(-1) * w).sum()])

    # --- persistence ------------------------------------------------------------------------------

    _SHARED = ("thresholds", "histogram")

    def state_dict(self) -> dict[str, Any]:
        return {
            "sums": self.sums.clone(),
            "steps": self.steps.clone(),
            **{k: getattr(self, k).clone() for k in (*self._SHARED, "batch", "batch_rejected")},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if tuple(state["sums"].shape) != tuple(self.sums.shape):
            raise ValueError(
                f"gate state holds {tuple(state['sums'].shape)} segment sums (envs × signals), "
                f"this gate {tuple(self.sums.shape)}"
            )
        self.sums.copy_(state["sums"])
        self.steps.copy_(state["steps"])
        for key in ("batch", "batch_rejected"):
            if key in state:
                load_into(getattr(self, key), state[key], f"gate state {key!r}")
        self.load_shared_state_dict(state)

    @classmethod
    def shared_state(cls, state: dict[str, Any]) -> dict[str, Any]:
        """:meth:`state_dict`'s output less the per-env segment sums and this iteration's batch
        (empty at every iteration boundary, where checkpoints are taken): what
        :meth:`load_shared_state_dict` reads, and what a portable checkpoint keeps."""
        return {k: state[k] for k in cls._SHARED if k in state}

    def load_shared_state_dict(self, state: dict[str, Any]) -> None:
        """The state every rank shares (thresholds, histogram), from any rank's :meth:`state_dict`:
        what a run resumed with another number of ranks keeps. A checkpoint from before the
        thresholds were state has none: they keep their initial values."""
        for key in self._SHARED:
            if key in state:
                load_into(getattr(self, key), state[key], f"gate state {key!r}")

    def __repr__(self) -> str:
        return f"SuccessGate({self.params}, num_envs={self.num_envs}, device={self.device})"


def histogram_quantile(histogram: Tensor, q: float, *, min_mass: float = 0.0) -> Tensor:
    """(rows,) the ``q`` quantile of each row of ``histogram`` (rows, bins) over [0, 1], linear
    inside a bin; 0 for a row whose mass is below ``min_mass`` (or empty). No host sync."""
    bins = histogram.shape[1]
    cdf = histogram.cumsum(1)
    mass = cdf[:, -1]
    target = (q * mass)[:, None]
    idx = torch.searchsorted(cdf, target).clamp_(max=bins - 1)
    before = torch.where(idx > 0, cdf.gather(1, (idx - 1).clamp(min=0)), torch.zeros_like(target))
    inside = histogram.gather(1, idx)
    frac = ((target - before) / inside.clamp(min=1e-300)).clamp_(0.0, 1.0)
    value = ((idx.to(cdf.dtype) + frac) / bins).squeeze(1)
    return torch.where((mass >= min_mass) & (mass > 0), value, torch.zeros_like(value))


class SegmentLog:
    """The last ``capacity`` finished segments' means, kept on the device: the data the gate is
    calibrated from (the r_en distribution of tracked matchups, Eq 12's power and speeds).

    A ring buffer written with masked scatters (no host sync, so it runs inside the captured
    step); :meth:`export` returns the rows in the order they finished.
    """

    COLUMNS = (
        "power", "abs_vx", "abs_wz", "total_mass", "cmd_vx", "cmd_wz",
        "r_vx", "r_wz", "r_en", "won", "fell", "steps",
    )  # fmt: skip

    def __init__(self, capacity: int, device: torch.device | str = "cpu"):
        self.capacity = int(capacity)
        self.device = torch.device(device)
        # One spare row: unmasked entries are written there and never read.
        self.rows = torch.zeros((self.capacity + 1, len(self.COLUMNS)), device=self.device)
        self.count = torch.zeros((), dtype=torch.long, device=self.device)

    def record(
        self, mask: Tensor, means: Tensor, total_mass, cmd: Tensor, won: Tensor, fell: Tensor, steps
    ) -> None:
        """Add the segments of the envs in ``mask`` (``means`` over :data:`SIGNALS`)."""
        if self.capacity == 0:
            return
        m = means.float()
        n = mask.shape[0]
        mass = torch.as_tensor(total_mass, dtype=torch.float32, device=self.device).expand(n)
        row = torch.stack(
            [m[:, POWER], m[:, ABS_VX], m[:, ABS_WZ], mass, cmd[:, 0], cmd[:, 2], m[:, R_VX], m[:, R_WZ],
             m[:, R_EN], won.float(), fell.float(), steps.float()],
            dim=1,
        )  # fmt: skip
        k = mask.long()
        slot = torch.remainder(self.count + torch.cumsum(k, 0) - 1, self.capacity)
        self.rows.index_copy_(0, torch.where(mask, slot, self.capacity), row)
        self.count += k.sum()

    @staticmethod
    def as_means(log: dict[str, Tensor]) -> tuple[Tensor, Tensor, Tensor]:
        """An exported log as the gate's inputs: ``(means (k, len(SIGNALS)) float64, fell (k,)
        bool, total_mass (k,))``, the columns the log keeps set and WTW's kernels nan (the log
        has none), so that :func:`decide` and :func:`energy_statistic` judge its segments."""
        n = log["power"].shape[0]
        means = torch.full((n, len(SIGNALS)), math.nan, dtype=torch.float64)
        for col, name in ((R_VX, "r_vx"), (R_WZ, "r_wz"), (R_EN, "r_en"), (POWER, "power"),
                          (ABS_VX, "abs_vx"), (ABS_WZ, "abs_wz")):  # fmt: skip
            means[:, col] = log[name].double()
        # A segment with no steps has nan means, as the gate's own.
        means[log["steps"] <= 0] = math.nan
        return means, log["fell"] > 0, log["total_mass"].double()

    def export(self) -> dict[str, Tensor | int]:
        """Host copy, oldest first: one (k,) float tensor per column, k <= capacity, and the count."""
        count = int(self.count)
        k = min(count, self.capacity)
        start = count % self.capacity if count > self.capacity else 0
        order = (torch.arange(k) + start) % max(self.capacity, 1)
        rows = self.rows[: self.capacity].cpu()[order]
        return {name: rows[:, i].clone() for i, name in enumerate(self.COLUMNS)} | {"recorded": count}

    def state_dict(self) -> dict[str, Any]:
        return {"rows": self.rows.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if tuple(state["rows"].shape) != tuple(self.rows.shape):
            raise ValueError(
                f"segment log holds {tuple(state['rows'].shape)} rows, this one {tuple(self.rows.shape)}"
            )
        self.rows.copy_(state["rows"])
        self.count.copy_(state["count"])
