"""Cycles' Voronoi Texture (kernel/svm/voronoi.h), vectorised over points
in float32 as Cycles computes it.

Worley's cellular noise (Worley 1996, "A cellular texture basis
function"): one feature point per unit cell, at the cell's corner plus
Randomness times Cycles' hash of the cell's float coordinates
(hash_float*_to_float*, lightcuts_core.hash: bit-exact), searched over the
3^D cells around the point's (5^D for Smooth F1). Features: F1 and F2
(the nearest and second nearest point's distance, colour (the hash of its
cell) and position), Smooth F1 (Quilez's smooth minimum, as Cycles:
smoothness / 2 clamped to [0, 0.5]), Distance to Edge (Quilez's
"voronoilines": the distance to the bisector of the nearest point and each
other one), N-Sphere Radius (half the distance from the nearest point to
its own nearest); metrics Euclidean, Manhattan, Chebychev, Minkowski
(1D: |a - b| always); Blender 4.0's fractal octaves (Detail, Roughness,
Lacunarity, Normalize) for every feature but N-Sphere Radius.

The loops over cells run in Cycles' order (x fastest) with its strict
comparisons, so ties resolve alike. Shapes: coordinates (P, D) float32,
D = 1..4; settings (P,) float32 arrays or float32 scalars.
"""

from __future__ import annotations

import itertools

import numpy as np

from . import hash as _hash
from .noise import node_setting

_F = np.float32
F1, F2, SMOOTH_F1, DISTANCE_TO_EDGE, N_SPHERE_RADIUS = "F1", "F2", "SMOOTH_F1", "DISTANCE_TO_EDGE", "N_SPHERE_RADIUS"
FEATURES = (F1, F2, SMOOTH_F1, DISTANCE_TO_EDGE, N_SPHERE_RADIUS)
EUCLIDEAN, MANHATTAN, CHEBYCHEV, MINKOWSKI = "EUCLIDEAN", "MANHATTAN", "CHEBYCHEV", "MINKOWSKI"
METRICS = (EUCLIDEAN, MANHATTAN, CHEBYCHEV, MINKOWSKI)
MAX_DETAIL = 15.0      # svm_node_tex_voronoi: detail = clamp(detail, 0, 15)
BLOCK = 16384          # points evaluated together (tex_voronoi): 1,024, 4,096, 32,768 and all slower (measured)
START_DISTANCE = _F(8.0)   # minDistance = 8 (larger than any distance within the 3^D cells)


def _offsets(d, reach):
    """(K, D) float32 cell offsets in -reach..reach, x fastest (Cycles' loops)."""
    r = range(-reach, reach + 1)
    return np.array([t[::-1] for t in itertools.product(r, repeat=d)], _F).reshape(-1, d)


_OFFSETS = {(d, r): _offsets(d, r) for d in (1, 2, 3, 4) for r in (1, 2)}


_U32 = np.uint32
PCG_MUL, PCG_ADD = _U32(1664525), _U32(1013904223)     # hash_pcg*_i: v = v * 1664525 + 1013904223
PCG_TO_FLOAT = _F(1.0 / 2147483648.0)                   # 1 / (float)0x7FFFFFFF (= 2^-31 in float32)


def _sra16(v):
    """v >> 16 on the signed int (an arithmetic shift), as uint32 bits."""
    return (v.view(np.int32) >> np.int32(16)).view(_U32)


