"""Matched scenes for the converter and procedural nodes that issue 13's
section 1 lists (Math, Vector Math, Hue/Saturation, RGB Curves,
Bright/Contrast, Gamma, Invert, Mix, Map Range, Clamp, Separate/Combine,
Checker, Gradient, Texture Coordinate's Generated and Object outputs,
Clip / Extend) and node groups, built in code with bpy: the same scene is
rendered by Cycles (tests/data/make_converter_refs.py, once, kept as EXR
tests/data/cycles_conv_<kind>.exr) and by the Lightcuts engine
(tests/addon/test_converters_cycles.py).

Every scene is texture_scenes' floor view (64 x 48 pixels, a black world,
two suns of angle 0: direct light is exact in both renderers) over two
planes side by side, each a Lambert (Diffuse BSDF roughness 0) material
whose Color is the kind's node chain on the plane's UVs (u, v in [0, 1]),
one variant per plane:

- ``hue_sat``: Hue/Saturation/Value of Saturation 1.8 and 0.5 (Cycles
  clamps the saturation to [0, 1]: svm_node_hsv's saturatef);
- ``math``: Arcsine and Arccosine over [-1.5, 1.5] (Cycles clamps their
  argument: safe_asinf / safe_acosf), Ping-Pong, Wrap, Smooth Minimum,
  Power, Floored Modulo, Snap;
- ``vector_math``: Cross Product, Reflect, Fraction, Dot Product,
  Normalize, Project;
- ``vector_math_more``: Refract (IOR 1.6: total internal reflection over
  part of the plane), Faceforward; Power (a negative base), Sign, Wrap;
- ``curves``: RGB Curves with a bent combined and red curve, on a colour
  whose red channel goes to 1.4 (past the curves' end Cycles extrapolates
  the end segment when the mapping's Extend is Extrapolated, Blender's
  default: svm_node_rgb_curves' rgb_ramp_lookup(..., extrapolate)) and at
  Fac 0.6;
- ``color_ops``: Bright/Contrast; Gamma then Invert;
- ``mix``: Mix (colour) Overlay, Screen, Divide, Linear Light; Mix (float);
- ``mix_more``: Mix (colour) Burn, Dodge, Soft Light; Hue, Saturation,
  Color, Value;
- ``color_modes``: Combine Color HSV into Separate Color HSL, Combine HSL
  into Separate HSV;
- ``map_range``: Map Range (linear, clamped and not) and Clamp (min max);
- ``procedural``: Checker on Generated coordinates; Gradient (radial,
  diagonal, easing) through Mapping on Object coordinates;
- ``coords``: an image texture on Object coordinates (Clip) and on
  Generated coordinates (Extend);
- ``uv_maps``: an image on a second UV map through a UV Map node; Mapping
  of type Texture, Vector and Normal into a Linear, Mirror lookup;
- ``bright_albedo``: albedos above 1 (Bright/Contrast into a Diffuse BSDF,
  Hue/Saturation Value 1.3 into a Principled Base Color), which Cycles
  does not clamp;
- ``math_edges``: Gamma 0 on a colour with a zero channel; Compare of
  values 5e-6 apart with Epsilon 0;
- ``normal_coords``: Texture Coordinate > Normal (object space) as a colour
  on bent, tilted, smooth-shaded planes;
- ``rgb_to_bw``: RGB to BW of a varying colour;
- ``float_vector_curves``: Float Curve (extrapolated past its end),
  Vector Curves;
- ``map_range_smooth``: Map Range (float) Smooth Step, Smoother Step
  and Stepped, with From Min > From Max in some (mirrored), clamped to a
  reversed To range;
- ``map_range_vector``: Map Range (vector) Linear clamped, Stepped,
  Smooth Step, Smoother Step on the UVs;
- ``clamp_range``: Clamp of type Range with Min > Max (swapped) and with
  Min < Max, and Min Max with Min > Max (the Max);
- ``vector_rotate``: Vector Rotate of the UVs about a centre: axis and
  angle, Z axis inverted (plane 0); X axis, Euler XYZ and Euler inverted
  (plane 1);
- ``normal_node``: the Normal node's Dot with the Geometry normal of the
  bent planes (its direction tilted), and its Normal output as a colour;
- ``vector_transform``: Vector Transform on bent, tilted, non-uniformly
  scaled planes: the Geometry position World -> Object (Point) and its
  normal World -> Object (Normal), a vector Object -> Camera (plane 0);
  the position World -> Camera (Point), a normal Camera -> World, the
  Texture Coordinate's object-space Normal Object -> World, a point
  Camera -> Object (plane 1);
- ``camera_nodes``: Camera Data's View Z Depth, View Distance and View
  Vector (plane 0); Texture Coordinate's Camera, Reflection and Object of
  another (rotated, scaled) object (plane 1), on bent, tilted planes;
- ``fresnel``: Fresnel (IOR 1.45) and Layer Weight Facing (blend 0.3)
  (plane 0); Layer Weight Fresnel (blend 0.6), Facing (blend 0.8) and a
  Fresnel of IOR 2.2 on a tilted linked normal (plane 1, turned over: seen
  from behind, Cycles' backfacing branches), on bent planes;
- ``normal_map_spaces``: Normal Maps in object space (strength 0.7) plus
  Blender world space (plane 0), world space plus Blender object space
  (strength 1.5, plane 1), their sum into the Diffuse BSDF's Normal, on
  planes tilted, rotated and scaled (1.0, 0.8, 1.3);
- ``object_info``: Object Info's Location, Color, Alpha, Object Index,
  Material Index and Random of two objects of different colours, pass
  indices and names;
- ``backface``: both bent planes turned over (seen from behind: Cycles'
  sd->N and sd->Ng negated, shader_setup_from_ray): the Geometry node's
  Normal, True Normal and Incoming as colours, the Normal tilted into the
  Diffuse BSDF's Normal (plane 0); Texture Coordinate's Normal (object
  space, from sd->N), a tangent-space Normal Map into the Normal (plane 1);
- ``bump_backface``: both bent planes turned over (seen from behind), a
  Bump node into the Diffuse BSDF's Normal: Height sin(9 u + 2 v),
  Strength 0.8, Distance 0.1 (plane 0); Height 3 u v inverted, Strength
  1, Distance 0.05 (plane 1); the colour _uv_colour's;
- ``wavelength``: Wavelength of 380 + 400 u nm (plane 0) and of 360 + 440 v
  nm (plane 1: beyond the table's 380-780 nm, black; 375-380 nm Cycles'
  extrapolation) as the Diffuse colour;
- ``noise_blackbody``: White Noise (Cycles' hashes of the float bits) of
  UV cells (floor(6 u), floor(4 v): the same floats in both renderers), 2D
  Color and 3D Value (plane 0), 1D and 4D with W, and an unlinked 3D
  Vector (plane 1); Blackbody of a temperature from 1000 K to 13000 K
  along u (every interval of Cycles' fit) into the colour (both);
- ``tangent``: the Tangent node as a colour on bent, tilted, non-uniformly
  scaled planes: Radial about Z and about X (plane 0), the UV map's
  tangent and Radial about Y (plane 1);
- ``window``: Texture Coordinate's Window (the camera's projection of the
  hit, [0, 1] over the frame) as a colour (plane 0) and through Math (the
  fraction of 5 x, plane 1), on bent, tilted planes;
- ``noise_texture``: the Noise Texture evaluated per hit (lightcuts_core.noise).
  Plane 0 has no UV map: a 3D fBM Color on the default (Generated)
  coordinates (fractional Detail, Distortion) mixed towards orange by the
  Fac of a 2D Ridged Multifractal on Object coordinates; plane 1 (UVs): a
  4D fBM Color on the UVs through Mapping (W 0.37) mixed towards blue by
  a 3D Hetero Terrain's Fac (through Mix's clamped factor);
- ``voronoi_texture``: the Voronoi Texture evaluated per hit
  (lightcuts_core.voronoi). Plane 0 has no UV map: a 3D F1 Color on the
  default (Generated) coordinates, darkened towards the cells' edges by a
  2D Distance to Edge on Object coordinates; plane 1 (UVs through
  Mapping): a 2D Smooth F1 Manhattan Color (fractal Detail 1.5,
  Normalize) times a 4D F2 Minkowski Distance (W 0.6, Normalize);
- ``wave_magic``: the Wave and Magic Textures evaluated per hit
  (lightcuts_core.wave, .magic). Plane 0 has no UV map: a Magic (Depth 2)
  Color on the default (Generated) coordinates mixed towards yellow by a
  spherical Rings Wave (saw profile, Distortion 2) on Object coordinates;
  plane 1 (UVs through Mapping): a Bands Wave along X (triangle profile,
  Phase 0.4) times a Magic of Depth 4;
- ``brick_texture``: the Brick Texture evaluated per hit
  (lightcuts_core.brick). Plane 0 has no UV map: bricks on the default
  (Generated) coordinates (Offset 0.3 every 3rd row, a smooth mortar, Bias);
  plane 1 (UVs through Mapping): Squash 1.5 every 2nd row, a sharp mortar,
  its Color1 linked from a Bands Wave;
- ``procedural_bump``: Bump nodes fed by procedural heights on grey
  planes: a 3D Noise (Detail 3) on Generated coordinates, **no UV map**
  (plane 0); a Voronoi Smooth F1 Distance times a Wave, on UVs through
  Mapping (plane 1); Bump Strength 1, Distance 0.2;
- ``texture_mapping``: texture nodes' own TexMapping (node.texture_mapping,
  lightcuts_core.texture_mapping). Plane 0 has no UV map: a 3D Noise Color on
  the default (Generated) coordinates through a Texture-type mapping
  (translation, rotation, scale) mixed towards green by a Voronoi F1
  Distance on Object coordinates through a Point-type mapping; plane 1
  (UVs): a spherical Gradient's Fac through a Texture-type mapping with
  swapped axes, translation, rotation and scale mixing two colours, times a
  Brick (smooth mortar) through a Vector-type mapping (its translation
  unused, Z unmapped);
- ``gabor_texture``: the Gabor Texture evaluated per hit (lightcuts_core.gabor).
  Plane 0 has no UV map: a 3D Gabor (Anisotropy 0.4) Value on the default
  (Generated) coordinates mixing two colours, brightened by its Intensity;
  plane 1 (UVs through Mapping): a 2D anisotropic Gabor's Phase through
  sin(2 pi Phase) (continuous across the phase's wrap) mixing two colours,
  times a 3D isotropic Gabor's Value on the UVs;
- ``wireframe``: the Wireframe node in world units (Size; the triangles'
  edges, each plane's quad two triangles). Plane 0 has no UV map: Size 0.2
  mixing two colours; plane 1: Size 0.35 darkening the UV colour;
- ``ambient_occlusion``: the Ambient Occlusion node beside a wall (2 x
  0.6 m, standing across each plane at y = 0.6, grey Lambert): its Color
  output (the UV colour times AO, Distance 0.8, 16 samples) into the
  colour (plane 0); its AO output (Distance 0: the World's AO distance,
  Cycles' NODE_AO_GLOBAL_RADIUS) through Math into the red channel, and an
  Inside AO (Distance 0.5) into the blue (plane 1);
- ``wireframe_pixel``: the Wireframe node with Pixel Size (Cycles' ray
  differentials: the wire's width in pixels wherever it is seen) on planes
  of 6 x 6 quads: Size 1.5 px mixing two colours (plane 0), 3 px darkening
  the UV colour (plane 1);
- ``bevel``: the Bevel node into the Diffuse BSDF's Normal, on each plane
  and on a box standing on it (1.6 x 2.4 x 0.5 m, flat-shaded, an object of
  its own, open at the bottom: the plane's bevel does not see it, as
  Cycles' same-object rule):
  Radius 0.1, 8 samples (plane 0); Radius 0.2, 16 samples with a tilted
  Normal input (plane 1);
- ``wireframe_pixel_ortho``: ``wireframe_pixel`` under an orthographic
  camera (Ortho Scale 6: Cycles' dP the pixel's width, dD 0);
- ``info_nodes``: the Info nodes on a mesh, every output (a vector's
  components each) weighted into the UV colour's channels: Hair Info and
  Point Info (plane 0), Particle Info and Volume Info (plane 1), which
  Cycles evaluates on triangles as constants (0 but Particle Info's Random
  of its dummy particle 0; the meshes carry float attributes named
  density, flame, temperature and a colour attribute named color, which
  Volume Info does not read on a surface);
- ``environment_texture``: the Environment Texture on a surface
  (lightcuts_core.environment_texture). Plane 0: equirectangular, its
  Vector unlinked (Cycles' default: the hit's world position) moved by the
  node's own TexMapping (Point, translation (0, 0, -0.8): directions below
  the horizon), an 8-bit sRGB image, Linear; plane 1: Mirror Ball of the
  Texture Coordinate's Reflection (view-dependent), a float Non-Color
  image, Closest;
- ``light_falloff``: the Light Falloff node of the camera rays' length
  (4.5 to 7 m): its Linear (Strength 0.12) into the red channel, its
  Quadratic with Smooth 6 (Strength 0.9) into the green (plane 0); its
  Constant (Strength 0.018, Smooth 9) into the red, the Linear of the same
  node into the blue (plane 1); the export names the places without a ray
  (its warning expected by the test);
- ``sky_texture``: the Sky Texture's Preetham model (lightcuts_core.sky).
  Plane 0: Vector unlinked (Cycles' default on a surface: the Generated
  coordinates, read unnormalised), turbidity 2.2; plane 1: turbidity 5, a
  lower sun, the Vector normalize(Object + (0, 0, 1.5)) (directions round
  the zenith and the sun);
- ``shader_to_rgb``: Shader to RGB (EEVEE-only; Cycles 5.0.1 drops its
  links, so each input it feeds takes its own value): its Color (of an
  Emission) into the Diffuse Color (0.2, 0.5, 0.7) (plane 0); its Alpha
  into the red (0.6) of a Combine Color whose green is the UV's u (plane
  1); the export names it (its warning expected by the test);
- ``ies_texture``: the IES Texture on a surface (lightcuts_core.ies).
  Plane 0: a profile of vertical angles 0-180 degrees as a text block
  (``IES_ALL_ROUND``), its Vector unlinked (Cycles' default on a surface:
  the incoming direction, towards the camera: upward, 90-180 degrees),
  Strength 3; plane 1: tests/data/ies/asymmetric_spot.ies (0-90
  degrees) from its file, the Vector Object + (0, 0, -0.8) (unnormalised),
  Strength 0.01, as the green and blue over a red of 0.3;
- ``group``: one node group (Hue/Saturation and Math inside, a colour and
  a float input) used twice per material with different inputs, and a
  nested group.
"""

