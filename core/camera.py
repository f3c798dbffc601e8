"""The pinhole camera (numpy): intrinsics, the stored pose convention, the only conversions between conventions,
projection, unprojection, the pixel grid and pixel rays. :mod:`viewseg.core.camera_torch` does the same on tensors.

Coordinate spaces (each matrix is named by its convention):

==================  =========================================================================
world (Replica)     Z-up (gravity -Z), metres. Every stored pose lives in this world.
camera (OpenCV)     x right, y down, z forward. **The stored convention**: ``c2w_opencv`` is a
                    4x4 camera-to-world matrix whose columns 0..2 are the camera's x, y, z axes in
                    world coordinates and column 3 its centre.
camera (OpenGL)     x right, y up, z backward (looks along -z). pyrender and nerfstudio's
                    ``transforms.json`` use ``c2w_gl``. Convert with :func:`c2w_opencv_to_gl`.
world (habitat)     habitat-sim's Y-up world: habitat rotates Replica's Z-up meshes at load time,
                    (x, y, z)_replica -> (x, z, -y)_habitat; its cameras use OpenGL axes.
                    Convert with :func:`c2w_opencv_to_habitat`.
camera (PyTorch3D)  x left, y up, z forward; a pose is a world-to-view ``R`` (3, 3), ``T`` (3,) acting on
                    ROW vectors, ``X_view = X_world @ R + T`` (R is the transpose of the column-vector
                    rotation). The official ViewSeg release stores these. Convert with
                    :func:`pytorch3d_to_c2w_opencv`.
NDC (PyTorch3D)     x left, y up; the shorter image side spans [-1, 1] (the longer one [-W/H, W/H] or
                    [-H/W, H/W]), the image edges (not the outer pixel centres) at the ends. A focal length
                    or principal point "in NDC units" lives here. Convert with :func:`intrinsics_from_ndc`.
pixels              u right, v down, origin at the top-left *corner* of the image: the centre of
                    pixel (row i, column j) is (u, v) = (j + 0.5, i + 0.5). ``cx = width / 2`` puts
                    the principal point at the image centre.
==================  =========================================================================

Projection: a camera-frame point (X, Y, Z) with Z > 0 lands at u = fx X / Z + cx, v = fy Y / Z + cy.
Depth everywhere in viewseg is planar z-depth Z in metres (distance to the image plane, not ray length); 0 in a
depth image means "nothing hit". Unprojection inverts projection at a given planar depth.

Hypersim stores the ray length from the camera centre ("distance") instead of planar depth; convert with
:func:`ray_distance_to_planar_depth`.

Projection and unprojection take an :class:`Intrinsics` or a (3, 3) calibration matrix ``K`` (upper
triangular, ``K[0, 1]`` a skew, usually 0); :func:`pixel_rays` needs an :class:`Intrinsics` (the image size).
``c2w_opencv`` is (4, 4), or (..., 4, 4) where said.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

#: Right-multiplying a camera-to-world matrix by this flips camera y and z: OpenCV <-> OpenGL axes.
_FLIP_YZ = np.diag([1.0, -1.0, -1.0, 1.0])

#: Replica (Z-up) world -> habitat-sim (Y-up) world: (x, y, z) -> (x, z, -y).
REPLICA_TO_HABITAT_WORLD = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def _image_size(name: str, value) -> int:
    """``value`` as an int; ValueError naming ``name`` unless it is a positive integer."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
        raise ValueError(f"{name} must be a positive integer (pixels), got {value!r}")
    return int(value)


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's image size (pixels) and intrinsics (pixels), conventions in the module docstring.

    Checked on construction (ValueError naming the field and the value): ``width`` and ``height`` positive
    integers, ``fx`` and ``fy`` finite and > 0, the principal point inside the image (``0 <= cx <= width``,
    ``0 <= cy <= height``, finite). Values are stored as Python ``int`` / ``float``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        for name in ("width", "height"):
            object.__setattr__(self, name, _image_size(name, getattr(self, name)))
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name} must be a number (pixels), got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite focal length > 0 (pixels), got {value!r}")
        for name, size in (("cx", "width"), ("cy", "height")):
            value, limit = getattr(self, name), getattr(self, size)
            if not (math.isfinite(value) and 0.0 <= value <= limit):
                raise ValueError(f"{name} must be inside the image, 0 <= {name} <= {size} ({limit}), got {value!r}")

    @classmethod
    def from_hfov(cls, width: int = 1024, height: int = 768, hfov_deg: float = 60.0) -> "Intrinsics":
        """Square pixels, principal point at the image centre, the given horizontal field of view.

        The default is Hypersim's and the paper's camera: 1024x768, hfov 60 deg, fx = fy = 886.81.
        """
        width, height = _image_size("width", width), _image_size("height", height)
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"hfov_deg (the horizontal field of view) must be in (0, 180) degrees, got {hfov_deg!r}")
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, width / 2.0, height / 2.0)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 calibration matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    def resized(self, width: int, height: int) -> "Intrinsics":
        """The same camera seen through an image resized to ``width`` x ``height`` (pixel-corner convention)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy)

    def to_dict(self) -> dict:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy}

    @classmethod
    def from_dict(cls, d: dict) -> "Intrinsics":
        return cls(int(d["width"]), int(d["height"]), float(d["fx"]), float(d["fy"]), float(d["cx"]), float(d["cy"]))


#: The default camera of every command: 1024x768, hfov 60 deg (fx = fy = 886.81).
DEFAULT_INTRINSICS = Intrinsics.from_hfov(1024, 768, 60.0)


def c2w_opencv_to_gl(c2w_opencv: np.ndarray) -> np.ndarray:
    """(..., 4, 4) camera-to-world, OpenCV camera axes -> OpenGL camera axes (same world, same centre)."""
    return np.asarray(c2w_opencv, dtype=np.float64) @ _FLIP_YZ


def c2w_gl_to_opencv(c2w_gl: np.ndarray) -> np.ndarray:
    """(..., 4, 4) camera-to-world, OpenGL camera axes -> OpenCV camera axes (the inverse of c2w_opencv_to_gl)."""
    return np.asarray(c2w_gl, dtype=np.float64) @ _FLIP_YZ


def c2w_opencv_to_habitat(c2w_opencv: np.ndarray) -> np.ndarray:
    """(..., 4, 4) Replica-world OpenCV camera-to-world -> habitat-sim's Y-up world with OpenGL camera axes."""
    return REPLICA_TO_HABITAT_WORLD @ c2w_opencv_to_gl(c2w_opencv)


