"""Blender world -> background colour + directional lights (uniform sky or
an importance-sampled environment map).

``export_world(depsgraph, budget, seed) -> (world_color (3,) float32, arrays,
warnings)``; ``arrays`` holds ``directional_direction`` (N,3) and
``directional_irradiance`` (N,3) float32 (N = 0 for a black world).

Rules, checked against Cycles 5.0.1 (camera looking at a white Lambert floor
under the world only):
- The world's radiance is the Background (or Emission) shader linked to the
  active World Output node's Surface: Color x Strength. A uniform sky of
  radiance L gives an unoccluded plane L (rho = 1): measured ratio 1.0000.
- In 5.0 every new world has a node tree (Background 0.05 grey, strength 1)
  and ``use_nodes`` is deprecated: Cycles renders the node tree even with
  ``use_nodes`` off (measured: 0.05, not world.color). So ``world.color`` is
  used only for a world without a node tree; a node tree without an active
  World Output renders black in Cycles (measured 0.0) and so does it here.
- Environment map: the shader's Color fed (through reroutes, and optionally a
  Mix Color node in Multiply mode with a constant colour and an unlinked
  factor) by an Environment Texture in Equirectangular projection with an
  image, whose Vector is unlinked, or comes from a Texture Coordinate node's
  Generated / Object output (no object set), directly or through a Mapping
  node (any vector type; only its rotation is used: a location or a
  non-uniform / negative scale gets a warning and is ignored), then the
  node's own texture mapping (node.texture_mapping, as Cycles applies it:
  lightcuts_core.texture_mapping; lookup = own @ Mapping; only a rotation
  times a uniform positive scale: a translation, a non-uniform scale or an
  axis set to None gets a warning naming the world and node). The pixels are
  read with ``image.pixels.foreach_get``: float images are linear already
  (Blender linearises float buffers on load); byte images hold the file's
  values, converted with the sRGB curve for the sRGB colour space, kept for
  Non-Color / linear spaces (others: sRGB curve + warning). Alpha is ignored.
  The map (x Strength x the Multiply colour) becomes
  ``lightcuts_core.envmap.envmap_lights`` lights (``budget``
  samples, merged per pixel, so at most ``budget`` lights, each with the
  solid angle it stands for: the glossy lobes it lights are widened by it,
  as the uniform sky's), rotated by the
  inverse of the Mapping's lookup (lookup = R(euler XYZ) for POINT / VECTOR /
  NORMAL, R^T for TEXTURE; verified: tests/data/env_check_convention.py).
  Each pixel is a constant patch (Cycles interpolates Linear / Cubic: the
  difference is below a pixel). Rays that escape (camera, mirrors, glass)
  see the map itself, looked up as Cycles does (Linear or Closest, the
  node's interpolation; Scene.world_env_*).
- Any other graph (a Sky Texture, a Gradient / Noise, another projection,
  a Mix Shader of two backgrounds, a linked Strength, Light Path...): the
  surfaces' node program (addon/export/nodes.py, lightcuts_core.
  node_programs; Background = Emission) evaluated at the texel centres of a
  1024 x 512 equirectangular map (GRAPH_MAP_WIDTH: Cycles' default world
  importance-map resolution), with Cycles' background shader data
  (shader_setup_from_background: P = D, N = Ng = wi = -D; _world_context),
  then as an Environment Texture's map (identity lookup, Linear). A graph
  that reads Light Path is tabulated twice: camera rays see its camera-ray
  value, the lights take its PATH_RAY_EMISSION value (Cycles' background
  light). A constant graph is a uniform sky. A graph with nodes the
  program does not evaluate (a Sky Texture other than Preetham, Texture
  Coordinate's Camera / Window) is the Cycles bake of the whole world
  (addon/bake_world.py, before the render) when there is one; else (not
  baked yet, or the graph reads Light Path) nodes.py names them and they
  take the socket's own value.
- Uniform light: ``lightcuts_core.conversions.uniform_sky_to_directional``
  over the whole sphere (``budget`` directions, each L * 4 pi / budget W/m^2),
  so a plane gets pi L from its upper hemisphere. Strength 0 or a black
  colour: no lights.
"""

