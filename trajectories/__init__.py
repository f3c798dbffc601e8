"""Trajectories: circling-agent trajectories, source-target pair selection and noisy source cameras
(:mod:`viewseg.trajectories.noise`, used by training and evaluation). Cameras and their conventions are
:mod:`viewseg.core.camera`."""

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
    select_pairs,
)

__all__ = [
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
    "select_pairs",
    # noisy source cameras
    "CameraNoise",
    "perturb_batch",
    "perturb_sources",
]
