"""The material term M and the unshadowed light term M*G, shared by the
Lightcuts renderer and the exact reference renderer: the one place where a
light's contribution at a shading point is computed.

Model (Walter et al. 2005, sec. 2, eq. 1):

    L_i(x, wo) = M_i(x, wo) * G_i(x) * V_i(x) * I_i

Material (docs/ARCHITECTURE.md, "Materials"): diffuse + normalised modified
Phong,

    f(wi, wo) = rho_d / pi + rho_s * (n + 2) / (2 pi) * max(0, dot(r, wi))^n
    M         = f * max(0, dot(n_s, wi))

with r the mirror of wo about the shading normal n_s; or, at points with a
GGX lobe (``ShadingPoints.ggx``: the node programs' glossy closures,
microfacet.py), diffuse + the GGX microfacet lobe as Cycles evaluates it,

    M = rho_d / pi max(0, dot(n_s, wi)) + F(wi.h) D(h) G2 / (4 dot(n_s, wo))

(``ggx_mg``: h the half vector, G2 the height-correlated Smith term, F the
point's Fresnel form with its multiscatter weight).

Geometric term per light kind (docs/ARCHITECTURE.md, "Lights"):
    omni        G = spot(wi) / d^2   (Cycles' smoothstep spot cone)
    oriented    G = max(0, dot(n_l, -wi)) / d^2
    directional G = 1, wi = the light's direction

Everything is vectorised over R (point, light) pairs and computed in float32.
The light-to-point vector is formed as ``light_position - point_position`` in
float32, exactly as ``bounds.py`` forms its box, so that the bounds can be
proved conservative in floating point (see bounds.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .sphere_lights import apply_factors as apply_sphere_factors, inside_disk, reach_table, soft_falloff_rays

# Rec. 709 luminance weights, Y = 0.2126 R + 0.7152 G + 0.0722 B (the one
# home of these numbers: docs/ARCHITECTURE.md, "Conventions"), in float64
# and rounded to float32 (for float32 arrays).
LUMINANCE64 = np.array([0.2126, 0.7152, 0.0722])
LUMINANCE = LUMINANCE64.astype(np.float32)


INV_PI = np.float32(1.0 / np.pi)
INV_2PI = np.float32(0.5 / np.pi)
ONE = np.float32(1)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance over the last axis: (..., 3) -> (...), in rgb's
    float type (float32 unless float64). Weighted column sums, not a matrix
    product: a BLAS gemv may start BLAS threads that spin on the cores the
    render threads need (measured: 12% more CPU for a render)."""
    rgb = np.asarray(rgb)
    weights = LUMINANCE.astype(np.float64) if rgb.dtype == np.float64 else LUMINANCE
    out = rgb[..., 0] * weights[0]
    out += rgb[..., 1] * weights[1]
    out += rgb[..., 2] * weights[2]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product (R,3),(R,3) -> (R,) (column arithmetic: ~1.5x
    faster than einsum for (R,3) float32)."""
    out = a[:, 0] * b[:, 0]
    out += a[:, 1] * b[:, 1]
    out += a[:, 2] * b[:, 2]
    return out


def scale_rows(a: np.ndarray, s: np.ndarray) -> np.ndarray:
    """a (R,3) *= s (R,) in place, column by column (``a *= s[:, None]``
    makes numpy loop over rows of 3: ~2x slower). Returns a."""
    for k in range(a.shape[1]):
        col = a[:, k]
        np.multiply(col, s, out=col)
    return a


def orthonormal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (t, b) completing the unit vectors n (R,3) to a
    right-handed orthonormal frame (t, b, n); each (R,3) float32.

    Duff et al. 2017, "Building an Orthonormal Basis, Revisited" (JCGT 6(1)),
    listing 3: branchless, no division by ~0.
    """
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    sign = np.copysign(np.float32(1), nz)
    a = -1 / (sign + nz)
    b = nx * ny * a
    t = np.empty_like(n)
    t[:, 0] = 1 + sign * nx * nx * a
    t[:, 1] = sign * b
    t[:, 2] = -sign * nx
    bb = np.empty_like(n)
    bb[:, 0] = b
    bb[:, 1] = sign + ny * ny * a
    bb[:, 2] = -ny
    return t, bb


def _frame(z: np.ndarray) -> np.ndarray:
    """(P,3,3) rows t, b, z of the Duff et al. frame about unit z (P,3)."""
    f = np.empty((z.shape[0], 3, 3), np.float32)
    f[:, 2] = z
    f[:, 0], f[:, 1] = orthonormal_basis(f[:, 2])
    return f


def take(a: np.ndarray, idx) -> np.ndarray:
    """Rows ``idx`` of a (np.take along axis 0: several times faster than
    fancy indexing for (N,3) arrays); ``a`` itself (not a copy: never write
    to the result in place) when idx is None."""
    return a if idx is None else np.take(a, idx, axis=0)


