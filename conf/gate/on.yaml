# Energy-aware gating (paper §III-C, Eq 12): r_en in the success test and in the reward.
# The two uses switch separately (`gate.in_success`, `gate.in_reward`). The paper's pair, the
# default of `variant=ahc` / `variant=ahc_wo_gate`: AHC has both, AHC w/o neither (`gate=off`).
# The paper calls Eq 12 "a CoT-like reward" used "as reward gating" and finds AHC w/o's power
# "nearly identical" to WTW's, which has no energy term at all; so w/o drops Eq 12 entirely.
# That pair cannot tell the gate's share of a saving from the reward's: `gate=reward_only`
# keeps the reward term and drops the test, and `ahc ablate gate=on,reward_only` isolates the
# gate (docs/gate.md).
in_success: true
in_reward: true
# Weight of r_en among the reward terms: small next to velocity tracking (1.0), so it shapes
# the gait without buying efficiency with speed.
reward_weight: 0.1
# λ_x, λ_z, ε and γ_en: calibrated from the study pilot's segment log (docs/gate.md, "The
# values"): λ_z and ε from the fit of its tracked power, P/(m g) ≈ 0.088 + 0.407|v_x| +
# 0.067|ω_z|, so that one γ_en judges every speed; γ_en rejects 10 % of the slowest band's
# tracked matchups and none of the faster ones. The uncalibrated start (λ_z = 1, ε = 0.1,
# γ_en = 0.35) rejected none.
# λ_x, λ_z of Eq 12 (s/m, s/rad scale factors).
lambda_x: 1.0
lambda_z: 0.164
# ε > 0, absent from the paper's Eq 12, keeps it finite when standing still (m/s).
epsilon: 0.217
# γ_en: r_en's success threshold.
gamma_en: 0.51
# g of Eq 12 (m/s²): standard gravity, so the exponent is a cost of transport (dimensionless).
gravity: 9.81
# The last N finished segments' means (power, speeds, masses, r_vx, r_ωz, r_en, verdict) kept
# on the device and written to RUN/segments.pt with every checkpoint: what γ_en, λ_x and λ_z
# are calibrated from (docs/gate.md). 16384 rows × 12 floats (0.8 MB); 0 keeps none.
log_segments: 16384
