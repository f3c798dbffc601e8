"""Render one scene into a dataset folder: views along a circling trajectory, source-target pairs, metadata.

The folder's layout and files belong to the data stage (:mod:`viewseg.data.layout`, written through
:class:`viewseg.data.writer.SceneWriter`). Resumable: a view counts as done when all its files exist and decode,
so rerunning after a kill renders only the missing or broken views and ends with the same files (byte for byte).
Pairs are computed from the depth PNGs on disk, so they do not depend on where a run was interrupted.

What a resume checks (:meth:`~viewseg.data.writer.SceneWriter.existing_state`): the folder holds a manifest
with the same settings (label set, size, camera, trajectory, pairs, scene path) and the same ``inputs``, a
BLAKE2b digest of the scene files the render reads (:data:`viewseg.scenes.replica_io.RENDER_INPUTS`); other
settings or other content at the same scene path are refused (DatasetError naming the folder), leaving the
folder as it is. Temporary files of a killed run are deleted first. The manifest says ``complete`` only after
every other file is written.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from viewseg.core.camera import Intrinsics
from viewseg.data import images, layout
from viewseg.data.writer import DatasetError, SceneWriter
from viewseg.labelmaps import (IGNORE_INDEX, LABEL_SET_NAMES, classes_from_instances, get_label_set,
                               instance_to_class_table)
from viewseg.render import BACKENDS
from viewseg.render.contact_sheet import write_contact_sheet
from viewseg.render.types import RenderMesh
from viewseg.scenes.replica_io import load_semantic_mesh, render_inputs_digest
from viewseg.trajectories.circle import CircleConfig, circle_trajectory
from viewseg.trajectories.pairs import PairConfig, select_pairs


@dataclass
class RenderConfig:
    """Settings of one dataset render; saved in every scene's manifest (a resume must use the same)."""

    label_set: str = field(default="nyu40", metadata={"choices": LABEL_SET_NAMES})
    """Label set of ``semantic/``; ``instance/`` keeps the truth for any other."""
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
    backend: str = field(default="pyrender", metadata={"choices": BACKENDS})
    """Renderer: 'pyrender' (exact EGL rasteriser) or 'raycast' (Open3D reference)."""
    float_depth: bool = False
    """Also write float32 depth in metres (depth_float/NNNNNN.npy)."""
    semantic_nerf: bool = False
    """Also write Semantic-NeRF's folder layout (semantic_nerf/)."""
    circle: CircleConfig = field(default_factory=CircleConfig)
    """Circling-agent trajectory (number of views, height, radius, look mode, jitter, seed)."""
    pairs: PairConfig = field(default_factory=PairConfig)
    """Source-target pair selection (overlap, translation, rotation thresholds, sources per target)."""

    def __post_init__(self):
        self.intrinsics()  # ValueError naming the field (width, height, hfov_deg, fx, fy, cx, cy) and the value

    def intrinsics(self) -> Intrinsics:
        """The camera of every view (checked: :class:`~viewseg.core.camera.Intrinsics` raises ValueError)."""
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


def render_scene(scene_dir: str | Path, out_dir: str | Path, cfg: RenderConfig, renderer=None,
                 progress: bool = True) -> SceneRenderResult:
    """Render one Replica-format scene folder into ``out_dir`` (resumes a partial render with the same settings).

    All input is checked before anything is written: a folder without the scene files, a label set unknown
    or a trajectory with no valid view raise, leaving no output behind. A folder holding a render with other
    settings or of other scene content raises DatasetError and is left as it is.
    """
    from tqdm import tqdm

    from viewseg.render import make_renderer

    scene_dir, out = Path(scene_dir), Path(out_dir)
    label_set = get_label_set(cfg.label_set)
    writer = SceneWriter(out, cfg.float_depth)
    settings = {"format_version": layout.FORMAT_VERSION, "source": str(scene_dir.resolve()), **cfg.to_dict()}
    inputs = render_inputs_digest(scene_dir)  # before loading: the content the views will be rendered from
    state = writer.existing_state(settings, inputs)
    writer.remove_temp_files()  # the folder is this render's (or absent): temp files there are a killed run's
    if state == "complete":  # nothing to do: skip loading the mesh and planning the trajectory
        manifest = json.loads((out / layout.MANIFEST).read_text())
        if manifest["settings"].get("source") != settings["source"]:  # the same content moved: record where
            manifest["settings"]["source"] = settings["source"]
            writer.write_manifest(manifest)
        num_views = manifest["num_views"]
        pairs = layout.pairs_from_json((out / layout.PAIRS).read_text())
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
        writer.prepare()
        manifest = {
            "format_version": layout.FORMAT_VERSION, "scene": scene_dir.name, "state": "rendering",
            "versions": _versions(renderer), "settings": settings, "label_set": label_set.name,
            "num_classes": label_set.num_classes, "ignore_index": IGNORE_INDEX, "depth_scale": images.DEPTH_SCALE,
            "depth": "planar z-depth, uint16 PNG in units of depth_scale metres, 0 = no hit",
            "num_views": len(c2w_all), "trajectory": {"centre": list(map(float, traj.center)),
                                                       "radius": float(traj.radius), "height": float(traj.height)},
            "inputs": inputs,
        }
        writer.write_manifest(manifest)
        writer.write_cameras(intr, c2w_all)
        writer.copy_info_semantic(scene_dir / "habitat" / "info_semantic.json")

        renderer.set_mesh(rmesh)
        todo = [i for i in range(len(c2w_all)) if not writer.view_done(i, (intr.height, intr.width))]
        for i in tqdm(todo, desc=f"render {scene_dir.name}", unit="view", disable=not progress, leave=False):
            view = renderer.render(intr, c2w_all[i])
            writer.write_view(i, view.rgb, view.instance, classes_from_instances(view.instance, class_table),
                              view.depth)
            rendered += 1

        pairs = select_pairs(writer.read_depths(intr, len(c2w_all)), intr, c2w_all, cfg.pairs)
        writer.write_pairs(pairs, cfg.pairs)
        writer.write_transforms(intr, c2w_all)
        if cfg.semantic_nerf:
            writer.write_semantic_nerf(c2w_all, label_set)
        write_contact_sheet(out, out / layout.CONTACT_SHEET)  # reads the manifest written above (state rendering)
        manifest.update(state="complete", num_pairs=len(pairs))  # last: complete means every file is there
        writer.write_manifest(manifest)
    except BaseException:
        if created and rendered == 0 and out.exists():
            shutil.rmtree(out, ignore_errors=True)  # nothing worth keeping: leave no partial folder
        raise
    finally:
        if own_renderer:
            renderer.close()
    return SceneRenderResult(scene_dir.name, out, len(c2w_all), rendered, len(pairs), "complete")