def powf(c: np.ndarray, n: np.ndarray) -> np.ndarray:
    """c**n for c in [0, 1], n >= 0, float32, as exp(n log c) (np.power on
    float32 is ~20x slower); 0**0 = 1, 0**n = 0 for n > 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.log(c)
        v *= n
    np.exp(v, out=v)
    zero_exp = n == 0
    if zero_exp.any():
        v[zero_exp] = 1
    return v


@dataclasses.dataclass
class ShadingPoints:
    """P shading points (structure of arrays, float32, C-contiguous).

    position   (P,3) world-space hit point x.
    normal     (P,3) unit shading normal, flipped to the viewer's side.
    geo_normal (P,3) unit geometric normal, flipped to the viewer's side
               (shadow-ray origin offsets).
    wo         (P,3) unit direction towards the viewer.
    diffuse    (P,3) rho_d.
    specular   (P,3) rho_s.
    exponent   (P,)  Phong exponent n >= 0.
    smooth_normal (P,3) or None: the interpolated normal before a normal or
               bump map (flipped like ``normal``); where it differs from
               ``normal`` the diffuse lobe is weighted by Cycles' bump
               shadowing term (``bump_shadowing``). None: no point is mapped.
    object     (P,) int32 or None: the object of each point (Scene.tri_object),
               for light linking (lightsets.py); None: every light lights it.
    ggx        (P,14) or None: GGX lobes (microfacet.py), columns [a2, eta,
               A (3), B (3), C (3), E (3)]; a row with a2 > 0 is a GGX lobe
               of Fresnel factor F(c) = A + B (1-c)^5 + C F_d(c, eta) - E c
               (1-c)^6 (the multiscatter weight folded in; E >= 0), and its
               ``specular`` is the bound of F, A+ + B+ + C+ (the glossy flag, blocks' bounds and
               path weights read it; the per-pair bounds use the tighter
               bounds.ggx_fresnel_bound) and its ``exponent`` is not used. None:
               every glossy lobe is Phong.

    Derived arrays are computed lazily and cached: ``mirror`` (P,3), the
    mirror direction r = 2 dot(n, wo) n - wo; ``frame_normal`` and
    ``frame_mirror`` (P,3,3), the rows (t, b, z) of orthonormal frames about
    z = n and z = r (for the box trick in bounds.py; ``frame_back`` about
    z = -wo); ``glossy`` (P,) bool,
    rho_s > 0 in some channel.
    """

    position: np.ndarray
    normal: np.ndarray
    geo_normal: np.ndarray
    wo: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    exponent: np.ndarray
    smooth_normal: np.ndarray | None = None
    object: np.ndarray | None = None
    ggx: np.ndarray | None = None
    _mirror: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    _frame_n: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    _frame_r: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    _glossy: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    # eval_mg's per-point tables (_point_tables), built on first use
    _mg_tables: tuple | None = dataclasses.field(default=None, repr=False, compare=False)

    _ARRAYS = ("position", "normal", "geo_normal", "wo", "diffuse", "specular", "exponent")

    def __post_init__(self):
        for name in self._ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.float32))
        if self.smooth_normal is not None:
            self.smooth_normal = np.ascontiguousarray(self.smooth_normal, dtype=np.float32)
        if self.ggx is not None:
            self.ggx = np.ascontiguousarray(self.ggx, dtype=np.float32)
            if not (self.ggx[:, 0] > 0).any():
                self.ggx = None

    @property
    def ggx_lobe(self) -> np.ndarray | None:
        """(P,) bool: the point's glossy lobe is GGX (None: no GGX point)."""
        if self.ggx is None:
            return None
        m = getattr(self, "_ggx_lobe", None)
        if m is None or m.shape[0] != self.normal.shape[0]:
            m = (self.ggx[:, 0] > 0) & self.glossy
            self._ggx_lobe = m
        return m

    @property
    def phong(self) -> np.ndarray:
        """(P,) bool: the point has a glossy Phong lobe."""
        g = self.ggx_lobe
        return self.glossy if g is None else self.glossy & ~g

    def scaled(self, weight: np.ndarray) -> "ShadingPoints":
        """The points with rho_d, rho_s and the GGX Fresnel coefficients
        multiplied by weight (P,3) (a specular path's throughput)."""
        w = np.asarray(weight, np.float32)
        ggx = None
        if self.ggx is not None:
            ggx = self.ggx.copy()
            for k in (2, 5, 8, 11):
                ggx[:, k:k + 3] *= w
        return ShadingPoints(self.position, self.normal, self.geo_normal, self.wo, self.diffuse * w,
                             self.specular * w, self.exponent, smooth_normal=self.smooth_normal, object=self.object,
                             ggx=ggx)

    @property
    def mapped(self) -> np.ndarray | None:
        """(P,) bool: the shading normal differs from the smooth normal (None
        when there is no smooth normal)."""
        if self.smooth_normal is None:
            return None
        m = getattr(self, "_mapped", None)
        if m is None or m.shape[0] != self.normal.shape[0]:
            m = np.any(self.smooth_normal != self.normal, axis=1)
            self._mapped = m
        return m

    def __len__(self) -> int:
        return int(self.position.shape[0])

    @property
    def mirror(self) -> np.ndarray:
        """(P,3) r = 2 dot(n, wo) n - wo, the mirror of wo about n."""
        if self._mirror is None:
            n = self.normal
            r = (2 * _dot(n, self.wo))[:, None] * n
            r -= self.wo
            self._mirror = r
        return self._mirror

    @property
    def glossy(self) -> np.ndarray:
        """(P,) bool: the point has a glossy lobe (rho_s > 0 in some channel)."""
        if self._glossy is None:
            self._glossy = self.specular.max(axis=1) > 0
        return self._glossy

    @property
    def frame_normal(self) -> np.ndarray:
        """(P,3,3) float32 rows t, b, n: orthonormal frame about the normal."""
        if self._frame_n is None:
            self._frame_n = _frame(self.normal)
        return self._frame_n

    @property
    def frame_mirror(self) -> np.ndarray:
        """(P,3,3) float32 rows t, b, r: orthonormal frame about the mirror
        direction."""
        if self._frame_r is None:
            self._frame_r = _frame(self.mirror)
        return self._frame_r

    @property
    def frame_back(self) -> np.ndarray:
        """(P,3,3) float32 rows t, b, -wo: orthonormal frame about the
        direction away from the viewer (the GGX Fresnel bound, bounds.py)."""
        f = getattr(self, "_frame_b", None)
        if f is None or f.shape[0] != self.wo.shape[0]:
            f = _frame(-self.wo)
            self._frame_b = f
        return f

    def take(self, idx) -> "ShadingPoints":
        """The subset (or gather with repeats) ``idx`` (index array or
        boolean mask) as a new ShadingPoints; cached derived arrays follow."""
        out = ShadingPoints(*(getattr(self, name)[idx] for name in self._ARRAYS),
                            smooth_normal=None if self.smooth_normal is None else self.smooth_normal[idx],
                            object=None if self.object is None else self.object[idx],
                            ggx=None if self.ggx is None else self.ggx[idx])
        if self._mirror is not None:
            out._mirror = self._mirror[idx]
        if self._frame_n is not None:
            out._frame_n = self._frame_n[idx]
        if self._frame_r is not None:
            out._frame_r = self._frame_r[idx]
        if self._glossy is not None:
            out._glossy = self._glossy[idx]
        return out

    @classmethod
    def empty(cls) -> "ShadingPoints":
        z3 = np.zeros((0, 3), np.float32)
        return cls(z3, z3, z3, z3, z3, z3, np.zeros(0, np.float32))


def _light_array(lights, name: str) -> np.ndarray:
    """lights is a Scene (or any object with the Scene's light fields) or a
    mapping of those field names to arrays."""
    if isinstance(lights, dict):
        return lights[name]
    return getattr(lights, name)


def _light_scalar(lights, name: str, default):
    """A scalar field of the lights (Scene or mapping), ``default`` if absent."""
    return lights.get(name, default) if isinstance(lights, dict) else getattr(lights, name, default)


def _vpl_start(lights):
    """Index of the first VPL among the oriented lights (Scene.n_vpl), or
    None when the lights hold no VPLs."""
    n_vpl = int(_light_scalar(lights, "n_vpl", 0))
    if n_vpl <= 0:
        return None
    return _light_array(lights, "oriented_position").shape[0] - n_vpl


def vpl_rows(lights, light_idx):
    """Indices (V,) of the rows of oriented ``light_idx`` that are VPLs, or
    None when there are none."""
    start = _vpl_start(lights)
    if start is None:
        return None
    v = np.flatnonzero(light_idx >= start)
    return v if v.size else None


def vpl_clamp(lights):
    """(first VPL index among the oriented lights, 1 / d_min^2) when the
    lights hold clamped VPLs (Scene.n_vpl > 0, Scene.vpl_clamp > 0), else None."""
    start = _vpl_start(lights)
    d_min = float(_light_scalar(lights, "vpl_clamp", 0.0))
    if start is None or d_min <= 0:
        return None
    return start, np.float32(1.0 / (d_min * d_min))


# A directional light standing for a solid angle Omega widens the lobe so
# that it spans about WIDEN_SAMPLES such lights (measured, a glossy plane
# under a sky of 4,096 lights against one of 65,536: roughness 0.3's largest
# 4x4-block error 8.4% unwidened, 6.0 / 4.7 / 3.3% at 4 / 8 / 16; 0.2's
# 25.8% -> 12.3 / 8.0 / 5.0%).
WIDEN_SAMPLES = 8.0


def widened_exponent(n: np.ndarray, solid_angle: np.ndarray) -> np.ndarray:
    """Phong exponent of a lobe lit by a directional light that stands for
    a cone of directions of solid angle Omega (a sample of a sky or a wide
    sun). cos^n ~ exp(-n theta^2 / 2) spans a solid angle of about
    2 pi / n; point-sampled lights show as blotches in it unless it spans
    several of them (Cycles shows a smooth highlight), so it is widened to
    span WIDEN_SAMPLES more (normalised: its albedo is kept):

        2 pi / n' = 2 pi / n + WIDEN_SAMPLES Omega,
        n' = n / (1 + n WIDEN_SAMPLES Omega / (2 pi))

    (R,) float32; Omega = 0 keeps n."""
    n = np.asarray(n, np.float32)
    k = np.float32(WIDEN_SAMPLES / (2 * np.pi))
    return (n / (1 + n * (np.asarray(solid_angle, np.float32) * k))).astype(np.float32)


def widened_a2(a2: np.ndarray, solid_angle: np.ndarray) -> np.ndarray:
    """GGX a2 of a lobe lit by a directional light standing for a solid
    angle Omega (widened_exponent's rule for GGX). The reflected lobe's peak
    density is 1 / (4 pi a2) (D(n) = 1 / (pi a2), dw_i = 4 (wo.h) dw_h), so
    it spans about 4 pi a2; widened by WIDEN_SAMPLES Omega:

        a2' = a2 + WIDEN_SAMPLES Omega / (4 pi)

    (R,) float32."""
    k = np.float32(WIDEN_SAMPLES / (4 * np.pi))
    return (np.asarray(a2, np.float32) + np.asarray(solid_angle, np.float32) * k).astype(np.float32)


