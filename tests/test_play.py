"""`ahc play`: the session behind the page (commands, live payload, pushes), the config of a GPU
run played on CPU MuJoCo, one-line errors, and the page itself in headless Chromium.

The runs played are tests/data/walker (experiment=quick's 450 iterations, see
tests/make_walker.py): a run trained for seconds stands still at any command, so it could not
show the measured speed following v_x.
"""

import importlib.util
import io
import math
import os
import pathlib
import queue
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import torch
from cli_helpers import one_line_error
from cli_helpers import run_ahc as ahc
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.envs.rotations import yaw
from ahc.eval.policy import eval_device, run_policy
from ahc.play.config import play_config
from ahc.play.session import PlaySession
from ahc.rundir import RunDir

ROOT = pathlib.Path(__file__).resolve().parents[1]
WALKER = ROOT / "tests" / "data" / "walker"
SCREENSHOT = ROOT / "docs" / "img" / "play.png"
CHROMIUM = "/usr/bin/chromium"
# Headless on a CPU, in a closed network: without the last five Chromium keeps trying to reach
# Google's services; --no-sandbox because CI runs as root.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ONE_THREAD = "sim.threads=1"


# ---------------------------------------------------------------- the session


@pytest.fixture(scope="module")
def session():
    run = RunDir(WALKER)
    cfg = play_config(run, [ONE_THREAD])
    policy, device, _ = run_policy(run, cfg)
    s = PlaySession(cfg, policy, device)
    yield s
    s.close()


def steps(s: PlaySession, n: int) -> None:
    for _ in range(n):
        s.step()


def test_the_measured_speed_follows_the_command(session):
    session.set_command(0.0, 0.0, 0.0)
    session.reset()
    steps(session, 100)
    standing = session.readout()
    session.set_command(1.0, 0.0, 0.0)
    steps(session, 100)
    walking = session.readout()
    assert standing.command == (0.0, 0.0, 0.0) and abs(standing.measured[0]) < 0.3
    assert walking.command == (1.0, 0.0, 0.0) and walking.measured[0] > 0.6, walking
    assert walking.power_w > standing.power_w > 0
    assert walking.falls == 0 and 0.0 <= walking.gait_phase < 1.0 and walking.time_s == pytest.approx(4.0)
    # The policy sees the new command from the next step on, not at the next reset.
    scale = float(session.task.cfg.observation.scales.lin_vel)
    torch.testing.assert_close(session.task.cmd[:, 0], torch.full((1,), 1.0))
    assert float(session.task.obs.history[0, -1, 3]) == pytest.approx(1.0 * scale)


def test_the_payload_changes_live_and_stays_after_a_reset(session):
    sim, pid = session.sim, session.sim.robot.payload_body_id
    robot_mass = sim.robot.robot_mass
    session.set_payload(12.0)
    assert float(sim.total_mass[0]) == pytest.approx(robot_mass + 12.0)
    assert sim.models[0].body_mass[pid] == pytest.approx(12.0)
    steps(session, 5)
    session.reset()
    assert float(sim.total_mass[0]) == pytest.approx(robot_mass + 12.0)
    assert session.readout().payload_kg == 12.0
    session.set_payload(0.0)
    assert float(sim.total_mass[0]) == pytest.approx(robot_mass)


def test_a_push_adds_velocity_in_the_robots_frame(session):
    session.reset()
    steps(session, 10)
    sim = session.sim
    heading = float(yaw(sim.qpos[:1, 3:7])[0])
    before = sim.qvel[0, :2].clone()
    session.push(0.0, 1.0)  # to its left, whatever way it faces
    left = torch.tensor([-math.sin(heading), math.cos(heading)])
    torch.testing.assert_close(sim.qvel[0, :2] - before, left, atol=1e-5, rtol=0)
    falls = session.readout().falls
    session.push(0.0, 6.0)  # a shove no policy of this run stands
    steps(session, 50)
    assert session.readout().falls > falls


def test_the_behaviour_command_changes_live_and_stays_after_a_reset(session):
    values = list(session.behaviour_nominal)
    values[1] = 2.0  # step frequency (Hz)
    session.set_behaviour(values)
    phase = float(session.task.gait.phase[0])
    session.step()
    assert float(session.task.gait.phase[0]) == pytest.approx((phase + 2.0 * session.dt) % 1.0, abs=1e-6)
    session.reset()
    assert session.readout().step_frequency_hz == pytest.approx(2.0)
    session.set_behaviour(session.behaviour_nominal)


