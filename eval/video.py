"""A GIF of novel-view predictions along a held-out scene's camera trajectory.

The frames are the targets of the scene's source-target pairs, in trajectory (view index) order, evenly
subsampled to the requested count. Each frame is predicted from the source views of *its own pair* (as in
evaluation: the model never sees the target image; optionally with noisy source cameras) and shows::

    caption: <scene>  view <index>  (sources ...)
    true RGB | predicted RGB | predicted semantics | predicted depth

upscaled with nearest-neighbour lookup. Depth uses the figures' log colour scale
(:func:`viewseg.eval.figures.log_depth_colormap`, 0.1 - 20 m). The GIF loops forever and is written atomically.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from viewseg.eval.figures import DEPTH_RANGE_M, PANEL_GAP, as_uint8, text_strip, upscale_nearest, log_depth_colormap
from viewseg.labelmaps import colorize
from viewseg.core.io import atomic_write
from viewseg.trajectories.noise import CameraNoise

#: Height of the caption strip above the panels, pixels.
CAPTION_HEIGHT = 16
#: Panel titles of a frame, left to right.
FRAME_TITLES = ("true RGB", "predicted RGB", "predicted semantics", "predicted depth (log, 0.1-20 m)")


@dataclass(frozen=True)
class VideoResult:
    """What :func:`trajectory_video` wrote."""

    path: Path
    """The GIF."""
    frames: int
    """Number of frames."""
    targets: list[int]
    """Target view index of each frame, increasing."""
    pair_indices: list[int]
    """Dataset item (pair) index of each frame."""


def scene_pairs(dataset, scene: str) -> list[tuple[int, int]]:
    """(dataset item index, target view) of every pair of ``scene``, by target view; the first pair per target.

    Raises :class:`viewseg.data.layout.DatasetFolderError` naming the scene (and the dataset's scenes) when it has
    no pairs in ``dataset``.
    """
    from viewseg.data.layout import DatasetFolderError

    by_target: dict[int, int] = {}
    for i, (si, target, _) in enumerate(dataset.items):
        if dataset.scenes[si].name == scene:
            by_target.setdefault(int(target), i)
    if not by_target:
        have = sorted({dataset.scenes[si].name for si, _, _ in dataset.items})
        raise DatasetFolderError(f"scene {scene!r} has no pairs in the dataset (scenes with pairs: {have})")
    return [(by_target[t], t) for t in sorted(by_target)]


def pick_frames(count: int, num_frames: int) -> list[int]:
    """``min(num_frames, count)`` indices into ``range(count)``, evenly spaced, increasing, first and last kept."""
    if num_frames < 1:
        raise ValueError(f"num_frames must be >= 1, got {num_frames}")
    if num_frames >= count:
        return list(range(count))
    return sorted({int(round(x)) for x in np.linspace(0, count - 1, num_frames)})


def auto_scale(width: int, min_panel_width: int = 256) -> int:
    """Integer upscaling that makes a panel at least ``min_panel_width`` pixels wide (>= 1)."""
    return max(1, -(-min_panel_width // width))


def frame_image(true_rgb: np.ndarray, pred_rgb: np.ndarray, pred_sem: np.ndarray, pred_depth: np.ndarray,
                label_set, scale: int, caption: str) -> Image.Image:
    """One frame: caption strip, panel titles, then the 4 panels (module docstring) upscaled by ``scale``.

    Args:
        true_rgb, pred_rgb: (H, W, 3) uint8 or float in [0, 1]; pred_sem: (H, W) class ids;
            pred_depth: (H, W) planar depth, metres.
    """
    h, w = pred_sem.shape
    pw, ph = w * scale, h * scale
    panels = [as_uint8(true_rgb), as_uint8(pred_rgb), colorize(pred_sem, label_set),
              log_depth_colormap(pred_depth, *DEPTH_RANGE_M)]  # each (H, W, 3) uint8
    width = 4 * pw + 3 * PANEL_GAP
    img = Image.new("RGB", (width, 2 * CAPTION_HEIGHT + ph), "white")
    img.paste(text_strip(caption, width, CAPTION_HEIGHT, align="left"), (0, 0))
    for k, (panel, title) in enumerate(zip(panels, FRAME_TITLES)):
        x = k * (pw + PANEL_GAP)
        img.paste(text_strip(title, pw, CAPTION_HEIGHT), (x, CAPTION_HEIGHT))
        img.paste(Image.fromarray(upscale_nearest(panel, scale)), (x, 2 * CAPTION_HEIGHT))
    return img


def gif_bytes(frames: list[Image.Image], fps: float) -> bytes:
    """An animated GIF of ``frames`` at ``fps`` frames per second, looping forever."""
    buf = io.BytesIO()
    duration = max(20, int(round(1000.0 / fps)))  # ms; browsers clamp shorter delays
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=duration, loop=0)
    return buf.getvalue()


def trajectory_video(model, dataset, scene: str, out_path: str | Path, num_frames: int = 12, fps: float = 4.0,
                     noise: CameraNoise | None = None, progress: bool = True,
                     scale: int | None = None) -> VideoResult:
    """Render ``num_frames`` pair targets of ``scene`` along its trajectory and write them as a GIF.

    Args:
        model: a :class:`viewseg.model.ViewSeg` (rendered in eval mode without gradients).
        dataset: a :class:`viewseg.data.pairs.PairDataset` holding the scene's pairs, at the rendering resolution.
        scene: scene folder name.
        out_path: the GIF (its folder is created).
        num_frames: frames wanted (fewer when the scene has fewer pair targets).
        fps: frames per second.
        noise: perturb each pair's source cameras (keyed ``"scene:target"``, as viewseg-eval); None = exact.
        scale: upscaling of every panel; None = :func:`auto_scale` of the dataset width.
    """
    from tqdm import tqdm

    from viewseg.eval.evaluate import predict_pair

    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    pairs = scene_pairs(dataset, scene)
    picked = [pairs[k] for k in pick_frames(len(pairs), num_frames)]
    scale = auto_scale(dataset.width) if scale is None else int(scale)
    frames = []
    for index, target in tqdm(picked, desc=f"video {scene}", unit="frame", disable=not progress, leave=False):
        s, out = predict_pair(model, dataset, index, noise)  # as in evaluation
        frames.append(frame_image(
            s.tgt_rgb_full.permute(1, 2, 0).numpy(),  # (H, W, 3) float [0, 1]
            out.rgb if out.rgb is not None else np.zeros((dataset.height, dataset.width, 3), np.float32),
            out.semantic,  # (H, W)
            out.depth,  # (H, W) metres
            dataset.label_set, scale, f"{scene}  view {target}  (sources {list(s.sources)})"))
    path = Path(out_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        f.write(gif_bytes(frames, fps))
    return VideoResult(path, len(frames), [t for _, t in picked], [i for i, _ in picked])
