"""The scene model: world-space triangles, materials, a camera and three
structure-of-arrays light groups (omni, oriented, directional).

See docs/ARCHITECTURE.md for the meaning of every field. Saved as a versioned
``.npz``; loading validates shapes, dtypes and finite values and raises a
``SceneError`` naming the offending field.
"""

from __future__ import annotations

import dataclasses
import math
import os
import weakref
import zipfile

import numpy as np

# The three light groups of a Scene (omni point/spot lights, oriented cosine
# lights, directional lights): every module that switches on a light kind
# indexes this tuple (LightForest.kind, the bounds, the shading).
LIGHT_KINDS = ("omni", "oriented", "directional")

SCENE_FORMAT = "lightcuts-scene"
SCENE_VERSION = 1


# Range limits of finite values (Scene._validate_ranges): the renderer works
# in float32, where squared distances overflow from ~1e19 m.
MAX_COORDINATE = 1e12    # metres from the origin (7 times the Sun-Earth distance)
MAX_EMISSION = 1e20      # W/sr, W/m^2 per light; radiance of the world


class SceneError(ValueError):
    """A scene that cannot be rendered; the message names the field."""


# field name -> (dtype, shape pattern). "N" style letters are per-group
# lengths that must agree within a group; integers are fixed sizes.
_ARRAY_FIELDS = {
    "tri_vertices": (np.float32, ("T", 3, 3)),
    "tri_normals": (np.float32, ("T", 3, 3)),
    "tri_material": (np.int32, ("T",)),
    "mat_diffuse": (np.float32, ("M", 3)),
    "mat_specular": (np.float32, ("M", 3)),
    "mat_exponent": (np.float32, ("M",)),
    "omni_position": (np.float32, ("No", 3)),
    "omni_intensity": (np.float32, ("No", 3)),
    "omni_spot_axis": (np.float32, ("No", 3)),
    "omni_spot_cos_half": (np.float32, ("No",)),
    "omni_spot_blend": (np.float32, ("No",)),
    "oriented_position": (np.float32, ("Nr", 3)),
    "oriented_normal": (np.float32, ("Nr", 3)),
    "oriented_intensity": (np.float32, ("Nr", 3)),
    "directional_direction": (np.float32, ("Nd", 3)),
    "directional_irradiance": (np.float32, ("Nd", 3)),
    "world_color": (np.float32, (3,)),
    "camera_to_world": (np.float64, (4, 4)),
    "camera_shift": (np.float64, (2,)),
}
_SCALAR_FIELDS = {
    "camera_type": str,
    "camera_fov": float,
    "camera_ortho_scale": float,
    "clip_start": float,
    "clip_end": float,
    "width": int,
    "height": int,
}
# Scalars added within version 1: files written before them load with these.
_OPTIONAL_SCALARS = {"n_vpl": 0, "vpl_clamp": 0.0,
                     # depth of field (camera.thin_lens_rays): aperture radius
                     # in metres (0 = pinhole), focus distance along the view
                     # axis, blades (< 3 = a round aperture), rotation (radians)
                     "camera_aperture_radius": 0.0, "camera_focus_distance": 10.0,
                     "camera_aperture_blades": 0, "camera_aperture_rotation": 0.0,
                     # the light group of the world's background seen (lightsets.py), -1: none
                     "world_light_group": -1,
                     # the rays that see the world's background (AREA_* bits:
                     # its Ray Visibility > Camera, Glossy, Transmission)
                     "world_visibility": 7,
                     # what the lights stand for (specular.py: glossy rays gather no
                     # emission from it): 1 = every surface's emission is lights
                     # (the add-on's emitters), the world is directional lights
                     "emission_as_lights": 0, "world_as_lights": 0,
                     # panoramic cameras (camera_type "PANO", camera.panorama_directions):
                     # Cycles' type, the equirectangular ranges (radians), the
                     # fisheyes' fov (radians), lens and sensor after the fit (mm)
                     "camera_panorama_type": "EQUIRECTANGULAR",
                     "camera_latitude_min": -0.5 * math.pi, "camera_latitude_max": 0.5 * math.pi,
                     "camera_longitude_min": -math.pi, "camera_longitude_max": math.pi,
                     "camera_fisheye_fov": math.pi, "camera_fisheye_lens": 10.5,
                     "camera_sensor_width": 36.0, "camera_sensor_height": 24.0,
                     # FISHEYE_LENS_POLYNOMIAL: theta(r) = -(k0 + k1 r + ... + k4 r^4), r in mm
                     "camera_fisheye_polynomial_k0": -1.1735143743862864e-05,
                     "camera_fisheye_polynomial_k1": -0.019988736137747765,
                     "camera_fisheye_polynomial_k2": -3.3525323033245513e-06,
                     "camera_fisheye_polynomial_k3": 3.0992753181635635e-06,
                     "camera_fisheye_polynomial_k4": -2.60646473293491e-08,
                     # CENTRAL_CYLINDRICAL: the angle range (radians), the height range over the radius
                     "camera_cylinder_u_min": -math.pi, "camera_cylinder_u_max": math.pi,
                     "camera_cylinder_v_min": -1.0, "camera_cylinder_v_max": 1.0}
# Per-material arrays added within version 1 (lightcuts_core/surface.py):
# name -> (dtype, shape pattern, value of every row when absent).
_OPTIONAL_MATERIAL_ARRAYS = {
    "mat_alpha": (np.float32, ("M",), 1.0),
    "mat_emission": (np.float32, ("M", 3), 0.0),
    "mat_transmission": (np.float32, ("M", 3), 0.0),
    "mat_ior": (np.float32, ("M",), 1.5),
    "mat_transmission_reflection": (np.float32, ("M", 3), 0.0),
    # the part of the refraction weight taking Fresnel's 1 - F (0: Refraction BSDF)
    "mat_transmission_fresnel": (np.float32, ("M",), 1.0),
    # the smooth reflection's weight taking no F (a tinted Principled glass, surface.py)
    "mat_transmission_reflection_constant": (np.float32, ("M", 3), 0.0),
    # Blender's material pass index (the Material Index pass, aovs.py)
    "mat_pass_index": (np.int32, ("M",), 0),
}
# Objects, for the Object Index and Cryptomatte passes (aovs.py): absent = one
# unnamed object of pass index 0 holding every triangle.
#   tri_object (T,) int32 index into object_names / object_pass_index
#   object_names: tuple of str (O), object_pass_index (O,) int32
# The camera as a viewport's matrices (camera.matrix_rays), optional: None =
# the fov/shift camera above (F12 renders). Saved when present.
_OPTIONAL_CAMERA_MATRICES = ("camera_view_matrix", "camera_window_matrix")
# The world's Environment Texture seen by rays that escape (envmap.
# background_radiance), added within version 1; absent (None) = the uniform
# world_color. world_env_image (H,W,3) float32 linear RGB, equirectangular,
# row 0 at the top; world_env_lookup (3,3) map-from-world (the Mapping's
# lookup); world_env_scale (3,) its Strength x multiplier; world_env_closest
# (scalar int) 1 for Closest interpolation, 0 for Linear.
_OPTIONAL_WORLD_ENV = ("world_env_image", "world_env_lookup", "world_env_scale", "world_env_closest")
# A sky's sun disc taken out of that map (lightcuts_core.sun_patch), added
# within version 1; absent = none: world_sun_patch (P,P,3) float32 the
# disc's radiance on the patch's texel centres, world_sun_frame (3,3) rows
# e1, e2, s (s towards the sun), world_sun_extent () the tangent-plane half
# width, world_sun_half () the disc's half angle (rad). Seen by escaping rays
# on top of the map (envmap.background_radiance).
_OPTIONAL_WORLD_SUN = ("world_sun_patch", "world_sun_frame", "world_sun_extent", "world_sun_half")
# A world graph that reads Light Path seen by rays after a bounce, added
# within version 1; absent = the camera map (world_env_image) for every ray:
# world_env_bounce_images (K,H,W,3) float32 the graph tabulated under K ray
# kinds' path states, world_env_bounce_flags (K,) int32 the kind of each
# (a ray's path flag & envmap.BOUNCE_KIND_BITS).
_OPTIONAL_WORLD_BOUNCE = ("world_env_bounce_images", "world_env_bounce_flags")


