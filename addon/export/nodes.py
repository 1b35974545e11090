"""Blender shader node trees -> lightcuts_core.node_programs programs.

``build_program(material, textures)`` walks the tree from the Material
Output's Surface input and emits one operation per node output it reaches
(memoised: a node feeding several inputs is evaluated once). Supported
nodes (vectorised in the core, Cycles' semantics):

- shaders: Principled, Diffuse, Glossy (Blender 5.0's ShaderNodeBsdfAnisotropic),
  Metallic, Emission, Transparent, Glass, Refraction, Mix Shader, Add Shader;
- inputs: Texture Coordinate (UV, Generated, Object (of its own or another
  object), Normal in object space, Camera, Reflection), Camera Data, Fresnel,
  Layer Weight, Object Info, UV Map, Ambient Occlusion (rays per hit; Only
  Local warned), Light Falloff (of the path state's ray length),
  Color Attribute, Attribute (geometry: a UV map or colour attribute by
  name), Geometry (Position, Normal, True Normal, Incoming), Value, RGB;
- textures: Image Texture (flat projection; Linear/Closest; Repeat,
  Extend, Clip, Mirror; sRGB / Non-Color / linear; UDIM tiles read from
  their files or packed data, TextureTable.tiles), Checker, Gradient,
  White Noise, Noise (lightcuts_core.noise: every dimension and type),
  Voronoi (lightcuts_core.voronoi: every feature, metric and dimension),
  Wave, Magic, Brick, Sky (Preetham; its other types baked), IES (the
  lights' profiles, lightcuts_core.ies), Environment (equirectangular and mirror ball of the
  Vector's direction; unlinked: the hit's position,
  lightcuts_core.environment_texture);
- converters and colour: Mapping, Math, Vector Math, Mix (float, vector,
  colour with every blend mode), Color Ramp, RGB Curves, Float Curve, Vector Curves,
  Separate/Combine XYZ and Color (RGB, HSV, HSL), RGB to BW, Invert, Hue/Saturation/Value,
  Bright/Contrast, Gamma, Clamp (Min Max, Range), Map Range (float and vector;
  linear, stepped, smooth step, smoother step), Vector Rotate, Vector
  Transform, Normal, Normal Map (tangent, object, world and the Blender
  spaces), Bump, Reroute;
- node groups, flattened as Cycles does (``_source``: into a Group node's
  tree at its Group Output, out at its Group Input; values converted at
  the group's sockets; nodes memoised per group instance). A group with a
  node inside that is not evaluated natively is, as a whole, such a node
  (named, and baked by addon/bake.py: its nodes live in another tree).

Anything else is named in a warning (material, node, the socket it
feeds) and replaced by the socket's own value (a shader node by a grey
diffuse). Socket type conversions follow Blender: colour -> float is the
luminance, vector -> float the mean, float -> vector/colour repeats it.

Attribute names: "uv:NAME" (a UV map; "uv:" = each mesh's active render
UV map), "color:NAME" ("color:" = the active render colour attribute),
"tangent:NAME" (Blender's MikkTSpace tangents of that UV map),
"generated", "object", "object_normal" (the corners' object-space
normals); mesh.py reads the ones the programs ask for.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from lightcuts_core import hash as _hash, node_programs, surface
from lightcuts_core.shading import LUMINANCE
from lightcuts_core.textures import ImageTexture
from lightcuts_core.texture_mapping import TextureMapping

LUT_SIZE = 256  # Cycles' RAMP_TABLE_SIZE
# Particle Info's Random of Cycles' dummy particle (index 0, what an object not
# instanced by particles reads): hash_uint2_to_float(0, 0) = hash_uint2(0, 0) / (2^32 - 1)
# (in float64; the rendered value is node_programs.attributes.dummy_particle_row's float32)
PARTICLE_RANDOM_OF_INDEX_0 = float(_hash.hash_uint(np.zeros(1, np.uint32), np.zeros(1, np.uint32))[0]) / 0xFFFFFFFF
_LINEAR_SPACES = {"Non-Color", "Linear Rec.709", "Linear", "Raw", "Linear CIE-XYZ D65",
                  "Linear Rec.2020", "Linear FilmLight E-Gamut", "Generic Data", "Linear CIE-XYZ E"}
_SRGB_SPACES = {"sRGB", "sRGB - Texture"}


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0) + 0.055) / 1.055) ** 2.4)


class TextureTable:
    """The images of one export, each read once (``Image.pixels`` into a
    float array, converted to linear) and mip-mapped by the core."""

    def __init__(self):
        self.textures: list[ImageTexture] = []
        self.index_of: dict = {}
        self.warnings: list[str] = []
        self.reads = 0

    def index(self, image) -> int | None:
        key = image.as_pointer()
        if key in self.index_of:
            return self.index_of[key]
        w, h = image.size
        if w * h == 0 or image.channels < 1:
            # (named by the node that uses it, ProgramBuilder._missing_texture)
            idx = None
        else:
            idx = self._add(image.name, image, image)
        self.index_of[key] = idx
        return idx

    def _add(self, name, pixels_of, settings_of) -> int:
        """Read ``pixels_of``'s pixels (its colour space: ``settings_of``'s)
        into a new texture; its index."""
        w, h = pixels_of.size
        channels = pixels_of.channels
        px = np.empty(w * h * channels, np.float32)
        pixels_of.pixels.foreach_get(px)
        self.reads += 1
        px = px.reshape(h, w, channels)
        if channels == 4:
            rgba = px  # no copy
        else:
            rgba = np.ones((h, w, 4), np.float32)
            rgba[..., :3] = px[..., :3] if channels >= 3 else px[..., :1]
            if channels == 2:
                rgba[..., 3] = px[..., 1]
        space = settings_of.colorspace_settings.name
        # 8-bit sRGB: interpolated encoded, converted after the lookup (as Cycles)
        srgb = space in _SRGB_SPACES and not pixels_of.is_float
        if space in _SRGB_SPACES and pixels_of.is_float:
            rgba[..., :3] = srgb_to_linear(rgba[..., :3])
        elif space not in _LINEAR_SPACES and space not in _SRGB_SPACES:
            self.warnings.append(f"Image '{settings_of.name}': colour space '{space}' is read as linear")
        self.textures.append(ImageTexture(name, rgba, srgb))
        return len(self.textures) - 1

    def tiles(self, image):
        """[[tile number, texture index], ...] of a UDIM image, each tile read
        once (Blender's Python API gives only the first tile's pixels): from
        its packed data, or from its file (the image's path with <UDIM> ->
        1001..., or <UVTILE> -> u1_v1...), loaded as a plain image and read
        in the UDIM image's colour space, with the reasons for the tiles
        that cannot be read (a missing file: left out, so magenta) or None;
        (None, reason) when none can be read."""
        key = ("tiles", image.as_pointer())
        if key in self.index_of:
            return self.index_of[key]
        import os
        import tempfile

        import bpy
        packed = {int(pf.tile_number): pf for pf in getattr(image, "packed_files", ())
                  if pf.packed_file is not None and int(getattr(pf, "view", 0)) == 0}
        path = bpy.path.abspath(image.filepath_raw or image.filepath, library=image.library)
        result = None
        if not packed and "<UDIM>" not in path and "<UVTILE>" not in path:
            result = (None, f"its path '{image.filepath}' has no <UDIM> or <UVTILE> token")
        with tempfile.TemporaryDirectory(prefix="lc-udim-") as tmp:
            table, missing = [], []
            for tile in (image.tiles if result is None else ()):
                n = int(tile.number)
                tu, tv = (n - 1001) % 10, (n - 1001) // 10
                if n in packed:
                    # the packed bytes into a file of the tile's format
                    ext = os.path.splitext(packed[n].filepath or path)[1] or ".png"
                    tile_path = os.path.join(tmp, f"tile{n}{ext}")
                    with open(tile_path, "wb") as f:
                        f.write(packed[n].packed_file.data)
                else:
                    tile_path = path.replace("<UDIM>", str(n)).replace("<UVTILE>", f"u{tu + 1}_v{tv + 1}")
                if not os.path.exists(tile_path):
                    missing.append(f"tile {n}'s file '{tile_path}' is missing")
                    continue
                loaded = bpy.data.images.load(tile_path, check_existing=False)
                try:
                    loaded.colorspace_settings.name = image.colorspace_settings.name
                    if loaded.size[0] * loaded.size[1] == 0:
                        missing.append(f"tile {n}'s file '{tile_path}' has no pixels")
                        continue
                    table.append([n, self._add(f"{image.name}.{n}", loaded, image)])
                finally:
                    bpy.data.images.remove(loaded)
        if result is None:
            # (a tile that cannot be read is Cycles' missing texture, magenta;
            # measured: tile 1011's file removed, Cycles 5.0.1 draws it magenta)
            result = (table, "; ".join(missing) + ": rendered magenta, as Cycles' missing texture"
                      if missing else None) if table else (None, "; ".join(missing) or "it has no tiles")
        self.index_of[key] = result
        return result


def _group_output(tree):
    """A node group's active Group Output node (None if it has none)."""
    outs = [n for n in tree.nodes if n.bl_idname == 'NodeGroupOutput']
    return next((n for n in outs if n.is_active_output), outs[0] if outs else None)


@dataclass
class Source:
    """What feeds an input socket (``_source``): ``node`` and its output
    ``out`` inside the node groups ``path`` (the Group nodes entered,
    outermost first), or node None and ``default`` the socket whose default
    value it takes; ``entry`` the (Group node, output) through which the walk
    first entered a group (else None); ``crossed`` the types of the group
    sockets passed, the consumer's side first (each converts the value, as
    Cycles' proxy nodes)."""
    node: object
    out: object
    path: tuple
    default: object
    entry: tuple | None = None
    crossed: tuple = ()


