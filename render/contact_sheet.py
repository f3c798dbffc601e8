"""A picture of a rendered scene: for several views, RGB | semantic colours | depth colour map, with a legend."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from viewseg.core.io import atomic_write
from viewseg.data import images, layout
from viewseg.labelmaps import colorize, get_label_set


def depth_colormap(depth_m: np.ndarray, near: float = 0.0, far: float = 10.0) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 with matplotlib's 'turbo', linear from near to far; 0 (no hit) black."""
    from matplotlib import colormaps

    t = np.clip((np.asarray(depth_m, np.float64) - near) / (far - near), 0.0, 1.0)
    rgb = (colormaps["turbo"](t)[..., :3] * 255).astype(np.uint8)
    rgb[depth_m <= 0] = 0
    return rgb


def _depth_legend(width: int, near: float, far: float) -> Image.Image:
    bar = np.linspace(near, far, width)[None, :].repeat(12, 0)
    img = Image.new("RGB", (width, 28), "white")
    img.paste(Image.fromarray(depth_colormap(bar, near, far)), (0, 0))
    d = ImageDraw.Draw(img)
    for v in np.linspace(near, far, 6):
        x = int((v - near) / (far - near) * (width - 1))
        d.text((min(x, width - 40), 14), f"{v:.3g} m", fill="black")
    return img


def write_contact_sheet(dataset_scene: str | Path, png_path: str | Path, num_views: int = 4, thumb_width: int = 320,
                        far: float | None = None) -> Path:
    """Write a contact sheet of ``num_views`` evenly spaced views of one rendered scene folder; returns the path.

    Depth is coloured linearly from 0 to ``far`` metres (default: the 99th percentile of the shown views' depth,
    rounded up to a whole metre), with a legend."""
    root = Path(dataset_scene)
    manifest = json.loads((root / layout.MANIFEST).read_text())
    ls = get_label_set(manifest["label_set"])
    n = manifest["num_views"]
    picks = np.linspace(0, n - 1, min(num_views, n)).round().astype(int)
    depths = [images.read_depth(layout.view_file(root, "depth", i), scale=manifest["depth_scale"]) for i in picks]
    if far is None:
        hits = np.concatenate([d[d > 0] for d in depths])
        far = float(np.ceil(np.percentile(hits, 99))) if hits.size else 10.0
    rows, present = [], set()
    for i, depth in zip(picks, depths):
        rgb = images.read_rgb(layout.view_file(root, "rgb", i))
        sem = images.read_label8(layout.view_file(root, "semantic", i))
        present.update(np.unique(sem).tolist())
        row = np.concatenate([rgb, colorize(sem, ls), depth_colormap(depth, far=far)], axis=1)
        h = round(row.shape[0] * 3 * thumb_width / row.shape[1])
        rows.append(Image.fromarray(row).resize((3 * thumb_width, h), Image.BILINEAR))
    legend_items = [c for c in sorted(present) if c in ls.valid_ids]
    col_h = 14
    legend_h = col_h * ((len(legend_items) + 3) // 4) + 8
    W = 3 * thumb_width
    H = 20 + sum(r.height for r in rows) + 32 + legend_h
    sheet = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(sheet)
    d.text((4, 4), f"{manifest['scene']}: RGB | semantic ({ls.name}) | depth (0-{far:g} m)", fill="black")
    y = 20
    for r in rows:
        sheet.paste(r, (0, y))
        y += r.height
    sheet.paste(_depth_legend(W // 2, 0.0, far), (2 * thumb_width - W // 4, y + 2))
    y += 32
    for k, c in enumerate(legend_items):
        x0, y0 = (k % 4) * (W // 4) + 4, y + (k // 4) * col_h
        d.rectangle([x0, y0, x0 + 10, y0 + 10], fill=tuple(int(v) for v in ls.palette[c]))
        d.text((x0 + 14, y0 - 1), ls.class_names[c], fill="black")
    png_path = Path(png_path)
    with atomic_write(png_path) as f:
        sheet.save(f, format="PNG")
    return png_path
