"""Paper-layout figures of novel-view predictions: one row per example, with a depth and a class legend.

Layout of :func:`paper_figure` (the paper's qualitative figures, in one row)::

    source 1 .. source V | target RGB, true semantics, true depth | predicted RGB, predicted semantics, predicted depth
    depth colour bar (log-spaced, 0.1 - 20 m)
    class legend (swatch + name of every class in the true or predicted semantics)

Every panel is the image upscaled by an integer ``scale`` with nearest-neighbour lookup (pixels stay pixels), so
a 64x48 prediction is readable. :func:`figure_layout` gives every panel's box, so tests and callers can find
the panels in the picture.

Depth colours (:func:`log_depth_colormap`): matplotlib's ``turbo`` of ``log(d)`` between ``log(0.1)`` and
``log(20)`` m (the model's near and far planes), clipped at both ends; 0 (nothing hit) is black. A log scale
spends as much of the colour range on 0.5-1 m as on 5-10 m, so room depths (about 0.5 - 6 m) get distinct
colours while the whole 0.1 - 20 m range of the model stays on one bar. (The dataset's contact sheets,
:mod:`viewseg.render.contact_sheet`, use a linear scale fitted to one scene instead; these figures use one fixed
scale so that every figure compares with every other.)

:func:`write_figures` draws one figure per prediction of a ``viewseg-eval --save-predictions`` folder, reading the
true views (target and the prediction's own source views) from the dataset at the predictions' resolution.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from viewseg.labelmaps import LabelSet, colorize, get_label_set
from viewseg.core.io import atomic_write

#: Depth range of the colour scale, metres (the model's default near / far planes).
DEPTH_RANGE_M: tuple[float, float] = (0.1, 20.0)
#: Ticks of the depth legend, metres.
DEPTH_TICKS_M: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)

MARGIN = 8
"""Blank border around the figure, pixels."""
PANEL_GAP = 4
"""Gap between two panels of one group (sources, truth, prediction), pixels."""
GROUP_GAP = 16
"""Gap between two groups, pixels."""
TITLE_HEIGHT = 16
"""Height of the title strip above each panel, pixels."""
HEADER_HEIGHT = 16
"""Height of the optional header line above the titles, pixels."""
TRUE_TITLES = ("target RGB", "true semantics", "true depth")
PRED_TITLES = ("predicted RGB", "predicted semantics", "predicted depth")
NO_PREDICTION_GREY = (128, 128, 128)
"""Fill of a prediction panel that has no image (e.g. predicted RGB missing from an older predictions folder)."""


class PredictionsFolderError(ValueError):
    """A ``--save-predictions`` folder that cannot be read (missing predictions.json, bad entries); names the path."""


@dataclass(frozen=True)
class FigureLayout:
    """Where everything of a :func:`paper_figure` lies, pixels (x right, y down, origin top-left)."""

    width: int
    """Figure width."""
    panels_top: int
    """y of the top row of every panel."""
    panel_size: tuple[int, int]
    """(width, height) of one upscaled panel."""
    panel_x: tuple[int, ...]
    """x of the left column of each panel, in title order."""
    titles: tuple[str, ...]
    """Column titles: ``source 1`` .. ``source V``, then :data:`TRUE_TITLES`, then :data:`PRED_TITLES`."""
    legend_top: int
    """y of the first row below the panels (depth legend, then class legend)."""

    def box(self, index: int) -> tuple[int, int, int, int]:
        """(left, top, right, bottom) of panel ``index`` (right / bottom exclusive)."""
        w, h = self.panel_size
        return (self.panel_x[index], self.panels_top, self.panel_x[index] + w, self.panels_top + h)


def figure_layout(num_sources: int, width: int, height: int, scale: int = 4, header: bool = False) -> FigureLayout:
    """The layout of a figure of ``num_sources`` source views and (width, height) images upscaled by ``scale``.

    Figure width = ``2 MARGIN + (V + 6) * width * scale + (V + 3) * PANEL_GAP + 2 * GROUP_GAP``.
    """
    if scale < 1 or num_sources < 1:
        raise ValueError(f"need scale >= 1 and num_sources >= 1, got {scale} and {num_sources}")
    pw, ph = width * scale, height * scale
    groups = [num_sources, 3, 3]
    xs, x = [], MARGIN
    for g, n in enumerate(groups):
        if g:
            x += GROUP_GAP - PANEL_GAP
        for _ in range(n):
            xs.append(x)
            x += pw + PANEL_GAP
    total_w = x - PANEL_GAP + MARGIN
    top = MARGIN + (HEADER_HEIGHT if header else 0) + TITLE_HEIGHT
    titles = tuple(f"source {i + 1}" for i in range(num_sources)) + TRUE_TITLES + PRED_TITLES
    return FigureLayout(total_w, top, (pw, ph), tuple(xs), titles, top + ph + MARGIN)


def log_depth_colormap(depth_m: np.ndarray, near: float = DEPTH_RANGE_M[0],
                       far: float = DEPTH_RANGE_M[1]) -> np.ndarray:
    """(...) planar depth in metres -> (..., 3) uint8: turbo of ``log(d)`` from ``log(near)`` to ``log(far)``.

    Depths outside [near, far] get the end colours; 0, negative or non-finite depth (nothing hit) is black.
    """
    from matplotlib import colormaps

    d = np.asarray(depth_m, dtype=np.float64)
    hit = np.isfinite(d) & (d > 0)
    t = (np.log(np.where(hit, d, near)) - math.log(near)) / (math.log(far) - math.log(near))
    rgb = (colormaps["turbo"](np.clip(t, 0.0, 1.0))[..., :3] * 255).round().astype(np.uint8)  # (..., 3)
    rgb[~hit] = 0
    return rgb


def _font() -> ImageFont.ImageFont:
    return ImageFont.load_default()


def text_strip(text: str, width: int, height: int, align: str = "center") -> Image.Image:
    """A white (width, height) strip with ``text`` in black, clipped to the strip."""
    img = Image.new("RGB", (width, height), "white")
    d = ImageDraw.Draw(img)
    font = _font()
    left, top, right, bottom = d.textbbox((0, 0), text, font=font)
    x = max(0, (width - (right - left)) // 2) if align == "center" else 2
    d.text((x, (height - (bottom - top)) // 2 - top), text, fill="black", font=font)
    return img


def depth_legend(width: int, near: float = DEPTH_RANGE_M[0], far: float = DEPTH_RANGE_M[1],
                 ticks: Sequence[float] = DEPTH_TICKS_M) -> Image.Image:
    """A (width, 34) colour bar of :func:`log_depth_colormap` with tick marks and labels at the ``ticks`` (metres)
    inside [near, far]."""
    bar_h, pad = 12, 10
    inner = max(width - 2 * pad, 2)
    img = Image.new("RGB", (width, 34), "white")
    t = np.linspace(0.0, 1.0, inner)  # (inner,) position along the bar
    depth = np.exp(math.log(near) + t * (math.log(far) - math.log(near)))
    img.paste(Image.fromarray(np.repeat(log_depth_colormap(depth, near, far)[None], bar_h, 0)), (pad, 0))
    d = ImageDraw.Draw(img)
    font = _font()
    for v in (t for t in ticks if near <= t <= far):
        x = pad + round((math.log(v) - math.log(near)) / (math.log(far) - math.log(near)) * (inner - 1))
        d.line([(x, bar_h), (x, bar_h + 3)], fill="black")
        label = f"{v:g} m"
        tw = d.textbbox((0, 0), label, font=font)[2]
        d.text((min(max(x - tw // 2, 0), width - tw), bar_h + 5), label, fill="black", font=font)
    return img


def classes_present(label_set: LabelSet, *class_images: np.ndarray) -> list[int]:
    """Sorted valid class ids occurring in any of the (H, W) class images (ignore / unused ids left out)."""
    found: set[int] = set()
    for img in class_images:
        found.update(int(c) for c in np.unique(np.asarray(img)))
    return sorted(c for c in found if c in label_set.valid_ids)


def class_legend(class_ids: Sequence[int], label_set: LabelSet, width: int, cell_width: int = 150) -> Image.Image:
    """Swatch + name of each class, in rows of ``width // cell_width`` cells; the last cell notes that black is
    ignore / no hit. Height 16 px per row."""
    items = [(tuple(int(v) for v in label_set.palette[c]), label_set.class_names[c]) for c in class_ids]
    items.append(((0, 0, 0), "ignore / no hit"))
    cols = max(1, width // cell_width)
    rows = math.ceil(len(items) / cols)
    img = Image.new("RGB", (width, 16 * rows), "white")
    d = ImageDraw.Draw(img)
    font = _font()
    for k, (colour, name) in enumerate(items):
        x, y = (k % cols) * cell_width + 2, (k // cols) * 16 + 2
        d.rectangle([x, y, x + 11, y + 11], fill=colour, outline=(96, 96, 96))
        d.text((x + 16, y), name, fill="black", font=font)
    return img


def as_uint8(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8, or float in [0, 1] -> uint8."""
    a = np.asarray(rgb)
    if a.dtype == np.uint8:
        return a
    return (np.clip(a.astype(np.float64), 0.0, 1.0) * 255).round().astype(np.uint8)


