# @package _global_
# CPU preset (the default without CUDA): the README's `ahc train` on a 2-core machine in 8 to 16
# minutes (8 min 11 s measured on an idle one, 16 min on one shared with other work), long
# enough to see tracking reward rise and falls drop.
#
# A 2-core CPU steps ~10k Go2 control steps/s (4 physics substeps each), so the run sees a few
# million steps: the policy learns to stand, step and start tracking, not to run. To make the
# most of them, the learner is slimmer than conf/'s defaults (which `experiment=paper` keeps):
# a 5-step history instead of 30 and [256, 128, 64] networks. With the full-size networks one PPO update
# of 256 × 24 samples took 3 s here, against 0.8 s of collection (measured).
env:
  num_envs: 256
  history: 5
algo:
  networks:
    actor_hidden: [256, 128, 64]
    critic_hidden: [256, 128, 64]
    adaptation_hidden: [128, 64]
train:
  iterations: 450
  checkpoint_every: 50
  snapshot_every: 5
  log_every: 10
payload:
  advance:
    # A short run: the saturation window shrinks with it (Eq 10's ΔT in iterations).
    window: 30