def c2w_habitat_to_opencv(c2w_habitat: np.ndarray) -> np.ndarray:
    """Inverse of :func:`c2w_opencv_to_habitat`."""
    return c2w_gl_to_opencv(REPLICA_TO_HABITAT_WORLD.T @ np.asarray(c2w_habitat, dtype=np.float64))


#: PyTorch3D view axes (x left, y up, z forward) <-> OpenCV camera axes (x right, y down, z forward).
_FLIP_XY3 = np.diag([-1.0, -1.0, 1.0])


def pytorch3d_to_c2w_opencv(R, T) -> np.ndarray:
    """A PyTorch3D camera pose (world-to-view, row vectors, view axes x left, y up) -> ``c2w_opencv``.

    PyTorch3D maps a world point to its view frame as ``X_view = X_world @ R + T``, i.e. with column vectors
    ``x_view = R^T x_world + T``; OpenCV's camera frame is ``x_cv = F x_view`` with ``F = diag(-1, -1, 1)``. So
    ``w2c_opencv = [F R^T | F T]`` and its inverse is

        ``c2w_opencv[:3, :3] = R F``  (the columns of R with x and y negated),  ``c2w_opencv[:3, 3] = -R T``.

    Args:
        R: (..., 3, 3) rotation in PyTorch3D's row-vector convention (numpy array, tensor or nested lists).
        T: (..., 3) translation of the world-to-view transform (world units).
    Returns:
        (..., 4, 4) float64 c2w_opencv. Inverse: :func:`c2w_opencv_to_pytorch3d`.
    """
    R = np.asarray(R, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    if R.shape[-2:] != (3, 3) or T.shape[-1:] != (3,) or R.shape[:-2] != T.shape[:-1]:
        raise ValueError(f"need R (..., 3, 3) and T (..., 3) with the same leading shape, got {R.shape} and {T.shape}")
    c2w = np.zeros(R.shape[:-2] + (4, 4))
    c2w[..., :3, :3] = R @ _FLIP_XY3
    c2w[..., :3, 3] = -(R @ T[..., None])[..., 0]
    c2w[..., 3, 3] = 1.0
    return c2w


def c2w_opencv_to_pytorch3d(c2w_opencv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pytorch3d_to_c2w_opencv`: (..., 4, 4) c2w_opencv -> PyTorch3D ``R`` (..., 3, 3), ``T`` (..., 3)
    (float64): ``R = c2w[:3, :3] F``, ``T = -R^T c2w[:3, 3]``."""
    c2w = np.asarray(c2w_opencv, dtype=np.float64)
    R = c2w[..., :3, :3] @ _FLIP_XY3
    T = -(np.swapaxes(R, -1, -2) @ c2w[..., :3, 3:])[..., 0]
    return R, T


def _ndc_pair(name: str, value, default: float | None = None) -> tuple[float, float]:
    """A scalar or a 2-vector (any array-like with 1 or 2 numbers) as (x, y) floats; ValueError naming ``name``."""
    if value is None:
        return default, default
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.size not in (1, 2) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be one finite number or two (x, y), got {np.asarray(value).tolist()!r}")
    return (float(a[0]), float(a[-1]))


def intrinsics_from_ndc(focal_length, width: int, height: int, principal_point=None) -> Intrinsics:
    """A PyTorch3D ``PerspectiveCameras`` calibration in NDC units (``in_ndc=True``) -> pixel :class:`Intrinsics`.

    With ``s = min(width, height) / 2`` pixels per NDC unit and NDC x left, y up (module docstring), a view-frame
    point lands at ``x_ndc = f_x X / Z + p_x`` and at the pixel ``u = width / 2 - s x_ndc`` (``v`` likewise), so

        ``fx = s f_x``, ``fy = s f_y``, ``cx = width / 2 - s p_x``, ``cy = height / 2 - s p_y``.

    Args:
        focal_length: one number (f_x = f_y) or two (f_x, f_y), NDC units (e.g. a (1,), (2,) or (1, 2) tensor).
        width, height: image size in pixels.
        principal_point: None (the image centre, PyTorch3D's default) or one / two numbers, NDC units.
    Inverse: :func:`intrinsics_to_ndc`.
    """
    fx, fy = _ndc_pair("focal_length", focal_length)
    px, py = _ndc_pair("principal_point", principal_point, 0.0)
    s = min(_image_size("width", width), _image_size("height", height)) / 2.0
    return Intrinsics(width, height, s * fx, s * fy, width / 2.0 - s * px, height / 2.0 - s * py)


def intrinsics_to_ndc(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`intrinsics_from_ndc`: (2,) focal length and (2,) principal point in NDC units (float64)."""
    s = min(intr.width, intr.height) / 2.0
    return (np.array([intr.fx / s, intr.fy / s]),
            np.array([(intr.width / 2.0 - intr.cx) / s, (intr.height / 2.0 - intr.cy) / s]))


def ray_distance_to_planar_depth(distance: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W) distance along each pixel-centre ray from the camera centre -> (H, W) float32 planar z-depth.

    The camera-frame ray of pixel centre (u, v) is ``d = ((u - cx) / fx, (v - cy) / fy, 1)``; a point at
    distance r along it has planar depth ``z = r / |d|`` (the same as ``r f / |(u - cx, v - cy, f)|`` when
    fx = fy = f). Non-finite or non-positive distances (no hit) become 0.
    """
    r = np.asarray(distance, dtype=np.float64)
    if r.shape != (intr.height, intr.width):
        raise ValueError(f"distance image is {r.shape}, intrinsics say {(intr.height, intr.width)}")
    u, v = pixel_centers(intr.width, intr.height)  # (H, W)
    norm = np.sqrt(((u - intr.cx) / intr.fx) ** 2 + ((v - intr.cy) / intr.fy) ** 2 + 1.0)  # (H, W)
    valid = np.isfinite(r) & (r > 0)
    return np.where(valid, np.where(valid, r, 0.0) / norm, 0.0).astype(np.float32)


def invert_rigid(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) inverse of a rigid transform (rotation + translation), e.g. ``w2c = invert_rigid(c2w)``."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    t = T[..., :3, 3:]
    out = np.zeros_like(T)
    out[..., :3, :3] = np.swapaxes(R, -1, -2)
    out[..., :3, 3:] = -np.swapaxes(R, -1, -2) @ t
    out[..., 3, 3] = 1.0
    return out


def look_at_opencv(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) c2w_opencv of a camera at ``eye`` looking at ``target``, image "up" towards world ``up``.

    Camera z (forward) points at the target, x (right) = forward x up, y (down) = z x x.
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(z)
    if n < 1e-12:
        raise ValueError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to 'up'")
    x /= nx
    y = np.cross(z, x)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = x, y, z, eye
    return c2w


def calibration(intr: Intrinsics | np.ndarray) -> np.ndarray:
    """(3, 3) float64 calibration matrix of an :class:`Intrinsics`, or the given ``K`` checked and as float64."""
    if isinstance(intr, Intrinsics):
        return intr.K
    K = np.asarray(intr, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"a calibration matrix K must be (3, 3), got shape {K.shape}")
    return K


def pixel_centers(width: int, height: int, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates of every ``stride``-th row and column, starting at row and column ``stride // 2``.

    Returns:
        u, v: (h, w) float64 with u = j + 0.5, v = i + 0.5 at pixel (row i, column j), row-major; the pixels are
        those of ``image[stride // 2::stride, stride // 2::stride]`` (stride 1: the whole (H, W) image).
    """
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    rows = np.arange(stride // 2, height, stride)
    cols = np.arange(stride // 2, width, stride)
    v, u = np.meshgrid(rows + 0.5, cols + 0.5, indexing="ij")  # (h, w)
    return u, v


def world_to_camera(points_world: np.ndarray, c2w_opencv: np.ndarray) -> np.ndarray:
    """World points -> camera frame, ``R^T (p - c)`` for ``c2w_opencv = [[R, c], [0, 1]]`` (rigid).

    Args:
        points_world: (..., 3) metres for one (4, 4) camera; for (..., 4, 4) cameras, (..., N, 3) points
            broadcast against the cameras' leading dimensions ((N, 3) points, (S, 4, 4) cameras -> (S, N, 3)).
    Returns:
        float64 camera-frame points (OpenCV axes), the broadcast shape.
    """
    p = np.asarray(points_world, dtype=np.float64)
    c2w = np.asarray(c2w_opencv, dtype=np.float64)
    if c2w.ndim == 2:
        return (p - c2w[:3, 3]) @ c2w[:3, :3]
    return (p - c2w[..., None, :3, 3]) @ c2w[..., :3, :3]


def camera_to_world(points_cam: np.ndarray, c2w_opencv: np.ndarray) -> np.ndarray:
    """Camera-frame points -> world, ``R p + c`` (inverse of :func:`world_to_camera`, same shapes)."""
    p = np.asarray(points_cam, dtype=np.float64)
    c2w = np.asarray(c2w_opencv, dtype=np.float64)
    if c2w.ndim == 2:
        return p @ c2w[:3, :3].T + c2w[:3, 3]
    return p @ np.swapaxes(c2w[..., :3, :3], -1, -2) + c2w[..., None, :3, 3]


def camera_to_pixels(points_cam: np.ndarray, intr: Intrinsics | np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points -> (..., 2) float64 pixel coordinates (u, v) (pixel-corner convention).

    ``u = fx x / z + s y / z + cx``, ``v = fy y / z + cy`` (s = K[0, 1], the skew); meaningless for z <= 0.
    """
    K = calibration(intr)
    p = np.asarray(points_cam, dtype=np.float64)
    z = p[..., 2]
    safe = np.where(np.abs(z) < 1e-12, 1e-12, z)  # no 0/0 at the camera centre
    u = K[0, 0] * p[..., 0] / safe + K[0, 1] * p[..., 1] / safe + K[0, 2]
    v = K[1, 1] * p[..., 1] / safe + K[1, 2]
    return np.stack([u, v], axis=-1)


def project_points(
    points_world: np.ndarray, intr: Intrinsics | np.ndarray, c2w_opencv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into a camera (or a stack of cameras sharing ``intr``).

    Args:
        points_world: (..., 3) metres, Replica world; shapes as :func:`world_to_camera` for (..., 4, 4) cameras.
    Returns:
        uv: (..., 2) pixel coordinates (pixel-corner convention of the module docstring).
        z: (...,) planar depth in metres; <= 0 for points behind the camera (their uv is meaningless).
    """
    p = world_to_camera(points_world, c2w_opencv)  # (..., 3) camera frame
    return camera_to_pixels(p, intr), p[..., 2]


def unproject(uv: np.ndarray, depth: np.ndarray, intr: Intrinsics | np.ndarray, c2w_opencv: np.ndarray) -> np.ndarray:
    """Pixel coordinates at planar depths -> world points (the inverse of :func:`project_points`).

    Args:
        uv: (..., 2) pixel coordinates (pixel-corner convention); depth: (...,) planar metres (broadcast).
        c2w_opencv: (4, 4).
    Returns:
        (..., 3) float64 world points.
    """
    K = calibration(intr)
    uv = np.asarray(uv, dtype=np.float64)
    z = np.asarray(depth, dtype=np.float64)
    y = (uv[..., 1] - K[1, 2]) / K[1, 1]  # normalised image coordinates (camera frame at z = 1)
    x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    x, y, z = np.broadcast_arrays(x * z, y * z, z)
    return camera_to_world(np.stack([x, y, z], axis=-1), c2w_opencv)


def unproject_depth(
    depth: np.ndarray, intr: Intrinsics | np.ndarray, c2w_opencv: np.ndarray, stride: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """World points of the valid pixels of a planar depth image.

    Args:
        depth: (H, W) planar depth, metres; a pixel is valid when its depth is finite and > 0 (0 = nothing hit).
        intr: the camera of the image (an :class:`Intrinsics` must have the image's size).
        c2w_opencv: (4, 4).
        stride: use the pixel lattice of :func:`pixel_centers` (every ``stride``-th row and column).
    Returns:
        points: (P, 3) float64 world points of the valid lattice pixels, row-major.
        valid: (h, w) bool, which lattice pixels they are (``image[stride // 2::stride, stride // 2::stride]``).
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be an (H, W) image, got shape {depth.shape}")
    H, W = depth.shape
    if isinstance(intr, Intrinsics) and (intr.height, intr.width) != (H, W):
        raise ValueError(f"depth is {depth.shape}, intrinsics say {(intr.height, intr.width)}")
    u, v = pixel_centers(W, H, stride)  # (h, w)
    z = depth[stride // 2 :: stride, stride // 2 :: stride].astype(np.float64)  # (h, w)
    valid = np.isfinite(z) & (z > 0)
    return unproject(np.stack([u[valid], v[valid]], axis=-1), z[valid], intr, c2w_opencv), valid


def pixel_rays(intr: Intrinsics, c2w_opencv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays through the centre of every pixel.

    Args:
        c2w_opencv: (4, 4), or (..., 4, 4) for several cameras.
    Returns:
        origins: (..., 3) camera centres in the world.
        dirs: (..., H, W, 3) world directions scaled so that their camera-frame z component is 1: the point at
            parameter t along a ray has planar depth t (``origin + t * dir``).
    """
    u, v = pixel_centers(intr.width, intr.height)  # (H, W)
    d_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)  # (H, W, 3)
    c2w = np.asarray(c2w_opencv, dtype=np.float64)
    rot_t = np.swapaxes(c2w[..., :3, :3], -1, -2)[..., None, :, :]  # (..., 1, 3, 3): R^T, broadcast over rows
    return c2w[..., :3, 3].copy(), d_cam @ rot_t
