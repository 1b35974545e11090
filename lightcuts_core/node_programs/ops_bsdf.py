"""Shader nodes: Principled BSDF, Diffuse, Glossy / Anisotropic (GGX,
Beckmann, Ashikhmin-Shirley), Emission, Transparent, Glass / Refraction
(dielectric), Mix Shader, Add Shader: each adds its closures to a
``closures.Bundle``.

Follows Cycles' intern/cycles/kernel/svm/closure.h (svm_node_closure_bsdf,
svm_node_mix_closure, the Principled BSDF's layering weights) and
kernel/closure/bsdf_microfacet.h.
"""

from __future__ import annotations

import numpy as np

from .. import microfacet, path_state
from .closures import Bundle
from .context import _normal_arg
from .op_table import _op
from .values import _f, _v


@_op("principled", 1)
def _principled(ctx, args, p):
    """args: base, metallic, roughness, ior, alpha, normal, specular level,
    specular tint, transmission, emission colour, emission strength.

    Cycles 5.0's layering (intern/cycles/kernel/svm/closure.h, Principled
    BSDF, Multiscatter GGX, addon/export/materials.py): (1-a) Transparent +
    a (emission + m metal + (1-m) (t glass + (1-t) (specular over
    diffuse))). GGX lobes of alpha = roughness^2 (microfacet.py):

    - metal: F82-tint Fresnel (Kutz et al. 2021) of F0 = min(Base Color, 1)
      and tint min(Specular Tint, 1): mix(F0, 1, (1-c)^5) - b c (1-c)^6,
      F_ss = mix(F0, 1, 1/21) - b / 126 (microfacet.f82_tint_b).
    - dielectric specular: Specular IOR Level s scales F0 = ((IOR-1)/(IOR+1))^2
      by 2 s (0.5: unchanged) and the IOR follows, eta = (1 + sqrt F0) / (1 -
      sqrt F0); Fresnel mix(F0 T, 1, (F_d(c, eta) - F0) / (1 - F0)) (T the
      Specular Tint); F_ss the same remap of Kulla & Conty's mean F_d.
    - each lobe times its multiscatter weight W(mu_o) (microfacet.multiscatter_weight)
      unless params "multiscatter" is False (the node's GGX distribution:
      Cycles' is_multiggx false, W = 1 and the layer's albedo without it).
    - the diffuse base under the dielectric layer: weight w (1 - max_c
      A_c), A = E(mu_o) W mix(F0 T, 1, s(mu_o)) the layer's albedo at the
      view (Cycles' closure_layering_weight of bsdf_albedo; s the remap's
      mean over the lobe, microfacet.remap_s).
    - Reflective Caustics off, as the engine renders (addon/export/light_paths.py):
      at a point reached by a diffuse-scattered ray (ctx.path's DIFFUSE flag:
      a VPL's particle hit, a compensation point) Cycles sets up neither the
      metal nor the dielectric specular closure (closure.h: reflective_caustics
      = caustics_reflective || !(path_flag & PATH_RAY_DIFFUSE)), so the
      diffuse base there is w Base Color, not attenuated by the layer's albedo.
    - glass (Transmission): Fresnel R = mix(F0 T, 1, s), s = (F_d - F0) /
      (1 - F0), refraction (1 - R) sqrt(Base Color) per channel (Cycles'
      generalized Schlick glass; add_rough_dielectric's fresnel_scale)."""
    n = ctx.n
    base = np.clip(_v(args[0], n), 0, None)
    metallic = np.clip(_f(args[1], n), 0, 1)
    rough = np.clip(_f(args[2], n), 0, 1)
    ior = np.maximum(_f(args[3], n), 1.0)
    alpha = np.clip(_f(args[4], n), 0, 1)
    normal = _normal_arg(ctx, args[5])
    level = np.maximum(_f(args[6], n), 0)
    tint = np.clip(_v(args[7], n), 0, None)
    trans = np.clip(_f(args[8], n), 0, 1)
    emission = _v(args[9], n) * np.maximum(_f(args[10], n), 0)[:, None]
    multi = bool(p.get("multiscatter", True))
    b = Bundle.zeros(n)
    b.transparent = np.repeat((1 - alpha)[:, None], 3, axis=1)
    b.emission = alpha[:, None] * emission
    clamped = np.minimum(base, 1)
    mu = np.clip(np.abs(np.einsum("ij,ij->i", normal, ctx.incoming)), 0, 1)
    zero = np.zeros((n, 3), np.float32)
    # reflective_caustics = caustics_reflective (off) || !(path_flag & PATH_RAY_DIFFUSE)
    reflective = (np.asarray(ctx.path.flags) & path_state.DIFFUSE) == 0          # (P,) bool
    # metal: F = mix(F0, 1, (1-c)^5) - e c (1-c)^6 (A = F0, B = 1 - F0, E = e),
    # W with F_ss = mix(F0, 1, 1/21) - e / 126
    wm = alpha * metallic * reflective
    if np.any(wm > 0):
        e82 = microfacet.f82_tint_b(clamped, np.minimum(tint, 1))
        fss = np.clip(clamped + (1 - clamped) / 21 - e82 / 126, 0, 1)
        w3 = wm[:, None] * (microfacet.multiscatter_weight(rough, mu, fss) if multi else np.ones((n, 3)))
        b.add_ggx(w3 * clamped, w3 * (1 - clamped), zero, rough, np.full(n, 1.5), normal, w3 * e82)
    w = alpha * (1 - metallic)
    trans_tint = np.sqrt(clamped)          # (Cycles' transmission tint, its F_ss)
    # the glass's Fresnel (Cycles 5.0.1 svm/closure.h: generalized Schlick of
    # f0 = saturate(F0(ior) T), f90 = 1, exponent -ior; bsdf_microfacet.h
    # microfacet_fresnel): R = mix(f0 T, 1, s), s = saturate((F_d - F0) / (1 - F0)),
    # refraction (1 - R) sqrt(Base) = k (1 - F_d) sqrt(Base), k = (1 - f0 T) / (1 - F0)
    f0g = microfacet.f0_from_ior(ior.astype(np.float64))
    k_tint = (1 - np.clip(f0g[:, None] * tint, 0, 1)) / np.maximum(1 - f0g, 1e-6)[:, None]
    b.add_rough_dielectric(ctx, (w * trans)[:, None] * trans_tint, np.repeat((w * trans)[:, None], 3, axis=1),
                           ior, rough, normal, multiscatter=multi, fss=trans_tint, fresnel_scale=k_tint)
    w = w * (1 - trans)
    # Specular IOR Level: F0 *= 2 level, eta = ior_from_F0(F0)
    f0 = microfacet.f0_from_ior(ior.astype(np.float64))
    adjust = level != 0.5
    f0 = np.where(adjust, f0 * 2 * level, f0)
    eta = np.where(adjust, microfacet.ior_from_f0(f0), ior)
    f0r = microfacet.f0_from_ior(eta)                      # F0 of eta (f0 unless clamped at 0.99)
    layer = (eta != 1.0) & reflective          # no specular layer, no attenuation below it, where not
    f0t = np.clip(f0[:, None] * tint, 0, 1)                # Cycles saturates F0 T
    # mix(f0 T, 1, (F_d - f0r) / (1 - f0r)) = A + C F_d
    cc = (1 - f0t) / np.maximum(1 - f0r, 1e-6)[:, None]
    aa = f0t - cc * f0r[:, None]
    s_ss = np.clip((microfacet.dielectric_fss(eta) - f0r) / np.maximum(1 - f0r, 1e-6), 0, 1)
    fss = f0t + (1 - f0t) * s_ss[:, None]
    wd = microfacet.multiscatter_weight(rough, mu, fss) if multi else np.ones((n, 3))    # (P,3)
    lw = (w * layer)[:, None] * wd
    b.add_ggx(lw * aa, zero, lw * cc, rough, eta, normal)
    # layering: the diffuse base gets w (1 - max_c albedo_c)
    s_tab = microfacet.remap_s(rough, mu, eta)
    albedo = microfacet.albedo_e(rough, mu)[:, None] * wd * (f0t + (1 - f0t) * s_tab[:, None])
    below = np.where(layer, np.clip(1 - albedo.max(axis=1), 0, 1), 1.0)
    b.add_diffuse((w * below)[:, None] * base, normal)
    return b,


