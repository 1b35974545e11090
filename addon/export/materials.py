"""Blender materials -> the core's surface terms (lightcuts_core/surface.py).

Cycles sums the closures of a material, each with its weight; Mix Shader
weights its two inputs by ``1 - Fac`` and ``Fac`` (Fac clamped to [0, 1]),
Add Shader sums them. The export does the same with constant weights
(``Closures``): every shader node adds its terms, scaled by the product of
the mix factors above it. The terms (one set per material):

- diffuse rho_d and the normalised Phong lobe rho_s, n of the core's BRDF
  (docs/ARCHITECTURE.md) ``f = rho_d/pi + rho_s (n+2)/(2 pi) max(0, r.wi)^n``;
  Phong exponent from roughness: ``alpha = r^2``, ``n = 2/alpha^2 - 2``,
  clamped to [0, 10000]. Two glossy closures of different roughness merge
  into one lobe of their weighted roughness (with a warning).
- transparency T (Transparent BSDF colour, Principled ``1 - Alpha``):
  coverage ``alpha = 1 - mean(T)``; the other terms are divided by alpha
  (they are those of the covered part, the renderer weights them by alpha).
- emission (Emission shader, Principled emission colour x strength).
- a smooth dielectric interface: refracted and reflected weights and IOR
  (the rays carry ``transmission (1 - F)`` and ``transmission_reflection F``).

Per closure (Cycles 5.0, intern/cycles/kernel/svm/closure.h):

- Principled BSDF (base colour B, metallic m, roughness r, IOR, Specular
  IOR Level s, Specular Tint T, Transmission Weight t, Alpha a): Cycles
  layers it as ``(1-a) Transparent + a (emission + m metal + (1-m) (t glass
  + (1-t) (dielectric specular over diffuse)))``. Metal: ``rho_s += m B``.
  Glass: reflection weight (1-m) t, refraction (1-m) t sqrt(B) (Cycles'
  transmission tint), index IOR. Dielectric: ``F0 = ((IOR-1)/(IOR+1))^2 2 s
  T`` (0.04 for IOR 1.5, s = 0.5: the Specular IOR Level scales F0, 0.5
  meaning unchanged), ``rho_s += w F0``, ``rho_d += w B (1 - F0)`` with w =
  (1-m)(1-t). Emission is not attenuated by metallic or transmission.
- Diffuse BSDF: ``rho_d += Color`` (roughness / Oren-Nayar ignored).
  Glossy BSDF and Metallic BSDF: ``rho_s += Color`` (Base Color), exponent
  from their roughness.
- Emission: ``emission += Color x Strength``. Transparent BSDF: ``T += Color``.
- Glass BSDF (colour C): refraction and reflection weights C, its IOR.
  Refraction BSDF (colour C): refraction weight C, no reflection. Both
  smooth: a roughness above ROUGH_GLASS warns (rendered as smooth glass).

An Image Texture on a colour input contributes its average linear colour.
Anything else (a shader node not listed, a texture or node on another
input, a Mix Shader factor driven by a node...) is named in a warning:
an unsupported shader node stands in as a grey diffuse (0.8), an unsupported
input uses the socket's own value. Terms that the renderer does not honour yet
(``lightcuts_core.surface.RENDERED_TERMS``) are exported and named in a
warning too.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from lightcuts_core import surface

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


def roughness_to_exponent(roughness: float) -> float:
    """Phong exponent of ARCHITECTURE.md: alpha = r^2, n = 2/alpha^2 - 2."""
    alpha = float(roughness) ** 2
    if alpha <= 1e-4:
        return MAX_EXPONENT
    return float(np.clip(2.0 / alpha ** 2 - 2.0, 0.0, MAX_EXPONENT))


def default_material(name: str = "Default") -> MaterialInfo:
    return MaterialInfo(name, np.array(DEFAULT_DIFFUSE, np.float32), np.zeros(3, np.float32),
                        0.0, np.zeros(3, np.float32))


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


_image_cache: dict[str, np.ndarray] = {}


def image_average(image) -> np.ndarray | None:
    """Average linear RGB of an image (cached per image for one export)."""
    key = image.name_full
    if key in _image_cache:
        return _image_cache[key]
    w, h = image.size
    channels = image.channels
    if w * h == 0 or channels < 3:
        return None
    px = np.empty(w * h * channels, np.float32)
    image.pixels.foreach_get(px)
    rgb = px.reshape(-1, channels)[:, :3].astype(np.float64)
    cs = image.colorspace_settings.name
    if not image.is_float and cs in ("sRGB", "sRGB - Texture"):
        rgb = _srgb_to_linear(rgb)
    avg = rgb.mean(axis=0).astype(np.float32)
    _image_cache[key] = avg
    return avg


def clear_cache():
    _image_cache.clear()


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


class _Reader:
    """Reads inputs of one material's nodes, collecting warnings."""

    def __init__(self, material_name: str):
        self.name = material_name
        self.problems: list[str] = []

    def color(self, node, key, default=(0.8, 0.8, 0.8)) -> np.ndarray:
        sock = node.inputs.get(key)
        if sock is None:
            return np.array(default, np.float32)
        src = _linked_node(sock)
        if src is not None:
            if src.bl_idname == 'ShaderNodeTexImage' and src.image is not None:
                avg = image_average(src.image)
                if avg is not None:
                    return avg
            if src.bl_idname == 'ShaderNodeRGB':
                return np.array(src.outputs[0].default_value[:3], np.float32)
            self.problems.append(f"'{key}' of {node.name} is driven by '{src.name}' "
                                 f"({src.bl_idname}), which is not supported; using its own value")
        return np.array(sock.default_value[:3], np.float32)

    def value(self, node, key, default=0.0) -> float:
        sock = node.inputs.get(key)
        if sock is None:
            return float(default)
        src = _linked_node(sock)
        if src is not None:
            if src.bl_idname == 'ShaderNodeValue':
                return float(src.outputs[0].default_value)
            self.problems.append(f"'{key}' of {node.name} is driven by '{src.name}' "
                                 f"({src.bl_idname}), which is not supported; using its own value")
        return float(sock.default_value)


