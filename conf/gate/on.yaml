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
# λ_x, λ_z of Eq 12 (s/m, s/rad scale factors): 1 makes the denominator the usual CoT weight ×
# speed; yaw counts like forward speed (an uncalibrated start: docs/gate.md).
lambda_x: 1.0
lambda_z: 1.0
# ε > 0, absent from the paper's Eq 12, keeps it finite when standing still: 0.1 m/s, below
# the smallest speed the grid asks for away from its centre cell, so it barely changes moving
# segments.
epsilon: 0.1
# γ_en: r_en's success threshold, meant to reject the less efficient half of an ungated
# policy's tracked segments (docs/gate.md says how to calibrate it). A trotting Go2 at 1 m/s
# draws ~150 W at ~15 kg, which puts the exponent near 1 and r_en near e^-1 ≈ 0.37; 0.35 is
# that median until a trained ungated run recalibrates it.
gamma_en: 0.35
# g of Eq 12 (m/s²): standard gravity, so the exponent is a cost of transport (dimensionless).
gravity: 9.81
# The last N finished segments' means (power, speeds, masses, r_vx, r_ωz, r_en, verdict) kept
# on the device and written to RUN/segments.pt with every checkpoint: what γ_en, λ_x and λ_z
# are calibrated from (docs/gate.md). 16384 rows × 12 floats (0.8 MB); 0 keeps none.
log_segments: 16384
