"""Offscreen rendering of Replica-format scenes: RGB, exact instance/class labels and planar depth.

Backends share one interface (``set_mesh(RenderMesh)``, ``render(Intrinsics, c2w_opencv) -> RenderedView``):
``pyrender`` (:class:`~viewseg.render.egl.EGLRenderer`, the fast exact rasteriser on pyrender's EGL context) and
``raycast`` (:class:`~viewseg.render.raycast.RaycastRenderer`, the Open3D reference).
"""

from viewseg.render.types import NO_HIT_INSTANCE, RenderedView, RenderMesh

BACKENDS = ("pyrender", "raycast")


def make_renderer(backend: str = "pyrender", device: int | None = None, znear: float = 0.01, zfar: float = 100.0):
    """A renderer for ``backend`` ('pyrender' or 'raycast'); ``device`` picks the EGL device (GPU index)."""
    if backend == "pyrender":
        from viewseg.render.egl import EGLRenderer

        return EGLRenderer(device=device, znear=znear, zfar=zfar)
    if backend == "raycast":
        from viewseg.render.raycast import RaycastRenderer

        return RaycastRenderer(znear=znear, zfar=zfar)
    raise ValueError(f"unknown render backend {backend!r}; choose one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "NO_HIT_INSTANCE", "RenderMesh", "RenderedView", "make_renderer"]