def hash_pcg(cell):
    """Cycles' hash_pcg2d_i / hash_pcg3d_i / hash_pcg4d_i (Jarzynski & Olano
    2020, "Hash Functions for GPU Rendering", signed as Cycles has them) of
    integer cells (D, ...) int32 -> (D, ...) uint32 in [0, 2^31)."""
    d = cell.shape[0]
    with np.errstate(over="ignore"):
        v = [c.view(_U32) * PCG_MUL + PCG_ADD for c in cell]
        for round_ in range(2):
            if round_:
                v = [x ^ _sra16(x) for x in v]          # v ^= v >> 16
            if d == 2:
                v[0] = v[0] + v[1] * PCG_MUL            # x += y 1664525; y += x 1664525
                v[1] = v[1] + v[0] * PCG_MUL
            elif d == 3:
                v[0] = v[0] + v[1] * v[2]               # x += y z; y += z x; z += x y
                v[1] = v[1] + v[2] * v[0]
                v[2] = v[2] + v[0] * v[1]
            else:
                v[0] = v[0] + v[1] * v[3]               # x += y w; y += z x; z += x y; w += y z
                v[1] = v[1] + v[2] * v[0]
                v[2] = v[2] + v[0] * v[1]
                v[3] = v[3] + v[1] * v[2]
        return np.stack([x & _U32(0x7FFFFFFF) for x in v])


def hash_to_vector(cell):
    """The feature point's offset in its cell, (D, P) float32 in [0, 1]:
    1D hash_float_to_float of the float cell; 2D-4D hash_int*_to_float* of
    the integer cell (D, P) int32, float(pcg) / 2^31."""
    if cell.shape[0] == 1:
        return _hash.hash_float_to_float(cell[0])[None]
    return hash_pcg(cell).astype(_F) * PCG_TO_FLOAT


def hash_to_color(cell):
    """The cell's colour, (P, 3) float32: 1D hash_float_to_float3 of the
    float cell; 2D hash_int3_to_float3(x, y, 0); 3D hash_int3_to_float3; 4D
    the first three of hash_int4_to_float4."""
    d = cell.shape[0]
    if d == 1:
        return _hash.hash_float_to_float3(cell[0])
    if d == 2:
        cell = np.concatenate([cell, np.zeros_like(cell[:1])])
    return np.ascontiguousarray((hash_pcg(cell)[:3].astype(_F) * PCG_TO_FLOAT).T)


def _cells(coord):
    """(the cells to hash: floor(coord) as float32 in 1D, int32 in 2D-4D
    (D, P); floor(coord) as float32; coord - floor(coord))."""
    cell = np.floor(coord)
    key = cell if coord.shape[0] == 1 else cell.astype(np.int32)
    return key, cell, coord - cell


def _mix(a, b, t):
    return a + t * (b - a)                              # mix(a, b, t) = a + t (b - a)


def distance(a, b, metric, exponent):
    """voronoi_distance of (D, P) points a, b: Euclidean |a - b|, Manhattan
    sum |a_k - b_k|, Chebychev max |a_k - b_k|, Minkowski (sum |a_k - b_k|^e)^(1/e);
    1D: |b - a| for every metric."""
    if a.shape[0] == 1:
        return np.abs(b[0] - a[0])
    diff = a - b
    if metric == EUCLIDEAN:
        s = diff[0] * diff[0]
        for k in range(1, diff.shape[0]):
            s = s + diff[k] * diff[k]                   # dot(a - b, a - b)
        return np.sqrt(s)
    diff = np.abs(diff)
    if metric == MANHATTAN:
        s = diff[0]
        for k in range(1, diff.shape[0]):
            s = s + diff[k]
        return s
    if metric == CHEBYCHEV:
        return np.max(diff, axis=0)
    s = diff[0] ** exponent
    for k in range(1, diff.shape[0]):
        s = s + diff[k] ** exponent                     # sum |a_k - b_k|^e
    return (s ** (_F(1.0) / exponent)).astype(_F)


def _euclidean(a, b):
    return distance(a, b, EUCLIDEAN, None)


class _Octave:
    """One octave's outputs: distance (P,), color (P, 3), position (D, P)."""

    def __init__(self, distance, color, position):
        self.distance, self.color, self.position = distance, color, position


def _shift(key, offset):
    """key + offset in the key's type (the cells' float32 or int32)."""
    return key + offset.astype(key.dtype)[:, None]


def _points(key, offset, randomness):
    """The feature point of cell + offset, relative to the point's cell:
    offset + hash(cell + offset) randomness, (D, P)."""
    return offset[:, None] + hash_to_vector(_shift(key, offset)) * randomness


