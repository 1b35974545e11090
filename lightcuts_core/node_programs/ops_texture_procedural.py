"""Procedural texture nodes: Checker, White Noise, a texture's own
TexMapping, Gabor, Noise, Voronoi, Wave, Magic, Brick, Gradient.

Follows Cycles' intern/cycles/kernel/svm/checker.h, white_noise.h, gabor.h,
noisetex.h, voronoi.h, wave.h, magic.h, brick.h, gradient.h and
scene/shader_nodes.cpp (TextureMapping::compute_transform); the textures
themselves are lightcuts_core/noise.py, voronoi.py, gabor.py, wave.py,
magic.py, brick.py, hash.py, texture_mapping.py.
"""

from __future__ import annotations

import math

import numpy as np

from .. import brick as _brick
from .. import gabor as _gabor
from .. import hash as _hash
from .. import magic as _magic
from .. import noise as _noise
from .. import texture_mapping as _texture_mapping
from .. import voronoi as _voronoi
from .. import wave as _wave
from .op_table import _op
from .values import _f, _v


@_op("tex_checker", 2)
def _tex_checker(ctx, args, p):
    """args vector, color1, color2, scale (Cycles checker.h). Outputs Color, Fac."""
    n = ctx.n
    co = _v(args[0], n).astype(np.float64) * _f(args[3], n).astype(np.float64)[:, None]
    q = (co + 0.000001) * 0.999999
    xi = np.abs(np.floor(q[:, 0])).astype(np.int64)
    yi = np.abs(np.floor(q[:, 1])).astype(np.int64)
    zi = np.abs(np.floor(q[:, 2])).astype(np.int64)
    f = ((xi % 2 == yi % 2) == (zi % 2 == 1)).astype(np.float32)
    colour = np.where(f[:, None] == 1, _v(args[1], n), _v(args[2], n))
    return colour.astype(np.float32), f


@_op("tex_white_noise", 2)
def _tex_white_noise(ctx, args, p):
    """White Noise (svm_node_tex_white_noise): args vector, w; params
    dimensions 1-4. Value = hash_float*_to_float, Color =
    hash_float*_to_float3 of w (1D), (x, y) (2D), (x, y, z) (3D),
    (x, y, z, w) (4D) (lightcuts_core.hash: Cycles' util/hash.h). Outputs
    Color, Value."""
    n = ctx.n
    v = _v(args[0], n)
    w = _f(args[1], n).astype(np.float32)
    keys = {1: (w,), 2: (v[:, 0], v[:, 1]), 3: (v[:, 0], v[:, 1], v[:, 2]),
            4: (v[:, 0], v[:, 1], v[:, 2], w)}[int(p["dimensions"])]
    return _hash.hash_float_to_float3(*keys), _hash.hash_float_to_float(*keys)


@_op("tex_mapping", 1)
def _tex_mapping(ctx, args, p):
    """A texture node's own TexMapping (lightcuts_core.texture_mapping,
    Cycles' NODE_TEXTURE_MAPPING): args vector; params matrix (12 floats,
    the 3 x 4 M row by row), normalize (the Normal type). Output M v (P,3)."""
    return _texture_mapping.apply(p["matrix"], _v(args[0], ctx.n), bool(p.get("normalize", False))),


@_op("tex_gabor", 3)
def _tex_gabor(ctx, args, p):
    """Gabor Texture (svm_node_tex_gabor, lightcuts_core.gabor): args
    vector, scale, frequency, anisotropy, orientation 2D (radians),
    orientation 3D (a vector); params dimensions 2 | 3. Outputs Value,
    Phase, Intensity, each (P,)."""
    n = ctx.n
    return _gabor.tex_gabor(_v(args[0], n), _f(args[1], n), _f(args[2], n), _f(args[3], n), _f(args[4], n),
                            _v(args[5], n), int(p["dimensions"]))


