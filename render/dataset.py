"""Render one scene into a dataset folder: views along a circling trajectory, source-target pairs, metadata.

Layout of ``OUT/<scene>/`` (documented in the README too)::

    rgb/NNNNNN.png          8-bit RGB
    instance/NNNNNN.png     uint16 instance ids (the truth), 0 = nothing hit
    semantic/NNNNNN.png     uint8 class ids of the chosen label set, 255 = ignore
    depth/NNNNNN.png        uint16 planar depth, millimetres (``depth_scale`` in the manifest), 0 = nothing hit
    depth_float/NNNNNN.npy  float32 metres (with --float-depth)
    cameras.json            intrinsics + c2w_opencv per view, world frame named
    pairs.json              target view -> 4 source views, with overlaps
    info_semantic.json      copy of the scene's, so any label set can be derived from instance/
    transforms.json         nerfstudio (OpenGL c2w, depth_file_path)
    semantic_nerf/          Semantic-NeRF's layout (with --semantic-nerf)
    contact_sheet.png       a few views: RGB | semantic colours | depth
    manifest.json           renderer + versions, settings, label set, depth scale, state

Resumable: every file is written atomically (temp + rename) and a view counts as done when all its files
exist, so rerunning after a kill renders only the missing views and ends with the same files. Pairs are
computed from the depth PNGs on disk, so they do not depend on where a run was interrupted.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from viewseg.labelmaps import IGNORE_INDEX, classes_from_instances, get_label_set, instance_to_class_table
from viewseg.render import images
from viewseg.render.contact_sheet import write_contact_sheet
from viewseg.render.types import RenderMesh
from viewseg.scenes.ply import atomic_write
from viewseg.scenes.replica_io import load_semantic_mesh
from viewseg.trajectories.camera import Intrinsics, c2w_opencv_to_gl
from viewseg.trajectories.circle import CircleConfig, circle_trajectory
from viewseg.trajectories.pairs import PairConfig, pairs_from_json, pairs_to_json, select_pairs

FORMAT_VERSION = 1
VIEW_FOLDERS = ("rgb", "instance", "semantic", "depth")


@dataclass
class RenderConfig:
    """Settings of one dataset render; saved in every scene's manifest (a resume must use the same)."""

    label_set: str = "nyu40"
    """Label set of ``semantic/`` (replica, nyu40, nyu37, nyu13); ``instance/`` keeps the truth for any other."""
    width: int = 1024
    """Image width in pixels."""
    height: int = 768
    """Image height in pixels."""
    hfov_deg: float = 60.0
    """Horizontal field of view in degrees (fx = fy, principal point at the centre) unless fx.. are given."""
    fx: float | None = None
    """Focal length in pixels (overrides hfov_deg); fy, cx, cy default to fx and the image centre."""
    fy: float | None = None
    """Vertical focal length in pixels (default: fx)."""
    cx: float | None = None
    """Principal point x in pixels (default: width / 2)."""
    cy: float | None = None
    """Principal point y in pixels (default: height / 2)."""
    backend: str = "pyrender"
    """Renderer: 'pyrender' (exact EGL rasteriser) or 'raycast' (Open3D reference)."""
    float_depth: bool = False
    """Also write float32 depth in metres (depth_float/NNNNNN.npy)."""
    semantic_nerf: bool = False
    """Also write Semantic-NeRF's folder layout (semantic_nerf/)."""
    circle: CircleConfig = field(default_factory=CircleConfig)
    """Circling-agent trajectory (number of views, height, radius, look mode, jitter, seed)."""
    pairs: PairConfig = field(default_factory=PairConfig)
    """Source-target pair selection (overlap, translation, rotation thresholds, sources per target)."""

    def intrinsics(self) -> Intrinsics:
        if self.fx is None:
            base = Intrinsics.from_hfov(self.width, self.height, self.hfov_deg)
            if self.fy is None and self.cx is None and self.cy is None:
                return base
            fx = base.fx
        else:
            fx = float(self.fx)
        return Intrinsics(
            self.width, self.height, fx,
            float(self.fy) if self.fy is not None else fx,
            float(self.cx) if self.cx is not None else self.width / 2.0,
            float(self.cy) if self.cy is not None else self.height / 2.0,
        )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class SceneRenderResult:
    """What :func:`render_scene` did for one scene."""

    scene: str
    out_dir: Path
    num_views: int
    rendered: int
    """Views rendered by this call (0 when the scene was already complete)."""
    num_pairs: int
    state: str


class DatasetError(ValueError):
    """An output folder that cannot be used (e.g. it holds a render with other settings); names the folder."""


def view_name(i: int) -> str:
    return f"{i:06d}"


def _write_text(path: Path, text: str) -> None:
    with atomic_write(path) as f:
        f.write(text.encode())