def material_term(points: ShadingPoints, point_idx, wi: np.ndarray, diffuse_only: bool = False,
                  exponent: np.ndarray | None = None, ggx_a2: np.ndarray | None = None) -> np.ndarray:
    """M = f(wi, wo) * max(0, dot(n, wi)) for R pairs -> (R,3) float32.

    point_idx (R,) int index into points (None: the R points themselves);
    wi (R,3) unit direction towards the light. diffuse_only: f = rho_d / pi
    (how VPLs light a surface, eval_mg). exponent (R,): the pairs' Phong
    exponents instead of the points' (widened lobes, eval_mg); ggx_a2 (R,)
    likewise the pairs' GGX a2.
    """
    m = _material_term_diffuse_phong(points, point_idx, wi, diffuse_only, exponent)
    ggx = points.ggx_lobe
    if ggx is None or diffuse_only:
        return m
    gsel = take(ggx, point_idx)
    if not gsel.any():
        return m
    g = np.flatnonzero(gsel)
    rows = g if point_idx is None else np.take(point_idx, g)
    wig = np.take(wi, g, axis=0)
    n = np.take(points.normal, rows, axis=0)
    cos_i = np.maximum(_dot(n, wig), 0)
    spec = ggx_mg(np.take(ggx_table(points), rows, axis=0), n, np.take(points.wo, rows, axis=0),
                  np.ascontiguousarray(wig[:, 0]), np.ascontiguousarray(wig[:, 1]),
                  np.ascontiguousarray(wig[:, 2]), cos_i,
                  None if ggx_a2 is None else np.take(ggx_a2, g))
    _, valid = _bump_terms(points, rows, wig)
    if valid is not None:
        scale_rows(spec, valid)
    m[g] += spec
    return m


def _material_term_diffuse_phong(points, point_idx, wi, diffuse_only, exponent):
    """material_term's diffuse and Phong lobes."""
    # receiver cosine max(0, dot(n_s, wi))
    cos_i = _dot(take(points.normal, point_idx), wi)
    np.maximum(cos_i, 0, out=cos_i)
    # diffuse: rho_d / pi
    m = take(points.diffuse, point_idx) * INV_PI
    gb, valid = _bump_terms(points, point_idx, wi)
    if gb is not None:
        m *= gb[:, None]
    glossy = take(points.phong, point_idx)
    if glossy.any() and not diffuse_only:
        # normalised Phong lobe rho_s (n+2)/(2 pi) max(0, dot(r, wi))^n; the
        # cosine is clamped to [0, 1] so float rounding of two unit vectors
        # cannot exceed 1 (raised to n = 10^4 that would matter).
        if glossy.all():
            g, rows = slice(None), point_idx
            wig = wi
        else:
            g = np.flatnonzero(glossy)
            rows = g if point_idx is None else np.take(point_idx, g)
            wig = np.take(wi, g, axis=0)
        cos_r = _dot(take(points.mirror, rows), wig)
        np.clip(cos_r, 0, 1, out=cos_r)
        if exponent is None:
            n = take(points.exponent, rows)
        else:
            n = exponent if isinstance(g, slice) else np.take(exponent, g)
        lobe = powf(cos_r, n)
        lobe *= (n + 2) * INV_2PI
        spec = points.specular.copy() if rows is None else np.take(points.specular, rows, axis=0)
        if valid is not None:
            lobe *= valid if isinstance(g, slice) else np.take(valid, g)
        m[g] += scale_rows(spec, lobe)
    return scale_rows(m, cos_i)


# GGX lobes whose view cosine n.wo is below this reflect nothing (Cycles
# requires n.wo > 0; M's 1 / (4 n.wo) is not bounded at 0).
GGX_MIN_COS_O = np.float32(1e-4)


def ggx_table(points: "ShadingPoints") -> np.ndarray:
    """(P,24) float32 per point, cached on the batch: [a2, eta, A (3), B (3),
    C (3), E (3), n.wo, Lambda(wo), K, wo (3), n (3), distribution] of
    its GGX lobe (microfacet.py; zeros where the lobe is not GGX, K = 0
    where n.wo < GGX_MIN_COS_O). eval_mg and the bounds read the same
    per-point values. The distribution (microfacet.DIST_*) sets Lambda and
    the bounds' factor K (M <= F K D_ub, bounds._glossy_lobe):
        GGX               K = 1 / (4 n.wo (1 + Lambda(wo)))
        Beckmann          K = 1 / (4 n.wo (1 + Lambda(wo) + BECKMANN_LAMBDA_MIN))
        Ashikhmin-Shirley K = 1, Lambda 0 (bounds.ashikhmin_shirley_d_bound)
        GGX transmission  K = eta^2 / ((eta - 1)^2 n.wo (1 + Lambda(wo)))
                          (dielectric.transmission_k; its normal is the far
                          side's: n.wo is -n.wo there; Beckmann
                          transmission: Beckmann's Lambda, + BECKMANN_LAMBDA_MIN)"""
    cached = getattr(points, "_ggx_t", None)
    if cached is not None and cached.shape[0] == points.normal.shape[0]:
        return cached
    from .microfacet import (BECKMANN_LAMBDA_MIN, DIST_ASHIKHMIN_SHIRLEY, DIST_BECKMANN,
                             DIST_BECKMANN_TRANSMISSION, lambda_beckmann, lobe_distribution)
    n = points.normal.shape[0]
    t = np.zeros((n, 24), np.float32)
    rows = np.flatnonzero(points.ggx_lobe)
    if rows.size:
        g = points.ggx[rows]
        t[rows, 0:14] = g[:, 0:14]
        dist = lobe_distribution(g)
        cos_o = _dot(points.normal[rows], points.wo[rows])
        transmission = _transmission_rows(dist)
        if transmission is not None:
            cos_o[transmission] = -cos_o[transmission]        # (the view is on the other side)
        a2, co = g[:, 0].astype(np.float64), cos_o.astype(np.float64)
        lam = (0.5 * (np.sqrt(1 + a2 * np.maximum(1 / np.maximum(co ** 2, 1e-30) - 1, 0)) - 1))
        ok = cos_o >= GGX_MIN_COS_O
        k = 0.25 / (np.maximum(cos_o, GGX_MIN_COS_O) * (1 + lam))
        if dist.any():
            beck = dist == DIST_BECKMANN
            lam = np.where(beck | (dist == DIST_BECKMANN_TRANSMISSION), lambda_beckmann(a2, co), lam)
            k = np.where(beck, 0.25 / (np.maximum(co, GGX_MIN_COS_O) * (1 + lam + BECKMANN_LAMBDA_MIN)), k)
            ash = dist == DIST_ASHIKHMIN_SHIRLEY
            lam = np.where(ash, 0, lam)
            k = np.where(ash, 1, k)
            if transmission is not None:
                from .dielectric import transmission_k
                k[transmission] = transmission_k(g[transmission, 1], co[transmission], lam[transmission],
                                                 dist[transmission] == DIST_BECKMANN_TRANSMISSION)
        t[rows, 14] = cos_o
        t[rows, 15] = lam
        t[rows, 16] = np.where(ok, k, 0)
        t[rows, 17:20] = points.wo[rows]
        t[rows, 20:23] = points.normal[rows]
        t[rows, 23] = dist
    points._ggx_t = t
    return t


def _transmission_rows(dist) -> np.ndarray | None:
    """(K,) indices of the rows of distribution codes dist (K,) that are
    transmission lobes (microfacet.TRANSMISSION_DISTS), None if none."""
    from .microfacet import TRANSMISSION_DISTS
    r = np.flatnonzero(np.isin(np.asarray(dist), TRANSMISSION_DISTS))
    return r if r.size else None