@_op("tex_noise", 2)
def _tex_noise(ctx, args, p):
    """Noise Texture (svm_node_tex_noise, lightcuts_core.noise: Cycles'
    Perlin noise and fractals in float32): args vector, w, scale, detail,
    roughness, lacunarity, offset, gain, distortion; params dimensions 1-4,
    type (noise.TYPES), normalize, color (whether the Color output is read).
    Outputs Fac (P,), Color (P,3) (zeros when not read)."""
    n = ctx.n
    settings = [_f(a, n) for a in args[1:]]
    fac, colour = _noise.tex_noise(_v(args[0], n), *settings, int(p["dimensions"]), p.get("type", _noise.FBM),
                                   bool(p.get("normalize", True)), bool(p.get("color", True)))
    if colour is None:
        colour = np.zeros((n, 3), np.float32)
    return fac, colour


@_op("tex_voronoi", 5)
def _tex_voronoi(ctx, args, p):
    """Voronoi Texture (svm_node_tex_voronoi, lightcuts_core.voronoi: Cycles'
    cells, hashes and fractal octaves in float32): args vector, w, scale,
    detail, roughness, lacunarity, smoothness, exponent, randomness; params
    dimensions 1-4, feature (voronoi.FEATURES), metric (voronoi.METRICS),
    normalize. Outputs Distance (P,), Color (P,3), Position (P,3), W (P,),
    Radius (P,)."""
    n = ctx.n
    return _voronoi.tex_voronoi(_v(args[0], n), *[_f(a, n) for a in args[1:]], int(p["dimensions"]),
                                p.get("feature", _voronoi.F1), p.get("metric", _voronoi.EUCLIDEAN),
                                bool(p.get("normalize", False)))


@_op("tex_wave", 2)
def _tex_wave(ctx, args, p):
    """Wave Texture (svm_node_tex_wave, lightcuts_core.wave): args vector,
    scale, distortion, detail, detail scale, detail roughness, phase;
    params wave_type, bands_direction, rings_direction, profile. Outputs
    Color (Fac, Fac, Fac), Fac."""
    n = ctx.n
    fac = _wave.tex_wave(_v(args[0], n), *[_f(a, n) for a in args[1:]], p["wave_type"], p["bands_direction"],
                         p["rings_direction"], p["profile"])
    return np.repeat(fac[:, None], 3, axis=1), fac


@_op("tex_magic", 2)
def _tex_magic(ctx, args, p):
    """Magic Texture (svm_node_tex_magic, lightcuts_core.magic): args vector,
    scale, distortion; params depth. Outputs Color, Fac."""
    n = ctx.n
    return _magic.tex_magic(_v(args[0], n), _f(args[1], n), _f(args[2], n), int(p["depth"]))


@_op("tex_brick", 2)
def _tex_brick(ctx, args, p):
    """Brick Texture (svm_node_tex_brick, lightcuts_core.brick): args
    vector, color1, color2, mortar, scale, mortar size, mortar smooth, bias,
    brick width, row height; params offset, offset_frequency, squash,
    squash_frequency. Outputs Color, Fac (the mortar)."""
    n = ctx.n
    return _brick.tex_brick(_v(args[0], n), _v(args[1], n), _v(args[2], n), _v(args[3], n),
                            *[_f(a, n) for a in args[4:]], float(p["offset"]), int(p["offset_frequency"]),
                            float(p["squash"]), int(p["squash_frequency"]))


@_op("tex_gradient", 2)
def _tex_gradient(ctx, args, p):
    """args vector; params type (Cycles gradient.h). Outputs Color, Fac."""
    co = _v(args[0], ctx.n).astype(np.float64)
    x, y = co[:, 0], co[:, 1]
    kind = p["type"]
    if kind == "LINEAR":
        f = x
    elif kind == "QUADRATIC":
        r = np.maximum(x, 0)
        f = r * r
    elif kind == "EASING":
        r = np.clip(x, 0, 1)
        t = r * r
        f = 3 * t - 2 * t * r
    elif kind == "DIAGONAL":
        f = (x + y) * 0.5
    elif kind == "RADIAL":
        f = np.arctan2(y, x) / (2 * math.pi) + 0.5
    else:
        r = np.maximum(0.999999 - np.linalg.norm(co, axis=1), 0)
        f = r * r if kind == "QUADRATIC_SPHERE" else r
    f = np.clip(f, 0, 1).astype(np.float32)
    return np.repeat(f[:, None], 3, axis=1), f
