# @package _global_
# GPU preset (the default with CUDA + MuJoCo Warp): thousands of envs, tens of thousands of
# iterations, as in the paper's training (~15k iterations to the first payload stage change).
defaults:
  - override /sim: warp
# Its keys of one option of a group (sim=warp's compile): conf/experiment/paper/.
env:
  num_envs: 8192
  # The throughput levers, on for this preset: faster training, learning within seed noise
  # (docs/benchmarks.md, "The throughput levers measured"). The first run on a machine pays
  # torch.compile's compile, cached after that.
  compile: true
algo:
  compile: true
  amp: true
  networks:
    align_inputs: 8
train:
  iterations: 30000
  checkpoint_every: 500
  snapshot_every: 50
  log_every: 50