# .npz keys of the per-corner attributes and the textures' pixels
CORNER_PREFIX = "corner:"
TEXTURE_PREFIX = "texture:"

# Area lights' shapes as rays see them (specular.py: a light is no occluder,
# a ray that crosses its front face gathers its radiance), added within
# version 1; absent = none. Na rows: centre, half-axes u and v (world space,
# the extent is centre + a u + b v with |a|, |b| <= 1, or a^2 + b^2 <= 1 for
# a disk / ellipse), unit normal of the emitting side, radiance (W m^-2
# sr^-1), disk (1) or rectangle (0), and the rays that see it as bits
# AREA_CAMERA | AREA_GLOSSY | AREA_TRANSMISSION (Cycles' ray visibility);
# light: one of its oriented lights (its light set for light linking,
# specular.area_radiance; -1 = none, the default when absent).
_OPTIONAL_AREA_ARRAYS = {
    "area_center": (np.float32, ("Na", 3)),
    "area_u": (np.float32, ("Na", 3)),
    "area_v": (np.float32, ("Na", 3)),
    "area_normal": (np.float32, ("Na", 3)),
    "area_radiance": (np.float32, ("Na", 3)),
    "area_disk": (np.int32, ("Na",)),
    "area_visibility": (np.int32, ("Na",)),
    "area_light": (np.int32, ("Na",)),
}
AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION = 1, 2, 4
# Point and spot lights' shapes seen by rays (lightcuts_core.light_shapes:
# a ray crossing one gathers its radiance), added within version 1; absent =
# none. Ns rows: centre, radius (> 0), radiance (W m^-2 sr^-1, uniform over
# the shape), disk (1: Soft Falloff's disk of that radius facing the ray's
# origin, 0: a sphere), the AREA_* bits of the rays that see it, and the
# spot cone (axis, cos_half, blend as omni_spot_*; cos_half < -1: a point);
# first, count: the oriented lights [first, first + count) that shade it
# (lightcuts_core.sphere_lights: its Soft Falloff and cone; 0, 0 = none,
# the default when absent).
_OPTIONAL_SPHERE_ARRAYS = {
    "sphere_center": (np.float32, ("Ns", 3)),
    "sphere_radius": (np.float32, ("Ns",)),
    "sphere_radiance": (np.float32, ("Ns", 3)),
    "sphere_disk": (np.int32, ("Ns",)),
    "sphere_visibility": (np.int32, ("Ns",)),
    "sphere_spot_axis": (np.float32, ("Ns", 3)),
    "sphere_spot_cos_half": (np.float32, ("Ns",)),
    "sphere_spot_blend": (np.float32, ("Ns",)),
    "sphere_first": (np.int32, ("Ns",)),
    "sphere_count": (np.int32, ("Ns",)),
}
# Suns' disks seen by rays that escape (lightcuts_core.light_shapes), added
# within version 1; absent = none. Nu rows: the unit direction towards the
# sun, the cosine of its half angle, its radiance (uniform over the disk) and
# the AREA_* bits of the rays that see it.
_OPTIONAL_SUN_ARRAYS = {
    "sun_direction": (np.float32, ("Nu", 3)),
    "sun_cos_half": (np.float32, ("Nu",)),
    "sun_radiance": (np.float32, ("Nu", 3)),
    "sun_visibility": (np.int32, ("Nu",)),
    "sun_light": (np.int32, ("Nu",)),     # one of its directional lights (its light set), -1 none
}
# The solid angle (sr) each directional light stands for (a sky's or a wide
# sun's sample; 0 = one exact direction), added within version 1: the Phong
# lobes it lights are widened by it (shading.widened_exponent).
_OPTIONAL_DIRECTIONAL = {"directional_solid_angle": 0.0}


def _empty(*shape):
    return np.zeros(shape, np.float32)


# Scene.bounds' (weak reference to tri_vertices, min, max) by id(tri_vertices):
# no reference that keeps the array alive (render(give_up_scene=True) frees
# the caller's copy), nothing in the pickled Scene; dropped with the array.
_BOUNDS: dict = {}


