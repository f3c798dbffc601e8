"""Source-target pair selection: the paper's three rules on hand-built cameras and analytic depth."""

import math

import numpy as np
import pytest

from viewseg.core.camera import Intrinsics, look_at_opencv, pixel_rays
from viewseg.core.rotations import rotation_angle_deg
from viewseg.trajectories.pairs import (
    Pair,
    PairConfig,
    frustum_overlap,
    pair_qualifies,
    select_pairs,
)
from viewseg.data.layout import pairs_from_json, pairs_to_json

INTR = Intrinsics.from_hfov(128, 96, 60.0)
EYE_Z = 1.5
WALL_Y = 4.0


def wall_depth(intr, c2w, wall_y=WALL_Y):
    """(H, W) planar depth of the infinite wall y = wall_y; 0 where a ray does not reach it."""
    o, d = pixel_rays(intr, c2w)  # d has camera-z component 1: t is planar depth
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wall_y - o[1]) / d[..., 1]
    return np.where((d[..., 1] > 1e-9) & (t > 0), t, 0.0)


def box_depth(intr, c2w, lo, hi):
    """(H, W) planar depth seen from inside the box [lo, hi] (exit distance of each ray)."""
    o, d = pixel_rays(intr, c2w)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - o) / d, np.where(d < 0, (lo - o) / d, np.inf))  # (H, W, 3)
    return t.min(axis=-1)


def yawed(eye, yaw_deg):
    """Level camera at ``eye`` looking along azimuth 90 deg + yaw_deg (0: +y, positive turns towards -x)."""
    a = math.radians(90.0 + yaw_deg)
    eye = np.asarray(eye, float)
    return look_at_opencv(eye, eye + [math.cos(a), math.sin(a), 0.0])


TARGET = yawed([0.0, 0.0, EYE_Z], 0.0)
DEPTH_T = wall_depth(INTR, TARGET)


def test_hand_built_depth_is_a_wall_at_4m():
    np.testing.assert_allclose(DEPTH_T, WALL_Y)


@pytest.mark.parametrize("rotation,ok", [(29.0, False), (31.0, True)])
def test_rotation_rule(rotation, ok):
    src = yawed([1.0, 0.0, EYE_Z], rotation)  # 1 m sideways, turned towards the target's part of the wall
    chk = pair_qualifies(DEPTH_T, INTR, TARGET, src, PairConfig(stride=4))
    assert chk.translation == pytest.approx(1.0) and chk.rotation_deg == pytest.approx(rotation, abs=1e-6)
    assert chk.overlap > 0.5  # the overlap rule is not what decides here
    assert chk.translation_ok and chk.overlap_ok
    assert chk.rotation_ok is ok and chk.ok is ok


@pytest.mark.parametrize("shift,ok", [(0.4, False), (0.5, False), (0.6, True)])
def test_translation_rule_is_strict(shift, ok):
    src = yawed([shift, 0.0, EYE_Z], 40.0)
    chk = pair_qualifies(DEPTH_T, INTR, TARGET, src, PairConfig(stride=4))
    assert chk.rotation_ok and chk.overlap_ok and chk.overlap > 0.2
    assert chk.translation == pytest.approx(shift)
    assert chk.translation_ok is ok and chk.ok is ok


def test_source_looking_away_is_rejected():
    src = yawed([1.0, 0.0, EYE_Z], 180.0)
    chk = pair_qualifies(DEPTH_T, INTR, TARGET, src, PairConfig(stride=4))
    assert chk.overlap == 0.0 and not chk.overlap_ok and not chk.ok
    assert chk.translation_ok and chk.rotation_ok  # only the overlap rule fails


