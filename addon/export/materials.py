"""Blender materials -> the core's diffuse + normalised Phong model.

The core's BRDF (docs/ARCHITECTURE.md) is
``f = rho_d/pi + rho_s (n+2)/(2 pi) max(0, r.wi)^n``. Mapping:

Principled BSDF (base colour B, metallic m, roughness r, IOR, Specular IOR
Level s, Specular Tint T, Transmission Weight t):
- dielectric reflectance at normal incidence
  ``F0 = ((IOR-1)/(IOR+1))^2 * 2 s * T`` (0.04 for IOR 1.5, s = 0.5, white T:
  Blender's Specular IOR Level scales F0, 0.5 meaning "unchanged");
- ``rho_s = (1-m) (1-t) F0 + m B`` (metals reflect their base colour);
- ``rho_d = B (1-m) (1-t) (1 - F0)`` (the diffuse layer sits under the
  dielectric coat; transmission is not modelled and only removes diffuse);
- Phong exponent from roughness: ``alpha = r^2``, ``n = 2/alpha^2 - 2``,
  clamped to [0, 10000].
Diffuse BSDF: ``rho_d = Color``, no glossy lobe (roughness / Oren-Nayar
ignored). Glossy BSDF: ``rho_s = Color``, exponent from its roughness.
An Image Texture on a colour input contributes its average linear colour.
Emission (an Emission shader or Principled emission) is recorded in
``MaterialInfo.emission``; ``emission.py`` turns it into oriented lights.
Anything else (Mix Shader, Glass, textures on other inputs...) -> a warning
naming the material and a grey diffuse default (or the unlinked value).
"""

from __future__ import annotations

import dataclasses

import numpy as np

DEFAULT_DIFFUSE = (0.8, 0.8, 0.8)
MAX_EXPONENT = 10000.0


@dataclasses.dataclass
class MaterialInfo:
    name: str
    diffuse: np.ndarray  # (3,) rho_d
    specular: np.ndarray  # (3,) rho_s
    exponent: float
    emission: np.ndarray  # (3,) emitted radiance (colour x strength)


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


def _principled(reader: _Reader, node):
    base = reader.color(node, "Base Color")
    metallic = float(np.clip(reader.value(node, "Metallic", 0.0), 0, 1))
    roughness = float(np.clip(reader.value(node, "Roughness", 0.5), 0, 1))
    ior = max(reader.value(node, "IOR", 1.5), 1.0)
    level = max(reader.value(node, "Specular IOR Level", 0.5), 0.0)
    tint = reader.color(node, "Specular Tint", (1.0, 1.0, 1.0))
    transmission = float(np.clip(reader.value(node, "Transmission Weight", 0.0), 0, 1))
    f0 = np.clip(((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * level * tint, 0.0, 1.0)
    dielectric = (1.0 - metallic) * (1.0 - transmission)
    diffuse = base * dielectric * (1.0 - f0)
    specular = dielectric * f0 + metallic * base
    emission = reader.color(node, "Emission Color", (0.0, 0.0, 0.0)) * max(
        reader.value(node, "Emission Strength", 0.0), 0.0)
    if transmission > 0:
        reader.problems.append("transmission is not supported (treated as absorbed)")
    alpha = node.inputs.get("Alpha")
    if alpha is not None and (alpha.is_linked or alpha.default_value < 1):
        reader.problems.append("'Alpha' below 1 (transparency) is not supported (rendered opaque)")
    for key in ("Coat Weight", "Sheen Weight", "Subsurface Weight"):
        sock = node.inputs.get(key)
        if sock is not None and (sock.is_linked or sock.default_value > 0):
            reader.problems.append(f"'{key}' is not supported (ignored)")
    return diffuse, specular, roughness_to_exponent(roughness), emission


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
    surface = _linked_node(output.inputs.get("Surface"))
    if surface is None:
        # Cycles renders an unconnected surface black.
        info.diffuse = np.zeros(3, np.float32)
        warnings.append(f"Material '{name}': nothing connected to the Surface output; rendering it black")
        return info, warnings

    reader = _Reader(name)
    kind = surface.bl_idname
    if kind == 'ShaderNodeBsdfPrincipled':
        info.diffuse, info.specular, info.exponent, info.emission = _principled(reader, surface)
    elif kind == 'ShaderNodeBsdfDiffuse':
        info.diffuse = reader.color(surface, "Color")
    elif kind == 'ShaderNodeBsdfGlossy':
        info.diffuse = np.zeros(3, np.float32)
        info.specular = reader.color(surface, "Color")
        info.exponent = roughness_to_exponent(np.clip(reader.value(surface, "Roughness", 0.5), 0, 1))
    elif kind == 'ShaderNodeEmission':
        info.diffuse = np.zeros(3, np.float32)
        info.emission = reader.color(surface, "Color", (1, 1, 1)) * max(reader.value(surface, "Strength", 1.0), 0)
    else:
        warnings.append(f"Material '{name}': shader node '{surface.name}' ({kind}) is not supported; "
                        "using grey diffuse")
        return info, warnings

    for problem in reader.problems:
        warnings.append(f"Material '{name}': {problem}")
    info.diffuse = np.clip(np.asarray(info.diffuse, np.float32), 0, 1)
    info.specular = np.clip(np.asarray(info.specular, np.float32), 0, 1)
    info.emission = np.asarray(info.emission, np.float32)
    return info, warnings


class MaterialTable:
    """Global material indices for one export; index 0 is the default grey
    used by faces without a material."""

    def __init__(self):
        self.infos: list[MaterialInfo] = [default_material("Default")]
        self.index_of: dict[int, int] = {}
        self.warnings: list[str] = []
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
            self.index_of[key] = idx
        return idx

    def emission(self) -> np.ndarray:
        """(M,3) emitted radiance per material."""
        return np.array([m.emission for m in self.infos], np.float32).reshape(-1, 3)

    def arrays(self):
        """(mat_diffuse (M,3), mat_specular (M,3), mat_exponent (M,), names)."""
        d = np.array([m.diffuse for m in self.infos], np.float32).reshape(-1, 3)
        s = np.array([m.specular for m in self.infos], np.float32).reshape(-1, 3)
        e = np.array([m.exponent for m in self.infos], np.float32)
        return d, s, e, tuple(m.name for m in self.infos)
