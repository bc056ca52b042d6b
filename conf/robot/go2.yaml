# Unitree Go2, the embedded default: ahc/envs/robots/go2.xml, written for this project from the
# robot's published physical facts (Unitree's URDF / datasheet), collision primitives only, so it
# needs no download. Built by ahc.envs.robots.build_robot together with the sim group.
defaults:
  - schema/embedded@_here_  # the types and checks: ahc/envs/config.py (EmbeddedRobotCfg)
  - _self_

name: go2
model:
  source: embedded          # package data (menagerie: the mujoco-menagerie package)
  file: go2.xml             # under ahc/envs/robots/
  # How the base model names things; the builder renames them to the canonical names the task
  # uses (trunk, {leg}_{part} bodies and joints, {leg}_foot geoms). {leg} ∈ FL FR RL RR,
  # {part} ∈ hip thigh calf.
  names:
    trunk: trunk
    body: "{leg}_{part}"
    joint: "{leg}_{part}"
    foot_geom: "{leg}_foot"

# PD position control at the physics rate (docs/design.md §7): τ = kp (q* − q) − kd q̇, then
# the torque limit. kp = 80, four times WTW's Go1 gain, is the lowest whose default stance holds
# 20 kg (docs/history.md, "PD gains"); kd = 1.0 keeps WTW's damping ratio (kd ∝ √kp).
pd:
  kp: 80.0                  # N·m/rad
  kd: 1.0                   # N·m·s/rad

# Go2 motor peak torques (Unitree datasheet): hip and thigh 23.7 N·m, knee 45.43 N·m
# (the knee linkage adds ~1.9x reduction). They are the actuators' forcerange.
torque_limits:
  hip: 23.7
  thigh: 23.7
  calf: 45.43
# URDF joint speed limits (rad/s): 30.1 hip/thigh, 15.7 knee. Recorded for the task's penalties;
# MuJoCo has no joint speed limit, the physics does not enforce them.
joint_vel_limits:
  hip: 30.1
  thigh: 30.1
  calf: 15.7

# Standing pose (rad), the PD targets at rest and the zero of the policy's actions. thigh 0.8,
# calf −1.5 is the usual Go2 locomotion stance (Unitree's RL configs: thigh 0.8–1.0, calf −1.5;
# Menagerie's home key crouches more, 0.9 / −1.8): the feet sit 1.6 cm behind the hips, the knee's lever arm on
# the body weight is 0.14 m (0.17 m in the deeper crouch), which is what lets kp = 80 hold 20 kg.
# Hip abduction 0: the feet under the hips, 0.142 m either side of the centre line.
default_joint_pos:
  hip: 0.0
  thigh: 0.8
  calf: -1.5
# Base height (m) at reset: the default pose's leg (0.311 m hip to foot centre, + 0.022 m foot
# radius = 0.333 m) plus 1.7 cm of clearance, so no foot starts inside the floor.
init_height: 0.35

# The payload (docs/design.md §7): a box welded on top of the trunk, its mass and centre-of-mass
# offset set per env at every reset. Its geometry is only for contacts and looks; its inertia is
# a solid box's of the current mass.
payload:
  # Half extents (m): 0.30 × 0.14 × 0.08 m holds 20 kg at ~6 g/cm³ (a steel plate stack). It is
  # shorter than the 0.376 m trunk, wider than the 0.094 m trunk box but inside the hips (0.28 m
  # apart), and flat, to keep the centre of mass low.
  half_size: [0.15, 0.07, 0.04]
  # Centre (m, trunk frame): right on the trunk's top face (z = 0.057) and above the trunk origin.
  pos: [0.0, 0.0, 0.097]
  # Mass at compile time (kg). 0 is a valid payload: the body is welded, MuJoCo needs no mass
  # for it, and set_params writes the per-env mass.
  nominal_mass: 0.0
  # The heaviest payload training may ask for (kg): payload.range and payload.stages (the
  # evaluation's grids answer to eval.payload_limit_kg, ahc/eval/config.py). 30 kg is twice the
  # robot's own 15.2 kg: the PD stance already kneels at 25 kg (docs/history.md, "PD gains"),
  # the paper's best policy carries 21 kg, and the box above could not hold more than ~38 kg
  # even of lead (3.4 L × 11.3 kg/L). A larger value is a typo (500 for 5.00), not an experiment.
  max_mass: 30.0
  rgba: [0.95, 0.55, 0.1, 1.0]  # orange, to tell it from the grey robot in renders

# Touch zones (sites) around the feet, trunk, payload, thighs and calves are the bodies' collision
# geometry grown by this margin (m): contact points of soft contacts sit up to a few mm inside the
# surfaces, and 1 cm keeps them inside with no risk of reaching a neighbouring zone.
contact_zone_margin: 0.01

# Colour of the floor plane when the base model has none (the embedded model has its own).
floor_rgba: [0.3, 0.35, 0.4, 1.0]
