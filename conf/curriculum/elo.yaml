# AHC: Elo-rated tasks and PFSP sampling (paper §III-A, Eqs 2–9).
name: elo
# K of Eq 6. ΔR_i = K·N·(S_i − E_i): S and E are O(1/N) per player, so K sets the per-
# iteration move in rating points roughly independently of N. A matchup settles a segment
# (env.resample_s) after its command was drawn, ~21 iterations later, and PFSP draws from the
# ratings: a loop with that delay, which K = 64 (the first study's) sets cycling with a period
# of ~57 iterations (docs/history.md, "Elo ratings at GPU scale", "The Elo gain against the
# delay"). `auto`: the largest K whose delayed loop keeps a gain margin of `gain_margin` at
# the preset's delay (ahc/curriculum/factory.py, elo_schedule): 4.06 at 10 s segments of
# 24 × 20 ms iterations; `ahc show --resolve` does not print it, the run's log does.
k: auto
# The loop's gain per unit of K: the share of a policy-rating error that one update at K = 1
# removes. Measured on the synthetic learner of `ahc curriculum-demo` at 394 matchups per
# iteration (the study's) without delay: a ±50-point kick to the policy rating decays by
# 0.010·K per iteration at K = 4 and 0.008·K at K = 8, 8 seeds (`python benchmarks/elo_delay.py
# --gain`; larger kicks and K decay more slowly than in proportion).
loop_gain: 0.009
# 2 (6 dB): the gain may be twice the measured one before the loop oscillates, for a policy
# whose loop is faster than the synthetic learner's (the study's cycle, 57 iterations, is
# shorter than the learner's 74–77 at K = 64).
gain_margin: 2.0
# Iterations of matchups per rating update: 1, every iteration (the first study's), or
# `segment`, one update per generation of commands (env.resample_s of iterations), which
# makes the delay one update. Expansion follows every iteration's wins either way. Per
# iteration with the smaller `auto` K tracked the synthetic learner faster at the same margin.
update_every: 1
# τ of Eq 4. For N + 1 = 2 the policy's score is S_p = σ((2 s − 1)/τ) (see ahc/curriculum/
# elo.py); τ = 0.5 gives it slope 1 at s = 1/2, i.e. the classical Elo score to first order.
# Smaller τ exaggerates win-rate differences (the demo's sampling gets erratic at 0.2), larger
# τ compresses ratings so far that Eq 7's e_i no longer separates mastered from open tasks.
tau: 0.5
# δ of Eq 2: Laplace's rule of succession (δ = 1), so a task met once is neither a sure win
# nor a sure loss.
delta: 1.0
# Eqs 8–9: Beta(α = 1.8, β = 5.0), the paper's values; its mode (α−1)/(α+β−2) ≈ 0.17 favours
# tasks whose expected score against the policy is about 17 % (challenging but beatable).
alpha: 1.8
beta: 5.0
# Every player starts at 1000 (the usual Elo origin; only differences matter).
initial_rating: 1000.0
# Rating of a task when neighbour expansion activates it: `parent` takes the mean rating of the
# tasks whose success activated it (neighbours are about as hard, and the new task then enters
# near the frontier that PFSP favours), `policy` the policy's rating (e = 0.5), `initial` 1000.
new_task_rating: parent
# Two points the paper leaves open (docs/design.md §3). Eq 3's policy score: `mean_win`,
# q_p = (1/N) Σ s_i, the policy's mean win rate, the reading under which N+1 = 2 gives the
# classical pairwise Elo update. `paper`: Eq 3 as printed, q_p = (1/N) Σ q_i, which gives the
# policy the tasks' mean score (kept for comparison).
policy_score: mean_win
# Who takes part in an update: `played`, only tasks with matchups in this iteration (unplayed
# tasks keep their rating, as absent players do in Elo); `active`, all active tasks, the
# unplayed ones at s = 0.5.
participants: played
