"""The curriculum layer's config: the groups ``curriculum``, ``payload`` and ``gate`` as dataclasses
(Hydra structured configs, in its ConfigStore), and the schemas of the values of the command grid
(``commands``), the success test (``success``) and ``ahc curriculum-demo`` (``demo``).

All are checked when the config is composed, so a bad value is one
:class:`~ahc.errors.ConfigError` line naming the key, the value and what was expected. Imports
neither torch nor any curriculum: names and limits come from :mod:`ahc.curriculum.options`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, ListConfig, OmegaConf

from ahc.config import (
    BadValue,
    config_error,
    get,
    in_range,
    interval,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
)
from ahc.curriculum.options import (
    EnergyStatistic,
    GridRule,
    NewTaskRating,
    Participants,
    PayloadCurriculumName,
    PolicyScore,
    StageStatistic,
    SuccessRule,
    ThresholdRule,
    VelocityCurriculumName,
    cells_along,
    centres_in,
)

# Stage shares are written as decimals (1/3 → 0.333333333333); this absorbs that rounding and
# nothing a user would mean as a different mixture.
WEIGHT_SUM_TOL = 1e-6


def _fmt(value) -> str:
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    return repr(value).replace("'", "")


def _number_list(cfg, key: str, length: int | None = None) -> list[float]:
    v = get(cfg, key)
    ok = isinstance(v, ListConfig | list) and all(
        isinstance(x, int | float) and not isinstance(x, bool) for x in v
    )
    if not ok or (length is not None and len(v) != length) or len(v) == 0:
        want = f"a list of {length} numbers" if length else "a non-empty list of numbers"
        raise config_error(cfg, f"{key}={_fmt(v)}: expected {want}")
    return [float(x) for x in v]


# --- commands and success: the schemas of conf/config.yaml's sections (`commands_schema@commands`),
# whose values, each with its reason, stay there -------------------------------------------------


@dataclass
class CommandsCfg:
    """The (v_x, ω_z) command grid whose cells are the curricula's tasks (paper §III-A,
    docs/design.md §2); each range a [low, high] pair."""

    vx_limits: list[float] = MISSING  # m/s: the grid's v_x span, a whole number of cells
    wz_limits: list[float] = MISSING  # rad/s
    resolution: list[float] = MISSING  # a cell's size: m/s, rad/s
    # The cells active at the start: those whose centres lie in these ranges (inside the limits).
    initial_vx: list[float] = MISSING
    initial_wz: list[float] = MISSING
    vy_range: list[float] = MISSING  # m/s: lateral speed, off the grid, uniform in this range per segment

    def __post_init__(self) -> None:
        vx = interval(self, "vx_limits")
        wz = interval(self, "wz_limits")
        res = _number_list(self, "resolution", 2)
        if not all(r > 0 for r in res):
            raise BadValue(f"resolution={_fmt(res)}: both entries must be > 0 (m/s, rad/s)")
        for key, (lo, hi), r, unit in (("vx_limits", vx, res[0], "m/s"), ("wz_limits", wz, res[1], "rad/s")):
            try:
                cells_along(lo, hi, r)
            except ValueError:
                raise BadValue(
                    f"{key}=[{lo:g}, {hi:g}]: must span a whole number (>= 1) of {r:g} {unit} cells (commands.resolution)"
                ) from None
        initial_vx = interval(self, "initial_vx", lo=vx[0], hi=vx[1])
        initial_wz = interval(self, "initial_wz", lo=wz[0], hi=wz[1])
        interval(self, "vy_range")
        if not centres_in(vx[0], vx[1], res[0], initial_vx) or not centres_in(
            wz[0], wz[1], res[1], initial_wz
        ):
            raise BadValue(
                f"initial_vx={_fmt(self.initial_vx)}, commands.initial_wz={_fmt(self.initial_wz)}: "
                "must contain the centre of at least one grid cell"
            )


@dataclass
class WtwSuccessCfg:
    """``rule: wtw``'s thresholds, in [0, 1] as WTW's terms are: a win needs each term's sum over the
    segment, divided by the nominal segment length, above its threshold."""

    tracking_lin_vel: float = MISSING
    tracking_ang_vel: float = MISSING
    tracking_contacts_shaped_force: float = MISSING
    tracking_contacts_shaped_vel: float = MISSING

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            in_range(self, f.name, 0.0, 1.0)


@dataclass
class SuccessCfg:
    """The tracking part of the success gate (Eq 11), shared by every curriculum; the energy part
    (Eq 12) is the ``gate`` group's."""

    sigma_x: float = MISSING  # σ of the v_x tracking kernel (m/s)
    sigma_z: float = MISSING  # σ of the ω_z tracking kernel (rad/s)
    gamma_v: float = MISSING  # γ_v: the v_x kernel's mean a win needs, in (0, 1]
    gamma_w: float = MISSING  # γ_ω: the ω_z kernel's
    rule: Annotated[str, SuccessRule] = MISSING  # which test decides a matchup (ahc: Eq 11; wtw)
    wtw: WtwSuccessCfg = MISSING

    def __post_init__(self) -> None:
        positive(self, "sigma_x")
        positive(self, "sigma_z")
        in_range(self, "gamma_v", 0.0, 1.0, open_lo=True)
        in_range(self, "gamma_w", 0.0, 1.0, open_lo=True)


