"""``ahc eval RUN video=true``: an offscreen MuJoCo video of the policy at one command and payload.

One env at evaluation physics (:class:`~ahc.eval.evaluator.Evaluator`), a camera tracking the trunk,
the commanded and measured speed, the payload and the time written on every frame (PIL, with
matplotlib's bundled DejaVu font), encoded to H.264 mp4 by the ffmpeg binary that the
``imageio-ffmpeg`` package ships (the ``video`` extra).
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np
import torch
from omegaconf import DictConfig

from ahc.envs.observations import PRIVILEGED_KEYS
from ahc.envs.rotations import yaw
from ahc.errors import AhcError
from ahc.eval.files import atomic_write

INSTALL_HINT = 'pip install -e ".[video]" (imageio-ffmpeg, which bundles an ffmpeg binary)'
GL_HINT = (
    "offscreen rendering needs EGL (apt-get install libegl1, or an NVIDIA driver) or OSMesa "
    "(apt-get install libosmesa6, MUJOCO_GL=osmesa)"
)
# Text box: its margin and padding around the text (pixels), and its opacity (0-255).
_TEXT_MARGIN, _TEXT_PAD, _TEXT_ALPHA = 8, 6, 160
# Floor lines: 1 cm wide, lifted 1 mm so they are not hidden in the floor plane, light grey.
_GRID_LINE_HALF_WIDTH, _GRID_LIFT = 0.005, 0.001
_GRID_RGBA = np.array([0.75, 0.75, 0.75, 1.0], dtype=np.float32)


def configure_gl(vcfg: DictConfig) -> str:
    """Pick MuJoCo's OpenGL backend before mujoco is imported; returns the choice.

    MUJOCO_GL set by the user wins; ``auto`` takes glfw on a display and egl without one.
    """
    current = os.environ.get("MUJOCO_GL")
    if current:
        return current
    gl = str(vcfg.gl)
    if gl == "auto":
        gl = "glfw" if os.environ.get("DISPLAY") else "egl"
    os.environ["MUJOCO_GL"] = gl
    if gl in ("egl", "osmesa"):
        # PyOpenGL must use the same platform as MuJoCo's context.
        os.environ.setdefault("PYOPENGL_PLATFORM", gl)
    return gl


def require_encoder():
    """imageio_ffmpeg, or a one-line error saying what to install."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise AhcError(f"video=true needs an mp4 encoder: {INSTALL_HINT}") from None
    return imageio_ffmpeg


def _font(size: int):
    from matplotlib import font_manager
    from PIL import ImageFont

    return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)


