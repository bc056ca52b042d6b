"""``ahc play RUN``: serve a run's policy live in the browser (viser) and step it in real time.

The main thread runs the loop: apply what the GUI asked for, step the envs when their time has
come (one control step per ``dt / speed`` of wall time), redraw the robots at ``play.fps`` and
the readouts at ``play.readout_hz``. The GUI's callbacks (viser's threads) only queue events;
the sliders are read by the loop, so the envs are touched by one thread.
"""

from __future__ import annotations

import errno
import os
import queue
import socket
import time
from collections import deque
from collections.abc import Sequence

from omegaconf import DictConfig, OmegaConf

from ahc import preflight
from ahc.envs.observations import BEHAVIOUR_KEYS
from ahc.envs.robots.builder import LEGS
from ahc.errors import AhcError
from ahc.eval.policy import run_policy
from ahc.play.config import COMMAND_RANGES, play_config
from ahc.play.scene import PlayScene
from ahc.play.session import PlaySession
from ahc.rundir import RunDir

INSTALL_HINT = 'pip install -e ".[play]" (viser)'
# Slider steps: 5 cm/s, 0.05 rad/s, 0.5 kg; the speed factor in 5 % steps.
_COMMAND_STEP, _PAYLOAD_STEP, _SPEED_STEP = 0.05, 0.5, 0.05
# Behind real time by more than this (s), the loop stops catching up: a slow machine plays
# slower instead of in bursts.
_MAX_LAG_S = 0.2
# The real speed factor shown is measured over this much wall time (s): the loop steps in
# bursts of up to _MAX_LAG_S when it catches up, which a shorter window would show as jitter.
_REAL_SPEED_WINDOW_S = 1.0
# Longest sleep of the loop (s), so that GUI events are served promptly while paused.
_MAX_SLEEP_S = 0.02
# With no browser connected the loop only looks for one this often: the first frame waits at
# most this long, and an idle `ahc play` costs no CPU.
_IDLE_POLL_S = 0.1
# Push buttons: label → direction in the robot's frame (forward, left).
PUSHES = {"forward": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
_UNITS = {"v_x": "m/s", "v_y": "m/s", "ω_z": "rad/s"}


def require_viser():
    """The viser module, or a one-line error saying what to install."""
    try:
        import viser
    except ImportError:
        raise AhcError(f"ahc play needs viser: {INSTALL_HINT}") from None
    return viser


def check_port(host: str, port: int) -> None:
    """A one-line error when ``host:port`` cannot be listened on (viser would silently take the
    next free port, and the URL a user was told would show something else)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise AhcError(f"play.host={host}: cannot resolve it ({exc.strerror})") from None
    family, kind, proto, _, addr = infos[0]
    with socket.socket(family, kind, proto) as s:
        # As the server will: a socket of a previous session in TIME_WAIT does not count as a user.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            why = "in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or type(exc).__name__)
            raise AhcError(
                f"play.port={port}: cannot listen on {host}:{port} ({why}); "
                "choose another with play.port=N (0: any free port)"
            ) from None


def page_url(host: str, port: int) -> str:
    """What to open: a wildcard address is reached through this machine's name."""
    shown = socket.gethostname() if host in ("0.0.0.0", "::", "") else host
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{port}"


class PlayGui:
    """The control panel: command, payload and behaviour sliders, simulation buttons, readouts."""

    def __init__(self, server, session, cfg: DictConfig):
        gui = server.gui
        pcfg = cfg.play
        self.session = session
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False)
        self.readout = gui.add_markdown("starting…")
        with gui.add_folder("Command"):
            self.command = []
            for (name, key), value in zip(COMMAND_RANGES, pcfg.command, strict=True):
                lo, hi = (float(v) for v in OmegaConf.select(cfg, key))
                self.command.append(
                    gui.add_slider(f"{name} ({_UNITS[name]})", lo, hi, _COMMAND_STEP, float(value))
                )
            self._on(gui.add_button("zero command"), "zero")
        with gui.add_folder("Payload"):
            self.payload = gui.add_slider(
                "payload (kg)",
                0.0,
                float(pcfg.payload_max_kg),
                _PAYLOAD_STEP,
                float(pcfg.payload_kg),
                hint="Applied live to every env (mass and inertia of the box), kept after a fall.",
            )
        with gui.add_folder("Behaviour", expand_by_default=False):
            # A behaviour held constant in training (roll, by default) gets no slider.
            self.behaviour = {}
            for k, key in enumerate(BEHAVIOUR_KEYS):
                lo, hi = session.behaviour_lo[k], session.behaviour_hi[k]
                if hi > lo:
                    step = (hi - lo) / 100
                    self.behaviour[k] = gui.add_slider(key, lo, hi, step, session.behaviour_nominal[k])
            self._on(gui.add_button("nominal behaviour"), "nominal")
        with gui.add_folder("Simulation"):
            self.paused = gui.add_checkbox("pause", False)
            self._on(gui.add_button("step", hint="One control step (while paused)."), "step")
            self._on(gui.add_button("reset", hint="Every env back to its start."), "reset")
            self.speed = gui.add_slider(
                "speed (×)", _SPEED_STEP, float(pcfg.max_speed), _SPEED_STEP, float(pcfg.speed)
            )
            push = gui.add_button_group("push", list(PUSHES))
            push.on_click(lambda event: self.events.put(("push", event.target.value)))
            self.follow = gui.add_checkbox("follow", True, hint="Keep the robot in view.")
            n = session.num_envs
            self.env = gui.add_slider("env", 0, n - 1, 1, 0) if n > 1 else None
        self.push_speed = float(pcfg.push_speed)
        self._applied = self._wanted()

    def _on(self, button, event: str) -> None:
        button.on_click(lambda _: self.events.put((event,)))

    @property
    def followed(self) -> int:
        return int(self.env.value) if self.env is not None else 0

    def _wanted(self) -> tuple:
        return (
            tuple(float(s.value) for s in self.command),
            float(self.payload.value),
            {k: float(s.value) for k, s in self.behaviour.items()},
        )

    def apply(self) -> None:
        """Pass the queued events and every changed slider on to the session."""
        s = self.session
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                break
            if event[0] == "zero":
                for slider in self.command:
                    slider.value = 0.0
            elif event[0] == "nominal":
                for k, slider in self.behaviour.items():
                    slider.value = s.behaviour_nominal[k]
            elif event[0] == "step" and self.paused.value:
                s.step()
            elif event[0] == "reset":
                s.reset()
            elif event[0] == "push":
                forward, left = PUSHES[event[1]]
                s.push(forward * self.push_speed, left * self.push_speed)
        wanted = self._wanted()
        command, payload, behaviour = wanted
        if command != self._applied[0]:
            s.set_command(*command)
        if payload != self._applied[1]:
            s.set_payload(payload)
        if behaviour != self._applied[2]:
            values = list(s.behaviour_nominal)
            for k, v in behaviour.items():
                values[k] = v
            s.set_behaviour(values)
        self._applied = wanted

    def show(self, real_speed: float | None) -> None:
        self.readout.content = readout_markdown(
            self.session.readout(self.followed),
            speed=float(self.speed.value),
            real_speed=real_speed,
            paused=bool(self.paused.value),
            env=self.followed if self.env is not None else None,
        )