def voronoi_f1(coord, randomness, metric, exponent):
    """voronoi_f1 at coord (D, P)."""
    key, cell, local = _cells(coord)
    best = np.full(coord.shape[1], START_DISTANCE)
    target_off = np.zeros_like(coord)
    target_pos = np.zeros_like(coord)
    for offset in _OFFSETS[(coord.shape[0], 1)]:
        pp = _points(key, offset, randomness)
        dist = distance(pp, local, metric, exponent)
        closer = dist < best
        best = np.where(closer, dist, best)
        target_off = np.where(closer, offset[:, None], target_off)
        target_pos = np.where(closer, pp, target_pos)
    return _Octave(best, hash_to_color(key + target_off.astype(key.dtype)), target_pos + cell)


def voronoi_f2(coord, randomness, metric, exponent):
    """voronoi_f2 at coord (D, P): the second nearest point."""
    key, cell, local = _cells(coord)
    d1 = np.full(coord.shape[1], START_DISTANCE)
    d2 = d1.copy()
    off1, pos1 = np.zeros_like(coord), np.zeros_like(coord)
    off2, pos2 = np.zeros_like(coord), np.zeros_like(coord)
    for offset in _OFFSETS[(coord.shape[0], 1)]:
        pp = _points(key, offset, randomness)
        dist = distance(pp, local, metric, exponent)
        first = dist < d1
        second = ~first & (dist < d2)
        o = np.broadcast_to(offset[:, None], coord.shape)
        d2 = np.where(first, d1, np.where(second, dist, d2))
        off2 = np.where(first, off1, np.where(second, o, off2))
        pos2 = np.where(first, pos1, np.where(second, pp, pos2))
        d1 = np.where(first, dist, d1)
        off1 = np.where(first, o, off1)
        pos1 = np.where(first, pp, pos1)
    return _Octave(d2, hash_to_color(key + off2.astype(key.dtype)), pos2 + cell)


def _smoothstep(x):
    """smoothstep(0, 1, x): 0 below 0, 1 from 1, else (3 - 2t) t^2."""
    t = np.clip(x, _F(0.0), _F(1.0))
    return np.where(x < 0, _F(0.0), np.where(x >= 1, _F(1.0), (_F(3.0) - _F(2.0) * t) * (t * t)))


def voronoi_smooth_f1(coord, randomness, smoothness, metric, exponent):
    """voronoi_smooth_f1 at coord (D, P) over the 5^D cells:
    h = smoothstep(0.5 + 0.5 (d_s - d) / s), d_s = mix(d_s, d, h) - s h (1 - h);
    the colour and position mixed by h less that correction / (1 + 3 s)."""
    key, cell, local = _cells(coord)
    n = coord.shape[1]
    d = coord.shape[0]
    sd = np.full(n, START_DISTANCE)
    scol = np.zeros((3, n), _F)
    spos = np.zeros_like(coord)
    for offset in _OFFSETS[(d, 2)]:
        k = _shift(key, offset)
        if d >= 3:
            # (3D, 4D: the colour is the first three of the same PCG hash as the point's offset)
            vec = hash_pcg(k).astype(_F) * PCG_TO_FLOAT
            colour = vec[:3]
        else:
            vec = hash_to_vector(k)
            colour = hash_to_color(k).T
        pp = offset[:, None] + vec * randomness
        dist = distance(pp, local, metric, exponent)
        h = _smoothstep(_F(0.5) + _F(0.5) * (sd - dist) / smoothness)
        correction = smoothness * h * (_F(1.0) - h)
        sd = _mix(sd, dist, h) - correction
        correction = correction / (_F(1.0) + _F(3.0) * smoothness)
        scol = _mix(scol, colour, h) - correction
        spos = _mix(spos, pp, h) - correction
    return _Octave(sd, np.ascontiguousarray(scol.T), cell + spos)


