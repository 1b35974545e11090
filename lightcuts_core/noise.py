"""Cycles' Noise Texture (kernel/svm/noise.h, fractal_noise.h,
noisetex.h), vectorised over points in float32 as Cycles computes it.

Perlin's gradient noise (Perlin 2002, "Improving noise": the quintic fade
6t^5 - 15t^4 + 10t^3) in 1 to 4 dimensions, its lattice hashed with
Cycles' hash_uint* (Jenkins' lookup3, lightcuts_core.hash, bit-exact), the
gradients of OSL's grad1..grad4, scaled to about [-1, 1] by Cycles'
noise_scale1..4 (0.25, 0.6616, 0.9820, 0.8344), repeated every 100,000 on
each axis (snoise_*d's fmod); the fractal sums of Musgrave (Ebert et al.
2003, "Texturing and Modeling", ch. 16: fBM, multifractal, hybrid
multifractal, ridged multifractal, heterogeneous terrain) with Blender's
fractional Detail, Distortion and the Color output's offset copies.

The interpolation follows Cycles' SSE / AVX2 kernels (the ones its CPU
device runs on x86): mix(a, b, t) = a + t (b - a) along x, then y, then z
(4D: along w first, the AVX2 quad_mix), so values agree with Cycles'
to float rounding (tests/core/test_noise.py: against Cycles' own values).

Shapes: points p (P, D) float32, D = 1..4; the per-point settings (P,)
float32 arrays or Python floats; every function returns (P,) float32.
"""

from __future__ import annotations

import numpy as np

from . import hash as _hash

_F = np.float32
# Cycles noise_scale1..4: OSL's experimental remap of each dimension's noise to [-1, 1]
NOISE_SCALE = {1: _F(0.25), 2: _F(0.6616), 3: _F(0.9820), 4: _F(0.8344)}
NOISE_REPEAT = _F(100000.0)    # snoise_*d: p = fmod(p, 100000)
FBM, MULTIFRACTAL, HYBRID_MULTIFRACTAL, RIDGED_MULTIFRACTAL, HETERO_TERRAIN = (
    "FBM", "MULTIFRACTAL", "HYBRID_MULTIFRACTAL", "RIDGED_MULTIFRACTAL", "HETERO_TERRAIN")
TYPES = (FBM, MULTIFRACTAL, HYBRID_MULTIFRACTAL, RIDGED_MULTIFRACTAL, HETERO_TERRAIN)
BLOCK = 8192                   # points evaluated together (tex_noise): temporaries of (16, BLOCK) fit the cache
MAX_DETAIL = 15.0              # svm_node_tex_noise: detail = clamp(detail, 0, 15)


def _mix(a, b, t):
    return a + t * (b - a)                             # mix(a, b, t) = a + t (b - a)


def _fade(t):
    return (t * t) * (t * (t * (t * _F(6.0) + _F(-15.0)) + _F(10.0)))   # fade(t) = t^2 (t (t (6t - 15) + 10))


def _grad_table(d):
    """(D, 2^k) float32: gradient component k of Cycles' grad<d> for each
    hash value h & (2^k - 1) (grad1: 16, grad2: 8, grad3: 16, grad4: 32),
    so that grad(h, f) = sum_k table[k][h] f_k: grad1 (1 + (h & 7)) x,
    negated by bit 3; grad2 u + 2 v, u = h<4 ? x : y, v = h<4 ? y : x;
    grad3 u + v, u = h<8 ? x : y, v = h<4 ? y : (h == 12 or 14 ? x : z);
    grad4 u + v + s, u = h<24 ? x : y, v = h<16 ? y : z, s = h<8 ? z : w;
    u negated by bit 0 of h, v by bit 1, s by bit 2."""
    n = {1: 16, 2: 8, 3: 16, 4: 32}[d]
    table = np.zeros((d, n), _F)
    for h in range(n):
        sign = lambda bit: -1.0 if h & (1 << bit) else 1.0        # noqa: E731
        if d == 1:
            table[0, h] = (1 + (h & 7)) * (-1.0 if h & 8 else 1.0)
        elif d == 2:
            u, v = (0, 1) if h < 4 else (1, 0)
            table[u, h] += sign(0)
            table[v, h] += 2.0 * sign(1)
        elif d == 3:
            u = 0 if h < 8 else 1
            v = 1 if h < 4 else (0 if h in (12, 14) else 2)
            table[u, h] += sign(0)
            table[v, h] += sign(1)
        else:
            u, v, w = (0 if h < 24 else 1), (1 if h < 16 else 2), (2 if h < 8 else 3)
            table[u, h] += sign(0)
            table[v, h] += sign(1)
            table[w, h] += sign(2)
    return table


