"""Cycles' Gabor Texture (kernel/svm/gabor.h: svm_node_tex_gabor),
vectorised over points in float32: sparse Gabor convolution noise (Lagae
et al. 2009) with a constant 8 impulses per cell and Bernoulli weights
(Tavernier et al. 2019), in the phasor form (Tricard et al. 2019).

For the point x = Vector * Scale, the 3^d cells c around floor(x) (d = 2:
the x, y of the vector; 3), each of IMPULSES impulses i with, from
Jenkins' hash of the cell's float coordinates and 3i + k (util/hash.h):
a centre u_i in the cell (k = 1), a weight w_i = +-1 (k = 2) and, for an
isotropic noise, a random orientation (k = 0). With p = x - c - u_i and
|p| < 1 the kernel is the windowed Gaussian times the phasor

    g(p) = e^{-pi |p|^2} (1/2 + 1/2 cos(pi |p|^2)) e^{i 2 pi f <p, omega>}

(f = max(Frequency, 0.001); omega = (cos t, sin t) with t = Orientation +
(h - 1/2) pi (1 - Anisotropy) in 2D, the normalised 3D Orientation turned
in spherical coordinates by pi h (1 - Anisotropy) in 3D), and the noise
the sum phi = sum_c sum_i w_i g(p). With sigma = sqrt(8 * 1/2 * I) (I = 1/4 in
2D, 1 / (4 sqrt 2) in 3D):

    Value = Im(phi) / (6 sigma) / 2 + 1/2
    Phase = (atan2(Im phi, Re phi) + pi) / (2 pi)
    Intensity = |phi| / (6 sigma)

An orientation along +-Z with Anisotropy < 1 is NaN in Cycles (the
azimuth's acos(0 / 0)); here its azimuth is 0 (a pole's azimuth is
arbitrary). The hashes depend on the cell only: each block's distinct cells are hashed
once (np.unique of their keys) and gathered per point. Cells and impulses
are summed in Cycles' order (z, y, x outer to inner; impulses in order).

Shapes: vectors (P, 3) float32; settings (P,) float32 or floats, the 3D
orientation (P, 3) or (3,). Returns Value, Phase, Intensity, each (P,).
"""

from __future__ import annotations

import numpy as np

from . import hash as _hash

_F = np.float32
IMPULSES = 8
BLOCK = 8192           # points evaluated together
_PI = _F(np.pi)
_SIGMA = {2: np.sqrt(_F(IMPULSES) * _F(0.5) * _F(0.25)).astype(_F),
          3: np.sqrt(_F(IMPULSES) * _F(0.5) * (_F(1.0) / (_F(4.0) * _F(np.sqrt(2.0))))).astype(_F)}


def _offsets(d):
    """(3^d, d) float32 cell offsets, x fastest (Cycles' loops)."""
    axes = np.meshgrid(*([np.arange(-1, 2)] * d), indexing="ij")      # [z][y][x] or [y][x]
    return np.stack([a.ravel() for a in reversed(axes)], axis=1).astype(_F)


def _impulses(cells, d):
    """Per distinct cell (U, d) float32: centres (U, 8, d), weights (U, 8),
    the random orientation hashes (U, 8) in 2D, (U, 8, 2) in 3D."""
    u = cells.shape[0]
    keys = [np.repeat(cells[:, k], IMPULSES) for k in range(d)]
    imp = np.tile(np.arange(IMPULSES, dtype=_F) * _F(3.0), u)
    seeds = [imp, imp + _F(1.0), imp + _F(2.0)]         # orientation, centre, weight (i * 3 + k)
    if d == 2:
        x, y = keys
        orient = _hash.hash_float_to_float(x, y, seeds[0])
        centre = np.stack([_hash.hash_float_to_float(x, y, seeds[1]),           # hash_float3_to_float2:
                           _hash.hash_float_to_float(seeds[1], x, y)], axis=1)   # (h(x,y,z), h(z,x,y))
        weight = _hash.hash_float_to_float(x, y, seeds[2])
        orient = orient.reshape(u, IMPULSES)
    else:
        x, y, z = keys
        s = seeds[0]
        orient = np.stack([_hash.hash_float_to_float(x, y, z, s),              # hash_float4_to_float2:
                           _hash.hash_float_to_float(z, x, s, y)], axis=1)      # (h(x,y,z,w), h(z,x,w,y))
        centre = _hash.hash_float_to_float3(x, y, z, seeds[1])
        weight = _hash.hash_float_to_float(x, y, z, seeds[2])
        orient = orient.reshape(u, IMPULSES, 2)
    sign = np.where(weight < _F(0.5), _F(-1.0), _F(1.0)).reshape(u, IMPULSES)
    return centre.reshape(u, IMPULSES, d), sign, orient


def _cell_keys(cells):
    """(N,) int64 keys of integer-valued float cells (N, d), |c| < 2^20."""
    c = cells.astype(np.int64) + (1 << 20)
    key = c[:, 0]
    for k in range(1, cells.shape[1]):
        key = (key << 21) | c[:, k]
    return key


def _dot(a, b):
    """(...) float32 a.x b.x + a.y b.y (+ a.z b.z), Cycles' order."""
    out = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return out + a[..., 2] * b[..., 2] if a.shape[-1] == 3 else out


def _kernel(p, d2, frequency, omega):
    """The windowed Gaussian phasor of compute_2d/3d_gabor_kernel at the
    offsets p (M, d), |p|^2 = d2 (M,): (envelope, cos, sin), each (M,)."""
    hann = _F(0.5) + _F(0.5) * np.cos(_PI * d2)                       # 1/2 + 1/2 cos(pi |p|^2)
    envelope = np.exp(-_PI * d2) * hann                                # e^{-pi |p|^2} hann
    angle = _F(2.0) * _PI * _dot(p, frequency[:, None] * omega)      # 2 pi <p, f omega>
    return envelope, np.cos(angle), np.sin(angle)


