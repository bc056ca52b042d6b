# MuJoCo Warp (docs/design.md §7): all num_envs envs as the worlds of one batched model on one
# device, per-world model fields for payload, friction, contact damping, PD gains and motor
# strength, the control step replayed as a captured graph, state and outputs shared with torch
# (no copies).
# The physics keys are those of conf/sim/mujoco.yaml (the same builder compiles the model);
# differences from the CPU defaults are marked "CPU:".
name: warp

# Where the worlds live; it must be the envs' torch device (`device=`, cuda under `auto`).
# cuda (or cuda:N) for training; cpu runs MuJoCo Warp on Warp's CPU device, slowly (tests, CI).
device: cuda

# Physics step (s) and physics steps per control step: 0.005 s × 4 = 50 Hz policy.
dt: 0.005
decimation: 4

# implicitfast, as on the CPU: PD damping and joint damping integrated implicitly. MuJoCo Warp
# implements euler, implicitfast, implicit and rk4 (and its own discrete), newton and cg.
integrator: implicitfast
solver: newton
# Newton iterations. MuJoCo Warp carries the solver warmstart across control steps (the CPU's
# rollout restarts it from zero every control step), so it converges in fewer iterations.
# 8 is the fewest that keep the physics of the converged solve (docs/history.md, "Newton
# iterations"); each iteration is a pass of the whole batch on the GPU (it runs until the
# slowest world converges), so raise it for accuracy, lower it to 4 for speed
# (benchmarks/sim_gpu.py times both). CPU: 20.
iterations: 8
# Linesearch cap: 10 converge the Newton steps (a cap of 4 is what made 4 iterations slide
# under 20 kg); linesearch iterations stop at convergence, so the cap costs nothing unused.
# CPU: 20.
ls_iterations: 10
# MuJoCo Warp computes in float32 and raises any tolerance below 1e-6 to 1e-6. CPU: 1e-8.
tolerance: 1.0e-6
# Friction cones as on the CPU (see conf/sim/mujoco.yaml: elliptic cones with impratio 10 hold
# a 20 kg stance that pyramidal cones let slide); MuJoCo Warp implements both. Pyramidal cones
# converge in fewer Newton iterations (`sim.cone=pyramidal sim.impratio=1` to compare speed).
cone: elliptic
impratio: 10.0

# Capacities, fixed when the simulator is built. An overflow drops contacts or constraint rows:
# the affected envs are set to NaN (the task resets them as blow-ups) and reported (below).
# Contacts per world, pooled over all worlds (capacity nconmax × num_envs, shared): the contact
# buffer also holds the broadphase candidate pairs. 16 is 3.5× the worst average per world
# measured (docs/history.md, "Contact capacities").
nconmax: 16
# Constraint rows per world (not pooled): 3 per contact (elliptic, condim 3; 4 pyramidal) plus
# active joint limits (≤ 12); 128 covers 38 contacts (29 pyramidal) in one world, well past the
# peak measured (docs/history.md, "Contact capacities"). The solver loops over the rows in use,
# so the cap costs memory (tens of kB per world) but no time.
njmax: 128

# Replay the control step (decimation × mujoco_warp.step + output kernels) as one captured
# graph: a CUDA graph on CUDA, Warp's C++ replay on the CPU (measured there: a control step
# 14× faster than plain launches). false: plain launches (also the fallback, with a warning,
# when capture fails).
graph: true
# torch.compile set_params and reset, which the task calls for every env at every step since
# resets are masked: the masked writes and the payload's mass-derived constants (mass matrix
# Schur complement, its 6x6 inverse, invweight0), ~100 small float64 kernels before, fused into
# a few. Off here, on in experiment=paper (measured with env.compile when it fused the constants
# alone, docs/benchmarks.md); the first step of a process pays the compile.
compile: false
# MuJoCo Warp's determinism modes (all of them): contacts sorted into a stable order, constraint
# rows in canonical order, floating-point atomics reduced order-invariantly. Off by default: on
# an H100 it slows stepping 48× and training 20× (docs/benchmarks.md, "Exactness on the GPU").
# A CUDA run is not reproducible bit for bit even with it: on an H100 two sims built alike part
# from the second control step either way (benchmarks/device/det_sim.py, docs/benchmarks.md).
deterministic: false
# Every N control steps, read the overflow record (one host sync) and log a warning with the
# peak contact / constraint counts, or raise with on_overflow: raise. 250 steps = 5 s at 50 Hz.
# 0: only when WarpSim.check() is called.
overflow_check_every: 250
on_overflow: warn        # warn | raise
# Warp's log line per compiled kernel module (hundreds on the first run, ~70 s on an H100).
verbose: false

# One contact model for every collision geom (robot, payload, floor), as conf/sim/mujoco.yaml.
contact:
  # Sliding friction only (3): point feet; torsional/rolling friction would add rows per contact.
  condim: 3
  # Sliding, torsional, rolling; domain randomisation sets the foot and floor sliding value.
  friction: [1.0, 0.005, 0.0001]
  # (time constant s, damping ratio): MuJoCo's default; the ratio is randomised per env.
  solref: [0.02, 1.0]
  solimp: [0.9, 0.95, 0.001, 0.5, 2.0]   # MuJoCo's default impedance
  margin: 0.0                # contacts only when geoms touch
  self_collision: true       # legs can hit each other (parent/child bodies never collide)
