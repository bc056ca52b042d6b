# `ahc play RUN`: watch and steer a run's policy live in a web browser (viser). `ahc play`
# composes the run's own config (RUN/.hydra/config.yaml) with this group, `run_overrides` and
# the command-line overrides, e.g. `ahc play RUN checkpoint=300 play.port=8081 play.num_envs=4`.
# Needs the `play` extra (pip install -e ".[play]": viser).
#
# The envs run at `ahc eval`'s physics (eval.domain_randomization, eval.pushes, eval.init_noise,
# eval.observation_noise, eval.seed in ahc/eval/config.py) with the deterministic policy,
# one control step per sim.dt × sim.decimation of wall time × 1 / speed. Episodes never time out;
# a fall (as in training) resets the env and is counted. The checkpoint is `checkpoint=`
# (eval.checkpoint), as for `ahc eval` and `ahc export`.

# Applied to the run's config before the command line's overrides: CPU MuJoCo whatever the run
# trained on, so a GPU run's checkpoint (sim=warp) plays on a laptop with the same policy file.
# `ahc play RUN sim=warp device=cuda` plays it on the GPU instead.
run_overrides: [sim=mujoco, device=auto]

# Envs stepped side by side; the readouts and the camera follow one of them (the GUI picks).
num_envs: 1
# Drawn this far apart (m) along y: each env is its own world at the origin.
env_spacing: 2.0

# Where the page is served. 127.0.0.1: this machine only (from a laptop, forward the port:
# `ssh -L 8080:localhost:8080 SERVER`); 0.0.0.0: every network interface. Port 0: any free port
# (the printed URL names it). A port in use is an error, not a silent move to the next one.
host: 127.0.0.1
port: 8080

# Simulated seconds per wall-clock second at start (the GUI's speed slider goes up to max_speed).
# When the machine cannot keep up, the readout shows the real factor.
speed: 1.0
max_speed: 4.0

# Commands at start: v_x (m/s), v_y (m/s), ω_z (rad/s). The sliders span the run's command
# ranges (commands.vx_limits, commands.vy_range, commands.wz_limits); the behaviour sliders
# span env.behaviour's ranges and start at env.behaviour.nominal.
command: [0.0, 0.0, 0.0]
# Payload at start and the slider's top (kg). A change applies live, to every env at once
# (mass and inertia of the welded box), and stays for the resets after a fall.
payload_kg: 0.0
payload_max_kg: 25.0
# The push buttons add this planar base velocity (m/s), in the robot's frame, like training's
# random pushes (env.randomize.push_max_vel) but aimed.
push_speed: 1.0

# Readouts: measured velocities and power (Eq 13) are means over this window (a trot surges
# each step), refreshed readout_hz times a second; the scene is redrawn at most fps times a second.
window_s: 0.5
readout_hz: 5.0
fps: 30.0

# The camera looks at the followed robot from this distance (m), azimuth (degrees from +x,
# counter-clockwise seen from above: 180 looks along +x from behind an unturned robot) and
# elevation (degrees above the horizon). The view follows the robot (the world is drawn
# shifted under it) unless the GUI's follow box is cleared.
camera:
  distance: 2.0
  azimuth: 225.0
  elevation: 20.0
# Floor grid: line spacing (m) and size (m) of the patch kept under the followed robot.
floor:
  cell_m: 0.5
  size_m: 20.0
