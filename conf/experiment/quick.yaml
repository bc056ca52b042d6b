# @package _global_
# CPU preset (the default without CUDA): the README's `ahc train` on a 2-core machine in 8 to 16
# minutes, long enough to see tracking reward rise and falls drop.
#
# A 2-core CPU steps ~10k Go2 control steps/s (4 physics substeps each), so the run sees a few
# million steps: the policy learns to stand, step and start tracking, not to run. To make the
# most of them, the learner is slimmer than conf/'s defaults (which `experiment=paper` keeps):
# a 5-step history instead of 30 and [256, 128, 64] networks: with the full-size ones the update
# took ~4× the collection time (docs/history.md, "Quick preset").
# Its keys of one option of a group (payload=staged's ΔT): conf/experiment/quick/.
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