from __future__ import annotations

import math

import bpy
import numpy as np

import texture_scenes as ts

# the kinds test_converters_cycles renders (and make_converter_refs.py makes)
KINDS = ("hue_sat", "math", "vector_math", "curves", "color_ops", "mix", "map_range", "procedural", "coords", "group", "vector_math_more", "mix_more", "color_modes", "uv_maps", "bright_albedo", "math_edges", "normal_coords", "rgb_to_bw", "float_vector_curves", "map_range_smooth", "map_range_vector", "clamp_range", "vector_rotate", "normal_node", "vector_transform", "camera_nodes", "fresnel", "normal_map_spaces", "object_info", "backface", "noise_blackbody", "tangent", "window", "noise_texture", "voronoi_texture", "wave_magic", "brick_texture", "procedural_bump", "texture_mapping", "gabor_texture", "bump_backface", "wavelength", "wireframe", "ambient_occlusion", "info_nodes", "wireframe_pixel", "environment_texture", "light_falloff", "sky_texture", "shader_to_rgb", "ies_texture", "bevel", "wireframe_pixel_ortho", "particle_info")
BENT = ("normal_coords", "normal_node", "vector_transform", "camera_nodes", "fresnel", "backface", "tangent", "window",
        "bump_backface")   # the kinds on bent, tilted, smooth planes
SAMPLES = 64   # Cycles samples per reference (pixel-centre sampling, suns: no noise but the AA filter's)


def _uv(nt):
    """(u, v) float outputs of the material's UV map."""
    coords = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(coords.outputs["UV"], sep.inputs[0])
    return sep.outputs["X"], sep.outputs["Y"]


def _math(nt, op, a, b=None, c=None, clamp=False):
    """A Math node of operation op; a, b, c sockets or numbers."""
    node = nt.nodes.new("ShaderNodeMath")
    node.operation = op
    node.use_clamp = clamp
    for i, x in enumerate((a, b, c)):
        if x is None:
            continue
        if isinstance(x, (int, float)):
            node.inputs[i].default_value = float(x)
        else:
            nt.links.new(x, node.inputs[i])
    return node.outputs[0]


def _lin(nt, x, scale, offset):
    """x * scale + offset (Math Multiply Add)."""
    return _math(nt, "MULTIPLY_ADD", x, scale, offset)


def _rgb(nt, r, g, b):
    """Combine Color (RGB) of three sockets or numbers."""
    node = nt.nodes.new("ShaderNodeCombineColor")
    for i, x in enumerate((r, g, b)):
        if isinstance(x, (int, float)):
            node.inputs[i].default_value = float(x)
        else:
            nt.links.new(x, node.inputs[i])
    return node.outputs[0]


def _uv_colour(nt):
    """A colour that varies over the plane: (0.05 + 0.9 u, 0.3 + 0.5 v, 0.5)."""
    u, v = _uv(nt)
    return _rgb(nt, _lin(nt, u, 0.9, 0.05), _lin(nt, v, 0.5, 0.3), 0.5)


def _planes(scene, kind, colour_of):
    """Two planes (2.4 x 4 m, x = -1.3 and 1.3), plane k's Diffuse Color
    colour_of(nt, k) (a socket)."""
    for k, x in enumerate((-1.3, 1.3)):
        mat, nt, bsdf = ts._node_material(f"{kind}{k}")
        colour = colour_of(nt, k)
        colour, target = colour if isinstance(colour, tuple) else (colour, bsdf.inputs["Color"])
        nt.links.new(colour, target)
        ob = ts._grid(f"Plane{k}", *((12, 12) if kind in BENT else (6, 6) if kind.startswith("wireframe_pixel")
                                     else (1, 1)),
                      2.4, 4.0)
        ob.location = (x, 0.0, 0.0)
        ob.data.materials.append(mat)
        if kind in BENT:
            _bend(ob, k)
        if (kind == "fresnel" and k == 1) or kind in ("backface", "bump_backface"):
            ob.rotation_euler.x += math.pi     # (seen from behind: Cycles' backfacing branches)
        if kind == "object_info":
            ob.color = ((0.9, 0.4, 0.2, 0.6), (0.3, 0.8, 0.5, 0.9))[k]
            ob.pass_index = 2 + 5 * k
            ob.location.y = 0.4 * k
        if kind == "normal_map_spaces":
            ob.rotation_euler = ((0.25, 0.0, 0.3), (-0.2, 0.15, -0.4))[k]
            ob.scale = (1.0, 0.8, 1.3)
        if kind in ("vector_transform", "tangent"):
            ob.scale = (0.9, 0.75, 0.6)        # (normals: by the inverse transpose)
        if kind in ("noise_texture", "voronoi_texture", "wave_magic", "brick_texture", "procedural_bump",
                    "texture_mapping", "gabor_texture", "wireframe") and k == 0:
            ob.data.uv_layers.remove(ob.data.uv_layers[0])     # (no UV map: nothing to bake over)
        if kind == "info_nodes":
            _info_attributes(ob)
        if kind == "uv_maps":
            # a second UV map, "Decals": the first rotated by 90 degrees and scaled 1.5
            uv = ob.data.uv_layers["UVMap"].uv
            decals = ob.data.uv_layers.new(name="Decals")
            for i, item in enumerate(uv):
                u, v = item.vector
                decals.uv[i].vector = (1.5 * v, 1.5 * (1.0 - u))
    ts._floor_view(scene)


def _hue_sat(nt, k):
    node = nt.nodes.new("ShaderNodeHueSaturation")
    hue, sat, val, fac = ((0.35, 1.8, 0.9, 1.0), (0.6, 0.5, 1.05, 0.7))[k]
    node.inputs["Hue"].default_value = hue
    node.inputs["Saturation"].default_value = sat
    node.inputs["Value"].default_value = val
    node.inputs["Fac"].default_value = fac
    nt.links.new(_uv_colour(nt), node.inputs["Color"])
    return node.outputs[0]


def _math_chain(nt, k):
    u, v = _uv(nt)
    if k == 0:
        r = _lin(nt, _math(nt, "ARCSINE", _lin(nt, u, 3.0, -1.5)), 0.28, 0.5)       # [-1.5, 1.5]
        g = _lin(nt, _math(nt, "ARCCOSINE", _lin(nt, v, 3.0, -1.5)), 0.25, 0.1)
        b = _lin(nt, _math(nt, "PINGPONG", _lin(nt, u, 3.0, 0.0), 0.7), 1.0, 0.1)
        return _rgb(nt, r, g, b)
    r = _lin(nt, _math(nt, "WRAP", _lin(nt, u, 4.0, 0.0), 1.0, 0.2), 0.8, 0.1)
    g = _lin(nt, _math(nt, "SMOOTH_MIN", u, v, 0.3), 0.7, 0.2)
    pw = _math(nt, "POWER", v, 2.2)
    fm = _math(nt, "FLOORED_MODULO", _lin(nt, u, 2.0, -1.3), 0.45)
    snap = _math(nt, "SNAP", v, 0.25)
    b = _lin(nt, _math(nt, "ADD", _math(nt, "ADD", pw, fm), snap), 0.3, 0.1)
    return _rgb(nt, r, g, b)