def _source(socket, path=()) -> Source:
    """What feeds input ``socket`` of a node inside the node groups ``path``,
    as Cycles flattens groups: passing reroutes, muted nodes and node groups
    (a Group node's output continues at its tree's Group Output, a Group
    Input at the Group node's own input). Nothing feeding it: its default
    is the socket itself, or the input of the Group node (or Group Output)
    where the walk stopped."""
    default, entry, crossed = socket, None, []
    for _ in range(256):
        if socket is None or not socket.is_linked:
            break
        link = socket.links[0]
        if not link.is_valid or link.is_muted:
            break
        node, out = link.from_node, link.from_socket
        if node.bl_idname == 'NodeReroute':
            socket = node.inputs[0]
            continue
        if node.mute:
            # a muted node passes its first input of the same type through
            socket = next((i for i in node.inputs if i.type == out.type), None)
            continue
        if node.bl_idname == 'ShaderNodeGroup':
            gout = _group_output(node.node_tree) if node.node_tree is not None else None
            inner = next((i for i in gout.inputs if i.identifier == out.identifier), None) if gout else None
            if inner is None:
                break
            entry = entry or (node, out)
            crossed.append(out.type)
            path, socket, default = path + (node,), inner, inner
            continue
        if node.bl_idname == 'NodeGroupInput' and path:
            outer = next((i for i in path[-1].inputs if i.identifier == out.identifier), None)
            if outer is None:
                break
            crossed.append(out.type)
            path, socket, default = path[:-1], outer, outer
            continue
        return Source(node, out, path, default, entry, tuple(crossed))
    return Source(None, None, path, default, entry, tuple(crossed))


_VALUE_TYPES = {'VALUE', 'INT', 'BOOLEAN'}


@dataclass
class _Typed:
    """A stand-in for a socket of type ``type`` (a value converted at a
    group socket, ProgramBuilder._converted)."""
    type: str
# Glossy / Metallic BSDF distribution -> the lobe with its multiscatter
# weight (True) or single-scattering (False). Cycles 5.0.1 renders Beckmann
# and Ashikhmin-Shirley as their own single-scattering lobes (kernel/svm/
# closure.h: only Multiscatter GGX gets the energy compensation), and so does
# the engine (lightcuts_core/microfacet.py; tools/bench/bench_glossy_distribution.py,
# docs/MATERIALS.md). The benchmark sets these to compare the mappings.
MULTISCATTER = {"MULTI_GGX": True, "GGX": False, "BECKMANN": False, "ASHIKHMIN_SHIRLEY": False}
# The distributions with a lobe of their own (the "distribution" param of
# node_programs.ops_bsdf's bsdf_glossy); the others are GGX lobes.
OWN_LOBE = ("BECKMANN", "ASHIKHMIN_SHIRLEY")