def test_a_gpu_runs_checkpoint_plays_on_cpu_mujoco(tmp_path):
    # The walker as if trained on a GPU: sim=warp, device=cuda in its saved config and choices.
    run = tmp_path / "gpu_run"
    shutil.copytree(WALKER, run)
    saved = OmegaConf.load(run / ".hydra" / "config.yaml")
    saved.sim = compose(["sim=warp"], check=False).sim
    saved.device = "cuda"
    OmegaConf.save(saved, run / ".hydra" / "config.yaml")
    hydra = OmegaConf.load(run / ".hydra" / "hydra.yaml")
    hydra.hydra.runtime.choices.sim = "warp"
    OmegaConf.save(hydra, run / ".hydra" / "hydra.yaml")

    cfg = play_config(RunDir(run), [ONE_THREAD])
    assert cfg.sim.name == "mujoco" and eval_device(cfg) == torch.device("cpu")
    policy, device, iteration = run_policy(RunDir(run), cfg)
    s = PlaySession(cfg, policy, device)
    try:
        s.step()
        assert iteration == 450 and np.isfinite(s.body_poses()[0]).all()
    finally:
        s.close()
    # The command line still wins over play.run_overrides.
    assert play_config(RunDir(run), ["sim=warp"]).sim.name == "warp"


# ---------------------------------------------------------------- bad input


def test_bad_input_is_one_line(tmp_path, capsys):
    pytest.importorskip("viser")
    bare = tmp_path / "bare"
    shutil.copytree(WALKER / ".hydra", bare / ".hydra")
    assert "no such run folder" in one_line_error(capsys, "play", str(tmp_path / "nowhere"))
    assert "no checkpoint latest.pt" in one_line_error(capsys, "play", str(bare))
    assert "play.port=70000" in one_line_error(capsys, "play", str(WALKER), "play.port=70000")
    assert "play.num_envs=0" in one_line_error(capsys, "play", str(WALKER), "play.num_envs=0")
    assert "outside commands.vx_limits" in one_line_error(capsys, "play", str(WALKER), "play.command=[9,0,0]")
    assert "payload_kg=30" in one_line_error(capsys, "play", str(WALKER), "play.payload_kg=30")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        err = one_line_error(capsys, "play", str(WALKER), f"play.port={port}")
    assert f"play.port={port}: cannot listen on 127.0.0.1:{port} (in use)" in err
    assert not (tmp_path / "nowhere").exists() and sorted(p.name for p in bare.iterdir()) == [".hydra"]


def test_play_without_viser_says_what_to_install(tmp_path):
    # Shadow viser with a package that fails to import, as on an install without [play].
    block = tmp_path / "block" / "viser"
    block.mkdir(parents=True)
    (block / "__init__.py").write_text("raise ImportError('not installed (test)')\n")
    env = {"PYTHONPATH": os.pathsep.join([str(block.parent), os.environ.get("PYTHONPATH", "")])}
    proc = ahc("play", str(WALKER), cwd=tmp_path, env=env, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        'error: ahc play needs viser: pip install -e ".[play]" (viser)'
    ]


# ---------------------------------------------------------------- the page, in Chromium


def browser_or_skip() -> None:
    """Skip without viser, Playwright or Chromium (offline installs), fail instead in CI."""
    missing = None
    for module, hint in (("viser", 'pip install -e ".[play]"'), ("playwright", "pip install playwright")):
        if missing is None and importlib.util.find_spec(module) is None:
            missing = f"{module} is not installed ({hint})"
    if missing is None and not os.access(CHROMIUM, os.X_OK):
        missing = f"no {CHROMIUM} (apt-get install chromium)"
    if missing and os.environ.get("AHC_REQUIRE_BROWSER"):
        pytest.fail(f"AHC_REQUIRE_BROWSER is set (.ci/run) but {missing}")
    if missing:
        pytest.skip(missing)