def _vector_math(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")

    def vm(op, a, b=None):
        node = nt.nodes.new("ShaderNodeVectorMath")
        node.operation = op
        nt.links.new(a, node.inputs[0])
        if b is not None:
            if isinstance(b, tuple):
                node.inputs[1].default_value = b
            else:
                nt.links.new(b, node.inputs[1])
        return node

    uv = coords.outputs["UV"]
    if k == 0:
        cross = vm("CROSS_PRODUCT", uv, (0.3, 0.5, 0.8)).outputs["Vector"]
        refl = vm("REFLECT", cross, (1.0, 1.0, 0.3)).outputs["Vector"]
        out = vm("ABSOLUTE", refl).outputs["Vector"]
        return vm("ADD", vm("MULTIPLY", out, (0.8, 0.8, 0.8)).outputs["Vector"], (0.05, 0.05, 0.05)).outputs["Vector"]
    frac = vm("FRACTION", vm("MULTIPLY", uv, (3.0, 2.0, 1.0)).outputs["Vector"]).outputs["Vector"]
    dot = vm("DOT_PRODUCT", uv, (0.6, 0.3, 0.0)).outputs["Value"]
    proj = vm("PROJECT", frac, (1.0, 0.5, 0.2)).outputs["Vector"]
    norm = vm("NORMALIZE", vm("ADD", proj, (0.2, 0.2, 0.2)).outputs["Vector"]).outputs["Vector"]
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(norm, sep.inputs[0])
    return _rgb(nt, _lin(nt, sep.outputs["X"], 0.8, 0.1), _lin(nt, dot, 0.9, 0.1), _lin(nt, sep.outputs["Z"], 0.8, 0.1))


def _vector_math_more(nt, k):
    """Refract, Faceforward (plane 0); Power, Sign, Wrap (plane 1)."""
    coords = nt.nodes.new("ShaderNodeTexCoord")

    def vm(op, a, b=None, c=None, scale=None):
        node = nt.nodes.new("ShaderNodeVectorMath")
        node.operation = op
        for i, x in enumerate((a, b, c)):
            if isinstance(x, tuple):
                node.inputs[i].default_value = x
            elif x is not None:
                nt.links.new(x, node.inputs[i])
        if scale is not None:
            node.inputs["Scale"].default_value = scale
        return node.outputs["Vector"]

    def xyz(v):
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(v, sep.inputs[0])
        return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]

    uv = coords.outputs["UV"]
    if k == 0:
        incident = vm("NORMALIZE", vm("SUBTRACT", uv, (0.5, 0.5, 0.6)))
        refr = xyz(vm("ABSOLUTE", vm("REFRACT", incident, (0.0, 0.3, 1.0), scale=1.6)))   # IOR 1.6: some k < 0
        face = xyz(vm("FACEFORWARD", (0.3, 0.3, 0.3), vm("SUBTRACT", uv, (0.5, 0.5, 0.0)), (1.0, 0.4, 0.0)))
        return _rgb(nt, _lin(nt, refr[0], 0.8, 0.1), _lin(nt, face[0], 1.0, 0.4), _lin(nt, refr[2], 0.6, 0.1))
    power = xyz(vm("POWER", vm("SUBTRACT", vm("MULTIPLY", uv, (1.5, 1.0, 1.0)), (0.3, 0.2, 0.0)), (2.0, 0.5, 1.0)))
    sign = xyz(vm("SIGN", vm("SUBTRACT", uv, (0.5, 0.3, 0.0))))
    wrap = xyz(vm("WRAP", vm("MULTIPLY", uv, (3.0, 3.0, 1.0)), (1.0, 1.0, 1.0), (0.2, 0.2, 0.2)))
    g = _math(nt, "ADD", _lin(nt, power[1], 0.5, 0.3), _math(nt, "MULTIPLY", sign[1], 0.15))
    return _rgb(nt, _lin(nt, power[0], 0.3, 0.05), g, _lin(nt, wrap[0], 0.7, 0.05))


def _curves(nt, k):
    node = nt.nodes.new("ShaderNodeRGBCurve")
    mapping = node.mapping
    mapping.curves[3].points.new(0.4, 0.6)            # combined: brightens the mid-tones
    mapping.curves[0].points.new(0.5, 0.3)            # red: darkens its mid-tones
    mapping.update()
    u, v = _uv(nt)
    if k == 0:
        colour = _rgb(nt, _lin(nt, u, 1.35, 0.05), _lin(nt, v, 0.8, 0.1), 0.4)    # red up to 1.4
    else:
        colour = _uv_colour(nt)
        node.inputs["Fac"].default_value = 0.6
    nt.links.new(colour, node.inputs["Color"])
    # (scaled below 1: the engine clamps albedos to 1, Cycles does not: docs/ACCURACY.md)
    return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, node.outputs[0], (0.65, 0.65, 0.65, 1.0))


def _rgb_to_bw(nt, k):
    """RGB to BW (the colour's luminance) of a varying colour, into red (plane
    0) and into a grey (plane 1)."""
    colour = _uv_colour(nt)
    node = nt.nodes.new("ShaderNodeRGBToBW")
    nt.links.new(colour, node.inputs["Color"])
    u, v = _uv(nt)
    if k == 0:
        return _rgb(nt, node.outputs[0], _lin(nt, v, 0.4, 0.2), 0.3)
    return node.outputs[0]


def _float_vector_curves(nt, k):
    """Float Curve on u * 1.3 (past the curve's end: extrapolated) at Factor
    0.8 (plane 0); Vector Curves on the UVs, X and Y bent (plane 1)."""
    u, v = _uv(nt)
    if k == 0:
        node = nt.nodes.new("ShaderNodeFloatCurve")
        node.mapping.curves[0].points.new(0.3, 0.6)
        node.mapping.update()
        node.inputs["Factor"].default_value = 0.8
        nt.links.new(_lin(nt, u, 1.3, 0.0), node.inputs["Value"])
        return _rgb(nt, _lin(nt, node.outputs[0], 0.6, 0.05), _lin(nt, v, 0.5, 0.2), 0.4)
    coords = nt.nodes.new("ShaderNodeTexCoord")
    node = nt.nodes.new("ShaderNodeVectorCurve")
    node.mapping.curves[0].points.new(0.4, 0.1)
    node.mapping.curves[1].points.new(0.5, 0.8)
    node.mapping.update()
    nt.links.new(coords.outputs["UV"], node.inputs["Vector"])
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(node.outputs[0], sep.inputs[0])
    return _rgb(nt, _lin(nt, sep.outputs["X"], 0.7, 0.1), _lin(nt, sep.outputs["Y"], 0.7, 0.1), 0.35)


def _color_ops(nt, k):
    colour = _uv_colour(nt)
    if k == 0:
        node = nt.nodes.new("ShaderNodeBrightContrast")
        node.inputs["Bright"].default_value = -0.1
        node.inputs["Contrast"].default_value = 0.3
        nt.links.new(colour, node.inputs["Color"])
        return node.outputs[0]
    gamma = nt.nodes.new("ShaderNodeGamma")
    gamma.inputs["Gamma"].default_value = 2.2
    nt.links.new(colour, gamma.inputs["Color"])
    inv = nt.nodes.new("ShaderNodeInvert")
    inv.inputs["Fac"].default_value = 0.7
    nt.links.new(gamma.outputs[0], inv.inputs["Color"])
    return inv.outputs[0]


def _mix_node(nt, data_type, blend, fac, a, b):
    node = nt.nodes.new("ShaderNodeMix")
    node.data_type = data_type
    if data_type == "RGBA":
        node.blend_type = blend
    ia, ib, out = {"RGBA": (6, 7, 2), "FLOAT": (2, 3, 0)}[data_type]
    for i, x in ((0, fac), (ia, a), (ib, b)):
        if isinstance(x, (int, float)):
            node.inputs[i].default_value = float(x)
        elif isinstance(x, tuple):
            node.inputs[i].default_value = x
        else:
            nt.links.new(x, node.inputs[i])
    return node.outputs[out]


def _mix(nt, k):
    u, v = _uv(nt)
    colour = _uv_colour(nt)
    if k == 0:
        over = _mix_node(nt, "RGBA", "OVERLAY", u, colour, (0.7, 0.2, 0.6, 1.0))
        return _mix_node(nt, "RGBA", "SCREEN", v, over, (0.2, 0.4, 0.1, 1.0))
    div = _mix_node(nt, "RGBA", "DIVIDE", 0.5, colour, (1.2, 1.5, 0.9, 1.0))
    lin = _mix_node(nt, "RGBA", "LINEAR_LIGHT", u, div, (0.45, 0.4, 0.5, 1.0))
    f = _mix_node(nt, "FLOAT", None, v, 0.2, 0.9)
    return _mix_node(nt, "RGBA", "MULTIPLY", f, lin, (0.9, 0.7, 0.8, 1.0))


def _mix_more(nt, k):
    """The Mix (colour) blend modes of Cycles' svm_mix beyond _mix's: Burn,
    Dodge, Soft Light (plane 0); Hue, Saturation, Color, Value (plane 1)."""
    u, v = _uv(nt)
    colour = _uv_colour(nt)
    if k == 0:
        burn = _mix_node(nt, "RGBA", "BURN", u, colour, (0.9, 0.6, 0.8, 1.0))
        dodge = _mix_node(nt, "RGBA", "DODGE", v, burn, (0.5, 0.3, 0.6, 1.0))
        return _mix_node(nt, "RGBA", "SOFT_LIGHT", 0.7, dodge, (0.3, 0.8, 0.4, 1.0))
    hue = _mix_node(nt, "RGBA", "HUE", u, colour, (0.2, 0.3, 0.9, 1.0))
    sat = _mix_node(nt, "RGBA", "SATURATION", v, hue, (0.9, 0.1, 0.1, 1.0))
    col = _mix_node(nt, "RGBA", "COLOR", 0.5, sat, (0.1, 0.7, 0.3, 1.0))
    return _mix_node(nt, "RGBA", "VALUE", u, col, (0.3, 0.3, 0.6, 1.0))


def _color_modes(nt, k):
    """Combine / Separate Color in HSV and HSL modes."""
    u, v = _uv(nt)

    def node(kind, mode, inputs):
        n = nt.nodes.new(kind)
        n.mode = mode
        for i, x in enumerate(inputs):
            if isinstance(x, (int, float)):
                n.inputs[i].default_value = float(x)
            else:
                nt.links.new(x, n.inputs[i])
        return n

    if k == 0:
        comb = node("ShaderNodeCombineColor", "HSV", (u, _lin(nt, v, 0.5, 0.4), 0.8))
        sep = node("ShaderNodeSeparateColor", "HSL", ())
    else:
        comb = node("ShaderNodeCombineColor", "HSL", (v, 0.7, _lin(nt, u, 0.4, 0.3)))
        sep = node("ShaderNodeSeparateColor", "HSV", ())
    nt.links.new(comb.outputs[0], sep.inputs[0])
    h, s_, l_ = sep.outputs[0], sep.outputs[1], sep.outputs[2]
    return _rgb(nt, _lin(nt, h, 0.8, 0.1), _lin(nt, s_, 0.7, 0.1), _lin(nt, l_, 0.9, 0.05))


def _map_range(nt, k):
    u, v = _uv(nt)
    node = nt.nodes.new("ShaderNodeMapRange")
    node.clamp = k == 0
    nt.links.new(u, node.inputs["Value"])
    node.inputs["From Min"].default_value = 0.2
    node.inputs["From Max"].default_value = 0.7
    node.inputs["To Min"].default_value = 0.1 if k == 0 else 0.3
    node.inputs["To Max"].default_value = 0.9 if k == 0 else 0.6
    clamp = nt.nodes.new("ShaderNodeClamp")
    nt.links.new(v, clamp.inputs["Value"])
    clamp.inputs["Min"].default_value = 0.25
    clamp.inputs["Max"].default_value = 0.75
    g = node.outputs[0] if k == 0 else _math(nt, "ABSOLUTE", node.outputs[0])
    return _rgb(nt, g, clamp.outputs[0], 0.4)


