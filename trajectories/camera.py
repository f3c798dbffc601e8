"""Cameras: intrinsics, the stored pose convention, and the only conversions between conventions.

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
pixels              u right, v down, origin at the top-left *corner* of the image: the centre of
                    pixel (row i, column j) is (u, v) = (j + 0.5, i + 0.5). ``cx = width / 2`` puts
                    the principal point at the image centre.
==================  =========================================================================

Projection: a camera-frame point (X, Y, Z) with Z > 0 lands at u = fx X / Z + cx, v = fy Y / Z + cy.
Depth everywhere in viewseg is planar z-depth Z in metres (distance to the image plane, not ray length).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Right-multiplying a camera-to-world matrix by this flips camera y and z: OpenCV <-> OpenGL axes.
_FLIP_YZ = np.diag([1.0, -1.0, -1.0, 1.0])

#: Replica (Z-up) world -> habitat-sim (Y-up) world: (x, y, z) -> (x, z, -y).
REPLICA_TO_HABITAT_WORLD = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's image size (pixels) and intrinsics (pixels), conventions in the module docstring."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_hfov(cls, width: int = 1024, height: int = 768, hfov_deg: float = 60.0) -> "Intrinsics":
        """Square pixels, principal point at the image centre, the given horizontal field of view.

        The default is Hypersim's and the paper's camera: 1024x768, hfov 60 deg, fx = fy = 886.81.
        """
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"horizontal field of view must be in (0, 180) degrees, got {hfov_deg}")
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


def project_points(points_world: np.ndarray, intr: Intrinsics, c2w_opencv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into a camera.

    Args:
        points_world: (..., 3) metres, Replica world.
    Returns:
        uv: (..., 2) pixel coordinates (pixel-corner convention of the module docstring).
        z: (...,) planar depth in metres; <= 0 for points behind the camera (their uv is meaningless).
    """
    w2c = invert_rigid(c2w_opencv)
    p = np.asarray(points_world, dtype=np.float64) @ w2c[:3, :3].T + w2c[:3, 3]  # (..., 3) camera frame
    z = p[..., 2]
    safe = np.where(np.abs(z) < 1e-12, 1e-12, z)
    uv = np.stack([intr.fx * p[..., 0] / safe + intr.cx, intr.fy * p[..., 1] / safe + intr.cy], axis=-1)
    return uv, z


def pixel_rays(intr: Intrinsics, c2w_opencv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays through the centre of every pixel.

    Returns:
        origins: (3,) camera centre in the world.
        dirs: (H, W, 3) world directions scaled so that their camera-frame z component is 1: the point at
            parameter t along a ray has planar depth t (``origin + t * dir``).
    """
    u = np.arange(intr.width) + 0.5
    v = np.arange(intr.height) + 0.5
    uu, vv = np.meshgrid(u, v)  # (H, W)
    d_cam = np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu)], axis=-1)  # (H, W, 3)
    c2w = np.asarray(c2w_opencv, dtype=np.float64)
    return c2w[:3, 3].copy(), d_cam @ c2w[:3, :3].T


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of the relative rotation ``R_a^T R_b`` in degrees (0..180)."""
    R = np.asarray(R_a)[:3, :3].T @ np.asarray(R_b)[:3, :3]
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    return math.degrees(math.acos(c))
