"""Shader node programs: a material's node graph as a flat list of
operations, evaluated vectorised over the P hit points of that material.

A ``Program`` is what the add-on (addon/export/nodes.py) makes of a
Blender node tree: ``ops`` in dependency order, each writing its outputs to
numbered registers; every argument is a register number or a constant (a
list of 1 or 3 floats). Values are ``(P,)`` floats, ``(P,3)`` vectors and
colours, or ``Bundle``s of closures. The register ``surface`` holds the
material's closure bundle. ``evaluate(program, ctx)`` runs the ops in order
(one numpy call per operation for all P points: the loop is over the
program's operations, never over points).

Semantics follow Cycles 5.0's SVM nodes (intern/cycles/kernel/svm/*.h):
the closure weights of closure.h (see addon/export/materials.py for the
layering), math.h / math_util.h (safe division, power, modulo),
mix.h / color_util.h (blend modes), ramp.h (256-entry tables, linear
lookup), mapping.h (Euler XYZ rotation R = Rz Ry Rx), checker.h, gradient.h,
normal_map.h (tangent space: N = x T + y B + z N, B = sign (N x T)),
bump.h (the height at three points, the surface gradient of Mikkelsen
2010).

Inputs of a program come from the hit (``Context``): ``attribute`` (a
per-corner attribute interpolated with the hit's barycentrics: "uv:NAME",
"color:NAME", "tangent:NAME" (xyz + sign), "generated", "object"),
``position``, ``normal`` (the interpolated shading normal), ``geo_normal``,
``incoming`` (towards the viewer), ``footprint`` (the ray's width at the
hit, metres, for texture filtering), and ``camera_to_world`` (Cycles'
camera space, for Vector Transform; the object's transform is the
attribute "object_matrix", its 3 x 4 rows per corner).

Programs are saved in the scene's ``.npz`` as JSON (``to_json`` /
``from_json``); images as arrays (textures.py).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from . import ambient_occlusion as _ao
from . import bevel as _bevel
from . import ray_differentials as _ray_differentials
from . import environment_texture as _environment
from . import light_falloff as _light_falloff
from . import sky as _sky
from . import ies as _ies
from . import blackbody as _blackbody
from . import brick as _brick
from . import gabor as _gabor
from . import hash as _hash
from . import microfacet
from . import magic as _magic
from . import noise as _noise
from . import voronoi as _voronoi
from . import wave as _wave
from . import path_state
from .wavelength import wavelength_rgb as _wavelength_rgb
from . import textures as _textures
from . import texture_mapping as _texture_mapping
from .shading import LUMINANCE
MAX_EXPONENT = 10000.0


# ---------------------------------------------------------------------------
# the IR
# ---------------------------------------------------------------------------
@dataclasses.dataclass
class Op:
    """One operation: ``kind`` (a key of OPS), ``out`` its first output
    register (outputs are consecutive), ``args`` register numbers (int) or
    constants (list of floats; None = not connected), ``params`` its
    settings (JSON-able)."""

    kind: str
    out: int
    args: list
    params: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Program:
    """ops in dependency order; n_registers; surface: the register of the
    closure bundle; attributes: the per-corner attributes it reads;
    textures: indices (into Scene.textures) it looks up."""

    ops: list
    n_registers: int
    surface: int
    attributes: list = dataclasses.field(default_factory=list)
    textures: list = dataclasses.field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps({"ops": [[o.kind, o.out, o.args, o.params] for o in self.ops],
                           "n_registers": self.n_registers, "surface": self.surface,
                           "attributes": self.attributes, "textures": self.textures})

    @staticmethod
    def from_json(text: str) -> "Program":
        d = json.loads(text)
        ops = [Op(k, int(o), list(a), dict(p)) for k, o, a, p in d["ops"]]
        prog = Program(ops, int(d["n_registers"]), int(d["surface"]), list(d["attributes"]),
                       list(d["textures"]))
        prog.check()
        return prog

    def check(self) -> "Program":
        """Raises ValueError when an op is unknown or reads a register not yet written."""
        written = set()
        for op in self.ops:
            if op.kind not in OPS:
                raise ValueError(f"shader program: unknown operation '{op.kind}'")
            for a in op.args:
                if isinstance(a, int) and a not in written:
                    raise ValueError(f"shader program: '{op.kind}' reads register {a} before it is written")
            written.update(range(op.out, op.out + OPS[op.kind].n_out))
        if self.surface not in written:
            raise ValueError("shader program: the surface register is never written")
        return self


# ---------------------------------------------------------------------------
# evaluation context
# ---------------------------------------------------------------------------
class Context:
    """The hit points one program is evaluated at (P points).

    ``attribute_fn(name) -> (P,C) float32 or None`` interpolates a
    per-corner attribute; ``gradient_fn(name) -> (P,C,3)`` its world-space
    gradient along the triangle (for bump's shifted evaluations).
    ``occluder``: an ambient_occlusion.Occluder (the scene's ray tracer, for
    the Ambient Occlusion node's rays) or None (AO 1: no rays here).
    """

    occluder = None

    def __init__(self, n, position, normal, geo_normal, incoming, footprint, attribute_fn,
                 gradient_fn=None, textures=(), camera_to_world=None, window_fn=None, path=None,
                 triangles_fn=None, dP=None):
        self.n = int(n)
        # (P,) the points' triangles (the Bevel's own object), or None
        self.tri = None
        # (P,) Cycles' min_ray_pdf of the points' paths (the Bevel's rule), or None (inf)
        self.min_ray_pdf = None
        # (P,) Cycles' compact ray differential of position at each point
        # (sd->dP, metres: ray_differentials.py), or None (no camera ray)
        self.dP = dP
        # path_state.PathState of the rays that reached the points (Light
        # Path); None: camera rays of unknown length
        self.path = path_state.PathState.camera(self.n) if path is None else path
        # triangles_fn() -> (P,3,3) world-space corners of each point's triangle, or None
        self.triangles_fn = triangles_fn
        # window_fn(position (P,3)) -> (P,3) the Texture Coordinate's Window, or None
        self.window_fn = window_fn
        # (4,4) Cycles' camera-to-world (Vector Transform's camera space); None = identity
        self.camera_to_world = camera_to_world
        self.position = position
        self.normal = normal
        self.geo_normal = geo_normal
        self.incoming = incoming
        self.footprint = footprint
        self._attribute_fn = attribute_fn
        self._gradient_fn = gradient_fn
        self.textures = textures
        self._cache: dict = {}
        self.offset = None  # (P,3) world shift of a bump evaluation

    def attribute(self, name: str) -> np.ndarray:
        if name not in self._cache:
            value = self._attribute_fn(name)
            if value is None:
                value = np.zeros((self.n, 4 if name.startswith(("color:", "tangent:")) else 3), np.float32)
            if self.offset is not None and self._gradient_fn is not None and not name.startswith("tangent:"):
                grad = self._gradient_fn(name)
                if grad is not None:
                    value = value + np.einsum("pcj,pj->pc", grad, self.offset)
            self._cache[name] = np.asarray(value, np.float32)
        return self._cache[name]

    def shifted(self, offset: np.ndarray) -> "Context":
        """The same points moved by ``offset (P,3)`` along their surface."""
        ctx = Context(self.n, self.position + offset, self.normal, self.geo_normal, self.incoming,
                      self.footprint, self._attribute_fn, self._gradient_fn, self.textures, self.camera_to_world,
                      self.window_fn, self.path, self.triangles_fn, self.dP)
        ctx.offset = offset if self.offset is None else self.offset + offset
        ctx.occluder = self.occluder
        ctx.tri = self.tri
        ctx.min_ray_pdf = self.min_ray_pdf
        return ctx


# ---------------------------------------------------------------------------
# closures
# ---------------------------------------------------------------------------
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
        from . import dielectric
        from .surface import MIRROR_ROUGHNESS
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


# ---------------------------------------------------------------------------
# operations
# ---------------------------------------------------------------------------
@dataclasses.dataclass
class OpDef:
    fn: object
    n_out: int = 1


OPS: dict[str, OpDef] = {}
_F32 = np.float32


def _op(name, n_out=1):
    def deco(fn):
        OPS[name] = OpDef(fn, n_out)
        return fn
    return deco


def _f(x, n):
    """(P,) float32 of a float argument."""
    x = np.asarray(x, np.float32)
    if x.ndim == 2:
        x = x[:, 0] if x.shape[1] == 1 else x[:, :3] @ LUMINANCE
    elif x.ndim == 1 and x.shape[0] != n:
        x = x[0] if x.shape[0] == 1 else x[:3] @ LUMINANCE
    return np.broadcast_to(x, (n,)).astype(np.float32)


def _v(x, n):
    """(P,3) float32 of a vector / colour argument (a float is repeated)."""
    x = np.asarray(x, np.float32)
    if x.ndim == 0:
        x = np.full(3, x, np.float32)
    elif x.ndim == 1 and x.shape[0] == n and n != 3:
        x = x[:, None]
    elif x.ndim == 1 and x.shape[0] not in (3,):
        x = np.full(3, x[0], np.float32) if x.shape[0] == 1 else x[:3]
    elif x.ndim == 2 and x.shape[1] != 3:
        x = x[:, :1] if x.shape[1] == 1 else x[:, :3]
    return np.ascontiguousarray(np.broadcast_to(x, (n, 3)), np.float32)


def _normal_arg(ctx, x):
    """A closure's (or Bump's) Normal input in the engine's convention: the
    unflipped side (render.surface_points faces it to the viewer). Node
    values are Cycles' (sd->N on the viewer's side: Geometry, Normal Map,
    Bump outputs negated on a backfacing hit), so a linked normal is
    negated back there; unlinked: the shading normal."""
    if x is None:
        return ctx.normal
    n = viewer_side(ctx, _v(x, ctx.n))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-30), ctx.normal)


# -- inputs ------------------------------------------------------------------
@_op("attribute", 1)
def _attribute(ctx, args, p):
    """params: name, channels (2: a UV map as a vector with z = 0, 3, 4)."""
    a = ctx.attribute(p["name"])
    if p.get("output") == "alpha":
        return (a[:, 3] if a.shape[1] > 3 else np.ones(ctx.n, np.float32)),
    out = np.zeros((ctx.n, 3), np.float32)
    c = min(a.shape[1], 3)
    out[:, :c] = a[:, :c]
    return out,


def backfacing(ctx) -> np.ndarray:
    """(P,) bool: the hit seen from behind, wi . Ng < 0 (Cycles'
    shader_setup_from_ray, SD_BACKFACING; wi = ctx.incoming points towards
    the viewer)."""
    return np.sum(np.asarray(ctx.geo_normal, np.float64) * np.asarray(ctx.incoming, np.float64), axis=1) < 0


def viewer_side(ctx, v) -> np.ndarray:
    """(P,3) v negated where the hit is backfacing: Cycles' sd->N = -N and
    sd->Ng = -Ng there (shader_setup_from_ray)."""
    return np.where(backfacing(ctx)[:, None], -v, v).astype(np.float32)


@_op("geometry", 1)
def _geometry(ctx, args, p):
    """Geometry (svm_node_geometry): params which = position (P) | normal
    (sd->N) | geo_normal (sd->Ng) | incoming (sd->wi) | object_normal (the
    Texture Coordinate's Normal: args the object-space normal, negated
    with sd->N). sd->N and sd->Ng are on the viewer's side: negated on a
    backfacing hit; wi and P are not."""
    which = p["which"]
    if which == "object_normal":
        return viewer_side(ctx, _v(args[0], ctx.n)),
    if which in ("normal", "geo_normal"):
        return viewer_side(ctx, ctx.normal if which == "normal" else ctx.geo_normal),
    return {"position": ctx.position, "incoming": ctx.incoming}[which],


@_op("const", 1)
def _const(ctx, args, p):
    v = np.asarray(args[0], np.float32)
    return (_f(v, ctx.n) if v.size == 1 else _v(v, ctx.n)),


# -- converters --------------------------------------------------------------
@_op("to_float", 1)
def _to_float(ctx, args, p):
    """colour -> float: luminance (Cycles' rgb_to_gray); vector -> the mean
    of its components (params mode = 'color' | 'vector')."""
    x = _v(args[0], ctx.n)
    return (x @ LUMINANCE if p.get("mode", "color") == "color" else x.mean(axis=1)),


@_op("math", 1)
def _math(ctx, args, p):
    n = ctx.n
    a = _f(args[0], n).astype(np.float64)
    b = _f(args[1], n).astype(np.float64) if len(args) > 1 and args[1] is not None else np.zeros(n)
    c = _f(args[2], n).astype(np.float64) if len(args) > 2 and args[2] is not None else np.zeros(n)
    r = _math_fn(p["operation"], a, b, c)
    if p.get("clamp"):
        r = np.clip(r, 0.0, 1.0)
    return np.nan_to_num(r, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


def _safe_div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b != 0, a / np.where(b != 0, b, 1), 0.0)


def _math_fn(op, a, b, c):
    with np.errstate(all="ignore"):
        if op == "ADD": return a + b
        if op == "SUBTRACT": return a - b
        if op == "MULTIPLY": return a * b
        if op == "DIVIDE": return _safe_div(a, b)
        if op == "MULTIPLY_ADD": return a * b + c
        if op == "POWER":  # Cycles safe_powf: negative base only with an integer exponent
            ok = (a >= 0) | (b == np.round(b))
            return np.where(ok, np.power(np.where(ok, a, 1.0), b), 0.0)
        if op == "LOGARITHM":
            return np.where((a > 0) & (b > 0) & (b != 1), np.log(np.maximum(a, 1e-300)) / np.log(np.where((b > 0) & (b != 1), b, 2.0)), 0.0)
        if op == "SQRT": return np.where(a > 0, np.sqrt(np.maximum(a, 0)), 0.0)
        if op == "INVERSE_SQRT": return np.where(a > 0, 1.0 / np.sqrt(np.where(a > 0, a, 1)), 0.0)
        if op == "ABSOLUTE": return np.abs(a)
        if op == "EXPONENT": return np.exp(a)
        if op == "MINIMUM": return np.minimum(a, b)
        if op == "MAXIMUM": return np.maximum(a, b)
        if op == "LESS_THAN": return (a < b).astype(float)
        if op == "GREATER_THAN": return (a > b).astype(float)
        if op == "SIGN": return np.sign(a)
        # Cycles svm_math: (a == b) || |a - b| <= max(c, FLT_EPSILON)
        if op == "COMPARE": return ((a == b) | (np.abs(a - b) <= np.maximum(c, FLT_EPSILON))).astype(float)
        if op == "ROUND": return np.floor(a + 0.5)
        if op == "FLOOR": return np.floor(a)
        if op == "CEIL": return np.ceil(a)
        if op == "TRUNC": return np.trunc(a)
        if op == "FRACT": return a - np.floor(a)
        if op == "MODULO": return np.where(b != 0, np.fmod(a, np.where(b != 0, b, 1)), 0.0)
        if op == "FLOORED_MODULO": return np.where(b != 0, a - np.floor(_safe_div(a, b)) * b, 0.0)
        if op == "WRAP":
            rng = a * 0 + (b - c)
            return np.where(rng != 0, a - rng * np.floor(_safe_div(a - c, rng)), c)
        if op == "SNAP": return np.floor(_safe_div(a, b)) * b
        if op == "PINGPONG":
            return np.where(b != 0, np.abs(_fract_d((a - b) / np.where(b != 0, 2 * b, 1)) * 2 * b - b), 0.0)
        if op == "SINE": return np.sin(a)
        if op == "COSINE": return np.cos(a)
        if op == "TANGENT": return np.tan(a)
        # Cycles safe_asinf / safe_acosf: asin(clamp(a, -1, 1)), acos(clamp(a, -1, 1))
        if op == "ARCSINE": return np.arcsin(np.clip(a, -1, 1))
        if op == "ARCCOSINE": return np.arccos(np.clip(a, -1, 1))
        if op == "ARCTANGENT": return np.arctan(a)
        if op == "ARCTAN2": return np.arctan2(a, b)
        if op == "SINH": return np.sinh(a)
        if op == "COSH": return np.cosh(a)
        if op == "TANH": return np.tanh(a)
        if op == "RADIANS": return a * (math.pi / 180)
        if op == "DEGREES": return a * (180 / math.pi)
        if op == "SMOOTH_MIN":
            h = np.where(c != 0, np.maximum(c - np.abs(a - b), 0) / np.where(c != 0, c, 1), 0.0)
            return np.minimum(a, b) - h ** 3 * c / 6
        if op == "SMOOTH_MAX":
            h = np.where(c != 0, np.maximum(c - np.abs(a - b), 0) / np.where(c != 0, c, 1), 0.0)
            return np.maximum(a, b) + h ** 3 * c / 6
    raise ValueError(f"math: operation {op} is not supported")


FLT_EPSILON = float(np.finfo(np.float32).eps)     # C's FLT_EPSILON, Cycles' Compare floor

MATH_OPERATIONS = frozenset(
    "ADD SUBTRACT MULTIPLY DIVIDE MULTIPLY_ADD POWER LOGARITHM SQRT INVERSE_SQRT ABSOLUTE EXPONENT "
    "MINIMUM MAXIMUM LESS_THAN GREATER_THAN SIGN COMPARE ROUND FLOOR CEIL TRUNC FRACT MODULO "
    "FLOORED_MODULO WRAP SNAP PINGPONG SINE COSINE TANGENT ARCSINE ARCCOSINE ARCTANGENT ARCTAN2 "
    "SINH COSH TANH RADIANS DEGREES SMOOTH_MIN SMOOTH_MAX".split())


def _fract_d(x):
    return x - np.floor(x)


@_op("vector_math", 2)
def _vector_math(ctx, args, p):
    """outputs: Vector (P,3), Value (P,)."""
    n = ctx.n
    a = _v(args[0], n).astype(np.float64)
    b = _v(args[1], n).astype(np.float64) if len(args) > 1 and args[1] is not None else np.zeros((n, 3))
    c = _v(args[2], n).astype(np.float64) if len(args) > 2 and args[2] is not None else np.zeros((n, 3))
    s = _f(args[3], n).astype(np.float64)[:, None] if len(args) > 3 and args[3] is not None else np.ones((n, 1))
    op = p["operation"]
    val = np.zeros(n)
    vec = np.zeros((n, 3))
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    with np.errstate(all="ignore"):
        if op == "ADD": vec = a + b
        elif op == "SUBTRACT": vec = a - b
        elif op == "MULTIPLY": vec = a * b
        elif op == "DIVIDE": vec = _safe_div(a, b)
        elif op == "MULTIPLY_ADD": vec = a * b + c
        elif op == "CROSS_PRODUCT": vec = np.cross(a, b)
        elif op == "PROJECT":
            bb = dot(b, b)[:, None]
            vec = np.where(bb != 0, b * dot(a, b)[:, None] / np.where(bb != 0, bb, 1), 0.0)
        elif op == "REFLECT":
            nb = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-30)
            vec = a - 2 * dot(nb, a)[:, None] * nb
        elif op == "DOT_PRODUCT": val = dot(a, b)
        elif op == "DISTANCE": val = np.linalg.norm(a - b, axis=1)
        elif op == "LENGTH": val = np.linalg.norm(a, axis=1)
        elif op == "SCALE": vec = a * s
        elif op == "NORMALIZE":
            length = np.linalg.norm(a, axis=1, keepdims=True)
            vec = np.where(length > 0, a / np.maximum(length, 1e-300), 0.0)
        elif op == "ABSOLUTE": vec = np.abs(a)
        elif op == "MINIMUM": vec = np.minimum(a, b)
        elif op == "MAXIMUM": vec = np.maximum(a, b)
        elif op == "FLOOR": vec = np.floor(a)
        elif op == "CEIL": vec = np.ceil(a)
        elif op == "FRACTION": vec = a - np.floor(a)
        elif op == "MODULO": vec = np.where(b != 0, np.fmod(a, np.where(b != 0, b, 1)), 0.0)
        elif op == "WRAP":     # Cycles wrapf(a, max b, min c) per component
            rng = b - c
            vec = np.where(rng != 0, a - rng * np.floor(_safe_div(a - c, rng)), c)
        elif op == "POWER": vec = _math_fn("POWER", a, b, c)      # Cycles safe_pow: safe_powf per component
        elif op == "SIGN": vec = np.sign(a)                       # compatible_sign
        elif op == "REFRACT":
            # Cycles refract(a, safe_normalize(b), eta = Scale):
            # k = 1 - eta^2 (1 - (n.a)^2); k < 0: 0; else eta a - (eta n.a + sqrt k) n
            nb = np.where(np.linalg.norm(b, axis=1, keepdims=True) > 0,
                          b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-300), 0.0)
            eta = s
            na = dot(nb, a)[:, None]
            k = 1 - eta * eta * (1 - na * na)
            vec = np.where(k >= 0, eta * a - (eta * na + np.sqrt(np.maximum(k, 0))) * nb, 0.0)
        elif op == "FACEFORWARD":     # Cycles faceforward(a, b, c): c.b < 0 ? a : -a
            vec = np.where(dot(c, b)[:, None] < 0, a, -a)
        elif op == "SNAP": vec = np.floor(_safe_div(a, b)) * b
        elif op == "SINE": vec = np.sin(a)
        elif op == "COSINE": vec = np.cos(a)
        elif op == "TANGENT": vec = np.tan(a)
        else:
            raise ValueError(f"vector math: operation {op} is not supported")
    return (np.nan_to_num(vec).astype(np.float32), np.nan_to_num(val).astype(np.float32))


VECTOR_MATH_OPERATIONS = frozenset(
    "ADD SUBTRACT MULTIPLY DIVIDE MULTIPLY_ADD CROSS_PRODUCT PROJECT REFLECT DOT_PRODUCT DISTANCE "
    "LENGTH SCALE NORMALIZE ABSOLUTE MINIMUM MAXIMUM FLOOR CEIL FRACTION MODULO SNAP SINE COSINE "
    "TANGENT WRAP POWER SIGN REFRACT FACEFORWARD".split())


@_op("mix", 1)
def _mix(ctx, args, p):
    """params: data_type FLOAT | VECTOR | RGBA, blend (RGBA), clamp_factor,
    clamp_result, uniform (VECTOR: one factor). args: factor, a, b."""
    n = ctx.n
    dt = p["data_type"]
    if dt == "VECTOR" and not p.get("uniform", True):
        f = _v(args[0], n)
    else:
        f = _f(args[0], n)[:, None]
    if p.get("clamp_factor", True):
        f = np.clip(f, 0.0, 1.0)
    if dt == "FLOAT":
        a, b = _f(args[1], n)[:, None], _f(args[2], n)[:, None]
        return (a + (b - a) * f)[:, 0].astype(np.float32),
    a, b = _v(args[1], n), _v(args[2], n)
    if dt == "VECTOR":
        return (a + (b - a) * f).astype(np.float32),
    r = blend(p.get("blend", "MIX"), f, a, b)
    if p.get("clamp_result"):
        r = np.clip(r, 0.0, 1.0)
    return r.astype(np.float32),


def blend(mode, f, a, b):
    """Cycles' svm_mix (color_util.h) for the common blend modes."""
    with np.errstate(all="ignore"):
        if mode == "MIX": return a + (b - a) * f
        if mode == "ADD": return a + f * b
        if mode == "MULTIPLY": return a * (1 - f + f * b)
        if mode == "SUBTRACT": return a - f * b
        if mode == "SCREEN": return 1 - (1 - f + f * (1 - b)) * (1 - a)
        if mode == "DIVIDE": return np.where(b != 0, (1 - f) * a + f * a / np.where(b != 0, b, 1), a)
        if mode == "DIFFERENCE": return a + (np.abs(a - b) - a) * f
        if mode == "EXCLUSION": return np.maximum(a + (a + b - 2 * a * b - a) * f, 0)
        if mode == "DARKEN": return a + (np.minimum(a, b) - a) * f
        if mode == "LIGHTEN": return a + (np.maximum(a, b) - a) * f
        if mode == "OVERLAY":
            return np.where(a < 0.5, a * (1 - f + 2 * f * b), 1 - (1 - f + 2 * f * (1 - b)) * (1 - a))
        if mode == "LINEAR_LIGHT": return a + f * (2 * b - 1)
        if mode == "DODGE":
            # svm_mix_dodge: a != 0: tmp = 1 - f b; tmp <= 0: 1, else min(a / tmp, 1)
            tmp = 1 - f * b
            return np.where(a != 0, np.where(tmp <= 0, 1.0, np.minimum(a / np.where(tmp > 0, tmp, 1), 1)), a)
        if mode == "BURN":
            # svm_mix_burn: tmp = (1 - f) + f b; tmp <= 0: 0, else clamp(1 - (1 - a) / tmp, 0, 1)
            tmp = (1 - f) + f * b
            return np.where(tmp <= 0, 0.0, np.clip(1 - (1 - a) / np.where(tmp > 0, tmp, 1), 0, 1))
        if mode == "SOFT_LIGHT":
            # svm_mix_soft: scr = 1 - (1 - b)(1 - a); (1 - f) a + f ((1 - a) b a + a scr)
            scr = 1 - (1 - b) * (1 - a)
            return (1 - f) * a + f * ((1 - a) * b * a + a * scr)
        if mode in ("HUE", "SATURATION", "VALUE", "COLOR"):
            return _blend_hsv(mode, f, a, b)
    raise ValueError(f"mix: blend mode {mode} is not supported")


def _blend_hsv(mode, f, a, b):
    """Cycles' svm_mix_hue / _sat / _val / _color (color_util.h), (P,3):
    Hue takes b's hue (where b has saturation), Color its hue and
    saturation, both mixed by f; Saturation and Value mix a's saturation /
    value with b's (Saturation only where a has saturation)."""
    f = np.broadcast_to(np.asarray(f, np.float64), a.shape)[:, :1]
    h1, s1, v1 = _rgb_to_hsv(np.asarray(a, np.float64))
    h2, s2, v2 = _rgb_to_hsv(np.asarray(b, np.float64))
    g = f[:, 0]
    if mode == "HUE":
        return np.where((s2 != 0)[:, None], a + (_hsv_to_rgb(h2, s1, v1) - a) * f, a)
    if mode == "COLOR":
        return np.where((s2 != 0)[:, None], a + (_hsv_to_rgb(h2, s2, v1) - a) * f, a)
    if mode == "SATURATION":
        return np.where((s1 != 0)[:, None], _hsv_to_rgb(h1, (1 - g) * s1 + g * s2, v1), a)
    return _hsv_to_rgb(h1, s1, (1 - g) * v1 + g * v2)          # VALUE


BLEND_MODES = frozenset("MIX ADD MULTIPLY SUBTRACT SCREEN DIVIDE DIFFERENCE EXCLUSION DARKEN LIGHTEN "
                        "OVERLAY LINEAR_LIGHT DODGE BURN SOFT_LIGHT HUE SATURATION VALUE COLOR".split())


@_op("invert", 1)
def _invert(ctx, args, p):
    f = _f(args[0], ctx.n)[:, None]
    c = _v(args[1], ctx.n)
    return c + (1 - c - c) * f,


@_op("gamma", 1)
def _gamma(ctx, args, p):
    c = _v(args[0], ctx.n)
    g = _f(args[1], ctx.n)[:, None]
    with np.errstate(all="ignore"):
        # Cycles svm_math_gamma_color: gamma 0 is white; else c^gamma where c > 0
        out = np.where(c > 0, np.power(np.maximum(c, 1e-30), g), c)
        return np.where(g == 0, 1.0, out).astype(np.float32),


@_op("bright_contrast", 1)
def _bright_contrast(ctx, args, p):
    c = _v(args[0], ctx.n)
    bright = _f(args[1], ctx.n)[:, None]
    contrast = _f(args[2], ctx.n)[:, None]
    a = 1 + contrast
    b = bright - contrast * 0.5
    return np.maximum(a * c + b, 0).astype(np.float32),


def _rgb_to_hsv(c):
    r, g, b = c[:, 0], c[:, 1], c[:, 2]
    cmax = c.max(axis=1)
    cmin = c.min(axis=1)
    delta = cmax - cmin
    v = cmax
    s = np.where(cmax != 0, delta / np.where(cmax != 0, cmax, 1), 0)
    safe = np.where(delta != 0, delta, 1)
    cr, cg, cb = (cmax - r) / safe, (cmax - g) / safe, (cmax - b) / safe
    h = np.where(r == cmax, cb - cg, np.where(g == cmax, 2 + cr - cb, 4 + cg - cr)) / 6.0
    h = np.where(h < 0, h + 1, h)
    h = np.where(s != 0, h, 0)
    return h, s, v


def _hsv_to_rgb(h, s, v):
    h = np.where(h == 1, 0, h) * 6
    i = np.floor(h)
    f = h - i
    p_ = v * (1 - s)
    q = v * (1 - s * f)
    t = v * (1 - s * (1 - f))
    i = i.astype(int) % 6
    r = np.choose(i, [v, q, p_, p_, t, v])
    g = np.choose(i, [t, v, v, q, p_, p_])
    b = np.choose(i, [p_, p_, t, v, v, q])
    out = np.stack([r, g, b], axis=1)
    grey = (s == 0)[:, None]
    return np.where(grey, v[:, None], out)


@_op("hue_sat", 1)
def _hue_sat(ctx, args, p):
    n = ctx.n
    hue, sat, val, fac = (_f(a, n).astype(np.float64) for a in args[:4])
    c = _v(args[4], n).astype(np.float64)
    h, s, v = _rgb_to_hsv(c)
    h = _fract_d(h + hue + 0.5)
    s = np.clip(s * sat, 0, 1)            # Cycles svm_node_hsv: saturatef(s * sat)
    v = v * val
    out = _hsv_to_rgb(h, s, v)
    out = c + (out - c) * fac[:, None]
    return np.maximum(out, 0).astype(np.float32),


def _rgb_to_hsl(c):
    """Cycles' rgb_to_hsl (util/color.h): h, s, l (P,) of colours (P,3)."""
    r, g, b = c[:, 0], c[:, 1], c[:, 2]
    cmax, cmin = c.max(axis=1), c.min(axis=1)
    lum = np.minimum(1.0, (cmax + cmin) / 2)
    d = cmax - cmin
    grey = cmax == cmin
    safe = np.where(grey, 1.0, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        # s = l > 0.5 ? d / (2 - cmax - cmin) : d / (cmax + cmin)
        s = np.where(lum > 0.5, d / np.where(grey, 1.0, 2 - cmax - cmin), d / np.where(grey, 1.0, cmax + cmin))
    h = np.where(cmax == r, (g - b) / safe + np.where(g < b, 6.0, 0.0),
                 np.where(cmax == g, (b - r) / safe + 2, (r - g) / safe + 4))
    return np.where(grey, 0.0, h) / 6, np.where(grey, 0.0, s), lum


def _hsl_to_rgb(h, s, lum):
    """Cycles' hsl_to_rgb: n = clamp((|6h - 3| - 1, 2 - |6h - 2|, 2 - |6h - 4|), 0, 1);
    (n - 0.5) (1 - |2l - 1|) s + l."""
    n = np.clip(np.stack([np.abs(h * 6 - 3) - 1, 2 - np.abs(h * 6 - 2), 2 - np.abs(h * 6 - 4)], axis=1), 0, 1)
    chroma = (1 - np.abs(2 * lum - 1)) * s
    return (n - 0.5) * chroma[:, None] + lum[:, None]


@_op("color_mode", 1)
def _color_mode(ctx, args, p):
    """Combine / Separate Color in HSV or HSL mode (Cycles svm_combine_color /
    svm_separate_color). params mode HSV | HSL, to_rgb (Combine: the args'
    (h, s, v / l) -> RGB; Separate: RGB -> (h, s, v / l)). args (P,3)."""
    c = _v(args[0], ctx.n).astype(np.float64)
    hsv = p["mode"] == "HSV"
    if p["to_rgb"]:
        out = (_hsv_to_rgb if hsv else _hsl_to_rgb)(c[:, 0], c[:, 1], c[:, 2])
    else:
        out = np.stack((_rgb_to_hsv if hsv else _rgb_to_hsl)(c), axis=1)
    return out.astype(np.float32),


@_op("separate", 3)
def _separate(ctx, args, p):
    c = _v(args[0], ctx.n)
    return c[:, 0].copy(), c[:, 1].copy(), c[:, 2].copy()


@_op("combine", 1)
def _combine(ctx, args, p):
    return np.stack([_f(a, ctx.n) for a in args[:3]], axis=1),


@_op("table", 1)
def _table(ctx, args, p):
    """A 256-entry lookup table, as Cycles bakes Color Ramp and RGB Curves
    (ramp.h: f clamped to [0, 1], linear between entries unless
    interpolate is False). params: table (K,4 or K,3) values; mode 'ramp'
    (args: fac; outputs colour, alpha in registers out, out+1 via
    'ramp_alpha') or 'curves' (args: fac, colour; per channel; range
    [min_x, max_x] the table spans, extrapolate past its ends: Cycles'
    RGB Curves)."""
    table = np.asarray(p["table"], np.float32)
    k = table.shape[0]
    interp = p.get("interpolate", True)

    def look(x, ch):
        x = np.clip(np.nan_to_num(x), 0.0, 1.0) * (k - 1)
        i = np.clip(x.astype(np.int64), 0, k - 1)
        t = (x - i).astype(np.float32)
        v0 = table[i, ch]
        if not interp:
            return v0
        v1 = table[np.minimum(i + 1, k - 1), ch]
        return v0 + (v1 - v0) * t

    if p["mode"] == "ramp":
        f = _f(args[0], ctx.n)
        out = np.stack([look(f, c) for c in range(table.shape[1])], axis=1)
        return out.astype(np.float32),
    fac = _f(args[0], ctx.n)[:, None]
    c = _v(args[1], ctx.n)
    lo, hi = p.get("range", (0.0, 1.0))
    x = (c - lo) / max(hi - lo, 1e-9)                      # Cycles svm_node_curves: relpos
    curved = np.stack([look(x[:, ch], ch) for ch in range(3)], axis=1)
    if p.get("extrapolate", False):
        # Cycles rgb_ramp_lookup(..., extrapolate): past an end t0 the end
        # segment goes on, t0 + (t0 - t_next) |x - end| (K - 1)
        first, last = table[0, :3], table[-1, :3]
        below = first + (first - table[1, :3]) * (-x) * (k - 1)
        above = last + (last - table[-2, :3]) * (x - 1) * (k - 1)
        curved = np.where(x < 0, below, np.where(x > 1, above, curved))
    return (c + (curved - c) * fac).astype(np.float32),


@_op("channel", 1)
def _channel(ctx, args, p):
    """One column of a vector/colour register (params index), e.g. a Color
    Ramp's alpha."""
    x = np.asarray(args[0], np.float32)
    return np.ascontiguousarray(x[:, p["index"]]),


def _euler_matrix(rot):
    """(P,3,3) R = Rz Ry Rx of Euler XYZ angles (P,3)."""
    cx, cy, cz = np.cos(rot[:, 0]), np.cos(rot[:, 1]), np.cos(rot[:, 2])
    sx, sy, sz = np.sin(rot[:, 0]), np.sin(rot[:, 1]), np.sin(rot[:, 2])
    m = np.empty((rot.shape[0], 3, 3))
    m[:, 0, 0] = cy * cz
    m[:, 0, 1] = sy * sx * cz - cx * sz
    m[:, 0, 2] = sy * cx * cz + sx * sz
    m[:, 1, 0] = cy * sz
    m[:, 1, 1] = sy * sx * sz + cx * cz
    m[:, 1, 2] = sy * cx * sz - sx * cz
    m[:, 2, 0] = -sy
    m[:, 2, 1] = cy * sx
    m[:, 2, 2] = cy * cx
    return m


@_op("mapping", 1)
def _mapping(ctx, args, p):
    """params type POINT | TEXTURE | VECTOR | NORMAL; args vector, location,
    rotation (Euler XYZ), scale (Cycles mapping.h)."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    loc = _v(args[1], n).astype(np.float64) if args[1] is not None else np.zeros((n, 3))
    rot = _euler_matrix(_v(args[2], n).astype(np.float64) if args[2] is not None else np.zeros((n, 3)))
    scale = _v(args[3], n).astype(np.float64) if args[3] is not None else np.ones((n, 3))
    kind = p["type"]
    if kind == "POINT":
        out = np.einsum("pij,pj->pi", rot, v * scale) + loc
    elif kind == "TEXTURE":
        out = _safe_div(np.einsum("pji,pj->pi", rot, v - loc), scale)
    elif kind == "VECTOR":
        out = np.einsum("pij,pj->pi", rot, v * scale)
    else:
        out = np.einsum("pij,pj->pi", rot, _safe_div(v, scale))
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    return out.astype(np.float32),


# -- Map Range, Clamp, Vector Rotate, Normal (Cycles map_range.h, clamp.h,
# vector_rotate.h, normal.h) ------------------------------------------------
@_op("map_range", 1)
def _map_range(ctx, args, p):
    """args value, from_min, from_max, to_min, to_max, steps (floats, or
    (P,3) vectors when params data_type is FLOAT_VECTOR); params
    interpolation LINEAR | STEPPED | SMOOTHSTEP | SMOOTHERSTEP, clamp.

    Float (svm_node_map_range): 0 where from_max == from_min; the factor
    t = (x - a) / (b - a), stepped floor(t (s + 1)) / s (0 for s <= 0),
    smoothstep(a, b, x) = (3 - 2t) t^2 and smootherstep t^3 (t (6t - 15) + 10)
    of t clamped to [0, 1] (1 - ...(b, a, x) when a > b); then
    to_min + t (to_max - to_min), which Clamp confines to [to_min, to_max]
    either way round (MapRangeNode::expand adds a Clamp of type Range).
    Vector (svm_node_vector_map_range): per component, t of safe_divide
    (0 where b == a), the smooth modes of t clamped to [0, 1] and never
    clamped after."""
    n = ctx.n
    vector = p.get("data_type") == "FLOAT_VECTOR"
    get = (lambda a: _v(a, n).astype(np.float64)) if vector else (lambda a: _f(a, n).astype(np.float64))
    x, a, b, lo, hi, steps = (get(arg) for arg in args[:6])
    mode = p.get("interpolation", "LINEAR")
    with np.errstate(all="ignore"):
        if vector or mode in ("LINEAR", "STEPPED"):
            t = _safe_div(x - a, b - a)                       # t = (x - a) / (b - a)
            if mode == "STEPPED":                             # floor(t (s + 1)) / s
                t = np.where(steps > 0, np.floor(t * (steps + 1)) / np.where(steps > 0, steps, 1), 0.0)
            elif mode in ("SMOOTHSTEP", "SMOOTHERSTEP"):
                t = np.clip(t, 0.0, 1.0)
        else:
            # smoothstep(min(a, b), max(a, b), x), mirrored when a > b
            e0, e1 = np.minimum(a, b), np.maximum(a, b)
            t = np.clip(_safe_div(x - e0, e1 - e0), 0.0, 1.0)
            if mode == "SMOOTHSTEP":
                t = (3 - 2 * t) * t * t                       # (3 - 2t) t^2
            else:
                t = t * t * t * (t * (t * 6 - 15) + 10)       # t^3 (t (6t - 15) + 10)
            t = np.where(a > b, 1 - t, t)
        if vector and mode == "SMOOTHSTEP":
            t = (3 - 2 * t) * t * t
        elif vector and mode == "SMOOTHERSTEP":
            t = t * t * t * (t * (t * 6 - 15) + 10)
        out = lo + t * (hi - lo)                              # to_min + t (to_max - to_min)
        if not vector:
            out = np.where(b != a, out, 0.0)
        if p.get("clamp") and not (vector and mode in ("SMOOTHSTEP", "SMOOTHERSTEP")):
            out = np.clip(out, np.minimum(lo, hi), np.maximum(lo, hi))
    return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


@_op("clamp", 1)
def _clamp(ctx, args, p):
    """args value, min, max; params type MINMAX | RANGE (svm_node_clamp:
    clamp(x, lo, hi) = min(max(x, lo), hi); Range swaps lo and hi when
    lo > hi)."""
    n = ctx.n
    x, lo, hi = (_f(a, n) for a in args[:3])
    if p.get("type") == "RANGE":
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.minimum(np.maximum(x, lo), hi).astype(np.float32),


@_op("vector_rotate", 1)
def _vector_rotate(ctx, args, p):
    """args vector, center, axis, angle, rotation; params type AXIS_ANGLE |
    X_AXIS | Y_AXIS | Z_AXIS | EULER_XYZ, invert (svm_node_vector_rotate).
    Euler: R (v - c) + c with R = Rz Ry Rx (R^T when inverted); axis:
    Rodrigues' rotation of v - c about the unit axis k by the angle a
    (-a when inverted), v cos a + (k x v) sin a + k (k . v)(1 - cos a), + c;
    a zero axis leaves v unchanged."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    c = _v(args[1], n).astype(np.float64) if args[1] is not None else np.zeros((n, 3))
    d = v - c
    kind = p["type"]
    if kind == "EULER_XYZ":
        r = _euler_matrix(_v(args[4], n).astype(np.float64) if args[4] is not None else np.zeros((n, 3)))
        spec = "pji,pj->pi" if p.get("invert") else "pij,pj->pi"
        return (np.einsum(spec, r, d) + c).astype(np.float32),
    if kind in ("X_AXIS", "Y_AXIS", "Z_AXIS"):
        axis = np.zeros((n, 3))
        axis[:, "XYZ".index(kind[0])] = 1.0
    else:
        axis = _v(args[2], n).astype(np.float64)
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    k = axis / np.where(length > 0, length, 1.0)
    angle = _f(args[3], n).astype(np.float64)[:, None]
    if p.get("invert"):
        angle = -angle
    cos, sin = np.cos(angle), np.sin(angle)
    rotated = d * cos + np.cross(k, d) * sin + k * np.sum(k * d, axis=1, keepdims=True) * (1 - cos)
    return np.where(length > 0, rotated + c, v).astype(np.float32),


@_op("normal_dot", 1)
def _normal_dot(ctx, args, p):
    """The Normal node's Dot: d . normalize(n) with d its (unit) direction
    (params direction) and n the Normal input (svm_node_normal)."""
    d = np.asarray(p["direction"], np.float64)
    d = d / max(float(np.linalg.norm(d)), 1e-30)
    nrm = _v(args[0], ctx.n).astype(np.float64)
    length = np.linalg.norm(nrm, axis=1)
    return np.where(length > 0, (nrm @ d) / np.where(length > 0, length, 1.0), 0.0).astype(np.float32),


OBJECT_MATRIX = "object_matrix"    # the per-corner attribute: rows of the object's 3 x 4 object-to-world
OBJECT_INFO = "object_info"        # the per-corner attribute: the object's colour (r, g, b, alpha), pass index, random
# the per-corner attribute of Particle Info: the instance's particle (Cycles'
# KernelParticle), PARTICLE_INFO_CHANNELS channels in this order
PARTICLE_INFO = "particle_info"
PARTICLE_INFO_LAYOUT = {"index": (0, 1), "random": (1, 1), "age": (2, 1), "lifetime": (3, 1), "location": (4, 3),
                        "size": (7, 1), "velocity": (8, 3), "angular_velocity": (11, 3)}   # name -> (first, width)
PARTICLE_INFO_CHANNELS = 14


def _object_to_world(v, kind, m, t):
    """Object -> world of (P,3) v with the object's (P,3,3) m and (P,3) t
    (Cycles' object_position_transform M v + t, object_dir_transform M v,
    object_normal_transform normalize(M^-T v))."""
    if kind == "POINT":
        return np.einsum("pij,pj->pi", m, v) + t
    if kind == "VECTOR":
        return np.einsum("pij,pj->pi", m, v)
    return _unit(np.einsum("pji,pj->pi", _safe_inv(m), v))


def _world_to_object(v, kind, m, t):
    """World -> object (object_inverse_*_transform: M^-1 (v - t), M^-1 v,
    normalize(M^T v))."""
    if kind == "POINT":
        return np.einsum("pij,pj->pi", _safe_inv(m), v - t)
    if kind == "VECTOR":
        return np.einsum("pij,pj->pi", _safe_inv(m), v)
    return _unit(np.einsum("pji,pj->pi", m, v))


def _safe_inv(m):
    det = np.linalg.det(m)
    ok = np.abs(det) > 1e-30
    out = np.zeros_like(m)
    if ok.any():
        out[ok] = np.linalg.inv(m[ok])
    return out


def _unit(v):
    length = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(length > 0, v / np.where(length > 0, length, 1.0), 0.0)


@_op("vector_transform", 1)
def _vector_transform(ctx, args, p):
    """args vector; params type POINT | VECTOR | NORMAL, convert_from,
    convert_to WORLD | OBJECT | CAMERA (svm_node_vector_transform). With C
    the camera-to-world (ctx.camera_to_world, Cycles' cameratoworld):
    world -> camera C^-1 (v - c), C^-1 v, normalize(C^T v); camera ->
    world C v + c, C v, normalize(C^-T v); object spaces through the
    attribute OBJECT_MATRIX (_object_to_world, _world_to_object); from a
    space to itself: unchanged. Camera -> object goes through world, object
    -> camera too."""
    n = ctx.n
    v = _v(args[0], n).astype(np.float64)
    kind, src, dst = p["type"], p["convert_from"], p["convert_to"]
    cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
    c3, c = cam[:3, :3], cam[:3, 3]
    c3_inv = np.linalg.inv(c3)

    def obj():
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
        if a.ndim != 2 or a.shape[1] != 12:      # (not exported: object space taken as world space)
            return np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        a = a.reshape(n, 3, 4)
        return a[:, :, :3], a[:, :, 3]

    def to_camera(x):
        if kind == "NORMAL":
            return _unit(x @ c3)                     # normalize(C^T x)
        return (x - c) @ c3_inv.T if kind == "POINT" else x @ c3_inv.T

    def from_camera(x):
        if kind == "NORMAL":
            return _unit(x @ c3_inv)                 # normalize(C^-T x)
        return x @ c3.T + c if kind == "POINT" else x @ c3.T

    if src == dst:
        out = v
    elif src == "WORLD":
        out = to_camera(v) if dst == "CAMERA" else _world_to_object(v, kind, *obj())
    elif src == "CAMERA":
        out = from_camera(v)
        if dst == "OBJECT":
            out = _world_to_object(out, kind, *obj())
    else:
        out = _object_to_world(v, kind, *obj())
        if dst == "CAMERA":
            out = to_camera(out)
    return np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32),


@_op("wavelength", 1)
def _wavelength(ctx, args, p):
    """Wavelength (svm_node_wavelength): the CIE 1931 colour of args[0] nm
    (lightcuts_core/wavelength.py)."""
    return _wavelength_rgb(_f(args[0], ctx.n)),


# Light Path's outputs (Blender's order), svm_node_light_path: the flag
# outputs 1 where the ray's path_flag has the bit (path_state.py)
LIGHT_PATH_OUTPUTS = ("Is Camera Ray", "Is Shadow Ray", "Is Diffuse Ray", "Is Glossy Ray", "Is Singular Ray",
                      "Is Reflection Ray", "Is Transmission Ray", "Is Volume Scatter Ray", "Ray Length",
                      "Ray Depth", "Diffuse Depth", "Glossy Depth", "Transparent Depth", "Transmission Depth",
                      "Portal Depth")
_LIGHT_PATH_BITS = (path_state.CAMERA, path_state.SHADOW, path_state.DIFFUSE, path_state.GLOSSY,
                    path_state.SINGULAR, path_state.REFLECT, path_state.TRANSMIT, path_state.VOLUME_SCATTER)


@_op("light_path", len(LIGHT_PATH_OUTPUTS))
def _light_path(ctx, args, p):
    """Light Path (svm_node_light_path) of ctx.path: Is ... Ray = (flag &
    bit) != 0; Ray Length sd->ray_length (0 where no ray is traced: the
    export warns); Ray Depth the bounce + 1 under SHADOW or EMISSION; the
    per-kind depths the path's counters; Portal Depth 0 (no portals)."""
    st = ctx.path
    flags = [((st.flags & bit) != 0).astype(np.float32) for bit in _LIGHT_PATH_BITS]
    length = np.zeros(ctx.n, np.float32) if st.ray_length is None else np.asarray(st.ray_length, np.float32)
    depths = [st.ray_depth()] + [np.asarray(c, np.float32) for c in
                                 (st.diffuse, st.glossy, st.transparent, st.transmission)]
    return tuple(flags) + (length,) + tuple(depths) + (np.zeros(ctx.n, np.float32),)


# Light Falloff's outputs (Blender's order)
LIGHT_FALLOFF_OUTPUTS = _light_falloff.OUTPUTS


@_op("light_falloff", 3)
def _light_falloff_op(ctx, args, p):
    """Light Falloff (svm_node_light_falloff, lightcuts_core.light_falloff):
    args strength, smooth; the ray length of ctx.path (0 where no ray is
    traced, as Light Path's Ray Length). Outputs Quadratic, Linear, Constant."""
    st = ctx.path
    length = np.zeros(ctx.n, np.float32) if st.ray_length is None else np.asarray(st.ray_length, np.float32)
    return _light_falloff.light_falloff(_f(args[0], ctx.n), _f(args[1], ctx.n), length)


@_op("camera_data", 3)
def _camera_data(ctx, args, p):
    """Camera Data (svm_node_camera): with v = C^-1 (P - c) the hit in
    Cycles' camera space (ctx.camera_to_world), View Vector normalize(v),
    View Z Depth v.z, View Distance |v|."""
    cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
    v = (np.asarray(ctx.position, np.float64) - cam[:3, 3]) @ np.linalg.inv(cam[:3, :3]).T   # C^-1 (P - c)
    return (_unit(v).astype(np.float32), v[:, 2].astype(np.float32),
            np.linalg.norm(v, axis=1).astype(np.float32))


@_op("tex_coord", 1)
def _tex_coord(ctx, args, p):
    """Texture Coordinate outputs of svm_node_tex_coord computed from the
    hit: params which = window (the camera's projection of P in [0, 1]^2,
    z = 0), camera (C^-1 (P - c), Cycles' camera space),
    reflection (2 (N . wi) N - wi, wi towards the viewer, world space),
    object_of (A P + b, params matrix the 3 x 4 rows of the other object's
    inverse world matrix)."""
    which = p["which"]
    pos = np.asarray(ctx.position, np.float64)
    if which == "window":
        # Cycles camera_world_to_ndc(P), z = 0 (lightcuts_core.camera.world_to_window)
        out = None if ctx.window_fn is None else ctx.window_fn(ctx.position)
        return (np.zeros((ctx.n, 3), np.float32) if out is None else np.asarray(out, np.float32)),
    if which == "camera":
        cam = np.eye(4) if ctx.camera_to_world is None else np.asarray(ctx.camera_to_world, np.float64)
        out = (pos - cam[:3, 3]) @ np.linalg.inv(cam[:3, :3]).T
    elif which == "reflection":
        nrm = np.asarray(ctx.normal, np.float64)
        wi = np.asarray(ctx.incoming, np.float64)
        out = 2 * np.sum(nrm * wi, axis=1, keepdims=True) * nrm - wi     # 2 (N . wi) N - wi
    else:
        m = np.asarray(p["matrix"], np.float64)
        out = pos @ m[:, :3].T + m[:, 3]                                 # A P + b
    return out.astype(np.float32),


@_op("fresnel", 1)
def _fresnel(ctx, args, p):
    """Fresnel and Layer Weight (svm_node_fresnel, svm_node_layer_weight):
    args ior_or_blend, normal (None: the shading normal, flipped to the
    viewer's side as Cycles' sd->N); params kind fresnel | layer_fresnel |
    layer_facing. With c = wi . N and the hit backfacing when wi . Ng < 0:
    Fresnel F(c, eta) of eta = max(IOR, 1e-5) (1 / eta backfacing); Layer
    Weight's Fresnel F(c, 1 / max(1 - blend, 1e-5)) (not inverted
    backfacing); Facing 1 - |c|^b, b = 2 blend below 0.5, 0.5 / (1 - blend)
    above (blend clamped to [0, 1 - 1e-5]; b = 1 at 0.5). F is
    microfacet.fresnel_dielectric (Cycles' fresnel_dielectric_cos)."""
    n = ctx.n
    x = _f(args[0], n).astype(np.float64)
    wi = np.asarray(ctx.incoming, np.float64)
    back = backfacing(ctx)
    if args[1] is None:
        nrm = np.asarray(ctx.normal, np.float64) * np.where(back, -1.0, 1.0)[:, None]
    else:
        nrm = _v(args[1], n).astype(np.float64)
    c = np.sum(wi * nrm, axis=1)                                             # wi . N
    kind = p["kind"]
    if kind == "fresnel":
        eta = np.maximum(x, 1e-5)
        out = microfacet.fresnel_dielectric(c, np.where(back, 1.0 / eta, eta))
    elif kind == "layer_fresnel":
        eta = np.maximum(1.0 - x, 1e-5)
        out = microfacet.fresnel_dielectric(c, np.where(back, eta, 1.0 / eta))
    else:
        b = np.clip(x, 0.0, 1.0 - 1e-5)
        b = np.where(b < 0.5, 2.0 * b, 0.5 / (1.0 - b))                      # 2 blend | 0.5 / (1 - blend)
        out = 1.0 - np.where(x == 0.5, np.abs(c), np.abs(c) ** b)             # 1 - |c|^b
    return out.astype(np.float32),


@_op("ambient_occlusion", 2)
def _ambient_occlusion(ctx, args, p):
    """Ambient Occlusion (svm_node_ao, svm_ao): args color, distance,
    normal (None: the shading normal on the viewer's side, sd->N); params
    samples, inside. AO = the unoccluded fraction of cosine-weighted
    directions about N (-N for Inside) within distance
    (ambient_occlusion.unoccluded_fraction: the node's samples as
    stratified rays, ceil(sqrt(samples))^2 of them); 1 without an occluder,
    or where distance <= 0 or samples < 1. Outputs Color = AO Color, AO."""
    n = ctx.n
    colour = _v(args[0], n)
    dist = _f(args[1], n).astype(np.float64)
    back = backfacing(ctx)
    if args[2] is None:
        nrm = np.asarray(ctx.normal, np.float64) * np.where(back, -1.0, 1.0)[:, None]
    else:
        nrm = _v(args[2], n).astype(np.float64)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    if p.get("inside"):
        nrm = -nrm                                                              # NODE_AO_INSIDE: N = -N
    samples = int(p.get("samples", 16))
    if ctx.occluder is None or samples < 1:
        ao = np.ones(n, np.float32)
    else:
        # (in a Bump's height: from the shifted point, as Cycles' sd->P there)
        position = np.asarray(ctx.position, np.float64)
        ao = _ao.unoccluded_fraction(ctx.occluder, position, nrm, np.asarray(ctx.geo_normal, np.float64),
                                     dist, samples)
    return (colour * ao[:, None]).astype(np.float32), ao                        # Color = AO Color, AO


@_op("bevel", 1)
def _bevel_op(ctx, args, p):
    """Bevel (svm_node_bevel): args radius, normal (None: unlinked); params
    samples. The normal of the object's own surface within Radius
    (bevel.bevel_normal, Cycles' svm_bevel: the node's samples as
    stratified disk rays); with a Normal input N_in the output is
    normalize(N_in + (N_bevel - sd->N)). sd->N (the shading normal on the
    viewer's side) without an occluder (shadow rays, VPLs, export-time
    emission: as Cycles' evaluations without KERNEL_FEATURE_NODE_RAYTRACE
    or under its min_ray_pdf < 8 rule for diffuse bounces) and at the
    points whose path's min_ray_pdf (ctx.min_ray_pdf) is below 8 (svm_bevel:
    "don't bevel for blurry indirect rays")."""
    n = ctx.n
    sd_n = viewer_side(ctx, np.asarray(ctx.normal, np.float32)).astype(np.float64)
    occ = ctx.occluder
    samples = int(p.get("samples", 4))
    if occ is None or getattr(occ, "tri_normals", None) is None or ctx.tri is None:
        bevel = sd_n
    else:
        radius = _f(args[0], n).astype(np.float64)
        if ctx.min_ray_pdf is not None:
            radius = np.where(np.asarray(ctx.min_ray_pdf) < 8.0, 0.0, radius)       # min_ray_pdf < 8: sd->N
        bevel = _bevel.bevel_normal(occ, np.asarray(ctx.tri), np.asarray(ctx.position, np.float64), sd_n,
                                    viewer_side(ctx, np.asarray(ctx.geo_normal, np.float32)), backfacing(ctx),
                                    radius, samples).astype(np.float64)
    if args[1] is not None:
        bevel = _v(args[1], n).astype(np.float64) + (bevel - sd_n)                     # N_in + (N_bevel - sd->N)
        bevel /= np.maximum(np.linalg.norm(bevel, axis=1, keepdims=True), 1e-30)
    return bevel.astype(np.float32),


@_op("tangent", 1)
def _tangent(ctx, args, p):
    """Tangent (svm_node_tangent): params direction RADIAL | UV_MAP, axis
    X | Y | Z, attribute ("generated" or "tangent:<uv map>"). Radial, with
    g the Generated coordinates: T = (0, -(g.z - 0.5), g.y - 0.5) about X,
    (-(g.z - 0.5), 0, g.x - 0.5) about Y, (-(g.y - 0.5), g.x - 0.5, 0)
    about Z; UV map: T the map's object-space MikkTSpace tangent (the
    attribute holds it in world space, M T: M^-1 brings it back), zeros
    where the mesh has none. Then T' = M^-T T (object_normal_transform,
    M the attribute OBJECT_MATRIX) and the output N x normalize(T' x N)
    (N the shading normal; the same on either side)."""
    n = ctx.n
    a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
    m = a.reshape(n, 3, 4)[:, :, :3] if a.ndim == 2 and a.shape[1] == 12 else np.broadcast_to(np.eye(3), (n, 3, 3))
    inv = _safe_inv(m)
    if p["direction"] == "UV_MAP":
        tw = np.asarray(ctx.attribute(p["attribute"]), np.float64)[:, :3]
        missing = np.sum(tw * tw, axis=1) == 0
        t = np.einsum("pij,pj->pi", inv, tw)                                 # M^-1 (M T)
    else:
        g = np.asarray(ctx.attribute(p["attribute"]), np.float64)[:, :3] - 0.5
        zero = np.zeros(n)
        t = {"X": (zero, -g[:, 2], g[:, 1]), "Y": (-g[:, 2], zero, g[:, 0]),
             "Z": (-g[:, 1], g[:, 0], zero)}[p["axis"]]
        t = np.stack(t, axis=1)
        missing = np.zeros(n, bool)
    t = _unit(np.einsum("pji,pj->pi", inv, t))                               # normalize(M^-T T)
    nrm = np.asarray(ctx.normal, np.float64)
    out = np.cross(nrm, _unit(np.cross(t, nrm)))                             # N x normalize(T' x N)
    return np.where(missing[:, None], 0.0, out).astype(np.float32),


@_op("normal_map_space", 1)
def _normal_map_space(ctx, args, p):
    """Object and world space normal maps (Cycles svm_node_normal_map):
    c = 2 (colour - 0.5), (c.x, -c.y, -c.z) in the Blender spaces
    ("strange blender convention"); OBJECT, BLENDER_OBJECT: N' =
    normalize(M^-T c) (object_normal_transform, M the attribute
    OBJECT_MATRIX); WORLD, BLENDER_WORLD: normalize(c); strength s:
    normalize(N + (N' - N) s), N the unflipped shading normal (Cycles
    negates N' and sd->N on a backfacing hit: the same result there); a
    zero N' is N; the output negated on a backfacing hit (a node value,
    Cycles' convention). params space. args strength, colour."""
    n = ctx.n
    space = p["space"]
    c = 2.0 * (_v(args[1], n).astype(np.float64) - 0.5)
    if space.startswith("BLENDER_"):
        c[:, 1:] = -c[:, 1:]
    if space.endswith("OBJECT"):
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float64)
        m = a.reshape(n, 3, 4)[:, :, :3] if a.ndim == 2 and a.shape[1] == 12 else np.broadcast_to(np.eye(3), (n, 3, 3))
        out = _unit(np.einsum("pji,pj->pi", _safe_inv(m), c))                # normalize(M^-T c)
    else:
        out = _unit(c)
    normal = np.asarray(ctx.normal, np.float64)
    strength = np.maximum(_f(args[0], n).astype(np.float64), 0.0)[:, None]
    mixed = np.where(strength != 1.0, _unit(normal + (out - normal) * strength), out)   # N + (N' - N) s
    zero = np.sum(mixed * mixed, axis=1, keepdims=True) == 0
    return viewer_side(ctx, np.where(zero, normal, mixed)),                 # Cycles: -N backfacing