def _procedural(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")
    if k == 0:
        checker = nt.nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = 5.0
        checker.inputs["Color1"].default_value = (0.9, 0.3, 0.1, 1.0)
        checker.inputs["Color2"].default_value = (0.1, 0.5, 0.8, 1.0)
        nt.links.new(coords.outputs["Generated"], checker.inputs["Vector"])
        return checker.outputs["Color"]
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (0.6, 0.4, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(20))
    nt.links.new(coords.outputs["Object"], mapping.inputs["Vector"])
    fac = []
    for kind in ("RADIAL", "DIAGONAL", "EASING"):
        grad = nt.nodes.new("ShaderNodeTexGradient")
        grad.gradient_type = kind
        nt.links.new(mapping.outputs["Vector"], grad.inputs["Vector"])
        fac.append(_lin(nt, grad.outputs["Fac"], 0.8, 0.1))
    return _rgb(nt, *fac)


def _coords(nt, k):
    image = bpy.data.images.get("Checker") or ts.checker_image("Checker", False)
    coords = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    tex = ts._image_node(nt, image, "Closest", ("CLIP", "EXTEND")[k])
    if k == 0:
        # Object coordinates (metres from the plane's origin) into [0, 1] over the middle 2 m x 2.4 m
        mapping.inputs["Location"].default_value = (0.5, 0.5, 0.0)
        mapping.inputs["Scale"].default_value = (0.5, 0.42, 1.0)
        nt.links.new(coords.outputs["Object"], mapping.inputs["Vector"])
    else:
        # Generated coordinates (the plane's bounds -> [0, 1]) beyond [0, 1] for Extend
        mapping.inputs["Location"].default_value = (-0.2, -0.1, 0.0)
        mapping.inputs["Scale"].default_value = (1.5, 1.3, 1.0)
        nt.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
    # (Clip's outside is black: lifted so that both renderers' pixels count)
    return _mix_node(nt, "RGBA", "ADD", 1.0, tex.outputs["Color"], (0.1, 0.1, 0.1, 1.0))


def _uv_maps(nt, k):
    """An image texture on a second UV map named through a UV Map node
    (plane 0), and through Mapping of type Texture, Vector and Normal on the
    UVs (plane 1), Linear with Mirror extension."""
    image = bpy.data.images.get("Checker") or ts.checker_image("Checker", False)
    if k == 0:
        uvnode = nt.nodes.new("ShaderNodeUVMap")
        uvnode.uv_map = "Decals"
        tex = ts._image_node(nt, image, "Closest", "REPEAT")
        nt.links.new(uvnode.outputs["UV"], tex.inputs["Vector"])
        return tex.outputs["Color"]
    coords = nt.nodes.new("ShaderNodeTexCoord")
    vec = coords.outputs["UV"]
    for kind, loc, rot, scale in (("TEXTURE", (0.2, -0.1, 0.0), (0.0, 0.0, 0.4), (0.6, 0.8, 1.0)),
                                  ("VECTOR", None, (0.0, 0.0, -0.3), (1.4, 1.1, 1.0)),
                                  ("NORMAL", None, (0.1, 0.0, 0.2), (1.0, 2.0, 1.0))):
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.vector_type = kind
        if loc is not None:
            mapping.inputs["Location"].default_value = loc
        mapping.inputs["Rotation"].default_value = rot
        mapping.inputs["Scale"].default_value = scale
        nt.links.new(vec, mapping.inputs["Vector"])
        vec = mapping.outputs["Vector"]
        if kind == "VECTOR":
            # (Normal normalises: keep its input off the plane's z = 0)
            add = nt.nodes.new("ShaderNodeVectorMath")
            add.operation = "ADD"
            add.inputs[1].default_value = (0.0, 0.0, 0.5)
            nt.links.new(vec, add.inputs[0])
            vec = add.outputs["Vector"]
    scale = nt.nodes.new("ShaderNodeVectorMath")
    scale.operation = "MULTIPLY"
    scale.inputs[1].default_value = (2.5, 2.5, 1.0)
    nt.links.new(vec, scale.inputs[0])
    tex = ts._image_node(nt, image, "Linear", "MIRROR")
    nt.links.new(scale.outputs["Vector"], tex.inputs["Vector"])
    return tex.outputs["Color"]


def _bright_albedo(nt, k):
    """Albedos above 1, which Cycles does not clamp (a Diffuse BSDF's colour
    is its closure weight; a Principled BSDF's diffuse lobe takes its
    unclamped Base Color): Bright/Contrast of contrast 0.4 into a Diffuse
    BSDF (red up to 1.23, plane 0); Hue/Saturation Value 1.3 into a
    Principled BSDF's Base Color (up to 1.24, plane 1)."""
    colour = _uv_colour(nt)
    if k == 0:
        node = nt.nodes.new("ShaderNodeBrightContrast")
        node.inputs["Bright"].default_value = 0.1
        node.inputs["Contrast"].default_value = 0.4
        nt.links.new(colour, node.inputs["Color"])
        return node.outputs[0]
    node = nt.nodes.new("ShaderNodeHueSaturation")
    node.inputs["Value"].default_value = 1.3
    nt.links.new(colour, node.inputs["Color"])
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    principled = nt.nodes.new("ShaderNodeBsdfPrincipled")
    principled.inputs["Roughness"].default_value = 1.0
    principled.inputs["Specular IOR Level"].default_value = 0.0      # (a diffuse base only)
    nt.links.new(principled.outputs[0], out.inputs["Surface"])
    return node.outputs[0], principled.inputs["Base Color"]


def _math_edges(nt, k):
    """Gamma 0 (Cycles: white, whatever the colour; plane 0, a colour with a
    zero channel) and Compare of two values 5e-6 apart with Epsilon 0
    (Cycles: |a - b| <= max(epsilon, FLT_EPSILON), so unequal; plane 1)."""
    u, v = _uv(nt)
    if k == 0:
        gamma = nt.nodes.new("ShaderNodeGamma")
        gamma.inputs["Gamma"].default_value = 0.0
        nt.links.new(_rgb(nt, u, 0.0, 0.5), gamma.inputs["Color"])
        # (white x 0.6: below 1)
        return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, gamma.outputs[0], (0.6, 0.5, 0.4, 1.0))
    same = _math(nt, "COMPARE", u, _math(nt, "ADD", u, 5e-6), 0.0)
    return _rgb(nt, _lin(nt, same, 0.6, 0.2), _lin(nt, v, 0.5, 0.2), 0.4)


def _normal_coords(nt, k):
    """Texture Coordinate > Normal (Cycles: the shading normal in object
    space) as a colour, 0.5 + 0.4 n, on bent, tilted, smooth-shaded planes
    (_planes)."""
    coords = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(coords.outputs["Normal"], sep.inputs[0])
    return _rgb(nt, *(_lin(nt, sep.outputs[c], 0.4, 0.5) for c in "XYZ"))


def _bend(ob, k):
    """A 12 x 12 grid bent into a wave (smooth shaded) and tilted: its
    object-space normals vary and differ from the world-space ones."""
    me = ob.data
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    co[:, 2] = 0.25 * np.sin(2.2 * co[:, 0] + 1.3 * co[:, 1] + k)
    me.vertices.foreach_set("co", co.ravel())
    me.shade_smooth()
    me.update()
    ob.rotation_euler = ((math.radians(25), 0.0, 0.0), (0.0, math.radians(-20), math.radians(35)))[k]


def _map_range_node(nt, x, mode, lo_hi, to, data_type="FLOAT", clamp=False, steps=None):
    """A Map Range node: x a socket, lo_hi (From Min, From Max), to (To Min, To Max)."""
    node = nt.nodes.new("ShaderNodeMapRange")
    node.data_type = data_type
    node.interpolation_type = mode
    node.clamp = clamp
    idx = {s.identifier: i for i, s in enumerate(node.inputs)}
    vec = data_type == "FLOAT_VECTOR"
    keys = (("Vector", "From_Min_FLOAT3", "From_Max_FLOAT3", "To_Min_FLOAT3", "To_Max_FLOAT3", "Steps_FLOAT3") if vec
            else ("Value", "From Min", "From Max", "To Min", "To Max", "Steps"))
    nt.links.new(x, node.inputs[idx[keys[0]]])
    for key, value in zip(keys[1:], (*lo_hi, *to, steps)):
        if value is not None:
            node.inputs[idx[key]].default_value = value
    return node.outputs["Vector" if vec else "Result"]


def _map_range_smooth(nt, k):
    """Map Range (float) Smooth Step, Smoother Step, Stepped: plane 0 in
    From order, plane 1 with From Min > From Max (Cycles mirrors the smooth
    modes: 1 - smoothstep(max, min, x)) and a clamped, reversed To range."""
    u, v = _uv(nt)
    if k == 0:
        r = _map_range_node(nt, u, "SMOOTHSTEP", (0.2, 0.8), (0.1, 0.9))
        g = _map_range_node(nt, v, "SMOOTHERSTEP", (0.1, 0.7), (0.2, 0.8))
        b = _map_range_node(nt, u, "STEPPED", (0.0, 1.0), (0.1, 0.7), steps=3.0)
        return _rgb(nt, r, g, b)
    r = _map_range_node(nt, u, "SMOOTHSTEP", (0.9, 0.1), (0.85, 0.15), clamp=True)
    g = _map_range_node(nt, v, "SMOOTHERSTEP", (0.8, 0.3), (0.1, 0.8))
    b = _map_range_node(nt, v, "STEPPED", (0.1, 0.9), (0.8, 0.2), clamp=True, steps=2.0)
    return _rgb(nt, r, g, b)


def _map_range_vector(nt, k):
    """Map Range (vector) on the UVs: Linear clamped (plane 0: past its From
    range in u), Stepped (plane 0's blue); Smooth Step, Smoother Step
    (plane 1)."""
    uv = nt.nodes.new("ShaderNodeTexCoord").outputs["UV"]

    def xyz(vec):
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(vec, sep.inputs[0])
        return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]

    if k == 0:
        lin = xyz(_map_range_node(nt, uv, "LINEAR", ((0.2, 0.1, 0.0), (0.6, 0.9, 1.0)),
                                  ((0.1, 0.8, 0.0), (0.9, 0.2, 1.0)), "FLOAT_VECTOR", clamp=True))
        step = xyz(_map_range_node(nt, uv, "STEPPED", ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
                                   ((0.1, 0.1, 0.1), (0.8, 0.8, 0.8)), "FLOAT_VECTOR", steps=(3.0, 5.0, 1.0)))
        return _rgb(nt, lin[0], lin[1], step[0])
    smooth = xyz(_map_range_node(nt, uv, "SMOOTHSTEP", ((0.1, 0.9, 0.0), (0.9, 0.2, 1.0)),
                                 ((0.1, 0.1, 0.0), (0.9, 0.8, 1.0)), "FLOAT_VECTOR", clamp=True))
    smoother = xyz(_map_range_node(nt, uv, "SMOOTHERSTEP", ((0.3, 0.0, 0.0), (0.7, 1.0, 1.0)),
                                   ((0.2, 0.2, 0.0), (0.7, 0.7, 1.0)), "FLOAT_VECTOR"))
    return _rgb(nt, smooth[0], smooth[1], smoother[0])


def _clamp_node(nt, x, kind, lo, hi):
    node = nt.nodes.new("ShaderNodeClamp")
    node.clamp_type = kind
    nt.links.new(x, node.inputs["Value"])
    node.inputs["Min"].default_value = lo
    node.inputs["Max"].default_value = hi
    return node.outputs[0]


def _clamp_range(nt, k):
    """Clamp Range with Min > Max (Cycles swaps them; plane 0) and Min < Max;
    Min Max with Min > Max (the Max everywhere: plane 1's red)."""
    u, v = _uv(nt)
    if k == 0:
        return _rgb(nt, _clamp_node(nt, u, "RANGE", 0.8, 0.3), _clamp_node(nt, v, "RANGE", 0.2, 0.6), 0.4)
    return _rgb(nt, _clamp_node(nt, u, "MINMAX", 0.7, 0.35), _clamp_node(nt, v, "RANGE", 0.75, 0.25),
                _lin(nt, u, 0.5, 0.2))


def _vector_rotate(nt, k):
    """Vector Rotate of the UVs (z = 0) about a centre: Axis Angle about a
    tilted axis, Z axis inverted (plane 0); X axis, Euler XYZ, Euler XYZ
    inverted (plane 1); the results' components as colours."""
    uv = nt.nodes.new("ShaderNodeTexCoord").outputs["UV"]

    def rot(kind, angle=None, axis=None, rotation=None, invert=False, center=(0.5, 0.5, 0.0)):
        node = nt.nodes.new("ShaderNodeVectorRotate")
        node.rotation_type = kind
        node.invert = invert
        nt.links.new(uv, node.inputs["Vector"])
        node.inputs["Center"].default_value = center
        if angle is not None:
            node.inputs["Angle"].default_value = angle
        if axis is not None:
            node.inputs["Axis"].default_value = axis
        if rotation is not None:
            node.inputs["Rotation"].default_value = rotation
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(node.outputs[0], sep.inputs[0])
        return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]

    if k == 0:
        a = rot("AXIS_ANGLE", 0.9, axis=(0.3, 0.2, 1.0))
        b = rot("Z_AXIS", 0.6, invert=True, center=(0.2, 0.7, 0.0))
        return _rgb(nt, _lin(nt, a[0], 0.6, 0.2), _lin(nt, b[1], 0.4, 0.25), _lin(nt, a[2], 1.0, 0.5))
    a = rot("X_AXIS", 0.8, center=(0.0, 0.3, 0.0))
    b = rot("EULER_XYZ", rotation=(0.4, -0.3, 0.7))
    c = rot("EULER_XYZ", rotation=(0.4, -0.3, 0.7), invert=True)
    return _rgb(nt, _lin(nt, a[2], 0.6, 0.4), _lin(nt, b[0], 0.6, 0.2), _lin(nt, c[1], 0.6, 0.2))


