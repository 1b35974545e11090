"""A light's node tree -> a constant RGB factor on its colour and power.

Cycles renders a light with ``use_nodes`` by evaluating the shader on its
Light Output: the Emission closure's Color x Strength multiplies the light's
own colour x power (a default tree, Emission white at strength 1, changes
nothing). ``light_node_factor(light, name)`` evaluates that shader when it
is a constant: Emission (Color, Strength), Blackbody
(``lightcuts_core.blackbody``), RGB, Value, Math, Mix (float and colour,
Cycles' blend modes), Add Shader and Mix Shader of emissions, Reroute and
muted nodes, and an IES Texture (lightcuts_core.ies) whose Fac feeds the
Emission's Strength directly on a point light of radius 0 or a spot light,
and a Light Falloff's Quadratic output with Smooth 0 (its Strength).
Returns (factor (3,) float64, warnings, profile): every other node reached
(a texture, an IES Texture elsewhere, Light Falloff's other outputs or
Smooth, geometry inputs:
anything that varies over the light's directions or the shaded point) is
named in a warning with the light, and its socket's own value is used
instead.
"""

from __future__ import annotations

import numpy as np

from lightcuts_core.blackbody import blackbody_rgb
from lightcuts_core.node_programs.ops_color import BLEND_MODES, blend
from lightcuts_core.node_programs.ops_math import MATH_OPERATIONS, _math_fn

_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
_ONE = np.ones(3)


def ies_node_profile(node):
    """The lightcuts_core.ies.IESProfile an IES Texture node names: its text
    block (mode INTERNAL) or its file (a path relative to the .blend, as
    Blender resolves it); IESError naming the text block or the file when
    there is none or it cannot be read. A light's profile (here) and a
    material's tex_ies op (nodes_texture.py) both read it so."""
    from lightcuts_core.ies import IESError, load_ies, parse_ies
    if node.mode == "INTERNAL":
        if node.ies is None:
            raise IESError("no text block chosen")
        try:
            return parse_ies(node.ies.as_string())
        except IESError as exc:   # (name the text block, as load_ies names the file)
            raise IESError(f"text '{node.ies.name}': {exc}") from None
    import bpy
    return load_ies(bpy.path.abspath(node.filepath))


def _output(tree):
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputLight"]
    for n in outs:
        if getattr(n, "is_active_output", False):
            return n
    return outs[0] if outs else None