@_op("bsdf_diffuse", 1)
def _bsdf_diffuse(ctx, args, p):
    b = Bundle.zeros(ctx.n)
    b.add_diffuse(_v(args[0], ctx.n), _normal_arg(ctx, args[1]))
    return b,


@_op("bsdf_glossy", 1)
def _bsdf_glossy(ctx, args, p):
    """args colour K, roughness, normal[, edge tint] (Glossy / Metallic
    BSDF): a GGX lobe of alpha = roughness^2. Glossy: constant Fresnel, A =
    K (Cycles' bsdf_microfacet_setup_fresnel_constant, F_ss = K); params
    "schlick" (Metallic BSDF, F82): the F82-tint Fresnel of F0 = K and the
    edge tint (the Principled metal's). Params "multiscatter" (default True,
    Blender's Multiscatter GGX): the lobe times its multiscatter weight;
    "distribution" "BECKMANN" or "ASHIKHMIN_SHIRLEY" (default GGX): the
    lobe's D and Smith G (microfacet.DIST_*), the Fresnel columns as GGX's."""
    n = ctx.n
    k = np.clip(_v(args[0], n), 0, None)
    rough = np.clip(_f(args[1], n), 0, 1)
    normal = _normal_arg(ctx, args[2])
    schlick = bool(p.get("schlick", False))
    if schlick:
        k = np.minimum(k, 1)
    b = Bundle.zeros(n)
    w = np.ones((n, 3))
    zero = np.zeros((n, 3), np.float32)
    e82 = zero
    fss = k
    if schlick:
        tint = np.clip(_v(args[3], n), 0, 1) if len(args) > 3 and args[3] is not None else np.ones((n, 3))
        e82 = microfacet.f82_tint_b(k, tint)
        fss = np.clip(k + (1 - k) / 21 - e82 / 126, 0, 1)
    if p.get("multiscatter", True):
        mu = np.clip(np.abs(np.einsum("ij,ij->i", normal, ctx.incoming)), 0, 1)
        w = microfacet.multiscatter_weight(rough, mu, fss)
    dist = _DISTRIBUTIONS.get(p.get("distribution", "GGX"), microfacet.DIST_GGX)
    b.add_ggx(w * k, w * (1 - k) if schlick else zero, zero, rough, np.full(n, 1.5), normal, w * e82,
              distribution=dist)
    return b,