from __future__ import annotations

import math

import numpy as np

from lightcuts_core import conversions, envmap, sun_patch
from lightcuts_core import path_state as _ps
from lightcuts_core.scene import AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION
from lightcuts_core.texture_mapping import TextureMapping

# colour spaces of byte images whose values are used as they are
LINEAR_SPACES = ("Non-Color", "Linear Rec.709", "scene_linear", "Linear", "Raw")


def _empty():
    return {"directional_direction": np.zeros((0, 3), np.float32),
            "directional_irradiance": np.zeros((0, 3), np.float32)}


def _active_output(tree):
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
    for node in outputs:
        if getattr(node, "is_active_output", False) and getattr(node, "target", "ALL") in ("ALL", "CYCLES"):
            return node
    for node in outputs:
        if getattr(node, "target", "ALL") in ("ALL", "CYCLES"):
            return node
    return outputs[0] if outputs else None


def _follow(socket):
    """The node feeding an input socket (through reroutes), or None."""
    seen = 0
    while socket.is_linked and seen < 64:
        link = socket.links[0]
        if not link.is_valid or getattr(link, "is_muted", False):
            return None, None
        node = link.from_node
        if node.bl_idname == "NodeReroute":
            socket = node.inputs[0]
            seen += 1
            continue
        return node, link.from_socket
    return None, None


def _srgb_to_linear(c):
    c = np.asarray(c, np.float32)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _image_pixels(image, label, warnings):
    """(H, W, 3) float32 linear RGB of an image, row 0 at the top, or None
    when it has no pixels (loading failed, missing file)."""
    try:
        w, h = image.size[:]
        channels = image.channels
        if w * h == 0 or channels < 1:
            return None
        buf = np.empty(w * h * channels, np.float32)
        image.pixels.foreach_get(buf)
    except Exception:  # noqa: BLE001 -- unreadable image: the caller warns
        return None
    px = buf.reshape(h, w, channels)[::-1]          # Blender's rows run bottom-up
    rgb = px[..., :3] if channels >= 3 else np.repeat(px[..., :1], 3, axis=-1)
    if not image.is_float:
        space = image.colorspace_settings.name
        if space not in LINEAR_SPACES:
            if space != "sRGB":
                warnings.append(f"World: {label}: image '{image.name}' colour space '{space}' is not "
                                f"supported for byte images: decoded as sRGB")
            rgb = _srgb_to_linear(rgb)
    return np.ascontiguousarray(rgb, np.float32)


def _multiply_node(node):
    """(the linked colour input socket, multiplier (3,)) of a Mix Color node
    in Multiply mode whose other colour and factor are constants, else None.
    mix(A, A * B, f) = A * (1 - f + f B)."""
    if node.bl_idname == "ShaderNodeMix":
        if getattr(node, "data_type", "") != "RGBA" or getattr(node, "blend_type", "") != "MULTIPLY" \
                or getattr(node, "clamp_result", False):
            return None
        sockets = {s.identifier: s for s in node.inputs}
        fac, a, b = sockets.get("Factor_Float"), sockets.get("A_Color"), sockets.get("B_Color")
    elif node.bl_idname == "ShaderNodeMixRGB":
        if getattr(node, "blend_type", "") != "MULTIPLY" or getattr(node, "use_clamp", False):
            return None
        fac, a, b = node.inputs.get("Fac"), node.inputs.get("Color1"), node.inputs.get("Color2")
    else:
        return None
    if fac is None or a is None or b is None or fac.is_linked or a.is_linked == b.is_linked:
        return None
    f = float(fac.default_value)
    if getattr(node, "clamp_factor", True):
        f = min(max(f, 0.0), 1.0)
    linked, constant = (a, b) if a.is_linked else (b, a)
    c = np.array(constant.default_value[:3], np.float64)
    return linked, 1.0 - f + f * c


