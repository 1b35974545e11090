"""Data passes (AOVs) computed from the primary camera hits, with Cycles'
names, units and conventions, so that the compositor works on a Lightcuts
render as on a Cycles one (its Denoise node takes the albedo and normal).

Ask for them with ``RenderSettings(aovs=("depth", "normal", ...))``; the
render's ``RenderResult.aovs`` is then an ``AOVImages`` whose asked fields
are (H,W,C) float32 images (row 0 at the top), the others None.

| name | Blender pass | value at a camera hit P | at a miss |
|---|---|---|---|
| ``depth`` | Depth (Z) | distance of P along the camera's view axis, ``dot(P - eye, forward)`` (panoramic cameras: ``abs(P - eye)``, as Cycles) | 1e10 |
| ``mist`` | Mist | ``saturate((d - start) / depth) ** falloff``, d = ``abs(P - eye)`` (perspective) or the depth (orthographic) | 1 |
| ``normal`` | Normal | world-space shading normal, facing the viewer | 0 |
| ``position`` | Position | world-space P | 0 |
| ``object_index`` | Object Index | the object's pass index | 0 |
| ``material_index`` | Material Index | the material's pass index | 0 |
| ``albedo`` | Denoising Albedo | ``rho_d + rho_s`` (a Diffuse BSDF: its colour) | the background colour |
| ``denoising_normal`` | Denoising Normal | the shading normal in camera space (x right, y up, z forward) | 0 |
| ``uv`` | UV | (u, v, 1): the active render UV map at P (``corner_attributes["uv_pass"]``, else ``"uv:"``), (0, 0, 0) on a mesh without one | 0 |
| ``crypto_object``, ``crypto_material`` | CryptoObject00-02, CryptoMaterial00-02 | 6 (ID, coverage) pairs (cryptomatte.py) | no pair |

The UV pass is Cycles' ``primitive_uv``: the per-corner UVs interpolated
with P's barycentrics on its triangle, ``(1-b1-b2) uv0 + b1 uv1 + b2 uv2``;
the barycentrics are solved from P and the triangle's corners (least
squares in the triangle's plane), so the pass needs no more than the hit.

Mist falloff exponents are Blender's: QUADRATIC 2, LINEAR 1,
INVERSE_QUADRATIC 0.5. With several samples per pixel, the depth,
position and indices come from the pixel's first sample and the other
passes are the filter-weighted mean of its samples, as Cycles writes them
(Cycles' ``film_write_data_passes``); with one sample (the pixel centre)
they equal Cycles' passes to float precision (tests/addon/test_aov_passes.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

# name -> channels
AOV_CHANNELS = {"depth": 1, "mist": 1, "normal": 3, "position": 3, "object_index": 1,
                "material_index": 1, "albedo": 3, "denoising_normal": 3,
                # Cryptomatte (cryptomatte.py): CRYPTO_LEVELS (ID, coverage) pairs
                "uv": 3, "crypto_object": 12, "crypto_material": 12}
CRYPTO_LEVELS = 6
# taken from the pixel's first sample (the others: filter-weighted mean)
FIRST_SAMPLE = ("depth", "position", "object_index", "material_index")
# Cycles' depth of a camera ray that hits nothing
MISS_DEPTH = 1e10


@dataclasses.dataclass
class MistSettings:
    """Blender's World > Mist Pass: start and depth in metres, falloff exponent."""

    start: float = 5.0
    depth: float = 25.0
    falloff: float = 2.0


@dataclasses.dataclass
class AOVImages:
    """(H,W,C) float32 images of the asked passes (C = AOV_CHANNELS), None
    for the others."""

    depth: np.ndarray | None = None
    mist: np.ndarray | None = None
    normal: np.ndarray | None = None
    position: np.ndarray | None = None
    object_index: np.ndarray | None = None
    material_index: np.ndarray | None = None
    albedo: np.ndarray | None = None
    denoising_normal: np.ndarray | None = None
    uv: np.ndarray | None = None
    # (H,W,12): CRYPTO_LEVELS (ID, coverage) pairs by falling coverage of the
    # objects (scene.object_names) / materials (scene.mat_names)
    crypto_object: np.ndarray | None = None
    crypto_material: np.ndarray | None = None


def check_names(names) -> tuple:
    """The asked AOV names as a tuple; ValueError naming an unknown one."""
    names = tuple(names or ())
    unknown = [n for n in names if n not in AOV_CHANNELS]
    if unknown:
        raise ValueError(f"unknown AOV {unknown[0]!r} (expected any of {', '.join(AOV_CHANNELS)})")
    return names


def _camera_frame(scene):
    """eye (3,), right, up, forward (3,) unit world vectors of the camera."""
    m = np.asarray(scene.camera_to_world, np.float64)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
    return m[:3, 3], rot[:, 0], rot[:, 1], -rot[:, 2]


