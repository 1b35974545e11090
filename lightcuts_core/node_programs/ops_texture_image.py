"""Texture nodes that read tables: Image Texture (UDIM tiles, Cycles'
missing-texture magenta), Environment Texture on a surface, Sky Texture
(Preetham), IES Texture.

Follows Cycles' intern/cycles/kernel/svm/image.h (svm_node_tex_image,
svm_node_tex_image_box, svm_node_tex_environment), sky.h, ies.h; the
lookups themselves are lightcuts_core/textures.py, environment_texture.py,
sky.py, ies.py.
"""

from __future__ import annotations

import numpy as np

from .. import environment_texture as _environment
from .. import ies as _ies
from .. import sky as _sky
from .. import textures as _textures
from .op_table import _op
from .values import _dot3, _f, _v


@_op("tex_image", 2)
def _tex_image(ctx, args, p):
    """params texture (index into the scene's textures), tiles (a UDIM
    image: [[tile number, texture index], ...], _udim_lookup), interpolation,
    extension, footprint_attr (the UV attribute the lookup's coordinates
    come from, for the mip level: the ray's width at the hit times the
    attribute's UV units per metre there). args vector (UV). Outputs
    Color (P,3), Alpha (P,)."""
    tex = ctx.textures[p["texture"]]
    uv = _v(args[0], ctx.n)[:, :2]
    footprint = None
    name = p.get("footprint_attr")
    if ctx.footprint is not None and name and ctx._gradient_fn is not None:
        g = ctx._gradient_fn(name)                                 # (P,C,3) d attr / d world
        if g is not None:
            scale = np.sqrt(np.sqrt(_dot3(g[:, 0], g[:, 0])) * np.sqrt(_dot3(g[:, 1], g[:, 1])))  # sqrt(|g_u| |g_v|)
            footprint = ctx.footprint * scale * float(p.get("footprint_scale", 1.0))
    interpolation, extension = p.get("interpolation", "Linear"), p.get("extension", "REPEAT")
    if p.get("tiles"):
        rgba = _udim_lookup(ctx.textures, p["tiles"], uv, footprint, interpolation, extension)
    else:
        rgba = _textures.lookup(tex, uv, footprint, interpolation, extension)
    return np.ascontiguousarray(rgba[:, :3]), np.ascontiguousarray(rgba[:, 3])


@_op("tex_environment", 2)
def _tex_environment(ctx, args, p):
    """Environment Texture on a surface (svm_node_tex_environment,
    lightcuts_core.environment_texture): params texture, projection
    EQUIRECTANGULAR | MIRROR_BALL, interpolation; args vector (a direction,
    normalised there). Outputs Color (P,3), Alpha (P,)."""
    rgba = _environment.tex_environment(ctx.textures[p["texture"]], _v(args[0], ctx.n),
                                        p.get("projection", "EQUIRECTANGULAR"), p.get("interpolation", "Linear"))
    return np.ascontiguousarray(rgba[:, :3]), np.ascontiguousarray(rgba[:, 3])


@_op("tex_sky_preetham", 1)
def _tex_sky_preetham(ctx, args, p):
    """Sky Texture of type Preetham (svm_node_tex_sky, lightcuts_core.sky):
    params theta, phi (the sun), zenith (3,), perez (3, 5) (sky.preetham_sky,
    computed at export); args vector (a direction, read as it is). Output
    Color (P,3)."""
    sky = _sky.PreethamSky(float(p["theta"]), float(p["phi"]), np.asarray(p["zenith"], np.float32),
                           np.asarray(p["perez"], np.float32))
    return _sky.sky_radiance_preetham(sky, _v(args[0], ctx.n)),


@_op("tex_ies", 1)
def _tex_ies(ctx, args, p):
    """IES Texture on a surface (svm_node_ies): Fac = Strength x the
    profile (lightcuts_core.ies.IESProfile.evaluate: v = acos(-d_z), h =
    atan2(d_x, d_y) + pi of the normalised Vector, Cycles' cubic table
    lookup). params h_angles (H,), v_angles (V,), intensity (H, V) of the
    profile; args vector, strength. Output Fac (P,)."""
    profile = _ies.IESProfile(np.asarray(p["h_angles"], np.float64), np.asarray(p["v_angles"], np.float64),
                              np.asarray(p["intensity"], np.float64))
    fac = profile.evaluate(_v(args[0], ctx.n))
    return (_f(args[1], ctx.n) * fac).astype(np.float32),


# Cycles' colour of a lookup outside every tile (kernel/svm/image.h:
# TEX_IMAGE_MISSING_R, G, B, A)
TEX_IMAGE_MISSING = (1.0, 0.0, 1.0, 1.0)


def _udim_lookup(textures, tiles, uv, footprint, interpolation, extension) -> np.ndarray:
    """(P,4) lookups of a UDIM image, tiles [[number, texture index], ...]:
    as Cycles' svm_node_tex_image, the tile of (u, v) is
    1001 + tx + 10 ty with tx, ty = int(u), int(v) (truncated towards 0),
    valid for tx, ty >= 0 and tx < 10, and the tile's texture is looked up
    at (u - tx, v - ty) with the node's extension; outside every tile:
    TEX_IMAGE_MISSING. One lookup per tile present (a loop over tiles)."""
    uv = np.asarray(uv, np.float32)
    tx = np.trunc(uv[:, 0]).astype(np.int64)       # C's (int) cast
    ty = np.trunc(uv[:, 1]).astype(np.int64)
    number = np.where((tx >= 0) & (ty >= 0) & (tx < 10), 1001 + tx + 10 * ty, -1)
    out = np.empty((uv.shape[0], 4), np.float32)
    out[:] = TEX_IMAGE_MISSING
    for tile, index in tiles:
        rows = np.flatnonzero(number == int(tile))
        if rows.size == 0:
            continue
        local = uv[rows] - np.stack([tx[rows], ty[rows]], 1).astype(np.float32)
        out[rows] = _textures.lookup(textures[int(index)], local, None if footprint is None else footprint[rows],
                                     interpolation, extension)
    return out