def annotate(frame: np.ndarray, lines: list[str], font) -> np.ndarray:
    """Write ``lines`` top-left on ``frame`` (H, W, 3 uint8) over a translucent dark box."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame).convert("RGBA")
    overlay = Image.new("RGBA", img.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    text = "\n".join(lines)
    x0 = y0 = _TEXT_MARGIN
    box = draw.multiline_textbbox((x0 + _TEXT_PAD, y0 + _TEXT_PAD), text, font=font)
    draw.rectangle((x0, y0, box[2] + _TEXT_PAD, box[3] + _TEXT_PAD), fill=(0, 0, 0, _TEXT_ALPHA))
    draw.multiline_text((x0 + _TEXT_PAD, y0 + _TEXT_PAD), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(img, overlay).convert("RGB"))


def draw_grid(scene, centre, spacing: float, extent: float) -> None:
    """Floor lines every ``spacing`` m within ``extent`` m of ``centre`` (x, y): the plain floor
    plane shows no motion, the lines do. Appended to the scene after ``update_scene``."""
    import mujoco

    lo = np.floor((np.asarray(centre, dtype=float) - extent) / spacing) * spacing
    n = int(np.ceil(2 * extent / spacing)) + 1
    half_len, half_w = extent + spacing, _GRID_LINE_HALF_WIDTH
    eye = np.eye(3).flatten()
    for axis in (0, 1):
        for k in range(n):
            if scene.ngeom >= scene.maxgeom:
                return
            pos = np.array([centre[0], centre[1], _GRID_LIFT])
            pos[axis] = lo[axis] + k * spacing
            size = np.array([half_len, half_len, _GRID_LIFT])
            size[axis] = half_w
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_BOX, size, pos, eye, _GRID_RGBA
            )
            scene.ngeom += 1


def _close(sim) -> None:
    close = getattr(sim, "close", None)
    if close is not None:
        close()


def video_name(vcfg: DictConfig) -> str:
    return f"video_vx{float(vcfg.vx):g}_p{float(vcfg.payload_kg):g}kg"


@torch.no_grad()
def render_video(ev, vcfg: DictConfig, out_dir: pathlib.Path) -> list[pathlib.Path]:
    """Roll one env out for ``vcfg.seconds`` and write ``out_dir/video_*.mp4`` (+ a poster PNG)."""
    ffmpeg = require_encoder()
    configure_gl(vcfg)
    import mujoco

    steps = max(1, ev.steps(vcfg.seconds))
    rate_hz = 1.0 / ev.dt
    every = max(1, round(rate_hz / int(vcfg.fps)))
    fps = rate_hz / every
    payload = torch.tensor([float(vcfg.payload_kg)])
    vx = torch.tensor([float(vcfg.vx)])
    sim, task = ev.build(payload, vx, steps)
    robot = sim.robot
    model = robot.model.__copy__()
    w, h = int(vcfg.width), int(vcfg.height)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), w)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), h)
    # The headlight lights what the camera sees wherever the robot walks (the model's one light
    # hangs above the origin).
    model.vis.headlight.ambient[:] = float(vcfg.headlight_ambient)
    model.vis.headlight.diffuse[:] = float(vcfg.headlight_diffuse)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=h, width=w)
    except Exception as exc:
        _close(sim)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise AhcError(
            f"MuJoCo could not render (MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {first}); {GL_HINT}"
        ) from None
    # The robots are built from collision primitives (group 3, which viewers hide by default);
    # the payload is drawn with the visible geoms. Touch-zone sites (group 4) stay hidden.
    option = mujoco.MjvOption()
    option.geomgroup[:] = 1
    option.sitegroup[:] = 0
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = robot.trunk_body_id
    cam.distance, cam.azimuth, cam.elevation = (
        float(vcfg.distance),
        float(vcfg.azimuth),
        float(vcfg.elevation),
    )
    font = _font(int(vcfg.font_size))
    window = max(1, ev.steps(vcfg.speed_window_s))
    ivx = PRIVILEGED_KEYS.index("v_x")

    name = video_name(vcfg)
    path, poster = out_dir / f"{name}.mp4", out_dir / f"{name}.png"
    tmp = out_dir / f".{name}.tmp.mp4"  # ffmpeg picks the container from the extension
    # macro_block_size 2: keep the requested (even) size; the default 16 would rescale 120 to 128.
    writer = ffmpeg.write_frames(
        str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=2
    )
    writer.send(None)  # start the encoder
    frames, falls = 0, 0
    recent: list[float] = []
    poster_frame = None
    try:
        obs, _ = task.reset()
        # The azimuth is relative to the robot's initial heading (random when init_noise is on).
        heading = math.degrees(float(yaw(sim.qpos[:1, 3:7])[0]))
        cam.azimuth = float(vcfg.azimuth) + heading
        for t in range(steps):
            r = task.step(ev.policy(obs))
            obs = r.obs
            falls += int(r.terminated[0])
            recent = (recent + [float(r.final_priv[0, ivx])])[-window:]
            if t % every:
                continue
            data.qpos[:] = sim.qpos[0].detach().cpu().double().numpy()
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)  # subtree_com: what the tracking camera looks at
            renderer.update_scene(data, camera=cam, scene_option=option)
            draw_grid(renderer.scene, data.qpos[:2], float(vcfg.grid_m), float(vcfg.grid_extent_m))
            lines = [
                f"v_x cmd {float(vcfg.vx):.2f} m/s   measured {sum(recent) / len(recent):.2f} m/s",
                f"payload {float(vcfg.payload_kg):g} kg   t {(t + 1) * ev.dt:.1f} s"
                + (f"   falls {falls}" if falls else ""),
            ]
            frame = annotate(renderer.render(), lines, font)
            writer.send(np.ascontiguousarray(frame))
            frames += 1
            if frames == 1 + (steps // every) // 2:
                poster_frame = frame
        writer.close()
        writer = None
        os.replace(tmp, path)
    finally:
        if writer is not None:
            writer.close()
        tmp.unlink(missing_ok=True)
        renderer.close()
        _close(sim)
    out = [path]
    if vcfg.poster and poster_frame is not None:
        from PIL import Image

        atomic_write(poster, lambda p: Image.fromarray(poster_frame).save(p, format="PNG"))
        out.append(poster)
    return out
