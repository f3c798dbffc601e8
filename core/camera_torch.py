"""The pinhole camera on torch tensors: the maths of :mod:`viewseg.core.camera` (and one rotation of
:mod:`viewseg.core.rotations`) batched, differentiable, on any device and dtype.

Conventions are those of :mod:`viewseg.core.camera`: ``c2w_opencv`` camera-to-world (x right, y down, z forward),
pixel (row i, column j) centred at (u, v) = (j + 0.5, i + 0.5), planar z-depth. Calibration matrices ``K`` are
(..., 3, 3) tensors at the resolution of the pixel coordinates they are used with. Leading dimensions broadcast
as in ``torch.matmul``; shapes are written with the letters of :mod:`viewseg.model` (B batch, V views, N points,
R rays).
"""

from __future__ import annotations

import math

import torch


def pixel_grid(height: int, width: int, device: torch.device | str | None = None,
               dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(H * W, 2) pixel-centre coordinates (u, v) = (j + 0.5, i + 0.5), row-major (row i, column j)."""
    v, u = torch.meshgrid(
        torch.arange(height, device=device, dtype=dtype) + 0.5,
        torch.arange(width, device=device, dtype=dtype) + 0.5,
        indexing="ij",
    )
    return torch.stack([u, v], dim=-1).reshape(-1, 2)


def rays_for_pixels(K: torch.Tensor, c2w_opencv: torch.Tensor, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Rays through pixel coordinates of a batch of cameras.

    Args:
        K: (B, 3, 3) intrinsics at the resolution of ``uv``.
        c2w_opencv: (B, 4, 4) camera-to-world.
        uv: (B, R, 2) pixel coordinates, pixel-corner convention (pixel centres at +0.5).
    Returns:
        origins: (B, R, 3) the camera centres.
        dirs: (B, R, 3) ``R_c2w @ K^-1 [u, v, 1]``, whose camera-frame z component is 1 (ray parameter t is planar
        depth), as :func:`viewseg.core.camera.pixel_rays`.
    """
    uv1 = torch.cat([uv, torch.ones_like(uv[..., :1])], dim=-1)  # (B, R, 3)
    d_cam = uv1 @ torch.linalg.inv(K).transpose(-1, -2)  # (B, R, 3), z = 1 for K[2] = (0, 0, 1)
    dirs = d_cam @ c2w_opencv[:, :3, :3].transpose(-1, -2)  # (B, R, 3) world
    origins = c2w_opencv[:, None, :3, 3].expand_as(dirs)  # (B, R, 3)
    return origins, dirs


def world_to_camera(points: torch.Tensor, c2w_opencv: torch.Tensor) -> torch.Tensor:
    """World points -> camera frame, ``R^T (p - c)``.

    Args:
        points: (..., N, 3) world points, metres.
        c2w_opencv: (..., 4, 4) rigid camera-to-world, leading dimensions broadcast against the points'
            (e.g. (B, 1, N, 3) points and (B, V, 4, 4) cameras -> (B, V, N, 3)).
    Returns:
        (..., N, 3) points in the cameras' OpenCV frames.
    """
    return (points - c2w_opencv[..., None, :3, 3]) @ c2w_opencv[..., :3, :3]


def camera_to_world(points_cam: torch.Tensor, c2w_opencv: torch.Tensor) -> torch.Tensor:
    """Camera-frame points (..., N, 3) -> world, ``R p + c`` (inverse of :func:`world_to_camera`)."""
    return points_cam @ c2w_opencv[..., :3, :3].transpose(-1, -2) + c2w_opencv[..., None, :3, 3]


def rotate_to_camera(dirs: torch.Tensor, c2w_opencv: torch.Tensor) -> torch.Tensor:
    """World directions (..., N, 3) -> the cameras' frames (rotation only, ``R^T d``); broadcast as
    :func:`world_to_camera`."""
    return dirs @ c2w_opencv[..., :3, :3]


def camera_to_pixels(points_cam: torch.Tensor, K: torch.Tensor, min_depth: float = 1e-6
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """Project camera-frame points: ``uv = (K [x / z, y / z, 1])[:2]``.

    Args:
        points_cam: (..., N, 3) camera-frame points; K: (..., 3, 3) at the image's resolution.
        min_depth: points at planar depth <= this are "behind" the camera.
    Returns:
        uv: (..., N, 2) pixel coordinates (pixel-corner convention); meaningless where not in front.
        in_front: (..., N) bool, z > min_depth.
    """
    z = points_cam[..., 2]  # (..., N)
    in_front = z > min_depth
    safe_z = torch.where(in_front, z, torch.ones_like(z))
    xy1 = points_cam / safe_z[..., None]  # (..., N, 3), z = 1 where in front
    uv = (xy1 @ K.transpose(-1, -2))[..., :2]  # (..., N, 2)
    return uv, in_front


def project_points(points: torch.Tensor, K: torch.Tensor, c2w_opencv: torch.Tensor
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """World points (..., N, 3) -> pixel coordinates (..., N, 2) and planar depth (..., N) in the cameras
    ((..., 3, 3) K, (..., 4, 4) c2w_opencv); uv is meaningless where z <= 0."""
    p = world_to_camera(points, c2w_opencv)  # (..., N, 3)
    uv, _ = camera_to_pixels(p, K)
    return uv, p[..., 2]


def unproject(uv: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, c2w_opencv: torch.Tensor) -> torch.Tensor:
    """Pixel coordinates (..., N, 2) at planar depths (..., N) -> world points (..., N, 3) (inverse of
    :func:`project_points`); K (..., 3, 3), c2w_opencv (..., 4, 4)."""
    uv1 = torch.cat([uv, torch.ones_like(uv[..., :1])], dim=-1)  # (..., N, 3)
    p_cam = (uv1 @ torch.linalg.inv(K).transpose(-1, -2)) * depth[..., None]  # (..., N, 3), z = depth
    return camera_to_world(p_cam, c2w_opencv)


def xyz_rotation(angles_deg: torch.Tensor) -> torch.Tensor:
    """(..., 3) intrinsic XYZ angles in degrees -> (..., 3, 3) ``Rx(ax) @ Ry(ay) @ Rz(az)`` (as
    :func:`viewseg.core.rotations.xyz_rotation`), differentiable."""
    a = angles_deg * (math.pi / 180.0)
    c, s = torch.cos(a), torch.sin(a)  # (..., 3)
    one, zero = torch.ones_like(a[..., 0]), torch.zeros_like(a[..., 0])

    def mat(rows):
        return torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)  # (..., 3, 3)

    rx = mat([[one, zero, zero], [zero, c[..., 0], -s[..., 0]], [zero, s[..., 0], c[..., 0]]])
    ry = mat([[c[..., 1], zero, s[..., 1]], [zero, one, zero], [-s[..., 1], zero, c[..., 1]]])
    rz = mat([[c[..., 2], -s[..., 2], zero], [s[..., 2], c[..., 2], zero], [zero, zero, one]])
    return rx @ ry @ rz
