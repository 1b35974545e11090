"""Data passes (AOVs) computed from the primary camera hits, with Cycles'
names, units and conventions, so that the compositor works on a Lightcuts
render as on a Cycles one (its Denoise node takes the albedo and normal).

Ask for them with ``RenderSettings(aovs=("depth", "normal", ...))``; the
render's ``RenderResult.aovs`` is then an ``AOVImages`` whose asked fields
are (H,W,C) float32 images (row 0 at the top), the others None.

| name | Blender pass | value at a camera hit P | at a miss |
|---|---|---|---|
| ``depth`` | Depth (Z) | distance of P along the camera's view axis, ``dot(P - eye, forward)`` | 1e10 |
| ``mist`` | Mist | ``saturate((d - start) / depth) ** falloff``, d = ``abs(P - eye)`` (perspective) or the depth (orthographic) | 1 |
| ``normal`` | Normal | world-space shading normal, facing the viewer | 0 |
| ``position`` | Position | world-space P | 0 |
| ``object_index`` | Object Index | the object's pass index | 0 |
| ``material_index`` | Material Index | the material's pass index | 0 |
| ``albedo`` | Denoising Albedo | ``rho_d + rho_s`` (a Diffuse BSDF: its colour) | the background colour |
| ``denoising_normal`` | Denoising Normal | the shading normal in camera space (x right, y up, z forward) | 0 |
| ``crypto_object``, ``crypto_material`` | CryptoObject00-02, CryptoMaterial00-02 | 6 (ID, coverage) pairs (cryptomatte.py) | no pair |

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
                "crypto_object": 12, "crypto_material": 12}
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


def sample_aovs(scene, names, hit: np.ndarray, n_samples: int, tri: np.ndarray, points,
                mist: MistSettings | None = None) -> dict:
    """Per-sample values of the asked AOVs: name -> (n_samples, C) float64.

    hit (P,) indices of the samples whose camera ray hit, tri (P,) the
    triangles they hit, points the ShadingPoints of those hits (position,
    shading normal facing the viewer, diffuse and specular albedo)."""
    mist = mist or MistSettings()
    eye, right, up, forward = _camera_frame(scene)
    rel = points.position.astype(np.float64) - eye
    depth = rel @ forward                                 # z = dot(P - eye, forward)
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
