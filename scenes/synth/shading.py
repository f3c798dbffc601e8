"""Baked lighting: ambient occlusion and soft-shadowed point lights, ray-cast with Open3D (Embree), per vertex.

Model (linear light, sRGB in and out)::

    E(v)   = ambient * (0.2 + 0.8 * ao(v)) + sum_l power_l * max(0, n . l) * visible_l(v) / (1 + (d_l / 3 m)^2)
    rgb(v) = tonemap(albedo_lin(v) * E(v)), blended toward the unlit albedo by the material's ``emissive``

``ao`` uses ``ao_rays`` cosine-distributed rays per vertex (fixed directions turned by a per-vertex hashed angle)
reaching ``ao_radius`` metres with linear falloff; each light casts three shadow rays per vertex to points hashed
within ``radius`` of the light (soft shadows). The result is deterministic for a given mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viewseg.core.raycast import CHUNK_RAYS, RaycastScene

from .texture import _hash


@dataclass(frozen=True)
class Light:
    """A point light (ceiling lamp, window glow).

    Fields:
        position: (3,) world position, metres.
        power:    irradiance it gives a surface facing it at close range (about 1 for a ceiling lamp).
        radius:   size of the light for soft shadows, metres.
    """

    position: tuple[float, float, float]
    power: float = 1.0
    radius: float = 0.15


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where((np.abs(n[:, 0]) < 0.9)[:, None], np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    t1 = np.cross(a, n)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


def ambient_occlusion(scene: RaycastScene, vertices: np.ndarray, normals: np.ndarray, rays: int = 12,
                      radius: float = 0.5) -> np.ndarray:
    """(N,) openness in [0, 1] (1 = nothing nearby) of each vertex, from ``rays`` hemisphere rays."""
    k = np.arange(rays)
    r = np.sqrt((k + 0.5) / rays)
    phi = k * 2.399963229728653  # golden angle
    out = np.empty(len(vertices))
    step = max(1, CHUNK_RAYS // rays)
    for s in range(0, len(vertices), step):  # a vertex chunk at a time bounds memory
        v, nrm = vertices[s : s + step], normals[s : s + step]
        ids = np.arange(s, s + len(v))
        alpha = 2 * np.pi * _hash(ids, np.zeros(len(v)), np.ones(len(v)), 17)  # per-vertex turn
        ang = phi[None, :] + alpha[:, None]  # (n, K)
        t1, t2 = _tangents(nrm)
        d = (r * np.cos(ang))[..., None] * t1[:, None] + (r * np.sin(ang))[..., None] * t2[:, None] \
            + np.sqrt(1 - r**2)[None, :, None] * nrm[:, None]  # (n, K, 3)
        origins = np.repeat(v + nrm * 2e-3, rays, axis=0)
        t = scene.cast(origins, (d * radius).reshape(-1, 3)).t.reshape(len(v), rays)  # in units of radius
        out[s : s + step] = 1.0 - np.clip(1.0 - t, 0.0, 1.0).mean(axis=1)
    return out


def direct_light(scene: RaycastScene, vertices: np.ndarray, normals: np.ndarray, light: Light, index: int,
                 samples: int = 3) -> np.ndarray:
    """(N,) irradiance from one light; soft shadow from ``samples`` points hashed over the light's disc."""
    n = len(vertices)
    ids = np.arange(n)
    centre = np.asarray(light.position, float)
    to_c = centre - vertices
    dist = np.linalg.norm(to_c, axis=1)
    ndl = np.einsum("ij,ij->i", normals, to_c / np.maximum(dist, 1e-9)[:, None])
    lit = np.flatnonzero(ndl > 0)
    out = np.zeros(n)
    if not len(lit):
        return out
    vis = np.zeros(len(lit))
    o = vertices[lit] + normals[lit] * 2e-3
    for k in range(samples):
        u = _hash(ids[lit], np.full(len(lit), index), np.full(len(lit), 2 * k), 23)
        w = _hash(ids[lit], np.full(len(lit), index), np.full(len(lit), 2 * k + 1), 29)
        # stratified over the disc: sample k takes the k-th sector
        rr, th = light.radius * np.sqrt(u), 2 * np.pi * (k + w) / samples
        target = centre + np.stack([rr * np.cos(th), rr * np.sin(th), np.zeros(len(lit))], 1)
        to = target - o
        d = np.linalg.norm(to, axis=1)
        seg = to * (1.0 - 0.05 / np.maximum(d, 0.06))[:, None]
        vis += ~scene.occluded(o, seg)
    out[lit] = light.power * ndl[lit] * (vis / samples) / (1 + (dist[lit] / 3.0) ** 2)
    return out


def _to_linear(c: np.ndarray) -> np.ndarray:
    return np.power(np.clip(c, 0, 1), 2.2)


def _to_srgb(c: np.ndarray) -> np.ndarray:
    return np.power(np.clip(c, 0, 1), 1 / 2.2)


def bake_lighting(vertices: np.ndarray, normals: np.ndarray, albedo: np.ndarray, emissive: np.ndarray,
                  triangles: np.ndarray, lights: list[Light], ambient: float = 0.55, ao_rays: int = 12,
                  ao_radius: float = 0.5) -> np.ndarray:
    """Lit vertex colours.

    Args:
        vertices:  (N, 3) world positions, metres.
        normals:   (N, 3) unit normals.
        albedo:    (N, 3) sRGB in [0, 1].
        emissive:  (N,) 0..1 per vertex (1 = ignore lighting).
        triangles: (T, 3) triangles over ``vertices`` (the occluders).
        lights:    point lights.
        ambient:   sky/bounce irradiance on an unoccluded surface.
        ao_rays:   occlusion rays per vertex; ao_radius in metres.

    Returns:
        (N, 3) uint8 sRGB.
    """
    scene = RaycastScene(vertices, triangles)
    e = ambient * (0.2 + 0.8 * ambient_occlusion(scene, vertices, normals, ao_rays, ao_radius))
    for i, light in enumerate(lights):
        e = e + direct_light(scene, vertices, normals, light, i)
    lin = _to_linear(albedo)
    lit = 1.0 - np.exp(-1.7 * lin * e[:, None])
    lin_out = lit * (1 - emissive[:, None]) + lin * emissive[:, None]
    return np.round(_to_srgb(lin_out) * 255.0).astype(np.uint8)