def voronoi_distance_to_edge(coord, randomness):
    """voronoi_distance_to_edge at coord (D, P)."""
    key, cell, local = _cells(coord)
    d = coord.shape[0]
    if d == 1:
        x, loc = cell[0], local[0]
        h = _hash.hash_float_to_float
        mid = h(x) * randomness
        left = _F(-1.0) + h(x - _F(1.0)) * randomness
        right = _F(1.0) + h(x + _F(1.0)) * randomness
        return np.minimum(np.abs((mid + left) / _F(2.0) - loc), np.abs((mid + right) / _F(2.0) - loc))
    offsets = _OFFSETS[(d, 1)]
    vectors = [_points(key, o, randomness) - local for o in offsets]       # vectorToPoint per cell
    best = np.full(coord.shape[1], START_DISTANCE)
    closest = np.zeros_like(coord)
    for v in vectors:
        dd = _dot(v, v)
        closer = dd < best
        best = np.where(closer, dd, best)
        closest = np.where(closer, v, closest)
    edge = np.full(coord.shape[1], START_DISTANCE)
    for v in vectors:
        perp = v - closest
        pp = _dot(perp, perp)
        far = pp > _F(0.0001)
        length = np.sqrt(np.where(far, pp, _F(1.0)))
        to_edge = _dot((closest + v) / _F(2.0), perp / length)      # dot((c + v) / 2, normalize(v - c))
        edge = np.where(far, np.minimum(edge, to_edge), edge)
    return edge


def _dot(a, b):
    s = a[0] * b[0]
    for k in range(1, a.shape[0]):
        s = s + a[k] * b[k]
    return s


def voronoi_n_sphere_radius(coord, randomness):
    """voronoi_n_sphere_radius at coord (D, P): half the (Euclidean)
    distance from the nearest point to the nearest of the points in the
    3^D - 1 cells around its own cell."""
    key, cell, local = _cells(coord)
    d = coord.shape[0]
    n = coord.shape[1]
    best = np.full(n, START_DISTANCE)
    closest = np.zeros_like(coord)
    closest_off = np.zeros_like(coord)
    offsets = _OFFSETS[(d, 1)]
    for offset in offsets:
        pp = _points(key, offset, randomness)
        dist = _euclidean(pp, local)
        closer = dist < best
        best = np.where(closer, dist, best)
        closest = np.where(closer, pp, closest)
        closest_off = np.where(closer, offset[:, None], closest_off)
    best = np.full(n, START_DISTANCE)
    nearest = np.zeros_like(coord)
    for offset in offsets:
        if not offset.any():
            continue
        cell_off = offset[:, None] + closest_off
        pp = cell_off + hash_to_vector(key + cell_off.astype(key.dtype)) * randomness
        dist = _euclidean(closest, pp)
        closer = dist < best
        best = np.where(closer, dist, best)
        nearest = np.where(closer, pp, nearest)
    return _euclidean(nearest, closest) / _F(2.0)


def _feature(coord, feature, randomness, smoothness, metric, exponent):
    if feature == F1:
        return voronoi_f1(coord, randomness, metric, exponent)
    if feature == SMOOTH_F1:
        return voronoi_smooth_f1(coord, randomness, smoothness, metric, exponent)
    return voronoi_f2(coord, randomness, metric, exponent)


def _safe_divide(a, b):
    return np.where(b != 0, a / np.where(b != 0, b, _F(1.0)), _F(0.0)).astype(_F)   # b != 0 ? a / b : 0