def test_overlap_of_half_shifted_camera_is_half():
    half_width = WALL_Y * math.tan(math.radians(30.0))  # the target sees x in [-hw, hw] on the wall
    src = yawed([half_width, 0.0, EYE_Z], 0.0)
    assert frustum_overlap(DEPTH_T, INTR, TARGET, src, stride=4) == pytest.approx(0.5, abs=0.02)
    quarter = yawed([half_width / 2, 0.0, EYE_Z], 0.0)
    assert frustum_overlap(DEPTH_T, INTR, TARGET, quarter, stride=4) == pytest.approx(0.75, abs=0.02)
    # the source's own depth of the same wall occludes nothing; a nearer surface in the source hides all
    d_src = wall_depth(INTR, src)
    assert frustum_overlap(DEPTH_T, INTR, TARGET, src, depth_s=d_src, stride=4) == pytest.approx(0.5, abs=0.02)
    assert frustum_overlap(DEPTH_T, INTR, TARGET, src, depth_s=np.full_like(d_src, 1.0), stride=4) == 0.0
    # the occlusion slack: points at z = 4 m are hidden by a source depth d only when 4 > 1.05 d + 0.05
    edge = (WALL_Y - 0.05) / 1.05
    for d, expected in [(edge - 1e-3, 0.0), (edge + 1e-3, 0.5)]:
        got = frustum_overlap(DEPTH_T, INTR, TARGET, src, depth_s=np.full_like(d_src, d), stride=4)
        assert got == pytest.approx(expected, abs=0.02)


def test_no_valid_target_pixel_gives_zero_overlap():
    assert frustum_overlap(np.zeros_like(DEPTH_T), INTR, TARGET, TARGET) == 0.0


def overlap_reference(depth_t, intr, c2w_t, c2w_s, depth_s):
    """The obvious per-pixel loop (every pixel, no subsampling)."""
    K = intr.K
    w2c_s = np.linalg.inv(c2w_s)
    seen = valid = 0
    for i in range(intr.height):
        for j in range(intr.width):
            z = depth_t[i, j]
            if not z > 0:
                continue
            valid += 1
            x_cam = z * np.linalg.solve(K, [j + 0.5, i + 0.5, 1.0])
            xw = c2w_t[:3, :3] @ x_cam + c2w_t[:3, 3]
            xs = w2c_s[:3, :3] @ xw + w2c_s[:3, 3]
            if xs[2] <= 1e-6:
                continue
            u, v = intr.fx * xs[0] / xs[2] + intr.cx, intr.fy * xs[1] / xs[2] + intr.cy
            if not (0 <= u < intr.width and 0 <= v < intr.height):
                continue
            ds = depth_s[int(v), int(u)]
            if ds > 0 and xs[2] > ds * 1.05 + 0.05:
                continue
            seen += 1
    return seen / max(valid, 1)


def test_overlap_agrees_with_per_pixel_reference():
    intr = Intrinsics(20, 15, 17.0, 18.0, 9.5, 8.0)  # asymmetric on purpose
    lo, hi = [-3.0, -2.5, 0.0], [3.0, 2.5, 2.8]
    t = look_at_opencv([0.5, -1.0, 1.4], [2.0, 2.0, 0.9])
    depth_t = box_depth(intr, t, lo, hi)
    depth_t[3:6, 4:9] = 0.0  # some invalid pixels
    for eye, tgt in [([-1.0, 0.5, 1.6], [2.5, 1.5, 1.0]), ([2.0, -2.0, 1.0], [-1.0, 2.4, 1.5]), ([0, 0, 1], [1, -1, 1])]:
        s = look_at_opencv(eye, tgt)
        depth_s = box_depth(intr, s, lo, hi)
        depth_s[:, :5] = 1.0  # an occluder in the source
        ref = overlap_reference(depth_t, intr, t, s, depth_s)
        assert frustum_overlap(depth_t, intr, t, s, depth_s=depth_s, stride=1) == pytest.approx(ref, abs=1e-12)


ROOM_LO, ROOM_HI = [-4.0, -4.0, 0.0], [4.0, 4.0, 3.0]
INTR_SMALL = Intrinsics.from_hfov(64, 48, 60.0)


