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

Each family's converters are in its own module (nodes_shader.py,
nodes_input.py, nodes_texture.py, nodes_color.py, nodes_converter.py,
nodes_vector.py: mixins of ProgramBuilder); node_sources.py follows a
socket through reroutes and groups.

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

import numpy as np
from lightcuts_core import hash as _hash, node_programs
from lightcuts_core.shading import LUMINANCE
from lightcuts_core.textures import ImageTexture

from .node_sources import _Typed, _VALUE_TYPES, _source
from .nodes_color import ColorNodes
from .nodes_converter import ConverterNodes
from .nodes_input import InputNodes
from .nodes_shader import ShaderNodes
from .nodes_texture import TextureNodes
from .nodes_vector import VectorNodes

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
    float array, converted to linear) and mip-mapped by the core.
    read_pixels False: indices only (``textures`` holds None for each),
    no pixels read or tile files loaded: for a walk of the graph that needs
    no image (bake_sources, before every background render)."""

    def __init__(self, read_pixels: bool = True):
        self.textures: list[ImageTexture | None] = []
        self.index_of: dict = {}
        self.warnings: list[str] = []
        self.reads = 0
        self.read_pixels = read_pixels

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
        if not self.read_pixels:
            self.textures.append(None)
            return len(self.textures) - 1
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
                if not self.read_pixels:
                    table.append([n, self._add(f"{image.name}.{n}", None, image)])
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


class ProgramBuilder(ShaderNodes, InputNodes, TextureNodes, ColorNodes, ConverterNodes, VectorNodes):
    """Builds one material's program; ``problems`` collects the warnings
    (without the material's name). The walk (emit, input, follow, output,
    _build) is here; the converters are the node families' mixins
    (nodes_shader.py, nodes_input.py, nodes_texture.py, nodes_color.py,
    nodes_converter.py, nodes_vector.py): each ``_n_<bl_idname>(node, sock,
    name, feeds)`` emits the ops of one node's output and returns its first
    register, through emit / input / attribute / _unsupported, reading the
    node's settings as Cycles' sync reads them (intern/cycles/blender/
    shader.cpp, add_node)."""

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
            return _default_value(source.default, want)   # (a Group node's input, when one feeds it)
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
        return _default_value(sock, want) if want != 'shader' else None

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

    def _normal_in(self, node):
        s = node.inputs.get("Normal")
        if not self.linked(s):
            return None
        return self.input(node, "Normal", 'vector')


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


# Nodes whose value depends on the ray or the view: a bake over UVs would be wrong,
# so addon/bake.py does not bake them and their warning gives no bake hint
# (Fresnel, Layer Weight, Camera Data: native here; kept for node groups)
NOT_BAKEABLE = {'ShaderNodeLightPath', 'ShaderNodeFresnel', 'ShaderNodeLayerWeight', 'ShaderNodeAmbientOcclusion',
                'ShaderNodeCameraData', 'ShaderNodeWireframe', 'ShaderNodeLightFalloff'}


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
    # (the walk needs the graph, not the images: reading them here read each
    # image again before every background render, bake.render_init)
    builder = ProgramBuilder(TextureTable(read_pixels=False), material)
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


def _default_value(sock, want) -> list[float]:
    """An unlinked socket's value ([1] or [3] floats) as ``want``: a colour
    or vector read as a float is converted as Cycles' ConvertNode folds a
    constant (nodes.cpp ConvertNode::constant_fold; SVM NODE_CONVERT_CF /
    NODE_CONVERT_VF when linked). The one home of the rule for defaults;
    linked values go through the to_float op, which applies the same."""
    value = getattr(sock, "default_value", 0.0)
    try:
        vals = [float(x) for x in value][:3]
    except TypeError:
        vals = [float(value)]
    if want == 'float' and len(vals) > 1:
        if sock.type == 'RGBA':
            vals = [float(np.dot(vals, LUMINANCE))]   # colour -> float: linear_rgb_to_gray, y = rgb . rgb_to_y
        else:
            vals = [float(np.mean(vals))]             # vector -> float: average(v) = (x + y + z) / 3
    return vals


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