def fractal_voronoi(coord, feature, scale, detail, roughness, lacunarity, smoothness, exponent, randomness,
                    max_distance, normalize, metric):
    """fractal_voronoi_x_fx: octaves i <= ceil(detail) of the feature at
    coord l^i; whole octaves (i <= detail) add distance and colour times
    r^i and mix the position / l^i by r^i, the last (fractional) one by its
    remainder; Detail, Roughness or Lacunarity 0: the first octave alone.
    Normalize: distance / (sum of amplitudes x max_distance), colour / sum.
    Returns (distance (P,), colour (P, 3), position (D, P) / scale)."""
    n = coord.shape[1]
    zero = (detail == 0) | (roughness == 0) | (lacunarity == 0)
    zero = np.broadcast_to(zero, (n,))
    top = int(np.max(np.ceil(detail)))
    amplitude = np.ones(n, _F)
    max_amp = np.zeros(n, _F)
    octave_scale = np.ones(n, _F)
    dist, colour, pos = np.zeros(n, _F), np.zeros((n, 3), _F), np.zeros_like(coord)
    remainder = np.broadcast_to(detail - np.floor(detail), (n,)).astype(_F)
    for i in range(top + 1):
        octave = _feature(coord * octave_scale, feature, randomness, smoothness, metric, exponent)
        if i == 0:
            dist = np.where(zero, octave.distance, dist)
            colour = np.where(zero[:, None], octave.color, colour)
            pos = np.where(zero, octave.position, pos)
            max_amp = np.where(zero, _F(1.0), max_amp)
        whole = ~zero & (i <= detail)
        frac = ~zero & ~(i <= detail) & (i <= np.ceil(detail)) & (remainder != 0)
        scaled = octave.position / octave_scale
        # whole octave: sums += octave x amplitude, position = mix(position, octave / scale, amplitude)
        w_dist = dist + octave.distance * amplitude
        w_col = colour + octave.color * amplitude[:, None]
        w_pos = _mix(pos, scaled, amplitude)
        # the fractional one: each mixed towards it by the remainder
        f_amp = _mix(max_amp, max_amp + amplitude, remainder)
        f_dist = _mix(dist, w_dist, remainder)
        f_col = _mix(colour, w_col, np.reshape(remainder, (-1, 1)))
        f_pos = _mix(pos, w_pos, remainder)
        max_amp = np.where(whole, max_amp + amplitude, np.where(frac, f_amp, max_amp))
        dist = np.where(whole, w_dist, np.where(frac, f_dist, dist))
        colour = np.where(whole[:, None], w_col, np.where(frac[:, None], f_col, colour))
        pos = np.where(whole, w_pos, np.where(frac, f_pos, pos))
        octave_scale = np.where(whole, octave_scale * lacunarity, octave_scale)
        amplitude = np.where(whole, amplitude * roughness, amplitude)
    if normalize:
        dist = dist / (max_amp * max_distance)
        colour = colour / max_amp[:, None]
    return dist.astype(_F), colour.astype(_F), _safe_divide(pos, scale)


def fractal_distance_to_edge(coord, detail, roughness, lacunarity, randomness, normalize):
    """fractal_voronoi_distance_to_edge: distance = mix(distance,
    min(distance, octave / l^i), r^i) over the octaves, the last by its
    remainder; Normalize: / the same mix of (0.5 + 0.5 randomness) / l^i."""
    n = coord.shape[1]
    zero = np.broadcast_to((detail == 0) | (roughness == 0) | (lacunarity == 0), (n,))
    top = int(np.max(np.ceil(detail)))
    base = _F(0.5) + _F(0.5) * randomness
    amplitude = np.ones(n, _F)
    max_amp = np.broadcast_to(base, (n,)).astype(_F)
    octave_scale = np.ones(n, _F)
    dist = np.full(n, START_DISTANCE)
    remainder = (detail - np.floor(detail)).astype(_F)
    for i in range(top + 1):
        od = voronoi_distance_to_edge(coord * octave_scale, randomness)
        if i == 0:
            dist = np.where(zero, od, dist)
        whole = ~zero & (i <= detail)
        frac = ~zero & ~(i <= detail) & (i <= np.ceil(detail)) & (remainder != 0)
        lerp_amp = _mix(max_amp, base / octave_scale, amplitude)
        lerp_dist = _mix(dist, np.minimum(dist, od / octave_scale), amplitude)
        max_amp = np.where(whole, lerp_amp, np.where(frac, _mix(max_amp, lerp_amp, remainder), max_amp))
        dist = np.where(whole, lerp_dist, np.where(frac, _mix(dist, np.minimum(dist, lerp_dist), remainder), dist))
        octave_scale = np.where(whole, octave_scale * lacunarity, octave_scale)
        amplitude = np.where(whole, amplitude * roughness, amplitude)
    if normalize:
        dist = dist / max_amp
    return dist.astype(_F)


