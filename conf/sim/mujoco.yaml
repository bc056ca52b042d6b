# MuJoCo on the CPU (docs/design.md §7): num_envs copies stepped in parallel on a persistent
# thread pool (mujoco.rollout), each env with its own MjModel so that payload, friction, contact
# damping, PD gains and motor strength vary per env.
name: mujoco

# Physics step (s) and physics steps per control step: 0.005 s × 4 = 50 Hz policy.
dt: 0.005
decimation: 4

# Worker threads; 0 takes every core this process may run on.
threads: 0
# implicitfast integrates the PD damping (kd q̇ in the actuator bias) and the joint damping
# implicitly, so stiffer gains or lighter links stay stable at dt = 5 ms; it costs the same as
# Euler on a 18-dof model, and MuJoCo Warp has it too.
integrator: implicitfast
# Newton needs 2.7 iterations per step on average here, 8 at the 99th percentile and at most 13
# (16 × 10 s of random targets, 0–25 kg, cap 100). The cap only bounds those rare hard steps,
# but it must cover them: with a cap of 4, every env of a 64-env random-target test diverged
# (elliptic cones, impratio 10), with 10 none did. 20 leaves margin over the worst case seen
# and costs nothing on average (iterations stop at the tolerance).
solver: newton
iterations: 20
ls_iterations: 20
tolerance: 1.0e-8           # MuJoCo's default: iterations stop early once converged
# Friction. MuJoCo's contacts are soft, so a loaded foot creeps under a steady sideways force.
# Measured, 20 s on the default targets (kp 80): with pyramidal cones (impratio 1 or 10) or
# elliptic ones with impratio 1, the 12 and 20 kg stances slide together until the knees touch
# the ground; elliptic cones with impratio 10 hold 20 kg for the 20 s (feet moved 6 mm). The
# price: ~20 % fewer physics steps/s in contact-rich rollouts (64 envs of random targets, 2
# cores: 44k vs 56k with pyramidal). MuJoCo Warp implements both cones.
cone: elliptic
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
