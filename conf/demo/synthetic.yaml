# `ahc curriculum-demo`: the Elo curriculum (the `curriculum` group, so `curriculum.k=8` tunes
# what training would use) against a baseline curriculum, both driven by a synthetic learner
# instead of a simulator. Composed by the CLI as `+demo=synthetic`.
defaults:
  - schema/demo@_here_           # the types and checks: ahc/curriculum/config.py (DemoCfg)
  - /curriculum@baseline: grid   # the baseline's own group node: `demo.baseline.increment=0.2`
  - _self_

# 3000 iterations × 256 matchups: long enough for the grid curriculum to cover most of the
# 12 × 12 grid, short enough to run in seconds.
iterations: 3000
# Matchups finished per iteration (a training run finishes ~num_envs·24/500 per iteration).
envs_per_iteration: 256
# Iterations between sampling a matchup and the curriculum seeing its result. `segment`: as in
# training, where a segment's verdict comes when its env.resample_s ends (21 iterations of 24
# steps at 50 Hz); with that delay K = 64 puts the Elo ratings in the same cycle as the study's
# runs (docs/history.md, "Elo ratings at GPU scale"). An integer: that many; 0: at once.
settle_delay: segment
# The energy gate's stand-in: the share of won matchups lost instead, at random (the learner
# has no energy; the `follow` gate rejects its share of each band's tracked matchups). 0: none.
gate_share: 0.0
# "Mastered" cell: the learner succeeds there with probability > 0.98, where a matchup teaches
# less than 8 % of an even one (4p(1 − p) < 0.08, see `informative_practice`). Not 0.9: PFSP's
# Beta(1.8, 5) mode asks on purpose for tasks at ~83 % success, so cells at 90–98 % are its
# frontier, not redundant practice. The share of samples on mastered cells is the redundancy
# the paper's Fig 3 shows for the grid curriculum.
mastered: 0.98
# The final share of samples on mastered cells is measured over the last 10 % of iterations.
final_fraction: 0.1
# Fig 3 heatmap: v_x bins of 0.1 m/s (5 per grid cell) and 100 rows of iterations.
vx_bin: 0.1
rows: 100
# Output folder (PNGs and CSVs); relative paths are from the working directory.
out: runs/curriculum-demo

# The synthetic learner (its model: LearnerCfg, ahc/curriculum/config.py).
learner:
  # An untrained learner wins half its matchups at difficulty 1 (1 m/s straight ahead) and
  # ~90 % in the centre cells: the initial |v_x|, |ω_z| <= 1 box is where it starts out able.
  base_skill: 1.0
  # 1 m/s of forward speed costs as much skill as 2 rad/s of yaw: the Go2 turns more easily
  # than it sprints, and the curriculum's interesting frontier is along v_x (Fig 3).
  difficulty_vx: 1.0
  difficulty_wz: 2.0
  # 300 (informative) matchups make one e-folding of practice: a cell in focus is learnt over
  # tens of iterations, and 3000 iterations do not master the whole grid, so the frontier
  # stays open to the end as in training.
  practice_scale: 300.0
  learning_gain: 1.0
  # 0.3 of skill spreads success from ~10 % to ~90 % over 1.3 units (about 1.3 m/s of v_x).
  temperature: 0.3
  # Each matchup also gives a quarter of a matchup's practice to each of the 8 neighbours:
  # skills generalise to nearby commands, which is what makes neighbour expansion sensible.
  spill: 0.25
  # Weight each matchup's practice by 4p(1 − p), the variance of its outcome: a sure win or a
  # sure loss teaches (almost) nothing, an even match the most, as for the policy gradient of
  # a success-thresholded reward. This is PFSP's premise (paper §III-A); turn it off to give
  # every matchup the same value.
  informative_practice: true
  # Per-iteration decay of practice (0: no forgetting). Raise it to see what neglecting
  # mastered cells costs.
  forgetting: 0.0
  # Difficulty per kg of payload (each matchup draws its payload from the `payload` group, as
  # training does): 12 kg costs 0.36 units, about a third of a m/s of top speed, so a payload
  # stage change drops the success rates near the frontier for a while (paper Fig 3, ~15k
  # iterations) instead of being invisible to the learner. 0 makes payloads free.
  payload_cost: 0.03
  # A capability ceiling (m/s): practice cannot raise the skill past what wins half the
  # matchups at this v_x straight ahead, at 0 kg; a weaker robot, whose frontier stalls inside
  # the grid (docs/history.md, "Eq 10 on a weaker robot"). null: no ceiling, the grid's 4 m/s
  # is reached with practice.
  ceiling_vx: null