@dataclasses.dataclass
class Closures:
    """A weighted sum of closures with constant weights (all (3,) float64
    unless said). ``rough_weight`` and ``rough_sum`` accumulate the glossy
    roughness weighted by the lobe's luminance; ``ior_weight``/``ior_sum``
    the dielectric IOR weighted by its luminance; ``roughnesses`` the
    distinct glossy roughnesses (for the warning)."""

    diffuse: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    specular: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    emission: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    transparent: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    transmission: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    transmission_reflection: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    rough_weight: float = 0.0
    rough_sum: float = 0.0
    ior_weight: float = 0.0
    ior_sum: float = 0.0
    roughnesses: set = dataclasses.field(default_factory=set)

    _COLOURS = ("diffuse", "specular", "emission", "transparent", "transmission",
                "transmission_reflection")

    def scaled(self, w: float) -> "Closures":
        out = Closures(**{k: getattr(self, k) * w for k in self._COLOURS})
        out.rough_weight, out.rough_sum = self.rough_weight * w, self.rough_sum * w
        out.ior_weight, out.ior_sum = self.ior_weight * w, self.ior_sum * w
        out.roughnesses = set(self.roughnesses) if w > 0 else set()
        return out

    def __add__(self, other: "Closures") -> "Closures":
        out = Closures(**{k: getattr(self, k) + getattr(other, k) for k in self._COLOURS})
        out.rough_weight = self.rough_weight + other.rough_weight
        out.rough_sum = self.rough_sum + other.rough_sum
        out.ior_weight = self.ior_weight + other.ior_weight
        out.ior_sum = self.ior_sum + other.ior_sum
        out.roughnesses = self.roughnesses | other.roughnesses
        return out

    def add_glossy(self, colour, roughness: float) -> None:
        colour = np.asarray(colour, np.float64)
        self.specular = self.specular + colour
        w = max(float(colour @ LUMINANCE), 0.0)
        if w > 0:
            self.rough_weight += w
            self.rough_sum += w * roughness
            self.roughnesses.add(round(float(roughness), 3))

    def add_dielectric(self, refraction, reflection, ior: float) -> None:
        refraction = np.asarray(refraction, np.float64)
        reflection = np.asarray(reflection, np.float64)
        self.transmission = self.transmission + refraction
        self.transmission_reflection = self.transmission_reflection + reflection
        w = max(float((refraction + reflection) @ LUMINANCE), 0.0)
        if w > 0:
            self.ior_weight += w
            self.ior_sum += w * ior


LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
# Glass / Refraction roughness above which the smooth-interface model warns.
ROUGH_GLASS = 0.05


def _principled(reader: _Reader, node) -> Closures:
    out = Closures()
    base = reader.color(node, "Base Color")
    metallic = float(np.clip(reader.value(node, "Metallic", 0.0), 0, 1))
    roughness = float(np.clip(reader.value(node, "Roughness", 0.5), 0, 1))
    ior = max(reader.value(node, "IOR", 1.5), 1.0)
    level = max(reader.value(node, "Specular IOR Level", 0.5), 0.0)
    tint = reader.color(node, "Specular Tint", (1.0, 1.0, 1.0))
    transmission = float(np.clip(reader.value(node, "Transmission Weight", 0.0), 0, 1))
    alpha = float(np.clip(reader.value(node, "Alpha", 1.0), 0, 1))
    # (1-a) Transparent + a (emission + m metal + (1-m)(t glass + (1-t) dielectric))
    out.transparent = np.full(3, 1.0 - alpha)
    out.emission = alpha * reader.color(node, "Emission Color", (0.0, 0.0, 0.0)) * max(
        reader.value(node, "Emission Strength", 0.0), 0.0)
    if metallic > 0:
        out.add_glossy(alpha * metallic * np.clip(base, 0, 1), roughness)
    w = alpha * (1.0 - metallic)
    if transmission > 0:
        out.add_dielectric(w * transmission * np.sqrt(np.clip(base, 0, 1)),
                           np.full(3, w * transmission), ior)
        if roughness > ROUGH_GLASS:
            reader.problems.append(f"transmission roughness {roughness:.3g} of {node.name} is rendered "
                                   "as smooth glass (roughness 0)")
    w *= 1.0 - transmission
    f0 = np.clip(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level * tint, 0.0, 1.0)
    if w > 0:
        out.diffuse = w * base * (1.0 - f0)
        out.add_glossy(w * f0, roughness)
    for key in ("Coat Weight", "Sheen Weight", "Subsurface Weight"):
        sock = node.inputs.get(key)
        if sock is not None and (sock.is_linked or sock.default_value > 0):
            reader.problems.append(f"'{key}' of {node.name} is not supported (ignored)")
    return out


