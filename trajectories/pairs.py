"""Source-target pair selection, as in ViewSeg (Qian et al., CVPR 2022, Hypersim section).

A source view ``s`` qualifies for a target view ``t`` when all three rules hold (thresholds in :class:`PairConfig`):

1. **overlap** ``>= min_overlap`` (10 %): :func:`frustum_overlap`, the fraction of the target's valid-depth
   pixels whose 3D point is seen by the source: it projects inside the source image, in front of the source
   camera, and, when the source depth is given, is not occluded there:
   ``z_in_source <= depth_s * (1 + depth_rel_tol) + depth_abs_tol`` at the (nearest) source pixel. A source
   pixel with depth 0 (nothing hit) never occludes.
2. **translation** ``> min_translation`` (0.5 m, strict): distance between the camera centres.
3. **rotation** ``>= min_rotation_deg`` (30 deg): angle of the relative rotation ``R_t^T R_s``.

Each selected target gets ``num_sources`` (4) sources drawn at random (seeded) among those that qualify; targets
with fewer qualifying sources are skipped. Poses are ``c2w_opencv``, depth is planar z-depth in metres (0 = no
hit), as everywhere in viewseg (:mod:`viewseg.core.camera`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viewseg.core.camera import Intrinsics, project_points, unproject_depth
from viewseg.core.rotations import rotation_angle_deg


@dataclass(frozen=True)
class PairConfig:
    """The pair rule's thresholds and the selection (module docstring)."""

    min_overlap: float = 0.10
    """A source must see at least this fraction of the target's valid pixels (>=)."""
    min_translation: float = 0.5
    """Camera centres must be more than this far apart, metres (strict >)."""
    min_rotation_deg: float = 30.0
    """Relative rotation must be at least this, degrees (>=)."""
    num_sources: int = 4
    """Source views per target."""
    num_targets: int | None = None
    """Targets to draw among the eligible ones (seeded); None keeps every eligible target."""
    seed: int = 0
    """Seed of the draws; the same seed gives the same pairs."""
    stride: int = 8
    """Overlap uses every ``stride``-th target pixel in each direction (8 at 1024x768: 128x96 samples)."""
    use_source_depth: bool = True
    """Apply the occlusion test with the source depth (False: frustum test only)."""
    depth_rel_tol: float = 0.05
    """Relative slack of the occlusion test."""
    depth_abs_tol: float = 0.05
    """Absolute slack of the occlusion test, metres."""

    def __post_init__(self):
        if self.num_sources < 1:
            raise ValueError(f"num_sources must be >= 1, got {self.num_sources}")
        if self.num_targets is not None and self.num_targets < 1:
            raise ValueError(f"num_targets must be >= 1 or None, got {self.num_targets}")
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")


@dataclass(frozen=True)
class PairCheck:
    """The three rules evaluated for one (target, source): measured values and whether each rule holds."""

    overlap: float
    """Fraction (0..1) of the target's valid pixels seen by the source."""
    translation: float
    """Distance between the camera centres, metres."""
    rotation_deg: float
    """Relative rotation angle, degrees (0..180)."""
    overlap_ok: bool
    translation_ok: bool
    rotation_ok: bool

    @property
    def ok(self) -> bool:
        return self.overlap_ok and self.translation_ok and self.rotation_ok


@dataclass(frozen=True)
class Pair:
    """One target view with its source views (indices into the trajectory), and each source's measurements."""

    target: int
    sources: tuple[int, ...]
    overlaps: tuple[float, ...]
    translations: tuple[float, ...]
    rotations_deg: tuple[float, ...]


def _overlaps(points: np.ndarray, intr: Intrinsics, c2w_s: np.ndarray, depths_s, rel: float, abs_: float) -> np.ndarray:
    """(S,) fraction of the (P, 3) world points seen by each of the (S, 4, 4) sources (module docstring rule)."""
    S = c2w_s.shape[0]
    if points.shape[0] == 0:
        return np.zeros(S)
    uv, z = project_points(points, intr, c2w_s)  # (S, P, 2), (S, P) in each source camera
    u, v = uv[..., 0], uv[..., 1]  # (S, P)
    front = z > 1e-6
    seen = front & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    if depths_s is not None:
        j = np.clip(np.floor(u), 0, intr.width - 1).astype(np.int64)
        i = np.clip(np.floor(v), 0, intr.height - 1).astype(np.int64)
        d = np.asarray(depths_s)[np.arange(S)[:, None], i, j]  # (S, P) source depth at the nearest pixel
        seen &= ~((d > 0) & (z > d * (1.0 + rel) + abs_))
    return seen.mean(axis=1)


def frustum_overlap(
    depth_t: np.ndarray,
    intr: Intrinsics,
    c2w_t: np.ndarray,
    c2w_s: np.ndarray,
    depth_s: np.ndarray | None = None,
    stride: int = 8,
    depth_rel_tol: float = 0.05,
    depth_abs_tol: float = 0.05,
) -> float:
    """Fraction (0..1) of the target's valid-depth pixels seen by the source (rule 1 of the module docstring).

    Args:
        depth_t: (H, W) target planar depth, metres, 0 = no hit. ``intr`` is both cameras' intrinsics.
        c2w_t, c2w_s: (4, 4) c2w_opencv of target and source.
        depth_s: (H, W) source planar depth for the occlusion test, or None for the frustum test only.
        stride: use every ``stride``-th target pixel in each direction.
    Returns 0 when the target has no valid pixel.
    """
    pts, _ = unproject_depth(depth_t, intr, c2w_t, stride)  # (P, 3) valid target pixels on the lattice
    ds = None if depth_s is None else np.asarray(depth_s, np.float64)[None]
    return float(_overlaps(pts, intr, np.asarray(c2w_s, np.float64)[None], ds, depth_rel_tol, depth_abs_tol)[0])