# --- curriculum: the velocity curriculum (ahc.curriculum.elo, grid, uniform; docs/design.md §3) --


@dataclass
class VelocityCurriculumCfg:
    """What every velocity curriculum has: its name (curriculum=NAME picks it)."""

    name: Annotated[str, VelocityCurriculumName] = MISSING


@dataclass
class EloCfg(VelocityCurriculumCfg):
    """AHC's: Elo-rated tasks and PFSP sampling (paper §III-A, Eqs 2–9)."""

    name: Annotated[str, Literal["elo"]] = "elo"
    # K of Eq 6 (ΔR_i = K·N·(S_i − E_i)): `auto` or K > 0. A matchup settles a segment after its
    # command was drawn (~21 iterations), a delay in the rating loop that sets K = 64 (the first
    # study's) cycling; auto is the largest K whose delayed loop keeps `gain_margin`
    # (factory.elo_schedule; docs/history.md, "The Elo gain against the delay"), logged by the run.
    k: Any = "auto"
    # The share of a policy-rating error that one update at K = 1 removes, measured on the
    # synthetic learner at the study's 394 matchups per iteration (benchmarks/elo_delay.py --gain).
    loop_gain: float = 0.009
    # 2 (6 dB): twice the measured gain before the loop oscillates, for a policy whose loop is
    # faster than the synthetic learner's.
    gain_margin: float = 2.0
    # Iterations of matchups per rating update: 1, or `segment` (env.resample_s of iterations,
    # which makes the delay one update); per iteration with auto's smaller K tracked faster.
    update_every: Any = 1
    # τ of Eq 4: 0.5 gives the policy's score slope 1 at s = 1/2 (the classical Elo score to first
    # order); smaller exaggerates win-rate differences, larger blurs mastered and open tasks.
    tau: float = 0.5
    delta: float = 1.0  # δ of Eq 2: Laplace's rule, so a task met once is neither a sure win nor loss
    # Eqs 8–9: Beta(1.8, 5.0), the paper's; its mode ≈ 0.17 favours tasks the policy is expected
    # to beat most of the time but not always (challenging but beatable).
    alpha: float = 1.8
    beta: float = 5.0
    initial_rating: float = 1000.0  # every player's start (the usual Elo origin; only differences matter)
    # A task activated by neighbour expansion: `parent`, the mean of the tasks that opened it (as
    # hard, and near the frontier PFSP favours); `policy`, the policy's rating; `initial`, 1000.
    new_task_rating: Annotated[str, NewTaskRating] = "parent"
    # Eq 3's policy score (docs/design.md §3): `mean_win`, the policy's mean win rate (N + 1 = 2 is
    # then classical pairwise Elo); `paper`, Eq 3 as printed (the tasks' mean score).
    policy_score: Annotated[str, PolicyScore] = "mean_win"
    # Who takes part in an update: `played`, the tasks with matchups this iteration (absent players
    # keep their rating, as in Elo); `active`, every active task, the unplayed at s = 0.5.
    participants: Annotated[str, Participants] = "played"

    def __post_init__(self) -> None:
        if self.k != "auto":
            if isinstance(self.k, str):
                raise BadValue(f"k={self.k!r}: must be auto or a number > 0")
            positive(self, "k")
        for key in ("tau", "delta", "alpha", "beta", "loop_gain", "gain_margin"):
            positive(self, key)
        every = self.update_every
        if every != "segment" and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
            raise BadValue(f"update_every={_fmt(every)}: must be `segment` or an integer >= 1")