_GRAD = {d: _grad_table(d) for d in (1, 2, 3, 4)}
_GRAD_MASK = {1: np.uint32(15), 2: np.uint32(7), 3: np.uint32(15), 4: np.uint32(31)}


def _grad(h, f):
    """Cycles' grad1..grad4 of the corners' hashes h (C, P) uint32 and their
    offsets f (D, C, P) from the point: (C, P) float32, sum_k G_k[h] f_k
    with G the +-1 / +-2 components of _grad_table. The same floats as
    Cycles' sums: each product is exact, the zero terms add nothing, and
    the nonzero ones are summed in Cycles' order (u, v, s run along
    increasing axes; grad2 and grad3 sum two terms)."""
    d = f.shape[0]
    hb = h & _GRAD_MASK[d]
    table = _GRAD[d]
    g = table[0][hb] * f[0]
    for k in range(1, d):
        g += table[k][hb] * f[k]
    return g


def _corner_bits(d):
    """(D, 2^D) uint32: corner c's offset along axis k is bit k of c."""
    c = np.arange(1 << d, dtype=np.uint32)
    return np.stack([(c >> np.uint32(k)) & np.uint32(1) for k in range(d)])


_BITS = {d: _corner_bits(d) for d in (1, 2, 3, 4)}


def perlin(p: np.ndarray) -> np.ndarray:
    """Cycles' perlin_1d..perlin_4d at p (P, D) float32 -> (P,) float32
    (unscaled, not repeated)."""
    p = np.asarray(p, _F)
    d = p.shape[1]
    pt = np.ascontiguousarray(p.T)                     # (D, P)
    fl = np.floor(pt)
    cell = fl.astype(np.int32).view(np.uint32)         # floorfrac: X = int(floor(x)), fx = x - floor(x)
    frac = pt - fl
    bits = _BITS[d]                                    # (D, C)
    keys = cell[:, None, :] + bits[:, :, None]         # (D, C, P): X + 0/1 (wraps as Cycles' int)
    h = _hash.hash_uint(*keys)                         # hash_uint<d>(X(+1), Y(+1), ...)
    offsets = frac[:, None, :] - bits[:, :, None].astype(_F)    # fx or fx - 1, ...
    g = _grad(h, offsets)                              # (C, P)
    if d == 1:
        return _mix(g[0], g[1], _fade1(frac[0]))
    t = _fade(frac)                                    # (D, P)
    v = g.reshape((2,) * d + (p.shape[0],))            # axes (bit d-1, ..., bit 0, P)
    if d == 4:
        v = _mix(v[0], v[1], t[3])                     # AVX2 quad_mix: along w first
        d = 3
    for k in range(d):
        v = _mix(v[..., 0, :], v[..., 1, :], t[k])     # along x, then y, then z
    return v


def _fade1(t):
    return t * t * t * (t * (t * _F(6.0) - _F(15.0)) + _F(10.0))   # scalar fade (perlin_1d)


def snoise(p: np.ndarray) -> np.ndarray:
    """snoise_1d..snoise_4d: noise_scale_d(perlin(fmod(p, 100000))), (P,) in about [-1, 1]."""
    p = np.fmod(np.asarray(p, _F), NOISE_REPEAT)
    return NOISE_SCALE[p.shape[1]] * perlin(p)


def _col(x):
    """A (P,) array or a float as a (P, 1) column (scales (P, D) points)."""
    return x[:, None] if isinstance(x, np.ndarray) and x.ndim == 1 else x


def _octaves(detail):
    """(the number of whole octaves' last index, its per-point mask or
    None, rmd): float_to_int(detail), detail - floor(detail)."""
    di = np.trunc(detail).astype(np.int32) if isinstance(detail, np.ndarray) else int(detail)
    rmd = detail - np.floor(detail) if isinstance(detail, np.ndarray) else _F(detail - np.floor(detail))
    last = int(np.max(di)) if isinstance(di, np.ndarray) else di
    return di, last, rmd


def _on(i, di):
    """Points whose loop runs octave i (None: all)."""
    if isinstance(di, np.ndarray):
        m = i <= di
        return None if m.all() else m
    return None if i <= di else False


def _where(mask, new, old):
    """new where mask (None: everywhere; False: nowhere), else old."""
    if mask is None:
        return new
    if mask is False:
        return old
    return np.where(mask if np.ndim(new) <= 1 else mask[:, None], new, old)


