# `ahc ablate [OVERRIDES…]`: the default AHC configuration and each variant the overrides name,
# times `seeds`, as one Hydra multirun; every job trains, then evaluates; then `ahc report`.
#
#   ahc ablate gate=off                          # {AHC, gate=off}: the energy-gate ablation
#   ahc ablate curriculum=grid,elo gate=on,off   # the cross product (the default is in it)
#   ahc ablate paper                             # the paper's study: variant=ahc,ahc_wo_gate,wtw
#   ahc ablate gate_split                        # the same and variant=ahc_reward_only
#
# An override of a key in `settings` below, or of Hydra (`hydra/launcher=joblib`), applies to
# every job. Any other override is an axis, and its default value joins it (`gate=off` sweeps
# gate=on,off; `curriculum.k=16` sweeps 64.0,16); the jobs are the cross product of the axes,
# times the seeds. Every job's config is validated first; a job that raises leaves FAILED in its
# folder (first line: the reason), the others go on, and the command then exits with code 1.

# The seeds every variant trains with (the `seed` key of each job); mean ± std over them.
seeds: [0, 1, 2]
# The sweep folder (Hydra's sweep dir): one subfolder per job, and report/ beside them.
# null: RUN_ROOT/ablate_<date>_<time> (a plain value, so a saved config resolves anywhere).
dir: null
# Keys and key prefixes that size or place a run (how long, how many envs, which simulator,
# where it is written) rather than define what is compared: `ahc ablate` applies them to every
# job (sweeping one is an error). They are what the experiment presets (conf/experiment/) set,
# plus batch sizes and bookkeeping. (`ahc report` sets apart runs that differ in any of them but
# the placement and bookkeeping keys of report.ignore.)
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
# Named studies: `ahc ablate NAME` sweeps these variants (conf/variant/) instead of naming them.
studies:
  paper: [ahc, ahc_wo_gate, wtw]   # the paper's AHC, AHC w/o (§V-B) and WTW baseline
  # The paper's three and AHC reward-only (r_en in the reward, not in the success test): a
  # saving of AHC over AHC w/o then splits into the gate's and the reward term's.
  gate_split: [ahc, ahc_reward_only, ahc_wo_gate, wtw]
# Evaluate each job after training (`ahc eval`'s protocols, the eval group).
evaluate: true