class Play:
    """`ahc play` in a subprocess; its output lines collected by a thread (a full pipe would block it)."""

    def __init__(self, *args):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ahc.cli", "play", *args], env=env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )  # fmt: skip
        self.lines: queue.SimpleQueue = queue.SimpleQueue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)

    def url(self, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                assert self.proc.poll() is None, "".join(self.output)
                continue
            m = re.search(r"ahc play: open (http://\S+)", line)
            if m:
                return m.group(1)
        raise AssertionError(f"no URL within {timeout} s:\n{''.join(self.output)}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # what Ctrl-C sends
        try:
            return self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise


def read_v_x(page) -> tuple[float, float, float]:
    """(t, commanded, measured v_x) from the readout panel."""
    text = page.locator("table", has_text="measured").locator("..").inner_text()
    t = re.search(r"t (\d+\.\d+) s", text)
    row = re.search(r"v_x \(m/s\)\s+([+-]\d+\.\d+)\s+([+-]\d+\.\d+)", text)
    assert t and row, text
    return float(t.group(1)), float(row.group(1)), float(row.group(2))


def wait_for(page, condition, timeout: float):
    deadline = time.monotonic() + timeout
    while True:
        values = read_v_x(page)
        if condition(*values):
            return values
        if time.monotonic() > deadline:
            raise AssertionError(f"readout (t, v_x command, v_x measured) = {values} after {timeout} s")
        page.wait_for_timeout(200)


def slider_thumb(page, label: str):
    """The thumb of viser's slider ``label`` (the label names the slider's root by its id)."""
    root = page.locator("label", has_text=label).get_attribute("for")
    return page.locator(f'[id="{root}"] [role="slider"]')


def drag(page, thumb, fraction: float) -> None:
    """Drag ``thumb`` with the mouse to ``fraction`` of its slider's track."""
    track = thumb.locator("xpath=..").bounding_box()
    start = thumb.bounding_box()
    y = start["y"] + start["height"] / 2
    page.mouse.move(start["x"] + start["width"] / 2, y)
    page.mouse.down()
    page.mouse.move(track["x"] + fraction * track["width"], y, steps=4)
    page.mouse.up()


def decode(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(float)


def orange_pixels(img: np.ndarray) -> np.ndarray:
    """(row, col) of the payload's orange (rgba 0.95 0.55 0.1, lit or shaded) in ``img`` (H, W, 3)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return np.argwhere((r > 120) & (g > 0.35 * r) & (g < 0.8 * r) & (b < 0.45 * r))


def test_the_page_shows_the_robot_and_its_measured_speed_follows_v_x(tmp_path):
    browser_or_skip()
    from playwright.sync_api import sync_playwright

    play = Play(str(WALKER), "play.port=0", ONE_THREAD)
    try:
        url = play.url(timeout=60)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            page.locator("table", has_text="measured").wait_for(timeout=30_000)
            # Chromium renders WebGL in software here, and viser says so in a notification.
            note = page.locator(".mantine-Notification-root", has_text="Software WebGL")
            if note.count():
                # A dispatched click: under load the page's main thread (software WebGL) can
                # outlast Playwright's wait for a real pointer click (a CI run hit its 30 s).
                note.locator("button").dispatch_event("click")
                note.wait_for(state="hidden", timeout=30_000)

            # Standing at v_x = 0 after the start's transient.
            t, cmd, measured = wait_for(page, lambda t, c, m: t >= 3.0, timeout=20)
            assert cmd == 0.0 and abs(measured) < 0.3, (t, cmd, measured)
            panel = page.locator(".mantine-Paper-root", has_text="ahc play").first.bounding_box()
            scene_width = int(panel["x"]) if panel else 900
            scene = decode(page.screenshot())[:, :scene_width]
            assert scene.mean(2).std() > 10, "the scene is blank"
            orange = orange_pixels(scene)
            # The payload on the robot's back, where the camera looks: near the view's centre.
            assert len(orange) > 300, f"no robot in view ({len(orange)} payload pixels)"
            row, col = orange.mean(0) / scene.shape[:2]
            assert 0.25 < row < 0.75 and 0.25 < col < 0.75, (row, col)

            # Drag v_x's slider to the middle of its track: 1 m/s of [-2, 4], give or take a step.
            drag(page, slider_thumb(page, "v_x (m/s)"), 0.5)
            t0, cmd, _ = wait_for(page, lambda t, c, m: abs(c - 1.0) <= 0.05, timeout=10)
            # The walker trots at 1.2 m/s when told 1 (tests/data/walker, measured): it follows
            # within a few simulated seconds, and not by running away.
            t1, _, measured = wait_for(page, lambda t, c, m: m > 0.6, timeout=30)
            assert t1 - t0 < 5.0 and measured < cmd + 0.6, (t0, t1, cmd, measured)
            out = tmp_path / "play.png"
            page.screenshot(path=str(out))
            if os.environ.get("AHC_SAVE_SCREENSHOTS"):  # the README's picture, on request
                shutil.copyfile(out, SCREENSHOT)
            browser.close()
    finally:
        code = play.stop()
    output = "".join(play.output)
    assert code == 0 and "ahc play: stopped" in output, output
    assert "Traceback" not in output, output