def ggx_columns(points: "ShadingPoints") -> np.ndarray:
    """(24,P) float32: ggx_table transposed, each column of the table one
    contiguous row (cached on the batch with the table). _ggx_lobe gathers
    a pair's values from it with np.take(axis=1): its (24,R).T is an (R,24)
    view whose every column is contiguous, so ggx_mg's ~40 passes over
    single columns read contiguous memory instead of one float in each
    96-byte row (docs/PERFORMANCE.md, "Per-hit materials' cost")."""
    return _ggx_columns(points)[0]


def ggx_terms(points: "ShadingPoints") -> tuple:
    """(has B, has C, has E): whether any GGX row of the batch has a
    non-zero Fresnel coefficient B, C, E (microfacet.fresnel's terms)."""
    return _ggx_columns(points)[1]


def _ggx_columns(points):
    t = ggx_table(points)
    cached = getattr(points, "_ggx_cols", None)
    if cached is not None and cached[0] is t:
        return cached[1]
    cols = np.ascontiguousarray(t.T)
    terms = tuple(bool(cols[k:k + 3].any()) for k in (5, 8, 11))
    points._ggx_cols = (t, (cols, terms))
    return cols, terms


def half_vector_terms(n, hx, hy, hz):
    """(n.H, |n x H|^2, |H|^2), each (R,), of unit normals n (R,3) and an
    unnormalised half vector H = (hx, hy, hz): cos^2 = (n.H)^2 / |H|^2 and
    sin^2 = |n x H|^2 / |H|^2 without the cancellation of 1 - cos^2 near a
    lobe's peak (the GGX reflection's H = wi + wo, the BTDF's H' = wo +
    eta wi: dielectric.transmission_mg)."""
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    nh = nx * hx + ny * hy + nz * hz
    cx = ny * hz - nz * hy
    cy = nz * hx - nx * hz
    cz = nx * hy - ny * hx
    return nh, cx * cx + cy * cy + cz * cz, hx * hx + hy * hy + hz * hz


def ggx_mg(t: np.ndarray, n: np.ndarray, wo: np.ndarray, wx, wy, wz, cos_i, a2=None,
           terms=(True, True, True)) -> np.ndarray:
    """GGX material term (R,3) float32, the light's cosine included
    (microfacet.py): M = F(wi.h) D(h) G2 / (4 n.wo) for R pairs, t (R,16)
    their points' ggx_table rows, n, wo (R,3) (views of t's columns will
    do), (wx, wy, wz) the unit
    directions to the lights, cos_i (R,) = n.wi (0 where <= 0), a2 (R,)
    the pairs' a2 instead of the points' (widened lobes), terms: the
    Fresnel terms that may be non-zero (ggx_terms; microfacet.fresnel).

    With H = wi + wo (not normalised), cos^2 = (n.H)^2 / |H|^2 and sin^2 =
    |n x H|^2 / |H|^2 (no cancellation near the peak), so
        D = a2 |H|^4 / (pi (a2 (n.H)^2 + |n x H|^2)^2)."""
    if a2 is None:
        a2 = np.ascontiguousarray(t[:, 0])
    hx = wx + wo[:, 0]
    hy = wy + wo[:, 1]
    hz = wz + wo[:, 2]
    nh, s2, hh = half_vector_terms(n, hx, hy, hz)
    # den = a2 (n.H)^2 + |n x H|^2 = |H|^2 (a2 cos^2 + sin^2)
    den = a2 * nh * nh + s2
    lit = (cos_i > 0) & (den > 0) & (t[:, 16] > 0)
    den = np.where(lit, den, ONE)
    # D = a2 |H|^4 / (pi den^2)
    d = a2 * hh * hh / (np.float32(np.pi) * den * den)
    # Lambda(wi) = (sqrt(1 + a2 (1/cos_i^2 - 1)) - 1) / 2;  G2 = 1 / (1 + Lambda(wo) + Lambda(wi))
    ci = np.where(lit, cos_i, ONE)
    lam_i = np.float32(0.5) * (np.sqrt(1 + a2 * np.maximum(1 / (ci * ci) - 1, 0)) - 1)
    g2 = 1 / (1 + t[:, 15] + lam_i)
    # c = wi.h = wi.H / |H|
    c = (wx * hx + wy * hy + wz * hz) / np.sqrt(np.where(lit, hh, ONE))
    np.clip(c, 0, 1, out=c)
    from .microfacet import fresnel
    f = fresnel(c, t[:, 1], t[:, 2:5], t[:, 5:8], t[:, 8:11], t[:, 11:14], terms)
    # M = F D G2 / (4 n.wo)
    scalar = d * g2 * np.float32(0.25) / np.maximum(t[:, 14], GGX_MIN_COS_O)
    if t[:, 23].any():
        _other_distributions(scalar, t, a2, nh, s2, hh, c, ci, lit)
    scalar *= lit
    out = scale_rows(f.astype(np.float32), scalar.astype(np.float32))
    tr = _transmission_rows(t[:, 23]) if t[:, 23].any() else None
    if tr is not None:
        # transmission lobes: the glass's BTDF (dielectric.transmission_mg)
        from .dielectric import transmission_mg
        out[tr] = transmission_mg(np.take(t, tr, axis=0), np.take(n, tr, axis=0), np.take(wo, tr, axis=0),
                                  np.take(wx, tr), np.take(wy, tr), np.take(wz, tr), np.take(cos_i, tr),
                                  np.take(a2, tr))
    return out


def _other_distributions(scalar, t, a2, nh, s2, hh, c, cos_i, lit):
    """ggx_mg's scalar M / F (R,) of the Beckmann and Ashikhmin-Shirley rows
    (t[:, 23], microfacet.DIST_*), in place: Beckmann D G2 / (4 n.wo)
    (microfacet.beckmann_mg), Ashikhmin-Shirley microfacet.ashikhmin_shirley_mg
    (sin^2(n, h) = s2 / |H|^2, c = wi.h); rows not ``lit`` are zeroed by the caller."""
    from .microfacet import DIST_ASHIKHMIN_SHIRLEY, DIST_BECKMANN, ashikhmin_shirley_mg, beckmann_mg
    dist = t[:, 23]
    b = np.flatnonzero(dist == DIST_BECKMANN)
    if b.size:
        scalar[b] = beckmann_mg(np.take(a2, b), np.take(nh, b), np.take(s2, b), np.take(hh, b),
                                np.take(cos_i, b), t[b, 15]) * np.float32(0.25) / np.maximum(t[b, 14], GGX_MIN_COS_O)
    s = np.flatnonzero(dist == DIST_ASHIKHMIN_SHIRLEY)
    if s.size:
        hs = np.take(hh, s)
        sin2_h = np.take(s2, s) / np.where(np.take(lit, s), hs, ONE)
        scalar[s] = ashikhmin_shirley_mg(np.take(a2, s), sin2_h, np.take(c, s), np.take(cos_i, s), t[s, 14])


def bump_table(points: "ShadingPoints") -> np.ndarray:
    """(P,4) float32 per point: [s ns (3), alpha^2] for bump_shadowing
    (cached on the batch), ns the smooth normal, s = sign(ns.n) (+1 at 0),
    alpha^2 = clamp(tan^2(angle(ns, n)) / 8, 0, 1); [n, 0] where the point
    is not mapped or alpha^2 rounds to 0: the term is 1 there (bump_rows
    skips those points)."""
    cached = getattr(points, "_bump_t", None)
    if cached is not None and cached.shape[0] == points.normal.shape[0]:
        return cached
    n = points.normal.shape[0]
    t = np.zeros((n, 4), np.float32)
    ns = points.smooth_normal
    cos_sn = _dot(ns, points.normal)
    # valid = (ns.wi)(ns.n) >= 0 is (s ns).wi >= 0 with s = sign(ns.n)
    t[:, 0:3] = np.where((cos_sn < 0)[:, None], -ns, ns)
    cos_d2 = np.maximum(cos_sn * cos_sn, np.float32(1e-12))
    # alpha^2 = clamp(0.125 (1 / cos_d^2 - 1), 0, 1)
    t[:, 3] = np.clip(np.float32(0.125) * (1 / cos_d2 - 1), 0, 1)
    # Rows [n, 0] where alpha^2 = 0 (not mapped, or the tilt rounds to 0):
    # there cos_si is n.wi exactly as eval_mg forms cos_i, so the term is 1
    # wherever M*G > 0, computed or skipped (bump_rows) alike.
    flat = ~points.mapped | (t[:, 3] == 0)
    t[flat, 0:3] = points.normal[flat]
    t[flat, 3] = 0
    points._bump_t = t
    return t


