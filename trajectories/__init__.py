"""Cameras and trajectories: intrinsics, pose conventions (see :mod:`viewseg.trajectories.camera`),
circling-agent trajectories and source-target pair selection."""

from viewseg.trajectories.camera import (
    DEFAULT_INTRINSICS,
    Intrinsics,
    c2w_gl_to_opencv,
    c2w_habitat_to_opencv,
    c2w_opencv_to_gl,
    c2w_opencv_to_habitat,
    invert_rigid,
    look_at_opencv,
    pixel_rays,
    project_points,
    rotation_angle_deg,
)

__all__ = [
    "DEFAULT_INTRINSICS",
    "Intrinsics",
    "c2w_gl_to_opencv",
    "c2w_habitat_to_opencv",
    "c2w_opencv_to_gl",
    "c2w_opencv_to_habitat",
    "invert_rigid",
    "look_at_opencv",
    "pixel_rays",
    "project_points",
    "rotation_angle_deg",
]
