"""Closures: ``Bundle`` (a per-point weighted sum of BSDFs, emission and
transparency), ``resolve`` to the surface terms (``Terms``) and the Phong
stand-in of a GGX lobe (``phong_fallback``).

Follows Cycles' closure weights (intern/cycles/kernel/svm/closure.h:
svm_node_closure_bsdf, svm_node_mix_closure; see addon/export/materials.py
for the layering) and its microfacet closures (kernel/closure/bsdf_microfacet.h;
lightcuts_core/microfacet.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import microfacet
from ..shading import LUMINANCE


MAX_EXPONENT = 10000.0


@dataclasses.dataclass
class Bundle:
    """A per-point weighted sum of closures (arrays (P,3) unless said):
    rough_w/rough_sum (P,) the glossy roughness weighted by the lobe's
    luminance, ior_w/ior_sum (P,) the dielectric IOR likewise, normal_sum
    the closures' normals weighted by their luminance weight; ggx_a, ggx_b,
    ggx_c the GGX lobes' Fresnel coefficients (microfacet.py, their weights
    and multiscatter compensation folded in; ``specular`` holds their sum),
    eta_w/eta_sum (P,) the lobes' dielectric IOR weighted by ggx_c;
    beckmann_w, ashikhmin_w (P,) the part of rough_w of Beckmann and
    Ashikhmin-Shirley lobes (the rest is GGX; resolve gives the point's one
    lobe the distribution of the largest part)."""

    diffuse: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    transparent: np.ndarray
    transmission: np.ndarray
    transmission_reflection: np.ndarray
    rough_w: np.ndarray
    rough_sum: np.ndarray
    ior_w: np.ndarray
    ior_sum: np.ndarray
    normal_sum: np.ndarray
    ggx_a: np.ndarray
    ggx_b: np.ndarray
    ggx_c: np.ndarray
    ggx_e: np.ndarray
    eta_w: np.ndarray
    eta_sum: np.ndarray
    # rough dielectric refraction (dielectric.py): its weight (P,3) (the
    # colour times the glass's multiscatter weight W), its roughness
    # weighted by the weight's luminance (P,) and that luminance (P,)
    rough_transmission: np.ndarray
    trough_sum: np.ndarray
    trough_w: np.ndarray
    beckmann_w: np.ndarray
    ashikhmin_w: np.ndarray
    # (P,) the luminance of the refraction weights (smooth and rough) that
    # take no Fresnel transmittance (the Refraction BSDF, add_dielectric)
    t_free_w: np.ndarray
    # (P,3) the smooth reflection's weight that takes no F: the reflected
    # ray carries transmission_reflection_constant + transmission_reflection F
    # (a tinted generalized Schlick Fresnel, add_rough_dielectric; negative
    # for a tint below 1)
    transmission_reflection_constant: np.ndarray
    # (P,) the part of trough_w of Beckmann interfaces (the rest GGX; resolve
    # gives the point's rough refraction the distribution of the larger part)
    trough_beckmann_w: np.ndarray
    # (P,) the luminance of smooth rough-dielectric closures' weights
    # (add_rough_dielectric's rows at or below the mirror roughness) and its
    # part of Beckmann ones: Filter Glossy makes them rough glass of their
    # distribution (Cycles' bsdf_microfacet_blur raises alpha only;
    # surface._blurred_glass), resolve's transmission_distribution where
    # no rough refraction decides it
    smooth_glass_w: np.ndarray
    smooth_beckmann_w: np.ndarray

    @staticmethod
    def zeros(n: int) -> "Bundle":
        z3 = lambda: np.zeros((n, 3), np.float32)  # noqa: E731
        z1 = lambda: np.zeros(n, np.float32)  # noqa: E731
        return Bundle(z3(), z3(), z3(), z3(), z3(), z3(), z1(), z1(), z1(), z1(), z3(), z3(), z3(), z3(), z3(),
                      z1(), z1(), z3(), z1(), z1(), z1(), z1(), z1(), z3(), z1(), z1(), z1())

    def scaled(self, w: np.ndarray) -> "Bundle":
        w = np.asarray(w, np.float32)
        w1 = np.broadcast_to(w, (self.diffuse.shape[0],)) if w.ndim == 0 else w
        w3 = w1[:, None]
        return Bundle(*(getattr(self, f.name) * (w3 if getattr(self, f.name).ndim == 2 else w1)
                        for f in dataclasses.fields(self)))

    def __add__(self, other: "Bundle") -> "Bundle":
        return Bundle(*(getattr(self, f.name) + getattr(other, f.name) for f in dataclasses.fields(self)))

    def add_ggx(self, a, b, c, roughness, eta, normal, e=None, distribution=microfacet.DIST_GGX) -> None:
        """A GGX lobe of Fresnel A + B (1-c)^5 + C F_d(c, eta) - E c (1-c)^6
        (each (P,3)); distribution microfacet.DIST_* (its D and Smith G: a
        Beckmann or Ashikhmin-Shirley lobe with the same Fresnel columns)."""
        a, b, c = (np.asarray(x, np.float32) for x in (a, b, c))
        if distribution != microfacet.DIST_GGX:
            w = np.maximum((np.maximum(a, 0) + np.maximum(b, 0) + np.maximum(c, 0)) @ LUMINANCE, 0)
            if distribution == microfacet.DIST_BECKMANN:
                self.beckmann_w = self.beckmann_w + w
            else:
                self.ashikhmin_w = self.ashikhmin_w + w
        self.ggx_a = self.ggx_a + a
        self.ggx_b = self.ggx_b + b
        self.ggx_c = self.ggx_c + c
        if e is not None:
            self.ggx_e = self.ggx_e + np.asarray(e, np.float32)
        self.add_glossy(np.maximum(a, 0) + np.maximum(b, 0) + np.maximum(c, 0), roughness, normal)
        wc = np.maximum(c @ LUMINANCE, 0)
        self.eta_w = self.eta_w + wc
        self.eta_sum = self.eta_sum + wc * eta

    def add_glossy(self, colour, roughness, normal) -> None:
        colour = np.asarray(colour, np.float32)
        self.specular = self.specular + colour
        w = np.maximum(colour @ LUMINANCE, 0)
        self.rough_w = self.rough_w + w
        self.rough_sum = self.rough_sum + w * roughness
        self.normal_sum = self.normal_sum + w[:, None] * normal

    def add_diffuse(self, colour, normal) -> None:
        colour = np.asarray(colour, np.float32)
        self.diffuse = self.diffuse + colour
        self.normal_sum = self.normal_sum + np.maximum(colour @ LUMINANCE, 0)[:, None] * normal

    def add_rough_dielectric(self, ctx, refraction, reflection, ior, roughness, normal, multiscatter=True,
                             fss=None, fresnel=True, fresnel_scale=None, distribution=microfacet.DIST_GGX) -> None:
        """A rough dielectric interface (dielectric.py) of refraction and
        reflection colours (P,3), index ior (P,), roughness (P,): points
        of roughness <= surface.MIRROR_ROUGHNESS are a smooth interface
        (add_dielectric); the others a GGX reflection lobe of Fresnel
        W reflection F_d(c, eta) (Lightcuts shades it) and a rough
        refraction of weight W refraction (specular.py samples it), W the
        glass's multiscatter weight at the view (dielectric.glass_weight;
        fss (P,3) its colour, default the refraction colour; 1 without
        multiscatter), eta = ior through the front face, 1 / ior through
        the back (the hit's geometric normal against the view). fresnel
        False: the refraction takes no Fresnel transmittance (add_dielectric).
        fresnel_scale k (P,3) (None: 1): a tinted Fresnel of transmittance
        1 - R = k (1 - F_d), R = 1 - k (1 - F_d) (the Principled glass's,
        _principled): the refraction (smooth and rough) times k, the
        reflection's Fresnel (1 - k) + k F_d: the rough one's GGX columns A,
        C, the smooth one's reflection (1 - k) + reflection k F_d
        (add_dielectric's constant and F weights). distribution
        microfacet.DIST_GGX or DIST_BECKMANN (Cycles' Beckmann glass: the
        reflection a Beckmann lobe, the refraction sampled from Beckmann's
        visible normals, dielectric.py; pass multiscatter False)."""
        from .. import dielectric
        from ..surface import MIRROR_ROUGHNESS
        refraction = np.asarray(refraction, np.float32)
        reflection = np.asarray(reflection, np.float32)
        if fresnel_scale is None:
            fresnel_scale = np.ones_like(reflection)
        fresnel_scale = np.asarray(fresnel_scale, np.float32)
        refraction = refraction * fresnel_scale                   # (1 - R) = k (1 - F_d)
        rough = np.clip(np.asarray(roughness, np.float64), 0, 1)
        smooth = rough <= MIRROR_ROUGHNESS
        # R = (1 - k) + k F_d of the reflection weight: constant (1 - k), F weight k
        reflection_f = reflection * fresnel_scale
        reflection_c = reflection * (1 - fresnel_scale)
        s1 = smooth.astype(np.float32)
        # (smooth rows: their weight's luminance, Beckmann's part, for Filter Glossy)
        sw = np.maximum((refraction + reflection_f + reflection_c) @ LUMINANCE, 0) * s1
        self.smooth_glass_w = self.smooth_glass_w + sw
        if distribution == microfacet.DIST_BECKMANN:
            self.smooth_beckmann_w = self.smooth_beckmann_w + sw
        if smooth.all():
            self.add_dielectric(refraction, reflection_f, ior, normal, fresnel, reflection_c)
            return
        self.add_dielectric(refraction * s1[:, None], reflection_f * s1[:, None], ior, normal * s1[:, None],
                            fresnel, reflection_c * s1[:, None])
        r1 = 1.0 - s1
        front = np.einsum("ij,ij->i", np.asarray(ctx.geo_normal, np.float32), ctx.incoming) >= 0
        eta = np.where(front, ior, 1.0 / np.maximum(ior, 1e-6))
        mu = np.clip(np.abs(np.einsum("ij,ij->i", normal, ctx.incoming)), 0, 1)
        w = np.ones((rough.size, 3))
        # W only where the glass has a weight (its lobes are W x 0 = 0 elsewhere,
        # e.g. a Principled BSDF of Transmission 0: no glass table built for it)
        glass = (r1 > 0) & (np.any(refraction != 0, axis=1) | np.any(reflection != 0, axis=1))
        if multiscatter and glass.any():
            w[glass] = dielectric.glass_weight(rough[glass], mu[glass], eta[glass],
                                               (refraction if fss is None else np.asarray(fss))[glass])
        w = (w * r1[:, None]).astype(np.float32)
        zero = np.zeros_like(refraction)
        # R = (1 - k) + k F_d: A = W (1 - k) reflection, C = W k reflection
        self.add_ggx(w * reflection * (1 - fresnel_scale), zero, w * reflection * fresnel_scale, rough, eta,
                     normal * r1[:, None], distribution=distribution)
        t = w * refraction
        self.rough_transmission = self.rough_transmission + t
        lum = np.maximum(t @ LUMINANCE, 0)
        self.trough_w = self.trough_w + lum
        if distribution == microfacet.DIST_BECKMANN:
            self.trough_beckmann_w = self.trough_beckmann_w + lum
        self.trough_sum = self.trough_sum + lum * rough
        if not fresnel:
            self.t_free_w = self.t_free_w + lum
        wi = np.maximum((t + w * reflection) @ LUMINANCE, 0)     # (the IOR: shared with smooth interfaces)
        self.ior_w = self.ior_w + wi
        self.ior_sum = self.ior_sum + wi * ior

    def add_dielectric(self, refraction, reflection, ior, normal, fresnel=True, reflection_constant=None) -> None:
        """A smooth interface: refraction and reflection weights (P,3), ior
        (P,): the reflected ray carries reflection_constant + reflection F
        (reflection_constant (P,3), None: 0; the tinted Principled glass's
        (1 - k), add_rough_dielectric). fresnel False (Cycles' Refraction
        BSDF, MicrofacetFresnel::NONE of a refraction-only closure:
        transmittance 1, 0 at total internal reflection, no reflection):
        the refraction takes no (1 - F)."""
        refraction = np.asarray(refraction, np.float32)
        reflection = np.asarray(reflection, np.float32)
        if not fresnel:
            self.t_free_w = self.t_free_w + np.maximum(refraction @ LUMINANCE, 0)
        self.transmission = self.transmission + refraction
        self.transmission_reflection = self.transmission_reflection + reflection
        weight = refraction + reflection
        if reflection_constant is not None:
            reflection_constant = np.asarray(reflection_constant, np.float32)
            self.transmission_reflection_constant = self.transmission_reflection_constant + reflection_constant
            weight = weight + reflection_constant
        w = np.maximum(weight @ LUMINANCE, 0)
        self.ior_w = self.ior_w + w
        self.ior_sum = self.ior_sum + w * ior
        self.normal_sum = self.normal_sum + w[:, None] * normal


def roughness_to_exponent(roughness: np.ndarray) -> np.ndarray:
    """Phong exponent of docs/ARCHITECTURE.md: alpha = r^2, n = 2/alpha^2 - 2."""
    alpha = np.asarray(roughness, np.float64) ** 2
    with np.errstate(divide="ignore"):
        n = np.where(alpha <= 1e-4, MAX_EXPONENT, 2.0 / np.maximum(alpha, 1e-30) ** 2 - 2.0)
    return np.clip(n, 0.0, MAX_EXPONENT).astype(np.float32)


@dataclasses.dataclass
class Terms:
    """A bundle resolved to the surface terms (surface.SurfaceSample's)."""

    diffuse: np.ndarray
    specular: np.ndarray
    exponent: np.ndarray
    normal: np.ndarray
    alpha: np.ndarray
    emission: np.ndarray
    transmission: np.ndarray
    transmission_reflection: np.ndarray
    ior: np.ndarray
    ggx: np.ndarray | None = None   # (P,14) shading.ShadingPoints.ggx (None: no GGX lobe)
    # (P,3) rough dielectric refraction weight and (P,) its roughness
    # (surface.SurfaceSample's; None: none)
    rough_transmission: np.ndarray | None = None
    transmission_roughness: np.ndarray | None = None
    # (P,) the part of the refraction weights taking the Fresnel
    # transmittance 1 - F (surface.SurfaceSample's; None: all)
    transmission_fresnel: np.ndarray | None = None
    # (P,3) the smooth reflection's weight taking no F (surface.SurfaceSample's; None: 0)
    transmission_reflection_constant: np.ndarray | None = None
    # (P,) int8 the rough refraction's microfacet distribution (microfacet.DIST_*;
    # surface.SurfaceSample's; None: GGX)
    transmission_distribution: np.ndarray | None = None


def resolve(bundle: Bundle, shading_normal: np.ndarray) -> Terms:
    """alpha = 1 - mean(transparent); every other term divided by alpha
    (the covered part); one glossy lobe of the weighted roughness (GGX when
    its closures are GGX lobes, alpha = roughness^2, else Phong); the IOR
    weighted likewise; the normal the weighted mean of the closures'."""
    alpha = np.clip(1.0 - np.clip(bundle.transparent, 0, None).mean(axis=1), 0.0, 1.0).astype(np.float32)
    cover = np.where(alpha > 1e-6, 1.0 / np.maximum(alpha, 1e-6), 0.0).astype(np.float32)[:, None]
    rough = np.where(bundle.rough_w > 0, bundle.rough_sum / np.maximum(bundle.rough_w, 1e-30), 0.5)
    exponent = np.where(bundle.rough_w > 0, roughness_to_exponent(rough), 0.0).astype(np.float32)
    ior = np.where(bundle.ior_w > 0, bundle.ior_sum / np.maximum(bundle.ior_w, 1e-30), 1.5)
    length = np.linalg.norm(bundle.normal_sum, axis=1, keepdims=True)
    normal = np.where(length > 1e-12, bundle.normal_sum / np.maximum(length, 1e-30), shading_normal)
    specular = np.clip(bundle.specular * cover, 0, 1).astype(np.float32)
    ggx = None
    is_ggx = (bundle.specular.max(axis=1) > 0) & (
        (np.abs(bundle.ggx_a) + np.abs(bundle.ggx_b) + np.abs(bundle.ggx_c)).max(axis=1) > 0)
    if is_ggx.any():
        ggx = np.zeros((alpha.shape[0], microfacet.GGX_COLUMNS), np.float32)
        # a2 = alpha^2 = roughness^4 (a floor keeps the lobe finite: smoother is a mirror, surface.py)
        ggx[:, 0] = np.where(is_ggx, np.maximum(np.asarray(rough, np.float64) ** 4, 1e-12), 0)
        ggx[:, 1] = np.where(bundle.eta_w > 0, bundle.eta_sum / np.maximum(bundle.eta_w, 1e-30), 1.5)
        ggx[:, 2:5] = bundle.ggx_a * cover
        ggx[:, 5:8] = bundle.ggx_b * cover
        ggx[:, 8:11] = bundle.ggx_c * cover
        ggx[:, 11:14] = bundle.ggx_e * cover
        # the distribution of the largest part of the lobes' weight (Bundle)
        w_ggx = bundle.rough_w - bundle.beckmann_w - bundle.ashikhmin_w
        dist = np.where((bundle.beckmann_w > w_ggx) & (bundle.beckmann_w >= bundle.ashikhmin_w),
                        microfacet.DIST_BECKMANN,
                        np.where(bundle.ashikhmin_w > np.maximum(w_ggx, bundle.beckmann_w),
                                 microfacet.DIST_ASHIKHMIN_SHIRLEY, microfacet.DIST_GGX))
        ggx[:, microfacet.DIST_COLUMN] = dist
        ggx[~is_ggx, 2:] = 0
        # the GGX rows' rho_s is their Fresnel bound (not clipped to 1: the
        # multiscatter weight may exceed it)
        specular = np.where(is_ggx[:, None], (bundle.specular * cover).astype(np.float32), specular)
        exponent = np.where(is_ggx, 0, exponent).astype(np.float32)
    rough_t = t_rough = t_dist = None
    if bundle.trough_beckmann_w.max(initial=0) > 0 or bundle.smooth_beckmann_w.max(initial=0) > 0:
        # (the larger part of the rough refractions' weight; without one, of the smooth ones')
        beckmann = np.where(bundle.trough_w > 0, bundle.trough_beckmann_w > 0.5 * bundle.trough_w,
                            bundle.smooth_beckmann_w > 0.5 * bundle.smooth_glass_w)
        t_dist = np.where(beckmann, microfacet.DIST_BECKMANN, microfacet.DIST_GGX).astype(np.int8)
    if bundle.rough_transmission.max(initial=0) > 0:
        # (the multiscatter weight may exceed 1: not clipped)
        rough_t = np.clip(bundle.rough_transmission * cover, 0, None).astype(np.float32)
        t_rough = np.where(bundle.trough_w > 0, bundle.trough_sum / np.maximum(bundle.trough_w, 1e-30),
                           0).astype(np.float32)
    # q = 1 - (weight without Fresnel) / (all refraction weight), luminances
    t_all = np.maximum(bundle.transmission @ LUMINANCE, 0) + np.maximum(bundle.rough_transmission @ LUMINANCE, 0)
    t_fresnel = np.where(t_all > 0, np.clip(1 - bundle.t_free_w / np.maximum(t_all, 1e-30), 0, 1),
                         1).astype(np.float32)
    return Terms(
        # (not clipped to 1: Cycles renders a Diffuse BSDF's colour, its
        # closure weight, and a Principled BSDF's diffuse lobe of its Base
        # Color unclamped, so albedos above 1 add light)
        diffuse=np.clip(bundle.diffuse * cover, 0, None).astype(np.float32),
        specular=specular,
        ggx=ggx,
        exponent=exponent,
        normal=np.ascontiguousarray(normal, np.float32),
        alpha=alpha,
        emission=np.clip(bundle.emission * cover, 0, None).astype(np.float32),
        # (not clipped to 1: a tinted glass's k (1 - F_d) sqrt(Base) weight,
        # add_rough_dielectric, has k up to 1 / (1 - F0); the ray carries <= 1)
        transmission=np.clip(bundle.transmission * cover, 0, None).astype(np.float32),
        # (nor this: a tinted glass's F weight k up to 1 / (1 - F0), its
        # constant 1 - k below 0; Cycles clips neither a Glass BSDF's colour)
        transmission_reflection=np.clip(bundle.transmission_reflection * cover, 0, None).astype(np.float32),
        ior=np.maximum(ior, 1.0).astype(np.float32),
        rough_transmission=rough_t,
        transmission_roughness=t_rough,
        transmission_fresnel=t_fresnel,
        # (negative where the tint is below 1: R = f0 T at F = F0, surface.py)
        transmission_reflection_constant=(
            np.clip(bundle.transmission_reflection_constant * cover, -1, 1).astype(np.float32)
            if np.abs(bundle.transmission_reflection_constant).max(initial=0) > 0 else None),
        transmission_distribution=t_dist,
    )


def phong_fallback(terms: Terms) -> tuple:
    """(specular (P,3), exponent (P,)): a normalised Phong lobe standing for
    the GGX lobes of ``terms`` where a consumer does not evaluate materials
    per point (the Scene's mat_* constants): rho_s = F(1) the lobe's Fresnel
    factor head-on (its weights included), n = 2 / alpha^2 - 2. Elsewhere
    the terms' own."""
    if terms.ggx is None:
        return terms.specular, terms.exponent
    g = terms.ggx
    is_ggx = g[:, 0] > 0
    f1 = g[:, 2:5] + g[:, 8:11] * microfacet.fresnel_dielectric(np.ones(g.shape[0]), g[:, 1])[:, None]
    spec = np.where(is_ggx[:, None], np.clip(f1, 0, 1), terms.specular).astype(np.float32)
    expo = np.where(is_ggx, roughness_to_exponent(np.asarray(g[:, 0], np.float64) ** 0.25), terms.exponent)
    return spec, expo.astype(np.float32)