def upscale_nearest(img: np.ndarray, scale: int) -> np.ndarray:
    """(H, W, 3) -> (H * scale, W * scale, 3), nearest neighbour."""
    return np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)


def paper_figure(src_rgb: np.ndarray, tgt_rgb: np.ndarray, tgt_sem: np.ndarray, tgt_depth: np.ndarray,
                 pred_rgb: np.ndarray | None, pred_sem: np.ndarray, pred_depth: np.ndarray,
                 label_set: str | LabelSet, scale: int = 4,
                 depth_range: tuple[float, float] = DEPTH_RANGE_M, header: str | None = None) -> Image.Image:
    """One example in the paper's layout (module docstring) as an RGB image of :func:`figure_layout`'s size.

    Args:
        src_rgb: (V, H, W, 3) source views, uint8 (or float in [0, 1]).
        tgt_rgb: (H, W, 3) true target view; tgt_sem: (H, W) true class ids (255 = ignore);
            tgt_depth: (H, W) true planar depth, metres (0 = no hit).
        pred_rgb: (H, W, 3) predicted colour, or None (grey panel); pred_sem: (H, W) predicted class ids;
            pred_depth: (H, W) predicted planar depth, metres.
        label_set: the class ids' label set (palette and names).
        scale: integer upscaling of every panel (nearest neighbour).
        depth_range: (near, far) metres of the log depth colour scale.
        header: optional text line above the titles (e.g. scene, target and source view indices).
    """
    ls = get_label_set(label_set)
    src = np.asarray(src_rgb)
    h, w = np.asarray(tgt_sem).shape
    if src.ndim != 4 or src.shape[1:] != (h, w, 3):
        raise ValueError(f"src_rgb must be (V, {h}, {w}, 3), got {src.shape}")
    for name, a, shape in (("tgt_rgb", tgt_rgb, (h, w, 3)), ("tgt_depth", tgt_depth, (h, w)),
                           ("pred_sem", pred_sem, (h, w)), ("pred_depth", pred_depth, (h, w)),
                           ("pred_rgb", pred_rgb, (h, w, 3))):
        if a is not None and np.asarray(a).shape != shape:
            raise ValueError(f"{name} must be {shape}, got {np.asarray(a).shape}")
    near, far = depth_range
    grey = np.empty((h, w, 3), np.uint8)
    grey[:] = NO_PREDICTION_GREY
    panels = [as_uint8(v) for v in src] + [
        as_uint8(tgt_rgb), colorize(np.asarray(tgt_sem), ls), log_depth_colormap(tgt_depth, near, far),
        grey if pred_rgb is None else as_uint8(pred_rgb), colorize(np.asarray(pred_sem), ls),
        log_depth_colormap(pred_depth, near, far),
    ]  # each (H, W, 3) uint8
    lay = figure_layout(len(src), w, h, scale, header=header is not None)
    legend_w = lay.width - 2 * MARGIN
    depth_img = depth_legend(min(legend_w, 640), near, far)
    class_img = class_legend(classes_present(ls, tgt_sem, pred_sem), ls, legend_w)
    total_h = lay.legend_top + 14 + depth_img.height + 6 + class_img.height + MARGIN
    fig = Image.new("RGB", (lay.width, total_h), "white")
    if header is not None:
        fig.paste(text_strip(header, legend_w, HEADER_HEIGHT, align="left"), (MARGIN, MARGIN))
    pw, ph = lay.panel_size
    for k, (panel, title) in enumerate(zip(panels, lay.titles)):
        fig.paste(text_strip(title, pw, TITLE_HEIGHT), (lay.panel_x[k], lay.panels_top - TITLE_HEIGHT))
        fig.paste(Image.fromarray(upscale_nearest(panel, scale)), (lay.panel_x[k], lay.panels_top))
    y = lay.legend_top
    fig.paste(text_strip(f"depth (log scale, {near:g} - {far:g} m; black = no hit)", legend_w, 14, "left"),
              (MARGIN, y))
    fig.paste(depth_img, (MARGIN, y + 14))
    fig.paste(class_img, (MARGIN, y + 14 + depth_img.height + 6))
    return fig