# bsdf_glossy's "distribution" param -> microfacet.DIST_*
_DISTRIBUTIONS = {"GGX": microfacet.DIST_GGX, "BECKMANN": microfacet.DIST_BECKMANN,
                  "ASHIKHMIN_SHIRLEY": microfacet.DIST_ASHIKHMIN_SHIRLEY}


@_op("emission", 1)
def _emission(ctx, args, p):
    b = Bundle.zeros(ctx.n)
    b.emission = _v(args[0], ctx.n) * np.maximum(_f(args[1], ctx.n), 0)[:, None]
    return b,


@_op("transparent", 1)
def _transparent(ctx, args, p):
    b = Bundle.zeros(ctx.n)
    b.transparent = np.clip(_v(args[0], ctx.n), 0, None)
    return b,


@_op("dielectric", 1)
def _dielectric(ctx, args, p):
    """Glass (params reflect True) or Refraction BSDF (reflect False): args
    colour, ior, normal[, roughness] (Bundle.add_rough_dielectric; params
    "multiscatter": Blender's Multiscatter GGX, default True;
    "distribution": "BECKMANN" or "GGX" (default), Cycles' Beckmann or GGX
    glass, dielectric.py). The
    Refraction BSDF's refraction takes no Fresnel factor (Cycles 5.0.1:
    bsdf_microfacet_ggx_refraction_setup, MicrofacetFresnel::NONE)."""
    n = ctx.n
    c = np.clip(_v(args[0], n), 0, None)
    b = Bundle.zeros(n)
    rough = _f(args[3], n) if len(args) > 3 and args[3] is not None else np.zeros(n, np.float32)
    b.add_rough_dielectric(ctx, c, c if p.get("reflect", True) else np.zeros_like(c),
                           np.maximum(_f(args[1], n), 1.0), rough, _normal_arg(ctx, args[2]),
                           multiscatter=bool(p.get("multiscatter", True)), fresnel=bool(p.get("reflect", True)),
                           distribution=_DISTRIBUTIONS.get(p.get("distribution", "GGX"), microfacet.DIST_GGX))
    return b,


@_op("mix_shader", 1)
def _mix_shader(ctx, args, p):
    """(1 - f) A + f B, f clamped to [0, 1]; an unconnected side is no closure."""
    f = np.clip(_f(args[0], ctx.n), 0, 1)
    a = args[1] if isinstance(args[1], Bundle) else Bundle.zeros(ctx.n)
    b = args[2] if isinstance(args[2], Bundle) else Bundle.zeros(ctx.n)
    return a.scaled(1 - f) + b.scaled(f),


@_op("add_shader", 1)
def _add_shader(ctx, args, p):
    a = args[0] if isinstance(args[0], Bundle) else Bundle.zeros(ctx.n)
    b = args[1] if isinstance(args[1], Bundle) else Bundle.zeros(ctx.n)
    return a + b,