@_op("object_info", 1)
def _object_info(ctx, args, p):
    """Object Info (svm_node_object_info): params output location (the
    translation of OBJECT_MATRIX), color, alpha, index (the pass index),
    random (random_id / (2^32 - 1)), from the attribute OBJECT_INFO."""
    out = p["output"]
    if out == "location":
        a = np.asarray(ctx.attribute(OBJECT_MATRIX), np.float32)
        return (a.reshape(ctx.n, 3, 4)[:, :, 3].copy() if a.ndim == 2 and a.shape[1] == 12 else
                np.zeros((ctx.n, 3), np.float32)),
    a = np.asarray(ctx.attribute(OBJECT_INFO), np.float32)
    if a.ndim != 2 or a.shape[1] != 6:
        a = np.zeros((ctx.n, 6), np.float32)
    if out == "color":
        return np.ascontiguousarray(a[:, :3]),
    return np.ascontiguousarray(a[:, {"alpha": 3, "index": 4, "random": 5}[out]]),


def dummy_particle_row() -> np.ndarray:
    """(PARTICLE_INFO_CHANNELS,) float32: Cycles' dummy particle 0
    (scene/particles.cpp zeroes it), what an object not instanced by a
    particle system reads: 0 but Random = hash_uint2_to_float(0, 0)."""
    from . import hash as _hash
    row = np.zeros(PARTICLE_INFO_CHANNELS, np.float32)
    zero = np.zeros(1, np.uint32)
    row[PARTICLE_INFO_LAYOUT["random"][0]] = float(_hash.hash_uint(zero, zero)[0]) / 0xFFFFFFFF
    return row


