# @package _global_
# GPU preset (the default with CUDA + MuJoCo Warp): thousands of envs, tens of thousands of
# iterations, as in the paper's training (~15k iterations to the first payload stage change).
defaults:
  - override /sim: warp
# Its keys of one option of a group (sim=warp's compile): conf/experiment/paper/.
env:
  num_envs: 8192
  # The throughput levers, on for this preset (docs/benchmarks.md, "the throughput levers
  # measured"): 8192-env training went 437 k -> 590 k env steps/s on an H200 and 403 k -> 546 k
  # on an H100, learning within seed noise. The first run on a machine pays torch.compile's
  # compile (~35 s for the task step, ~6 s for the update, on an H200), cached after that.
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