@dataclass
class GridCfg(VelocityCurriculumCfg):
    """Walk-These-Ways' grid adaptive curriculum (paper Eq 1; Margolis et al.)."""

    name: Annotated[str, Literal["grid"]] = "grid"
    # How weights grow (ahc.curriculum.grid). `wtw`: WTW's RewardThresholdCurriculum.update as its
    # code runs it (each success adds `increment` to its cell and its 8 neighbours, and each cell
    # with a success one more; capped at 1); `once`: a cell with any success and its neighbours
    # get `increment` once per iteration (`increment: 1` is Eq 1 as the paper prints it).
    rule: Annotated[str, GridRule] = "wtw"
    increment: float = 0.2  # WTW's per success (go1_gym/envs/base/curriculum.py)

    def __post_init__(self) -> None:
        in_range(self, "increment", 0.0, 1.0, open_lo=True)


@dataclass
class UniformCfg(VelocityCurriculumCfg):
    """A control: every cell of the grid active from the start, sampled uniformly."""

    name: Annotated[str, Literal["uniform"]] = "uniform"


# --- payload: the payload curriculum (ahc.curriculum.payload; paper §III-B) -------------------


@dataclass
class PayloadCfg:
    """What every payload curriculum has: its name (payload=NAME picks it)."""

    name: Annotated[str, PayloadCurriculumName] = MISSING


@dataclass
class NoPayloadCfg(PayloadCfg):
    """No payload: the payload body stays on the robot with zero mass."""

    name: Annotated[str, Literal["none"]] = "none"


@dataclass
class FixedPayloadCfg(PayloadCfg):
    """One payload range for the whole run (uniform inside it): a control for the staged curriculum."""

    name: Annotated[str, Literal["fixed"]] = "fixed"
    # kg: [0, 12] is Table I's full span, so `fixed` sees the same masses as the last stage.
    range: list[float] = field(default_factory=lambda: [0.0, 12.0])

    def __post_init__(self) -> None:
        interval(self, "range", lo=0.0)


@dataclass
class StageCfg:
    """A stage of Table I: payload ranges (kg), the mass uniform inside each, and the share of
    resets drawn from each (summing to 1)."""

    # [low, high] pairs: list[list[float]] in meaning, but OmegaConf 2.3 cannot merge integers
    # into a nested typed list (`[[0, 4]]`), so the pairs are checked here.
    ranges: list[Any] = MISSING
    weights: list[float] = MISSING

    def __post_init__(self) -> None:
        for key in ("ranges", "weights"):
            if get(self, key) is None:  # `???`: a stage written without it
                raise BadValue(f"{key}: missing from the config (a stage has ranges and weights)")
        if len(self.ranges) == 0:
            raise BadValue(f"ranges={_fmt(self.ranges)}: expected a non-empty list of [low, high] kg")
        for j in range(len(self.ranges)):
            interval(self, f"ranges.{j}", lo=0.0)
        weights = _number_list(self, "weights")
        if len(weights) != len(self.ranges):
            raise BadValue(f"weights={_fmt(weights)}: expected one share per range ({len(self.ranges)})")
        if any(w < 0 for w in weights):
            raise BadValue(f"weights={_fmt(weights)}: shares must be >= 0")
        if abs(sum(weights) - 1.0) > WEIGHT_SUM_TOL:
            raise BadValue(f"weights={_fmt(weights)}: shares must sum to 1 (they sum to {sum(weights):g})")