def _mapping_lookup(node, warnings):
    """Lookup matrix (3,3) of a Mapping node (texture vector = M @ world
    direction): R(euler XYZ) for POINT / VECTOR / NORMAL, R^T for TEXTURE."""
    from mathutils import Euler
    vector_type = node.vector_type
    inputs = {s.identifier: s for s in node.inputs}
    for key in ("Location", "Rotation", "Scale"):
        sock = inputs.get(key)
        if sock is not None and sock.is_linked:
            warnings.append(f"World: Mapping '{node.name}' {key} is linked, not supported: using its value")
    loc = inputs.get("Location")
    if loc is not None and vector_type in ("POINT", "TEXTURE") and np.any(np.abs(loc.default_value[:]) > 1e-9):
        warnings.append(f"World: Mapping '{node.name}' Location is not supported for an environment "
                        f"(directions only): ignored")
    scale = inputs.get("Scale")
    if scale is not None:
        sc = np.array(scale.default_value[:3], np.float64)
        if not (np.all(sc > 0) and np.ptp(sc) <= 1e-6 * sc.max()):
            warnings.append(f"World: Mapping '{node.name}' Scale ({sc[0]:.4g}, {sc[1]:.4g}, {sc[2]:.4g}) "
                            f"is not supported for an environment (only a uniform positive scale): ignored")
    rot = inputs.get("Rotation")
    if rot is None:
        return np.eye(3)
    r = np.array(Euler(rot.default_value[:3], "XYZ").to_matrix(), np.float64)
    return r.T if vector_type == "TEXTURE" else r


def _own_mapping_lookup(env, world_name, warnings):
    """Lookup matrix (3,3) of an Environment Texture's own texture mapping
    (node.texture_mapping), applied by Cycles after the Vector input and
    before the lookup (EnvironmentTextureNode::compile: tex_mapping.
    compile_begin; lightcuts_core.texture_mapping): v' = M[:, :3] v + M[:, 3].
    The lookup's direction_to_equirectangular ignores |v'|, so a linear part
    c R (c > 0, R a rotation) is the rotation R; a translation, or a linear
    part that is not c R (a non-uniform or negative scale, an axis set to
    None or repeated), bends the directions and is ignored with a warning
    naming the world and the node."""
    tm = getattr(env, "texture_mapping", None)
    if tm is None:
        return np.eye(3)
    where = f"World '{world_name}': Environment Texture '{env.name}' texture mapping ('texture_mapping')"
    ignored = [w for w, on in (("use_min", tm.use_min), ("use_max", tm.use_max),
                               (f"mapping {tm.mapping}", tm.mapping != "FLAT")) if on]
    if ignored:
        warnings.append(f"{where}: {', '.join(ignored)} is ignored (Cycles 5.0.1 does not read it either)")
    mapping = TextureMapping(tuple(tm.translation), tuple(tm.rotation), tuple(tm.scale), tm.vector_type,
                             (tm.mapping_x, tm.mapping_y, tm.mapping_z))
    if mapping.skip():
        return np.eye(3)
    m = mapping.matrix().astype(np.float64)          # (3, 4): v' = M[:, :3] v + M[:, 3]
    if np.any(np.abs(m[:, 3]) > 1e-9):
        t = tm.translation
        warnings.append(f"{where}: Location ({t[0]:.4g}, {t[1]:.4g}, {t[2]:.4g}) is not supported for an "
                        f"environment (directions only): ignored")
    linear = m[:, :3]
    det = np.linalg.det(linear)
    c = np.cbrt(det) if det > 0 else 0.0             # L = c R  =>  det L = c^3
    rotation = linear / c if c > 0 else None
    if rotation is None or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-5):
        s = tm.scale
        warnings.append(f"{where}: Scale ({s[0]:.4g}, {s[1]:.4g}, {s[2]:.4g}) / axes ({tm.mapping_x}, "
                        f"{tm.mapping_y}, {tm.mapping_z}) is not a rotation times a uniform positive scale, "
                        f"not supported for an environment: only its identity is used")
        return np.eye(3)
    return rotation


