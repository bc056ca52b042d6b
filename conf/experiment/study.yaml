# @package _global_
# The reproduction study on one GPU (docs/reproduction.md): the same for every
# variant (`ahc ablate paper experiment=study`), sized so that one run trains the whole dual-axis
# curriculum in ~10 minutes of an H100 and is evaluated on it with 100 trials per condition.
# 1300 iterations of 8192 envs (0.44 s each on an H100: 9.5 min) with Eq 10's ΔT = 200 leave
# room for both stage changes and ~450 iterations at Table I's full mixture. A first pilot
# (results/pilot/) confirmed the timing, not the stages: at c = 0.6 it stayed in stage 1. At
# c = 0.5 the study's first run (results/study/ahc_s0) reached stage 2 at iteration 569 and
# stage 3 at 770, leaving 531 at the full mixture, so 1300 stays (docs/history.md, "Study
# preset"). The cap, had it not, was 2000 iterations, issue 15's ~15 min of training.
defaults:
  - override /sim: warp
# Its keys of one option of a group (sim=warp's compile, payload=staged's ΔT, curriculum=elo's
# K): conf/experiment/study/.
env:
  num_envs: 8192
  # Every study run computes the same way whatever a later default becomes: the throughput
  # levers that experiment=paper turns on (fused kernels and bf16 round differently) stay off,
  # as they were for the nine runs in results/study/.
  compile: false
train:
  iterations: 1300
  # Stretches of a few minutes (benchmarks/device/study.sh) resume from the latest checkpoint:
  # every 100 iterations loses at most ~50 s of a machine taken back.
  checkpoint_every: 100
  keep_checkpoints: 2
  snapshot_every: 25
  log_every: 25
algo:
  compile: false
  amp: false
  networks:
    align_inputs: 0
# The first study's energy gate, pinned (and its Elo update, in conf/experiment/study/curriculum/):
# the nine runs in results/study/ ran them before the defaults moved to the delay-stable K and
# the calibrated, following gate (docs/history.md, "The Elo gain against the delay"; docs/gate.md).
gate:
  lambda_x: 1.0
  lambda_z: 0.164
  epsilon: 0.217
  statistic: step_mean
  threshold: fixed
  bands: [0.0]
  gamma_en: 0.51