def _write_json(path: Path, obj) -> None:
    _write_text(path, json.dumps(obj, indent=1) + "\n")


def _versions(renderer) -> dict:
    from importlib import metadata

    out = {"renderer": renderer.name}
    for pkg in ("viewseg", "pyrender", "open3d", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    if hasattr(renderer, "gl_renderer"):
        out["gl_renderer"], out["gl_version"] = renderer.gl_renderer, renderer.gl_version
    return out


def _view_files(out: Path, i: int, cfg: RenderConfig) -> list[Path]:
    n = view_name(i)
    files = [out / d / f"{n}.png" for d in VIEW_FOLDERS]
    if cfg.float_depth:
        files.append(out / "depth_float" / f"{n}.npy")
    return files


def cameras_json(intr: Intrinsics, c2w_opencv: np.ndarray) -> dict:
    return {
        "world": "replica (Z-up, metres)",
        "camera_axes": "opencv (x right, y down, z forward)",
        "pose": "c2w_opencv: camera-to-world 4x4, row-major",
        "pixel_convention": "pixel (row i, col j) centre at (u, v) = (j + 0.5, i + 0.5)",
        "intrinsics": intr.to_dict(),
        "frames": [{"index": i, "name": view_name(i), "c2w_opencv": c2w.tolist()} for i, c2w in enumerate(c2w_opencv)],
    }


def transforms_json(intr: Intrinsics, c2w_opencv: np.ndarray) -> dict:
    """nerfstudio's ``transforms.json``: OpenGL camera-to-world, depth PNGs in millimetres."""
    return {
        "camera_model": "OPENCV",
        "fl_x": intr.fx, "fl_y": intr.fy, "cx": intr.cx, "cy": intr.cy, "w": intr.width, "h": intr.height,
        "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
        "depth_unit_scale_factor": images.DEPTH_SCALE,
        "frames": [
            {
                "file_path": f"rgb/{view_name(i)}.png",
                "depth_file_path": f"depth/{view_name(i)}.png",
                "transform_matrix": c2w_opencv_to_gl(c2w).tolist(),
            }
            for i, c2w in enumerate(c2w_opencv)
        ],
    }


def _check_existing(out: Path, settings: dict) -> str | None:
    """State of an existing render in ``out`` ('complete', 'rendering') or None; raises if settings differ."""
    manifest = out / "manifest.json"
    if not manifest.exists():
        if out.exists() and any(out.iterdir()):
            raise DatasetError(f"{out}: folder exists, is not empty and has no manifest.json; choose another --out")
        return None
    try:
        old = json.loads(manifest.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{manifest}: unreadable manifest ({e}); delete the folder to render again") from e
    if old.get("settings") != settings:
        raise DatasetError(f"{out}: holds a render with other settings; use another --out or delete the folder "
                           f"(differences in: {', '.join(k for k in settings if old.get('settings', {}).get(k) != settings[k])})")
    return old.get("state")


def _write_semantic_nerf(out: Path, c2w_opencv: np.ndarray, label_set) -> None:
    """Semantic-NeRF's sequence layout; class ids with 0 = void (0-based sets are shifted by one)."""
    sn = out / "semantic_nerf"
    shift = 1 if 0 in label_set.valid_ids else 0
    for sub in ("rgb", "depth", "semantic_class", "semantic_instance"):
        (sn / sub).mkdir(parents=True, exist_ok=True)
    for i in range(len(c2w_opencv)):
        n = view_name(i)
        for src, dst in ((f"rgb/{n}.png", f"rgb/rgb_{i}.png"), (f"depth/{n}.png", f"depth/depth_{i}.png"),
                         (f"instance/{n}.png", f"semantic_instance/semantic_instance_{i}.png")):
            target = sn / dst
            if not target.exists():
                tmp = target.with_name(f".{target.name}.tmp")
                try:
                    os.link(out / src, tmp)
                except OSError:
                    shutil.copyfile(out / src, tmp)
                os.replace(tmp, target)
        sem = images.read_label8(out / "semantic" / f"{n}.png").astype(np.int64)
        sem = np.where(sem == IGNORE_INDEX, 0, sem + shift)
        images.write_label8(sn / "semantic_class" / f"semantic_class_{i}.png", sem)
    lines = "".join(" ".join(f"{v:.9g}" for v in c2w.reshape(-1)) + "\n" for c2w in c2w_opencv)
    with atomic_write(sn / "traj_w_c.txt") as f:
        f.write(lines.encode())


def render_scene(scene_dir: str | Path, out_dir: str | Path, cfg: RenderConfig, renderer=None,
                 progress: bool = True) -> SceneRenderResult:
    """Render one Replica-format scene folder into ``out_dir`` (resumes a partial render with the same settings).

    All input is checked before anything is written: a folder without the scene files, a label set unknown
    or a trajectory with no valid view raise, leaving no output behind.
    """
    from tqdm import tqdm

    from viewseg.render import make_renderer

    scene_dir, out = Path(scene_dir), Path(out_dir)
    label_set = get_label_set(cfg.label_set)
    settings = {"format_version": FORMAT_VERSION, "source": str(scene_dir.resolve()), **cfg.to_dict()}
    state = _check_existing(out, settings)
    if state == "complete":  # nothing to do: skip loading the mesh and planning the trajectory
        num_views = json.loads((out / "manifest.json").read_text())["num_views"]
        pairs = pairs_from_json((out / "pairs.json").read_text())
        return SceneRenderResult(scene_dir.name, out, num_views, 0, len(pairs), "complete")
    mesh, info = load_semantic_mesh(scene_dir)
    rmesh = RenderMesh.from_mesh(mesh)
    if int(rmesh.tri_instance.max()) > 65535:
        raise DatasetError(f"{scene_dir}: instance ids above 65535 do not fit the 16-bit instance PNGs")
    class_table = instance_to_class_table(info, label_set)
    intr = cfg.intrinsics()
    traj = circle_trajectory(rmesh, intr, cfg.circle, name=str(scene_dir))
    c2w_all = traj.c2w_opencv  # (N, 4, 4)


    own_renderer = renderer is None
    renderer = renderer or make_renderer(cfg.backend)
    created = not out.exists()
    rendered = 0
    try:
        for d in VIEW_FOLDERS + (("depth_float",) if cfg.float_depth else ()):
            (out / d).mkdir(parents=True, exist_ok=True)
        manifest = {
            "format_version": FORMAT_VERSION, "scene": scene_dir.name, "state": "rendering",
            "versions": _versions(renderer), "settings": settings, "label_set": label_set.name,
            "num_classes": label_set.num_classes, "ignore_index": IGNORE_INDEX, "depth_scale": images.DEPTH_SCALE,
            "depth": "planar z-depth, uint16 PNG in units of depth_scale metres, 0 = no hit",
            "num_views": len(c2w_all), "trajectory": {"centre": list(map(float, traj.center)),
                                                       "radius": float(traj.radius), "height": float(traj.height)},
        }
        _write_json(out / "manifest.json", manifest)
        _write_json(out / "cameras.json", cameras_json(intr, c2w_all))
        shutil.copyfile(scene_dir / "habitat" / "info_semantic.json", out / ".info_semantic.json.tmp")
        os.replace(out / ".info_semantic.json.tmp", out / "info_semantic.json")

        renderer.set_mesh(rmesh)
        todo = [i for i in range(len(c2w_all)) if not all(p.exists() for p in _view_files(out, i, cfg))]
        for i in tqdm(todo, desc=f"render {scene_dir.name}", unit="view", disable=not progress, leave=False):
            view = renderer.render(intr, c2w_all[i])
            n = view_name(i)
            images.write_rgb(out / "rgb" / f"{n}.png", view.rgb)
            images.write_label16(out / "instance" / f"{n}.png", view.instance)
            images.write_label8(out / "semantic" / f"{n}.png", classes_from_instances(view.instance, class_table))
            images.write_depth(out / "depth" / f"{n}.png", view.depth)
            if cfg.float_depth:
                images.write_npy(out / "depth_float" / f"{n}.npy", view.depth)
            rendered += 1

        depths = np.stack([images.read_depth(out / "depth" / f"{view_name(i)}.png", (intr.height, intr.width))
                           for i in range(len(c2w_all))])  # (N, H, W) metres, as stored
        pairs = select_pairs(depths, intr, c2w_all, cfg.pairs)
        _write_text(out / "pairs.json", pairs_to_json(pairs, cfg.pairs) + "\n")
        _write_json(out / "transforms.json", transforms_json(intr, c2w_all))
        if cfg.semantic_nerf:
            _write_semantic_nerf(out, c2w_all, label_set)
        manifest.update(state="complete", num_pairs=len(pairs))  # the contact sheet reads it
        _write_json(out / "manifest.json", manifest)
        write_contact_sheet(out, out / "contact_sheet.png")
        manifest.update(state="complete", num_pairs=len(pairs))
        _write_json(out / "manifest.json", manifest)
    except BaseException:
        if created and rendered == 0 and out.exists():
            shutil.rmtree(out, ignore_errors=True)  # nothing worth keeping: leave no partial folder
        raise
    finally:
        if own_renderer:
            renderer.close()
    return SceneRenderResult(scene_dir.name, out, len(c2w_all), rendered, len(pairs), "complete")