def barycentrics(tri_vertices: np.ndarray, position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(b1, b2) (P,) float64 of the points ``position`` (P,3) on the
    triangles ``tri_vertices`` (P,3,3): P = (1-b1-b2) p0 + b1 p1 + b2 p2,
    solved in the plane by the normal equations of [e1 e2] b = P - p0."""
    p = tri_vertices.astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    r = position.astype(np.float64) - p[:, 0]
    d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    r1, r2 = (r * e1).sum(1), (r * e2).sum(1)
    det = np.maximum(d11 * d22 - d12 * d12, 1e-300)
    return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det     # Cramer's rule


def uv_values(scene, tri: np.ndarray, position: np.ndarray) -> np.ndarray:
    """(P,3) float64 (u, v, 1) of the active render UV map at the hits
    (tri (P,), position (P,3)); (0, 0, 0) where there is no UV map."""
    attrs = scene.corner_attributes or {}
    out = np.zeros((tri.shape[0], 3))
    corners = attrs.get("uv_pass")
    if corners is None and attrs.get("uv:") is not None:
        uv = attrs["uv:"]
        corners = np.concatenate([uv, np.ones(uv.shape[:2] + (1,), uv.dtype)], axis=2)
    if corners is None or not tri.size:
        return out
    b1, b2 = barycentrics(np.take(scene.tri_vertices, tri, axis=0), position)
    a = np.take(corners, tri, axis=0).astype(np.float64)                  # (P,3,3)
    return (1 - b1 - b2)[:, None] * a[:, 0] + b1[:, None] * a[:, 1] + b2[:, None] * a[:, 2]


def sample_aovs(scene, names, hit: np.ndarray, n_samples: int, tri: np.ndarray, points,
                mist: MistSettings | None = None) -> dict:
    """Per-sample values of the asked AOVs: name -> (n_samples, C) float64.

    hit (P,) indices of the samples whose camera ray hit, tri (P,) the
    triangles they hit, points the ShadingPoints of those hits (position,
    shading normal facing the viewer, diffuse and specular albedo)."""
    mist = mist or MistSettings()
    eye, right, up, forward = _camera_frame(scene)
    rel = points.position.astype(np.float64) - eye
    if scene.camera_type == "PANO":
        depth = np.linalg.norm(rel, axis=1)               # Cycles' panoramic z: |P - eye|
    else:
        depth = rel @ forward                             # z = dot(P - eye, forward)
    out = {}
    for name in names:
        c = AOV_CHANNELS[name]
        values = np.zeros((n_samples, c))
        if name == "depth":
            values[:] = MISS_DEPTH
            values[hit, 0] = depth
        elif name == "mist":
            values[:] = 1.0
            if scene.camera_type == "ORTHO":
                d = depth
            else:
                d = np.linalg.norm(rel, axis=1)           # d = |P - eye|
            span = max(float(mist.depth), 1e-30)
            m = np.clip((d - mist.start) / span, 0.0, 1.0)  # saturate((d - start) / depth)
            values[hit, 0] = m ** mist.falloff
        elif name == "normal":
            values[hit] = points.normal
        elif name == "position":
            values[hit] = points.position
        elif name == "object_index":
            values[hit, 0] = scene.object_pass_index_of(tri)
        elif name == "material_index":
            values[hit, 0] = scene.mat_pass_index[scene.tri_material[tri]]
        elif name == "albedo":
            values[:] = scene.world_color
            values[hit] = np.clip(points.diffuse.astype(np.float64) + points.specular, 0.0, 1.0)
        elif name in ("crypto_object", "crypto_material"):
            # the index of the name each sample hit (-1: a miss), ranked in resolve_aovs
            values = np.full((n_samples, 1), -1.0)
            if name == "crypto_object":
                values[hit, 0] = 0 if scene.tri_object is None else scene.tri_object[tri]
            else:
                values[hit, 0] = scene.tri_material[tri]
        elif name == "uv":
            values[hit] = uv_values(scene, tri, points.position)
        elif name == "denoising_normal":
            n = points.normal.astype(np.float64)
            values[hit] = np.stack([n @ right, n @ up, n @ forward], axis=1)
        out[name] = values
    return out


def crypto_names(scene, name: str) -> tuple:
    """The names a Cryptomatte AOV ranks: the scene's objects or materials."""
    if name == "crypto_object":
        return tuple(scene.object_names) or ("",)
    return tuple(scene.mat_names) or tuple(f"material{i}" for i in range(scene.mat_diffuse.shape[0]))


def resolve_aovs(samples: dict, xs: np.ndarray, ys: np.ndarray, spp: int, weights: np.ndarray,
                 shape: tuple, scene=None) -> AOVImages:
    """Per-pixel images from per-sample values (samples ordered pixel by
    pixel, spp each; xs, ys (Q,) the pixels, weights (Q*spp,) the filter
    weights, shape (H, W))."""
    images = AOVImages()
    wgt = weights.reshape(-1, spp)
    norm = np.maximum(wgt.sum(1, keepdims=True), 1e-300)
    for name, values in samples.items():
        c = values.shape[1]
        v = values.reshape(-1, spp, c)
        if name.startswith("crypto_"):
            from .cryptomatte import name_id, rank_coverage
            ids = np.array([name_id(n) for n in crypto_names(scene, name)], np.float32)
            pixel = rank_coverage(values[:, 0].astype(np.int64), weights, spp, ids,
                                  CRYPTO_LEVELS).reshape(-1, 2 * CRYPTO_LEVELS)
            c = pixel.shape[1]
        elif name in FIRST_SAMPLE:
            pixel = v[:, 0]
        else:
            pixel = (v * wgt[..., None]).sum(1) / norm
        image = np.zeros(shape + (c,), np.float32)
        image[ys, xs] = pixel
        setattr(images, name, image)
    return images