def png_bytes(img: Image.Image) -> bytes:
    """The PNG encoding of ``img``."""
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


@dataclass(frozen=True)
class SavedPrediction:
    """One entry of a predictions folder's ``predictions.json`` (paths absolute)."""

    scene: str
    target: int
    sources: tuple[int, ...]
    semantic: Path
    depth: Path
    rgb: Path | None
    """None in folders written before viewseg-eval saved predicted RGB."""


@dataclass(frozen=True)
class PredictionsFolder:
    """A ``viewseg-eval --save-predictions`` folder: its resolution, encodings and entries."""

    root: Path
    label_set: str
    depth_scale: float
    width: int
    height: int
    predictions: list[SavedPrediction]


def read_predictions(predictions_dir: str | Path) -> PredictionsFolder:
    """Read ``predictions.json``; :class:`PredictionsFolderError` naming the path when missing or malformed."""
    root = Path(predictions_dir)
    path = root / "predictions.json"
    if not path.is_file():
        raise PredictionsFolderError(f"{path}: not found (write it with viewseg-eval --save-predictions {root})")
    try:
        doc = json.loads(path.read_text())
        preds = [SavedPrediction(str(p["scene"]), int(p["target"]), tuple(int(s) for s in p["sources"]),
                                 root / p["semantic"], root / p["depth"], root / p["rgb"] if p.get("rgb") else None)
                 for p in doc["predictions"]]
        return PredictionsFolder(root, str(doc["label_set"]), float(doc["depth_scale"]), int(doc["width"]),
                                 int(doc["height"]), preds)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise PredictionsFolderError(f"{path}: malformed ({type(e).__name__}: {e})") from e