def _normal_node(nt, k):
    """The Normal node's Dot with the Geometry (shading) normal of the bent,
    smooth planes (_planes), direction tilted per plane, and its Normal
    output (a constant) scaled into the colour."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    node = nt.nodes.new("ShaderNodeNormal")
    node.outputs["Normal"].default_value = ((0.3, -0.5, 0.8), (-0.6, 0.2, 0.4))[k]
    nt.links.new(geo.outputs["Normal"], node.inputs["Normal"])
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(node.outputs["Normal"], sep.inputs[0])
    dot = node.outputs["Dot"]
    return _rgb(nt, _lin(nt, dot, 0.45, 0.5), _lin(nt, sep.outputs["X"], 0.3, 0.5), _lin(nt, dot, -0.3, 0.5))


def _vector_transform(nt, k):
    """Vector Transform (Cycles' svm_node_vector_transform) between world,
    object and camera space, its components into the colour."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")

    def vt(kind, src, dst, vec):
        node = nt.nodes.new("ShaderNodeVectorTransform")
        node.vector_type, node.convert_from, node.convert_to = kind, src, dst
        if isinstance(vec, tuple):
            node.inputs["Vector"].default_value = vec
        else:
            nt.links.new(vec, node.inputs["Vector"])
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(node.outputs[0], sep.inputs[0])
        return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]

    if k == 0:
        p = vt("POINT", "WORLD", "OBJECT", geo.outputs["Position"])
        n = vt("NORMAL", "WORLD", "OBJECT", geo.outputs["Normal"])
        d = vt("VECTOR", "OBJECT", "CAMERA", (0.3, 0.5, 0.8))
        g = _math(nt, "ADD", _lin(nt, n[1], 0.3, 0.45), _math(nt, "MULTIPLY", d[2], 0.1))
        return _rgb(nt, _lin(nt, p[0], 0.3, 0.5), g, _lin(nt, p[1], 0.15, 0.5))
    p = vt("POINT", "WORLD", "CAMERA", geo.outputs["Position"])
    n = vt("NORMAL", "CAMERA", "WORLD", (0.2, 0.3, -1.0))
    on = vt("NORMAL", "OBJECT", "WORLD", nt.nodes.new("ShaderNodeTexCoord").outputs["Normal"])
    q = vt("POINT", "CAMERA", "OBJECT", (0.3, -0.2, -5.0))
    r = _math(nt, "ADD", _lin(nt, p[0], 0.12, 0.45), _math(nt, "MULTIPLY", n[1], 0.1))
    g = _math(nt, "ADD", _lin(nt, p[2], 0.06, 0.75), _math(nt, "MULTIPLY", q[0], 0.05))
    return _rgb(nt, r, g, _lin(nt, on[1], 0.4, 0.5))


def _camera_nodes(nt, k):
    """Camera Data (plane 0); Texture Coordinate Camera, Reflection, and
    Object with another object, an Empty rotated and scaled (plane 1)."""
    def xyz(vec):
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(vec, sep.inputs[0])
        return sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]

    if k == 0:
        cam = nt.nodes.new("ShaderNodeCameraData")
        view = xyz(cam.outputs["View Vector"])
        return _rgb(nt, _lin(nt, cam.outputs["View Z Depth"], 0.1, 0.05), _lin(nt, view[0], 0.8, 0.5),
                    _lin(nt, cam.outputs["View Distance"], 0.08, 0.1))
    coords = nt.nodes.new("ShaderNodeTexCoord")
    ref = bpy.data.objects.get("Reference")
    if ref is None:
        ref = bpy.data.objects.new("Reference", None)
        bpy.context.scene.collection.objects.link(ref)
        ref.location, ref.rotation_euler, ref.scale = (0.5, -0.3, 0.2), (0.2, -0.1, 0.6), (1.5, 2.0, 1.0)
    other = nt.nodes.new("ShaderNodeTexCoord")
    other.object = ref
    c = xyz(coords.outputs["Camera"])
    r = xyz(coords.outputs["Reflection"])
    o = xyz(other.outputs["Object"])
    g = _math(nt, "ADD", _lin(nt, r[2], 0.3, 0.45), _math(nt, "MULTIPLY", o[0], 0.1))
    return _rgb(nt, _lin(nt, c[0], 0.15, 0.5), g, _lin(nt, o[1], 0.15, 0.5))


def _fresnel(nt, k):
    """Fresnel and Layer Weight (view-dependent: Cycles' sd->wi . N) into the colour."""
    def node(kind, key, value, normal=None):
        n = nt.nodes.new(kind)
        n.inputs[key].default_value = value
        if normal is not None:
            nt.links.new(normal, n.inputs["Normal"])
        return n

    if k == 0:
        f = node("ShaderNodeFresnel", "IOR", 1.45).outputs[0]
        lw = node("ShaderNodeLayerWeight", "Blend", 0.3)
        return _rgb(nt, _lin(nt, f, 2.5, 0.1), _lin(nt, lw.outputs["Facing"], 0.8, 0.1), 0.4)
    lw = node("ShaderNodeLayerWeight", "Blend", 0.6)
    lw2 = node("ShaderNodeLayerWeight", "Blend", 0.8)
    tilt = nt.nodes.new("ShaderNodeVectorMath")
    tilt.operation = "NORMALIZE"
    tilt.inputs[0].default_value = (0.3, -0.4, 1.0)
    f = node("ShaderNodeFresnel", "IOR", 2.2, tilt.outputs["Vector"]).outputs[0]
    return _rgb(nt, _lin(nt, lw.outputs["Fresnel"], 0.8, 0.1), _lin(nt, lw2.outputs["Facing"], 0.8, 0.1),
                _lin(nt, f, 0.8, 0.1))


def _normal_map_spaces(nt, k):
    """Two Normal Maps of a colour varying over the UVs, in object / world
    spaces (Cycles' and Blender's conventions), summed into the Diffuse
    BSDF's Normal (normalised by the closure); the colour a constant grey."""
    u, v = _uv(nt)

    def nmap(space, strength, colour):
        node = nt.nodes.new("ShaderNodeNormalMap")
        node.space = space
        node.inputs["Strength"].default_value = strength
        nt.links.new(colour, node.inputs["Color"])
        return node.outputs[0]

    colour = _rgb(nt, _lin(nt, u, 0.5, 0.25), _lin(nt, v, 0.4, 0.3), 0.85)
    flipped = _rgb(nt, _lin(nt, v, 0.4, 0.3), _lin(nt, u, -0.4, 0.7), 0.15)     # (the Blender spaces: -y, -z)
    a, b = ((nmap("OBJECT", 0.7, colour), nmap("BLENDER_WORLD", 1.0, flipped)) if k == 0 else
            (nmap("WORLD", 1.0, colour), nmap("BLENDER_OBJECT", 1.5, flipped)))
    add = nt.nodes.new("ShaderNodeVectorMath")
    add.operation = "ADD"
    nt.links.new(a, add.inputs[0])
    nt.links.new(b, add.inputs[1])
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (0.7, 0.7, 0.7, 1.0)
    return add.outputs["Vector"], bsdf.inputs["Normal"]


def _object_info(nt, k):
    """Object Info's outputs into the colour (the objects' colour, alpha and
    pass index set by _planes; the materials' pass index here)."""
    info = nt.nodes.new("ShaderNodeObjectInfo")
    mat = next(m for m in bpy.data.materials if m.node_tree == nt)
    mat.pass_index = 3 + 4 * k
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(info.outputs["Location"], sep.inputs[0])
    col = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(info.outputs["Color"], col.inputs[0])
    r = _math(nt, "ADD", _lin(nt, sep.outputs["X"], 0.1, 0.3), _lin(nt, col.outputs[0], 0.3, 0.0))
    g = _math(nt, "ADD", _lin(nt, info.outputs["Random"], 0.4, 0.1), _lin(nt, info.outputs["Alpha"], 0.3, 0.0))
    b = _math(nt, "ADD", _lin(nt, info.outputs["Object Index"], 0.05, 0.1),
              _lin(nt, info.outputs["Material Index"], 0.04, 0.0))
    return _rgb(nt, r, g, b)


def _backface(nt, k):
    """Seen from behind: 0.5 + 0.4 x (Geometry Normal.x, True Normal.y,
    Incoming.z) (plane 0); 0.5 + 0.4 x Texture Coordinate Normal (plane 1)."""

    def xyz(sock):
        node = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(sock, node.inputs[0])
        return [node.outputs[c] for c in "XYZ"]

    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    if k == 0:
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        n, ng, wi = xyz(geo.outputs["Normal"]), xyz(geo.outputs["True Normal"]), xyz(geo.outputs["Incoming"])
        # the shading normal tilted, into the closure's Normal (Cycles' convention: sd->N's side)
        tilt = nt.nodes.new("ShaderNodeVectorMath")
        tilt.operation = "ADD"
        nt.links.new(geo.outputs["Normal"], tilt.inputs[0])
        tilt.inputs[1].default_value = (0.5, 0.0, 0.0)
        nt.links.new(tilt.outputs[0], bsdf.inputs["Normal"])
        return _rgb(nt, _lin(nt, n[0], 0.4, 0.5), _lin(nt, ng[1], 0.4, 0.5), _lin(nt, wi[2], 0.4, 0.5))
    coords = nt.nodes.new("ShaderNodeTexCoord")
    u, v = _uv(nt)
    nmap = nt.nodes.new("ShaderNodeNormalMap")
    nt.links.new(_rgb(nt, _lin(nt, u, 0.4, 0.3), _lin(nt, v, 0.3, 0.4), 0.9), nmap.inputs["Color"])
    nt.links.new(nmap.outputs[0], bsdf.inputs["Normal"])
    return _rgb(nt, *(_lin(nt, c, 0.4, 0.5) for c in xyz(coords.outputs["Normal"])))


