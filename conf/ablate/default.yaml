# `ahc ablate [OVERRIDES…]` (examples: `ahc ablate --help`): the types, what each key means and
# the checks are AblateCfg's (ahc/ablate.py).
defaults:
  - schema/ablate@_here_
  - _self_

# The study's three seeds (docs/reproduction.md): a verdict needs at least two of each variant.
seeds: [0, 1, 2]
# null: a new folder per ablation, named by its start time (a plain value, so a saved config
# resolves anywhere).
dir: null
# What the experiment presets (conf/experiment/) set, plus batch sizes and bookkeeping: keys that
# size or place a run (how long, how many envs, which simulator, where it is written) rather
# than define what is compared.
settings:
  - seed
  - run_root
  - resume
  - device
  - torch_threads
  - logger
  - distributed
  - nproc_per_node
  - experiment
  - sim
  - train
  - eval
  - play
  - ablate
  - report
  - env.num_envs
  - env.history
  - algo.networks
  - algo.num_steps
  - algo.num_minibatches
  - payload.advance.window
studies:
  paper: [ahc, ahc_wo_gate, wtw]   # the paper's AHC, AHC w/o (§V-B) and WTW baseline
  # The paper's three and AHC reward-only (r_en in the reward, not in the success test): a
  # saving of AHC over AHC w/o then splits into the gate's and the reward term's.
  gate_split: [ahc, ahc_reward_only, ahc_wo_gate, wtw]
# Every job evaluated: the report's tables and verdicts are read from the eval's CSVs.
evaluate: true
