"""Exact offscreen rasteriser on pyrender's EGL context: RGB, instance ids and planar depth in ONE pass.

Why not pyrender's own render path: its framebuffer is 4x multisampled and resolved with a linear blit, so
colour-coded face ids blend at every edge (1.07% invalid ids measured, ``shared/notes/rendering.md``), and
only ``RenderFlags.SEG`` disables multisampling (one colour per node, not per face). Here the context comes
from pyrender (``pyrender.platforms.egl``: the GPU's EGL device when there is one, Mesa's llvmpipe with
surfaceless EGL on a plain CPU) and we draw into our own single-sample framebuffer with three attachments:

* ``RGBA8``  vertex colour, interpolated, unlit;
* ``R32UI``  ``gl_PrimitiveID + 1`` (triangle index + 1, 0 = nothing hit): integer, no filtering, no blend;
* ``R32F``   camera-frame z of the fragment (planar depth in metres, 0 = nothing hit), written as a float so
  it has none of the depth buffer's non-linear quantisation.

Culling is off (rooms are seen from inside) and blending is off. The projection maps OpenCV pixels directly
(v down), so image row 0 is framebuffer row 0 and no flip is needed; fragment centres sit at pixel centres
(j + 0.5, i + 0.5), the same rays as :func:`viewseg.core.camera.pixel_rays`.

Call :func:`set_egl_platform` (or set ``PYOPENGL_PLATFORM=egl`` yourself) before anything imports OpenGL.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

from viewseg.render.types import RenderedView, RenderMesh
from viewseg.core.camera import Intrinsics, invert_rigid

_VERTEX_SHADER = """#version 330 core
layout(location = 0) in vec3 position;   // world, metres
layout(location = 1) in vec3 color;      // 0..1
uniform mat4 world_to_camera;            // OpenCV camera axes: x right, y down, z forward
uniform mat4 projection;                 // OpenCV pixels -> clip space (see opencv_projection)
out vec3 v_color;
out float v_z;
void main() {
    vec4 p = world_to_camera * vec4(position, 1.0);
    v_color = color;
    v_z = p.z;
    gl_Position = projection * p;
}
"""

_FRAGMENT_SHADER = """#version 330 core
in vec3 v_color;
in float v_z;
layout(location = 0) out vec4 out_color;
layout(location = 1) out uint out_triangle;
layout(location = 2) out float out_depth;
void main() {
    out_color = vec4(v_color, 1.0);
    out_triangle = uint(gl_PrimitiveID) + 1u;
    out_depth = v_z;
}
"""


def _preload_triton() -> None:
    """Import triton (bundled with CUDA builds of torch) before Mesa's EGL loads its LLVM.

    Measured here: a process that creates an llvmpipe EGL context and afterwards imports triton (which torch,
    torchvision and segmentation_models_pytorch do when the model is built) dies with a segmentation fault;
    the other order works. Rendering and training in one process (tests, notebooks) then just work.
    """
    import importlib.util

    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


def set_egl_platform() -> None:
    """Select PyOpenGL's EGL platform unless the user chose one; must run before OpenGL is imported."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def opencv_projection(intr: Intrinsics, znear: float, zfar: float) -> np.ndarray:
    """(4, 4) float32 clip-space projection for an OpenCV camera (z forward, v down).

    NDC x = 2u/W - 1 and NDC y = 2v/H - 1 with u = fx X/Z + cx, v = fy Y/Z + cy; NDC z maps [znear, zfar] to [-1, 1].
    Because NDC y grows with v, framebuffer row i holds image row i (glReadPixels order = image order).
    """
    W, H = intr.width, intr.height
    P = np.zeros((4, 4), dtype=np.float64)
    P[0, 0] = 2.0 * intr.fx / W
    P[0, 2] = 2.0 * intr.cx / W - 1.0
    P[1, 1] = 2.0 * intr.fy / H
    P[1, 2] = 2.0 * intr.cy / H - 1.0
    P[2, 2] = (zfar + znear) / (zfar - znear)
    P[2, 3] = -2.0 * zfar * znear / (zfar - znear)
    P[3, 2] = 1.0
    return P.astype(np.float32)


#: Live renderers per EGL display. EGL displays are shared process-wide, so ``eglTerminate`` (which pyrender's
#: ``delete_context`` calls) would kill every other renderer's context: we terminate only with the last one.
_LIVE_CONTEXTS: dict[int, int] = {}


def _display_key(platform) -> int:
    return int(ctypes.cast(platform._egl_display, ctypes.c_void_p).value or 0)


