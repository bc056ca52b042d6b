# Energy-aware gating (paper §III-C, Eq 12): r_en in the success test and in the reward.
# The two uses switch separately (`gate.in_success`, `gate.in_reward`). The paper's pair, the
# default of `variant=ahc` / `variant=ahc_wo_gate`: AHC has both, AHC w/o neither (`gate=off`).
# The paper calls Eq 12 "a CoT-like reward" used "as reward gating" and finds AHC w/o's power
# "nearly identical" to WTW's, which has no energy term at all; so w/o drops Eq 12 entirely.
# That pair cannot tell the gate's share of a saving from the reward's: `gate=reward_only`
# (`variant=ahc_reward_only`) keeps the reward term and drops the test (docs/gate.md).
in_success: true
in_reward: true
# Weight of r_en among the reward terms: small next to velocity tracking (1.0), so it shapes
# the gait without buying efficiency with speed.
reward_weight: 0.1
# λ_x, λ_z (s/m, s/rad scale factors) and ε (m/s; ε > 0, absent from the paper's Eq 12, keeps
# it finite when standing still): fitted to the tracked power of the ungated policy the gate
# is to correct, the study's AHC w/o seeds 0–2 (docs/gate.md, "Calibrated on AHC w/o"), so
# that Eq 12's denominator follows what a typical tracked segment draws at every speed.
lambda_x: 1.0
lambda_z: 0.166
epsilon: 0.43
# What the success test compares with γ_en. `segment`: Eq 12 of the segment's mean power and
# mean measured |v_x|, |ω_z|, its energy per distance and weight as a cost of transport is
# (and what `python -m ahc.eval.gate_calibration` recomputes from a segment log under any
# factors). `step_mean`: the mean of per-step r_en (the first study's; a log keeps it only
# under the factors it was trained with).
statistic: segment
# Measured-|v_x| bands (lower edges, m/s; the last open-ended), each with its own γ_en: a
# trained policy's power is not affine in |v_x|, so one γ_en rejects whole bands (docs/gate.md).
bands: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
# The share of each band's tracked matchups (Eq 11 passed, no fall) the gate rejects: the
# least efficient tenth. The paper says only that all three thresholds must hold. Every
# rejection is a lost matchup and lowers its task's win rate: on the synthetic learner, a share
# lost at random raised the samples on mastered cells from 60 % to 75 % at 0.1 and 83 % at
# 0.25, and slowed the frontier by 1.4x and 2.4x (docs/history.md, "The energy gate's share").
# One half ("the less efficient half of an ungated policy's segments") leaves no task winnable
# more than half the time, which Eq 10's c = 0.5 needs. 0.1 binds (the first study's gate
# rejected ~1 %) at a cost the curriculum carries; under `follow`, c is compared times
# (1 − share) (conf/payload/staged.yaml).
reject_share: 0.1
# How γ_en is set. `follow`: each band's γ_en is the `reject_share` quantile of the statistic
# over that band's last `follow.segments` tracked segments, kept in the gate's state, so the
# gate rejects that share of the policy it trains, on any preset and at any stage of training
# (a constant calibrated on one preset's trained policy rejected 73 % of a fresh quick run's
# tracked segments and held its command area at 4 until iteration ~330). `fixed`: `gamma_en`.
threshold: follow
# γ_en per band for `fixed` (one number: every band): the 0.1 quantile of each band of the
# study's AHC w/o seeds 0–2 (33935 tracked segments of 49152) under the factors above, from
#   python -m ahc.eval.gate_calibration results/study/ahc_wo_gate_s0 \
#     results/study/ahc_wo_gate_s1 results/study/ahc_wo_gate_s2 --share 0.1
# which printed P/(m g) ≈ 0.132 + 0.307|v_x| + 0.051|ω_z| (λ_z = c/b, ε = a/b) and these.
gamma_en: [0.648, 0.710, 0.717, 0.706, 0.686, 0.662, 0.626]
follow:
  # ~400 tracked segments per band: the rejected share's standard error is then 1.5 points.
  segments: 400
  # A band rejects nothing before it holds 50 tracked segments (nor does the calibration
  # trust a band's quantile on fewer).
  min_segments: 50
  # The statistic's histogram over [0, 1]: steps of 0.001, a tenth of the spread of a band.
  bins: 1000
# g of Eq 12 (m/s²): standard gravity, so the exponent is a cost of transport (dimensionless).
gravity: 9.81
# The last N finished segments' means (power, speeds, masses, r_vx, r_ωz, r_en, verdict) kept
# on the device and written to RUN/segments.pt with every checkpoint: what γ_en, λ_x and λ_z
# are calibrated from (docs/gate.md). 16384 rows × 12 floats (0.8 MB); 0 keeps none.
log_segments: 16384