def _bump_diffuse_table(points: "ShadingPoints"):
    """(P,8) float32 [rho_d / pi, 0, bump_table row] for _eval_mg_block when
    at least half the batch is mapped (one 32-byte row gather per pair
    instead of two 16-byte ones); None otherwise (cached on the batch)."""
    if points.smooth_normal is None:
        return None
    bump = bump_table(points)
    diffuse = _point_tables(points)[1]
    cached = getattr(points, "_bump_dp", None)
    if cached is not None and cached[0] is bump and cached[1] is diffuse:
        return cached[2]
    bump_rows(points, None)  # (sets the batch's _bumped_share)
    table = None
    if points._bumped_share >= 0.5:
        table = np.empty((bump.shape[0], 8), np.float32)
        table[:, 0:4] = diffuse
        table[:, 4:8] = bump
    points._bump_dp = (bump, diffuse, table)
    return table


def bump_rows(points: "ShadingPoints", point_idx):
    """The pairs whose point is bump- or normal-mapped (alpha^2 > 0 in
    bump_table): (sel, rows) with sel (S,) indices into the R pairs of
    point_idx (R,) (None or a slice: those points themselves; sel None:
    every pair) and
    rows (S,4) their bump_table rows; (None, None) when no pair is."""
    t = bump_table(points)
    bumped = getattr(points, "_bumped", None)
    if bumped is None or bumped.shape[0] != t.shape[0]:
        points._bumped = bumped = t[:, 3] > 0
        points._bumped_share = float(bumped.mean()) if bumped.size else 0.0
    if points._bumped_share == 0:
        return None, None
    if points._bumped_share >= 0.5:  # (mostly mapped: every pair, no per-pair test)
        if point_idx is None or isinstance(point_idx, slice):
            return None, t[slice(None) if point_idx is None else point_idx]
        return None, np.take(t, point_idx, axis=0)
    if point_idx is None or isinstance(point_idx, slice):
        sl = slice(None) if point_idx is None else point_idx
        pb, t = bumped[sl], t[sl]
        point_idx = None
    else:
        pb = np.take(bumped, point_idx)
    sel = np.flatnonzero(pb)
    if sel.size == 0:
        return None, None
    if 2 * sel.size >= pb.size:  # (mostly mapped: every pair, the others' term is 1 anyway)
        return None, (t if point_idx is None else np.take(t, point_idx, axis=0))
    return sel, np.take(t, sel if point_idx is None else np.take(point_idx, sel), axis=0)


def bump_shadowing(rows: np.ndarray, wx: np.ndarray, wy: np.ndarray, wz: np.ndarray):
    """Cycles' bump shadowing term (Conty Estevez, Lecocq & Stein 2019, "A
    microfacet-based shadowing function to solve the bump terminator
    problem") for R pairs: ``rows`` (R,4) their points' bump_table rows,
    (wx, wy, wz) the unit directions to the lights. Returns (g (R,) for the
    diffuse lobe, valid (R,) for the glossy one), in [0, 1]:

        valid = (ns.wi)(ns.n) >= 0   (where n.wi > 0; elsewhere M = 0 anyway)
        g = valid / (1 + (sqrt(1 + alpha^2 tan^2(angle(ns, wi))) - 1) / 2)   (GGX's G1)
          = valid * 2 / (1 + sqrt(1 + alpha^2 (1 / cos_si^2 - 1)))

    (cos_si^2 clamped to 1e-12: g -> 0 at grazing light.) 1 where M*G > 0
    for the rows [n, 0] of points with alpha^2 = 0 (bump_table)."""
    cos_si = rows[:, 0] * wx  # cos_si = (s ns).wi
    cos_si += rows[:, 1] * wy
    cos_si += rows[:, 2] * wz
    valid = (cos_si >= 0).astype(np.float32)
    c2 = np.multiply(cos_si, cos_si)
    np.maximum(c2, np.float32(1e-12), out=c2)
    a2 = rows[:, 3]
    # 1 + alpha^2 tan^2 = 1 + alpha^2 / c2 - alpha^2
    g = np.divide(a2, c2, out=c2)
    g -= a2
    g += 1
    np.sqrt(g, out=g)
    g += 1
    np.divide(np.float32(2), g, out=g)  # g = 2 / (1 + sqrt(...)) <= 1
    g *= valid
    return g, valid


def _bump_terms(points: ShadingPoints, point_idx, wi):
    """(g (R,), valid (R,)) of bump_shadowing for the R pairs (1 for the
    pairs whose point is not mapped); (None, None) when no pair's is."""
    mapped = points.mapped
    if mapped is None or not mapped.any():
        return None, None
    sel, rows = bump_rows(points, point_idx)
    if rows is None:
        return None, None
    if sel is None:
        return bump_shadowing(rows, np.ascontiguousarray(wi[:, 0]), np.ascontiguousarray(wi[:, 1]),
                              np.ascontiguousarray(wi[:, 2]))
    g_s, v_s = bump_shadowing(rows, wi[sel, 0], wi[sel, 1], wi[sel, 2])
    r = wi.shape[0]
    g, valid = np.ones(r, np.float32), np.ones(r, np.float32)
    g[sel], valid[sel] = g_s, v_s
    return g, valid


def smoothstep01(t: np.ndarray) -> np.ndarray:
    """smoothstep(0, 1, t) = 3 u^2 - 2 u^3 with u = clamp(t, 0, 1)."""
    u = np.clip(t, 0, 1)
    return u * u * (3 - 2 * u)


def spot_factor(cos_axis: np.ndarray, cos_half: np.ndarray, blend: np.ndarray) -> np.ndarray:
    """Cycles' spot attenuation (R,) float32 (Blender 4.x, kernel/light/spot.h):

        spot = smoothstep(0, 1, (cos_axis - cos_half) / ((1 - cos_half) blend))

    a hard step (cos_axis > cos_half) when blend == 0, and 1 for a plain omni
    light (cos_half < -1). cos_axis = dot(-wi, spot_axis).
    """
    t = cos_axis - cos_half
    smooth = (1 - cos_half) * blend
    hard = smooth <= 0
    np.divide(t, smooth, out=t, where=~hard)
    spot = smoothstep01(t)
    if hard.any():
        spot[hard] = (cos_axis[hard] > cos_half[hard])
    spot[cos_half < -1] = 1
    return spot


def _rows4(a: np.ndarray) -> np.ndarray:
    """(N,3) float32 -> (N,4) float32 with a zero 4th column: numpy's np.take
    moves 16-byte rows with one fixed-size copy (~2x faster than 12-byte
    rows)."""
    out = np.zeros((a.shape[0], 4), np.float32)
    out[:, :3] = a
    return out


def _light_table(lights, names: tuple, width: int) -> np.ndarray:
    """(N, width) float32 table of the light arrays ``names`` side by side
    ((N,3) or (N,) each), zero-padded to a 16- or 32-byte row that np.take
    moves with one fixed-size copy; cached in the lights' own
    ``_light_tables`` field (Scene has one; rebuilt when an array is
    replaced; other light objects and dicts of arrays: not cached)."""
    arrays = tuple(_light_array(lights, name) for name in names)

    def build():
        n = arrays[0].shape[0]
        out = np.zeros((n, width), np.float32)
        col = 0
        for a in arrays:
            a = np.asarray(a, np.float32).reshape(n, -1)
            out[:, col:col + a.shape[1]] = a
            col += a.shape[1]
        return out

    cache = getattr(lights, "_light_tables", None)
    if cache is None:
        return build()
    hit = cache.get(names)
    if hit is None or any(a is not b for a, b in zip(hit[0], arrays)):
        hit = cache[names] = (arrays, build())
    return hit[1]