class EGLRenderer:
    """Renders a :class:`RenderMesh` from any pinhole camera, offscreen, exactly.

    Args:
        device: index of the EGL device to use (NVIDIA GPUs enumerate as devices); None = pyrender's default
            (the ``EGL_DEVICE_ID`` environment variable, else the first device, else the default display).
        znear, zfar: clipping planes in metres; geometry outside them is not seen.

    Use as a context manager or call :meth:`close`. One renderer holds one GL context; keep one per process.
    """

    name = "pyrender-egl"

    def __init__(self, device: int | None = None, znear: float = 0.01, zfar: float = 100.0):
        set_egl_platform()
        _preload_triton()
        from pyrender.platforms import egl

        if device is None and os.environ.get("EGL_DEVICE_ID"):
            device = int(os.environ["EGL_DEVICE_ID"])
        egl_device = egl.get_device_by_index(device) if device is not None else None
        self._platform = egl.EGLPlatform(1, 1, device=egl_device)
        self._platform.init_context()
        self._platform.make_current()
        key = _display_key(self._platform)
        _LIVE_CONTEXTS[key] = _LIVE_CONTEXTS.get(key, 0) + 1
        from OpenGL import GL as gl
        from OpenGL.GL import shaders

        self._gl = gl
        self.znear, self.zfar = znear, zfar
        self._program = shaders.compileProgram(
            shaders.compileShader(_VERTEX_SHADER, gl.GL_VERTEX_SHADER),
            shaders.compileShader(_FRAGMENT_SHADER, gl.GL_FRAGMENT_SHADER),
        )
        self._u_w2c = gl.glGetUniformLocation(self._program, "world_to_camera")
        self._u_proj = gl.glGetUniformLocation(self._program, "projection")
        self._fbo = None
        self._fbo_size: tuple[int, int] | None = None
        self._renderbuffers = None
        self._vao = None
        self._buffers = None
        self._mesh: RenderMesh | None = None
        self.gl_renderer = gl.glGetString(gl.GL_RENDERER).decode()
        self.gl_version = gl.glGetString(gl.GL_VERSION).decode()

    # -- resources -------------------------------------------------------------------------------------
    def set_mesh(self, mesh: RenderMesh) -> None:
        """Upload a mesh (replaces the previous one)."""
        gl = self._gl
        self._platform.make_current()
        self._free_mesh()
        self._vao = gl.glGenVertexArrays(1)
        gl.glBindVertexArray(self._vao)
        self._buffers = gl.glGenBuffers(3)
        colors = np.ascontiguousarray(mesh.colors, dtype=np.float32) / 255.0
        for loc, arr in ((0, np.ascontiguousarray(mesh.vertices, dtype=np.float32)), (1, colors)):
            gl.glBindBuffer(gl.GL_ARRAY_BUFFER, self._buffers[loc])
            gl.glBufferData(gl.GL_ARRAY_BUFFER, arr.nbytes, arr, gl.GL_STATIC_DRAW)
            gl.glEnableVertexAttribArray(loc)
            gl.glVertexAttribPointer(loc, 3, gl.GL_FLOAT, False, 0, ctypes.c_void_p(0))
        tris = np.ascontiguousarray(mesh.triangles, dtype=np.uint32)
        gl.glBindBuffer(gl.GL_ELEMENT_ARRAY_BUFFER, self._buffers[2])
        gl.glBufferData(gl.GL_ELEMENT_ARRAY_BUFFER, tris.nbytes, tris, gl.GL_STATIC_DRAW)
        gl.glBindVertexArray(0)
        self._mesh = mesh
        # instance id per "triangle index + 1"; index 0 = nothing hit
        self._instance_lut = np.concatenate([[0], mesh.tri_instance.astype(np.uint32)])

    def _ensure_framebuffer(self, width: int, height: int) -> None:
        if self._fbo_size == (width, height):
            return
        gl = self._gl
        self._free_framebuffer()
        self._fbo = gl.glGenFramebuffers(1)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self._fbo)
        self._renderbuffers = gl.glGenRenderbuffers(4)
        formats = (gl.GL_RGBA8, gl.GL_R32UI, gl.GL_R32F)
        for i, fmt in enumerate(formats):
            gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, self._renderbuffers[i])
            gl.glRenderbufferStorage(gl.GL_RENDERBUFFER, fmt, width, height)
            gl.glFramebufferRenderbuffer(gl.GL_FRAMEBUFFER, gl.GL_COLOR_ATTACHMENT0 + i, gl.GL_RENDERBUFFER, self._renderbuffers[i])
        gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, self._renderbuffers[3])
        gl.glRenderbufferStorage(gl.GL_RENDERBUFFER, gl.GL_DEPTH_COMPONENT32F, width, height)
        gl.glFramebufferRenderbuffer(gl.GL_FRAMEBUFFER, gl.GL_DEPTH_ATTACHMENT, gl.GL_RENDERBUFFER, self._renderbuffers[3])
        status = gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER)
        if status != gl.GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"EGL renderer: framebuffer incomplete (status 0x{int(status):x}) on {self.gl_renderer}")
        gl.glDrawBuffers(3, [gl.GL_COLOR_ATTACHMENT0, gl.GL_COLOR_ATTACHMENT1, gl.GL_COLOR_ATTACHMENT2])
        self._fbo_size = (width, height)

    # -- rendering -------------------------------------------------------------------------------------
    def render(self, intr: Intrinsics, c2w_opencv: np.ndarray) -> RenderedView:
        """Render the current mesh from a camera (OpenCV camera-to-world, Replica world)."""
        if self._mesh is None:
            raise RuntimeError("EGLRenderer.render: call set_mesh first")
        gl = self._gl
        self._platform.make_current()
        W, H = intr.width, intr.height
        self._ensure_framebuffer(W, H)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self._fbo)
        gl.glViewport(0, 0, W, H)
        gl.glDisable(gl.GL_CULL_FACE)
        gl.glDisable(gl.GL_BLEND)
        gl.glDisable(gl.GL_MULTISAMPLE)
        gl.glEnable(gl.GL_DEPTH_TEST)
        gl.glDepthFunc(gl.GL_LESS)
        gl.glClearBufferfv(gl.GL_COLOR, 0, np.zeros(4, np.float32))
        gl.glClearBufferuiv(gl.GL_COLOR, 1, np.zeros(4, np.uint32))
        gl.glClearBufferfv(gl.GL_COLOR, 2, np.zeros(4, np.float32))
        gl.glClearBufferfv(gl.GL_DEPTH, 0, np.ones(1, np.float32))
        gl.glUseProgram(self._program)
        w2c = invert_rigid(c2w_opencv).astype(np.float32)
        gl.glUniformMatrix4fv(self._u_w2c, 1, gl.GL_TRUE, w2c)
        gl.glUniformMatrix4fv(self._u_proj, 1, gl.GL_TRUE, opencv_projection(intr, self.znear, self.zfar))
        gl.glBindVertexArray(self._vao)
        gl.glDrawElements(gl.GL_TRIANGLES, self._mesh.triangles.size, gl.GL_UNSIGNED_INT, ctypes.c_void_p(0))
        gl.glBindVertexArray(0)
        gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)
        gl.glReadBuffer(gl.GL_COLOR_ATTACHMENT0)
        rgba = np.frombuffer(gl.glReadPixels(0, 0, W, H, gl.GL_RGBA, gl.GL_UNSIGNED_BYTE), np.uint8).reshape(H, W, 4)
        gl.glReadBuffer(gl.GL_COLOR_ATTACHMENT1)
        tri1 = np.frombuffer(gl.glReadPixels(0, 0, W, H, gl.GL_RED_INTEGER, gl.GL_UNSIGNED_INT), np.uint32).reshape(H, W)
        gl.glReadBuffer(gl.GL_COLOR_ATTACHMENT2)
        depth = np.frombuffer(gl.glReadPixels(0, 0, W, H, gl.GL_RED, gl.GL_FLOAT), np.float32).reshape(H, W)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
        return RenderedView(
            rgb=np.ascontiguousarray(rgba[..., :3]),
            instance=self._instance_lut[tri1],
            depth=depth.copy(),
            triangle=tri1.astype(np.int64) - 1,
        )

    # -- cleanup ---------------------------------------------------------------------------------------
    def _free_mesh(self) -> None:
        gl = self._gl
        if self._buffers is not None:
            gl.glDeleteBuffers(3, self._buffers)
            gl.glDeleteVertexArrays(1, [self._vao])
        self._buffers = self._vao = self._mesh = None

    def _free_framebuffer(self) -> None:
        gl = self._gl
        if self._fbo is not None:
            gl.glDeleteRenderbuffers(4, self._renderbuffers)
            gl.glDeleteFramebuffers(1, [self._fbo])
        self._fbo = self._renderbuffers = self._fbo_size = None

    def close(self) -> None:
        if getattr(self, "_platform", None) is None:
            return
        self._platform.make_current()
        self._free_mesh()
        self._free_framebuffer()
        from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglDestroyContext, eglMakeCurrent, eglTerminate

        display = self._platform._egl_display
        key = _display_key(self._platform)
        eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
        eglDestroyContext(display, self._platform._egl_context)
        _LIVE_CONTEXTS[key] -= 1
        if _LIVE_CONTEXTS[key] == 0:
            del _LIVE_CONTEXTS[key]
            eglTerminate(display)
        self._platform = None

    def __enter__(self) -> "EGLRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