def fbm(p, detail, roughness, lacunarity, normalize):
    """noise_fbm: sum_i r^i snoise(l^i p) over the octaves i <= int(detail),
    plus the fraction rmd of the next; normalize: 0.5 sum / sum_i r^i + 0.5."""
    n = p.shape[0]
    di, last, rmd = _octaves(detail)
    fscale, amp = _F(1.0), _F(1.0)
    maxamp, total = np.zeros(n, _F), np.zeros(n, _F)
    for i in range(last + 1):
        on = _on(i, di)
        t = snoise(_col(fscale) * p)
        total = _where(on, total + t * amp, total)     # sum += t amp
        maxamp = _where(on, maxamp + amp, maxamp)      # maxamp += amp
        amp = _where(on, amp * roughness, amp)         # amp *= roughness
        fscale = _where(on, fscale * lacunarity, fscale)   # fscale *= lacunarity
    t = snoise(_col(fscale) * p)
    total2 = total + t * amp
    if normalize:
        whole = _F(0.5) * total / maxamp + _F(0.5)
        frac = _mix(whole, _F(0.5) * total2 / (maxamp + amp) + _F(0.5), rmd)
    else:
        whole, frac = total, _mix(total, total2, rmd)
    return np.where(rmd != 0, frac, whole).astype(_F)


def multi_fractal(p, detail, roughness, lacunarity):
    """noise_multi_fractal: prod_i (r^i snoise(l^i p) + 1), the fraction
    rmd of the next octave's term: (rmd r^k snoise + 1)."""
    n = p.shape[0]
    di, last, rmd = _octaves(detail)
    value, pwr = np.ones(n, _F), _F(1.0)
    for i in range(last + 1):
        on = _on(i, di)
        value = _where(on, value * (pwr * snoise(p) + _F(1.0)), value)   # value *= pwr snoise(p) + 1
        pwr = _where(on, pwr * roughness, pwr)
        p = _where(on, p * _col(lacunarity), p)
    return np.where(rmd != 0, value * (rmd * pwr * snoise(p) + _F(1.0)), value).astype(_F)


def hetero_terrain(p, detail, roughness, lacunarity, offset):
    """noise_hetero_terrain: value = offset + snoise(p); then each octave
    adds (snoise(l^i p) + offset) r^i value (rmd of the last)."""
    di, last, rmd = _octaves(detail)
    pwr = roughness
    value = offset + snoise(p)
    p = p * _col(lacunarity)
    for i in range(1, last + 1):
        on = _on(i, di)
        increment = (snoise(p) + offset) * pwr * value      # (snoise + offset) pwr value
        value = _where(on, value + increment, value)
        pwr = _where(on, pwr * roughness, pwr)
        p = _where(on, p * _col(lacunarity), p)
    increment = (snoise(p) + offset) * pwr * value
    return np.where(rmd != 0, value + rmd * increment, value).astype(_F)


def hybrid_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """noise_hybrid_multi_fractal: signal_i = (snoise(l^i p) + offset) r^i,
    value += weight signal, weight = min(weight, 1) then *= gain signal;
    a point's loop stops once weight <= 0.001."""
    n = p.shape[0]
    di, last, rmd = _octaves(detail)
    pwr, value, weight = _F(1.0), np.zeros(n, _F), np.ones(n, _F)
    running = np.ones(n, bool)
    for i in range(last + 1):
        on = _on(i, di)
        running = running & (weight > _F(0.001)) & (True if on is None else on)
        if not running.any():
            break
        weight = np.where(running, np.minimum(weight, _F(1.0)), weight)   # if (weight > 1) weight = 1
        signal = (snoise(p) + offset) * pwr
        pwr = np.where(running, pwr * roughness, pwr)
        value = np.where(running, value + weight * signal, value)       # value += weight signal
        weight = np.where(running, weight * (gain * signal), weight)    # weight *= gain signal
        p = np.where(running[:, None], p * _col(lacunarity), p)
    tail = (rmd != 0) & (weight > _F(0.001))
    signal = (snoise(p) + offset) * pwr
    return np.where(tail, value + rmd * np.minimum(weight, _F(1.0)) * signal, value).astype(_F)


def ridged_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """noise_ridged_multi_fractal: signal = (offset - |snoise(p)|)^2, value
    = signal; each octave: weight = saturate(signal gain), signal =
    (offset - |snoise(l^i p)|)^2 weight, value += signal r^i (no fraction)."""
    di, last, _ = _octaves(detail)
    pwr = roughness
    signal = offset - np.abs(snoise(p))
    signal = signal * signal
    value = signal
    for i in range(1, last + 1):
        on = _on(i, di)
        p = _where(on, p * _col(lacunarity), p)
        weight = np.clip(signal * gain, _F(0.0), _F(1.0))     # saturatef(signal gain)
        s = offset - np.abs(snoise(p))
        s = s * s * weight
        value = _where(on, value + s * pwr, value)
        signal = _where(on, s, signal)
        pwr = _where(on, pwr * roughness, pwr)
    return np.asarray(value, _F)