def _closures(reader: _Reader, node, depth: int = 0) -> Closures:
    """The closures of the shader node ``node`` (None-safe: nothing linked
    gives no closure, as in Cycles)."""
    out = Closures()
    if node is None:
        return out
    if depth > 64:
        reader.problems.append(f"shader nodes nested too deeply at '{node.name}'; ignored")
        return out
    kind = node.bl_idname
    if kind == 'ShaderNodeBsdfPrincipled':
        return _principled(reader, node)
    if kind == 'ShaderNodeBsdfDiffuse':
        out.diffuse = np.asarray(reader.color(node, "Color"), np.float64)
        return out
    if kind in ('ShaderNodeBsdfGlossy', 'ShaderNodeBsdfAnisotropic'):  # Blender 5.0's Glossy BSDF
        aniso = node.inputs.get("Anisotropy")
        if aniso is not None and (aniso.is_linked or abs(aniso.default_value) > 1e-4):
            reader.problems.append(f"'Anisotropy' of {node.name} is not supported (isotropic)")
        out.add_glossy(reader.color(node, "Color"), float(np.clip(reader.value(node, "Roughness", 0.5), 0, 1)))
        return out
    if kind == 'ShaderNodeBsdfMetallic':
        out.add_glossy(np.clip(reader.color(node, "Base Color"), 0, 1),
                       float(np.clip(reader.value(node, "Roughness", 0.5), 0, 1)))
        return out
    if kind == 'ShaderNodeEmission':
        out.emission = reader.color(node, "Color", (1, 1, 1)) * max(reader.value(node, "Strength", 1.0), 0)
        return out
    if kind == 'ShaderNodeBsdfTransparent':
        out.transparent = np.clip(np.asarray(reader.color(node, "Color", (1, 1, 1)), np.float64), 0, None)
        return out
    if kind in ('ShaderNodeBsdfGlass', 'ShaderNodeBsdfRefraction'):
        colour = np.clip(np.asarray(reader.color(node, "Color", (1, 1, 1)), np.float64), 0, None)
        ior = max(reader.value(node, "IOR", 1.5), 1.0)
        roughness = float(np.clip(reader.value(node, "Roughness", 0.0), 0, 1))
        out.add_dielectric(colour, colour if kind == 'ShaderNodeBsdfGlass' else np.zeros(3), ior)
        if roughness > ROUGH_GLASS:
            reader.problems.append(f"roughness {roughness:.3g} of '{node.name}' ({kind}) is rendered "
                                   "as smooth (roughness 0)")
        return out
    if kind == 'ShaderNodeMixShader':
        fac = float(np.clip(reader.value(node, "Fac", 0.5), 0.0, 1.0))
        a = _closures(reader, _linked_node(node.inputs[1]), depth + 1) if fac < 1 else Closures()
        b = _closures(reader, _linked_node(node.inputs[2]), depth + 1) if fac > 0 else Closures()
        return a.scaled(1.0 - fac) + b.scaled(fac)
    if kind == 'ShaderNodeAddShader':
        return (_closures(reader, _linked_node(node.inputs[0]), depth + 1)
                + _closures(reader, _linked_node(node.inputs[1]), depth + 1))
    reader.problems.append(f"shader node '{node.name}' ({kind}) is not supported; using grey diffuse "
                           "in its place")
    out.diffuse = np.array(DEFAULT_DIFFUSE, np.float64)
    return out


def _finish(info: "MaterialInfo", c: Closures, reader: _Reader) -> None:
    """Closures -> the MaterialInfo terms (see the module docstring)."""
    transparent = np.clip(c.transparent, 0, None)
    if np.ptp(transparent) > 1e-3:
        reader.problems.append(f"coloured transparency {tuple(np.round(transparent, 3))} is rendered "
                               "grey (its mean)")
    alpha = float(np.clip(1.0 - transparent.mean(), 0.0, 1.0))
    cover = 1.0 / alpha if alpha > 1e-6 else 0.0
    info.alpha = alpha
    info.diffuse = np.clip(c.diffuse * cover, 0, 1).astype(np.float32)
    info.specular = np.clip(c.specular * cover, 0, 1).astype(np.float32)
    info.emission = np.clip(c.emission * cover, 0, None).astype(np.float32)
    info.transmission = np.clip(c.transmission * cover, 0, 1).astype(np.float32)
    info.transmission_reflection = np.clip(c.transmission_reflection * cover, 0, 1).astype(np.float32)
    info.ior = float(c.ior_sum / c.ior_weight) if c.ior_weight > 0 else 1.5
    roughness = c.rough_sum / c.rough_weight if c.rough_weight > 0 else 0.5
    info.exponent = roughness_to_exponent(roughness) if c.rough_weight > 0 else 0.0
    if len(c.roughnesses) > 1:
        reader.problems.append(f"glossy closures of roughness {sorted(c.roughnesses)} are rendered as one "
                               f"lobe of roughness {roughness:.3g}")
    # Terms exported but not rendered yet: warn (surface.RENDERED_TERMS).
    rendered = surface.RENDERED_TERMS
    if alpha < 1 and "alpha" not in rendered:
        reader.problems.append(f"'Alpha' below 1 / transparency (alpha {alpha:.3g}) is not rendered yet "
                               "(rendered opaque)")
    if info.transmission.max() > 0 or info.transmission_reflection.max() > 0:
        if "transmission" not in rendered:
            reader.problems.append("transmission (glass, refraction) is not rendered yet "
                                   "(treated as absorbed)")