class ProgramBuilder:
    """Builds one material's program; ``problems`` collects the warnings
    (without the material's name)."""

    def __init__(self, textures: TextureTable, material=None):
        self.textures = textures
        self.material = material
        self.bake_sources: list = []  # (node, output socket) not evaluated natively
        self.ignore_baked = False
        self.ops: list = []
        self.n = 0
        self.problems: list[str] = []
        self.attributes: set = set()
        self.texture_ids: set = set()
        self.memo: dict = {}
        self.path: tuple = ()          # the Group nodes the node being built is inside
        self.group_unsupported = 0     # unsupported value nodes met inside node groups
        self.varying: set = set()     # registers that differ per point
        self.deps: dict = {}          # register -> set of op indices it depends on
        self.shared: dict = {}        # (path, node) -> the first register of a multi-output texture's op
        self.pixel_wires: list = []   # (node name, op index) of the Wireframes with Pixel Size

    # -- emitting --------------------------------------------------------------
    def emit(self, kind, args, params=None, n_out=None, varying=False) -> int:
        n_out = n_out or node_programs.OPS[kind].n_out
        out = self.n
        self.n += n_out
        idx = len(self.ops)
        self.ops.append(node_programs.Op(kind, out, list(args), dict(params or {})))
        deps = {idx}
        for a in args:
            if isinstance(a, int):
                deps |= self.deps.get(a, set())
                varying = varying or a in self.varying
        for r in range(out, out + n_out):
            self.deps[r] = deps
            if varying:
                self.varying.add(r)
        return out

    def attribute(self, name, output="vector") -> int:
        self.attributes.add(name)
        return self.emit("attribute", [], {"name": name, "output": output}, varying=True)

    # -- inputs ------------------------------------------------------------------
    def input(self, node, key, want):
        """The argument for input ``key`` (name or index) of ``node`` as a
        ``want`` ('float', 'vector', 'shader'): a register, a constant, or
        None (unconnected shader / missing socket)."""
        sock = node.inputs[key] if isinstance(key, int) else node.inputs.get(key)
        if sock is None:
            return None
        source = _source(sock, self.path)
        src = self._follow(source, f"'{sock.name}' of {node.name}")
        if src is None:
            if want == 'shader':
                return None
            sock = source.default      # (a Group node's input, when one feeds it)
            value = getattr(sock, "default_value", 0.0)
            try:
                vals = [float(x) for x in value][:3]
            except TypeError:
                vals = [float(value)]
            if want == 'float' and len(vals) > 1:
                vals = [float(np.dot(vals, LUMINANCE))] if sock.type == 'RGBA' else [float(np.mean(vals))]
            return vals
        reg, from_sock = src
        if reg is None:
            return self.input_default(sock, want)
        if want == 'shader':
            return reg if from_sock.type == 'SHADER' else None
        if from_sock.type == 'SHADER':
            self.problems.append(f"a shader is linked into '{sock.name}' of {node.name}; ignored")
            return self.input_default(sock, want)
        if want == 'float' and from_sock.type not in _VALUE_TYPES:
            return self.emit("to_float", [reg], {"mode": "color" if from_sock.type == 'RGBA' else "vector"})
        return reg

    def input_default(self, sock, want):
        value = getattr(sock, "default_value", 0.0)
        try:
            vals = [float(x) for x in value][:3]
        except TypeError:
            vals = [float(value)]
        if want == 'float' and len(vals) > 1:
            vals = [float(np.mean(vals))]
        return vals if want != 'shader' else None

    def vector_or(self, node, key, default_attr):
        """A texture's Vector input, or its default coordinates when unlinked
        (image textures: the active UV map; procedural: Generated)."""
        sock = node.inputs.get(key)
        if self.linked(sock) or (sock is not None and
                                 _source(sock, self.path).default.as_pointer() != sock.as_pointer()):
            # (linked, or fed by a Group node's unlinked input: its value)
            vector = self.input(node, key, 'vector')
        else:
            vector = self.attribute(default_attr)
        mapping = _texture_mapping(node)
        if mapping is None or mapping.skip():
            return vector
        # Cycles: the node's own TexMapping before the texture (TextureMapping::compile_begin)
        return self.emit("tex_mapping", [vector], {"matrix": [float(x) for x in mapping.matrix().ravel()],
                                                   "normalize": mapping.type == "NORMAL"})

    def linked(self, sock) -> bool:
        """Whether a node's output feeds ``sock`` (through groups too)."""
        return sock is not None and _source(sock, self.path).node is not None

    def follow(self, sock, feeds=""):
        """(register or None, the output socket feeding ``sock``) of the node
        that feeds input ``sock`` of a node at self.path, or None when
        nothing does. A node group entered from the material's own tree
        whose nodes are not all evaluated natively is, as a whole, a node
        not evaluated natively (named; baked by addon/bake.py)."""
        return self._follow(_source(sock, self.path), feeds)

    def _follow(self, src, feeds=""):
        if src.node is None:
            return None
        if src.entry is None or self.path:
            return self._converted(self.output(src.node, src.out, feeds, src.path), src)
        key = ((), src.entry[0].as_pointer(), src.entry[1].identifier)
        if key in self.memo:
            return self.memo[key], src.entry[1]
        before, problems = self.group_unsupported, len(self.problems)
        reg, out = self._converted(self.output(src.node, src.out, feeds, src.path), src)
        if self.group_unsupported > before and src.entry[1].type != 'SHADER':
            del self.problems[problems:]
            reg = self._unsupported(src.entry[0], feeds, "(a node group with nodes not evaluated natively)",
                                    sock=src.entry[1])
            out = src.entry[1]
        self.memo[key] = reg
        return reg, out

    def _converted(self, reg, src):
        """(register, a socket of the type it arrives as): the value of
        src.out converted at each group socket it passed (colour or vector
        -> float: to_float; float -> colour / vector: repeated by the
        consumers; colour <-> vector: the same three values)."""
        kind, sock = src.out.type, src.out
        for t in reversed(src.crossed):
            if reg is not None and t in _VALUE_TYPES and kind not in _VALUE_TYPES and kind != 'SHADER':
                reg = self.emit("to_float", [reg], {"mode": "color" if kind == 'RGBA' else "vector"})
            kind = t
        if kind != src.out.type:
            sock = _Typed(kind)
        return reg, sock

    # -- outputs -----------------------------------------------------------------
    def output(self, node, sock, feeds="", path=None):
        path = self.path if path is None else path
        key = (tuple(g.as_pointer() for g in path), node.as_pointer(), sock.identifier)
        if key in self.memo:
            return self.memo[key]
        self.memo[key] = None  # cycles in the graph resolve to the default
        outer, self.path = self.path, path
        try:
            reg = self._build(node, sock, feeds)
        finally:
            self.path = outer
        self.memo[key] = reg
        return reg

    def _unsupported(self, node, feeds, what="", sock=None):
        if self.path:
            # (inside a node group: named here; its group is baked as a whole, self.follow)
            if sock is not None:
                self.group_unsupported += 1
            groups = " > ".join(g.name for g in self.path)
            what = f"{what} (in node group {groups})".strip()
            sock = None
        if sock is not None and self.material is not None:
            image = None if self.ignore_baked else _baked_image(self.material, node, sock)
            if image is not None:
                # baked through Cycles (addon/bake.py): looked up on the active UV map
                idx = self.textures.index(image)
                if idx is not None:
                    self.texture_ids.add(idx)
                    return self.emit("tex_image", [self.attribute("uv:")],
                                     {"texture": idx, "interpolation": "Linear", "extension": "EXTEND",
                                      "footprint_attr": "uv:"}, varying=True)
            self.bake_sources.append((node, sock))
            average = None if self.ignore_baked else _averaged_value(self.material, node, sock)
            if average is not None:
                # not bakeable over UVs (an object without a UV map, a material on
                # several objects): the socket's average over its objects (addon/bake_average.py)
                value, why = average
                self.problems.append(f"node '{node.name}' ({node.bl_idname}) is not supported"
                                     + (f" (it feeds {feeds})" if feeds else "")
                                     + f"; not baked ({why}): using its average over the material's objects, "
                                     f"({', '.join(f'{x:.4g}' for x in value)})")
                average = value
                return self.emit("const", [[average[0]] if sock.type == 'VALUE' else average])
        detail = f" {what}" if what else ""
        if sock is None:
            hint = ""
        elif node.bl_idname in NOT_BAKEABLE:
            # addon/bake.py skips these: the hint would send the user to a bake that does nothing
            hint = " (its value depends on the ray or the view: Bake Lightcuts Procedurals cannot bake it)"
        else:
            hint = " (Render > Bake Lightcuts Procedurals bakes it)"
        self.problems.append(f"node '{node.name}' ({node.bl_idname}){detail} is not supported"
                             + (f" (it feeds {feeds})" if feeds else "") + "; using the socket's own value" + hint)
        return None

    def _build(self, node, sock, feeds):
        kind = node.bl_idname
        name = sock.name
        method = getattr(self, "_n_" + kind, None)
        tm = getattr(node, "texture_mapping", None)
        if method is not None and tm is not None and (tm.use_min or tm.use_max or tm.mapping != 'FLAT'):
            # (Cycles' sync, blender/shader.cpp get_tex_mapping, reads neither: as Cycles, ignored)
            what = [w for w, on in (("use_min", tm.use_min), ("use_max", tm.use_max),
                                    (f"mapping {tm.mapping}", tm.mapping != 'FLAT')) if on]
            self.problems.append(f"{', '.join(what)} of the texture mapping ('texture_mapping') of {node.name} "
                                 "is ignored (Cycles 5.0.1 does not read it either)")
        if method is None:
            if sock.type == 'SHADER':
                self.problems.append(f"shader node '{node.name}' ({kind}) is not supported; using grey "
                                     "diffuse in its place")
                return self.emit("bsdf_diffuse", [[0.8, 0.8, 0.8], None])
            return self._unsupported(node, feeds, sock=sock)
        return method(node, sock, name, feeds)

    # shaders ------------------------------------------------------------------
    def _n_ShaderNodeBsdfPrincipled(self, node, sock, name, feeds):
        f, v = 'float', 'vector'
        # (each changes Cycles' image when linked or above 0; Anisotropic: the
        # GGX lobes stay isotropic; Diffuse Roughness: the base stays Lambert,
        # where Cycles turns it Oren-Nayar)
        for key in ("Coat Weight", "Sheen Weight", "Subsurface Weight", "Thin Film Thickness", "Anisotropic",
                    "Diffuse Roughness"):
            s = node.inputs.get(key)
            if s is not None and (s.is_linked or s.default_value > 0):
                self.problems.append(f"'{key}' of {node.name} is not supported (ignored)")
        self._normal_warning(node)
        return self.emit("principled", [
            self.input(node, "Base Color", v), self.input(node, "Metallic", f), self.input(node, "Roughness", f),
            self.input(node, "IOR", f), self.input(node, "Alpha", f), self._normal_in(node),
            self.input(node, "Specular IOR Level", f), self.input(node, "Specular Tint", v),
            self.input(node, "Transmission Weight", f), self.input(node, "Emission Color", v),
            self.input(node, "Emission Strength", f)],
            # the node's distribution: Multiscatter GGX (default) or GGX (no multiscatter weight)
            {"multiscatter": getattr(node, "distribution", "MULTI_GGX") != "GGX"})

    def _normal_in(self, node):
        s = node.inputs.get("Normal")
        if not self.linked(s):
            return None
        return self.input(node, "Normal", 'vector')

    def _normal_warning(self, node):
        pass

    def _n_ShaderNodeBsdfDiffuse(self, node, sock, name, feeds):
        return self.emit("bsdf_diffuse", [self.input(node, "Color", 'vector'), self._normal_in(node)])

    def _n_ShaderNodeBsdfAnisotropic(self, node, sock, name, feeds):
        aniso = node.inputs.get("Anisotropy")
        if aniso is not None and (aniso.is_linked or abs(aniso.default_value) > 1e-4):
            self.problems.append(f"'Anisotropy' of {node.name} is not supported (isotropic)")
        return self.emit("bsdf_glossy", [self.input(node, "Color", 'vector'), self.input(node, "Roughness", 'float'),
                                         self._normal_in(node)], self._distribution(node))

    _n_ShaderNodeBsdfGlossy = _n_ShaderNodeBsdfAnisotropic

    def _distribution(self, node, metallic=False, **params):
        """The lobe's params: Blender's Multiscatter GGX (the default) or
        single-scattering GGX, Beckmann or Ashikhmin-Shirley (their own
        single-scattering lobes, as Cycles 5.0.1: svm/closure.h); the
        multiscatter weight as MULTISCATTER says. The Metallic BSDF (metallic)
        has Beckmann or GGX lobes (Cycles: any other distribution is GGX).
        Another distribution renders as Multiscatter GGX, named."""
        dist = getattr(node, "distribution", "MULTI_GGX")
        multi = MULTISCATTER.get(dist, True)
        known = ("MULTI_GGX", "GGX", *OWN_LOBE)
        if dist not in known:
            self.problems.append(f"distribution '{dist}' of {node.name} is not supported (rendered as "
                                 f"{'Multiscatter GGX' if multi else 'single-scattering GGX'} of its roughness)")
        own = dist == "BECKMANN" if metallic else dist in OWN_LOBE
        return {"multiscatter": multi, **({"distribution": dist} if own else {}), **params}

    def _n_ShaderNodeBsdfMetallic(self, node, sock, name, feeds):
        fresnel = getattr(node, "fresnel_type", "F82")
        if fresnel != "F82":
            self.problems.append(f"Fresnel '{fresnel}' of {node.name} is not supported (rendered as F82 of its "
                                 "Base Color and Edge Tint)")
        return self.emit("bsdf_glossy", [self.input(node, "Base Color", 'vector'),
                                         self.input(node, "Roughness", 'float'), self._normal_in(node),
                                         self.input(node, "Edge Tint", 'vector')],
                         self._distribution(node, metallic=True, schlick=True))

    def _n_ShaderNodeEmission(self, node, sock, name, feeds):
        return self.emit("emission", [self.input(node, "Color", 'vector'), self.input(node, "Strength", 'float')])

    def _n_ShaderNodeBsdfTransparent(self, node, sock, name, feeds):
        return self.emit("transparent", [self.input(node, "Color", 'vector')])

    def _dielectric(self, node, reflect):
        # rough glass (lightcuts_core/dielectric.py): Multiscatter GGX, GGX
        # or Beckmann as the node's distribution (Cycles 5.0.1 svm/closure.h:
        # bsdf_microfacet_beckmann_glass_setup / _refraction_setup, no energy
        # preservation but for Multiscatter GGX); another renders as GGX, named
        from lightcuts_core.surface import MIRROR_ROUGHNESS
        r = node.inputs.get("Roughness")
        rough = r is not None and (r.is_linked or r.default_value > MIRROR_ROUGHNESS)
        dist = getattr(node, "distribution", "MULTI_GGX")
        if rough and dist not in ("MULTI_GGX", "GGX", "BECKMANN"):
            self.problems.append(f"distribution '{dist}' of {node.name} is not supported (rendered as "
                                 "single-scattering GGX of its roughness)")
        params = {"reflect": reflect, "multiscatter": dist == "MULTI_GGX"}
        if dist == "BECKMANN":
            params["distribution"] = "BECKMANN"
        return self.emit("dielectric", [self.input(node, "Color", 'vector'), self.input(node, "IOR", 'float'),
                                        self._normal_in(node), self.input(node, "Roughness", 'float')],
                         params, varying=rough)

    def _n_ShaderNodeBsdfGlass(self, node, sock, name, feeds):
        return self._dielectric(node, True)

    def _n_ShaderNodeBsdfRefraction(self, node, sock, name, feeds):
        return self._dielectric(node, False)

    def _n_ShaderNodeMixShader(self, node, sock, name, feeds):
        return self.emit("mix_shader", [self.input(node, "Fac", 'float'), self.input(node, 1, 'shader'),
                                        self.input(node, 2, 'shader')])

    def _n_ShaderNodeAddShader(self, node, sock, name, feeds):
        return self.emit("add_shader", [self.input(node, 0, 'shader'), self.input(node, 1, 'shader')])

    # inputs -------------------------------------------------------------------
    def _n_ShaderNodeValue(self, node, sock, name, feeds):
        return self.emit("const", [[float(node.outputs[0].default_value)]])

    def _n_ShaderNodeRGB(self, node, sock, name, feeds):
        return self.emit("const", [[float(x) for x in node.outputs[0].default_value[:3]]])

    def _n_ShaderNodeTexCoord(self, node, sock, name, feeds):
        if node.object is not None and name == "Object":
            # Cycles TextureCoordinateNode: the point in the other object's space,
            # transform_inverse(its matrix_world) P
            inv = np.linalg.inv(np.array(node.object.matrix_world, np.float64))
            return self.emit("tex_coord", [], {"which": "object_of", "matrix": inv[:3, :4].tolist()}, varying=True)
        if name in ("Camera", "Reflection"):
            return self.emit("tex_coord", [], {"which": name.lower()}, varying=True)
        if name == "Window":
            # Cycles camera_world_to_ndc: the scene camera's projection
            # (lightcuts_core.camera.world_to_window); a panorama's is not
            import bpy
            cam = getattr(bpy.context.scene, "camera", None)
            if cam is not None and getattr(cam.data, "type", "PERSP") == 'PANO':
                return self._unsupported(node, feeds, "output 'Window' (with a panoramic camera)")
            return self.emit("tex_coord", [], {"which": "window"}, varying=True)
        attr = {"UV": "uv:", "Generated": "generated", "Object": "object"}.get(name)
        if attr is not None:
            return self.attribute(attr)
        if name == "Normal":
            # Cycles: the shading normal in object space (the corners' object-space
            # normals interpolated, normalised: the inverse transpose is linear),
            # from sd->N: negated on a backfacing hit
            reg = self.attribute("object_normal")
            reg = self.emit("vector_math", [reg, None, None, None], {"operation": "NORMALIZE"})
            return self.emit("geometry", [reg], {"which": "object_normal"}, varying=True)
        return self._unsupported(node, feeds, f"output '{name}'")

    def _n_ShaderNodeUVMap(self, node, sock, name, feeds):
        if node.from_instancer:
            return self._unsupported(node, feeds, "'From Instancer'")
        return self.attribute("uv:" + node.uv_map)

    def _n_ShaderNodeVertexColor(self, node, sock, name, feeds):
        return self.attribute("color:" + node.layer_name, "alpha" if name == "Alpha" else "vector")

    def _n_ShaderNodeAttribute(self, node, sock, name, feeds):
        if node.attribute_type != 'GEOMETRY':
            return self._unsupported(node, feeds, f"of type {node.attribute_type}")
        if name == "Alpha":
            return self.attribute("attr:" + node.attribute_name, "alpha")
        reg = self.attribute("attr:" + node.attribute_name)
        if name == "Fac":
            return self.emit("to_float", [reg], {"mode": "color"})
        return reg

    def _n_ShaderNodeNewGeometry(self, node, sock, name, feeds):
        which = {"Position": "position", "Normal": "normal", "True Normal": "geo_normal",
                 "Incoming": "incoming"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        return self.emit("geometry", [], {"which": which}, varying=True)

    # textures -----------------------------------------------------------------
    def _interpolation(self, node):
        """An image node's interpolation as rendered: Linear or Closest;
        Cubic and Smart named and rendered as Linear."""
        interp = node.interpolation
        if interp not in ("Linear", "Closest"):
            self.problems.append(f"interpolation '{interp}' of {node.name} is rendered as Linear")
            return "Linear"
        return interp

    def _missing_texture(self, node, image, name):
        """Output ``name`` (Color or Alpha) of an image texture node whose
        image has no pixels (a missing, truncated, empty or unreadable file):
        Cycles' missing texture, node_programs.ops_texture_image.TEX_IMAGE_MISSING (magenta,
        alpha 1), as Cycles' image manager substitutes "a 1x1 pixels pink
        image" for an image that fails to load (scene/image.cpp), named in a
        warning with the node and the image's file."""
        problem = (f"{node.name}: image '{image.name}' has no pixels (missing or unreadable file "
                   f"'{image.filepath}'); rendered magenta, as Cycles' missing texture")
        if problem not in self.problems:  # (once for its Color and Alpha outputs)
            self.problems.append(problem)
        r, g, b, a = node_programs.ops_texture_image.TEX_IMAGE_MISSING
        return self.emit("const", [[r, g, b]]) if name == "Color" else self.emit("const", [[a]])

    def _n_ShaderNodeTexImage(self, node, sock, name, feeds):
        image = node.image
        if image is None:
            # Cycles: a texture without an image is magenta... but black in 5.0's SVM
            # (image_texture with no slot returns (0,0,0,1)); use black.
            self.problems.append(f"Image Texture '{node.name}' has no image; rendered black")
            return self.emit("const", [[0.0, 0.0, 0.0]]) if name == "Color" else self.emit("const", [[1.0]])
        tiles = None
        if image.source == 'TILED':
            tiles, why = self.textures.tiles(image)
            if tiles is None:
                self.problems.append(f"UDIM image '{image.name}' of {node.name}: only the first tile is "
                                     f"rendered ({why})")
            elif why:
                self.problems.append(f"UDIM image '{image.name}' of {node.name}: {why}")
        if node.projection != 'FLAT':
            self.problems.append(f"projection {node.projection} of {node.name} is not supported (flat)")
        idx = self.textures.index(image)
        if idx is None:
            return self._missing_texture(node, image, name)
        interp = self._interpolation(node)
        vec = self.vector_or(node, "Vector", "uv:")
        self.texture_ids.add(idx)
        fp_attr = self._coordinate_source(node.inputs.get("Vector"))
        params = {"texture": idx, "interpolation": interp, "extension": node.extension, "footprint_attr": fp_attr}
        if tiles:
            params["tiles"] = tiles
            self.texture_ids.update(t for _, t in tiles)
        reg = self.emit("tex_image", [vec], params, varying=True)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexEnvironment(self, node, sock, name, feeds):
        # Cycles svm_node_tex_environment (lightcuts_core.environment_texture):
        # the Vector a direction (unlinked: the hit's world position,
        # SocketType::LINK_POSITION), then the node's own TexMapping
        image = node.image
        if image is None:
            self.problems.append(f"Environment Texture '{node.name}' has no image; rendered black")
            return self.emit("const", [[0.0, 0.0, 0.0]]) if name == "Color" else self.emit("const", [[1.0]])
        idx = self.textures.index(image)
        if idx is None:
            return self._missing_texture(node, image, name)
        interp = self._interpolation(node)
        self.texture_ids.add(idx)
        reg = self._once(node, lambda: self.emit(
            "tex_environment", [self._vector_or_position(node)],
            {"texture": idx, "projection": node.projection, "interpolation": interp}, varying=True))
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexSky(self, node, sock, name, feeds):
        # Cycles svm_node_tex_sky: Preetham evaluated (lightcuts_core.sky, its
        # constants as SkyTextureNode::compile); Hosek / Wilkie and the
        # Nishita skies need Cycles' precomputed tables: baked (addon/bake.py)
        if node.sky_type != 'PREETHAM':
            return self._unsupported(node, feeds, f"of type {node.sky_type}", sock=sock)
        from lightcuts_core.sky import preetham_sky
        sky = preetham_sky(tuple(node.sun_direction), float(node.turbidity))
        return self.emit("tex_sky_preetham", [self.vector_or(node, "Vector", "generated")],
                         {"theta": sky.theta, "phi": sky.phi, "zenith": [float(x) for x in sky.zenith],
                          "perez": [[float(x) for x in row] for row in sky.perez]}, varying=True)

    def _n_ShaderNodeTexIES(self, node, sock, name, feeds):
        # Cycles svm_node_ies (lightcuts_core.ies, the lights' profiles: one
        # home): the profile of the node's text block or file, of the Vector's
        # direction (unlinked: the incoming direction, sd->wi), times Strength
        from lightcuts_core.ies import IESError, load_ies, parse_ies
        try:
            if node.mode == "INTERNAL":
                if node.ies is None:
                    raise IESError("no text block chosen")
                profile = parse_ies(node.ies.as_string())
            else:
                import bpy
                profile = load_ies(bpy.path.abspath(node.filepath))
        except IESError as exc:
            return self._unsupported(node, feeds, f"(its profile cannot be read: {exc})", sock=sock)
        vector = self._vector_or_position(node, "incoming")
        return self.emit("tex_ies", [vector, self.input(node, "Strength", 'float')],
                         {"h_angles": profile.h_angles.tolist(), "v_angles": profile.v_angles.tolist(),
                          "intensity": profile.intensity.tolist()}, varying=True)

    def _vector_or_position(self, node, which="position"):
        """A texture's Vector input whose default is the hit's position
        (Cycles' LINK_POSITION; which "incoming": the direction towards the
        viewer, LINK_TEXTURE_INCOMING), then the node's own TexMapping."""
        sock = node.inputs.get("Vector")
        if self.linked(sock) or (sock is not None and
                                 _source(sock, self.path).default.as_pointer() != sock.as_pointer()):
            vector = self.input(node, "Vector", 'vector')
        else:
            vector = self.emit("geometry", [], {"which": which}, varying=True)
        mapping = _texture_mapping(node)
        if mapping is None or mapping.skip():
            return vector
        return self.emit("tex_mapping", [vector], {"matrix": [float(x) for x in mapping.matrix().ravel()],
                                                   "normalize": mapping.type == "NORMAL"})

    def _coordinate_source(self, sock):
        """The attribute name a texture's coordinates derive from (for the mip
        level's scale), following Mapping / reroutes; 'uv:' when unlinked."""
        cur, path = sock, self.path
        for _ in range(16):
            if cur is None:
                return None
            src = _source(cur, path)
            node, out, path = src.node, src.out, src.path
            if node is None:
                return "uv:"
            if node.bl_idname == 'ShaderNodeUVMap':
                return "uv:" + node.uv_map
            if node.bl_idname == 'ShaderNodeTexCoord':
                return {"UV": "uv:", "Generated": "generated", "Object": "object"}.get(out.name)
            if node.bl_idname == 'ShaderNodeMapping':
                cur = node.inputs.get("Vector")
                continue
            return None
        return None

    def _n_ShaderNodeTexChecker(self, node, sock, name, feeds):
        reg = self.emit("tex_checker", [self.vector_or(node, "Vector", "generated"),
                                        self.input(node, "Color1", 'vector'), self.input(node, "Color2", 'vector'),
                                        self.input(node, "Scale", 'float')], varying=True)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexGradient(self, node, sock, name, feeds):
        reg = self.emit("tex_gradient", [self.vector_or(node, "Vector", "generated")],
                        {"type": node.gradient_type}, varying=True)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexNoise(self, node, sock, name, feeds):
        # Cycles svm_node_tex_noise (lightcuts_core.noise): the Vector
        # (Generated when unlinked) and W times Scale, the fractal of
        # noise_type over Detail octaves; the Color output's two extra
        # fractals only when it is linked
        def build():
            dims = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}[node.noise_dimensions]
            vector = self.vector_or(node, "Vector", "generated") if dims > 1 else [0.0, 0.0, 0.0]
            args = [vector] + [self._enabled_input(node, key, default) for key, default in (
                ("W", 0.0), ("Scale", 5.0), ("Detail", 2.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
                ("Offset", 0.0), ("Gain", 1.0), ("Distortion", 0.0))]
            colour = node.outputs.get("Color")
            reg = self.emit("tex_noise", args, {"dimensions": dims, "type": node.noise_type,
                                                "normalize": bool(node.normalize),
                                                "color": bool(colour is not None and colour.is_linked)})
            return reg

        reg = self._once(node, build)
        return reg + 1 if name == "Color" else reg

    def _n_ShaderNodeTexVoronoi(self, node, sock, name, feeds):
        # Cycles svm_node_tex_voronoi (lightcuts_core.voronoi): the Vector
        # (Generated when unlinked) and W times Scale; feature, metric,
        # fractal Detail and Normalize as the node has them
        def build():
            dims = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}[node.voronoi_dimensions]
            vector = self.vector_or(node, "Vector", "generated") if dims > 1 else [0.0, 0.0, 0.0]
            args = [vector] + [self._enabled_input(node, key, default) for key, default in (
                ("W", 0.0), ("Scale", 5.0), ("Detail", 0.0), ("Roughness", 0.5), ("Lacunarity", 2.0),
                ("Smoothness", 1.0), ("Exponent", 0.5), ("Randomness", 1.0))]
            reg = self.emit("tex_voronoi", args, {"dimensions": dims, "feature": node.feature, "metric": node.distance,
                                                  "normalize": bool(node.normalize)})
            return reg

        reg = self._once(node, build)
        return reg + {"Distance": 0, "Color": 1, "Position": 2, "W": 3, "Radius": 4}[name]

    def _n_ShaderNodeTexWave(self, node, sock, name, feeds):
        # Cycles svm_node_tex_wave (lightcuts_core.wave): the Vector (Generated
        # when unlinked) times Scale; Color is the Fac in all three channels
        def build():
            args = [self.vector_or(node, "Vector", "generated")] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Distortion", 0.0), ("Detail", 2.0), ("Detail Scale", 1.0),
                    ("Detail Roughness", 0.5), ("Phase Offset", 0.0))]
            reg = self.emit("tex_wave", args, {"wave_type": node.wave_type, "bands_direction": node.bands_direction,
                                               "rings_direction": node.rings_direction, "profile": node.wave_profile})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexMagic(self, node, sock, name, feeds):
        # Cycles svm_node_tex_magic (lightcuts_core.magic): the Vector
        # (Generated when unlinked), Scale inside the sines, Depth rounds
        def build():
            reg = self.emit("tex_magic", [self.vector_or(node, "Vector", "generated"),
                                          self._enabled_input(node, "Scale", 5.0),
                                          self._enabled_input(node, "Distortion", 1.0)],
                            {"depth": int(node.turbulence_depth)})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexBrick(self, node, sock, name, feeds):
        # Cycles svm_node_tex_brick (lightcuts_core.brick): the Vector
        # (Generated when unlinked) times Scale; Offset / Squash and their
        # frequencies are the node's settings
        def build():
            v = 'vector'
            args = [self.vector_or(node, "Vector", "generated"), self.input(node, "Color1", v),
                    self.input(node, "Color2", v), self.input(node, "Mortar", v)] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Mortar Size", 0.02), ("Mortar Smooth", 0.1), ("Bias", 0.0),
                    ("Brick Width", 0.5), ("Row Height", 0.25))]
            reg = self.emit("tex_brick", args, {"offset": float(node.offset),
                                                "offset_frequency": int(node.offset_frequency),
                                                "squash": float(node.squash),
                                                "squash_frequency": int(node.squash_frequency)})
            return reg

        reg = self._once(node, build)
        return reg if name == "Color" else reg + 1

    def _n_ShaderNodeTexGabor(self, node, sock, name, feeds):
        # Cycles svm_node_tex_gabor (lightcuts_core.gabor): the Vector
        # (Generated when unlinked) times Scale, 2D (its x, y) or 3D; the two
        # Orientation sockets share a name (by identifier here)
        def build():
            ids = [s.identifier for s in node.inputs]
            dims = {"2D": 2, "3D": 3}[node.gabor_type]
            args = [self.vector_or(node, "Vector", "generated")] + [
                self._enabled_input(node, key, default) for key, default in (
                    ("Scale", 5.0), ("Frequency", 2.0), ("Anisotropy", 1.0))]
            o2 = self.input(node, ids.index("Orientation 2D"), 'float') if dims == 2 else None
            o3 = self.input(node, ids.index("Orientation 3D"), 'vector') if dims == 3 else None
            args += [[math.pi / 4] if o2 is None else o2, [0.0, 0.0, 1.0] if o3 is None else o3]
            return self.emit("tex_gabor", args, {"dimensions": dims})

        reg = self._once(node, build)
        return reg + {"Value": 0, "Phase": 1, "Intensity": 2}[name]

    def _n_ShaderNodeWireframe(self, node, sock, name, feeds):
        # Cycles svm_node_wireframe: the edges of the hit's triangle (Blender's
        # tessellation, as Cycles'); Size in world units or, with Pixel Size,
        # in pixels: the camera path's ray differential at the hit
        # (lightcuts_core/ray_differentials.py; where no camera ray reaches
        # the surface: named by build_program, _pixel_size_problems)
        reg = self.emit("wireframe", [self._enabled_input(node, "Size", 0.01)],
                        {"pixel_size": True} if node.use_pixel_size else {}, varying=True)
        if node.use_pixel_size:
            self.pixel_wires.append((node.name, len(self.ops) - 1))
        return reg

    def _once(self, node, build) -> int:
        """The first output register of node's op, emitted by build() once
        per node and group path (its outputs are read from one evaluation)."""
        key = (tuple(g.as_pointer() for g in self.path), node.as_pointer())
        if key not in self.shared:
            self.shared[key] = build()
        return self.shared[key]

    def _enabled_input(self, node, key, default):
        """A float input's argument, or [default] where the node's settings
        disable the socket (Blender 5.0 finds no disabled socket by name;
        Cycles does not read it)."""
        value = self.input(node, key, 'float')
        return [float(default)] if value is None else value

    def _n_ShaderNodeTexWhiteNoise(self, node, sock, name, feeds):
        # Cycles svm_node_tex_white_noise: Cycles' hashes of the Vector (its
        # value when unlinked, as Cycles' WhiteNoiseTextureNode) and W
        dims = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}[node.noise_dimensions]
        reg = self.emit("tex_white_noise", [self.input(node, "Vector", 'vector'), self.input(node, "W", 'float')],
                        {"dimensions": dims})
        return reg if name == "Color" else reg + 1

    # converters ---------------------------------------------------------------
    def _n_ShaderNodeBlackbody(self, node, sock, name, feeds):
        # Cycles svm_node_blackbody (lightcuts_core.blackbody, Cycles' fit)
        return self.emit("blackbody", [self.input(node, "Temperature", 'float')])

    def _n_ShaderNodeMapping(self, node, sock, name, feeds):
        kind = node.vector_type
        args = [self.input(node, "Vector", 'vector')]
        for key in ("Location", "Rotation", "Scale"):
            s = node.inputs.get(key)
            args.append(self.input(node, key, 'vector') if s is not None and s.enabled else None)
        return self.emit("mapping", args, {"type": kind})

    def _n_ShaderNodeMath(self, node, sock, name, feeds):
        op = node.operation
        if op not in node_programs.ops_math.MATH_OPERATIONS:
            return self._unsupported(node, feeds, f"operation {op}")
        args = [self.input(node, i, 'float') for i in range(3)]
        return self.emit("math", args, {"operation": op, "clamp": bool(node.use_clamp)})

    def _n_ShaderNodeVectorMath(self, node, sock, name, feeds):
        op = node.operation
        if op not in node_programs.ops_math.VECTOR_MATH_OPERATIONS:
            return self._unsupported(node, feeds, f"operation {op}")
        args = [self.input(node, 0, 'vector'), self.input(node, 1, 'vector'), self.input(node, 2, 'vector'),
                self.input(node, "Scale", 'float')]
        reg = self.emit("vector_math", args, {"operation": op})
        return reg if name == "Vector" else reg + 1

    def _n_ShaderNodeMix(self, node, sock, name, feeds):
        dt = node.data_type
        if dt not in ("FLOAT", "VECTOR", "RGBA"):
            return self._unsupported(node, feeds, f"data type {dt}")
        if dt == "RGBA" and node.blend_type not in node_programs.ops_color.BLEND_MODES:
            return self._unsupported(node, feeds, f"blend mode {node.blend_type}")
        want = 'float' if dt == "FLOAT" else 'vector'
        inputs = [s for s in node.inputs if s.enabled]
        # enabled sockets: Factor, A, B of the data type
        fac = inputs[0]
        a, b = inputs[1], inputs[2]
        idx = {s.identifier: i for i, s in enumerate(node.inputs)}
        uniform = node.factor_mode == 'UNIFORM' if dt == "VECTOR" else True
        return self.emit("mix", [self.input(node, idx[fac.identifier], 'float' if uniform else 'vector'),
                                 self.input(node, idx[a.identifier], want), self.input(node, idx[b.identifier], want)],
                         {"data_type": dt, "blend": node.blend_type, "clamp_factor": bool(node.clamp_factor),
                          "clamp_result": bool(node.clamp_result), "uniform": uniform})

    def _n_ShaderNodeMixRGB(self, node, sock, name, feeds):
        if node.blend_type not in node_programs.ops_color.BLEND_MODES:
            return self._unsupported(node, feeds, f"blend mode {node.blend_type}")
        return self.emit("mix", [self.input(node, "Fac", 'float'), self.input(node, 1, 'vector'),
                                 self.input(node, 2, 'vector')],
                         {"data_type": "RGBA", "blend": node.blend_type, "clamp_factor": True,
                          "clamp_result": bool(node.use_clamp)})

    def _n_ShaderNodeValToRGB(self, node, sock, name, feeds):
        ramp = node.color_ramp
        if ramp.color_mode != 'RGB':
            self.problems.append(f"Color Ramp '{node.name}': colour mode {ramp.color_mode} is sampled as is")
        xs = np.linspace(0.0, 1.0, LUT_SIZE)
        table = [list(ramp.evaluate(float(x))) for x in xs]
        reg = self.emit("table", [self.input(node, "Fac", 'float')],
                        {"table": table, "mode": "ramp", "interpolate": ramp.interpolation != 'CONSTANT'})
        if name == "Alpha":
            return self.emit("channel", [reg], {"index": 3})
        return reg  # (P,4): read as a colour, its first three columns

    def _n_ShaderNodeRGBCurve(self, node, sock, name, feeds):
        mapping = node.mapping
        mapping.initialize()
        curves = mapping.curves
        # Cycles (blender/util.h curvemapping_color_to_array, curvemapping_minmax):
        # the table spans [min_x, max_x], the first and last points' x over the
        # R, G, B and C curves, in RAMP_TABLE_SIZE + 1 entries, and bakes C into
        # each channel: out_c = curve_c(curve_C(x)); past either end it
        # extrapolates the end segments when the mapping's Extend is
        # Extrapolated (Blender's default), else holds the end values
        lo = min(float(c.points[0].location[0]) for c in curves[:4])
        hi = max(float(c.points[-1].location[0]) for c in curves[:4])
        xs = lo + (hi - lo) * np.arange(LUT_SIZE + 1) / LUT_SIZE
        table = [[mapping.evaluate(curves[c], mapping.evaluate(curves[3], float(x))) for c in range(3)]
                 for x in xs]
        return self.emit("table", [self.input(node, "Fac", 'float'), self.input(node, "Color", 'vector')],
                         {"table": table, "mode": "curves", "interpolate": True, "range": [lo, hi],
                          "extrapolate": mapping.extend == 'EXTRAPOLATED'})

    def _curve_table(self, node, n_curves, fac_key, value_key, want):
        """Float Curve (one curve) or Vector Curves (X, Y, Z): as RGB Curves
        (Cycles: curvemapping_float_to_array / curvemapping_color_to_array
        without a combined curve over the end points' x range, svm_node_curve /
        svm_node_vector_curves: out = (1 - fac) in + fac curve(in), the end
        segments extrapolated when Extend is Extrapolated)."""
        mapping = node.mapping
        mapping.initialize()
        curves = mapping.curves
        lo = min(float(c.points[0].location[0]) for c in curves[:n_curves])
        hi = max(float(c.points[-1].location[0]) for c in curves[:n_curves])
        xs = lo + (hi - lo) * np.arange(LUT_SIZE + 1) / LUT_SIZE
        table = [[mapping.evaluate(curves[min(c, n_curves - 1)], float(x)) for c in range(3)] for x in xs]
        return self.emit("table", [self.input(node, fac_key, 'float'), self.input(node, value_key, want)],
                         {"table": table, "mode": "curves", "interpolate": True, "range": [lo, hi],
                          "extrapolate": mapping.extend == 'EXTRAPOLATED'})

    def _n_ShaderNodeFloatCurve(self, node, sock, name, feeds):
        return self.emit("channel", [self._curve_table(node, 1, "Factor", "Value", 'float')], {"index": 0})

    def _n_ShaderNodeVectorCurve(self, node, sock, name, feeds):
        return self._curve_table(node, 3, "Fac", "Vector", 'vector')

    def _n_ShaderNodeSeparateXYZ(self, node, sock, name, feeds):
        reg = self.emit("separate", [self.input(node, 0, 'vector')])
        return reg + {"X": 0, "Y": 1, "Z": 2}[name]

    def _n_ShaderNodeCombineXYZ(self, node, sock, name, feeds):
        return self.emit("combine", [self.input(node, i, 'float') for i in range(3)])

    def _n_ShaderNodeSeparateColor(self, node, sock, name, feeds):
        colour = self.input(node, 0, 'vector')
        if node.mode != 'RGB':       # (HSV, HSL: Cycles' rgb_to_hsv / rgb_to_hsl)
            colour = self.emit("color_mode", [colour], {"mode": node.mode, "to_rgb": False})
        reg = self.emit("separate", [colour])
        index = {s.identifier: i for i, s in enumerate(node.outputs)}[sock.identifier]
        return reg + index

    def _n_ShaderNodeCombineColor(self, node, sock, name, feeds):
        reg = self.emit("combine", [self.input(node, i, 'float') for i in range(3)])
        if node.mode != 'RGB':       # (HSV, HSL: Cycles' hsv_to_rgb / hsl_to_rgb)
            reg = self.emit("color_mode", [reg], {"mode": node.mode, "to_rgb": True})
        return reg

    def _n_ShaderNodeRGBToBW(self, node, sock, name, feeds):
        # Cycles NODE_CONVERT_CF: the colour's luminance (linear_rgb_to_gray)
        return self.emit("to_float", [self.input(node, "Color", 'vector')], {"mode": "color"})

    def _n_ShaderNodeInvert(self, node, sock, name, feeds):
        return self.emit("invert", [self.input(node, "Fac", 'float'), self.input(node, "Color", 'vector')])

    def _n_ShaderNodeHueSaturation(self, node, sock, name, feeds):
        return self.emit("hue_sat", [self.input(node, k, 'float') for k in ("Hue", "Saturation", "Value", "Fac")]
                         + [self.input(node, "Color", 'vector')])

    def _n_ShaderNodeBrightContrast(self, node, sock, name, feeds):
        return self.emit("bright_contrast", [self.input(node, "Color", 'vector'), self.input(node, "Bright", 'float'),
                                             self.input(node, "Contrast", 'float')])

    def _n_ShaderNodeGamma(self, node, sock, name, feeds):
        return self.emit("gamma", [self.input(node, "Color", 'vector'), self.input(node, "Gamma", 'float')])

    def _n_ShaderNodeClamp(self, node, sock, name, feeds):
        # Cycles svm_node_clamp: Min Max, or Range (min and max swapped when min > max)
        return self.emit("clamp", [self.input(node, k, 'float') for k in ("Value", "Min", "Max")],
                         {"type": node.clamp_type})

    def _n_ShaderNodeMapRange(self, node, sock, name, feeds):
        # Cycles svm_node_map_range (float) / svm_node_vector_map_range (vector),
        # every interpolation type; the float Clamp confines the result to
        # [To Min, To Max] (MapRangeNode::expand: a Clamp of type Range)
        vector = node.data_type == 'FLOAT_VECTOR'
        keys = (("Vector", "From_Min_FLOAT3", "From_Max_FLOAT3", "To_Min_FLOAT3", "To_Max_FLOAT3", "Steps_FLOAT3")
                if vector else ("Value", "From Min", "From Max", "To Min", "To Max", "Steps"))
        want = 'vector' if vector else 'float'
        index = {s.identifier: i for i, s in enumerate(node.inputs)}
        return self.emit("map_range", [self.input(node, index[k], want) for k in keys],
                         {"data_type": node.data_type, "interpolation": node.interpolation_type,
                          "clamp": bool(node.clamp)})

    def _n_ShaderNodeVectorRotate(self, node, sock, name, feeds):
        # Cycles svm_node_vector_rotate: about Center, by an axis and angle or Euler XYZ
        args = [self.input(node, k, 'vector') for k in ("Vector", "Center", "Axis")]
        args += [self.input(node, "Angle", 'float'), self.input(node, "Rotation", 'vector')]
        return self.emit("vector_rotate", args, {"type": node.rotation_type, "invert": bool(node.invert)})

    def _n_ShaderNodeVectorTransform(self, node, sock, name, feeds):
        # Cycles svm_node_vector_transform: Point, Vector, Normal between world,
        # object (the instance's transform, the attribute OBJECT_MATRIX) and
        # camera space (Cycles' camera axes: node_programs.Context.camera_to_world)
        src, dst = node.convert_from, node.convert_to
        if 'OBJECT' in (src, dst) and src != dst:
            self.attributes.add(node_programs.attributes.OBJECT_MATRIX)
        return self.emit("vector_transform", [self.input(node, "Vector", 'vector')],
                         {"type": node.vector_type, "convert_from": src, "convert_to": dst},
                         varying=src != dst)

    def _n_ShaderNodeObjectInfo(self, node, sock, name, feeds):
        # Cycles svm_node_object_info: per instance (the attributes OBJECT_MATRIX,
        # OBJECT_INFO); Material Index the material's pass index
        if name == "Material Index":
            return self.emit("const", [[float(getattr(self.material, "pass_index", 0)) if self.material else 0.0]])
        which = {"Location": "location", "Color": "color", "Alpha": "alpha", "Object Index": "index",
                 "Random": "random"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        self.attributes.add(node_programs.attributes.OBJECT_MATRIX if which == "location" else node_programs.attributes.OBJECT_INFO)
        return self.emit("object_info", [], {"output": which}, varying=True)

    def _n_ShaderNodeWavelength(self, node, sock, name, feeds):
        # Cycles svm_node_wavelength (lightcuts_core/wavelength.py)
        return self.emit("wavelength", [self.input(node, "Wavelength", 'float')])

    def _n_ShaderNodeLightPath(self, node, sock, name, feeds):
        # Cycles svm_node_light_path of the ray's path state (lightcuts_core/
        # path_state.py: camera and specular hits, shadow rays, mesh lights'
        # emission, VPLs); what is not Cycles' somewhere is named here
        if name not in node_programs.ops_input.LIGHT_PATH_OUTPUTS:
            return self._unsupported(node, feeds, f"output '{name}'")
        where = f"Light Path '{node.name}' output '{name}'"
        if name == "Ray Length":
            self._ray_length_warning(where)
        elif name == "Is Singular Ray":
            self.problems.append(
                f"{where} is 1 after the engine's near-mirror bounces too (GGX lobes of roughness <= "
                f"{surface.MIRROR_ROUGHNESS:g} are rendered as mirrors), where Cycles' is 1 only after a "
                "delta lobe (alpha_x alpha_y <= 2e-10)")
        elif name in ("Ray Depth", "Diffuse Depth", "Glossy Depth", "Transmission Depth", "Transparent Depth"):
            self.problems.append(
                f"{where} is Cycles' at camera and specular hits; in shadow rays, in the light an emissive "
                "surface casts and at the surfaces that place VPLs it is the value of the light reaching a "
                "camera hit directly (Cycles': the depths of the shading point's path, one bounce further for "
                "VPLs of later bounces)")
        reg = self._once(node, lambda: self.emit("light_path", [], varying=True))
        return reg + node_programs.ops_input.LIGHT_PATH_OUTPUTS.index(name)

    def _ray_length_warning(self, where):
        """The places where the engine has no ray length (Light Path's Ray
        Length and Light Falloff read it: path_state.PathState.ray_length)."""
        self.problems.append(
            f"{where} is Cycles' at camera and specular hits and in shadow rays; 0 where the engine traces "
            "no ray: in the light an emissive surface casts (Cycles: the distance to the light sample) and "
            "at the surfaces that place VPLs (Cycles: the diffuse bounce ray's length)")

    def _n_ShaderNodeLightFalloff(self, node, sock, name, feeds):
        # Cycles svm_node_light_falloff of sd->ray_length (lightcuts_core/
        # light_falloff.py; the ray length of Light Path's, path_state.py)
        def build():
            self._ray_length_warning(f"the ray length of Light Falloff '{node.name}'")
            return self.emit("light_falloff", [self.input(node, "Strength", 'float'),
                                               self.input(node, "Smooth", 'float')], varying=True)
        reg = self._once(node, build)
        return reg + node_programs.ops_input.LIGHT_FALLOFF_OUTPUTS.index(name)

    def _n_ShaderNodeShaderToRGB(self, node, sock, name, feeds):
        # EEVEE-only: Cycles 5.0.1 creates no node for it, so its links are
        # dropped and each input it feeds takes its own value (measured:
        # docs/MATERIALS.md, "Shader to RGB"); the same here, named
        self.problems.append(f"node '{node.name}' (ShaderNodeShaderToRGB) is EEVEE-only: Cycles ignores it and "
                             + (f"{feeds} takes" if feeds else "the input it feeds takes")
                             + " its own value, as here")
        return None

    def _n_ShaderNodeCameraData(self, node, sock, name, feeds):
        # Cycles svm_node_camera: the hit in its camera space
        reg = self.emit("camera_data", [], varying=True)
        return reg + {"View Vector": 0, "View Z Depth": 1, "View Distance": 2}[name]

    def _fresnel_normal(self, node):
        # (unlinked: Cycles' sd->N, the shading normal on the viewer's side)
        sock = node.inputs.get("Normal")
        return self.input(node, "Normal", 'vector') if self.linked(sock) else None

    def _n_ShaderNodeFresnel(self, node, sock, name, feeds):
        # Cycles svm_node_fresnel
        return self.emit("fresnel", [self.input(node, "IOR", 'float'), self._fresnel_normal(node)],
                         {"kind": "fresnel"}, varying=True)

    def _n_ShaderNodeLayerWeight(self, node, sock, name, feeds):
        # Cycles svm_node_layer_weight: its Fresnel and Facing outputs
        return self.emit("fresnel", [self.input(node, "Blend", 'float'), self._fresnel_normal(node)],
                         {"kind": "layer_fresnel" if name == "Fresnel" else "layer_facing"}, varying=True)

    # -- the Info nodes on triangles: constants, as Cycles evaluates them there
    def _info_constant(self, sock, value=0.0):
        return self.emit("const", [[value] if sock.type == 'VALUE' else [value] * 3])

    def _n_ShaderNodeHairInfo(self, node, sock, name, feeds):
        # Cycles svm_node_hair_info on a triangle: Is Strand = (sd->type &
        # PRIMITIVE_CURVE) != 0 = 0, curve_thickness and curve_tangent_normal 0
        # off curves; Intercept, Length, Random are the attributes
        # ATTR_STD_CURVE_*, which no mesh has (svm_node_attr: 0). Hair is not
        # rendered (unsupported.py names it): every rendered hit is a triangle
        return self._info_constant(sock)

    def _n_ShaderNodePointInfo(self, node, sock, name, feeds):
        # Cycles svm_node_point_info on a triangle: point_position and
        # point_radius are 0 off points; Random the absent ATTR_STD_POINT_RANDOM
        # (0). Point clouds are not rendered (mesh.py names them)
        return self._info_constant(sock)

    def _n_ShaderNodeVolumeInfo(self, node, sock, name, feeds):
        # Cycles VolumeInfoNode::expand: the attributes ATTR_STD_VOLUME_COLOR /
        # DENSITY / FLAME / TEMPERATURE, which a mesh never has (not even one
        # with generic attributes of those names: measured): 0 on a surface
        return self._info_constant(sock)

    def _n_ShaderNodeParticleInfo(self, node, sock, name, feeds):
        # Cycles svm_node_particle_info: the particle of the instance
        # (object_particle_id), per instance in the attribute PARTICLE_INFO
        # (mesh.py _particle_info: index = persistent_id[0], age = frame -
        # birth_time, ..., random = hash_uint2_to_float(index, 0)); an object
        # not instanced by particles reads the dummy particle 0: every output 0
        # but Random = hash_uint2_to_float(0, 0)
        which = {"Index": "index", "Random": "random", "Age": "age", "Lifetime": "lifetime",
                 "Location": "location", "Size": "size", "Velocity": "velocity",
                 "Angular Velocity": "angular_velocity"}.get(name)
        if which is None:
            return self._unsupported(node, feeds, f"output '{name}'")
        self.attributes.add(node_programs.attributes.PARTICLE_INFO)
        return self.emit("particle_info", [], {"output": which}, varying=True)

    def _n_ShaderNodeAmbientOcclusion(self, node, sock, name, feeds):
        # Cycles svm_node_ao (AmbientOcclusionNode::compile): Distance 0 and
        # unlinked is NODE_AO_GLOBAL_RADIUS, the integrator's AO distance
        # (the World's light_settings.distance); rays traced per hit
        # (lightcuts_core.ambient_occlusion)
        dist_sock = node.inputs.get("Distance")
        distance = self.input(node, "Distance", 'float')
        if not self.linked(dist_sock) and float(dist_sock.default_value) == 0.0:
            import bpy
            world = bpy.context.scene.world if bpy.context.scene else None
            distance = [float(world.light_settings.distance) if world is not None else 10.0]
        if getattr(node, "only_local", False):
            self.problems.append(f"Only Local of {node.name} is not supported (rendered with every object "
                                 "occluding)")
        normal = self.input(node, "Normal", 'vector') if self.linked(node.inputs.get("Normal")) else None
        reg = self.emit("ambient_occlusion", [self.input(node, "Color", 'vector'), distance, normal],
                        {"samples": int(node.samples), "inside": bool(node.inside)}, varying=True)
        return reg + (1 if name == "AO" else 0)

    def _n_ShaderNodeBevel(self, node, sock, name, feeds):
        # Cycles svm_node_bevel: the normals of the object's own surface
        # within Radius, rays traced per hit (lightcuts_core/bevel.py)
        normal = self.input(node, "Normal", 'vector') if self.linked(node.inputs.get("Normal")) else None
        return self.emit("bevel", [self.input(node, "Radius", 'float'), normal], {"samples": int(node.samples)},
                         varying=True)

    def _n_ShaderNodeNormal(self, node, sock, name, feeds):
        # Cycles svm_node_normal: Normal = the node's unit direction (its Normal
        # output's value), Dot = direction . normalize(Normal input)
        direction = [float(x) for x in node.outputs["Normal"].default_value]
        if name == "Normal":
            length = float(np.linalg.norm(direction))
            return self.emit("const", [[x / length for x in direction] if length > 0 else [0.0, 0.0, 0.0]])
        return self.emit("normal_dot", [self.input(node, "Normal", 'vector')], {"direction": direction})

    def _n_ShaderNodeTangent(self, node, sock, name, feeds):
        # Cycles svm_node_tangent: radial about an axis of the Generated
        # coordinates, or the UV map's tangent
        attr = "tangent:" + node.uv_map if node.direction_type == 'UV_MAP' else "generated"
        self.attributes.update((attr, node_programs.attributes.OBJECT_MATRIX))
        return self.emit("tangent", [], {"direction": node.direction_type, "axis": node.axis, "attribute": attr},
                         varying=True)

    def _n_ShaderNodeNormalMap(self, node, sock, name, feeds):
        if node.space != 'TANGENT':
            # object / world space (Cycles svm_node_normal_map; the Blender spaces negate y and z)
            if node.space.endswith("OBJECT"):
                self.attributes.add(node_programs.attributes.OBJECT_MATRIX)
            return self.emit("normal_map_space", [self.input(node, "Strength", 'float'),
                                                  self.input(node, "Color", 'vector')],
                             {"space": node.space}, varying=True)
        tangent = "tangent:" + node.uv_map
        self.attributes.add(tangent)
        return self.emit("normal_map", [self.input(node, "Strength", 'float'), self.input(node, "Color", 'vector')],
                         {"tangent": tangent}, varying=True)

    def _n_ShaderNodeBump(self, node, sock, name, feeds):
        height_sock = node.inputs.get("Height")
        h = self.input(node, "Height", 'float')
        height_ops = sorted(self.deps.get(h, set())) if isinstance(h, int) else []
        fw = node.inputs.get("Filter Width")
        filter_width = float(fw.default_value) if fw is not None and not fw.is_linked else 1.0
        if height_sock is not None and not isinstance(h, int):
            # constant height: no bump, the normal passes through
            return self.input(node, "Normal", 'vector') if self.linked(node.inputs["Normal"]) else \
                self.emit("geometry", [], {"which": "normal"}, varying=True)
        return self.emit("bump", [self.input(node, "Strength", 'float'), self.input(node, "Distance", 'float'),
                                  self._normal_in(node), h],
                         {"invert": bool(node.invert), "height_ops": height_ops,
                          "filter_width": filter_width}, varying=True)


# Nodes whose value depends on the ray or the view: a bake over UVs would be wrong,
# so addon/bake.py does not bake them and their warning gives no bake hint
# (Fresnel, Layer Weight, Camera Data: native here; kept for node groups)
NOT_BAKEABLE = {'ShaderNodeLightPath', 'ShaderNodeFresnel', 'ShaderNodeLayerWeight', 'ShaderNodeAmbientOcclusion',
                'ShaderNodeCameraData', 'ShaderNodeWireframe', 'ShaderNodeLightFalloff'}


def _texture_mapping(node):
    """The lightcuts_core.texture_mapping.TextureMapping of a texture node's
    own TexMapping (node.texture_mapping: what Cycles reads of it), or None
    for a node without one."""
    tm = getattr(node, "texture_mapping", None)
    if tm is None:
        return None
    return TextureMapping(tuple(tm.translation), tuple(tm.rotation), tuple(tm.scale), tm.vector_type,
                          (tm.mapping_x, tm.mapping_y, tm.mapping_z))


def _baked_image(material, node, sock):
    try:
        from ..bake import baked_image
    except ImportError:  # outside Blender
        return None
    return baked_image(material, node, sock)


def _averaged_value(material, node, sock):
    """([r, g, b], why it is not baked) of addon/bake_average.py, or None."""
    try:
        from ..bake_average import stored_average, stored_reason
    except ImportError:  # outside Blender
        return None
    value = stored_average(material, node, sock)
    return None if value is None else (value, stored_reason(material, node, sock))


def bake_sources(material) -> list:
    """(node, output socket) pairs of ``material`` that are not evaluated
    natively (addon/bake.py bakes them, or finds their current bake)."""
    if material.node_tree is None:
        return []
    builder = ProgramBuilder(TextureTable(), material)
    builder.ignore_baked = True
    ntree = material.node_tree
    output = ntree.get_output_node('CYCLES') or ntree.get_output_node('ALL')
    if output is None or output.inputs.get("Surface") is None:
        return []
    builder.follow(output.inputs["Surface"])
    return [(n, s) for n, s in builder.bake_sources if s.type != 'SHADER']


# The arguments of ops that change what a shadow ray through the surface or
# the light it emits sees (op kind -> argument indices; None: every one):
# Mix Shader's factor, Transparent, Emission, Principled's Alpha,
# Transmission and Emission, glass
_SEEN_WITHOUT_CAMERA = {"mix_shader": (0,), "transparent": None, "emission": None, "principled": (4, 8, 9, 10),
                        "dielectric": None}


def _pixel_size_problems(builder) -> list:
    """A Wireframe with Pixel Size has Cycles' width wherever a camera path
    reaches the surface (camera hits, specular and transparent
    continuations: lightcuts_core/ray_differentials.py); its width is 0
    where no camera ray does. Named when the wire's value reaches what a
    shadow ray through the surface or its emission sees, or with indirect
    light on (the surfaces that place VPLs)."""
    if not builder.pixel_wires:
        return []
    try:
        import bpy
        settings = getattr(bpy.context.scene, "lightcuts", None) if bpy.context.scene else None
        indirect = bool(getattr(settings, "use_indirect", False))
    except ImportError:   # (outside Blender)
        indirect = False
    problems = []
    for name, index in builder.pixel_wires:
        reached = any(isinstance(a, int) and index in builder.deps.get(a, ())
                      for op in builder.ops if op.kind in _SEEN_WITHOUT_CAMERA
                      for k, a in enumerate(op.args)
                      if _SEEN_WITHOUT_CAMERA[op.kind] is None or k in _SEEN_WITHOUT_CAMERA[op.kind])
        places = ([] if not reached else ["shadow rays through the surface and the light it emits (Cycles: "
                                          "the shading point's width, and 0 at a light sample)"]) + \
                 ([] if not indirect else ["the surfaces that place VPLs (Cycles: the width along the camera "
                                           "path's diffuse bounce)"])
        if places:
            problems.append(f"Pixel Size of {name}: the wire's width is Cycles' (the camera ray's differential) at "
                            "camera hits and along specular and transparent paths, and 0 (no wire) in "
                            + "; ".join(places))
    return problems


def build_program(material, textures: TextureTable):
    """(Program or None, problems) of ``material``'s node tree: None when
    there is no Material Output or nothing is linked to its Surface input
    (the caller handles those)."""
    ntree = material.node_tree
    output = ntree.get_output_node('CYCLES') or ntree.get_output_node('ALL')
    if output is None:
        return None, []
    if output.inputs.get("Surface") is None or _source(output.inputs["Surface"]).node is None:
        return None, []
    builder = ProgramBuilder(textures, material)
    surface = builder.follow(output.inputs["Surface"])[0]
    if surface is None:
        surface = builder.emit("bsdf_diffuse", [[0.8, 0.8, 0.8], None])
    # (a linked Displacement / Volume is named by unsupported.py)
    # glossy lobes of different roughness merge into one (node_programs.resolve),
    # a rough Glass BSDF's reflection among them; rough dielectrics' refractions
    # (Glass, Refraction, a Principled BSDF's transmission) into one
    # transmission lobe of their weighted roughness (node_programs.Bundle.trough_*)
    from lightcuts_core.surface import MIRROR_ROUGHNESS

    def _rough_dielectric(op):   # (its roughness above the mirror threshold, or textured)
        r = op.args[3] if len(op.args) > 3 else None
        return r is not None and (not isinstance(r, list) or float(r[0]) > MIRROR_ROUGHNESS)

    def _rough_glass(op):   # (a rough Glass BSDF: its reflection a lobe of its distribution)
        return op.params.get("reflect", True) and _rough_dielectric(op)

    def _key(op, r):
        return round(float(np.clip(r[0], 0, 1)), 3) if isinstance(r, list) else ("varying", op.out)

    def _shown(values):
        return ", ".join(sorted(str(r) if not isinstance(r, tuple) else "textured" for r in values))

    rough, rough_t = set(), set()
    for op in builder.ops:
        if op.kind in ("principled", "bsdf_glossy") or (op.kind == "dielectric" and _rough_glass(op)):
            rough.add(_key(op, op.args[{"principled": 2, "bsdf_glossy": 1}.get(op.kind, 3)]))
        if op.kind == "dielectric" and _rough_dielectric(op):
            rough_t.add(_key(op, op.args[3]))
        elif op.kind == "principled" and op.args[8] != [0.0] and op.args[8] != [0]:
            r = op.args[2]
            if not isinstance(r, list) or float(r[0]) > MIRROR_ROUGHNESS:
                rough_t.add(_key(op, r))
    if len(rough) > 1:
        builder.problems.append(f"glossy closures of roughness {_shown(rough)} are rendered as one lobe "
                                "of their weighted roughness")
    if len(rough_t) > 1:
        builder.problems.append(f"glass and refraction closures of roughness {_shown(rough_t)} are rendered as "
                                "one transmission lobe of their weighted roughness")
    # ... and of different distributions into one of the distribution of
    # their largest weight (node_programs.resolve)
    dists = {op.params.get("distribution", "GGX") for op in builder.ops
             if op.kind in ("principled", "bsdf_glossy") or (op.kind == "dielectric" and _rough_glass(op))}
    if len(dists) > 1:
        builder.problems.append(f"glossy closures of distributions {', '.join(sorted(dists))} are rendered as one "
                                "lobe of the distribution of their largest weight")
    builder.problems += _pixel_size_problems(builder)
    program = node_programs.Program(builder.ops, builder.n, surface, sorted(builder.attributes),
                                   sorted(builder.texture_ids))
    program.check()
    program.varying = surface in builder.varying or any(
        op.kind in ("attribute", "geometry", "tex_image", "normal_map", "bump", "principled", "bsdf_glossy")
        for op in builder.ops)  # GGX lobes' multiscatter weight and layering depend on the view
    return program, builder.problems
