# The paper's actuator (its Fig 4: "the actuator network maps [the target joint angles] to the
# final motor torques", in a pipeline built on Walk-These-Ways): a network in WTW's file format
# evaluated at the physics rate. Per joint its input is (q − q*) now and at the two previous
# physics steps, then q̇ now and at the two previous steps; its output, × motor strength
# (env.randomize.motor_strength, WTW's 0.9-1.1), is clipped to robot.torque_limits. The gain
# factors env.randomize.kp_factor / kd_factor do not apply (WTW turns them off with it too).
name: network
# The network file (TorchScript). The project ships none: point this at your own copy, e.g.
# Walk-These-Ways' resources/actuator_nets/unitree_go1.pt (MIT licence, a Go1's motors: it
# gives every joint alike ~24 N·m at most, where the Go2's knee is rated 45.43 N·m).
path: null
# Physics steps between a target and the motor seeing it: WTW's lag_timesteps = 6 (30 ms at
# 200 Hz), the latency its policies were trained with for the real Go1.
lag_steps: 6
# Per-env, per-joint target offset (rad), uniform in this range at every reset: WTW's
# motor_offset_range, a motor's calibration error. Evaluation without randomisation uses 0.
motor_offset: [-0.02, 0.02]
