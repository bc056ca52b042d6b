"""Robot models: the embedded Go2 MJCF, the Menagerie Go2, and the builder that compiles either."""

from ahc.envs.robots.builder import JOINT_NAMES, LEGS, PARTS, RobotModel, box_inertia, build_robot

__all__ = ["JOINT_NAMES", "LEGS", "PARTS", "RobotModel", "box_inertia", "build_robot"]
