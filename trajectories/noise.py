"""Noisy source cameras, as in the paper's noisy-camera experiment (supplementary, "Noisy Camera Experiment").

Each *source* camera's rotation is perturbed by angles drawn uniformly from [-a, a] degrees about its own X, Y
and Z axes (OpenCV camera axes: x right, y down, z forward; see :mod:`viewseg.core.camera`)::

    R' = R @ Rx(ax) @ Ry(ay) @ Rz(az)        (R = c2w_opencv[:3, :3]; right-multiplying = camera axes)
    C' = C + R @ (tx, ty, tz)                (optional translation noise, uniform in [-t, t] m per camera axis)

i.e. ``c2w' = c2w @ T`` with ``T = [[Rx Ry Rz, (tx, ty, tz)], [0, 1]]`` (:func:`viewseg.core.rotations.xyz_rotation`).
With t = 0 (the default, as the paper) the camera centre is unchanged bitwise. The target camera is never an argument: it stays exact, because the
predictions are compared with the target view's ground truth.

Randomness is deterministic per ``(noise.seed, key)``: a key (an int, a str such as ``"scene:target"``, or a
tuple of those) seeds its own stream, so one pair gets the same noise in every model's evaluation whatever the
order of evaluation. Each camera draws six numbers in turn (3 angles, then 3 translations), so camera v's noise
does not depend on the number of cameras after it, and the angles do not depend on ``translation_m``.
A ``numpy.random.Generator`` may be passed instead of a key (e.g. fresh noise at every training step).

Both numpy arrays and torch tensors are accepted; a tensor comes back on its own device and dtype (the noise is
drawn and built in float64 on the CPU, then applied there), so the same call works inside training.
"""

from __future__ import annotations

import hashlib
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Union

import numpy as np

from viewseg.core.rotations import xyz_rotation

#: A noise key: an int >= 0, a str, or a tuple of those (e.g. the pair index, or ``("room_0", 12)``).
Key = Union[int, str, tuple]


@dataclass(frozen=True)
class CameraNoise:
    """How the source cameras are perturbed (the paper: rotation_deg=10, no translation noise)."""

    rotation_deg: float = 10.0
    """a: each of the three angles is drawn uniformly from [-a, a] degrees."""
    translation_m: float = 0.0
    """t: each camera-axis component of the centre offset is drawn uniformly from [-t, t] metres."""
    seed: int = 0
    """Seed shared by all keys; the same (seed, key) always gives the same noise."""

    def __post_init__(self) -> None:
        if problem := self.problem(self.rotation_deg, self.translation_m, self.seed):
            raise ValueError(problem)

    @staticmethod
    def problem(rotation_deg: float = 0.0, translation_m: float = 0.0, seed: int = 0,
                names: Mapping[str, str] | None = None) -> str | None:
        """Why these values make no :class:`CameraNoise` (the one place of the noise range), or None: e.g.
        ``"rotation_deg must be a number of degrees in [0, 180], got -5.0"``. ``names`` maps a field to what the
        caller calls it (``{"rotation_deg": "--camera-noise-deg"}``, ``{"rotation_deg": "data.camera_noise_deg"}``);
        NaN is out of every range."""
        names = names or {}
        rules = (("rotation_deg", rotation_deg, 0.0 <= rotation_deg <= 180.0, "a number of degrees in [0, 180]"),
                 ("translation_m", translation_m, math.isfinite(translation_m) and translation_m >= 0.0,
                  "a finite number of metres >= 0"),
                 ("seed", seed, float(seed).is_integer() and seed >= 0, "an integer >= 0"))
        for name, value, ok, rule in rules:
            if not ok:
                return f"{names.get(name, name)} must be {rule}, got {value}"
        return None


@dataclass(frozen=True)
class CameraPerturbation:
    """The noise drawn for a stack of cameras (leading shape ``(..., V)``), float64."""

    angles_deg: np.ndarray
    """(..., V, 3) angles (ax, ay, az) in degrees about the camera's x, y, z axes, applied as Rx @ Ry @ Rz."""
    translation_m: np.ndarray
    """(..., V, 3) centre offset in the camera's own axes, metres."""

    def transforms(self) -> np.ndarray:
        """(..., V, 4, 4) ``T`` with ``c2w_perturbed = c2w @ T``."""
        T = np.zeros(self.angles_deg.shape[:-1] + (4, 4))
        T[..., :3, :3] = xyz_rotation(self.angles_deg)
        T[..., :3, 3] = self.translation_m
        T[..., 3, 3] = 1.0
        return T