def _point_tables(points: ShadingPoints):
    """Per-point tables for eval_mg (cached on the batch): geo (P,8) float32
    [position, shading normal, Phong flag, GGX flag]; diffuse (P,4) rho_d / pi;
    glossy (P,8) [mirror direction, exponent, rho_s, 0]."""
    key = (points.position, points.normal, points.diffuse, points.specular, points.exponent, points.ggx)
    cached = points._mg_tables
    if cached is None or any(a is not b for a, b in zip(cached[0], key)):
        n = points.position.shape[0]
        geo = np.zeros((n, 8), np.float32)
        geo[:, 0:3] = points.position
        geo[:, 3:6] = points.normal
        geo[:, 6] = points.phong
        if points.ggx_lobe is not None:
            geo[:, 7] = points.ggx_lobe
        diffuse = _rows4(points.diffuse * INV_PI)
        glossy = None
        if points.glossy.any():
            glossy = np.zeros((n, 8), np.float32)
            glossy[:, 0:3] = points.mirror
            glossy[:, 3] = points.exponent
            glossy[:, 4:7] = points.specular
        cached = (key, geo, diffuse, glossy)
        points._mg_tables = cached
    return cached[1:]


def inverse_distance(dist: np.ndarray) -> np.ndarray:
    """1 / d (R,) float32, 0 where not d > 0: a light exactly at x gets
    G = 0 (its direction is undefined). (Usually no d is 0 or NaN: then a
    plain divide, ~2x faster than ``divide(where=)``.)"""
    if dist.size and dist.min() > 0:  # (min is NaN if any d is)
        return np.divide(ONE, dist)
    return np.divide(1, dist, out=np.zeros_like(dist), where=dist > 0)


EVAL_CHUNK = 16384  # pairs per block of _eval_mg_fast (its temporaries stay in cache)


@dataclasses.dataclass
class _FastLights:
    """What _eval_mg_block needs of the lights of one kind, looked up once
    per eval_mg call. table (N,4) omni [position, spot cos_half] or (N,8)
    oriented [position, normal, 0, 0]; any_spot: some omni light is a spot;
    vpl_start: index of the first VPL among the oriented lights (None: no
    VPLs); clamp: 1 / d_min^2 for the VPLs (None: no clamp)."""
    kind: str
    lights: object
    table: np.ndarray
    any_spot: bool = False
    vpl_start: int | None = None
    clamp: np.float32 | None = None


def _fast_lights(kind, lights) -> _FastLights:
    if kind == "omni":
        table = _light_table(lights, ("omni_position", "omni_spot_cos_half"), 4)
        all_cos_half = _light_array(lights, "omni_spot_cos_half")
        return _FastLights(kind, lights, table, any_spot=bool((all_cos_half >= -1).any()))
    # (column 6: the reach of Soft Falloff spheres' disk map, sphere_lights.reach_table)
    table = reach_table(lights, _light_table(lights, ("oriented_position", "oriented_normal"), 8))
    clamp = vpl_clamp(lights)
    return _FastLights(kind, lights, table, vpl_start=_vpl_start(lights),
                       clamp=None if clamp is None else clamp[1])


def _eval_mg_fast(kind, points, point_idx, lights, light_idx, ray_offset=None):
    """eval_mg for omni and oriented lights (see eval_mg) in the same float32
    operations, column by column on contiguous arrays after 16- and 32-byte
    row gathers (numpy moves those with one fixed-size copy), in blocks of
    EVAL_CHUNK pairs.

    ray_offset None: returns (mg, wi, dist) as eval_mg. Else returns
    (mg, wi, tfar, lit) for shadow rays: tfar = dist - ray_offset and lit
    (R,) bool = M*G > 0 in some channel, both formed per block while it is
    in cache."""
    r = light_idx.shape[0]
    if point_idx is not None:
        point_idx = np.asarray(point_idx)
    fl = _fast_lights(kind, lights)
    # (r,3) in column-major order: every channel a contiguous column, for
    # the column loops below and the callers' per-channel passes (the block
    # cuts' M*G*V pool and running sums)
    mg = np.empty((r, 3), np.float32, order="F")
    wi = np.empty((r, 3), np.float32)
    dist = np.empty(r, np.float32)
    lit = None if ray_offset is None else np.empty(r, bool)
    for a in range(0, r, EVAL_CHUNK):
        b = min(a + EVAL_CHUNK, r)
        pidx = slice(a, b) if point_idx is None else point_idx[a:b]
        _eval_mg_block(points, pidx, fl, light_idx[a:b], mg[a:b], wi[a:b], dist[a:b])
        if lit is not None:
            m = mg[a:b]
            # M*G >= 0 per channel, so the sum is 0 exactly when every channel is.
            s = m[:, 0] + m[:, 1]
            s += m[:, 2]
            np.greater(s, 0, out=lit[a:b])
            d = dist[a:b]
            d -= ray_offset  # tfar = d - ray_offset, in place of d
    if lit is None:
        return mg, wi, dist
    return mg, wi, dist, lit


def _spot_g(g, wx, wy, wz, cos_half, fl, light_idx):
    """g (r,) *= Cycles' spot factor for the spot lights among light_idx
    (cos_half (r,) their cone cosines, < -1 for a plain omni light)."""
    s = np.flatnonzero(cos_half >= -1)
    if not s.size:
        return
    ls = np.take(light_idx, s)
    axis = take(_light_array(fl.lights, "omni_spot_axis"), ls)
    # cos_axis = dot(-wi, spot_axis)
    cos_axis = np.take(wx, s) * axis[:, 0]
    cos_axis += np.take(wy, s) * axis[:, 1]
    cos_axis += np.take(wz, s) * axis[:, 2]
    np.negative(cos_axis, out=cos_axis)
    blend = take(_light_array(fl.lights, "omni_spot_blend"), ls)
    g[s] *= spot_factor(cos_axis, np.take(cos_half, s), blend)


def _emitter_g(g, wx, wy, wz, lrows, fl, light_idx, t, dist, geo, cos_i, inside=None):
    """g (r,) *= the emitter cosine max(0, dot(n_l, -wi)) of oriented lights
    (normals in lrows[:, 3:6]), the VPLs' 1/d^2 first clamped to 1/d_min^2,
    and the sphere lights' Soft Falloff and cone (sphere_lights.py; geo
    (r, 8) the points' rows, shading normal in 3:6, cos_i (r,) the signed
    receiver cosine: Soft Falloff on the horizon; inside (rows, cos_d) or
    None: the pairs inside_disk made the disk's, whose emitter cosine is
    the disk's cos_d).
    Returns the rows that are VPLs as a bool mask (None: no VPL)."""
    # emitter cosine max(0, -dot(n_l, wi))
    cos_l = lrows[:, 3] * wx
    np.multiply(lrows[:, 4], wy, out=t)
    cos_l += t
    np.multiply(lrows[:, 5], wz, out=t)
    cos_l += t
    np.negative(cos_l, out=cos_l)
    np.maximum(cos_l, 0, out=cos_l)
    if inside is not None:
        cos_l[inside[0]] = inside[1]                # the disk's cosine d / t (sphere_lights.inside_disk)
    vpl = None
    if fl.vpl_start is not None:
        vpl = light_idx >= fl.vpl_start
        if not vpl.any():
            vpl = None
        elif fl.clamp is not None:
            # VPLs (Walter et al. 2005, sec. 6): G = cos / max(d^2, d_min^2)
            np.minimum(g, fl.clamp, out=g, where=vpl)
    g *= cos_l
    apply_sphere_factors(g, wx, wy, wz, dist, cos_l, fl.lights, light_idx, normal=geo[:, 3:6],
                         light_normal=lrows[:, 3:6], cos_i=cos_i, inside=None if inside is None else inside[0])
    return vpl