def _bump_backface(nt, k):
    """A Bump node into the Diffuse Normal (see the module's list); the
    colour (0.05 + 0.9 u, 0.3 + 0.5 v, 0.5)."""
    u, v = _uv(nt)
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    bump = nt.nodes.new("ShaderNodeBump")
    if k == 0:
        height = _math(nt, "SINE", _math(nt, "ADD", _math(nt, "MULTIPLY", u, 9.0), _math(nt, "MULTIPLY", v, 2.0)))
        bump.inputs["Strength"].default_value = 0.8
        bump.inputs["Distance"].default_value = 0.1
    else:
        height = _math(nt, "MULTIPLY", _math(nt, "MULTIPLY", u, v), 3.0)
        bump.invert = True
        bump.inputs["Strength"].default_value = 1.0
        bump.inputs["Distance"].default_value = 0.05
    nt.links.new(height, bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return _uv_colour(nt)


def _wavelength(nt, k):
    """Wavelength of a UV coordinate's nm (see the module's list)."""
    u, v = _uv(nt)
    node = nt.nodes.new("ShaderNodeWavelength")
    nt.links.new(_lin(nt, u, 400.0, 380.0) if k == 0 else _lin(nt, v, 440.0, 360.0), node.inputs["Wavelength"])
    return node.outputs["Color"]


def _noise_blackbody(nt, k):
    """White Noise of UV cells times a Blackbody colour (see the module's list)."""
    u, v = _uv(nt)
    cu, cv = _math(nt, "FLOOR", _math(nt, "MULTIPLY", u, 6.0)), _math(nt, "FLOOR", _math(nt, "MULTIPLY", v, 4.0))
    cell = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(cu, cell.inputs[0])
    nt.links.new(cv, cell.inputs[1])
    cell.inputs[2].default_value = 0.25 + k

    def noise(dims, vector=True, w=None):
        node = nt.nodes.new("ShaderNodeTexWhiteNoise")
        node.noise_dimensions = dims
        if vector:
            nt.links.new(cell.outputs[0], node.inputs["Vector"])
        if w is not None:
            nt.links.new(w, node.inputs["W"])
        return node

    body = nt.nodes.new("ShaderNodeBlackbody")
    nt.links.new(_lin(nt, u, 12000.0, 1000.0), body.inputs["Temperature"])
    if k == 0:
        colour = noise("2D").outputs["Color"]
        value = noise("3D").outputs["Value"]
    else:
        colour = noise("4D", w=_math(nt, "ADD", cv, 0.5)).outputs["Color"]
        value = _math(nt, "ADD", noise("1D", vector=False, w=cu).outputs["Value"],
                      noise("3D", vector=False).outputs["Value"])
    tint = _mix_node(nt, "RGBA", "MULTIPLY", 1.0, colour, body.outputs[0])
    return _mix_node(nt, "RGBA", "MIX", 0.3, tint, _rgb(nt, value, value, value))


def _noise_node(nt, dims, kind, vector=None, **inputs):
    """A Noise Texture of noise_dimensions dims and noise_type kind, its
    Vector from the socket vector (None: unlinked), inputs by name."""
    return _texture_node(nt, "ShaderNodeTexNoise", vector, {"noise_dimensions": dims, "noise_type": kind},
                         **inputs)


def _noise_texture(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")
    if k == 0:
        colour = _noise_node(nt, "3D", "FBM", Scale=4.0, Detail=3.5, Roughness=0.55, Distortion=0.4)
        fac = _noise_node(nt, "2D", "RIDGED_MULTIFRACTAL", coords.outputs["Object"], Scale=1.5, Detail=2.0,
                          Offset=1.0, Gain=2.0)
        return _mix_node(nt, "RGBA", "MIX", fac.outputs[0], colour.outputs["Color"], (0.9, 0.5, 0.2, 1.0))
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (3.0, 2.0, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(15))
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    colour = _noise_node(nt, "4D", "FBM", mapping.outputs["Vector"], W=0.37, Scale=1.3, Detail=2.7,
                         Lacunarity=2.3)
    fac = _noise_node(nt, "3D", "HETERO_TERRAIN", mapping.outputs["Vector"], Scale=0.8, Detail=1.5, Offset=0.2)
    return _mix_node(nt, "RGBA", "MIX", fac.outputs[0], colour.outputs["Color"], (0.2, 0.4, 0.9, 1.0))


def _voronoi_node(nt, dims, feature, vector=None, metric="EUCLIDEAN", normalize=False, **inputs):
    """A Voronoi Texture of voronoi_dimensions dims, feature and metric, its
    Vector from the socket vector (None: unlinked), inputs by name."""
    return _texture_node(nt, "ShaderNodeTexVoronoi", vector, {"voronoi_dimensions": dims, "feature": feature,
                                                               "distance": metric, "normalize": normalize},
                         **inputs)


def _voronoi_texture(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")
    if k == 0:
        cells = _voronoi_node(nt, "3D", "F1", Scale=4.0)
        edge = _voronoi_node(nt, "2D", "DISTANCE_TO_EDGE", coords.outputs["Object"], Scale=3.0)
        fac = _math(nt, "MULTIPLY", edge.outputs["Distance"], 4.0)
        return _mix_node(nt, "RGBA", "MIX", fac, (0.08, 0.08, 0.08, 1.0), cells.outputs["Color"])
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (4.0, 3.0, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(-12))
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    smooth = _voronoi_node(nt, "2D", "SMOOTH_F1", mapping.outputs["Vector"], metric="MANHATTAN", normalize=True,
                           Scale=1.0, Detail=1.5, Smoothness=0.8)
    f2 = _voronoi_node(nt, "4D", "F2", mapping.outputs["Vector"], metric="MINKOWSKI", normalize=True, W=0.6,
                       Scale=0.7, Exponent=1.5)
    return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, smooth.outputs["Color"], f2.outputs["Distance"])


def _texture_node(nt, kind, vector=None, settings=None, **inputs):
    """A texture node of bl_idname kind: its Vector from the socket vector
    (None: unlinked), properties from settings, inputs by name."""
    node = nt.nodes.new(kind)
    for key, value in (settings or {}).items():
        setattr(node, key, value)
    sockets = {s.name: s for s in node.inputs}       # (Blender 5.0 finds no disabled socket by name)
    if vector is not None:
        nt.links.new(vector, sockets["Vector"])
    for key, value in inputs.items():
        sockets[key].default_value = value
    return node


def _wave_magic(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")
    if k == 0:
        swirl = _texture_node(nt, "ShaderNodeTexMagic", None, {"turbulence_depth": 2}, Scale=2.5, Distortion=1.3)
        rings = _texture_node(nt, "ShaderNodeTexWave", coords.outputs["Object"],
                              {"wave_type": "RINGS", "rings_direction": "SPHERICAL", "wave_profile": "SAW"},
                              Scale=0.6, Distortion=2.0, Detail=1.5)
        return _mix_node(nt, "RGBA", "MIX", rings.outputs[1], swirl.outputs["Color"], (0.9, 0.8, 0.2, 1.0))
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (2.0, 1.5, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(25))
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    bands = _texture_node(nt, "ShaderNodeTexWave", mapping.outputs["Vector"],
                          {"wave_type": "BANDS", "bands_direction": "X", "wave_profile": "TRI"},
                          Scale=0.5, **{"Phase Offset": 0.4})
    swirl = _texture_node(nt, "ShaderNodeTexMagic", mapping.outputs["Vector"], {"turbulence_depth": 4}, Scale=1.5,
                          Distortion=0.9)
    return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, bands.outputs["Color"], swirl.outputs["Color"])


def _brick_texture(nt, k):
    colours = {"Color1": (0.8, 0.3, 0.1, 1.0), "Color2": (0.2, 0.6, 0.9, 1.0), "Mortar": (0.85, 0.85, 0.8, 1.0)}
    if k == 0:
        bricks = _texture_node(nt, "ShaderNodeTexBrick", None, {"offset": 0.3, "offset_frequency": 3},
                               Scale=3.0, Bias=0.2, **colours, **{"Mortar Size": 0.04, "Mortar Smooth": 0.4})
        return bricks.outputs["Color"]
    coords = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (2.0, 3.0, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(8))
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    bands = _texture_node(nt, "ShaderNodeTexWave", mapping.outputs["Vector"], {"wave_profile": "SIN"}, Scale=0.3)
    bricks = _texture_node(nt, "ShaderNodeTexBrick", mapping.outputs["Vector"], {"squash": 1.5, "squash_frequency": 2},
                           Scale=1.2, **{**colours, "Mortar Size": 0.03, "Mortar Smooth": 0.0, "Bias": -0.2})
    nt.links.new(bands.outputs["Color"], bricks.inputs["Color1"])
    return bricks.outputs["Color"]


def _set_mapping(node, kind, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
                 axes=("X", "Y", "Z")):
    tm = node.texture_mapping
    tm.vector_type = kind
    tm.translation, tm.rotation, tm.scale = translation, rotation, scale
    tm.mapping_x, tm.mapping_y, tm.mapping_z = axes
    return node


def _texture_mapping(nt, k):
    coords = nt.nodes.new("ShaderNodeTexCoord")
    if k == 0:
        colour = _set_mapping(_noise_node(nt, "3D", "FBM", Scale=3.0, Detail=2.5), "TEXTURE", (0.2, -0.1, 0.3),
                              (0.3, -0.4, 0.6), (1.5, 0.6, 1.2))
        cells = _set_mapping(_voronoi_node(nt, "3D", "F1", coords.outputs["Object"], Scale=1.5), "POINT",
                             (0.0, 0.3, 0.0), (0.0, 0.0, 0.7), (2.0, 0.7, 1.0))
        return _mix_node(nt, "RGBA", "MIX", cells.outputs["Distance"], colour.outputs["Color"], (0.2, 0.8, 0.3, 1.0))
    # (smooth patterns: a sharp edge through a pixel's centre is AA noise, not the mapping)
    sphere = _set_mapping(_texture_node(nt, "ShaderNodeTexGradient", coords.outputs["UV"],
                                        {"gradient_type": "SPHERICAL"}),
                          "TEXTURE", (0.3, 0.5, 0.0), (0.0, 0.0, 0.35), (1.6, 0.9, 1.0), ("Y", "X", "Z"))
    tint = _mix_node(nt, "RGBA", "MIX", sphere.outputs["Fac"], (0.2, 0.4, 0.8, 1.0), (0.9, 0.6, 0.2, 1.0))
    bricks = _set_mapping(_texture_node(nt, "ShaderNodeTexBrick", coords.outputs["UV"], Scale=2.0,
                                        Mortar=(0.5, 0.5, 0.5, 1.0), **{"Mortar Smooth": 0.8, "Mortar Size": 0.05}),
                          "VECTOR", (5.0, 5.0, 5.0), (0.0, 0.0, -0.5), (3.0, 2.0, 1.0), ("X", "Y", "NONE"))
    return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, tint, bricks.outputs["Color"])


def _gabor_texture(nt, k):
    if k == 0:
        waves = _texture_node(nt, "ShaderNodeTexGabor", None, {"gabor_type": "3D"}, Scale=3.0, Frequency=1.5,
                              Anisotropy=0.4)
        tint = _mix_node(nt, "RGBA", "MIX", waves.outputs["Value"], (0.9, 0.3, 0.1, 1.0), (0.1, 0.5, 0.9, 1.0))
        gain = _lin(nt, waves.outputs["Intensity"], 0.8, 0.5)
        return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, tint, _rgb(nt, gain, gain, gain))
    coords = nt.nodes.new("ShaderNodeTexCoord")
    mapping = nt.nodes.new("ShaderNodeMapping")
    mapping.inputs["Scale"].default_value = (2.0, 1.5, 1.0)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(20))
    nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
    stripes = _texture_node(nt, "ShaderNodeTexGabor", mapping.outputs["Vector"], {"gabor_type": "2D"}, Scale=1.5,
                            Frequency=1.2, Anisotropy=1.0)
    stripes.inputs[4].default_value = 0.6          # (Orientation 2D: both Orientation sockets share a name)
    wave = _lin(nt, _math(nt, "SINE", _math(nt, "MULTIPLY", stripes.outputs["Phase"], 2 * math.pi)), 0.5, 0.5)
    tint = _mix_node(nt, "RGBA", "MIX", wave, (0.2, 0.7, 0.3, 1.0), (0.9, 0.8, 0.3, 1.0))
    grain = _texture_node(nt, "ShaderNodeTexGabor", coords.outputs["UV"], {"gabor_type": "3D"}, Scale=4.0,
                          Anisotropy=0.0)
    return _mix_node(nt, "RGBA", "MULTIPLY", 1.0, tint, grain.outputs["Value"])


