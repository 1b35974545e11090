"""Node programs: a material's (or the world's) node graph as a flat list of
operations, evaluated vectorised over the P hit points of that material.

A ``Program`` is what the add-on (addon/export/nodes.py) makes of a
Blender node tree: ``ops`` in dependency order, each writing its outputs to
numbered registers; every argument is a register number or a constant (a
list of 1 or 3 floats). Values are ``(P,)`` floats, ``(P,3)`` vectors and
colours, or ``Bundle``s of closures. The register ``surface`` holds the
material's closure bundle. ``evaluate(program, ctx)`` runs the ops in order
(one numpy call per operation for all P points: the loop is over the
program's operations, never over points).

Inputs of a program come from the hit (``Context``): ``attribute`` (a
per-corner attribute interpolated with the hit's barycentrics: "uv:NAME",
"color:NAME", "tangent:NAME" (xyz + sign), "generated", "object"),
``position``, ``normal`` (the interpolated shading normal), ``geo_normal``,
``incoming`` (towards the viewer), ``footprint`` (the ray's width at the
hit, metres, for texture filtering), and ``camera_to_world`` (Cycles'
camera space, for Vector Transform; the object's transform is the
attribute "object_matrix", its 3 x 4 rows per corner: attributes.py).

Programs are saved in the scene's ``.npz`` as JSON (``Program.to_json`` /
``from_json``: the op kinds are the keys of ``OPS``); images as arrays
(textures.py). Semantics follow Cycles 5.0's SVM nodes
(intern/cycles/kernel/svm/*.h); each module names the sources it follows.

    program.py                 Op, Program (JSON), the interpreter: evaluate, evaluate_constant
    context.py                 Context (the hit points), the side they are seen from
    closures.py                Bundle, Terms, resolve, phong_fallback
    op_table.py                OPS: op kind -> function and number of outputs
    values.py                  argument forms (P,) / (P,3), safe numeric rules
    attributes.py              the object, object-info and particle attributes' names and layouts
    ops_input.py               Attribute, Geometry, Light Path, Texture Coordinate, Fresnel, AO, Bevel, ...
    ops_math.py                Value, Math, Vector Math, Map Range, Clamp, Separate / Combine
    ops_color.py               Mix, Invert, Gamma, HSV, Color Ramp and Curves, Blackbody, Wavelength
    ops_vector.py              Mapping, Vector Rotate, Normal, Vector Transform, Normal Map, Bump
    ops_texture_image.py       Image, Environment, Sky, IES textures
    ops_texture_procedural.py  Checker, White Noise, Gabor, Noise, Voronoi, Wave, Magic, Brick, Gradient
    ops_bsdf.py                the shader nodes (BSDFs, Emission, Transparent, Mix / Add Shader)

Importing the package registers every op (the ops_*.py modules fill OPS).
"""

from . import ops_bsdf, ops_color, ops_input, ops_math, ops_texture_image, ops_texture_procedural, ops_vector  # noqa: F401  (they fill OPS)
from .closures import Bundle, Terms, phong_fallback, resolve, roughness_to_exponent
from .context import Context
from .op_table import OPS, OpDef
from .program import Op, Program, evaluate, evaluate_constant

__all__ = ["Bundle", "Context", "OPS", "Op", "OpDef", "Program", "Terms", "evaluate", "evaluate_constant",
           "phong_fallback", "resolve", "roughness_to_exponent"]
