# A PD law through a DC motor's torque-speed envelope: τ = s (kp (q* + o − q) − kd q̇), clipped
# to [τ_lim (−1 − q̇/q̇_max), τ_lim (1 − q̇/q̇_max)] ∩ [−τ_lim, τ_lim] with the Go2's datasheet
# figures (robot.torque_limits, robot.joint_vel_limits: hip/thigh 23.7 N·m, 30.1 rad/s; knee
# 45.43 N·m, 15.7 rad/s). A joint gets its full torque only standing still, none past its
# no-load speed: this is the model that enforces the joint speed limits.
name: dc_motor
# PD gains of a published Go2 config: unitree_rl_gym's go2 (stiffness 20, damping 0.5).
kp: 20.0                 # N·m/rad
kd: 0.5                  # N·m·s/rad
# The same latency and offsets as actuator=network, so that the two differ only in the torque
# law (WTW's lag_timesteps = 6 and motor_offset_range ±0.02 rad).
lag_steps: 6
motor_offset: [-0.02, 0.02]