def _table_one() -> list[StageCfg]:
    return [
        StageCfg([[0.0, 4.0]], [1.0]),
        StageCfg([[0.0, 4.0], [4.0, 8.0]], [0.333333333333, 0.666666666667]),
        StageCfg([[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]], [0.166666666667, 0.333333333333, 0.5]),
    ]


@dataclass
class AdvanceCfg:
    """Eq 10: with ΔT iterations gathered in the current stage, advance when the win-rate statistic
    exceeds c and (v_max[t] − v_max[t − ΔT]) / ΔT < ε, v_max the largest v_x sampled so far.
    Advancing clears the window."""

    # How Eq 10's "mean win rate across all tasks" is measured. smoothed: each task's wins and games
    # decayed by (1 − 1/ΔT) per iteration, averaged over the active tasks ever played (a mastered
    # task keeps its last rate; the first study's and the pilots' reading); won: smoothed over the
    # active tasks won at least once in ΔT (the never-won ring is the frontier), not the default:
    # a weak synthetic learner at its ceiling reads 0.41–0.43 (docs/history.md, "Eq 10 on a weaker
    # robot"); eq10: Eq 10 literally, per iteration over the tasks in that batch, which under PFSP
    # are mostly lost ones (docs/history.md, "Payload statistic").
    statistic: Annotated[str, StageStatistic] = "smoothed"
    # c = 0.5, not the paper's 0.6 (for its own statistic): `smoothed` creeps towards the
    # per-matchup win rate (~0.63 under PFSP), a pilot at 0.6 never left stage 1 and crossed 0.5
    # at 646 (docs/history.md, "Payload statistic"). Compared times (1 − gate.reject_share) under
    # the `follow` gate, which rejects that share of tracked matchups (factory.stage_win_rate).
    win_rate: float = 0.5
    # ΔT = 500 iterations (~12 M env steps at 1024 envs × 24): long enough that a stalled frontier
    # is stalled, not a gap between expansions of a 0.5 m/s cell.
    window: int = 500
    epsilon: float = 0.0005  # ε, m/s per iteration: under half a grid cell of new top speed over ΔT

    def __post_init__(self) -> None:
        in_range(self, "win_rate", 0.0, 1.0)
        positive_int(self, "window")
        positive(self, "epsilon")


@dataclass
class StagedPayloadCfg(PayloadCfg):
    """The staged payload curriculum (paper §III-B, Table I, advanced by Eq 10)."""

    name: Annotated[str, Literal["staged"]] = "staged"
    stages: list[StageCfg] = field(default_factory=_table_one)  # Table I
    advance: AdvanceCfg = field(default_factory=AdvanceCfg)

    def __post_init__(self) -> None:
        if len(self.stages) == 0:
            raise BadValue("stages=[]: expected a non-empty list of {ranges, weights}")


# --- gate: the energy gate, Eq 12 (ahc.curriculum.gate; docs/gate.md) -------------------------


@dataclass
class GateFollowCfg:
    """``threshold: follow``: each band's γ_en a running quantile of the policy's own statistic."""

    segments: int = 400  # tracked segments per band: the rejected share's standard error is then 1.5 points
    min_segments: int = 50  # a band rejects nothing before it holds this many (nor is it calibrated on fewer)
    bins: int = 1000  # the statistic's histogram over [0, 1]: steps of 0.001, a tenth of a band's spread

    def __post_init__(self) -> None:
        positive_int(self, "segments")
        non_negative_int(self, "min_segments")
        positive_int(self, "bins")