def _translation_rotation(c2w_t: np.ndarray, c2w_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (metres) and relative rotation angles (degrees) between (4, 4) c2w_t and (S, 4, 4) c2w_s."""
    tr = np.linalg.norm(c2w_s[:, :3, 3] - c2w_t[:3, 3], axis=-1)  # (S,)
    return tr, rotation_angle_deg(c2w_t, c2w_s)  # (S,)


def pair_qualifies(
    depth_t: np.ndarray,
    intr: Intrinsics,
    c2w_t: np.ndarray,
    c2w_s: np.ndarray,
    cfg: PairConfig = PairConfig(),
    depth_s: np.ndarray | None = None,
) -> PairCheck:
    """Evaluate the three rules for one (target, source); ``depth_s`` enables the occlusion test."""
    c2w_t, c2w_s = np.asarray(c2w_t, np.float64), np.asarray(c2w_s, np.float64)
    ov = frustum_overlap(depth_t, intr, c2w_t, c2w_s, depth_s, cfg.stride, cfg.depth_rel_tol, cfg.depth_abs_tol)
    tr, rot = _translation_rotation(c2w_t, c2w_s[None])
    return _check(ov, float(tr[0]), float(rot[0]), cfg)


def _check(ov: float, tr: float, rot: float, cfg: PairConfig) -> PairCheck:
    return PairCheck(ov, tr, rot, ov >= cfg.min_overlap, tr > cfg.min_translation, rot >= cfg.min_rotation_deg)


def select_pairs(depths: np.ndarray, intr: Intrinsics, c2w: np.ndarray, cfg: PairConfig = PairConfig()) -> list[Pair]:
    """Choose target views and their sources among N views of one scene (module docstring).

    Args:
        depths: (N, H, W) planar depth of every view, metres, 0 = no hit.
        intr: the views' intrinsics (H x W).
        c2w: (N, 4, 4) c2w_opencv of every view.
    Returns:
        Pairs sorted by target; sources of each sorted ascending. Deterministic for ``cfg.seed``.
    Raises:
        ValueError: when no target has ``num_sources`` qualifying sources (naming the rule that failed most
        often), or when ``num_targets`` exceeds the eligible targets.
    """
    depths = np.asarray(depths)  # kept in its dtype (float32 depth of 60 full-size views is 190 MB already)
    c2w = np.asarray(c2w, np.float64)
    N = c2w.shape[0]
    if c2w.shape != (N, 4, 4) or depths.shape != (N, intr.height, intr.width):
        raise ValueError(f"select_pairs: c2w {c2w.shape} and depths {depths.shape} must be (N, 4, 4) and (N, H, W)")
    k = cfg.num_sources
    overlap = np.zeros((N, N))
    trans = np.zeros((N, N))
    rot = np.zeros((N, N))
    ds_all = depths if cfg.use_source_depth else None
    for t in range(N):  # each target against all sources at once
        pts, _ = unproject_depth(depths[t], intr, c2w[t], cfg.stride)  # (P, 3)
        overlap[t] = _overlaps(pts, intr, c2w, ds_all, cfg.depth_rel_tol, cfg.depth_abs_tol)
        trans[t], rot[t] = _translation_rotation(c2w[t], c2w)
    off = ~np.eye(N, dtype=bool)
    ok_ov = overlap >= cfg.min_overlap
    ok_tr = trans > cfg.min_translation
    ok_rot = rot >= cfg.min_rotation_deg
    qual = ok_ov & ok_tr & ok_rot & off  # (N, N) [target, source]
    eligible = np.flatnonzero(qual.sum(axis=1) >= k)
    if eligible.size == 0:
        fails = {
            f"overlap >= {cfg.min_overlap:.0%}": int((~ok_ov & off).sum()),
            f"translation > {cfg.min_translation} m": int((~ok_tr & off).sum()),
            f"rotation >= {cfg.min_rotation_deg} deg": int((~ok_rot & off).sum()),
        }
        worst = max(fails, key=fails.get)
        detail = ", ".join(f"{n} failed {rule}" for rule, n in fails.items())
        raise ValueError(
            f"no target among {N} views has {k} qualifying source views (best: {int(qual.sum(axis=1).max(initial=0))}); "
            f"of the {N * (N - 1)} (target, source) pairs {detail}; most often failed: {worst}"
        )
    rng = np.random.default_rng(cfg.seed)
    targets = eligible
    if cfg.num_targets is not None:
        if cfg.num_targets > eligible.size:
            raise ValueError(f"asked for {cfg.num_targets} targets but only {eligible.size} of {N} views are eligible")
        targets = np.sort(rng.choice(eligible, size=cfg.num_targets, replace=False))
    pairs = []
    for t in targets:
        src = np.sort(rng.choice(np.flatnonzero(qual[t]), size=k, replace=False))
        pairs.append(
            Pair(
                target=int(t),
                sources=tuple(int(s) for s in src),
                overlaps=tuple(float(overlap[t, s]) for s in src),
                translations=tuple(float(trans[t, s]) for s in src),
                rotations_deg=tuple(float(rot[t, s]) for s in src),
            )
        )
    return pairs
