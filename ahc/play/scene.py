"""The robots of ``ahc play`` in a viser scene, drawn from the MuJoCo model's own geoms.

Every geom of a robot body (collision primitives: the builder strips meshes) becomes a viser
mesh under a frame per body, in the geom's colour; a step moves the body frames only. The
floor plane is a viser grid. The view follows one robot by drawing the world shifted under it
(``/world``'s position), so the camera stays where the user orbited it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

_GEOM = mujoco.mjtGeom
# Tessellation: enough for a 2 cm foot sphere and a 5 cm hip capsule at viewing distance.
_SPHERE_SUBDIVISIONS, _SECTIONS = 2, 24


def geom_mesh(kind: int, size: np.ndarray):
    """A trimesh of one MuJoCo primitive centred in its own frame (axis z), or None (a plane, a mesh)."""
    import trimesh.creation as tc

    if kind == _GEOM.mjGEOM_BOX:
        return tc.box(extents=2.0 * size[:3])
    if kind == _GEOM.mjGEOM_SPHERE:
        return tc.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=float(size[0]))
    if kind == _GEOM.mjGEOM_ELLIPSOID:
        mesh = tc.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=1.0)
        mesh.apply_scale(size[:3])
        return mesh
    if kind == _GEOM.mjGEOM_CAPSULE:  # MuJoCo's size: radius, half the distance between the caps
        return tc.capsule(height=2.0 * float(size[1]), radius=float(size[0]), count=[_SECTIONS, _SECTIONS])
    if kind == _GEOM.mjGEOM_CYLINDER:
        return tc.cylinder(radius=float(size[0]), height=2.0 * float(size[1]), sections=_SECTIONS)
    return None


def _rgb(rgba: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba[:3])
    return r, g, b


class RobotDrawing:
    """One robot's bodies as viser frames holding their geoms' meshes."""

    def __init__(self, scene, model: mujoco.MjModel, name: str):
        self.bodies: list[int] = []
        self.frames = []
        for b in range(1, model.nbody):  # body 0 is the world: the floor, drawn as a grid
            geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b and model.geom_rgba[g, 3] > 0]
            meshes = [(g, geom_mesh(int(model.geom_type[g]), model.geom_size[g])) for g in geoms]
            meshes = [(g, m) for g, m in meshes if m is not None]
            if not meshes:
                continue
            frame = scene.add_frame(f"{name}/body{b}", show_axes=False)
            for g, mesh in meshes:
                alpha = float(model.geom_rgba[g, 3])
                scene.add_mesh_simple(
                    f"{name}/body{b}/geom{g}",
                    vertices=np.asarray(mesh.vertices, dtype=np.float32),
                    faces=np.asarray(mesh.faces, dtype=np.uint32),
                    color=_rgb(model.geom_rgba[g]),
                    opacity=None if alpha >= 1.0 else alpha,
                    position=tuple(float(v) for v in model.geom_pos[g]),
                    wxyz=tuple(float(v) for v in model.geom_quat[g]),
                )
            self.bodies.append(b)
            self.frames.append(frame)

    def update(self, pos: np.ndarray, quat: np.ndarray) -> None:
        """Move the bodies to world poses ``pos`` (nbody, 3), ``quat`` (nbody, 4: w, x, y, z)."""
        for b, frame in zip(self.bodies, self.frames, strict=True):
            frame.position = pos[b]
            frame.wxyz = quat[b]


class PlayScene:
    """The floor and ``num_envs`` robots under ``/world``, which following a robot shifts."""

    def __init__(
        self, server, model: mujoco.MjModel, trunk_body_id: int, num_envs: int, pcfg, floor_rgba: np.ndarray
    ):
        scene = server.scene
        self.server = server
        self.world = scene.add_frame("/world", show_axes=False)
        self.cell = float(pcfg.floor.cell_m)
        # Sections every two cells: the finer lines show the motion, the coarser ones the scale.
        self.floor = scene.add_grid(
            "/world/floor",
            width=float(pcfg.floor.size_m),
            height=float(pcfg.floor.size_m),
            cell_size=self.cell,
            section_size=2 * self.cell,
            plane_color=_rgb(floor_rgba),
            plane_opacity=1.0,
            cell_color=(150, 160, 170),
            section_color=(110, 120, 130),
        )
        self.spacing = float(pcfg.env_spacing)
        # Each env is its own world at the origin: drawn side by side, not on top of each other.
        self.envs = [
            scene.add_frame(f"/world/env{i}", show_axes=False, position=tuple(self.env_origin(i)))
            for i in range(num_envs)
        ]
        self.robots = [RobotDrawing(scene, model, f"/world/env{i}") for i in range(num_envs)]
        self.trunk = trunk_body_id
        cam = pcfg.camera
        self.camera_offset = _spherical(float(cam.distance), float(cam.azimuth), float(cam.elevation))

    def env_origin(self, env: int) -> np.ndarray:
        return np.array([0.0, env * self.spacing, 0.0])

    def update(self, pos: np.ndarray, quat: np.ndarray, *, env: int, follow: bool) -> None:
        """Draw every robot at ``pos``/``quat`` (N, nbody, …); keep robot ``env`` on the floor
        patch and, with ``follow``, in the middle of the view."""
        with self.server.atomic():
            for robot, p, q in zip(self.robots, pos, quat, strict=True):
                robot.update(p, q)
            centre = self.env_origin(env) + pos[env, self.trunk]
            self.world.position = (-centre[0], -centre[1], 0.0) if follow else (0.0, 0.0, 0.0)
            # The patch moves with the robot in whole sections, so its lines stay put on the ground.
            step = 2 * self.cell
            self.floor.position = (
                math.floor(centre[0] / step) * step,
                math.floor(centre[1] / step) * step,
                0.0,
            )

    def camera(self, height: float) -> tuple[np.ndarray, np.ndarray]:
        """The initial camera position and target for a robot drawn at the origin, ``height`` up."""
        target = np.array([0.0, 0.0, height])
        return target + self.camera_offset, target


def _spherical(distance: float, azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return distance * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