def _environment_lookup(env, warnings, world_name=""):
    """Lookup matrix (3,3) of an Environment Texture's Vector input, then of
    its own texture mapping: lookup = own @ Mapping (the map's direction =
    lookup @ world direction)."""
    return _own_mapping_lookup(env, world_name, warnings) @ _vector_lookup(env, warnings)


def _vector_lookup(env, warnings):
    """Lookup matrix (3,3) of an Environment Texture's Vector input."""
    node, out = _follow(env.inputs["Vector"])
    lookup = np.eye(3)
    if node is None:
        return lookup
    if node.bl_idname == "ShaderNodeMapping":
        lookup = _mapping_lookup(node, warnings)
        mapping = node
        node, out = _follow(node.inputs["Vector"])
        if node is None:
            warnings.append(f"World: Mapping '{mapping.name}' has no Vector input: using the "
                            f"view direction (Generated)")
            return lookup
    if node.bl_idname == "ShaderNodeTexCoord" and out is not None and out.name in ("Generated", "Object") \
            and getattr(node, "object", None) is None:
        return lookup
    warnings.append(f"World: Environment Texture '{env.name}' vector comes from node '{node.name}' "
                    f"({node.bl_idname}{', ' + out.name if out is not None else ''}), not supported: "
                    f"using the view direction (Generated)")
    return lookup


def _environment(socket, label, warnings, world_name=""):
    """An environment map feeding a Color input: dict(image (H,W,3) linear,
    multiplier (3,), lookup (3,3), node), or None when the input is not
    (supported as) one."""
    node, out = _follow(socket)
    if node is None:
        return None
    multiplier = np.ones(3)
    mult = _multiply_node(node)
    if mult is not None:
        inner, inner_out = _follow(mult[0])
        if inner is not None and inner.bl_idname == "ShaderNodeTexEnvironment":
            node, out, multiplier = inner, inner_out, mult[1]
    if node.bl_idname != "ShaderNodeTexEnvironment" or node.image is None:
        return None
    if out is None or out.name != "Color" or getattr(node, "projection", "EQUIRECTANGULAR") != "EQUIRECTANGULAR":
        return None
    image = _image_pixels(node.image, f"{label} Environment Texture '{node.name}'", warnings)
    if image is None:
        return None
    return {"image": image, "multiplier": multiplier, "lookup": _environment_lookup(node, warnings, world_name),
            "node": node}


# The tabulated map of a world node graph: 1024 x 512 pixels, the default
# resolution of Cycles' own importance map of a world (World > Settings >
# Map Resolution 1024, a 2:1 equirectangular map): the same directions at
# which Cycles tabulates such a graph for its background light.
GRAPH_MAP_WIDTH = 1024


def graph_directions(height: int, width: int) -> np.ndarray:
    """(H*W,3) float32 the world directions of an equirectangular map's texel
    centres (u, v) = ((j + 0.5) / W, 1 - (i + 0.5) / H), row 0 at the top:
    the points background_radiance's Linear lookup interpolates between,
    so the map equals the graph exactly there."""
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    return envmap.uv_to_direction(uu, vv).reshape(-1, 3).astype(np.float32)


# the kinds of bounce after which an escaping ray sees the world under its
# own path state (path_state.py, specular.py's continued rays): a mirror, a
# rough glossy reflection, a smooth and a rough refraction; with the depth
# counter each increments
BOUNCE_KINDS = (
    (_ps.REFLECT | _ps.GLOSSY | _ps.SINGULAR, "glossy"),
    (_ps.REFLECT | _ps.GLOSSY, "glossy"),
    (_ps.TRANSMIT | _ps.GLOSSY | _ps.SINGULAR, "transmission"),
    (_ps.TRANSMIT | _ps.GLOSSY, "transmission"),
)