def _orientation_3d(base, isotropy, hashed):
    """compute_3d_orientation: the base (P, 3) turned by pi h isotropy in
    spherical coordinates (hashed (P, 2)); the base where isotropy is 0."""
    with np.errstate(invalid="ignore", divide="ignore"):
        inclination = np.arccos(base[:, 2])
        xy = np.sqrt(base[:, 0] * base[:, 0] + base[:, 1] * base[:, 1])
        azimuth = np.where(base[:, 1] < 0, _F(-1.0), _F(1.0)) * np.arccos(base[:, 0] / xy)
        # (an orientation along +-Z: Cycles' acos(0 / 0) is NaN there, its image NaN; the
        # azimuth of a pole is arbitrary: 0 here)
        azimuth = np.where(xy > 0, azimuth, _F(0.0))
        angles = hashed * _PI
        inclination = inclination + angles[:, 0] * isotropy
        azimuth = azimuth + angles[:, 1] * isotropy
        turned = np.stack([np.sin(inclination) * np.cos(azimuth), np.sin(inclination) * np.sin(azimuth),
                           np.cos(inclination)], axis=1).astype(_F)
    return np.where((isotropy == 0)[:, None], base, turned)


def gabor_phasor(coords, frequency, isotropy, orientation, d):
    """(P, 2) float32 phasor sum (Re, Im) of compute_2d/3d_gabor_noise at
    coords (P, d); orientation (P,) radians in 2D, (P, 3) unit in 3D."""
    n = coords.shape[0]
    cell = np.floor(coords).astype(_F)
    local = (coords - cell).astype(_F)
    offsets = _offsets(d)
    all_cells = (cell[:, None, :] + offsets[None]).reshape(-1, d)
    keys, first, inverse = np.unique(_cell_keys(all_cells), return_index=True, return_inverse=True)
    centres, signs, orients = _impulses(all_cells[first], d)
    inverse = inverse.reshape(n, len(offsets))
    re = np.zeros(n, _F)
    im = np.zeros(n, _F)
    for o, offset in enumerate(offsets):
        at = inverse[:, o]
        p = ((local - offset)[:, None, :] - centres[at]).astype(_F)      # (n, 8, d): x - c - u_i
        d2 = _dot(p, p)
        # (the kernel is 0 beyond unit distance: only about 1 in 6 impulses is evaluated)
        near, imp = np.nonzero(d2 < _F(1.0))
        if d == 2:
            t = orientation[near] + (orients[at[near], imp] - _F(0.5)) * _PI * isotropy[near]
            omega = np.stack([np.cos(t), np.sin(t)], axis=1).astype(_F)
        else:
            omega = _orientation_3d(orientation[near], isotropy[near], orients[at[near], imp])
        envelope, c, s = _kernel(p[near, imp], d2[near, imp], frequency[near], omega)
        w = (signs[at[near], imp] * envelope).astype(_F)
        cre = np.zeros((n, IMPULSES), _F)
        cim = np.zeros((n, IMPULSES), _F)
        cre[near, imp] = w * c
        cim[near, imp] = w * s
        # (summed in Cycles' order: the cell's impulses in turn, then the cell)
        cell_re, cell_im = cre[:, 0].copy(), cim[:, 0].copy()
        for i in range(1, IMPULSES):
            cell_re += cre[:, i]
            cell_im += cim[:, i]
        re += cell_re
        im += cell_im
    return re, im


def tex_gabor(vector, scale, frequency, anisotropy, orientation_2d, orientation_3d, dimensions=2):
    """Value, Phase, Intensity (each (P,) float32) of svm_node_tex_gabor
    (dimensions 2: the vector's x, y; 3)."""
    v = np.asarray(vector, _F)
    n = v.shape[0]
    full = lambda x: np.broadcast_to(np.asarray(x, _F), (n,)).astype(_F)          # noqa: E731
    scale, frequency, anisotropy, orientation_2d = (full(x) for x in (scale, frequency, anisotropy, orientation_2d))
    o3 = np.broadcast_to(np.asarray(orientation_3d, _F), (n, 3)).astype(_F)
    co = (v * scale[:, None]).astype(_F)
    isotropy = (_F(1.0) - np.clip(anisotropy, _F(0.0), _F(1.0))).astype(_F)
    frequency = np.maximum(_F(0.001), frequency)
    d = int(dimensions)
    if d not in (2, 3):
        raise ValueError(f"Gabor dimensions: 2 or 3, got {dimensions!r}")
    if d == 3:
        length = np.sqrt(_dot(o3, o3))
        o3 = np.where(length[:, None] > 0, o3 / np.where(length > 0, length, 1)[:, None], 0).astype(_F)
    re = np.empty(n, _F)
    im = np.empty(n, _F)
    for s in range(0, n, BLOCK):
        b = slice(s, s + BLOCK)
        re[b], im[b] = gabor_phasor(co[b, :d], frequency[b], isotropy[b],
                                    orientation_2d[b] if d == 2 else o3[b], d)
    norm = _F(6.0) * _SIGMA[d]                                                      # 6 sigma
    value = (im / norm) * _F(0.5) + _F(0.5)
    phase = (np.arctan2(im, re) + _PI) / (_F(2.0) * _PI)
    intensity = np.sqrt(re * re + im * im) / norm
    return value.astype(_F), phase.astype(_F), intensity.astype(_F)