def readout_markdown(r, *, speed: float, real_speed: float | None, paused: bool, env: int | None) -> str:
    """The readout panel: commanded vs measured velocities, power, payload, gait, falls."""
    state = "**paused**" if paused else f"speed ×{speed:.2f}"
    if real_speed is not None and not paused:
        state += f" (real ×{real_speed:.2f})"
    who = f"env {env} · " if env is not None else ""
    rows = [
        f"| {name} ({_UNITS[name]}) | {c:+.2f} | {m:+.2f} |"
        for (name, _), c, m in zip(COMMAND_RANGES, r.command, r.measured, strict=True)
    ]
    feet = " ".join(f"{leg} {'●' if on else '○'}" for leg, on in zip(LEGS, r.contact, strict=True))
    clock = " ".join("●" if on else "○" for on in r.stance)
    return "\n".join(
        [
            f"{who}t {r.time_s:.2f} s · {state}",
            "",
            "| | command | measured |",
            "|:--|--:|--:|",
            *rows,
            "",
            f"**power** {r.power_w:.0f} W · **payload** {r.payload_kg:.1f} kg  ",
            f"**gait** {r.step_frequency_hz:.1f} Hz, phase {r.gait_phase:.2f}  ",
            f"**feet down** {feet} (clock: {clock})  ",
            f"**falls** {r.falls}" + (f" (all envs {r.falls_total})" if env is not None else ""),
        ]
    )


