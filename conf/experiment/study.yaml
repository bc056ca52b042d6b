# @package _global_
# The reproduction study on one GPU (docs/reproduction.md): the same for every variant
# (`ahc ablate paper experiment=study`), sized so that one run trains the whole dual-axis
# curriculum in ~10 minutes of an H100 and is evaluated on it with 100 trials per condition.
#
# Sizing (provisional until the pilot AHC run confirms it; its figures go here):
# - 8192 envs, the paper preset's: ~0.47 s per iteration on an H100 (docs/benchmarks.md).
# - The earlier 664-iteration GPU run (experiment=paper curriculum=elo) reached the grid's top
#   commanded speed (4 m/s) at iteration ~450 and its command area stopped growing there.
# - Eq 10's window ΔT = 200 iterations (39 M env steps): the frontier must be stalled that long
#   and the policy hold its active area before each stage change, so stage 2 can come at
#   ~650 and stage 3 at ~850 iterations, leaving ~450 iterations (88 M env steps) at the full
#   Table I mixture. The synthetic learner at 400 matchups per iteration needs 1.5–2 ΔT from a
#   stalled frontier to stage 3 (tests/test_curriculum_payload.py).
# - 1300 iterations: ~10 minutes of training, 255 M env steps.
defaults:
  - override /sim: warp
env:
  num_envs: 8192
train:
  iterations: 1300
  # Stretches of a few minutes (benchmarks/device/study.sh) resume from the latest checkpoint:
  # every 100 iterations loses at most ~50 s of a machine taken back.
  checkpoint_every: 100
  keep_checkpoints: 2
  snapshot_every: 25
  log_every: 25
payload:
  advance:
    window: 200