def _wireframe(nt, k):
    wire = nt.nodes.new("ShaderNodeWireframe")
    wire.inputs["Size"].default_value = (0.2, 0.35)[k]
    if k == 0:
        return _mix_node(nt, "RGBA", "MIX", wire.outputs["Fac"], (0.8, 0.5, 0.2, 1.0), (0.1, 0.2, 0.6, 1.0))
    return _mix_node(nt, "RGBA", "MIX", wire.outputs["Fac"], _uv_colour(nt), (0.05, 0.05, 0.05, 1.0))


def _wireframe_pixel(nt, k):
    wire = nt.nodes.new("ShaderNodeWireframe")
    wire.use_pixel_size = True
    wire.inputs["Size"].default_value = (1.5, 3.0)[k]
    if k == 0:
        return _mix_node(nt, "RGBA", "MIX", wire.outputs["Fac"], (0.8, 0.5, 0.2, 1.0), (0.1, 0.2, 0.6, 1.0))
    return _mix_node(nt, "RGBA", "MIX", wire.outputs["Fac"], _uv_colour(nt), (0.05, 0.05, 0.05, 1.0))


def _procedural_bump(nt, k):
    """(the Bump's Normal into the Diffuse BSDF's Normal; the colour a grey)."""
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 1.0
    bump.inputs["Distance"].default_value = 0.2
    if k == 0:
        height = _noise_node(nt, "3D", "FBM", Scale=3.0, Detail=3.0).outputs[0]
    else:
        coords = nt.nodes.new("ShaderNodeTexCoord")
        mapping = nt.nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = (3.0, 2.0, 1.0)
        nt.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
        cells = _voronoi_node(nt, "2D", "SMOOTH_F1", mapping.outputs["Vector"], Scale=1.5, Smoothness=1.0)
        bands = _texture_node(nt, "ShaderNodeTexWave", mapping.outputs["Vector"], {"wave_profile": "SIN"}, Scale=0.4)
        height = _math(nt, "MULTIPLY", cells.outputs["Distance"], bands.outputs[1])
    nt.links.new(height, bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return _rgb(nt, 0.6, 0.6, 0.6)


def _tangent(nt, k):
    """Two Tangent nodes, 0.5 + 0.4 T each, mixed 60:40 into the colour."""
    def tangent(direction, axis="Z"):
        node = nt.nodes.new("ShaderNodeTangent")
        node.direction_type = direction
        node.axis = axis
        scaled = nt.nodes.new("ShaderNodeVectorMath")
        scaled.operation = "MULTIPLY_ADD"
        nt.links.new(node.outputs[0], scaled.inputs[0])
        scaled.inputs[1].default_value = (0.4, 0.4, 0.4)
        scaled.inputs[2].default_value = (0.5, 0.5, 0.5)
        return scaled.outputs[0]

    a, b = ((tangent("RADIAL", "Z"), tangent("RADIAL", "X")) if k == 0 else
            (tangent("UV_MAP"), tangent("RADIAL", "Y")))
    return _mix_node(nt, "RGBA", "MIX", 0.4, a, b)


def _window(nt, k):
    """Texture Coordinate > Window into the colour."""
    coords = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(coords.outputs["Window"], sep.inputs[0])
    x, y, z = sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]
    if k == 0:
        return _rgb(nt, _lin(nt, x, 0.8, 0.1), _lin(nt, y, 0.8, 0.1), _math(nt, "ADD", z, 0.4))
    f = _math(nt, "FRACT", _math(nt, "MULTIPLY", x, 5.0))
    return _rgb(nt, _lin(nt, f, 0.6, 0.2), _lin(nt, y, 0.5, 0.3), _lin(nt, x, 0.5, 0.2))


def _ambient_occlusion(nt, k):
    """Ambient Occlusion's Color (plane 0) and AO outputs (plane 1)."""
    ao = nt.nodes.new("ShaderNodeAmbientOcclusion")
    ao.samples = 16
    if k == 0:
        ao.inputs["Distance"].default_value = 0.8
        nt.links.new(_uv_colour(nt), ao.inputs["Color"])
        return ao.outputs["Color"]
    ao.inputs["Distance"].default_value = 0.0
    inside = nt.nodes.new("ShaderNodeAmbientOcclusion")
    inside.inside = True
    inside.inputs["Distance"].default_value = 0.5
    return _rgb(nt, _lin(nt, ao.outputs["AO"], 0.8, 0.1), 0.5, _lin(nt, inside.outputs["AO"], 0.6, 0.2))


def _info_nodes(nt, k):
    """Each output of the plane's two Info nodes times its weight, added to
    the UV colour's channels in turn."""
    u, v = _uv(nt)
    channels = [_lin(nt, u, 0.6, 0.05), _lin(nt, v, 0.4, 0.3), 0.25]
    kinds = (("ShaderNodeHairInfo", "ShaderNodePointInfo"), ("ShaderNodeParticleInfo", "ShaderNodeVolumeInfo"))[k]
    terms = []
    for kind in kinds:
        node = nt.nodes.new(kind)
        for out in node.outputs:
            if not out.enabled:
                continue
            if out.type in ('VECTOR', 'RGBA'):
                sep = nt.nodes.new("ShaderNodeSeparateXYZ")
                nt.links.new(out, sep.inputs[0])
                terms += [sep.outputs[c] for c in "XYZ"]
            else:
                terms.append(out)
    for i, term in enumerate(terms):
        c = i % 3
        channels[c] = _math(nt, "MULTIPLY_ADD", term, 0.2 + 0.05 * (i % 4), channels[c])
    return _rgb(nt, *channels)


def _info_attributes(ob):
    """Generic attributes named as the volume grids Volume Info reads."""
    mesh = ob.data
    n = len(mesh.vertices)
    for name, value in (("density", 0.7), ("flame", 0.4), ("temperature", 0.9)):
        mesh.attributes.new(name, "FLOAT", "POINT").data.foreach_set("value", [value] * n)
    mesh.color_attributes.new("color", "FLOAT_COLOR", "POINT").data.foreach_set("color", [0.9, 0.2, 0.1, 1.0] * n)


def _bevel(nt, k):
    """(the Bevel's Normal into the Diffuse BSDF's Normal; the colour the UV colour)."""
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    node = nt.nodes.new("ShaderNodeBevel")
    node.samples = (8, 16)[k]
    node.inputs["Radius"].default_value = (0.1, 0.2)[k]
    if k == 1:
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        tilt = nt.nodes.new("ShaderNodeVectorMath")
        tilt.operation = "ADD"
        nt.links.new(geo.outputs["Normal"], tilt.inputs[0])
        tilt.inputs[1].default_value = (0.25, -0.15, 0.0)
        nt.links.new(tilt.outputs[0], node.inputs["Normal"])
    nt.links.new(node.outputs["Normal"], bsdf.inputs["Normal"])
    return _uv_colour(nt)