def play(run_dir: str | os.PathLike, overrides: Sequence[str] = (), *, console=None) -> None:
    """Serve ``run_dir``'s policy on ``play.host:play.port`` until Ctrl-C."""
    viser = require_viser()
    run = RunDir(run_dir)
    cfg = play_config(run, overrides)
    pcfg = cfg.play
    host, port = str(pcfg.host), int(pcfg.port)
    check_port(host, port)
    policy, device, iteration = run_policy(run, cfg)
    preflight.check_play_memory(cfg, device)
    if console is None:
        from rich.console import Console

        console = Console()
    session = PlaySession(cfg, policy, device)
    server = None
    try:
        server = viser.ViserServer(host=host, port=port, label="ahc play", verbose=False)
        if port and server.get_port() != port:  # taken between the check and the server's bind
            raise AhcError(f"play.port={port}: in use; choose another with play.port=N (0: any free port)")
        robot = session.sim.robot
        scene = PlayScene(
            server,
            robot.model,
            robot.trunk_body_id,
            session.num_envs,
            pcfg,
            robot.model.geom_rgba[robot.floor_geom_id],
        )
        cam, target = scene.camera(float(cfg.env.base_height_target))
        server.initial_camera.position = tuple(cam)
        server.initial_camera.look_at = tuple(target)
        gui = PlayGui(server, session, cfg)
        console.print(
            f"[bold]ahc play[/bold] {run.root}  checkpoint {cfg.eval.checkpoint} (iteration {iteration})  "
            f"device {device}  sim {cfg.sim.name}  envs {session.num_envs}",
            soft_wrap=True,
        )
        console.print(f"ahc play: open {page_url(host, server.get_port())}  (Ctrl-C stops)", soft_wrap=True)
        _loop(session, gui, scene, pcfg, connected=lambda: bool(server.get_clients()))
    except KeyboardInterrupt:
        pass
    finally:
        if server is not None:
            server.stop()
        session.close()
    console.print("ahc play: stopped", soft_wrap=True)


def _loop(session, gui: PlayGui, scene, pcfg: DictConfig, connected=lambda: True) -> None:
    """Step, draw and read out in real time while a browser is ``connected``; idle otherwise."""
    dt = session.dt
    draw_every, read_every = 1.0 / float(pcfg.fps), 1.0 / float(pcfg.readout_hz)
    now = time.perf_counter()
    next_step, last_draw, last_read = now, -draw_every, -read_every
    marks = deque([(now, session.steps)])  # (wall time, steps) of the readouts in the last second
    while True:
        if not connected():
            # Nobody watching: no physics, no drawing (the server only waits for a browser), and
            # no catching up on the time missed once one connects.
            time.sleep(_IDLE_POLL_S)
            next_step = time.perf_counter()
            marks = deque([(next_step, session.steps)])
            continue
        gui.apply()
        now = time.perf_counter()
        if gui.paused.value:
            next_step = now
        elif now >= next_step:
            session.step()
            next_step += dt / float(gui.speed.value)
            if now - next_step > _MAX_LAG_S:
                next_step = now
        if now - last_draw >= draw_every:
            pos, quat = session.body_poses()
            scene.update(pos, quat, env=gui.followed, follow=bool(gui.follow.value))
            last_draw = now
        if now - last_read >= read_every:
            while len(marks) > 1 and now - marks[1][0] >= _REAL_SPEED_WINDOW_S:
                marks.popleft()
            wall = now - marks[0][0]
            gui.show((session.steps - marks[0][1]) * dt / wall if wall > 0 else None)
            marks.append((now, session.steps))
            last_read = now
        wait = min(next_step, last_draw + draw_every, last_read + read_every) - time.perf_counter()
        if wait > 0:
            time.sleep(min(wait, _MAX_SLEEP_S))
