# @package _global_
# The second study (docs/reproduction.md, "The second study: settings") on the paper's stated pipeline:
# the same for every variant (`ahc ablate gate_split experiment=study_v2 actuator.path=FILE`).
# Besides the first study's preset (conf/experiment/study.yaml), it changes three things:
# - actuator=network (the paper's Fig 4: an actuator network maps the targets to torques), the
#   file a user's (actuator.path), a lag of 6 physics steps and ±0.02 rad motor offsets (WTW);
# - the Elo update and the energy gate at their principled defaults (curriculum=elo,
#   gate=on), where study 1 pins its K 64 and its fixed γ_en;
# - experiment=paper's throughput levers on, the same for every run (fused kernels and bf16
#   round differently, learning within seed noise: docs/benchmarks.md, "The throughput levers
#   measured").
# train.iterations: a budget, fixed before the study's first run (docs/reproduction.md, "The
# second study: settings"): neither pilot left payload stage 1, so no length reaches stage 3.
defaults:
  - override /sim: warp
  - override /actuator: network
# Its keys of one option of a group (sim=warp's compile, payload=staged's ΔT):
# conf/experiment/study_v2/.
env:
  num_envs: 8192
  compile: true
algo:
  compile: true
  amp: true
  networks:
    align_inputs: 8
train:
  iterations: 3000
  # Stretches of a few minutes on the GPU machine resume from the latest checkpoint: every 100
  # iterations loses at most ~40 s of a machine taken back.
  checkpoint_every: 100
  keep_checkpoints: 2
  snapshot_every: 25
  log_every: 25