def noise_select(p, detail, roughness, lacunarity, offset, gain, kind, normalize):
    """noise_select: the fractal of type kind (TYPES) at p (P, D)."""
    if kind == FBM:
        return fbm(p, detail, roughness, lacunarity, normalize)
    if kind == MULTIFRACTAL:
        return multi_fractal(p, detail, roughness, lacunarity)
    if kind == HYBRID_MULTIFRACTAL:
        return hybrid_multi_fractal(p, detail, roughness, lacunarity, offset, gain)
    if kind == RIDGED_MULTIFRACTAL:
        return ridged_multi_fractal(p, detail, roughness, lacunarity, offset, gain)
    if kind == HETERO_TERRAIN:
        return hetero_terrain(p, detail, roughness, lacunarity, offset)
    raise ValueError(f"noise type: expected one of {TYPES}, got {kind!r}")


def random_offset(seed: float, d: int) -> np.ndarray:
    """random_float_offset .. random_float4_offset(seed): (D,) float32 in
    [100, 200]: 1D 100 + 100 hash_float(seed); else component k =
    100 + 100 hash_float2(seed, k)."""
    s = np.full(1, seed, _F)
    if d == 1:
        return _F(100.0) + _hash.hash_float_to_float(s) * _F(100.0)
    return np.concatenate([_F(100.0) + _hash.hash_float_to_float(s, np.full(1, k, _F)) * _F(100.0)
                           for k in range(d)])


def noise_texture(p, detail, roughness, lacunarity, offset, gain, distortion, kind, normalize,
                  color=True):
    """noise_texture_1d..4d at the scaled coordinates p (P, D): (value (P,),
    colour (P, 3) or None). Distortion: p += distortion snoise(p + offset_k)
    per axis k (seeds 0..D-1); the colour is (value, the fractal at
    p + offset(D), at p + offset(D + 1))."""
    p = np.asarray(p, _F)
    d = p.shape[1]
    if np.any(np.asarray(distortion) != 0):
        shift = np.stack([snoise(p + random_offset(float(k), d)) for k in range(d)], axis=1)
        shift = shift * _col(distortion)
        p = np.where(np.asarray(_col(distortion)) != 0, p + shift, p)   # (distortion != 0)
    args = (detail, roughness, lacunarity, offset, gain, kind, normalize)
    value = noise_select(p, *args)
    if not color:
        return value, None
    g = noise_select(p + random_offset(float(d), d), *args)
    b = noise_select(p + random_offset(float(d + 1), d), *args)
    return value, np.stack([value, g, b], axis=1)


def node_setting(x):
    """A node setting as a float32 scalar, or a (P,) float32 array when it
    varies over the points (the procedural textures' one home for it)."""
    x = np.asarray(x, _F)
    if x.ndim == 0:
        return _F(x)
    if x.size and np.all(x == x.flat[0]):
        return _F(x.flat[0])
    return x


def tex_noise(vector, w, scale, detail, roughness, lacunarity, offset, gain, distortion, dimensions,
              kind=FBM, normalize=True, color=True):
    """svm_node_tex_noise: vector (P, 3), w and the settings (P,) or floats;
    detail clamped to [0, 15], roughness to >= 0; vector and w times scale;
    the coordinates w (1D), (x, y) (2D), (x, y, z) (3D), (x, y, z, w) (4D).
    Returns (Fac (P,), Color (P, 3) or None)."""
    scale, w, lacunarity, offset, gain, distortion = (node_setting(x) for x in (scale, w, lacunarity, offset, gain,
                                                                           distortion))
    detail = np.clip(node_setting(detail), _F(0.0), _F(MAX_DETAIL))
    roughness = np.maximum(node_setting(roughness), _F(0.0))
    vector = np.asarray(vector, _F) * _col(scale)                       # vector *= scale
    w = np.asarray(w, _F) * scale                                       # w *= scale
    n = vector.shape[0]
    w = np.broadcast_to(w, (n,))
    p = {1: w[:, None], 2: vector[:, :2], 3: vector[:, :3],
         4: np.concatenate([vector[:, :3], w[:, None]], axis=1)}[int(dimensions)]
    p = np.ascontiguousarray(p, _F)
    fac = np.empty(n, _F)
    colour = np.empty((n, 3), _F) if color else None
    settings = (detail, roughness, lacunarity, offset, gain, distortion)
    for s in range(0, n, BLOCK):
        # (blocks of points: every temporary stays in the cache)
        rows = slice(s, s + BLOCK)
        part = [x[rows] if isinstance(x, np.ndarray) else x for x in settings]
        fac[rows], c = noise_texture(p[rows], *part, kind, normalize, color)
        if color:
            colour[rows] = c
    return fac, colour
