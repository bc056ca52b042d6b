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
# Eq 10, exactly (ahc/curriculum/payload.py): with ΔT iterations gathered in the current stage,
# advance when the mean over those iterations of (1/N) Σ m_i/n_i (active tasks played in the
# iteration; iterations without matchups skipped) exceeds c AND (v_max[t] − v_max[t − ΔT]) / ΔT
# < ε, v_max being the largest v_x sampled so far. Advancing clears the window.
advance:
  # c = 0.6: most of the active area is tracked, which the Beta sampler (mode ≈ 0.17 expected
  # task score) keeps from reaching 0.8+, since it keeps sampling hard tasks.
  win_rate: 0.6
  # ΔT = 500 iterations (~12 M env steps at 1024 envs × 24): long enough that a stalled
  # frontier is stalled, not a gap between expansions of a 0.5 m/s cell.
  window: 500
  # ε = 5e-4 m/s per iteration: less than half a grid cell of new top speed over the window.
  epsilon: 0.0005
