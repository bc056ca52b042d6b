# @package _global_
# CPU preset (the default without CUDA): the README's `ahc train` on a 2-core machine in about
# 10–15 minutes, long enough to see tracking reward rise and falls drop.
env:
  num_envs: 256
train:
  iterations: 150
  checkpoint_every: 25
  snapshot_every: 5
  log_every: 5
payload:
  advance:
    # A short run: the saturation window shrinks with it (Eq 10's ΔT in iterations).
    window: 30
