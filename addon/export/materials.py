"""Blender materials -> the core's surface terms (lightcuts_core/surface.py).

Cycles sums the closures of a material, each with its weight; Mix Shader
weights its two inputs by ``1 - Fac`` and ``Fac`` (Fac clamped to [0, 1]),
Add Shader sums them. The node tree becomes a program (nodes.py) that the
core evaluates per hit point (lightcuts_core/node_programs/: closures,
weights and textures vectorised over points); a program that reads no
per-point input (no texture, attribute or geometry) is evaluated once here
into the per-material constants (the Scene's ``mat_*`` arrays) and not
stored. A varying one is stored, and its constants (for consumers that do
not evaluate per point) are its mean over a grid of UV points. The terms:

- diffuse rho_d and a glossy lobe: the GGX microfacet lobe of Cycles
  (lightcuts_core/microfacet.py: alpha = roughness^2, the Fresnel factor
  per light, the multiscatter weight) for the Principled, Glossy and
  Metallic BSDF, evaluated per point (their programs are always stored);
  the per-material constants hold a normalised Phong stand-in ``f =
  rho_d/pi + rho_s (n+2)/(2 pi) max(0, r.wi)^n`` (``alpha = r^2``, ``n =
  2/alpha^2 - 2``, clamped to [0, 10000]; rho_s the lobe's Fresnel factor
  head-on) for consumers that do not evaluate per point. Two glossy
  closures of different roughness merge into one lobe of their weighted
  roughness, of different distributions into one of the distribution of
  their largest weight (each with a warning).
- transparency T (Transparent BSDF colour, Principled ``1 - Alpha``):
  coverage ``alpha = 1 - mean(T)``; the other terms are divided by alpha
  (they are those of the covered part, the renderer weights them by alpha).
- emission (Emission shader, Principled emission colour x strength).
- a smooth dielectric interface: refracted and reflected weights and IOR
  (the rays carry ``transmission (1 - F)`` and ``transmission_reflection_constant
  + transmission_reflection F``, lightcuts_core/surface.py).

Per closure (Cycles 5.0, intern/cycles/kernel/svm/closure.h):

- Principled BSDF (base colour B, metallic m, roughness r, IOR, Specular
  IOR Level s, Specular Tint T, Transmission Weight t, Alpha a): Cycles
  layers it as ``(1-a) Transparent + a (emission + m metal + (1-m) (t glass
  + (1-t) (dielectric specular over diffuse)))``. Metal: a GGX lobe of
  F82-tint Fresnel (F0 = B, tint = Specular Tint), weight m.
  Glass: Cycles' generalized Schlick Fresnel R = mix(F0 T, 1, s) of both
  lobes: reflection (1-m) t R, refraction (1-m) t (1 - R) sqrt(B) (Cycles'
  transmission tint), index IOR. Dielectric: ``F0 = ((IOR-1)/(IOR+1))^2 2 s``
  (0.04 for IOR 1.5, s = 0.5: the Specular IOR Level scales F0, 0.5
  meaning unchanged) and the IOR of that F0; a GGX lobe of the real
  Fresnel remapped to start at F0 T, weight w = (1-m)(1-t); the diffuse
  base ``rho_d += w B (1 - A)``, A the layer's albedo at the view as
  Cycles' closure_layering_weight takes it (node_programs.ops_bsdf._principled).
  Emission is not attenuated by metallic or transmission. The node's
  distribution: Multiscatter GGX (lobes times their multiscatter weight)
  or GGX (without it), as Cycles' is_multiggx.
- Diffuse BSDF: ``rho_d += Color`` (roughness / Oren-Nayar ignored).
  Glossy BSDF: a GGX lobe of constant Fresnel Color; Metallic BSDF: of
  F82-tint Fresnel (Base Color, Edge Tint); Multiscatter GGX or GGX as the
  node's distribution, Beckmann and Ashikhmin-Shirley (Metallic: Beckmann)
  their own single-scattering lobes (nodes._distribution, microfacet.DIST_*).
- Emission: ``emission += Color x Strength``. Transparent BSDF: ``T += Color``.
- Glass BSDF (colour C): refraction and reflection weights C, its IOR.
  Refraction BSDF (colour C): refraction weight C, no reflection. A
  roughness above lightcuts_core.surface.MIRROR_ROUGHNESS (both, and the
  Principled transmission) is rough glass, evaluated per point
  (lightcuts_core/dielectric.py: GGX, Multiscatter GGX's energy
  compensation as the node's distribution; Beckmann named, rendered as
  GGX); its constants' ``transmission`` a smooth stand-in.

Textures, attributes and the other nodes of nodes.py are evaluated per
point. Anything else is named in a warning (material, node, the socket it
feeds): an unsupported shader node stands in as a grey diffuse (0.8), an
unsupported input uses the socket's own value. Terms that the renderer does not honour yet
(``lightcuts_core.surface.RENDERED_TERMS``) are exported and named in a
warning too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lightcuts_core import node_programs, surface
from lightcuts_core.path_state import PathState

from .nodes import TextureTable, build_program

DEFAULT_DIFFUSE = (0.8, 0.8, 0.8)
MAX_EXPONENT = 10000.0


@dataclasses.dataclass
class MaterialInfo:
    name: str
    diffuse: np.ndarray  # (3,) rho_d
    specular: np.ndarray  # (3,) rho_s
    exponent: float
    emission: np.ndarray  # (3,) emitted radiance (colour x strength) of the covered part
    alpha: float = 1.0  # coverage
    transmission: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3, np.float32))
    transmission_reflection: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3, np.float32))
    ior: float = 1.5
    transmission_fresnel: float = 1.0  # the part of the refraction taking 1 - F (0: Refraction BSDF)
    # (3,) the reflection's part taking no F (a tinted Principled glass, lightcuts_core/surface.py)
    transmission_reflection_constant: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(3, np.float32))
    program: object = None  # node_programs.Program when the material varies per point
    # (3,) the emission times coverage a mesh light casts when it differs from
    # what camera rays see (a Light Path node: Cycles evaluates a mesh
    # light's emission with PATH_RAY_EMISSION, lightcuts_core/path_state.py);
    # None: emission x alpha
    light_emission: np.ndarray | None = None


def roughness_to_exponent(roughness: float) -> float:
    """Phong exponent of ARCHITECTURE.md: alpha = r^2, n = 2/alpha^2 - 2."""
    alpha = float(roughness) ** 2
    if alpha <= 1e-4:
        return MAX_EXPONENT
    return float(np.clip(2.0 / alpha ** 2 - 2.0, 0.0, MAX_EXPONENT))


def default_material(name: str = "Default") -> MaterialInfo:
    return MaterialInfo(name, np.array(DEFAULT_DIFFUSE, np.float32), np.zeros(3, np.float32),
                        0.0, np.zeros(3, np.float32))


def default_surface() -> MaterialInfo:
    """Blender's default surface, what Cycles renders faces without a
    material with: a Principled BSDF at its defaults (Base Color 0.8,
    Roughness 0.5, IOR 1.5, Specular IOR Level 0.5), as a node program (its
    layering depends on the view)."""
    program = node_programs.Program(
        [node_programs.Op("principled", 0, [[0.8, 0.8, 0.8], [0.0], [0.5], [1.5], [1.0], None, [0.5],
                                           [1.0, 1.0, 1.0], [0.0], [0.0, 0.0, 0.0], [0.0]])], 1, 0)
    info = default_material("Default")
    _info_from_terms(info, _representative_terms(program, []))
    info.program = program
    return info


def _linked_node(socket):
    """The node feeding an input socket, skipping reroutes; None if unlinked."""
    while socket is not None and socket.is_linked:
        link = socket.links[0]
        if not link.is_valid or link.is_muted:
            return None
        node = link.from_node
        if node.bl_idname == 'NodeReroute':
            socket = node.inputs[0]
            continue
        return node
    return None


def clear_cache():
    """Nothing is cached between exports (kept for callers)."""


def _info_from_terms(info: MaterialInfo, terms, row=None) -> None:
    """Fill info's constants from node_programs.Terms (point 0, or the mean
    over the points when row is None and there are several)."""
    def pick(a):
        a = np.asarray(a)
        return a.mean(axis=0) if row is None else a[row]
    info.diffuse = pick(terms.diffuse).astype(np.float32)
    # (GGX lobes, rendered per point: their Phong stand-in, node_programs.phong_fallback)
    specular, exponent = node_programs.phong_fallback(terms)
    info.specular = pick(specular).astype(np.float32)
    # the exponent of the mean roughness lobe: average the exponents' roughness
    info.exponent = float(np.median(exponent)) if row is None else float(exponent[row])
    info.alpha = float(pick(terms.alpha))
    info.emission = pick(terms.emission).astype(np.float32)
    info.transmission = pick(terms.transmission).astype(np.float32)
    if getattr(terms, "rough_transmission", None) is not None:
        # (rough glass, rendered per point: a smooth stand-in for consumers
        # of the constants, e.g. the caustics warnings)
        info.transmission = np.clip(info.transmission + pick(terms.rough_transmission), 0, 1).astype(np.float32)
    info.transmission_reflection = pick(terms.transmission_reflection).astype(np.float32)
    if getattr(terms, "transmission_reflection_constant", None) is not None:
        info.transmission_reflection_constant = pick(terms.transmission_reflection_constant).astype(np.float32)
    info.ior = float(pick(terms.ior))
    if getattr(terms, "transmission_fresnel", None) is not None:
        info.transmission_fresnel = float(pick(terms.transmission_fresnel))


# A varying program's constants (mat_* arrays: the fallbacks for consumers
# that do not evaluate per point) are its mean over a grid of UV points.
_GRID = 8


def _representative_terms(program, textures, path=None):
    g = (np.arange(_GRID) + 0.5) / _GRID
    uu, vv = np.meshgrid(g, g)
    n = _GRID * _GRID
    uv = np.zeros((n, 3), np.float32)
    uv[:, 0], uv[:, 1] = uu.ravel(), vv.ravel()

    def attribute(name):
        if name.startswith("uv:") or name == "generated":
            return uv.copy()
        if name.startswith("tangent:"):
            t = np.zeros((n, 4), np.float32)
            t[:, 0] = 1.0
            t[:, 3] = 1.0
            return t
        return None

    z = np.tile(np.array([[0.0, 0.0, 1.0]], np.float32), (n, 1))
    ctx = node_programs.Context(n, uv, z, z, z, None, attribute, None, textures, path=path)
    return node_programs.evaluate(program, ctx)


def convert_material(material, textures: TextureTable | None = None) -> tuple[MaterialInfo, list[str]]:
    """One Blender material -> MaterialInfo (constants, and its node program
    when the material varies per point) and warnings naming it."""
    name = material.name if material is not None else "Default"
    info = default_material(name)
    warnings: list[str] = []
    if material is None:
        return info, warnings
    textures = textures if textures is not None else TextureTable()

    # Blender 5.0 materials always have a node tree (use_nodes is deprecated).
    ntree = material.node_tree
    if ntree is None:
        # Viewport display settings of a material without nodes.
        base = np.array(material.diffuse_color[:3], np.float32)
        metallic = float(material.metallic)
        info.diffuse = base * (1 - metallic)
        info.specular = np.full(3, 0.04 * (1 - metallic), np.float32) + metallic * base
        info.exponent = roughness_to_exponent(material.roughness)
        return info, warnings

    output = ntree.get_output_node('CYCLES') or ntree.get_output_node('ALL')
    if output is None:
        warnings.append(f"Material '{name}': no Material Output node; using grey diffuse")
        return info, warnings
    if _linked_node(output.inputs.get("Surface")) is None:
        # Cycles renders an unconnected surface black.
        info.diffuse = np.zeros(3, np.float32)
        warnings.append(f"Material '{name}': nothing connected to the Surface output; rendering it black")
        return info, warnings

    program, problems = build_program(material, textures)
    if program.varying:
        terms = _representative_terms(program, textures.textures)
        _info_from_terms(info, terms)
        info.program = program
        if any(op.kind == "light_path" for op in program.ops):
            # the light it casts: its emission as next-event estimation sees it
            lit = _representative_terms(program, textures.textures, PathState.emission(_GRID * _GRID))
            info.light_emission = (np.asarray(lit.emission, np.float64)
                                   * np.asarray(lit.alpha, np.float64)[:, None]).mean(0).astype(np.float32)
    else:
        terms = node_programs.evaluate_constant(program)
        _info_from_terms(info, terms, 0)
    # Terms exported but not rendered yet: warn (surface.RENDERED_TERMS).
    rendered = surface.RENDERED_TERMS
    if np.any(terms.alpha < 1) and "alpha" not in rendered:
        problems.append(f"'Alpha' below 1 / transparency (alpha {float(np.min(terms.alpha)):.3g}) is not "
                        "rendered yet (rendered opaque)")
    if (np.any(terms.transmission > 0) or np.any(terms.transmission_reflection > 0)) and \
            "transmission" not in rendered:
        problems.append("transmission (glass, refraction) is not rendered yet (treated as absorbed)")
    for problem in problems:
        warnings.append(f"Material '{name}': {problem}")
    return info, warnings


class MaterialTable:
    """Global material indices for one export; index 0 is Blender's default
    surface (default_surface), used by faces without a material."""

    def __init__(self):
        self.infos: list[MaterialInfo] = [default_surface()]
        self.index_of: dict[int, int] = {}
        self.warnings: list[str] = []
        self.pass_indices: list[int] = [0]  # Blender's pass_index per material (Material Index pass)
        self.textures = TextureTable()
        clear_cache()

    def index(self, material) -> int:
        if material is None:
            return 0
        orig = getattr(material, "original", None) or material
        key = orig.as_pointer()
        idx = self.index_of.get(key)
        if idx is None:
            info, warnings = convert_material(material, self.textures)
            self.warnings.extend(warnings)
            idx = len(self.infos)
            self.infos.append(info)
            self.pass_indices.append(int(getattr(material, "pass_index", 0)))
            self.index_of[key] = idx
        return idx

    def emission(self) -> np.ndarray:
        """(M,3) emitted radiance per material (times its coverage alpha: what
        lights the scene)."""
        return np.array([m.emission * m.alpha if m.light_emission is None else m.light_emission
                         for m in self.infos], np.float32).reshape(-1, 3)

    def light_path_warnings(self, use_indirect: bool) -> list[str]:
        """With Indirect Light on, the warning naming the materials that read
        Light Path: the particles placing VPLs (lightcuts_core/
        instant_radiosity.py) meet every surface as a diffuse bounce's hit
        (lightcuts_core/path_state.py), where Cycles' path from a bounce to
        a light is a shadow ray (Is Shadow Ray 1) up to the first diffuse
        surface."""
        names = [m.name for m in self.infos
                 if m.program is not None and any(op.kind == "light_path" for op in m.program.ops)]
        if not use_indirect or not names:
            return []
        return [f"Material(s) {', '.join(repr(n) for n in names)}: Light Path in the indirect light (Indirect "
                "Light on): the light a VPL receives crosses these surfaces as a diffuse bounce ray (Is Diffuse "
                "Ray 1), where Cycles' light reaching a bounce is a shadow ray (Is Shadow Ray 1)"]

    def attributes(self) -> set:
        """The per-corner attributes the materials' programs read."""
        names = set()
        for m in self.infos:
            if m.program is not None:
                names.update(m.program.attributes)
        return names

    def program_fields(self) -> dict:
        """The Scene's mat_program (one JSON string per material, '' for
        constants) and textures; empty when no material varies."""
        if not any(m.program is not None for m in self.infos):
            return {}
        return {"mat_program": tuple(m.program.to_json() if m.program is not None else "" for m in self.infos),
                "textures": list(self.textures.textures)}

    def surface_arrays(self) -> dict:
        """The Scene's optional per-material surface terms (surface.py):
        mat_alpha (M,), mat_emission (M,3), mat_transmission (M,3),
        mat_transmission_reflection (M,3), mat_ior (M,),
        mat_transmission_fresnel (M,), mat_transmission_reflection_constant (M,3)."""
        return {
            "mat_alpha": np.array([m.alpha for m in self.infos], np.float32),
            "mat_emission": np.array([m.emission for m in self.infos], np.float32).reshape(-1, 3),
            "mat_transmission": np.array([m.transmission for m in self.infos], np.float32).reshape(-1, 3),
            "mat_transmission_reflection": np.array([m.transmission_reflection for m in self.infos],
                                                    np.float32).reshape(-1, 3),
            "mat_ior": np.array([m.ior for m in self.infos], np.float32),
            "mat_transmission_fresnel": np.array([m.transmission_fresnel for m in self.infos], np.float32),
            "mat_transmission_reflection_constant": np.array(
                [m.transmission_reflection_constant for m in self.infos], np.float32).reshape(-1, 3),
        }

    def arrays(self):
        """(mat_diffuse (M,3), mat_specular (M,3), mat_exponent (M,), names)."""
        d = np.array([m.diffuse for m in self.infos], np.float32).reshape(-1, 3)
        s = np.array([m.specular for m in self.infos], np.float32).reshape(-1, 3)
        e = np.array([m.exponent for m in self.infos], np.float32)
        return d, s, e, tuple(m.name for m in self.infos)
