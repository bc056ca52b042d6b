# @package _global_
# The reproduction study on one GPU (docs/reproduction.md): the same for every variant
# (`ahc ablate paper experiment=study`). 1300 iterations of 8192 envs with Eq 10's ΔT = 200 train
# the whole dual-axis curriculum: both stage changes, then ~450 iterations at Table I's full
# mixture (docs/history.md, "Study preset").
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