def _key_entropy(key: Key) -> list[int]:
    """A key -> 32-bit words for ``SeedSequence``; stable across processes (no Python ``hash``)."""
    parts = key if isinstance(key, tuple) else (key,)
    tokens = []
    for p in parts:
        if isinstance(p, str):
            tokens.append("s" + p)
        elif isinstance(p, (int, np.integer)) and not isinstance(p, bool) and p >= 0:
            tokens.append("i" + str(int(p)))
        else:
            raise TypeError(f"noise key parts must be ints >= 0 or strs, got {p!r} in {key!r}")
    digest = hashlib.sha256("\x00".join(tokens).encode()).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4)]


def noise_rng(noise: CameraNoise, key: Key) -> np.random.Generator:
    """The generator of ``(noise.seed, key)``."""
    return np.random.default_rng(np.random.SeedSequence([int(noise.seed), *_key_entropy(key)]))


def draw_noise(
    noise: CameraNoise, key: Key | np.random.Generator, num_views: int, batch_shape: tuple[int, ...] = ()
) -> CameraPerturbation:
    """The perturbation of ``batch_shape + (num_views,)`` cameras, from one key's stream.

    ``key`` may also be a ``numpy.random.Generator``, which is then advanced.
    """
    rng = key if isinstance(key, np.random.Generator) else noise_rng(noise, key)
    u = rng.uniform(-1.0, 1.0, size=tuple(batch_shape) + (int(num_views), 6))  # per camera: 3 angles, 3 offsets
    return CameraPerturbation(
        angles_deg=noise.rotation_deg * u[..., :3], translation_m=noise.translation_m * u[..., 3:]
    )


def draw_angles(
    noise: CameraNoise, key: Key | np.random.Generator, num_views: int, batch_shape: tuple[int, ...] = ()
) -> np.ndarray:
    """(..., V, 3) the angles in degrees that :func:`perturb_sources` uses for the same arguments."""
    return draw_noise(noise, key, num_views, batch_shape).angles_deg


def _is_tensor(x) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _apply(src_c2w, T: np.ndarray):
    """``src_c2w @ T`` in the input's own type (tensor: its device and dtype)."""
    if _is_tensor(src_c2w):
        if not src_c2w.is_floating_point():
            raise TypeError(f"src_c2w must be floating point, got {src_c2w.dtype}")
        import torch

        return src_c2w @ torch.as_tensor(T, dtype=src_c2w.dtype, device=src_c2w.device)
    src = np.asarray(src_c2w)
    if not np.issubdtype(src.dtype, np.floating):
        raise TypeError(f"src_c2w must be floating point, got {src.dtype}")
    return src @ T.astype(src.dtype)


def _check_shape(src_c2w) -> tuple[int, ...]:
    shape = tuple(src_c2w.shape)
    if len(shape) < 3 or shape[-2:] != (4, 4):
        raise ValueError(f"src_c2w must be (..., V, 4, 4) source poses, got shape {shape}")
    return shape


def perturb_sources(src_c2w, noise: CameraNoise, key: Key | np.random.Generator):
    """Noisy copies of the source cameras: ``(..., V, 4, 4)`` c2w_opencv, numpy or torch -> same type and shape.

    All the cameras in ``src_c2w`` draw from the one stream of ``key``: for a batch of pairs whose noise must
    not depend on how the batch was formed, use :func:`perturb_batch`. The input is not modified.
    """
    shape = _check_shape(src_c2w)
    return _apply(src_c2w, draw_noise(noise, key, shape[-3], shape[:-3]).transforms())


def perturb_batch(src_c2w, noise: CameraNoise, keys: Sequence[Key]):
    """``(B, V, 4, 4)`` source cameras of B pairs, each perturbed with its own key (e.g. its pair index).

    Item b equals ``perturb_sources(src_c2w[b], noise, keys[b])``, whatever the batch's order or size.
    """
    shape = _check_shape(src_c2w)
    if len(shape) != 4 or len(keys) != shape[0]:
        raise ValueError(f"perturb_batch needs (B, V, 4, 4) poses and B keys, got {shape} and {len(keys)} keys")
    T = np.stack([draw_noise(noise, k, shape[1]).transforms() for k in keys])  # (B, V, 4, 4)
    return _apply(src_c2w, T)


def max_rotation_deg(rotation_deg: float) -> float:
    """The largest total rotation ``Rx(ax) Ry(ay) Rz(az)`` reaches for |angles| <= a: ``2 acos(c^3 - s^3)``,
    c = cos(a/2), s = sin(a/2) (at a corner such as (-a, -a, a)). For a = 10 deg: 17.80 deg, slightly above
    ``sqrt(3) a`` = 17.32 deg (the rotation vector is not just the three angles), and below ``3 a``.
    Measure a perturbation with :func:`viewseg.core.rotations.rotation_angle_deg`.
    """
    h = math.radians(rotation_deg) / 2.0
    return math.degrees(2.0 * math.acos(max(-1.0, math.cos(h) ** 3 - math.sin(h) ** 3)))
