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
# Newton stops at the tolerance (~3 iterations per step on average); the cap bounds the rare
# hard steps and must cover them: 4 diverged, 20 leaves margin over the worst seen (13;
# docs/history.md, "Newton iterations").
solver: newton
iterations: 20
ls_iterations: 20
tolerance: 1.0e-8           # MuJoCo's default: iterations stop early once converged
# Friction. MuJoCo's contacts are soft, so a loaded foot creeps under a steady sideways force:
# elliptic cones with impratio 10 hold a 20 kg stance where pyramidal ones let it slide, for
# ~20 % fewer physics steps/s (docs/history.md, "Friction cones"). MuJoCo Warp has both.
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