def _world_builder_class():
    """ProgramBuilder with the world's own shader: Background = Emission
    (Cycles' background closure: Color x Strength, svm_node_emission_weight)."""
    from . import nodes

    class WorldProgramBuilder(nodes.ProgramBuilder):
        unbakeable = False     # a node whose value a bake of the world would not give
        def _n_ShaderNodeBackground(self, node, sock, name, feeds):
            return self.emit("emission", [self.input(node, "Color", 'vector'),
                                          self.input(node, "Strength", 'float')])

        def _n_ShaderNodeTexCoord(self, node, sock, name, feeds):
            # (_world_context) Reflection = sd->wi = -D (NODE_GEOM_I in the
            # background); Camera and Window are of the camera's position
            # (svm_node_tex_coord with ray_P): not here
            if name == "Reflection":
                return self.emit("geometry", [], {"which": "incoming"}, varying=True)
            if name in ("Camera", "Window"):
                self.unbakeable = True      # (nor is it the render camera's in a bake)
                return self._unsupported(node, feeds, f"output '{name}' (in the world)")
            return super()._n_ShaderNodeTexCoord(node, sock, name, feeds)
    return WorldProgramBuilder


def _world_context(direction, textures, path):
    """The node_programs.Context of background rays along ``direction`` (P,3):
    Cycles' shader_setup_from_background (kernel/geom/shader_data.h):
    P = D, N = Ng = I = -D, no object. So the Texture Coordinate's
    Generated and Object = D (TextureCoordinateNode::compile: NODE_GEOM_P in
    the background; NODE_TEXCO_OBJECT of sd->P without an object), its Normal
    = sd->N = -D, Reflection = I = -D; Geometry Position D, Normal -D,
    Incoming -D; UV and attributes 0 (no mesh)."""
    from lightcuts_core import node_programs
    d = np.ascontiguousarray(direction, np.float32)
    back = np.ascontiguousarray(-d)
    attrs = {"generated": d, "object": d, "object_normal": back}
    return node_programs.Context(d.shape[0], d, back, back, back, None, lambda name: attrs.get(name),
                                textures=textures, path=path)


def _graph_program(output, read_pixels=True):
    """(builder, TextureTable, node_programs.Program or None, reads Light Path)
    of the world graph feeding ``output``'s Surface; read_pixels False: the
    table's images are indices only (nodes.TextureTable)."""
    from lightcuts_core import node_programs
    from . import nodes
    textures = nodes.TextureTable(read_pixels=read_pixels)
    # (the world as the builder's material: the nodes it does not evaluate
    # are collected in bake_sources; no surface bake is looked up for them)
    builder = _world_builder_class()(textures, output.id_data)
    builder.ignore_baked = True
    surface = builder.follow(output.inputs["Surface"])[0]
    if surface is None:
        return builder, textures, None, False
    program = node_programs.Program(builder.ops, builder.n, surface, sorted(builder.attributes),
                                   sorted(builder.texture_ids)).check()
    return builder, textures, program, any(op.kind == "light_path" for op in program.ops)


def graph_bake_sources(world) -> list:
    """(node, output socket) of ``world``'s graph that the program does not
    evaluate and a Cycles bake of the world can (addon/bake_world.py);
    empty when there are none, or the graph reads Light Path or the
    Texture Coordinate's Camera / Window (a bake has one ray kind and not
    the render's camera)."""
    tree = getattr(world, "node_tree", None)
    output = _active_output(tree) if tree is not None else None
    if output is None or _follow(output.inputs["Surface"])[0] is None:
        return []
    # (the walk needs the graph, not the images: reading them here read a
    # world image again before every background render, bake.render_init)
    builder, _, program, reads_path = _graph_program(output, read_pixels=False)
    return [] if program is None or reads_path or builder.unbakeable else builder.bake_sources