def _bevel_boxes():
    """A flat-shaded box (1.6 x 2.4 x 0.5 m) on each plane, with its material."""
    for k, x in enumerate((-1.3, 1.3)):
        sx, sy, sz = 0.8, 1.2, 0.5
        verts = [(i * sx, j * sy, z) for z in (0.0, sz) for j in (-1, 1) for i in (-1, 1)]
        # (open at the bottom: a bottom face would lie in the plane's z = 0)
        faces = [(4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
        me = bpy.data.meshes.new(f"BevelBox{k}")
        me.from_pydata(verts, [], faces)
        me.validate()
        uv = me.uv_layers.new(name="UVMap")
        for i, loop in enumerate(me.loops):
            co = verts[loop.vertex_index]
            uv.uv[i].vector = (0.5 + co[0] / 1.6 + 0.3 * co[2], 0.5 + co[1] / 2.4)
        ob = bpy.data.objects.new(f"BevelBox{k}", me)
        bpy.context.scene.collection.objects.link(ob)
        ob.location = (x, 0.0, 0.0)
        ob.data.materials.append(bpy.data.materials[f"bevel{k}"])


def _particle_info(nt, k):
    """The emitter plane's own colour: its UV colour plus Particle Info's
    Random (an object not instanced by particles: Cycles' dummy particle 0,
    0.8603) and Index (0)."""
    u, v = _uv(nt)
    info = nt.nodes.new("ShaderNodeParticleInfo")
    r = _math(nt, "MULTIPLY_ADD", info.outputs["Random"], 0.3, _lin(nt, u, 0.4, 0.05))
    g = _math(nt, "MULTIPLY_ADD", info.outputs["Index"], 0.1, _lin(nt, v, 0.4, 0.1))
    return _rgb(nt, r, g, 0.2)


PEBBLES = 40     # particles per plane (emitted over frames -9..1, rendered at frame 1)


def _particle_pebbles(scene):
    """Each plane emits PEBBLES particles (frames -9..1, no physics, random
    lifetime and size, rendered at frame 1: ages 0-10 frames) instancing a
    cube (2 x 2 x 2 times the particle size 0.15, -70%, its bottom on the
    plane, open there) whose colour reads its particle: plane 0 Random
    through a Color Ramp, plus Index; plane 1 Index, Age, Lifetime, Size
    and Location through Math. The cubes themselves lie below the view."""
    scene.frame_set(1)
    for k in range(2):
        mat, nt, bsdf = ts._node_material(f"Pebble{k}")
        info = nt.nodes.new("ShaderNodeParticleInfo")
        if k == 0:
            ramp = nt.nodes.new("ShaderNodeValToRGB")
            ramp.color_ramp.elements[0].color = (0.9, 0.15, 0.1, 1.0)
            ramp.color_ramp.elements[1].color = (0.1, 0.3, 0.9, 1.0)
            mid = ramp.color_ramp.elements.new(0.5)
            mid.color = (0.2, 0.85, 0.2, 1.0)
            nt.links.new(info.outputs["Random"], ramp.inputs["Fac"])
            mix = nt.nodes.new("ShaderNodeMix")
            mix.data_type, mix.blend_type = 'RGBA', 'ADD'
            mix.inputs["Factor"].default_value = 1.0
            nt.links.new(ramp.outputs["Color"], mix.inputs[6])
            idx = _math(nt, "MULTIPLY", info.outputs["Index"], 0.1 / PEBBLES)
            nt.links.new(_rgb(nt, idx, idx, idx), mix.inputs[7])
            nt.links.new(mix.outputs[2], bsdf.inputs["Color"])
        else:
            sep = nt.nodes.new("ShaderNodeSeparateXYZ")
            nt.links.new(info.outputs["Location"], sep.inputs[0])
            r = _lin(nt, info.outputs["Index"], 0.8 / PEBBLES, 0.1)
            g = _lin(nt, info.outputs["Age"], 0.08, 0.1)
            b = _math(nt, "MULTIPLY_ADD", info.outputs["Lifetime"], 0.01,
                      _math(nt, "MULTIPLY_ADD", info.outputs["Size"], 1.5, _lin(nt, sep.outputs["X"], 0.1, 0.0)))
            nt.links.new(_rgb(nt, r, g, b), bsdf.inputs["Color"])
        verts = [(i, j, z) for z in (0.0, 2.0) for j in (-1, 1) for i in (-1, 1)]
        me = bpy.data.meshes.new(f"Pebble{k}")
        me.from_pydata(verts, [], [(4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)])
        me.validate()
        me.materials.append(mat)
        pebble = bpy.data.objects.new(f"Pebble{k}", me)
        pebble.location = (0.0, 0.0, -30.0)
        scene.collection.objects.link(pebble)
        emitter = bpy.data.objects[f"Plane{k}"]
        emitter.modifiers.new("Scatter", 'PARTICLE_SYSTEM')
        psys = emitter.particle_systems[0]
        psys.seed = 3 + k
        part = psys.settings
        part.count, part.frame_start, part.frame_end = PEBBLES, -9, 1
        part.lifetime, part.lifetime_random = 50, 0.6
        part.particle_size, part.size_random = 0.15, 0.7
        part.physics_type = 'NO'
        part.render_type, part.instance_object = 'OBJECT', pebble
    bpy.context.view_layer.update()


def _ao_walls(scene):
    """A grey wall (2 x 0.6 m) standing across each plane at y = 0.6."""
    mat, nt, bsdf = ts._node_material("AOWall")
    bsdf.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    for k, x in enumerate((-1.3, 1.3)):
        ob = ts._grid(f"AOWall{k}", 1, 1, 2.0, 0.6)
        ob.location = (x, 0.6, 0.3)
        ob.rotation_euler.x = math.pi / 2
        ob.data.materials.append(mat)


def _environment_image(name, float_file, colorspace):
    """A smooth 64 x 32 image, different along u and v (both directions
    readable in the render)."""
    u, v = np.meshgrid(np.linspace(0.0, 1.0, 64), np.linspace(0.0, 1.0, 32))
    px = np.ones((32, 64, 4), np.float32)
    px[..., 0] = 0.5 + 0.4 * np.sin(2 * np.pi * u)
    px[..., 1] = 0.5 + 0.35 * np.cos(np.pi * v)
    px[..., 2] = 0.15 + 0.7 * u * v
    return ts.file_image(name, px, float_file, colorspace)


def _environment_texture(nt, k):
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    if k == 0:
        env.image = _environment_image("EnvSRGB", False, "sRGB")
        env.interpolation = "Linear"
        _set_mapping(env, "POINT", (0.0, 0.0, -0.8))
        return env.outputs["Color"]
    env.image = _environment_image("EnvLinear", True, "Non-Color")
    env.interpolation = "Closest"
    env.projection = "MIRROR_BALL"
    coords = nt.nodes.new("ShaderNodeTexCoord")
    nt.links.new(coords.outputs["Reflection"], env.inputs["Vector"])
    return env.outputs["Color"]


def _light_falloff(nt, k):
    falloff = nt.nodes.new("ShaderNodeLightFalloff")
    if k == 0:
        falloff.inputs["Strength"].default_value = 0.12
        smooth = nt.nodes.new("ShaderNodeLightFalloff")
        smooth.inputs["Strength"].default_value = 0.9
        smooth.inputs["Smooth"].default_value = 6.0
        return _rgb(nt, falloff.outputs["Linear"], smooth.outputs["Quadratic"], 0.3)
    falloff.inputs["Strength"].default_value = 0.018
    falloff.inputs["Smooth"].default_value = 9.0
    return _rgb(nt, falloff.outputs["Constant"], 0.35, falloff.outputs["Linear"])


def _sky_texture(nt, k):
    sky = nt.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "PREETHAM"
    if k == 0:
        sky.sun_direction = (0.3, 0.5, 0.8124038)
        sky.turbidity = 2.2
        return sky.outputs["Color"]
    sky.sun_direction = (-0.6, 0.7, 0.3872983)
    sky.turbidity = 5.0
    coords = nt.nodes.new("ShaderNodeTexCoord")
    lift = nt.nodes.new("ShaderNodeVectorMath")
    lift.operation = "ADD"
    lift.inputs[1].default_value = (0.0, 0.0, 1.5)
    unit = nt.nodes.new("ShaderNodeVectorMath")
    unit.operation = "NORMALIZE"
    nt.links.new(coords.outputs["Object"], lift.inputs[0])
    nt.links.new(lift.outputs["Vector"], unit.inputs[0])
    nt.links.new(unit.outputs["Vector"], sky.inputs["Vector"])
    return sky.outputs["Color"]


def _shader_to_rgb(nt, k):
    emission = nt.nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (1.0, 0.1, 0.0, 1.0)
    emission.inputs["Strength"].default_value = 3.0
    to_rgb = nt.nodes.new("ShaderNodeShaderToRGB")
    nt.links.new(emission.outputs[0], to_rgb.inputs["Shader"])
    if k == 0:
        bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = (0.2, 0.5, 0.7, 1.0)
        return to_rgb.outputs["Color"]
    u, v = _uv(nt)
    combine = nt.nodes.new("ShaderNodeCombineColor")
    combine.inputs[0].default_value = 0.6
    nt.links.new(to_rgb.outputs["Alpha"], combine.inputs[0])
    nt.links.new(_lin(nt, u, 0.6, 0.2), combine.inputs[1])
    combine.inputs[2].default_value = 0.4
    return combine.outputs[0]


# a type C profile all round (vertical 0-180 degrees), asymmetric in h
IES_ALL_ROUND = """IESNA:LM-63-2002
[TEST] lightcuts all-round test profile
TILT=NONE
1 1000 1 7 5 1 1 0 0 0
1 1 100
0 30 60 90 120 150 180
0 90 180 270 360
1 1.2 1.6 2.2 2.9 3.4 3.6
1 1.1 1.3 1.7 2.1 2.3 2.4
1 0.9 0.8 0.9 1.2 1.5 1.7
1 1.0 1.1 1.4 1.9 2.6 3.0
1 1.2 1.6 2.2 2.9 3.4 3.6
"""


def _ies_texture(nt, k):
    import os
    tex = nt.nodes.new("ShaderNodeTexIES")
    if k == 0:
        tex.mode = "INTERNAL"
        text = bpy.data.texts.new("all_round.ies")
        text.from_string(IES_ALL_ROUND)
        tex.ies = text
        tex.inputs["Strength"].default_value = 3.0
        return tex.outputs["Fac"]
    tex.mode = "EXTERNAL"
    tex.filepath = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "ies",
                                "asymmetric_spot.ies")
    tex.inputs["Strength"].default_value = 0.01
    coords = nt.nodes.new("ShaderNodeTexCoord")
    down = nt.nodes.new("ShaderNodeVectorMath")
    down.operation = "ADD"
    down.inputs[1].default_value = (0.0, 0.0, -0.8)
    nt.links.new(coords.outputs["Object"], down.inputs[0])
    nt.links.new(down.outputs["Vector"], tex.inputs["Vector"])
    return _rgb(nt, 0.3, tex.outputs["Fac"], tex.outputs["Fac"])


def _inner_group():
    """A group: Colour out = Hue/Saturation(Colour in, Saturation = 0.5 + Amount)."""
    group = bpy.data.node_groups.get("LC Inner")
    if group is not None:
        return group
    group = bpy.data.node_groups.new("LC Inner", "ShaderNodeTree")
    group.interface.new_socket("Colour", in_out="INPUT", socket_type="NodeSocketColor")
    amount = group.interface.new_socket("Amount", in_out="INPUT", socket_type="NodeSocketFloat")
    amount.default_value = 0.3
    group.interface.new_socket("Colour", in_out="OUTPUT", socket_type="NodeSocketColor")
    gin, gout = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    hsv = group.nodes.new("ShaderNodeHueSaturation")
    hsv.inputs["Hue"].default_value = 0.42
    sat = group.nodes.new("ShaderNodeMath")
    sat.operation = "ADD"
    sat.inputs[1].default_value = 0.5
    group.links.new(gin.outputs[1], sat.inputs[0])
    group.links.new(sat.outputs[0], hsv.inputs["Saturation"])
    group.links.new(gin.outputs[0], hsv.inputs["Color"])
    group.links.new(hsv.outputs[0], gout.inputs[0])
    return group


def _outer_group():
    """A group around the inner one: Colour out = Inner(Colour in * Scale, Amount 0.1)."""
    group = bpy.data.node_groups.get("LC Outer")
    if group is not None:
        return group
    group = bpy.data.node_groups.new("LC Outer", "ShaderNodeTree")
    group.interface.new_socket("Colour", in_out="INPUT", socket_type="NodeSocketColor")
    scale = group.interface.new_socket("Scale", in_out="INPUT", socket_type="NodeSocketFloat")
    scale.default_value = 0.8
    group.interface.new_socket("Colour", in_out="OUTPUT", socket_type="NodeSocketColor")
    gin, gout = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    mix = group.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs[0].default_value = 1.0
    comb = group.nodes.new("ShaderNodeCombineColor")
    for i in range(3):
        group.links.new(gin.outputs[1], comb.inputs[i])
    group.links.new(gin.outputs[0], mix.inputs[6])
    group.links.new(comb.outputs[0], mix.inputs[7])
    inner = group.nodes.new("ShaderNodeGroup")
    inner.node_tree = _inner_group()
    inner.inputs[1].default_value = 0.1
    group.links.new(mix.outputs[2], inner.inputs[0])
    group.links.new(inner.outputs[0], gout.inputs[0])
    return group


def _group(nt, k):
    colour = _uv_colour(nt)
    u, v = _uv(nt)
    if k == 0:
        # the inner group twice: Amount from v (linked) and unlinked (its default 0.3 on the node)
        a = nt.nodes.new("ShaderNodeGroup")
        a.node_tree = _inner_group()
        nt.links.new(colour, a.inputs[0])
        nt.links.new(v, a.inputs[1])
        b = nt.nodes.new("ShaderNodeGroup")
        b.node_tree = _inner_group()
        b.inputs[1].default_value = 1.2
        nt.links.new(colour, b.inputs[0])
        return _mix_node(nt, "RGBA", "MIX", u, a.outputs[0], b.outputs[0])
    outer = nt.nodes.new("ShaderNodeGroup")
    outer.node_tree = _outer_group()
    nt.links.new(colour, outer.inputs[0])
    return outer.outputs[0]


CHAINS = {"hue_sat": _hue_sat, "math": _math_chain, "vector_math": _vector_math,
          "vector_math_more": _vector_math_more, "curves": _curves,
          "color_ops": _color_ops, "mix": _mix, "mix_more": _mix_more, "color_modes": _color_modes,
          "map_range": _map_range, "procedural": _procedural,
          "coords": _coords, "uv_maps": _uv_maps, "bright_albedo": _bright_albedo,
          "math_edges": _math_edges, "normal_coords": _normal_coords, "rgb_to_bw": _rgb_to_bw,
          "float_vector_curves": _float_vector_curves, "group": _group,
          "map_range_smooth": _map_range_smooth, "map_range_vector": _map_range_vector,
          "clamp_range": _clamp_range, "vector_rotate": _vector_rotate, "normal_node": _normal_node,
          "vector_transform": _vector_transform, "camera_nodes": _camera_nodes, "fresnel": _fresnel,
          "normal_map_spaces": _normal_map_spaces, "object_info": _object_info, "backface": _backface, "bump_backface": _bump_backface, "wavelength": _wavelength, "noise_blackbody": _noise_blackbody, "tangent": _tangent, "window": _window,
          "noise_texture": _noise_texture, "voronoi_texture": _voronoi_texture,
          "wave_magic": _wave_magic, "brick_texture": _brick_texture,
          "procedural_bump": _procedural_bump, "texture_mapping": _texture_mapping,
          "gabor_texture": _gabor_texture, "wireframe": _wireframe,
          "ambient_occlusion": _ambient_occlusion, "info_nodes": _info_nodes,
          "wireframe_pixel": _wireframe_pixel, "environment_texture": _environment_texture,
          "light_falloff": _light_falloff,
          "sky_texture": _sky_texture,
          "shader_to_rgb": _shader_to_rgb,
          "ies_texture": _ies_texture, "bevel": _bevel,
          "wireframe_pixel_ortho": _wireframe_pixel, "particle_info": _particle_info}


def build_scene(kind: str):
    if kind not in CHAINS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = ts._scene()
    _planes(scene, kind, CHAINS[kind])
    if kind == "ambient_occlusion":
        _ao_walls(scene)
    if kind == "bevel":
        _bevel_boxes()
    if kind == "particle_info":
        _particle_pebbles(scene)
    if kind == "wireframe_pixel_ortho":
        scene.camera.data.type = "ORTHO"
        scene.camera.data.ortho_scale = 6.0
    bpy.context.view_layer.update()
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    return ts.cycles_settings(scene, samples, seed, threads)
