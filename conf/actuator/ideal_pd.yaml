# The first study's actuator (results/study/): MuJoCo's PD position servos at the physics rate,
# τ = clip(s (kp (q* − q) − kd q̇), ±τ_lim) with robot.pd's gains (kp 80, kd 1) and the Go2's
# datasheet peak torques at any joint speed, with no latency (docs/design.md, "Actuators").
# Stronger than the paper's robot: its knees give 45.43 N·m at any speed.
name: ideal_pd
# No latency and no motor offsets: the first study had neither (only these values are valid).
lag_steps: 0
motor_offset: [0.0, 0.0]