def _baked_map(world):
    """(H,W,3) float32 the world's Cycles-baked map (addon/bake_world.py), row
    0 at the top, its sun patch (lightcuts_core.sun_patch.SunPatch) when
    the sun disc was split off into one, else None, and why a disc was not
    split ("" if none); (None, None, None) when it is not baked (or outside
    the add-on)."""
    try:
        from .. import bake_world
    except ImportError:
        return None, None, None
    image = bake_world.baked_world_image(world, GRAPH_MAP_WIDTH)
    if image is None:
        return None, None, None
    w, h = image.size[:]
    if (w, h) != (GRAPH_MAP_WIDTH, GRAPH_MAP_WIDTH // 2):
        return None, None, None
    sun = None
    why = image.get("lightcuts_sun_why", "")
    if image.get("lightcuts_sun_split", False):
        patch = bake_world.baked_sun_patch(world, GRAPH_MAP_WIDTH)
        if patch is None:             # (the map without its disc: not usable alone)
            return None, None, None
        from lightcuts_core.sun_patch import SunPatch
        sun = SunPatch(*patch)
    return _image_pixels(image, "baked map", []), sun, why


def _graph_map(world, output, warnings):
    """The world's node graph from ``output``'s Surface, evaluated with the
    surfaces' node program (addon/export/nodes.py, lightcuts_core.
    node_programs) at the texel centres of a GRAPH_MAP_WIDTH x /2 map:
    dict(image (H,W,3) what camera rays see, light (H,W,3) or None: the map
    of the lighting paths when the graph reads Light Path), or None when the
    program cannot be built."""
    from lightcuts_core import path_state, node_programs
    builder, textures, program, reads_path = _graph_program(output)
    bakeable = builder.bake_sources and not reads_path and not builder.unbakeable
    baked, sun, why_baked = _baked_map(world) if bakeable else (None, None, None)
    if baked is not None:
        # nodes the program does not evaluate (a Sky Texture of another type
        # than Preetham): the whole graph baked by Cycles (addon/bake_world.py)
        if sun is None:
            from .. import bake_world
            why = why_baked or bake_world.sun_disc(world, builder.bake_sources)[1]
            texel = 360.0 / GRAPH_MAP_WIDTH
            for node, _ in builder.bake_sources:
                if node.bl_idname == "ShaderNodeTexSky" and getattr(node, "sun_disc", False) and why:
                    # (docs/MATERIALS.md: measured -2.64% of the floor's light at
                    # elevation 30 deg, rotation 40 deg, sun size 0.545 deg)
                    warnings.append(
                        f"World '{world.name}': Sky Texture '{node.name}' sun disc "
                        f"({math.degrees(node.sun_size):.3g} deg) is baked at the texel centres of the "
                        f"{GRAPH_MAP_WIDTH} x {GRAPH_MAP_WIDTH // 2} map ({texel:.3g} deg texels), not as its "
                        f"own light ({why}): the sun's light depends on where the disc falls between them")
        return {"image": baked, "light": None, "sun": sun, "bounce": []}
    for problem in builder.problems + textures.warnings:
        if reads_path or builder.unbakeable:
            why = "Light Path" if reads_path else "the Texture Coordinate's Camera / Window"
            problem = problem.replace(" (Render > Bake Lightcuts Procedurals bakes it)",
                                      f" (a world graph that reads {why} is not baked)")
        warnings.append(f"World '{world.name}': {problem}")
    if program is None:
        return None
    width = GRAPH_MAP_WIDTH
    height = width // 2
    direction = graph_directions(height, width)

    def tabulate(path):
        ctx = _world_context(direction, textures.textures, path)
        terms = node_programs.evaluate(program, ctx)
        return np.ascontiguousarray(terms.emission.reshape(height, width, 3), np.float32)

    n = direction.shape[0]
    # camera rays: PATH_RAY_CAMERA (integrator_eval_background of a camera ray)
    seen = tabulate(path_state.PathState.camera(n))
    light = None
    bounce = []
    if reads_path:
        # the background as a light (light/sample.h light_sample_shader_eval,
        # the importance map: PATH_RAY_EMISSION, one bounce further)
        light = tabulate(path_state.PathState.emission(n))
        # rays escaping after one bounce of each kind see the graph under
        # their own path state (path_state_next: the bounce's kind bits, the
        # bounce and that kind's depth 1): a map per kind unless it is the
        # camera map (Scene.world_env_bounce_*, envmap.background_radiance)
        depth_two = False
        for flag, counter in BOUNCE_KINDS:
            m = tabulate(path_state.PathState.of(n, flag, bounce=1, **{counter: 1}))
            if not np.array_equal(m, seen):
                bounce.append((flag, m))
            if not depth_two:
                deeper = tabulate(path_state.PathState.of(n, flag, bounce=2, **{counter: 2}))
                depth_two = not np.array_equal(deeper, m)
        note = ("; rays after two or more bounces see the map of their last bounce's kind at depth 1 "
                "(the graph reads a depth)" if depth_two else "")
        warnings.append(f"World '{world.name}': the graph reads Light Path: camera rays see its camera-ray "
                        f"value, the world's light is its value for light emission (PATH_RAY_EMISSION) and rays "
                        f"escaping after a mirror, glossy or glass bounce see its value for that ray kind{note}")
    return {"image": seen, "light": light, "sun": None, "bounce": bounce}


def world_light(world):
    """The world's light: (uniform radiance (3,) float64 or None, environment
    dict or None, warnings). The environment dict holds ``image`` (H,W,3)
    linear, ``scale`` (3,) (Strength x Multiply colour), ``rotation`` (3,3)
    world-from-map."""
    warnings: list[str] = []
    if world is None:
        return np.zeros(3), None, warnings
    tree = world.node_tree
    if tree is None:
        return np.array(world.color[:3], np.float64), None, warnings
    out = _active_output(tree)
    if out is None:
        warnings.append(f"World '{world.name}': no World Output node, the world is black")
        return np.zeros(3), None, warnings
    node, _ = _follow(out.inputs["Surface"])
    if node is None:
        return np.zeros(3), None, warnings
    if node.bl_idname in ("ShaderNodeBackground", "ShaderNodeEmission"):
        label = f"'{node.name}' Color"
        # an Environment Texture this file maps itself (its own pixels, a
        # rotation): the map at the image's resolution; anything it would
        # warn about goes through the node program instead
        env_warnings: list[str] = []
        env = _environment(node.inputs["Color"], label, env_warnings, world.name)
        if env is not None and not env_warnings and not node.inputs["Strength"].is_linked:
            strength = float(node.inputs["Strength"].default_value)
            env["scale"] = np.maximum(env["multiplier"] * max(strength, 0.0), 0.0)
            env["rotation"] = env["lookup"].T
            return None, env, warnings
        if not node.inputs["Color"].is_linked and not node.inputs["Strength"].is_linked:
            colour = np.array(node.inputs["Color"].default_value[:3], np.float64)
            strength = float(node.inputs["Strength"].default_value)
            return np.maximum(colour * strength, 0.0), None, warnings
    return _graph_light(world, out, warnings)


def _graph_light(world, out, warnings):
    """world_light of a graph other than a constant or a supported
    Environment Texture: its tabulated map (_graph_map) as the environment
    (identity lookup, scale 1), or its constant value as a uniform sky."""
    graph = _graph_map(world, out, warnings)
    if graph is None:
        return np.zeros(3), None, warnings
    image, light, sun, bounce = graph["image"], graph["light"], graph["sun"], graph["bounce"]
    flat = image.reshape(-1, 3)
    if light is None and sun is None and not bounce and np.all(flat == flat[0]):
        return np.maximum(flat[0].astype(np.float64), 0.0), None, warnings
    env = {"image": image, "light": light, "multiplier": np.ones(3), "lookup": np.eye(3), "node": None,
           "scale": np.ones(3), "rotation": np.eye(3), "sun": sun, "bounce": bounce}
    return None, env, warnings


def export_world(depsgraph, budget: int, seed: int):
    """(world_color (3,) float32, {directional_direction, directional_irradiance,
    directional_solid_angle, and with an environment map the world_env_*
    fields of Scene: the map seen by escaping rays}, warnings)."""
    world = depsgraph.scene.world
    radiance, env, warnings = world_light(world)
    # the rays that see the background: its Ray Visibility (Cycles 5.0.1,
    # measured: Camera off leaves the background black for camera rays)
    vis = getattr(world, "cycles_visibility", None)
    seen = {"world_visibility": int((AREA_CAMERA if getattr(vis, "camera", True) else 0)
                                    | (AREA_GLOSSY if getattr(vis, "glossy", True) else 0)
                                    | (AREA_TRANSMISSION if getattr(vis, "transmission", True) else 0))}
    if env is not None:
        # world_color: the map's mean (the albedo pass's background); rays
        # that escape see the map itself (envmap.background_radiance)
        radiance = envmap.envmap_mean(env["image"]) * env["scale"]
        node = env["node"]
        closest = getattr(node, "interpolation", "Linear") == "Closest"
        if node is not None and getattr(node, "interpolation", "Linear") not in ("Linear", "Closest"):
            warnings.append(f"World: Environment Texture '{node.name}': interpolation '{node.interpolation}' "
                            "is seen as Linear")
        seen.update({"world_env_image": env["image"], "world_env_lookup": np.asarray(env["lookup"], np.float32),
                "world_env_scale": np.asarray(env["scale"], np.float32), "world_env_closest": np.int32(closest)})
        if env.get("bounce"):
            # a Light Path graph after a bounce: its map per ray kind
            seen.update({"world_env_bounce_images": np.stack([m for _, m in env["bounce"]]).astype(np.float32),
                         "world_env_bounce_flags": np.array([f for f, _ in env["bounce"]], np.int32)})
        sun = env.get("sun")
        if sun is not None:
            # a sky's sun disc split off the map (bake_world.py): seen on top
            # of it by escaping rays (envmap.background_radiance)
            seen.update({"world_sun_patch": sun.radiance, "world_sun_frame": np.asarray(sun.frame, np.float32),
                         "world_sun_extent": np.float32(sun.extent), "world_sun_half": np.float32(sun.half)})
            radiance = radiance + sun_patch.patch_power(sun) / (4.0 * math.pi)
    world_color = np.ascontiguousarray(radiance, np.float32)
    lit = radiance if env is None or env.get("light") is None else envmap.envmap_mean(env["light"]) * env["scale"]
    if not (lit.max() > 0):
        return world_color, {**_empty(), **seen}, warnings
    n = int(budget)
    if n <= 0:
        warnings.append("World: the light budget for the world is 0, the world lights nothing "
                        "(it stays visible as the background)")
        return world_color, {**_empty(), **seen}, warnings
    if env is not None:
        # the lighting map: the graph's value for light emission where it
        # reads Light Path (_graph_map), else the map seen
        image = env["image"] if env.get("light") is None else env["light"]
        scale = env["scale"]
        if np.ptp(scale) > 0:
            image = image * scale.astype(np.float32)
            strength = 1.0
        else:
            strength = float(scale[0])
        # each light stands for the spacing of the samples about it: the
        # lobes it lights are widened by it (envmap.envmap_lights)
        direction, irradiance, solid_angle = envmap.envmap_lights(image, n, seed, rotation=env["rotation"],
                                                                  strength=strength)
        if env.get("sun") is not None:
            # the sun disc as its own directional lights (Cycles' sun
            # guiding: the disc is sampled apart from the map, scene/light.cpp)
            disc = sun_patch.patch_lights(env["sun"])
            direction, irradiance, solid_angle = (np.concatenate([a, b]) for a, b in
                                                  zip((direction, irradiance, solid_angle), disc))
    else:
        direction, irradiance = conversions.uniform_sky_to_directional(radiance, n, seed)
        # each light stands for 4 pi / n: the lobes it lights are widened
        # by it (lightcuts_core.shading.widened_exponent)
        solid_angle = np.full(direction.shape[0], conversions.sky_sample_solid_angle(n), np.float32)
    return world_color, {"directional_direction": np.ascontiguousarray(direction, np.float32),
                         "directional_irradiance": np.ascontiguousarray(irradiance, np.float32),
                         "directional_solid_angle": solid_angle, **seen}, warnings