@pytest.fixture(scope="module")
def ring():
    """20 cameras at irregular angles on a circle of radius 1.5 m looking at the centre of an 8 x 8 x 3 m room, with
    depth; the irregular spacing gives targets between 2 and 10 qualifying sources."""
    a = np.sort(np.random.default_rng(0).uniform(0, 2 * math.pi, 20))
    c2w = np.stack([look_at_opencv([1.5 * math.cos(x), 1.5 * math.sin(x), 1.5], [0, 0, 1.3]) for x in a])
    depths = np.stack([box_depth(INTR_SMALL, T, ROOM_LO, ROOM_HI) for T in c2w])
    return depths, c2w


def test_select_pairs_follows_the_rules(ring):
    depths, c2w = ring
    cfg = PairConfig(num_sources=5, seed=3)
    pairs = select_pairs(depths, INTR_SMALL, c2w, cfg)
    assert pairs == select_pairs(depths, INTR_SMALL, c2w, cfg)  # deterministic
    # every target with >= 5 qualifying sources is present, every other absent (evaluated pair by pair)
    count = np.zeros(20, int)
    for t in range(20):
        for s in range(20):
            if s != t:
                count[t] += pair_qualifies(depths[t], INTR_SMALL, c2w[t], c2w[s], cfg, depth_s=depths[s]).ok
    assert 0 < (count >= 5).sum() < 20  # the case is not trivial: some targets are skipped
    assert [p.target for p in pairs] == [t for t in range(20) if count[t] >= 5]
    for p in pairs:
        assert len(p.sources) == 5 and len(set(p.sources)) == 5 and p.target not in p.sources
        for s, ov in zip(p.sources, p.overlaps):
            assert np.linalg.norm(c2w[s][:3, 3] - c2w[p.target][:3, 3]) > 0.5
            assert rotation_angle_deg(c2w[s], c2w[p.target]) >= 30.0
            assert ov == pytest.approx(frustum_overlap(depths[p.target], INTR_SMALL, c2w[p.target], c2w[s], depths[s]))
            assert ov >= 0.10
    other = select_pairs(depths, INTR_SMALL, c2w, PairConfig(num_sources=5, seed=4))
    assert [p.sources for p in other] != [p.sources for p in pairs]  # the seed matters


@pytest.mark.parametrize("k", [1, 2, 5])
def test_num_sources_and_targets(ring, k):
    depths, c2w = ring
    pairs = select_pairs(depths, INTR_SMALL, c2w, PairConfig(num_sources=k, num_targets=5))
    assert len(pairs) == 5 and len({p.target for p in pairs}) == 5
    assert all(len(p.sources) == k for p in pairs)


def test_no_qualifying_target_names_the_rule(ring):
    depths, _ = ring
    # all cameras at one spot, turning on the spot: translation fails for every pair
    a = np.radians(np.arange(24) * 15.0)
    c2w = np.stack([look_at_opencv([0, 0, 1.5], [math.cos(x), math.sin(x), 1.5]) for x in a])
    d = np.stack([box_depth(INTR_SMALL, T, ROOM_LO, ROOM_HI) for T in c2w])
    with pytest.raises(ValueError, match=r"most often failed: translation > 0.5 m"):
        select_pairs(d, INTR_SMALL, c2w)
    with pytest.raises(ValueError, match="eligible"):
        select_pairs(depths, INTR_SMALL, ring[1], PairConfig(num_targets=21))


def test_pairs_json_round_trip(ring):
    depths, c2w = ring
    cfg = PairConfig(num_targets=3)
    pairs = select_pairs(depths, INTR_SMALL, c2w, cfg)
    text = pairs_to_json(pairs, cfg)
    assert pairs_from_json(text) == pairs
    assert all(isinstance(p, Pair) and isinstance(p.sources, tuple) for p in pairs_from_json(text))
    with pytest.raises(ValueError):
        pairs_from_json('{"pairs": []}')