@dataclass
class GateCfg:
    """r_en (paper §III-C, Eq 12) in the success test and in the reward, switched separately; the
    options: ``on`` (both, AHC), ``off`` (neither, AHC w/o), ``reward_only`` (docs/gate.md)."""

    in_success: bool = True  # a win also needs the energy statistic >= γ_en of its speed band
    in_reward: bool = True  # r_en × reward_weight is a reward term
    # Small next to velocity tracking (1.0): it shapes the gait without buying efficiency with speed.
    reward_weight: float = 0.1
    # λ_x, λ_z (s/m, s/rad) and ε (m/s; > 0, absent from Eq 12, keeps it finite standing still):
    # fitted to the tracked power of the study's AHC w/o (docs/gate.md, "Calibrated on AHC w/o").
    lambda_x: float = 1.0
    lambda_z: float = 0.166
    epsilon: float = 0.43
    # What the test compares with γ_en: Eq 12 of the segment's means (a cost of transport, and
    # recomputable from a segment log) or the first study's mean of per-step r_en.
    statistic: Annotated[str, EnergyStatistic] = "segment"
    # Measured-|v_x| bands (lower edges, m/s; the last open-ended), each with its own γ_en: a
    # policy's power is not affine in |v_x|, so one γ_en rejects whole bands.
    bands: list[float] = field(default_factory=lambda: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    # The share of each band's tracked matchups rejected: the least efficient tenth, at a cost to
    # the win rates the curriculum carries (docs/gate.md, "The share").
    reject_share: float = 0.1
    # follow: γ_en the reject_share quantile of the band's recent tracked segments (rejects that
    # share on any preset); fixed: gamma_en.
    threshold: Annotated[str, ThresholdRule] = "follow"
    # γ_en for `fixed`, one per band (or one number for every band): the 0.1 quantiles of the
    # study's AHC w/o under the factors above (docs/gate.md; python -m ahc.eval.gate_calibration).
    gamma_en: Any = field(default_factory=lambda: [0.648, 0.710, 0.717, 0.706, 0.686, 0.662, 0.626])
    follow: GateFollowCfg = field(default_factory=GateFollowCfg)
    gravity: float = 9.81  # g of Eq 12 (m/s²), so that the exponent is a cost of transport
    # The last N finished segments' means kept on the device and written to RUN/segments.pt with
    # every checkpoint, what the gate is calibrated from: 16384 rows × 12 floats (0.8 MB); 0: none.
    log_segments: int = 16384

    def __post_init__(self) -> None:
        non_negative(self, "reward_weight")
        non_negative(self, "lambda_x")
        non_negative(self, "lambda_z")
        positive(self, "epsilon")
        positive(self, "gravity")
        bands = _number_list(self, "bands")
        if bands[0] != 0.0 or any(b <= a for a, b in zip(bands, bands[1:], strict=False)):
            raise BadValue(f"bands={_fmt(bands)}: lower edges (m/s) from 0, increasing")
        if isinstance(self.gamma_en, list):
            values = _number_list(self, "gamma_en", len(bands))
            if not all(0.0 < v <= 1.0 for v in values):
                raise BadValue(f"gamma_en={_fmt(values)}: every value must be in (0, 1]")
        else:
            in_range(self, "gamma_en", 0.0, 1.0, open_lo=True)
        in_range(self, "reject_share", 0.0, 1.0, open_lo=True, open_hi=True)
        non_negative_int(self, "log_segments")


_cs = ConfigStore.instance()
for _option in (EloCfg, GridCfg, UniformCfg):
    _cs.store(group="curriculum", name=_option.name, node=_option)
for _payload_option in (StagedPayloadCfg, FixedPayloadCfg, NoPayloadCfg):
    _cs.store(group="payload", name=_payload_option.name, node=_payload_option)
_cs.store(group="gate", name="on", node=GateCfg)
# AHC w/o (paper §V-B): r_en out of the success test and the reward; its constants stay, so r_en
# is still logged for comparison.
_cs.store(group="gate", name="off", node=GateCfg(in_success=False, in_reward=False))
# r_en in the reward only: beside gate=on it isolates the success test (both train on one reward).
_cs.store(group="gate", name="reward_only", node=GateCfg(in_success=False))
# The schemas conf/config.yaml names in its defaults list (`commands_schema@commands`, ...): at the
# store's root, as Hydra's schema of a primary config is, so that no group offers them as options.
_cs.store(name="commands_schema", node=CommandsCfg)
_cs.store(name="success_schema", node=SuccessCfg)


# --- demo: the schema of conf/demo/<name>.yaml (`schema/demo@_here_`), `ahc curriculum-demo` ---


@dataclass
class LearnerCfg:
    """The demo's synthetic learner. Cell c has difficulty d_c = |v_x|/difficulty_vx +
    |ω_z|/difficulty_wz (centre of the cell), skill s_c = learning_gain · log(1 + x_c /
    practice_scale) where x_c is its practice (matchups played there, plus ``spill`` of each
    neighbour's), and success probability Φ((base_skill + s_c − d_c) / temperature) (Φ: normal CDF)."""

    base_skill: float = MISSING
    difficulty_vx: float = MISSING  # m/s of v_x per unit of difficulty
    difficulty_wz: float = MISSING  # rad/s of ω_z per unit of difficulty
    practice_scale: float = MISSING  # matchups of practice per e-folding
    learning_gain: float = MISSING
    temperature: float = MISSING
    spill: float = MISSING  # the share of a matchup's practice each of the 8 neighbours gets
    informative_practice: bool = MISSING  # weight each matchup's practice by 4p(1 − p)
    forgetting: float = MISSING  # per-iteration decay of practice, in [0, 1)
    payload_cost: float = MISSING  # difficulty per kg of payload
    # A capability ceiling (m/s): no skill past winning half the matchups at this v_x; null: none.
    ceiling_vx: float | None = MISSING

    def __post_init__(self) -> None:
        non_negative(self, "base_skill")
        for key in ("difficulty_vx", "difficulty_wz", "practice_scale", "learning_gain", "temperature"):
            positive(self, key)
        non_negative(self, "payload_cost")
        in_range(self, "spill", 0.0, 1.0)
        in_range(self, "forgetting", 0.0, 1.0, open_hi=True)
        if self.ceiling_vx is not None:
            positive(self, "ceiling_vx")


@dataclass
class DemoCfg:
    """``ahc curriculum-demo``: the Elo curriculum (the ``curriculum`` group) against ``baseline``,
    both driven by a synthetic learner instead of a simulator."""

    baseline: VelocityCurriculumCfg = MISSING  # a curriculum option (`/curriculum@baseline: grid`)
    iterations: int = MISSING
    envs_per_iteration: int = MISSING  # matchups finished per iteration
    # Iterations between sampling a matchup and the curriculum seeing its result: `segment` (as in
    # training, env.resample_s of iterations) or an integer >= 0.
    settle_delay: Any = MISSING
    gate_share: float = MISSING  # the share of won matchups lost instead, at random, in [0, 1)
    mastered: float = MISSING  # a cell is mastered where the learner succeeds with more than this
    final_fraction: float = MISSING  # the last share of iterations the final figures are measured over
    vx_bin: float = MISSING  # m/s: the Fig 3 heatmap's v_x bins
    rows: int = MISSING  # the heatmap's rows of iterations
    out: str = MISSING  # output folder (PNGs and CSVs), relative to the working directory
    learner: LearnerCfg = MISSING

    def __post_init__(self) -> None:
        for key in ("iterations", "envs_per_iteration", "rows"):
            positive_int(self, key)
        if self.settle_delay != "segment":
            non_negative_int(self, "settle_delay")
        in_range(self, "mastered", 0.0, 1.0, open_lo=True, open_hi=True)
        in_range(self, "gate_share", 0.0, 1.0, open_hi=True)
        in_range(self, "final_fraction", 0.0, 1.0, open_lo=True)
        positive(self, "vx_bin")


_cs.store(group="demo/schema", name="demo", node=DemoCfg)