def _as_array(name: str, value, dtype) -> np.ndarray:
    """value as a C-contiguous array of dtype; SceneError naming the field
    when it cannot be read so."""
    try:
        return np.ascontiguousarray(np.asarray(value), dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise SceneError(f"{name}: cannot be read as {np.dtype(dtype).name}: {exc}") from None


def _vertex_bounds(tri_vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min (3,), max (3,)) float64 of (T, 3, 3) corners; zeros when T = 0.
    Per coordinate, a 1-D reduction of every third float: the same values as
    the axis-0 reduction of the (3T, 3) array, which numpy does 3 floats at
    a time (the night city's 2.46M triangles: 0.57 -> 0.03 CPU s)."""
    if tri_vertices.shape[0] == 0:
        return np.zeros(3), np.zeros(3)
    flat = np.ascontiguousarray(tri_vertices).reshape(-1)                      # (9T,) x y z x y z ...
    lo = np.array([flat[k::3].min() for k in range(3)], np.float64)           # (a loop per axis)
    hi = np.array([flat[k::3].max() for k in range(3)], np.float64)
    return lo, hi


@dataclasses.dataclass
class Scene:
    """A renderable scene. Shapes: T triangles, M materials, No omni lights,
    Nr oriented lights, Nd directional lights."""

    tri_vertices: np.ndarray
    tri_normals: np.ndarray
    tri_material: np.ndarray
    mat_diffuse: np.ndarray
    mat_specular: np.ndarray
    mat_exponent: np.ndarray
    camera_to_world: np.ndarray
    camera_type: str = "PERSP"
    camera_fov: float = math.radians(39.6)
    camera_ortho_scale: float = 6.0
    camera_shift: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    # Depth of field (thin lens, camera.thin_lens_rays); radius 0 = a pinhole.
    camera_aperture_radius: float = 0.0
    camera_focus_distance: float = 10.0
    camera_aperture_blades: int = 0
    camera_aperture_rotation: float = 0.0
    # Panoramic cameras (camera_type "PANO"; camera.panorama_directions):
    # one of camera.PANORAMA_TYPES, Blender's latitude/longitude ranges
    # (radians), fisheye fov (radians) and lens (mm), the sensor (mm) as
    # Cycles fits it to the image (both dimensions).
    camera_panorama_type: str = "EQUIRECTANGULAR"
    camera_latitude_min: float = -0.5 * math.pi
    camera_latitude_max: float = 0.5 * math.pi
    camera_longitude_min: float = -math.pi
    camera_longitude_max: float = math.pi
    camera_fisheye_fov: float = math.pi
    camera_fisheye_lens: float = 10.5
    camera_sensor_width: float = 36.0
    camera_sensor_height: float = 24.0
    camera_fisheye_polynomial_k0: float = -1.1735143743862864e-05   # (Blender's defaults)
    camera_fisheye_polynomial_k1: float = -0.019988736137747765
    camera_fisheye_polynomial_k2: float = -3.3525323033245513e-06
    camera_fisheye_polynomial_k3: float = 3.0992753181635635e-06
    camera_fisheye_polynomial_k4: float = -2.60646473293491e-08
    camera_cylinder_u_min: float = -math.pi     # (CENTRAL_CYLINDRICAL: Blender's ranges,
    camera_cylinder_u_max: float = math.pi      # the heights divided by the radius)
    camera_cylinder_v_min: float = -1.0
    camera_cylinder_v_max: float = 1.0
    width: int = 320
    height: int = 240
    clip_start: float = 1e-3
    clip_end: float = 1e6
    omni_position: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    omni_intensity: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    omni_spot_axis: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    omni_spot_cos_half: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0))
    omni_spot_blend: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0))
    oriented_position: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    oriented_normal: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    oriented_intensity: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    directional_direction: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    directional_irradiance: np.ndarray = dataclasses.field(default_factory=lambda: _empty(0, 3))
    world_color: np.ndarray = dataclasses.field(default_factory=lambda: _empty(3))
    mat_names: tuple = ()
    # shading._light_table's packed light arrays, built on first use (not saved)
    _light_tables: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)
    # Indirect light (instant radiosity): the last n_vpl oriented lights are
    # virtual point lights; their G = cos / max(d^2, vpl_clamp^2)
    # (instant_radiosity.py, shading.eval_mg).
    n_vpl: int = 0
    vpl_clamp: float = 0.0
    # IES profiles of omni lights (ies.IESLights), None = none; not saved
    # in .npz files (save_scene refuses a scene holding them).
    ies_omni: object = None
    # Surface terms beyond the diffuse + Phong model (surface.py), one row per
    # material; None = the default for every material (alpha 1, no emission,
    # no transmission, IOR 1.5).
    mat_alpha: np.ndarray | None = None         # (M,) coverage in [0, 1]
    mat_emission: np.ndarray | None = None      # (M,3) emitted radiance seen by rays
    mat_transmission: np.ndarray | None = None  # (M,3) delta refraction weight
    mat_ior: np.ndarray | None = None           # (M,) index of refraction >= 1
    mat_transmission_reflection: np.ndarray | None = None  # (M,3) its Fresnel reflection's weight
    mat_transmission_fresnel: np.ndarray | None = None  # (M,) the part of it taking 1 - F (surface.py)
    # (M,3) its reflection's part without F (negative for a tint below 1)
    mat_transmission_reflection_constant: np.ndarray | None = None
    mat_pass_index: np.ndarray | None = None    # (M,) int32 Blender pass index
    # Objects (the Object Index and Cryptomatte passes); None / () = one
    # unnamed object holding every triangle.
    tri_object: np.ndarray | None = None        # (T,) int32 into object_names
    object_names: tuple = ()
    object_pass_index: np.ndarray | None = None  # (O,) int32
    # The camera as Blender's view (world -> view) and window (view -> clip)
    # matrices of a 3D viewport (camera.matrix_rays), both or neither; None =
    # the camera_fov / camera_ortho_scale / camera_shift camera above. With
    # them camera_type must match the window matrix (perspective or not).
    camera_view_matrix: np.ndarray | None = None    # (4,4) float64
    camera_window_matrix: np.ndarray | None = None  # (4,4) float64

    # Per-hit materials (surface.py, node_programs/): per-corner attributes
    # by name ("uv:NAME" (T,3,2), "color:NAME" (T,3,4), "tangent:NAME"
    # (T,3,4) world-space tangent + bitangent sign, "generated", "object"
    # (T,3,3), "uv_pass" (T,3,3) (u, v, 1) of the active render UV map and 0
    # on meshes without one, for the UV pass, aovs.py); one node program per material ('' = the mat_* constants), as
    # node_programs.Program JSON; the image textures the programs look up.
    corner_attributes: dict = dataclasses.field(default_factory=dict)
    mat_program: tuple = ()
    textures: list = dataclasses.field(default_factory=list)
    # Area lights' shapes seen by rays (see _OPTIONAL_AREA_ARRAYS); None = none.
    area_center: np.ndarray | None = None       # (Na,3)
    area_u: np.ndarray | None = None            # (Na,3) half-axis
    area_v: np.ndarray | None = None            # (Na,3) half-axis
    area_normal: np.ndarray | None = None       # (Na,3) unit, the emitting side
    area_radiance: np.ndarray | None = None     # (Na,3)
    area_disk: np.ndarray | None = None         # (Na,) 1 = disk / ellipse
    area_visibility: np.ndarray | None = None   # (Na,) AREA_* bits
    area_light: np.ndarray | None = None        # (Na,) int32 one of its oriented lights, -1 none
    # Point and spot lights' shapes seen by rays (_OPTIONAL_SPHERE_ARRAYS).
    sphere_center: np.ndarray | None = None         # (Ns,3)
    sphere_radius: np.ndarray | None = None         # (Ns,) m
    sphere_radiance: np.ndarray | None = None       # (Ns,3)
    sphere_disk: np.ndarray | None = None           # (Ns,) 1 = disk facing the ray origin
    sphere_visibility: np.ndarray | None = None     # (Ns,) AREA_* bits
    sphere_spot_axis: np.ndarray | None = None      # (Ns,3) unit
    sphere_spot_cos_half: np.ndarray | None = None  # (Ns,) < -1: a point light
    sphere_spot_blend: np.ndarray | None = None     # (Ns,)
    sphere_first: np.ndarray | None = None          # (Ns,) int32 its first oriented light
    sphere_count: np.ndarray | None = None          # (Ns,) int32 its oriented lights (0: none)
    # Suns' disks seen by escaping rays (_OPTIONAL_SUN_ARRAYS).
    sun_direction: np.ndarray | None = None         # (Nu,3) unit, towards the sun
    sun_cos_half: np.ndarray | None = None          # (Nu,)
    sun_radiance: np.ndarray | None = None          # (Nu,3)
    sun_visibility: np.ndarray | None = None        # (Nu,) AREA_* bits
    sun_light: np.ndarray | None = None             # (Nu,) int32 one of its directional lights, -1 none
    # The world's environment map seen by escaping rays (_OPTIONAL_WORLD_ENV).
    world_env_image: np.ndarray | None = None       # (H,W,3) row 0 at the top
    world_env_lookup: np.ndarray | None = None      # (3,3) map-from-world
    world_env_scale: np.ndarray | None = None       # (3,)
    world_env_closest: np.ndarray | None = None     # () int: 1 Closest, 0 Linear
    # A sky's sun disc seen by escaping rays (_OPTIONAL_WORLD_SUN).
    world_sun_patch: np.ndarray | None = None       # (P,P,3)
    world_sun_frame: np.ndarray | None = None       # (3,3) rows e1, e2, s
    world_sun_extent: np.ndarray | None = None      # () tangent half width
    world_sun_half: np.ndarray | None = None        # () the disc's half angle, rad
    # A Light Path world seen after a bounce (_OPTIONAL_WORLD_BOUNCE).
    world_env_bounce_images: np.ndarray | None = None  # (K,H,W,3)
    world_env_bounce_flags: np.ndarray | None = None   # (K,) int32
    directional_solid_angle: np.ndarray | None = None  # (Nd,) sr; None = 0
    # Light sets (lightsets.py: light linking, shadow linking, Ray
    # Visibility, light groups); None = one plain set of every light.
    light_set_omni: np.ndarray | None = None         # (No,) int32 set of each light
    light_set_oriented: np.ndarray | None = None     # (Nr - n_vpl,) int32 (VPLs: the plain set)
    light_set_directional: np.ndarray | None = None  # (Nd,) int32
    light_set_flags: np.ndarray | None = None        # (S,) int32 lightsets.SET_* bits
    light_set_group: np.ndarray | None = None        # (S,) int32 into light_group_names, -1 none
    light_set_receivers: np.ndarray | None = None    # (S,O) bool objects lit (light linking)
    light_set_blockers: np.ndarray | None = None     # (S,O) bool objects blocking (shadow linking)
    object_visibility: np.ndarray | None = None      # (O,) int32 lightsets.OBJECT_* bits
    object_emission_set: np.ndarray | None = None    # (O,) int32 the set of its emission, -1 none
    # (n_vpl,) int32 the light group of each VPL's light (-1 none), set by
    # instant_radiosity.with_vpls when the lights have groups (not saved:
    # VPLs exist only during a render); None = no group
    vpl_light_group: np.ndarray | None = None
    # The clamp compensation and the bounce limit (instant_radiosity.with_vpls,
    # lightsets._with_vpl_levels; not saved): (n_vpl,) int32 the compensation
    # level whose points each VPL lights: 0 the VPLs traced (the camera
    # points'), l >= 1 a copy, for the level-l points, of a VPL of depth
    # <= k - l; None = every point sees every VPL (no copies)
    vpl_level: np.ndarray | None = None
    # the bounce limit k the VPLs were traced with (0: not known): at most
    # min(k, clamp_compensation.LEVELS) levels of compensation
    vpl_bounces: int = 0
    light_group_names: tuple = ()
    world_light_group: int = -1                      # the background seen goes to this group's pass
    world_visibility: int = 7                        # AREA_* bits of the rays that see the background
    # 1: the lights stand for the surfaces' emission / the world (glossy rays
    # gather none of it, specular.py); 0: they are seen only
    emission_as_lights: int = 0
    world_as_lights: int = 0
    # lightsets.LightSets.of's cache ((rules,) once resolved; reset by validate)
    _light_sets: tuple | None = dataclasses.field(default=None, init=False, repr=False, compare=False)

    # -- convenience -------------------------------------------------------
    @property
    def n_omni(self) -> int:
        return int(self.omni_position.shape[0])

    @property
    def n_oriented(self) -> int:
        return int(self.oriented_position.shape[0])

    @property
    def n_directional(self) -> int:
        return int(self.directional_direction.shape[0])

    @property
    def vpl_start(self) -> int:
        """Index of the first VPL among the oriented lights."""
        return self.n_oriented - int(self.n_vpl)

    @property
    def n_vpl_traced(self) -> int:
        """The VPLs traced: n_vpl less the compensation levels' copies
        (vpl_level)."""
        if self.vpl_level is None:
            return int(self.n_vpl)
        return int(np.count_nonzero(np.asarray(self.vpl_level) == 0))

    @property
    def n_lights(self) -> int:
        return self.n_omni + self.n_oriented + self.n_directional

    @property
    def n_triangles(self) -> int:
        return int(self.tri_vertices.shape[0])

    def bounds(self):
        """(min (3,), max (3,)) of the triangles, float64 (copies: the caller
        may change them). Kept for this tri_vertices array (a Scene's
        triangles are replaced, never written in place): the light forest,
        the shadow offset and the degenerate-triangle check ask for them in
        one render."""
        tri_vertices = self.tri_vertices
        cached = _BOUNDS.get(id(tri_vertices))
        if cached is None or cached[0]() is not tri_vertices:
            key = id(tri_vertices)
            cached = (weakref.ref(tri_vertices, lambda _ref, key=key: _BOUNDS.pop(key, None)),
                      *_vertex_bounds(tri_vertices))
            _BOUNDS[key] = cached
        return cached[1].copy(), cached[2].copy()

    def diagonal(self) -> float:
        lo, hi = self.bounds()
        return float(np.linalg.norm(hi - lo))

    # -- validation --------------------------------------------------------
    def validate(self) -> "Scene":
        """Coerce dtypes, check shapes, finiteness and ranges. Returns self;
        raises SceneError naming the first bad field."""
        sizes: dict[str, tuple[int, str]] = {}
        for name, (dtype, pattern) in _ARRAY_FIELDS.items():
            value = getattr(self, name)
            arr = _as_array(name, value, dtype)
            if arr.ndim != len(pattern):
                raise SceneError(
                    f"{name}: expected {len(pattern)} dimensions {_fmt(pattern)}, got shape {arr.shape}")
            for axis, (want, got) in enumerate(zip(pattern, arr.shape)):
                if isinstance(want, int):
                    if got != want:
                        raise SceneError(f"{name}: expected shape {_fmt(pattern)}, got {arr.shape}")
                elif want in sizes and sizes[want][0] != got:
                    raise SceneError(
                        f"{name}: has {got} rows but {sizes[want][1]} has {sizes[want][0]}"
                        " (mismatched arrays)")
                else:
                    sizes.setdefault(want, (got, name))
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                bad = np.argwhere(~np.isfinite(arr))[0]
                raise SceneError(f"{name}: non-finite value (NaN or inf) at index {tuple(int(i) for i in bad)}")
            setattr(self, name, arr)
        m = self.mat_diffuse.shape[0]
        for name, (dtype, pattern, fill) in _OPTIONAL_MATERIAL_ARRAYS.items():
            value = getattr(self, name)
            shape = tuple(m if p == "M" else p for p in pattern)
            if value is None:
                setattr(self, name, np.full(shape, fill, dtype))
                continue
            arr = _as_array(name, value, dtype)
            if arr.shape != shape:
                raise SceneError(f"{name}: expected shape {shape} (one row per material), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"{name}: non-finite value (NaN or inf)")
            setattr(self, name, arr)
        if self.area_center is not None and self.area_light is None:   # (absent: none)
            self.area_light = np.full(np.shape(self.area_center)[:1], -1, np.int32)
        if self.sun_direction is not None and self.sun_light is None:
            self.sun_light = np.full(np.shape(self.sun_direction)[:1], -1, np.int32)
        if self.sphere_center is not None:
            for name in ("sphere_first", "sphere_count"):   # (absent: no oriented lights of their own)
                if getattr(self, name) is None:
                    setattr(self, name, np.zeros(np.shape(self.sphere_center)[:1], np.int32))
        for group, first in ((_OPTIONAL_AREA_ARRAYS, "area_center"), (_OPTIONAL_SPHERE_ARRAYS, "sphere_center"),
                             (_OPTIONAL_SUN_ARRAYS, "sun_direction")):
            self._validate_shape_arrays(group, first)
        lamps = self.oriented_position.shape[0] - int(self.n_vpl)
        if self.sphere_count.size and (self.sphere_count.min() < 0 or self.sphere_first.min() < 0
                                       or (self.sphere_first + self.sphere_count).max() > max(lamps, 0)):
            raise SceneError(f"sphere_first, sphere_count: each sphere's oriented lights must lie in "
                             f"[0, {lamps}) (the oriented lights before the VPLs)")
        if self.area_light.size and (self.area_light.min() < -1 or self.area_light.max() >= max(lamps, 0)):
            raise SceneError(f"area_light: must lie in [-1, {lamps}) (an oriented light before the VPLs)")
        n_dir = self.directional_direction.shape[0]
        if self.sun_light.size and (self.sun_light.min() < -1 or self.sun_light.max() >= n_dir):
            raise SceneError(f"sun_light: must lie in [-1, {n_dir}) (a directional light)")
        n_dir = self.directional_direction.shape[0]
        for name, fill in _OPTIONAL_DIRECTIONAL.items():
            value = getattr(self, name)
            if value is None:
                value = np.full(n_dir, fill, np.float32)
            arr = _as_array(name, value, np.float32)
            if arr.shape != (n_dir,):
                raise SceneError(f"{name}: expected shape ({n_dir},) (one per directional light), got {arr.shape}")
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise SceneError(f"{name}: must be finite and >= 0")
            setattr(self, name, arr)
        if np.any(self.area_radiance < 0):
            raise SceneError("area_radiance: negative values are not allowed")
        if np.any(self.sphere_radiance < 0):
            raise SceneError("sphere_radiance: negative values are not allowed")
        if np.any(self.sphere_radius <= 0):
            raise SceneError("sphere_radius: must be > 0")
        if np.any(self.sun_radiance < 0):
            raise SceneError("sun_radiance: negative values are not allowed")
        if np.any((self.mat_alpha < 0) | (self.mat_alpha > 1)):
            raise SceneError("mat_alpha: must lie in [0, 1]")
        if np.any(self.mat_ior < 1):
            raise SceneError("mat_ior: an index of refraction must be >= 1")
        self._validate_programs()
        optional = {name: type(default) for name, default in _OPTIONAL_SCALARS.items()}
        for name, kind in {**_SCALAR_FIELDS, **optional}.items():
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value = value.item()
            try:
                value = kind(value)
            except (TypeError, ValueError):
                raise SceneError(f"{name}: expected {kind.__name__}, got {value!r}") from None
            if kind is float and not math.isfinite(value):
                raise SceneError(f"{name}: non-finite value {value}")
            setattr(self, name, value)

        if not 0 <= self.n_vpl <= self.n_oriented:
            raise SceneError(f"n_vpl: must lie in [0, {self.n_oriented}] (the oriented lights), got {self.n_vpl}")
        if self.camera_aperture_radius < 0:
            raise SceneError(f"camera_aperture_radius: must be >= 0, got {self.camera_aperture_radius}")
        if self.camera_aperture_radius > 0 and not self.camera_focus_distance > 0:
            raise SceneError(f"camera_focus_distance: must be > 0 with depth of field, got "
                             f"{self.camera_focus_distance}")
        if not (math.isfinite(self.vpl_clamp) and self.vpl_clamp >= 0):
            raise SceneError(f"vpl_clamp: must be a finite distance >= 0, got {self.vpl_clamp}")

        if self.n_triangles == 0:
            raise SceneError("tri_vertices: the scene has no triangles")
        self._validate_objects()
        from . import lightsets
        try:
            lightsets.validate(self)
        except lightsets.LightSetError as exc:
            raise SceneError(str(exc)) from None
        self._light_sets = None
        m = self.mat_diffuse.shape[0]
        if m == 0:
            raise SceneError("mat_diffuse: the scene has no materials")
        if self.tri_material.min() < 0 or self.tri_material.max() >= m:
            raise SceneError(f"tri_material: indices must lie in [0, {m})")
        for name in ("mat_diffuse", "mat_specular", "mat_exponent", "mat_emission", "mat_transmission",
                     "mat_transmission_reflection", "omni_intensity",
                     "oriented_intensity", "directional_irradiance", "world_color"):
            if np.any(getattr(self, name) < 0):
                raise SceneError(f"{name}: negative values are not allowed")
        if self.n_lights == 0:
            raise SceneError("lights: the scene has no lights (omni, oriented and directional are all empty)")
        for name in ("oriented_normal", "directional_direction", "omni_spot_axis"):
            arr = getattr(self, name)
            if arr.shape[0]:
                length = np.linalg.norm(arr, axis=1)
                if np.any(np.abs(length - 1) > 1e-3):
                    i = int(np.argmax(np.abs(length - 1)))
                    raise SceneError(f"{name}: row {i} is not a unit vector (length {length[i]:.6g})")
        if np.any(self.omni_spot_blend < 0) or np.any(self.omni_spot_blend > 1):
            raise SceneError("omni_spot_blend: must lie in [0, 1]")
        if np.any(self.omni_spot_cos_half >= 1):
            raise SceneError("omni_spot_cos_half: a spot cone needs an angle > 0 (cos_half < 1)")
        if self.camera_type not in ("PERSP", "ORTHO", "PANO"):
            raise SceneError(f"camera_type: expected 'PERSP', 'ORTHO' or 'PANO', got {self.camera_type!r}")
        if self.camera_type == "PANO":
            self._validate_panorama()
        if self.width <= 0 or self.height <= 0:
            raise SceneError(f"width/height: resolution must be positive, got {self.width}x{self.height}")
        if self.width * self.height > 16384 * 16384:
            raise SceneError(f"width/height: resolution {self.width}x{self.height} is too large")
        if self.camera_type == "PERSP" and not (0 < self.camera_fov < math.pi):
            raise SceneError(f"camera_fov: must lie in (0, pi), got {self.camera_fov}")
        if self.camera_type == "ORTHO" and not self.camera_ortho_scale > 0:
            raise SceneError(f"camera_ortho_scale: must be positive, got {self.camera_ortho_scale}")
        rot = self.camera_to_world[:3, :3]
        if abs(np.linalg.det(rot)) < 1e-12:
            raise SceneError("camera_to_world: the camera matrix is singular")
        self._validate_camera_matrices()
        self._validate_world_env()
        self._validate_ranges()
        if self.ies_omni is not None:
            try:
                self.ies_omni.validate(self.omni_position.shape[0])
            except (AttributeError, ValueError) as exc:
                raise SceneError(f"ies_omni: {exc}") from None
        return self

    def _validate_objects(self) -> None:
        """tri_object / object_names / object_pass_index: shapes and index
        ranges checked; None stays None (one object, pass index 0: see
        object_pass_index_of), so that triangles may change afterwards."""
        t = np.asarray(self.tri_vertices).shape[0]
        names = tuple(str(n) for n in self.object_names)
        self.object_names = names
        if self.tri_object is None and self.object_pass_index is None:
            return
        if self.tri_object is None or self.object_pass_index is None:
            raise SceneError("tri_object and object_pass_index: give both or neither")
        for name, rows in (("tri_object", t), ("object_pass_index", len(names))):
            value = getattr(self, name)
            arr = _as_array(name, value, np.int32)
            if arr.shape != (rows,):
                raise SceneError(f"{name}: expected shape ({rows},), got {arr.shape}")
            setattr(self, name, arr)
        if t and (self.tri_object.min() < 0 or self.tri_object.max() >= len(names)):
            raise SceneError(f"tri_object: indices must lie in [0, {len(names)}) (object_names)")

    def object_pass_index_of(self, tri: np.ndarray) -> np.ndarray:
        """Blender pass index of the objects of triangles ``tri`` (0 without
        objects)."""
        if self.tri_object is None:
            return np.zeros(np.shape(tri), np.int32)
        return self.object_pass_index[self.tri_object[tri]]

    def _validate_panorama(self) -> None:
        """A panoramic camera's fields (camera.panorama_directions)."""
        from .camera import PANORAMA_TYPES
        kind = str(self.camera_panorama_type)
        if kind not in PANORAMA_TYPES:
            raise SceneError(f"camera_panorama_type: expected one of {PANORAMA_TYPES}, got {kind!r}")
        if self.camera_window_matrix is not None:
            raise SceneError("camera_window_matrix: a panoramic camera has no view matrices")
        if kind == "EQUIRECTANGULAR":
            for lo, hi in (("camera_latitude_min", "camera_latitude_max"),
                           ("camera_longitude_min", "camera_longitude_max")):
                if getattr(self, lo) == getattr(self, hi):
                    raise SceneError(f"{lo}/{hi}: an empty range ({getattr(self, lo)})")
        if kind.startswith("FISHEYE") and not 0 < self.camera_fisheye_fov <= 2 * math.pi + 1e-6:
            raise SceneError(f"camera_fisheye_fov: must lie in (0, 2 pi], got {self.camera_fisheye_fov}")
        if kind in ("FISHEYE_EQUISOLID", "FISHEYE_LENS_POLYNOMIAL"):
            names = ("camera_sensor_width", "camera_sensor_height") + (
                ("camera_fisheye_lens",) if kind == "FISHEYE_EQUISOLID" else ())
            for name in names:
                if not getattr(self, name) > 0:
                    raise SceneError(f"{name}: must be positive, got {getattr(self, name)}")

    def _validate_world_env(self) -> None:
        present = [getattr(self, name) is not None for name in _OPTIONAL_WORLD_ENV]
        if not any(present):
            return
        if not all(present):
            raise SceneError("world_env_*: give the image, lookup, scale and closest together or none")
        shapes = {"world_env_lookup": (3, 3), "world_env_scale": (3,), "world_env_closest": ()}
        for name in _OPTIONAL_WORLD_ENV:
            dtype = np.int32 if name == "world_env_closest" else np.float32
            arr = _as_array(name, getattr(self, name), dtype)
            if name == "world_env_closest" and arr.size == 1:
                arr = arr.reshape(())
            if name in shapes:
                if arr.shape != shapes[name]:
                    raise SceneError(f"{name}: expected shape {shapes[name]}, got {arr.shape}")
            elif arr.ndim != 3 or arr.shape[2] != 3 or arr.size == 0:
                raise SceneError(f"{name}: expected shape (H, W, 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"{name}: non-finite value (NaN or inf)")
            setattr(self, name, arr)
        if np.any(self.world_env_image < 0) or np.any(self.world_env_scale < 0):
            raise SceneError("world_env_image/world_env_scale: negative values are not allowed")
        self._validate_world_sun()
        self._validate_world_bounce()

    def _validate_world_bounce(self) -> None:
        present = [getattr(self, name) is not None for name in _OPTIONAL_WORLD_BOUNCE]
        if not any(present):
            return
        if not all(present) or self.world_env_image is None:
            raise SceneError("world_env_bounce_*: give the images and flags together, with world_env_*")
        images = _as_array("world_env_bounce_images", self.world_env_bounce_images, np.float32)
        flags = _as_array("world_env_bounce_flags", self.world_env_bounce_flags, np.int32).reshape(-1)
        if images.ndim != 4 or images.shape[1:] != self.world_env_image.shape or images.shape[0] != flags.size:
            raise SceneError(f"world_env_bounce_images: expected shape ({flags.size}, "
                             f"{', '.join(map(str, self.world_env_image.shape))}), got {images.shape}")
        if not np.all(np.isfinite(images)) or np.any(images < 0):
            raise SceneError("world_env_bounce_images: negative or non-finite values are not allowed")
        self.world_env_bounce_images, self.world_env_bounce_flags = images, flags

    def _validate_world_sun(self) -> None:
        present = [getattr(self, name) is not None for name in _OPTIONAL_WORLD_SUN]
        if not any(present):
            return
        if not all(present) or self.world_env_image is None:
            raise SceneError("world_sun_*: give the patch, frame, extent and half angle together, with world_env_*")
        patch = _as_array("world_sun_patch", self.world_sun_patch, np.float32)
        frame = _as_array("world_sun_frame", self.world_sun_frame, np.float32)
        extent = _as_array("world_sun_extent", self.world_sun_extent, np.float32).reshape(())
        half = _as_array("world_sun_half", self.world_sun_half, np.float32).reshape(())
        if patch.ndim != 3 or patch.shape[2] != 3 or patch.shape[0] != patch.shape[1] or patch.shape[0] < 2:
            raise SceneError(f"world_sun_patch: expected shape (P, P, 3), got {patch.shape}")
        if frame.shape != (3, 3):
            raise SceneError(f"world_sun_frame: expected shape (3, 3), got {frame.shape}")
        for name, arr in (("world_sun_patch", patch), ("world_sun_frame", frame), ("world_sun_extent", extent),
                          ("world_sun_half", half)):
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"{name}: non-finite value (NaN or inf)")
        if np.any(patch < 0) or not extent > 0 or not 0 < half < np.arctan(extent):
            raise SceneError("world_sun_patch/_extent/_half: negative patch values, extent <= 0 or a half "
                             "angle outside (0, atan(extent))")
        if not np.allclose(frame.astype(np.float64) @ frame.T.astype(np.float64), np.eye(3), atol=1e-4):
            raise SceneError("world_sun_frame: its rows must be orthonormal")
        self.world_sun_patch, self.world_sun_frame, self.world_sun_extent, self.world_sun_half = \
            patch, frame, extent, half

    def _validate_camera_matrices(self) -> None:
        present = [getattr(self, name) is not None for name in _OPTIONAL_CAMERA_MATRICES]
        if not any(present):
            return
        if not all(present):
            raise SceneError("camera_view_matrix/camera_window_matrix: give both matrices or neither")
        for name in _OPTIONAL_CAMERA_MATRICES:
            arr = _as_array(name, getattr(self, name), np.float64)
            if arr.shape != (4, 4):
                raise SceneError(f"{name}: expected shape (4, 4), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"{name}: non-finite value (NaN or inf)")
            setattr(self, name, arr)
        if abs(np.linalg.det(self.camera_window_matrix @ self.camera_view_matrix)) < 1e-300:
            raise SceneError("camera_window_matrix: the view projection is singular")
        from .camera import is_perspective
        want = "PERSP" if is_perspective(self.camera_window_matrix) else "ORTHO"
        if self.camera_type != want:
            raise SceneError(f"camera_type: {self.camera_type!r} but camera_window_matrix is "
                             f"{'a perspective' if want == 'PERSP' else 'an orthographic'} projection")

    def _validate_shape_arrays(self, group: dict, first: str) -> None:
        """Check (and convert) one group of optional per-shape arrays
        (_OPTIONAL_AREA_ARRAYS, _OPTIONAL_SPHERE_ARRAYS): dtype, trailing
        shape, one row count, finite; None becomes 0 rows."""
        rows = None
        for name, (dtype, pattern) in group.items():
            value = getattr(self, name)
            if value is None:
                value = np.zeros((0,) + tuple(pattern[1:]), dtype)
            arr = _as_array(name, value, dtype)
            if arr.ndim != len(pattern) or tuple(arr.shape[1:]) != tuple(pattern[1:]):
                raise SceneError(f"{name}: expected shape {_fmt(pattern)}, got {arr.shape}")
            if rows is None:
                rows = arr.shape[0]
            elif arr.shape[0] != rows:
                raise SceneError(f"{name}: has {arr.shape[0]} rows but {first} has {rows}"
                                 " (mismatched arrays)")
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                raise SceneError(f"{name}: non-finite value (NaN or inf)")
            setattr(self, name, arr)

    def _validate_programs(self) -> None:
        """corner_attributes (T,3,C), mat_program (one per material or
        none), textures (textures.ImageTexture); parses the programs once
        (``self.programs``: a Program or None per material)."""
        from .node_programs import Program
        from .textures import ImageTexture
        t = int(np.asarray(self.tri_vertices).shape[0])
        attrs = {}
        for name, value in dict(self.corner_attributes or {}).items():
            arr = np.ascontiguousarray(np.asarray(value), np.float32)
            if arr.ndim != 3 or arr.shape[0] != t or arr.shape[1] != 3:
                raise SceneError(f"corner_attributes['{name}']: expected shape ({t}, 3, C), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"corner_attributes['{name}']: non-finite value (NaN or inf)")
            attrs[str(name)] = arr
        self.corner_attributes = attrs
        textures = []
        for i, tex in enumerate(list(self.textures or [])):
            if not isinstance(tex, ImageTexture):
                try:
                    tex = ImageTexture(f"texture{i}", np.asarray(tex))
                except ValueError as exc:
                    raise SceneError(f"textures[{i}]: {exc}") from None
            textures.append(tex)
        self.textures = textures
        m = int(np.asarray(self.mat_diffuse).shape[0])
        progs = tuple(str(p) for p in (self.mat_program or ()))
        if progs and len(progs) != m:
            raise SceneError(f"mat_program: expected one entry per material ({m}), got {len(progs)}")
        self.mat_program = progs
        parsed = []
        for i, text in enumerate(progs):
            if not text:
                parsed.append(None)
                continue
            try:
                prog = Program.from_json(text)
            except (ValueError, KeyError, TypeError) as exc:
                raise SceneError(f"mat_program[{i}]: not a valid shader program ({exc})") from None
            for k in prog.textures:
                if not 0 <= k < len(textures):
                    raise SceneError(f"mat_program[{i}]: texture {k} does not exist ({len(textures)} textures)")
            parsed.append(prog)
        self.programs = parsed if any(p is not None for p in parsed) else []

    def _validate_ranges(self) -> None:
        """Values that are finite but that float32 arithmetic cannot render:
        coordinates beyond MAX_COORDINATE (squared distances overflow: from
        ~1e19 m the light tree's bounds become inf and the image silently
        wrong), emission beyond MAX_EMISSION, clipping, all-degenerate
        geometry (nothing to hit: a black image)."""
        for name in ("tri_vertices", "omni_position", "oriented_position"):
            arr = getattr(self, name)
            if arr.size and np.abs(arr).max() > MAX_COORDINATE:
                bad = np.unravel_index(int(np.argmax(np.abs(arr))), arr.shape)
                raise SceneError(f"{name}: coordinate {float(arr[bad]):.3g} at index {tuple(int(i) for i in bad)} "
                                 f"is beyond +-{MAX_COORDINATE:.0e} m (move the scene nearer the origin)")
        if np.abs(self.camera_to_world[:3, 3]).max() > MAX_COORDINATE:
            raise SceneError(f"camera_to_world: the camera is beyond +-{MAX_COORDINATE:.0e} m")
        for name in ("omni_intensity", "oriented_intensity", "directional_irradiance", "world_color"):
            arr = getattr(self, name)
            if arr.size and arr.max() > MAX_EMISSION:
                raise SceneError(f"{name}: {float(arr.max()):.3g} is beyond {MAX_EMISSION:.0e} "
                                 "(float32 sums of light would overflow)")
        if not 0 <= self.clip_start < self.clip_end:
            raise SceneError(f"clip_start/clip_end: need 0 <= clip_start < clip_end, got "
                             f"{self.clip_start:g} and {self.clip_end:g} (nothing would be visible)")
        v = self.tri_vertices
        area2 = np.einsum("ij,ij->i", *(2 * [np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])]))
        if not np.any(area2 > 0):
            raise SceneError(f"tri_vertices: all {self.n_triangles} triangles are degenerate (zero area)")

    # -- degenerate geometry -----------------------------------------------
    def drop_degenerate_triangles(self) -> int:
        """Remove zero-area triangles in place; returns how many were removed."""
        v = self.tri_vertices
        area2 = np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        keep = area2 > 1e-12 * max(self.diagonal(), 1e-12) ** 2
        removed = int((~keep).sum())
        if removed:
            self.tri_vertices = np.ascontiguousarray(v[keep])
            self.tri_normals = np.ascontiguousarray(self.tri_normals[keep])
            self.tri_material = np.ascontiguousarray(self.tri_material[keep])
            if self.tri_object is not None:
                self.tri_object = np.ascontiguousarray(np.asarray(self.tri_object)[keep])

            self.corner_attributes = {k: np.ascontiguousarray(v[keep])
                                      for k, v in self.corner_attributes.items()}
        return removed


def _fmt(pattern) -> str:
    return "(" + ", ".join(str(p) for p in pattern) + ")"


CAMERA_FIELDS = ("camera_to_world", "camera_type", "camera_fov", "camera_ortho_scale", "camera_shift",
                 "width", "height", "clip_start", "clip_end") + _OPTIONAL_CAMERA_MATRICES + tuple(
                     name for name in _OPTIONAL_SCALARS if name.startswith("camera_") and "aperture" not in name
                     and "focus" not in name)


def with_camera(scene: Scene, camera: Scene) -> Scene:
    """A shallow copy of ``scene`` (the same arrays) seen through ``camera``'s
    camera and resolution (CAMERA_FIELDS)."""
    return dataclasses.replace(scene, **{name: getattr(camera, name) for name in CAMERA_FIELDS})


def face_normals(tri_vertices: np.ndarray) -> np.ndarray:
    """Unit geometric normals (T,3) of triangles (T,3,3); zero for degenerate."""
    n = np.cross(tri_vertices[:, 1] - tri_vertices[:, 0], tri_vertices[:, 2] - tri_vertices[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.maximum(length, 1e-30)).astype(np.float32)


def save_scene(path: str | os.PathLike, scene: Scene) -> None:
    """Write a validated scene as a versioned, compressed .npz."""
    scene.validate()
    if scene.ies_omni is not None:
        raise SceneError("ies_omni: scenes with IES profiles cannot be saved as .npz yet")
    data = {name: getattr(scene, name)
            for name in list(_ARRAY_FIELDS) + list(_OPTIONAL_MATERIAL_ARRAYS) + list(_OPTIONAL_AREA_ARRAYS)
            + list(_OPTIONAL_SPHERE_ARRAYS) + list(_OPTIONAL_SUN_ARRAYS) + list(_OPTIONAL_DIRECTIONAL)}
    for name in list(_SCALAR_FIELDS) + list(_OPTIONAL_SCALARS):
        data[name] = np.asarray(getattr(scene, name))
    for name in _OPTIONAL_CAMERA_MATRICES + _OPTIONAL_WORLD_ENV + _OPTIONAL_WORLD_SUN + _OPTIONAL_WORLD_BOUNCE:
        if getattr(scene, name) is not None:
            data[name] = getattr(scene, name)
    data["mat_names"] = np.asarray(list(scene.mat_names) or [""] * 0, dtype=str)
    if scene.tri_object is not None:
        data["tri_object"] = scene.tri_object
        data["object_names"] = np.asarray(list(scene.object_names), dtype=str)
        data["object_pass_index"] = scene.object_pass_index
    from .lightsets import SET_ARRAYS
    for name in SET_ARRAYS:
        if getattr(scene, name) is not None:
            data[name] = getattr(scene, name)
    if scene.light_group_names:
        data["light_group_names"] = np.asarray(list(scene.light_group_names), dtype=str)
    for name, arr in scene.corner_attributes.items():
        data[CORNER_PREFIX + name] = arr
    if scene.mat_program:
        data["mat_program"] = np.asarray(list(scene.mat_program), dtype=str)
    for i, tex in enumerate(scene.textures):
        data[f"{TEXTURE_PREFIX}{i}"] = tex.pixels
    if scene.textures:
        data["texture_names"] = np.asarray([t.name for t in scene.textures], dtype=str)
        data["texture_srgb"] = np.asarray([bool(t.srgb) for t in scene.textures])
    data["format"] = np.asarray(SCENE_FORMAT)
    data["version"] = np.asarray(SCENE_VERSION)
    from .cache import write_npz_atomic
    write_npz_atomic(os.fspath(path), data)   # (temporary file, renamed into place)


# deflate expands at most ~1032:1: a member whose header claims more bytes
# than this times its compressed size is damaged (or crafted to exhaust memory)
_MAX_DEFLATE_RATIO = 1100


def _check_npz_headers(path) -> None:
    """Read only the headers of a scene .npz (SceneError if wrong): each
    member a .npy array of a plain dtype (no objects), its claimed size
    within what the member's compressed bytes can hold, scalar fields of
    shape (), array fields with their number of dimensions. Nothing big is
    allocated, whatever the headers claim."""
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a folder, not a scene file") from None
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a scene file ({exc or 'not a zip archive'})") from None
    scalars = set(_SCALAR_FIELDS) | set(_OPTIONAL_SCALARS) | {"format", "version"}
    file_size = os.path.getsize(path)
    with zf:
        for info in zf.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            try:
                with zf.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(f)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(f)
                    else:
                        raise ValueError(f"unknown .npy version {version}")
            except SceneError:
                raise
            except Exception as exc:  # zlib.error, BadZipFile, ValueError, EOFError ...
                raise SceneError(f"{path}: damaged scene file, field {name!r} ({type(exc).__name__}: "
                                 f"{exc})") from None
            if dtype.hasobject or dtype.kind not in "biufU":
                raise SceneError(f"{name}: dtype {dtype} is not allowed in a scene file (numbers or text only)")
            nbytes = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
            room = info.compress_size if info.compress_type == zipfile.ZIP_STORED else \
                _MAX_DEFLATE_RATIO * info.compress_size + 4096
            if nbytes > room or nbytes > info.file_size or info.compress_size > file_size:
                raise SceneError(f"{name}: damaged scene file: its header claims shape {shape} ({nbytes:.3g} "
                                 f"bytes) in {info.compress_size} bytes of data")
            if name in scalars and shape != ():
                raise SceneError(f"{name}: expected a single value, got an array of shape {shape}")
            if name in _ARRAY_FIELDS and len(shape) != len(_ARRAY_FIELDS[name][1]):
                pattern = _ARRAY_FIELDS[name][1]
                raise SceneError(f"{name}: expected {len(pattern)} dimensions {_fmt(pattern)}, got shape {shape}")


def load_scene(path: str | os.PathLike) -> Scene:
    """Read and validate a scene written by save_scene. The headers are
    checked first (_check_npz_headers); a file that is truncated, empty,
    bit-flipped or holds the wrong kind of data is a SceneError."""
    _check_npz_headers(path)
    try:
        return _load_checked(path)
    except SceneError:
        raise
    except Exception as exc:  # zlib.error, BadZipFile (CRC), EOFError, ValueError ...
        raise SceneError(f"{path}: damaged scene file ({type(exc).__name__}: {exc})") from None


def _load_checked(path) -> Scene:
    try:
        npz = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except (OSError, ValueError) as exc:
        raise SceneError(f"{path}: not a scene file ({exc})") from None
    if not isinstance(npz, np.lib.npyio.NpzFile):
        raise SceneError(f"{path}: not a scene file (a plain .npy array, not an .npz archive)")
    with npz:
        if "format" not in npz.files or str(npz["format"]) != SCENE_FORMAT:
            raise SceneError(f"{path}: not a {SCENE_FORMAT} file (field 'format' missing)")
        version = int(npz["version"]) if "version" in npz.files else -1
        if version != SCENE_VERSION:
            raise SceneError(
                f"version: {path} is scene format version {version}; this build reads version {SCENE_VERSION}")
        kwargs = {}
        for name in list(_ARRAY_FIELDS) + list(_SCALAR_FIELDS):
            if name not in npz.files:
                raise SceneError(f"{name}: missing from {path}")
            kwargs[name] = npz[name]
        for name, default in _OPTIONAL_SCALARS.items():
            kwargs[name] = npz[name].item() if name in npz.files else default
        for name in list(_OPTIONAL_MATERIAL_ARRAYS) + list(_OPTIONAL_CAMERA_MATRICES) + list(_OPTIONAL_AREA_ARRAYS) \
                + list(_OPTIONAL_WORLD_ENV) + list(_OPTIONAL_WORLD_SUN) + list(_OPTIONAL_WORLD_BOUNCE) \
                + list(_OPTIONAL_SPHERE_ARRAYS) + list(_OPTIONAL_SUN_ARRAYS) + list(_OPTIONAL_DIRECTIONAL):
            if name in npz.files:
                kwargs[name] = npz[name]
        kwargs["mat_names"] = tuple(str(s) for s in npz["mat_names"]) if "mat_names" in npz.files else ()
        if "tri_object" in npz.files:
            kwargs["object_names"] = tuple(str(s) for s in npz["object_names"])
            kwargs["tri_object"] = npz["tri_object"]
            kwargs["object_pass_index"] = npz["object_pass_index"]

        from .lightsets import SET_ARRAYS
        for name in SET_ARRAYS:
            if name in npz.files:
                kwargs[name] = npz[name]
        if "light_group_names" in npz.files:
            kwargs["light_group_names"] = tuple(str(s) for s in npz["light_group_names"])
        kwargs["corner_attributes"] = {k[len(CORNER_PREFIX):]: npz[k] for k in npz.files
                                       if k.startswith(CORNER_PREFIX)}
        if "mat_program" in npz.files:
            kwargs["mat_program"] = tuple(str(s) for s in npz["mat_program"])
        n_tex = sum(1 for k in npz.files if k.startswith(TEXTURE_PREFIX))
        names = [str(s) for s in npz["texture_names"]] if "texture_names" in npz.files else []
        srgb = [bool(s) for s in npz["texture_srgb"]] if "texture_srgb" in npz.files else []
        from .textures import ImageTexture
        try:
            kwargs["textures"] = [ImageTexture(names[i] if i < len(names) else f"texture{i}",
                                               npz[f"{TEXTURE_PREFIX}{i}"], i < len(srgb) and srgb[i])
                                  for i in range(n_tex)]
        except (KeyError, ValueError) as exc:
            raise SceneError(f"textures: {path} holds a bad texture ({exc})") from None
    for name in _SCALAR_FIELDS:
        kwargs[name] = kwargs[name].item()
    return Scene(**kwargs).validate()