def convert_material(material) -> tuple[MaterialInfo, list[str]]:
    """One Blender material -> MaterialInfo and warnings naming it."""
    name = material.name if material is not None else "Default"
    info = default_material(name)
    warnings: list[str] = []
    if material is None:
        return info, warnings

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
    node = _linked_node(output.inputs.get("Surface"))
    if node is None:
        # Cycles renders an unconnected surface black.
        info.diffuse = np.zeros(3, np.float32)
        warnings.append(f"Material '{name}': nothing connected to the Surface output; rendering it black")
        return info, warnings

    reader = _Reader(name)
    _finish(info, _closures(reader, node), reader)
    for problem in reader.problems:
        warnings.append(f"Material '{name}': {problem}")
    return info, warnings


class MaterialTable:
    """Global material indices for one export; index 0 is the default grey
    used by faces without a material."""

    def __init__(self):
        self.infos: list[MaterialInfo] = [default_material("Default")]
        self.index_of: dict[int, int] = {}
        self.warnings: list[str] = []
        self.pass_indices: list[int] = [0]  # Blender's pass_index per material (Material Index pass)
        clear_cache()

    def index(self, material) -> int:
        if material is None:
            return 0
        orig = getattr(material, "original", None) or material
        key = orig.as_pointer()
        idx = self.index_of.get(key)
        if idx is None:
            info, warnings = convert_material(material)
            self.warnings.extend(warnings)
            idx = len(self.infos)
            self.infos.append(info)
            self.pass_indices.append(int(getattr(material, "pass_index", 0)))
            self.index_of[key] = idx
        return idx

    def emission(self) -> np.ndarray:
        """(M,3) emitted radiance per material (times its coverage alpha: what
        lights the scene)."""
        return np.array([m.emission * m.alpha for m in self.infos], np.float32).reshape(-1, 3)

    def surface_arrays(self) -> dict:
        """The Scene's optional per-material surface terms (surface.py):
        mat_alpha (M,), mat_emission (M,3), mat_transmission (M,3),
        mat_transmission_reflection (M,3), mat_ior (M,)."""
        return {
            "mat_alpha": np.array([m.alpha for m in self.infos], np.float32),
            "mat_emission": np.array([m.emission for m in self.infos], np.float32).reshape(-1, 3),
            "mat_transmission": np.array([m.transmission for m in self.infos], np.float32).reshape(-1, 3),
            "mat_transmission_reflection": np.array([m.transmission_reflection for m in self.infos],
                                                    np.float32).reshape(-1, 3),
            "mat_ior": np.array([m.ior for m in self.infos], np.float32),
        }

    def arrays(self):
        """(mat_diffuse (M,3), mat_specular (M,3), mat_exponent (M,), names)."""
        d = np.array([m.diffuse for m in self.infos], np.float32).reshape(-1, 3)
        s = np.array([m.specular for m in self.infos], np.float32).reshape(-1, 3)
        e = np.array([m.exponent for m in self.infos], np.float32)
        return d, s, e, tuple(m.name for m in self.infos)