def tex_voronoi(vector, w, scale, detail, roughness, lacunarity, smoothness, exponent, randomness, dimensions,
                feature=F1, metric=EUCLIDEAN, normalize=False):
    """svm_node_tex_voronoi: vector (P, 3), w and the settings (P,) or
    floats. Detail clamped to [0, 15], roughness and randomness to [0, 1],
    smoothness to s / 2 in [0, 0.5]; vector and w times scale; coordinates
    w (1D), (x, y), (x, y, z), (x, y, z, w). Returns (Distance (P,), Color
    (P, 3), Position (P, 3), W (P,), Radius (P,)); the outputs a feature
    does not write are 0, as Cycles'."""
    scale, w, lacunarity, exponent = (node_setting(x) for x in (scale, w, lacunarity, exponent))
    detail = np.clip(node_setting(detail), _F(0.0), _F(MAX_DETAIL))
    roughness = np.clip(node_setting(roughness), _F(0.0), _F(1.0))
    randomness = np.clip(node_setting(randomness), _F(0.0), _F(1.0))
    smoothness = np.clip(node_setting(smoothness) / _F(2.0), _F(0.0), _F(0.5))
    vector = np.asarray(vector, _F) * (scale[:, None] if np.ndim(scale) else scale)
    n = vector.shape[0]
    w = np.broadcast_to(np.asarray(w, _F) * scale, (n,))
    d = int(dimensions)
    coord = {1: w[None], 2: vector[:, :2].T, 3: vector[:, :3].T,
             4: np.concatenate([vector[:, :3].T, w[None]])}[d]
    coord = np.ascontiguousarray(coord, _F)
    out_dist, out_col = np.zeros(n, _F), np.zeros((n, 3), _F)
    out_pos, out_w, out_radius = np.zeros((n, 3), _F), np.zeros(n, _F), np.zeros(n, _F)
    settings = (scale, detail, roughness, lacunarity, smoothness, exponent, randomness)
    if feature not in (DISTANCE_TO_EDGE, N_SPHERE_RADIUS):
        v = np.broadcast_to(_F(0.5) + _F(0.5) * randomness, (d, np.size(randomness)))
        # max_distance: the metric's distance of (0.5 + 0.5 randomness) in every axis (x 2 for F2)
        max_distance = (v[0] if d == 1 else distance(v, np.zeros_like(v), metric, exponent)) \
            * _F(2.0 if feature == F2 else 1.0)
        max_distance = max_distance if np.size(max_distance) > 1 else _F(np.ravel(max_distance)[0])
    for s in range(0, n, BLOCK):
        rows = slice(s, s + BLOCK)
        sc, de, ro, la, sm, ex, ra = (x[rows] if isinstance(x, np.ndarray) else x for x in settings)
        c = coord[:, rows]
        if feature == DISTANCE_TO_EDGE:
            out_dist[rows] = fractal_distance_to_edge(c, de, ro, la, ra, normalize)
        elif feature == N_SPHERE_RADIUS:
            out_radius[rows] = voronoi_n_sphere_radius(c, ra)
        else:
            md = max_distance[rows] if isinstance(max_distance, np.ndarray) else max_distance
            dist, col, pos = fractal_voronoi(c, feature, sc, de, ro, la, sm, ex, ra, md, normalize, metric)
            out_dist[rows], out_col[rows] = dist, col
            if d == 1:
                out_w[rows] = pos[0]                     # voronoi_position(float): (0, 0, 0, coord)
            else:
                out_pos[rows, :min(d, 3)] = pos[:3].T
                if d == 4:
                    out_w[rows] = pos[3]
    return out_dist, out_col, out_pos, out_w, out_radius
