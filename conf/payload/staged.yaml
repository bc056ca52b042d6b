# Staged payload curriculum (paper §III-B, Table I, advance by Eq 10).
name: staged
# Table I. Each stage: payload ranges (kg) and the share of resets drawn from each; the mass
# is uniform inside the range. Shares must sum to 1 (checked).
stages:
  - ranges: [[0.0, 4.0]]
    weights: [1.0]
  - ranges: [[0.0, 4.0], [4.0, 8.0]]
    weights: [0.333333333333, 0.666666666667]
  - ranges: [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]]
    weights: [0.166666666667, 0.333333333333, 0.5]
# Eq 10: with ΔT iterations gathered in the current stage, advance when the win-rate statistic
# exceeds c AND (v_max[t] − v_max[t − ΔT]) / ΔT < ε, v_max being the largest v_x sampled so far
# (ahc/curriculum/payload.py). Advancing clears the window.
advance:
  # How "the mean win rate across all tasks" is measured.
  # `smoothed` (default): (1/N) Σ m_i/n_i with each task's wins m_i and games n_i summed over
  #   past iterations with weight (1 − 1/ΔT)^age, over the N active tasks ever played. A task
  #   that PFSP no longer samples (mastered: e_i ≈ 0) keeps its last measured win rate.
  #   The first study's and the pilots' reading.
  # `won`: as `smoothed` over the active tasks won at least once in ΔT. Principle: the ring of
  #   cells opened by a win next door and never won is the frontier, which saturation leaves
  #   unmastered by definition. Not the default: a weak synthetic learner at its ceiling reads
  #   0.41–0.43 < 0.45 (docs/history.md, "Eq 10 on a weaker robot").
  # `eq10`: Eq 10 literally, per iteration over the tasks played in that batch, averaged over
  #   the window. Not the default: under PFSP a batch holds mostly the tasks the policy loses,
  #   so `eq10` stays below c after the frontier stalls (docs/history.md, "Payload statistic").
  statistic: smoothed
  # c = 0.5 (the paper's c = 0.6 is for its own statistic): on real training `smoothed` creeps
  # towards the per-matchup win rate (~0.63 under PFSP) and a pilot at c = 0.6 never left
  # stage 1 in 1300 iterations; it crossed 0.5 at 646 (docs/history.md, "Payload statistic").
  # The active set always holds frontier cells opened by a win next door, not yet winnable.
  # That was with a gate that rejected ~1 % of tracked matchups; the `follow` gate rejects
  # gate.reject_share of them, so c is compared times (1 − that share) there (0.45 at 0.1).
  win_rate: 0.5
  # ΔT = 500 iterations (~12 M env steps at 1024 envs × 24): long enough that a stalled
  # frontier is stalled, not a gap between expansions of a 0.5 m/s cell.
  window: 500
  # ε = 5e-4 m/s per iteration: less than half a grid cell of new top speed over the window.
  epsilon: 0.0005