@_op("particle_info", 1)
def _particle_info(ctx, args, p):
    """Particle Info (svm_node_particle_info): params output, one of
    PARTICLE_INFO_LAYOUT's names, read from the attribute PARTICLE_INFO
    (each instance's particle; the dummy particle where it is absent).
    Output (P,) or (P,3)."""
    a = np.asarray(ctx.attribute(PARTICLE_INFO), np.float32)
    if a.ndim != 2 or a.shape[1] != PARTICLE_INFO_CHANNELS:
        a = np.broadcast_to(dummy_particle_row(), (ctx.n, PARTICLE_INFO_CHANNELS))
    first, width = PARTICLE_INFO_LAYOUT[p["output"]]
    return np.ascontiguousarray(a[:, first] if width == 1 else a[:, first:first + width]),


# -- textures ------------------------------------------------------------------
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


@_op("wireframe", 1)
def _wireframe(ctx, args, p):
    """Wireframe (svm/wireframe.h): args size; params pixel_size (bool). 1
    where the point is within Size / 2 of an edge of its triangle, else 0:
    with corners C_i, for each edge e = C_i - C_{i-1} and d = P - C_i,
    Cycles' test |e x d|^2 < |e|^2 (w Size / 2)^2 (|e x d| / |e| the
    distance to the edge's line), in float32; w = 1 (world units) or, with
    Pixel Size, the pixel's width at the hit from the ray's differential
    (ray_differentials.pixel_width of ctx.dP; 0 where the ray has none).
    0 without triangles (no mesh hit)."""
    n = ctx.n
    tris = None if ctx.triangles_fn is None else ctx.triangles_fn()
    if tris is None:
        return np.zeros(n, np.float32),
    co = np.asarray(tris, np.float32)
    size = _f(args[0], n)
    if p.get("pixel_size"):
        width = (np.zeros(n, np.float32) if ctx.dP is None else
                 _ray_differentials.pixel_width(ctx.dP, ctx.geo_normal, ctx.incoming))
        size = (width * size).astype(np.float32)                          # pixelwidth * size
    half = (_F32(0.5) * size).astype(np.float32)
    width2 = half * half                                                  # (Size / 2)^2
    pos = np.asarray(ctx.position, np.float32)
    wire = np.zeros(n, bool)
    for i in range(3):
        edge = co[:, i] - co[:, i - 1]                                    # C_i - C_{i2}, i2 = i - 1 (2 for i = 0)
        crs = np.cross(edge, pos - co[:, i]).astype(np.float32)           # e x (P - C_i)
        wire |= (crs * crs).sum(axis=1, dtype=np.float32) < (edge * edge).sum(axis=1, dtype=np.float32) * width2
    return wire.astype(np.float32),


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


