"""Rotation conversions (numpy), through :class:`scipy.spatial.transform.Rotation`.

Conventions:

- quaternions are ``[x, y, z, w]`` (scalar last), as Replica's ``info_semantic.json`` and scipy store them; any
  non-zero length is accepted (normalised);
- XYZ Euler angles ``(ax, ay, az)`` in degrees are *intrinsic*: ``R = Rx(ax) @ Ry(ay) @ Rz(az)`` (right-handed),
  i.e. about the rotated frame's own x, then y, then z axes. Right-multiplying a ``c2w_opencv`` rotation by ``R``
  turns the camera about its own axes (x right, y down, z forward);
- the angle between two rotations is the angle of their relative rotation ``R_a^T R_b``, in [0, 180] degrees.

The torch counterpart of :func:`xyz_rotation` is :func:`viewseg.core.camera_torch.xyz_rotation`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_to_matrix(q) -> np.ndarray:
    """(..., 4) quaternions ``[x, y, z, w]`` (normalised here) -> (..., 3, 3) float64 rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must be (..., 4) [x, y, z, w], got shape {q.shape}")
    if not np.all(np.linalg.norm(q, axis=-1) > 0):
        raise ValueError("the zero quaternion is not a rotation")
    flat = q.reshape(-1, 4)  # (M, 4)
    return Rotation.from_quat(flat).as_matrix().reshape(q.shape[:-1] + (3, 3))


def xyz_rotation(angles_deg) -> np.ndarray:
    """(..., 3) intrinsic XYZ angles in degrees -> (..., 3, 3) float64 ``Rx(ax) @ Ry(ay) @ Rz(az)``."""
    a = np.asarray(angles_deg, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"XYZ angles must be (..., 3), got shape {a.shape}")
    flat = a.reshape(-1, 3)  # (M, 3)
    return Rotation.from_euler("XYZ", flat, degrees=True).as_matrix().reshape(a.shape[:-1] + (3, 3))


def xyz_angles(R) -> np.ndarray:
    """Inverse of :func:`xyz_rotation`: (..., 3, 3) rotations -> (..., 3) degrees, exact for |ay| < 90."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must be (..., 3, 3), got shape {R.shape}")
    flat = R.reshape(-1, 3, 3)  # (M, 3, 3)
    return Rotation.from_matrix(flat).as_euler("XYZ", degrees=True).reshape(R.shape[:-2] + (3,))


def rotation_angle_deg(R_a, R_b) -> np.ndarray | float:
    """Angle of the relative rotation ``R_a^T R_b`` in degrees (0..180).

    Args:
        R_a, R_b: (..., 3, 3) rotations or (..., 4, 4) rigid transforms (their rotation block is used), broadcast
            against each other.
    Returns:
        (...,) float64, or a float for one pair.

    ``acos((trace(R_a^T R_b) - 1) / 2)`` with the trace written as ``sum_ij R_a[i, j] R_b[i, j]`` (no matrix
    product): this is the pair rule's angle (:mod:`viewseg.trajectories.pairs`) as stored in ``pairs.json``, and it
    agrees with scipy's ``Rotation.magnitude`` to about 1e-6 degrees (less precise than it near 0 and 180).
    """
    a = np.asarray(R_a, dtype=np.float64)[..., :3, :3]
    b = np.asarray(R_b, dtype=np.float64)[..., :3, :3]
    cos = (np.einsum("...ij,...ij->...", a, b) - 1.0) / 2.0  # (trace(R_a^T R_b) - 1) / 2
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return float(angle) if angle.ndim == 0 else angle