def _eval_mg_block(points, point_idx, fl, light_idx, mg, wi, dist):
    """One block of _eval_mg_fast; point_idx an index array or a slice;
    writes mg (r,3), wi (r,3), dist (r,)."""
    geo_t, diff_t, glossy_t = _point_tables(points)
    sl = None
    if isinstance(point_idx, slice):
        sl, point_idx = point_idx, None
        geo_t, diff_t = geo_t[sl], diff_t[sl]
        if glossy_t is not None:
            glossy_t = glossy_t[sl]
    else:
        point_idx = point_idx.astype(np.intp, copy=False)  # (converted once for the 3 gathers)
    lrows = np.take(fl.table, light_idx, axis=0)
    geo = geo_t if point_idx is None else np.take(geo_t, point_idx, axis=0)
    # v = p_l - x, formed in float32 exactly like the boxes of bounds.py
    wx = np.subtract(lrows[:, 0], geo[:, 0])
    wy = np.subtract(lrows[:, 1], geo[:, 1])
    wz = np.subtract(lrows[:, 2], geo[:, 2])
    # d = sqrt(vx vx + vy vy + vz vz)
    d2 = wx * wx
    t = wy * wy
    d2 += t
    np.multiply(wz, wz, out=t)
    d2 += t
    np.sqrt(d2, out=dist)
    # wi = v / d; G = .../d^2 (0 for a light exactly at x)
    inv_d = inverse_distance(dist)
    wx *= inv_d
    wy *= inv_d
    wz *= inv_d
    g = np.multiply(inv_d, inv_d, out=inv_d)
    # points inside a Soft Falloff sphere: the pair stands for a point of Cycles' disk (sphere_lights.inside_disk)
    inside = None if fl.kind == "omni" else inside_disk(wx, wy, wz, dist, g, geo, lrows, lrows[:, 3:6],
                                                        fl.lights, light_idx, reach=lrows[:, 6])
    # receiver cosine dot(n_s, wi) (clamped to max(0, .) below)
    cos_i = geo[:, 3] * wx
    np.multiply(geo[:, 4], wy, out=t)
    cos_i += t
    np.multiply(geo[:, 5], wz, out=t)
    cos_i += t
    diffuse_only = None
    if fl.kind == "omni":
        if fl.any_spot:
            _spot_g(g, wx, wy, wz, np.ascontiguousarray(lrows[:, 3]), fl, light_idx)
    else:
        diffuse_only = _emitter_g(g, wx, wy, wz, lrows, fl, light_idx, t, dist, geo, cos_i, inside)
    np.maximum(cos_i, 0, out=cos_i)                 # max(0, dot(n_s, wi))
    # M * G in eval_mg's order of operations (the bounds' float32 margins
    # are proved for it): (rho_d / pi [+ lobe]) * cos_i * G
    bump_dp = _bump_diffuse_table(points)
    if bump_dp is not None:
        # one 32-byte row gather for the diffuse albedo and the bump row
        bump_dp = bump_dp[sl] if point_idx is None else np.take(bump_dp, point_idx, axis=0)
        dp = bump_dp[:, 0:4]
    else:
        dp = diff_t if point_idx is None else np.take(diff_t, point_idx, axis=0)
    gb = valid = None
    if bump_dp is not None:
        # (mostly mapped: the rows [s ns, alpha^2] came with dp)
        gb, valid = bump_shadowing(bump_dp[:, 4:8], wx, wy, wz)
    elif points.smooth_normal is not None and points.mapped.any():
        # Only the pairs whose point is mapped (bump_rows); the others' term is 1.
        sel, rows = bump_rows(points, sl if point_idx is None else point_idx)
        if rows is not None:
            if sel is None:
                gb, valid = bump_shadowing(rows, wx, wy, wz)
            else:
                gs, vs = bump_shadowing(rows, np.take(wx, sel), np.take(wy, sel), np.take(wz, sel))
                gb = np.ones(wx.shape[0], np.float32)
                valid = np.ones(wx.shape[0], np.float32)
                gb[sel], valid[sel] = gs, vs
    if gb is None:
        for c in range(3):
            np.multiply(dp[:, c], cos_i, out=mg[:, c])
    else:
        # the diffuse lobe weighted by the bump shadowing term: (rho_d / pi * g_bump) * cos_i
        for c in range(3):
            m = np.multiply(dp[:, c], gb, out=mg[:, c])
            m *= cos_i
    if glossy_t is not None:
        _glossy_lobe(mg, geo, glossy_t, point_idx, dp, cos_i, wx, wy, wz, diffuse_only, valid, gb)
        if points.ggx_lobe is not None:
            _ggx_lobe(mg, geo, points, sl, point_idx, cos_i, wx, wy, wz, diffuse_only, valid)
    for c in range(3):
        mg[:, c] *= g
    wi[:, 0] = wx
    wi[:, 1] = wy
    wi[:, 2] = wz


def _glossy_lobe(mg, geo, glossy_t, point_idx, dp, cos_i, wx, wy, wz, diffuse_only, valid=None, gb=None):
    """mg rows of glossy points (but not diffuse_only, VPL rows: VPLs light
    the diffuse lobe only) = (rho_d / pi [* g_bump] + lobe [* valid]) * cos_i
    (gb (r,) or None: the bump shadowing term of the diffuse lobe)."""
    glossy = geo[:, 6] != 0
    if diffuse_only is not None:
        glossy &= ~diffuse_only
    gl = np.flatnonzero(glossy)
    if not gl.size:
        return
    # normalised Phong lobe rho_s (n+2)/(2 pi) max(0, dot(r, wi))^n; the
    # cosine is clamped to [0, 1] so float rounding of two unit vectors
    # cannot exceed 1 (raised to n = 10^4 that would matter).
    gp = np.take(glossy_t, gl if point_idx is None else np.take(point_idx, gl), axis=0)
    cos_r = gp[:, 0] * np.take(wx, gl)
    cos_r += gp[:, 1] * np.take(wy, gl)
    cos_r += gp[:, 2] * np.take(wz, gl)
    np.clip(cos_r, 0, 1, out=cos_r)
    n = np.ascontiguousarray(gp[:, 3])
    lobe = powf(cos_r, n)
    n += 2
    n *= INV_2PI
    lobe *= n  # lobe *= (n + 2) / (2 pi)
    if valid is not None:
        lobe *= np.take(valid, gl)
    m = np.take(dp, gl, axis=0)
    if gb is not None:
        m *= np.take(gb, gl)[:, None]
    cos_g = np.take(cos_i, gl)
    for c in range(3):
        col = m[:, c]
        col += gp[:, 4 + c] * lobe  # rho_d / pi + rho_s lobe
        col *= cos_g
    mg[gl] = m[:, :3]


def _ggx_lobe(mg, geo, points, sl, point_idx, cos_i, wx, wy, wz, diffuse_only, valid=None):
    """mg rows of GGX points (not VPL rows) += the GGX material term."""
    sel = geo[:, 7] != 0
    if diffuse_only is not None:
        sel &= ~diffuse_only
    gl = np.flatnonzero(sel)
    if not gl.size:
        return
    rows = (gl + sl.start) if point_idx is None else np.take(point_idx, gl)
    cols, terms = _ggx_columns(points)
    tr = np.take(cols, rows, axis=1).T  # (the pairs' ggx_table rows, columns contiguous)
    spec = ggx_mg(tr, tr[:, 20:23], tr[:, 17:20], np.take(wx, gl), np.take(wy, gl), np.take(wz, gl),
                  np.take(cos_i, gl), terms=terms)
    if valid is not None:
        scale_rows(spec, np.take(valid, gl))
    for c in range(3):  # (mg[gl] += spec per channel: a column's fancy add, not rows of 3)
        col = mg[:, c]
        col[gl] += spec[:, c]


