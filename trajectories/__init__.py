"""Cameras and trajectories: intrinsics, pose conventions (see :mod:`viewseg.trajectories.camera`),
circling-agent trajectories, source-target pair selection and noisy source cameras
(:mod:`viewseg.trajectories.noise`, used by training and evaluation)."""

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
from viewseg.trajectories.circle import (
    LOOK_MODES,
    PROBE_DIRECTIONS,
    CircleConfig,
    FreeSpace,
    Trajectory,
    circle_trajectory,
    yaw_pitch_c2w,
)
from viewseg.trajectories.noise import (
    CameraNoise,
    perturb_batch,
    perturb_sources,
)
from viewseg.trajectories.pairs import (
    Pair,
    PairCheck,
    PairConfig,
    frustum_overlap,
    pair_qualifies,
    pairs_from_json,
    pairs_to_json,
    select_pairs,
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
    # circling trajectories
    "LOOK_MODES",
    "PROBE_DIRECTIONS",
    "CircleConfig",
    "FreeSpace",
    "Trajectory",
    "circle_trajectory",
    "yaw_pitch_c2w",
    # source-target pairs
    "Pair",
    "PairCheck",
    "PairConfig",
    "frustum_overlap",
    "pair_qualifies",
    "pairs_from_json",
    "pairs_to_json",
    "select_pairs",
    # noisy source cameras
    "CameraNoise",
    "perturb_batch",
    "perturb_sources",
]
