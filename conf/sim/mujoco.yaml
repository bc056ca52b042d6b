# MuJoCo on the CPU (SPEC §3): num_envs copies stepped in parallel on a persistent thread pool
# (mujoco.rollout), each env with its own MjModel so that payload, friction, contact damping, PD
# gains and motor strength vary per env.
name: mujoco

# Physics step (s) and physics steps per control step: 0.005 s × 4 = 50 Hz policy (SPEC §3).
dt: 0.005
decimation: 4

# Worker threads; 0 takes every core this process may run on.
threads: 0
# Warm-start the constraint solver of each control step's first substep from the previous
# step's last acceleration (mujoco.rollout does not hand back MuJoCo's own warmstart; within a
# control step the substeps carry it). See benchmarks/sim_cpu.py for what it changes.
warmstart: true

# implicitfast integrates the PD damping (kd q̇ in the actuator bias) and the joint damping
# implicitly, so stiffer gains or lighter links stay stable at dt = 5 ms; it costs the same as
# Euler on a 18-dof model, and MuJoCo Warp has it too.
integrator: implicitfast
# Newton usually converges in 1–2 iterations here; the cap only bounds the rare hard step
# (a 20 kg landing). With impratio 10, caps of 4 let some of those steps diverge; 10 / 20 never
# did in the stand + random-target checks, and cost the same on average.
solver: newton
iterations: 10
ls_iterations: 20
tolerance: 1.0e-8           # MuJoCo's default: iterations stop early once converged
# Pyramidal cones: cheaper than elliptic, the usual choice for batched legged RL (Menagerie's
# MJX Go2 too). impratio 10 makes friction 10× stiffer than the normal force: with 1, loaded feet
# creep outwards (20 kg: hips splay by 0.26 rad in 4 s and the trunk sinks 5 cm); with 10 they
# hold (0.08 rad). 100, Menagerie's value, diverged at the iteration caps above.
cone: pyramidal
impratio: 10.0

# One contact model for every collision geom (robot, payload, floor), replacing the base model's.
contact:
  # Sliding friction only (3): the feet are spheres; torsional/rolling friction (4, 6) would add
  # constraint rows per contact for little effect on a point foot.
  condim: 3
  # Sliding, torsional, rolling. Sliding 1.0 is legged_gym's nominal ground friction; domain
  # randomisation sets the foot and floor values per env. The other two are MuJoCo's defaults.
  friction: [1.0, 0.005, 0.0001]
  # (time constant s, damping ratio): MuJoCo's default; the time constant must be >= 2 dt
  # (checked). The damping ratio is what domain randomisation varies per env.
  solref: [0.02, 1.0]
  solimp: [0.9, 0.95, 0.001, 0.5, 2.0]   # MuJoCo's default impedance
  margin: 0.0                # contacts only when geoms touch: no early, force-free contacts
  # Legs can hit each other (WTW simulates self-collisions); parent/child bodies never collide.
  self_collision: true
