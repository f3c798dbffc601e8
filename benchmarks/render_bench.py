"""Render speed and exactness on one generated scene (>= 1 M faces by default), all renderers in one run.

Rows:
  viewseg pyrender-egl   our exact rasteriser: RGB + instance ids + planar depth, one pass, read back
  pyrender FLAT          plain pyrender (4x MSAA framebuffer): colour + depth
  pyrender FLAT ids      plain pyrender FLAT with face ids encoded as 24-bit colours (the naive label render)
  open3d raycast         the reference backend: RGB + instance ids + depth

Label agreement, invalid ids (ids that no face has) and depth differences are measured against the ray-cast
reference over the same cameras. Prints a markdown table.

    python benchmarks/render_bench.py [--faces 1000000] [--width 1024 --height 768] [--views 6]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import numpy as np


def face_codes(num_triangles: int) -> np.ndarray:
    """(T,) uint32 random unique non-zero 24-bit colour codes, one per triangle (fixed seed)."""
    return (np.random.default_rng(0).permutation(2**24 - 1)[:num_triangles] + 1).astype(np.uint32)


def pyrender_scene(rmesh, face_id_colours: bool):
    import pyrender
    import trimesh

    if face_id_colours:  # every triangle its own 3 vertices, coloured by a random unique 24-bit code
        tris = rmesh.triangles
        v = rmesh.vertices[tris.reshape(-1)]
        code = face_codes(len(tris))
        rgb = np.stack([(code >> 16) & 255, (code >> 8) & 255, code & 255], -1).astype(np.uint8)
        colours = np.repeat(rgb, 3, axis=0)
        faces = np.arange(len(v)).reshape(-1, 3)
    else:
        v, faces, colours = rmesh.vertices, rmesh.triangles, rmesh.colors
    tm = trimesh.Trimesh(v, faces, vertex_colors=np.concatenate([colours, np.full((len(v), 1), 255, np.uint8)], 1),
                         process=False)
    mesh = pyrender.Mesh.from_trimesh(tm, smooth=True)  # ids: each triangle owns its 3 equal-coloured vertices
    for prim in mesh.primitives:
        prim.material.doubleSided = True  # rooms are seen from inside
    scene = pyrender.Scene(bg_color=[0, 0, 0, 0], ambient_light=[1, 1, 1])
    scene.add(mesh)
    return scene


def time_pyrender(rmesh, intr, poses, face_id_colours):
    import pyrender

    from viewseg.core.camera import c2w_opencv_to_gl

    scene = pyrender_scene(rmesh, face_id_colours)
    cam = pyrender.IntrinsicsCamera(intr.fx, intr.fy, intr.cx, intr.cy, znear=0.01, zfar=100.0)
    node = scene.add(cam, pose=np.eye(4))
    r = pyrender.OffscreenRenderer(intr.width, intr.height)
    outs = []
    scene.set_pose(node, c2w_opencv_to_gl(poses[0]))
    r.render(scene, flags=pyrender.RenderFlags.FLAT)  # warm-up (uploads buffers)
    t0 = time.perf_counter()
    for c2w in poses:
        scene.set_pose(node, c2w_opencv_to_gl(c2w))
        outs.append(r.render(scene, flags=pyrender.RenderFlags.FLAT))
    dt = time.perf_counter() - t0
    r.delete()
    return len(poses) / dt, outs


def time_backend(backend, rmesh, intr, poses):
    from viewseg.render import make_renderer

    with make_renderer(backend) as r:
        r.set_mesh(rmesh)
        r.render(intr, poses[0])  # warm-up
        t0 = time.perf_counter()
        views = [r.render(intr, c2w) for c2w in poses]
        return len(poses) / (time.perf_counter() - t0), views


def main() -> None:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--faces", type=int, default=1_000_000, help="face target of the generated scene")
    ap.add_argument("--width", type=int, default=1024, help="image width")
    ap.add_argument("--height", type=int, default=768, help="image height")
    ap.add_argument("--views", type=int, default=6, help="camera views timed per renderer")
    ap.add_argument("--seed", type=int, default=0, help="scene seed")
    args = ap.parse_args()

    from viewseg.render import RenderMesh
    from viewseg.scenes.synth.generate import generate_scene
    from viewseg.core.camera import Intrinsics
    from viewseg.trajectories.circle import CircleConfig, circle_trajectory

    scene = generate_scene(args.seed, 0, faces_target=args.faces)
    rmesh = RenderMesh.from_mesh(scene.semantic_mesh)
    intr = Intrinsics.from_hfov(args.width, args.height, 60.0)
    poses = circle_trajectory(rmesh, intr, CircleConfig(num_views=args.views)).c2w_opencv

    fps_ours, ours = time_backend("pyrender", rmesh, intr, poses)
    fps_ref, ref = time_backend("raycast", rmesh, intr, poses)
    fps_flat, _ = time_pyrender(rmesh, intr, poses, face_id_colours=False)
    fps_ids, flat_ids = time_pyrender(rmesh, intr, poses, face_id_colours=True)

    valid = np.zeros(rmesh.num_triangles + 1, bool)
    valid[1:] = True
    ref_tri = np.stack([v.triangle for v in ref])  # (V, H, W), -1 = miss
    ref_inst = np.stack([v.instance for v in ref])
    ref_depth = np.stack([v.depth for v in ref])

    def label_stats(tri):  # tri: (V, H, W) triangle index, -1 = miss, may hold invalid codes
        inst = np.zeros(tri.shape, np.int64)
        ok = (tri >= 0) & (tri < rmesh.num_triangles)
        inst[ok] = rmesh.tri_instance[tri[ok]]
        invalid = (tri < -1) | (tri >= rmesh.num_triangles)
        return (inst == ref_inst).mean(), invalid.mean()

    ours_tri = np.stack([v.triangle for v in ours])
    agree_ours, invalid_ours = label_stats(ours_tri)
    code_to_tri = np.full(2**24, -2, np.int64)  # -2: a colour that no face has
    code_to_tri[0] = -1  # background
    code_to_tri[face_codes(rmesh.num_triangles)] = np.arange(rmesh.num_triangles)
    colours = np.stack([(o[0][..., 0].astype(np.int64) << 16) | (o[0][..., 1].astype(np.int64) << 8) | o[0][..., 2]
                        for o in flat_ids])  # (V, H, W)
    agree_ids, invalid_ids = label_stats(code_to_tri[colours])

    def depth_stats(depth):
        both = (depth > 0) & (ref_depth > 0)
        d = np.abs(depth - ref_depth)[both] * 1000.0
        return np.median(d), np.percentile(d, 99)

    med_ours, p99_ours = depth_stats(np.stack([v.depth for v in ours]))
    med_flat, p99_flat = depth_stats(np.stack([o[1] for o in flat_ids]))

    from viewseg.render.egl import EGLRenderer

    with EGLRenderer() as probe:
        gl = probe.gl_renderer
    print(f"# render_bench: {datetime.date.today()}, {platform.node()} ({os.cpu_count()} cores), GL: {gl}")
    print(f"scene: seed {args.seed}, {rmesh.num_triangles:,} triangles; {args.width}x{args.height}; "
          f"{args.views} views; depth and labels compared with the ray-cast reference\n")
    print("| renderer | outputs | frames/s | labels = reference | invalid ids | depth diff median / p99 (mm) |")
    print("|---|---|---|---|---|---|")
    print(f"| viewseg pyrender-egl (exact) | RGB + instance + depth | {fps_ours:.1f} | {100 * agree_ours:.3f}% | "
          f"{100 * invalid_ours:.3f}% | {med_ours:.4f} / {p99_ours:.3f} |")
    print(f"| pyrender FLAT | RGB + depth | {fps_flat:.1f} | - | - | - |")
    print(f"| pyrender FLAT, ids as colours | ids + depth | {fps_ids:.1f} | {100 * agree_ids:.3f}% | "
          f"{100 * invalid_ids:.3f}% | {med_flat:.4f} / {p99_flat:.3f} |")
    print(f"| open3d raycast (reference) | RGB + instance + depth | {fps_ref:.1f} | 100% | 0% | 0 / 0 |")
    print(f"\nspeed-up of viewseg over pyrender FLAT: {fps_ours / fps_flat:.2f}x")


if __name__ == "__main__":
    main()