def eval_mg(kind: str, points: ShadingPoints, point_idx, lights, light_idx):
    """Unshadowed M*G of light ``light_idx[k]`` at point ``point_idx[k]``.

    kind: "omni", "oriented" or "directional".
    points: ShadingPoints; point_idx (R,) int (None: the R points in order).
    lights: the Scene (or any object / dict with its ``<kind>_*`` arrays).
    light_idx (R,) int index into that kind's arrays.

    Returns (mg (R,3) float32, wi (R,3) float32 unit direction from the point
    to the light, dist (R,) float32 distance to the light, inf for
    directional). The unshadowed contribution is ``mg * intensity[light_idx]``.
    """
    light_idx = np.asarray(light_idx)
    if kind == "directional":
        # G = 1, wi = the light's direction (docs/ARCHITECTURE.md)
        wi = take(_light_array(lights, "directional_direction"), light_idx)
        dist = np.full(wi.shape[0], np.inf, np.float32)
        omega = (lights.get("directional_solid_angle") if isinstance(lights, dict)
                 else getattr(lights, "directional_solid_angle", None))
        exponent = ggx_a2 = None
        if omega is not None and points.glossy.any() and np.any(omega > 0):
            # lights standing for a cone of directions widen the lobe they light
            om = take(omega, light_idx)
            exponent = widened_exponent(take(points.exponent, point_idx), om)
            if points.ggx_lobe is not None:
                ggx_a2 = widened_a2(take(points.ggx[:, 0], point_idx), om)
        mg = material_term(points, point_idx, wi, exponent=exponent, ggx_a2=ggx_a2)
        return mg, wi, dist
    if kind not in ("omni", "oriented"):
        raise ValueError(f"eval_mg: unknown light kind {kind!r}")
    if _fast_path(kind, light_idx):
        mg, wi, dist = _eval_mg_fast(kind, points, point_idx, lights, light_idx)
    else:
        mg, wi, dist = _eval_mg_general(kind, points, point_idx, lights, light_idx)
    _ies_scale(kind, lights, light_idx, mg, wi)
    return mg, wi, dist


def _ies_scale(kind, lights, light_idx, mg, wi):
    """mg (R,3) *= the IES profile's Fac / its bound (<= 1; ies.IESLights)
    for omni lights with a profile (Scene.ies_omni): the intensity I of such
    a light is exported as its uniform intensity x the bound."""
    ies_lights = _light_scalar(lights, "ies_omni", None) if kind == "omni" else None
    if ies_lights is None or not light_idx.size:
        return
    f = ies_lights.factor(light_idx, wi)
    if f is not None:
        mg *= f[:, None]


def _fast_path(kind, light_idx) -> bool:
    """_eval_mg_fast handles omni and oriented lights, a non-empty 1-d
    integer light_idx."""
    return (kind in ("omni", "oriented") and light_idx.ndim == 1 and light_idx.shape[0] > 0
            and np.issubdtype(light_idx.dtype, np.integer))


def eval_mg_rays(kind: str, points: ShadingPoints, point_idx, lights, light_idx, ray_offset, tracer=None):
    """eval_mg for shadow rays (shadow.shadowed_mg): returns (mg (R,3), wi
    (R,3), tfar (R,) = dist - ray_offset (float32), lit (R,) bool = M*G > 0
    in some channel). tracer: the scene's (Soft Falloff spheres cut by
    geometry, sphere_lights.cut_rows) or None."""
    light_idx = np.asarray(light_idx)
    ray_offset = np.float32(ray_offset)
    if _fast_path(kind, light_idx):
        mg, wi, tfar, lit = _eval_mg_fast(kind, points, point_idx, lights, light_idx, ray_offset)
        _ies_scale(kind, lights, light_idx, mg, wi)
    else:
        mg, wi, dist = eval_mg(kind, points, point_idx, lights, light_idx)
        # M*G >= 0 per channel, so the sum is 0 exactly when every channel is.
        lit = mg[:, 0] + mg[:, 1] + mg[:, 2] > 0
        tfar = dist - ray_offset
    if kind == "oriented":
        # Soft Falloff spheres: their lights' shadow rays end on Cycles' disk (sphere_lights.py)
        soft_falloff_rays(points.position, point_idx, lights, light_idx, wi, tfar, lit, ray_offset,
                          geo_normal=points.geo_normal, tracer=tracer)
    return mg, wi, tfar, lit


def _eval_mg_general(kind: str, points: ShadingPoints, point_idx, lights, light_idx):
    """eval_mg of omni and oriented lights on (R,3) arrays: the reference
    the fast path (_eval_mg_fast) must match bit for bit."""
    # v = p_l - x, formed in float32 exactly like the boxes of bounds.py
    wi = take(_light_array(lights, f"{kind}_position"), light_idx)
    wi -= take(points.position, point_idx)
    d2 = _dot(wi, wi)
    dist = np.sqrt(d2)
    # G = .../d^2; a light exactly at x gets G = 0 (its direction is undefined)
    inv_d = np.divide(1, dist, out=np.zeros_like(dist), where=dist > 0)
    scale_rows(wi, inv_d)
    g = inv_d * inv_d
    inside = None
    if kind == "oriented":
        # points inside a Soft Falloff sphere: the disk's points (sphere_lights.inside_disk)
        wx, wy, wz = (np.ascontiguousarray(wi[:, k]) for k in range(3))
        inside = inside_disk(wx, wy, wz, dist, g, take(points.position, point_idx),
                             take(_light_array(lights, "oriented_position"), light_idx),
                             take(_light_array(lights, "oriented_normal"), light_idx), lights, light_idx)
        if inside is not None:
            wi = np.stack([wx, wy, wz], axis=1)
    if kind == "omni":
        all_cos_half = _light_array(lights, "omni_spot_cos_half")
        # (no spot light at all: skip the per-pair gather)
        any_spot = bool((all_cos_half >= -1).any())
        cos_half = take(all_cos_half, light_idx) if any_spot else None
        spot_rows = cos_half >= -1 if any_spot else None
        if any_spot and spot_rows.any():
            s = np.flatnonzero(spot_rows)
            ls = np.take(light_idx, s)
            axis = take(_light_array(lights, "omni_spot_axis"), ls)
            cos_axis = -_dot(np.take(wi, s, axis=0), axis)
            blend = take(_light_array(lights, "omni_spot_blend"), ls)
            g[s] *= spot_factor(cos_axis, np.take(cos_half, s), blend)
    else:
        # emitter cosine max(0, dot(n_l, -wi))
        n_l = take(_light_array(lights, "oriented_normal"), light_idx)
        cos_l = _dot(n_l, wi)
        np.negative(cos_l, out=cos_l)
        np.maximum(cos_l, 0, out=cos_l)
        if inside is not None:
            cos_l[inside[0]] = inside[1]            # the disk's cosine d / t
        v = vpl_rows(lights, light_idx)
        clamp = vpl_clamp(lights)
        if v is not None and clamp is not None:
            # VPLs (Walter et al. 2005, sec. 6): G = cos / max(d^2, d_min^2),
            # i.e. 1/d^2 clamped to 1/d_min^2 (the removed energy is measured
            # by instant_radiosity.clamped_energy_fraction).
            g[v] = np.minimum(np.take(g, v), clamp[1])
        g *= cos_l
        # point / spot lights of radius > 0: Soft Falloff and the cone (sphere_lights.py)
        apply_sphere_factors(g, wi[:, 0], wi[:, 1], wi[:, 2], dist, cos_l, lights, light_idx,
                             normal=take(points.normal, point_idx), light_normal=n_l,
                             inside=None if inside is None else inside[0])
        mg = material_term(points, point_idx, wi)
        if v is not None and points.glossy.any():
            # VPLs light the diffuse lobe only: a glossy lobe (up to n = 10^4)
            # turns each VPL into a visible spike (Keller 1997; the diffuse
            # interreflection is what VPLs stand for, instant_radiosity.py).
            pv = v if point_idx is None else np.take(point_idx, v)
            mg[v] = material_term(points, pv, np.take(wi, v, axis=0), diffuse_only=True)
        return scale_rows(mg, g), wi, dist
    mg = material_term(points, point_idx, wi)
    return scale_rows(mg, g), wi, dist