def figure_name(scene: str, target: int) -> str:
    """``<scene>_<target:06d>.png``."""
    return f"{scene}_{target:06d}.png"


def write_figures(predictions_dir: str | Path, dataset_root: str | Path, out_dir: str | Path,
                  max_figures: int | None = None, scale: int = 4, progress: bool = False) -> list[Path]:
    """One :func:`paper_figure` per saved prediction, as ``out_dir/<scene>_<target:06d>.png`` (atomic writes).

    The true target and the prediction's own source views come from ``dataset_root`` at the predictions'
    resolution and label set. Returns the written paths, in predictions.json order.
    Raises :class:`PredictionsFolderError`, :class:`viewseg.data.layout.DatasetFolderError` or
    :class:`viewseg.data.images.ImageFileError`, each naming the path.
    """
    from tqdm import tqdm

    from viewseg.data import images
    from viewseg.data.layout import DatasetFolderError
    from viewseg.data.pairs import PairDataset
    from viewseg.data.release import ReleaseOptions

    folder = read_predictions(predictions_dir)
    preds = folder.predictions[:max_figures] if max_figures is not None else folder.predictions
    if not preds:
        return []
    scene_names = sorted({p.scene for p in preds})
    ds = PairDataset(dataset_root, scenes=scene_names, label_set=folder.label_set,
                        image_size=(folder.width, folder.height), rays_per_image=1, source_rays_per_image=0,
                        release=ReleaseOptions("test"))  # release data: the split viewseg-eval reads
    scenes = {s.name: s for s in ds.scenes}
    shape = (folder.height, folder.width)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for p in tqdm(preds, desc="figures", unit="fig", disable=not progress, leave=False):
        scene = scenes[p.scene]
        n = len(scene.c2w)
        if not all(0 <= v < n for v in (p.target, *p.sources)):
            raise DatasetFolderError(f"{scene.folder}: has {n} views; prediction names view {p.target} / {p.sources}")
        tgt_rgb, tgt_sem, tgt_depth, _ = ds.load_view(scene, p.target)
        src = np.stack([ds.load_view(scene, s)[0] for s in p.sources])  # (V, H, W, 3) float [0, 1]
        pred_sem = images.read_label8(p.semantic, shape).astype(np.int64)
        pred_depth = images.read_depth(p.depth, shape, folder.depth_scale)
        pred_rgb = images.read_rgb(p.rgb, shape) if p.rgb is not None else None
        fig = paper_figure(src, tgt_rgb, tgt_sem, tgt_depth, pred_rgb, pred_sem, pred_depth, ds.label_set, scale,
                           header=f"{p.scene}: target view {p.target}, sources {list(p.sources)}")
        path = out / figure_name(p.scene, p.target)
        with atomic_write(path) as f:
            f.write(png_bytes(fig))
        written.append(path)
    return written