class _Evaluator:
    def __init__(self, name, allow_ies=False):
        self.name = name
        self.allow_ies = allow_ies
        self.profile = None
        self.warnings: list[str] = []
        self._warned: set = set()

    def _warn(self, node, why):
        if node.name not in self._warned:
            self._warned.add(node.name)
            self.warnings.append(f"Light {self.name}: node '{node.name}' ({node.bl_label or node.bl_idname}) "
                                 f"{why}; its input's own value is used")

    def socket(self, sock, want):
        """Constant value of an input socket: want 'float' -> float, 'color' -> (3,)."""
        link = None
        s = sock
        for _ in range(256):
            if not s.is_linked:
                break
            lk = s.links[0]
            if not lk.is_valid or lk.is_muted:
                break
            node = lk.from_node
            if node.bl_idname == "NodeReroute":
                s = node.inputs[0]
                continue
            if node.mute:
                match = next((i for i in node.inputs if i.type == lk.from_socket.type), None)
                if match is None:
                    break
                s = match
                continue
            link = lk
            break
        if link is None:
            return self._default(s, want)
        value = self.node_output(link.from_node, link.from_socket, sock)
        return self._convert(value, want)

    @staticmethod
    def _default(sock, want):
        v = getattr(sock, "default_value", 1.0)
        try:
            v = np.array(v[:3], np.float64)
        except TypeError:
            v = float(v)
        return _Evaluator._convert(v, want)

    @staticmethod
    def _convert(v, want):
        if want == "float":
            if isinstance(v, np.ndarray):   # colour -> float is the luminance (Blender)
                return float(_LUMINANCE @ v)
            return float(v)
        return v if isinstance(v, np.ndarray) else np.full(3, float(v))

    def node_output(self, node, out, feeding):
        kind = node.bl_idname
        if kind == "ShaderNodeRGB":
            return np.array(out.default_value[:3], np.float64)
        if kind == "ShaderNodeValue":
            return float(out.default_value)
        if kind == "ShaderNodeBlackbody":
            return blackbody_rgb(self.socket(node.inputs["Temperature"], "float"))
        if kind == "ShaderNodeMath" and node.operation in MATH_OPERATIONS:
            args = [np.array([self.socket(node.inputs[i], "float")]) for i in range(3)]
            r = float(_math_fn(node.operation, *args)[0])
            return min(max(r, 0.0), 1.0) if node.use_clamp else r
        if kind == "ShaderNodeMix" and node.data_type in ("FLOAT", "RGBA") and \
                (node.data_type == "FLOAT" or node.blend_type in BLEND_MODES):
            ins = [i for i in node.inputs if i.enabled]    # Factor, A, B of the data type
            f = self.socket(ins[0], "float")
            if node.clamp_factor:
                f = min(max(f, 0.0), 1.0)
            if node.data_type == "FLOAT":
                a, b = self.socket(ins[1], "float"), self.socket(ins[2], "float")
                return a + (b - a) * f
            a, b = self.socket(ins[1], "color"), self.socket(ins[2], "color")
            r = blend(node.blend_type, np.array([[f]]), a[None], b[None])[0]
            return np.clip(r, 0.0, 1.0) if node.clamp_result else r
        if kind == "ShaderNodeTexIES":
            return self._ies(node, feeding)
        if kind == "ShaderNodeLightFalloff":
            return self._falloff(node, out, feeding)
        else:
            self._warn(node, "is not evaluated for lights (only constant Emission, Blackbody, RGB, Value, "
                             "Math and Mix are)")
        return self._default(feeding, "color" if feeding.type in ("RGBA", "VECTOR") else "float")

    def _falloff(self, node, out, feeding):
        """Light Falloff (svm_node_light_falloff; for a light sd->ray_length
        is the distance d to the shaded point): Quadratic with Smooth 0 is its
        Strength, the light's own 1 / d^2 (lightcuts_core.light_falloff);
        Linear (s d), Constant (s d^2) and Smooth > 0 (d^2 / (smooth + d^2))
        vary with the distance: named, the input's own value used."""
        smooth = self.socket(node.inputs["Smooth"], "float")
        if out.name == "Quadratic" and smooth <= 0:
            return self.socket(node.inputs["Strength"], "float")
        why = f"Smooth {smooth:g}" if out.name == "Quadratic" else f"output '{out.name}'"
        self._warn(node, f"{why} varies with the distance to the shaded point, not evaluated for lights "
                         "(only Quadratic with Smooth 0 is)")
        return self._default(feeding, "color" if feeding.type in ("RGBA", "VECTOR") else "float")

    def _ies(self, node, feeding):
        """An IES Texture: rendered when its Fac feeds the Emission's Strength
        directly, its Vector unlinked, on a point or spot light (the profile
        goes to self.profile; its own Strength input is the factor here)."""
        direct = (feeding.node.bl_idname == "ShaderNodeEmission" and feeding.identifier == "Strength")
        if not (self.allow_ies and direct) or node.inputs["Vector"].is_linked or self.profile is not None:
            where = ("on this light type" if not self.allow_ies else
                     "unless its Fac feeds the Emission's Strength directly (Vector unlinked, one profile)")
            self._warn(node, f"is an IES profile, not rendered {where} (the light shines the same in every "
                             "direction)")
            return self._default(feeding, "float")
        from lightcuts_core.ies import IESError
        try:
            profile = ies_node_profile(node)
        except IESError as exc:
            self.warnings.append(f"Light {self.name}: IES node '{node.name}': {exc}; the light shines "
                                 "the same in every direction")
            return self._default(feeding, "float")
        self.profile = profile
        return self.socket(node.inputs["Strength"], "float")

    def shader(self, sock):
        """RGB emission of the closure feeding a shader socket (zero if none)."""
        if not sock.is_linked or not sock.links[0].is_valid or sock.links[0].is_muted:
            return np.zeros(3)
        node = sock.links[0].from_node
        while node.bl_idname == "NodeReroute" and node.inputs[0].is_linked:
            node = node.inputs[0].links[0].from_node
        kind = node.bl_idname
        if kind == "ShaderNodeEmission":
            return self.socket(node.inputs["Color"], "color") * self.socket(node.inputs["Strength"], "float")
        if kind == "ShaderNodeAddShader":
            return self.shader(node.inputs[0]) + self.shader(node.inputs[1])
        if kind == "ShaderNodeMixShader":
            f = min(max(self.socket(node.inputs[0], "float"), 0.0), 1.0)
            return (1 - f) * self.shader(node.inputs[1]) + f * self.shader(node.inputs[2])
        self._warn(node, "is not an emission shader (a light emits only through Emission)")
        return np.zeros(3)


def light_node_factor(light, name, allow_ies=False):
    """(factor (3,), warnings, profile) for a light's node tree (ones and no
    profile when it has none). allow_ies: the light can carry an IES profile
    (a point light of radius 0 or a spot); profile is then the
    lightcuts_core.ies.IESProfile of an IES Texture whose Fac feeds the
    Emission's Strength directly (its own Strength in the factor), else None."""
    tree = getattr(light, "node_tree", None)
    if not getattr(light, "use_nodes", False) or tree is None:
        return _ONE.copy(), [], None
    out = _output(tree)
    if out is None:
        return _ONE.copy(), [f"Light {name}: its node tree has no Light Output; the light's own colour is used"], None
    ev = _Evaluator(name, allow_ies)
    factor = ev.shader(out.inputs["Surface"])
    if not np.all(np.isfinite(factor)):
        return _ONE.copy(), ev.warnings + [f"Light {name}: its node tree gives a non-finite emission; ignored"], None
    return factor, ev.warnings, ev.profile