@_op("blackbody", 1)
def _blackbody_op(ctx, args, p):
    """Blackbody (svm_node_blackbody): args temperature (K) -> the colour of
    lightcuts_core.blackbody (Cycles' fit, scene linear Rec.709, >= 0)."""
    return _blackbody.blackbody_rgb(_f(args[0], ctx.n)).astype(np.float32),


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


# -- normals -------------------------------------------------------------------
@_op("normal_map", 1)
def _normal_map(ctx, args, p):
    """Tangent space (Cycles normal_map.h): c = 2 (colour - 0.5);
    N' = normalize(c.x T + c.y B + c.z N), B = sign (N x T); strength s:
    normalize(N + (N' - N) s). params tangent (attribute name). args
    strength, colour."""
    n = ctx.n
    strength = _f(args[0], n)
    colour = _v(args[1], n)
    c = 2.0 * (colour - 0.5)
    t4 = ctx.attribute(p["tangent"])
    normal = ctx.normal
    tangent = t4[:, :3]
    sign = np.where(t4[:, 3] < 0, -1.0, 1.0).astype(np.float32)[:, None]
    # Gram-Schmidt against the interpolated normal: t - n (t.n)
    tangent = tangent - normal * _dot3(tangent, normal)[:, None]
    tangent /= np.maximum(np.sqrt(_dot3(tangent, tangent))[:, None], 1e-30)
    bitangent = sign * np.cross(normal, tangent)
    out = c[:, :1] * tangent + c[:, 1:2] * bitangent + c[:, 2:3] * normal
    out /= np.maximum(np.sqrt(_dot3(out, out))[:, None], 1e-30)
    s = np.maximum(strength, 0)[:, None]
    out = normal + (out - normal) * s
    out /= np.maximum(np.sqrt(_dot3(out, out))[:, None], 1e-30)
    has_t = (_dot3(t4[:, :3], t4[:, :3]) > 0)[:, None]                   # |t| > 0
    return viewer_side(ctx, np.where(has_t, out, normal)),                  # Cycles: -N backfacing


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) a.b of (P,3) rows, (a0 b0 + a1 b1) + a2 b2 column by column: the
    same float32 sums as np.linalg.norm's and einsum's over rows of 3, a
    third of their time on (P,3) arrays."""
    s = a[:, 0] * b[:, 0]
    s += a[:, 1] * b[:, 1]
    s += a[:, 2] * b[:, 2]
    return s


@_op("bump", 1)
def _bump(ctx, args, p):
    """args strength, distance, normal, and the heights at the point and at
    the two shifted points (the program evaluates the height sub-graph
    three times, see ``evaluate``): h, h_x, h_y, with the shifts dPdx, dPdy
    stored in the context (Cycles bump.h: surfgrad = (h_x - h) Rx + (h_y -
    h) Ry, Rx = dPdy x N, Ry = N x dPdx, det = dPdx . Rx,
    N' = normalize(|det| N - dist sign(det) surfgrad), then mixed with N by
    strength)."""
    n = ctx.n
    strength = np.clip(_f(args[0], n), 0, None)[:, None]
    dist = _f(args[1], n)[:, None] * (-1.0 if p.get("invert") else 1.0)
    normal = _normal_arg(ctx, args[2])
    h, hx, hy = (_f(a, n)[:, None] for a in args[3:6])
    dpdx, dpdy = ctx.bump_dp
    rx = np.cross(dpdy, normal)
    ry = np.cross(normal, dpdx)
    det = np.einsum("ij,ij->i", dpdx, rx)[:, None]
    surfgrad = (hx - h) * rx + (hy - h) * ry
    out = np.abs(det) * normal - dist * np.sign(det) * surfgrad
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    out = normal + (out - normal) * strength
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    return viewer_side(ctx, out),          # (a node value: on the viewer's side, as _normal_arg takes it back)


# -- closures ------------------------------------------------------------------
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
    # metal: F = mix(F0, 1, (1-c)^5) - e c (1-c)^6 (A = F0, B = 1 - F0, E = e),
    # W with F_ss = mix(F0, 1, 1/21) - e / 126
    wm = alpha * metallic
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
    layer = eta != 1.0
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


# ---------------------------------------------------------------------------
# evaluation
# ---------------------------------------------------------------------------
def _run(program: Program, ctx: Context, regs: list, ops) -> None:
    for op in ops:
        if op.kind == "bump":
            _run_bump(program, ctx, regs, op)
            continue
        args = [regs[a] if isinstance(a, int) else a for a in op.args]
        outs = OPS[op.kind].fn(ctx, args, op.params)
        for k, value in enumerate(outs):
            regs[op.out + k] = value


def _run_bump(program: Program, ctx: Context, regs: list, op: Op) -> None:
    """Bump: the height sub-graph (ops params 'height_ops', a list of op
    indices into program.ops, already run once at the point) is run again
    at the point shifted by dPdx and by dPdy, two tangent offsets of the
    ray's footprint width (Cycles: the ray differentials)."""
    height_reg = op.args[3]
    sub = [program.ops[i] for i in op.params.get("height_ops", [])]
    normal = ctx.normal
    # tangent frame of the surface at the hit
    helper = np.where(np.abs(normal[:, :1]) < 0.9, np.array([[1.0, 0, 0]], np.float32),
                      np.array([[0, 1.0, 0]], np.float32))
    tx = np.cross(normal, helper)
    tx /= np.maximum(np.linalg.norm(tx, axis=1, keepdims=True), 1e-30)
    ty = np.cross(normal, tx)
    width = ctx.footprint if ctx.footprint is not None else np.full(ctx.n, 1e-3, np.float32)
    width = np.maximum(np.asarray(width, np.float32) * op.params.get("filter_width", 1.0), 1e-6)[:, None]
    heights = []
    for d in (tx * width, ty * width):
        shifted = ctx.shifted(d.astype(np.float32))
        sregs = list(regs)
        _run(program, shifted, sregs, sub)
        heights.append(sregs[height_reg] if isinstance(height_reg, int) else height_reg)
    h = regs[height_reg] if isinstance(height_reg, int) else height_reg
    ctx.bump_dp = ((tx * width).astype(np.float32), (ty * width).astype(np.float32))
    args = [regs[a] if isinstance(a, int) else a for a in op.args[:3]] + [h] + heights
    regs[op.out] = OPS["bump"].fn(ctx, args, op.params)[0]


def evaluate(program: Program, ctx: Context) -> Terms:
    """The surface terms of ``program`` at the P points of ``ctx``."""
    regs: list = [None] * program.n_registers
    _run(program, ctx, regs, program.ops)
    bundle = regs[program.surface]
    if not isinstance(bundle, Bundle):
        bundle = Bundle.zeros(ctx.n)
    return resolve(bundle, ctx.normal)


def evaluate_constant(program: Program) -> Terms:
    """The terms of a program that reads no per-point input, at one point
    (normal +Z): how the add-on gets a constant material's values."""
    one = np.ones((1, 3), np.float32) * np.array([0, 0, 1], np.float32)
    ctx = Context(1, np.zeros((1, 3), np.float32), one, one, one, None, lambda name: None)
    return evaluate(program, ctx)
