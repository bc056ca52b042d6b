# @package _global_
# GPU preset (the default with CUDA + MuJoCo Warp): thousands of envs, tens of thousands of
# iterations, as in the paper's training (~15k iterations to the first payload stage change).
defaults:
  - override /sim: warp
env:
  num_envs: 8192
train:
  iterations: 30000
  checkpoint_every: 500
  snapshot_every: 50
  log_every: 50
