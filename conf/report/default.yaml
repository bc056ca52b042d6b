# `ahc report RUNS_DIR [OVERRIDES…]`: how a folder of runs becomes tables and figures (README,
# "Reproducing the paper").
#
# Trials are averaged inside a run first (metrics over the trials that did not fall), then runs
# of one variant are aggregated over seeds: mean ± sample std (ddof=1, blank with one seed).

# A condition (a payload; a (v_x^cmd, payload) cell) is a failure, × in the tables, when more
# than this fraction of its trials fell (max_payload: failed the course), averaged over the
# seeds: "most trials". A policy that falls in one trial of two cannot carry that load;
# set 0.99 to call a failure only where (almost) every trial failed.
failure_fraction: 0.5
# max_speed: a trial carried its payload when its best sustained forward speed (before any
# fall) reached this (m/s). 0.2 m/s is a slow walk, well above the drift of a robot that only
# stands (|v_x| of a few cm/s, measured on a 30-iteration policy): standing still under 25 kg
# is not carrying it (the paper's 21 kg vs 17 kg come from the max-velocity trials).
moving_speed: 0.2
# max_speed's capacities (heaviest payload before failure, 50 % failure payload) are also given
# with each of these as the speed a trial must reach to have carried its payload (m/s), fixed
# before the second study's first run:
# - 0.2: moving_speed, the rule of the first study's verdicts;
# - 0.5: the slowest command of the tracking grid (Fig 5 bottom), and the mean speed the 1 m/s
#   course asks for (eval.max_payload.min_progress 0.5);
# - 1.0: Table II's command: a policy that cannot reach it under a load cannot run the course;
# - 2.0: the faster of Fig 6's energy speeds: a payload carried at a run, the paper's "agile".
carried_speeds: [0.2, 0.5, 1.0, 2.0]
# The 50 % failure payload: a logistic fit of failure against payload per run, with a percentile
# bootstrap interval (trials resampled with replacement within each payload; ahc.eval.capacity).
capacity:
  # Resamples: a 95 % percentile interval's tails (50 resamples each side at 2000) settle at
  # 1000-2000 (Efron & Tibshirani 1993, §13); a two-parameter fit costs milliseconds each.
  resamples: 2000
  level: 0.95       # the interval's coverage: the conventional 95 %
  seed: 0           # of the resampling, so the same trials give the same interval
# A run that stopped before its train.iterations is reported as a variant of its own, "…
# (unfinished)", its training curves and eval results beside the finished seeds' but never
# averaged with them (its policy is not the variant's final one). false: count it as a seed.
require_complete: true
# Commanded speeds (m/s) of the energy comparison: Fig 6 and the gate's average power saving
# are at the paper's 1 and 2 m/s.
energy_speeds: [1.0, 2.0]
# The gate's power saving compares two variants at a condition only where both ran at least
# this fraction of the commanded speed (mean measured v_x): a robot that stands or shuffles
# draws less power without saving any. 0.8: within one fifth of the command.
tracked_fraction: 0.8
# metrics.csv columns behind Fig 7 and training.csv: the mean episode return and the command
# area (active cells × cell area, m/s·rad/s, the paper's "command area").
reward_column: episode_return
area_column: active_area
# PNG resolution: 150 dpi is sharp on screen and at column width in a PDF.
dpi: 150
# Folder inside RUNS_DIR that receives the CSVs, PNGs and report.md.
out: report
# Keys (and key prefixes) that place a run or keep its books rather than define what it
# learns: runs that differ only in these are seeds of one experiment. Every other key, as the
# run's saved config holds it (an override, a preset's value, a default), sets runs apart:
# runs that differ in one are separate rows, named by it (e.g. "AHC (train.iterations=2)").
# The compile / CUDA-graph / padding levers compute the same steps (docs/benchmarks.md); amp
# and matmul_precision change the arithmetic, so they count.
ignore:
  - seed
  - run_root
  - resume
  - device
  - torch_threads
  - logger
  - distributed
  - nproc_per_node
  - eval
  - play
  - ablate
  - report
  - train.checkpoint_every
  - train.keep_checkpoints
  - train.snapshot_every
  - train.log_every
  - train.reward_window
  - train.cuda_graph
  - train.cuda_graph_warmup
  - sim.threads
  - sim.device
  - sim.graph
  - sim.compile
  - sim.verbose
  - sim.overflow_check_every
  - sim.on_overflow
  - env.compile
  - algo.compile
  - algo.cuda_graph
  - algo.networks.align_inputs

