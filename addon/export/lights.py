"""Blender lights -> the three light groups of ``lightcuts_core.scene.Scene``.

``export_lights(depsgraph, light_budget, seed)`` walks the evaluated
depsgraph's object instances (lights can be instanced by collection
instances, particle systems and geometry nodes) and converts every light with
Blender's conventions *as Cycles renders them*. Each rule below was measured
against Cycles 5.0.1 (bpy 5.0.1, CPU, direct light only, Gaussian 0.01 px
pixel filter) on a white Lambert floor, by comparing the Cycles pixels with
the analytic / numerically integrated irradiance (ratio = Cycles / formula;
the 64-256 spp noise of those single-light renders was < 0.3 %):

Common to every type
- colour = ``light.color`` (x ``light.temperature_color``, the blackbody
  colour Blender computes, when ``use_temperature``; Cycles applies exactly
  that factor: ratio per channel 1.0000 at 3000 K),
- power P = ``energy * 2 ** exposure`` (W; W/m^2 for suns).
- A light whose power or colour is zero or negative is skipped with a warning
  naming it (Cycles would subtract light for a negative power; the core
  cannot, and a zero light is useless). Cycles portals (area lights with
  ``cycles.is_portal``) emit nothing and are skipped. Its shadows (Cast
  Shadow, Ray Visibility > Shadow), light and shadow linking and light group
  become its light set (linking.py): ``arrays["keys_<kind>"]`` (N,) int32
  per exported light of that kind, an index into ``arrays["light_keys"]``
  (a list of ``linking.LightKey``).
- a node tree (``use_nodes``): its constant Emission Color x Strength
  multiplies the colour (light_nodes.py; Blackbody, RGB, Math, Mix
  evaluated, anything else named in a warning). An IES Texture whose Fac
  feeds the Emission's Strength on a point light of radius 0 or a spot:
  ``arrays["ies_omni"]`` (lightcuts_core.ies.IESLights: each light's
  profile and rotation), the light's intensity x the profile's bound.

Point (``omni_*``, cos_half = -2, i.e. no cone)
- I = colour * P / (4 pi) W/sr                   measured ratio 0.99997
- ``normalize`` off: I = colour * P / pi for radius 0 (ratio 3.99989 against
  P / (4 pi)) and colour * P * r^2 for radius r > 0 (ratio 0.12566 = 4 pi r^2
  at r = 0.1, 0.50264 at r = 0.2): i.e. I = P/(4 pi) * 4 * (pi r^2 or 1).
- radius (``shadow_soft_size``) r > 0, point lights: a sphere light, as
  Cycles makes it: a Lambertian sphere of radiance L = I / (pi r^2) (the same
  far field), stratified into oriented lights over its surface
  (``conversions.sphere_light_to_oriented``), sharing the budget with the
  area lights: soft shadows and the near field. ``use_soft_falloff`` (on by
  default: Cycles' disk facing the shaded point, a dimmer near field, e.g.
  0.9914 at r = 0.05 m in a room) multiplies them by d^2 / (d^2 + r^2)
  (lightcuts_core.sphere_lights). Spot lights of radius > 0 alike, each
  oriented light times the cone's smoothstep towards the shaded point
  (Scene.sphere_first/count name each sphere's oriented lights); with an
  IES Texture they stay points (a warning).
Spot (``omni_*`` with a cone)
- I = colour * P / (4 pi) inside the cone, the same as a point of that power
  (measured ratio 0.99997; normalize off x4 like the point light).
- axis = the light's -Z; ``omni_spot_cos_half = cos(spot_size / 2)``
  (``spot_size`` is the full cone angle); ``omni_spot_blend = spot_blend``:
  Cycles' smoothstep((cos - cos_half) / ((1 - cos_half) blend)), the core's
  formula. ``use_square`` is approximated by the round cone (warning).
Area (``oriented_*``): SQUARE, RECTANGLE, DISK, ELLIPSE
- a one-sided Lambertian emitter on the light's -Z side, of radiance
  L = colour * P / (pi A) W/(sr m^2) with A the world-space area (object
  scale included: size * |X axis|, size_y * |Y axis|; A = u v for
  rectangles, pi u v / 4 for disks and ellipses). Measured ratios
  (integrated over the emitter, 1 m above the floor): rectangle 0.99994,
  disk 0.99994, ellipse 0.99994.
- ``normalize`` off: L = colour * P / pi whatever the area (ratio 0.69996 for
  a 0.7 m square = A, 0.49997 for a 1 x 0.5 m rectangle).
- stratified over the surface into n oriented lights of L A / n each
  (``lightcuts_core.conversions.area_light_to_oriented``).
- ``spread`` < 180 deg is not modelled: the light keeps the full cosine
  lobe of the same radiance (a warning names it).
Sun (``directional_*``)
- irradiance on a plane facing the sun's central direction = colour * P
  (W/m^2): measured 0.99999 (angle 0, 30 deg incidence) and 1.00002 for a
  30 deg wide sun at normal incidence. ``sun_to_directional`` spreads E over
  a cone of directions and so delivers E * mean(cos) on that plane; the
  export divides by mean(cos) = (1 + cos(angle/2)) / 2 to keep Cycles' value.
- ``normalize`` off: E = colour * P * pi sin^2(angle/2) for angle > 0 (ratio
  0.78540 for 60 deg, 0.02386 for 10 deg), colour * P at angle 0 (0.99999).
- direction = the light's +Z (pointing from the scene to the sun).

Matched scenes (tests/addon/matched_scenes.py: a floor and two boxes, three
or four lights of one type each, 64 x 48, converged Cycles references in
tests/data), the exported lights rendered exactly (every light, every
shadow ray; tests/data/check_units.py, budget 4,096) / Cycles, luminance
over the lit pixels: point 1.0000, spot 1.0001, area 1.0001, sun 1.0000,
world (export/world.py) 0.9998; mean per-pixel error 0.01-0.11%.

Budget: every point/spot light is one omni light and a sun of angle 0 one
directional light, outside the budget. ``light_budget`` samples are shared
among area lights and suns with an angle: suns get an equal share each
(``SUN_SHARE`` of a light's worth at least ``MIN_SAMPLES``), and the area
lights split the rest in proportion to their emitted power (luminance of
colour x P for normalised lights, of pi L A otherwise), at least
``MIN_SAMPLES`` each (the budget is exceeded, with a warning, only when it
cannot give every light its minimum).
"""

from __future__ import annotations

import math
import re

import numpy as np

from lightcuts_core import conversions
try:
    from .light_nodes import light_node_factor
except ImportError:   # (this module loaded alone: tests/data/check_units.py)
    import importlib.util as _ilu
    import os as _os
    _spec = _ilu.spec_from_file_location("_lc_export_light_nodes",
                                         _os.path.join(_os.path.dirname(__file__), "light_nodes.py"))
    _light_nodes = _ilu.module_from_spec(_spec)
    _spec.loader.exec_module(_light_nodes)
    light_node_factor = _light_nodes.light_node_factor
from lightcuts_core.shading import LUMINANCE64
from lightcuts_core.scene import AREA_CAMERA, AREA_GLOSSY, AREA_TRANSMISSION, MAX_COORDINATE


# fewest samples an area light or a soft sun gets
MIN_SAMPLES = 4

AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")

_KEYS_3 = ("omni_position", "omni_intensity", "omni_spot_axis", "oriented_position",
           "oriented_normal", "oriented_intensity", "directional_direction",
           "directional_irradiance")
_KEYS_1 = ("omni_spot_cos_half", "omni_spot_blend")


def empty_light_arrays() -> dict:
    """Every light field of Scene, empty (float32, (0,3) / (0,))."""
    arrays = {k: np.zeros((0, 3), np.float32) for k in _KEYS_3}
    arrays.update({k: np.zeros(0, np.float32) for k in _KEYS_1})
    return arrays


def light_colour(light) -> np.ndarray:
    """RGB factor: colour x blackbody colour (if use_temperature)."""
    colour = np.array(light.color[:3], np.float64)
    if getattr(light, "use_temperature", False):
        colour = colour * np.array(light.temperature_color[:3], np.float64)
    return colour


def light_power(light) -> float:
    """energy * 2**exposure (W, or W/m^2 for a sun)."""
    return float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))


def _unit(v):
    v = np.asarray(v, np.float64)
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-30 else None


def _instance_name(inst, ob) -> str:
    if getattr(inst, "is_instance", False) and getattr(inst, "parent", None) is not None:
        return f"'{ob.name}' (instanced by '{inst.parent.name}')"
    return f"'{ob.name}'"


def area_light_size(light, matrix):
    """World-space (u axis (3,), v axis (3,) unit, size_u, size_v) of an area
    light: Cycles scales the sizes by the object's X/Y axis lengths."""
    x = matrix[:3, 0]
    y = matrix[:3, 1]
    sx, sy = float(np.linalg.norm(x)), float(np.linalg.norm(y))
    size_u = float(light.size)
    size_v = float(light.size_y) if light.shape in ("RECTANGLE", "ELLIPSE") else size_u
    return x / max(sx, 1e-30), y / max(sy, 1e-30), size_u * sx, size_v * sy


def _allocate(weights: np.ndarray, total: int, minimum: int) -> np.ndarray:
    """Integer counts >= minimum, summing to max(total, minimum*len), in
    proportion to weights (largest remainder)."""
    k = len(weights)
    if k == 0:
        return np.zeros(0, np.int64)
    counts = np.full(k, minimum, np.int64)
    rest = total - minimum * k
    if rest <= 0:
        return counts
    w = np.maximum(np.asarray(weights, np.float64), 0)
    w = w / w.sum() if w.sum() > 0 else np.full(k, 1.0 / k)
    share = w * rest
    base = np.floor(share).astype(np.int64)
    left = rest - int(base.sum())
    if left > 0:
        order = np.argsort(-(share - base), kind="stable")
        base[order[:left]] += 1
    return counts + base


def _seen_by(ob, light) -> int:
    """The AREA_* bits of the rays that see a light's shape: its object's
    Ray Visibility (Cycles 5.0.1 defaults, measured: camera off, glossy and
    transmission on); with Multiple Importance off only camera rays see it
    (Cycles' lights_intersect skips a light without SHADER_USE_MIS for
    every other ray, measured: a sphere light in a mirror reads 0)."""
    seen = ((AREA_CAMERA if getattr(ob, "visible_camera", False) else 0)
            | (AREA_GLOSSY if getattr(ob, "visible_glossy", True) else 0)
            | (AREA_TRANSMISSION if getattr(ob, "visible_transmission", True) else 0))
    if not getattr(getattr(light, "cycles", None), "use_multiple_importance_sampling", True):
        seen &= AREA_CAMERA
    return seen


def _sphere_shape(ob, light, position, radius, radiance, cone=None) -> dict:
    """A point or spot light's shape as rays see it (Scene.sphere_*,
    lightcuts_core.light_shapes): radiance L = I / (pi r^2) uniform over a
    disk facing the ray (Soft Falloff, the default) or the sphere; cone
    (axis, cos_half, blend) for a spot."""
    axis, cos_half, blend = cone if cone is not None else (np.array([0.0, 0.0, -1.0]), -2.0, 0.0)
    return dict(center=position, radius=radius, radiance=radiance,
                disk=int(bool(getattr(light, "use_soft_falloff", True))), visibility=_seen_by(ob, light),
                spot_axis=axis, spot_cos_half=cos_half, spot_blend=blend, first=0, count=0)


_INSTANCED = re.compile(r"^Light '(?P<light>.*?)' \(instanced by '(?P<parent>.*?)'\): (?P<what>.*)$", re.S)


def collapse_instance_warnings(warnings: list[str]) -> list[str]:
    """One warning per light and message, however many instances share it
    (a street lamp instanced 1,200 times said the same thing 1,200 times):
    "Light 'Lamp' (instanced by 'Street.001' and 1,199 more): ...";
    identical messages once; order of first appearance kept."""
    groups: dict = {}     # (light, what) or the message -> [first parent, count]
    order: list = []
    for message in warnings:
        m = _INSTANCED.match(message)
        key = (m["light"], m["what"]) if m else message
        if key not in groups:
            groups[key] = [m["parent"] if m else None, 0]
            order.append(key)
        groups[key][1] += 1
    out = []
    for key in order:
        parent, count = groups[key]
        if parent is None:
            out.append(key)
        else:
            light, what = key
            more = f" and {count - 1:,} more" if count > 1 else ""
            out.append(f"Light '{light}' (instanced by '{parent}'{more}): {what}")
    return out


def _shape_link_warning(ob, name, seen) -> str | None:
    """A warning when the light's linking excludes objects (a receiver
    collection) and its shape is seen by reflections or refractions
    (``seen`` AREA_* bits) that the engine does not hide from the excluded
    objects as Cycles does (a spot with an IES Texture and a radius; point
    and spot spheres, area lights and suns are hidden:
    light_shapes.sphere_radiance, sun_radiance, specular.area_radiance)."""
    linking = getattr(ob, "light_linking", None)
    if linking is None or getattr(linking, "receiver_collection", None) is None:
        return None
    if not seen & (AREA_GLOSSY | AREA_TRANSMISSION):
        return None
    return (f"Light {name}: light linking does not hide its shape from the reflections and refractions "
            "of the objects it excludes (Cycles does); they still show it")


def _seed_for(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, index]).generate_state(1)[0])


def export_lights(depsgraph, light_budget: int, seed: int):
    """Convert every light instance of an evaluated depsgraph.

    Returns (arrays, warnings): ``arrays`` holds every ``omni_*``,
    ``oriented_*`` and ``directional_*`` field of Scene (float32, empty groups
    shaped (0,3) / (0,)); ``warnings`` are messages naming the light.
    """
    try:
        from .linking import light_key
    except ImportError:   # (this module loaded alone: tests/data/check_units.py)
        def light_key(ob):
            return None
    warnings: list[str] = []
    omni = []          # (position, intensity, axis, cos_half, blend, key)
    ies_lights = []    # (omni index, rotation (3,3), IESProfile)
    areas = []         # dicts
    shapes = []        # dicts (_sphere_shape): point / spot lights' seen shapes
    suns = []          # dicts
    sun_disks = []     # dicts: suns' disks seen by escaping rays
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob is None or ob.type != "LIGHT":
            continue
        light = ob.data
        # copy now: the instance iterator reuses its matrix
        matrix = np.array(inst.matrix_world, dtype=np.float64)
        name = _instance_name(inst, ob)
        if not np.all(np.isfinite(matrix)):  # (else the core names only 'oriented_position (i, 0)')
            warnings.append(f"Light {name}: its transform contains NaN or infinite values; skipped")
            continue
        if np.abs(matrix[:3, 3]).max() > MAX_COORDINATE:
            warnings.append(f"Light {name}: its location {tuple(float(f'{c:.3g}') for c in matrix[:3, 3])} is "
                            f"beyond +-{MAX_COORDINATE:.0e} m from the origin (float32 cannot render it); skipped")
            continue
        colour = light_colour(light)
        can_ies = light.type == "SPOT" or (light.type == "POINT" and not float(light.shadow_soft_size) > 0)
        factor, node_warnings, profile = light_node_factor(light, name, can_ies)   # the node tree's Emission
        warnings.extend(node_warnings)
        colour = colour * factor
        power = light_power(light)
        if not (power > 0) or not np.all(np.isfinite(colour)) or not (colour.max() > 0):
            what = f"power {power:g} W" if not power > 0 else f"colour {tuple(round(c, 4) for c in colour)}"
            warnings.append(f"Light {name}: skipped, {what} (only positive light is supported)")
            continue
        if not math.isfinite(power * float(colour.max())):
            # (an infinite Power, e.g. from a driver: else the core names only 'omni_intensity (0, 0)')
            warnings.append(f"Light {name}: skipped, power {power:g} W is infinite (only finite light is "
                            "supported)")
            continue
        if np.any(colour < 0):
            warnings.append(f"Light {name}: negative colour channels clamped to 0")
            colour = np.maximum(colour, 0.0)
        if light.type == "AREA" and getattr(getattr(light, "cycles", None), "is_portal", False):
            # a Cycles portal only guides world sampling; it emits nothing
            warnings.append(f"Light {name}: a portal, skipped (portals emit no light)")
            continue
        key = light_key(ob)
        normalize = bool(getattr(light, "normalize", True))
        position = matrix[:3, 3].copy()
        kind = light.type
        if kind in ("POINT", "SPOT"):
            intensity = colour * power / (4.0 * math.pi)
            radius = float(light.shadow_soft_size)
            if not normalize:
                intensity = intensity * 4.0 * (math.pi * radius * radius if radius > 0 else 1.0)
            cone = None
            if kind == "SPOT":
                axis = _unit(-matrix[:3, 2])
                if axis is None:
                    warnings.append(f"Light {name}: degenerate transform, skipped")
                    continue
                cos_half = math.cos(0.5 * float(light.spot_size))
                cos_half = min(cos_half, 1.0 - 1e-6)
                blend = min(max(float(light.spot_blend), 0.0), 1.0)
                if getattr(light, "use_square", False):
                    warnings.append(f"Light {name}: square spot approximated by a round cone")
                cone = (axis, cos_half, blend)
            if radius > 0 and (kind == "POINT" or profile is None):
                # a sphere light (Cycles): oriented lights over its surface; its
                # Soft Falloff and a spot's cone shade them (lightcuts_core.sphere_lights)
                radiance = intensity / (math.pi * radius * radius)       # far field I = L pi r^2
                areas.append(dict(name=name, center=position, radius=radius, shape="SPHERE", key=key,
                                  radiance=radiance, sphere=len(shapes),
                                  weight=float(LUMINANCE64 @ radiance) * math.pi * 4 * math.pi * radius ** 2))
                shapes.append(_sphere_shape(ob, light, position, radius, radiance, cone))
                continue
            if kind == "SPOT" and radius > 0:
                warnings.append(f"Light {name}: radius {radius:g} m with an IES Texture: the soft shadows "
                                "of its sphere are not modelled; rendered as a point with the profile")
                w = _shape_link_warning(ob, name, _seen_by(ob, light))
                if w:
                    warnings.append(w)
            if kind == "SPOT":
                omni.append((position, intensity, axis, cos_half, blend, key))
                if radius > 0:   # its disk / sphere is still seen as Cycles shows it
                    shapes.append(_sphere_shape(ob, light, position, radius, intensity / (math.pi * radius ** 2),
                                                (axis, cos_half, blend)))
            else:
                omni.append((position, intensity, np.array([0.0, 0.0, -1.0]), -2.0, 0.0, key))
            if profile is not None:
                # I = the uniform intensity x the profile's bound; shading applies Fac / bound
                omni[-1] = (omni[-1][0], omni[-1][1] * profile.max_value()) + omni[-1][2:]
                rot = matrix[:3, :3] / np.maximum(np.linalg.norm(matrix[:3, :3], axis=0), 1e-30)
                ies_lights.append((len(omni) - 1, rot, profile))
        elif kind == "AREA":
            shape = light.shape
            if shape not in AREA_SHAPES:
                warnings.append(f"Light {name}: unknown area shape {shape!r}, skipped")
                continue
            u_axis, v_axis, size_u, size_v = area_light_size(light, matrix)
            normal = _unit(-matrix[:3, 2])
            if normal is None or not (size_u > 0 and size_v > 0):
                warnings.append(f"Light {name}: zero size or degenerate transform, skipped")
                continue
            area = conversions.area_of_shape(shape, size_u, size_v)
            radiance = colour * power / math.pi
            if normalize:
                radiance = radiance / area
            spread = float(getattr(light, "spread", math.pi))
            if spread < math.pi - 1e-4:
                warnings.append(f"Light {name}: spread {math.degrees(spread):.1f} deg is not supported, "
                                "rendered with the full 180 deg cosine lobe")
            areas.append(dict(name=name, center=position, normal=normal, u_axis=u_axis, v_axis=v_axis,
                              seen_by=_seen_by(ob, light), key=key,
                              size_u=size_u, size_v=size_v, shape=shape, radiance=radiance,
                              weight=float(LUMINANCE64 @ radiance) * math.pi * area))
        elif kind == "SUN":
            direction = _unit(matrix[:3, 2])
            if direction is None:
                warnings.append(f"Light {name}: degenerate transform, skipped")
                continue
            angle = min(max(float(light.angle), 0.0), math.pi)
            half = 0.5 * angle
            irradiance = colour * power
            if not normalize and angle > 0:
                irradiance = irradiance * math.pi * math.sin(half) ** 2
            if angle > 0 and getattr(getattr(light, "cycles", None), "use_multiple_importance_sampling", True):
                # its disk, seen by escaping rays (Scene.sun_*): L = E / (pi sin^2(half))
                sun_disks.append(dict(sun=len(suns), direction=direction, cos_half=math.cos(half),
                                      radiance=irradiance / (math.pi * math.sin(half) ** 2),
                                      visibility=_seen_by(ob, light)))
            if angle > 0:
                irradiance = irradiance / (0.5 * (1.0 + math.cos(half)))   # 1/mean(cos) over the cap
            suns.append(dict(name=name, direction=direction, angle=angle, irradiance=irradiance, key=key))
        else:
            warnings.append(f"Light {name}: unsupported light type {kind!r}, skipped")

    # -- budget ---------------------------------------------------------------
    budget = max(int(light_budget), 0)
    soft_suns = [s for s in suns if s["angle"] > 0]
    n_sampled = len(areas) + len(soft_suns)
    counts_area = np.zeros(len(areas), np.int64)
    count_sun = 0
    if n_sampled:
        minimum = MIN_SAMPLES
        if budget < minimum * n_sampled:
            warnings.append(f"Light budget {budget} is below {minimum} samples for each of the "
                            f"{n_sampled} area/sun lights: using {minimum * n_sampled}")
        # each soft sun counts as one light of average weight
        per_light = max(budget // n_sampled, minimum)
        count_sun = per_light if soft_suns else 0
        area_total = max(budget - count_sun * len(soft_suns), minimum * len(areas))
        counts_area = _allocate(np.array([a["weight"] for a in areas]), area_total, minimum)

    # -- conversion -------------------------------------------------------------
    arrays = empty_light_arrays()
    keys = {}   # LightKey -> index in arrays["light_keys"]

    def key_index(items):
        return np.array([keys.setdefault(item["key"] if isinstance(item, dict) else item[5], len(keys))
                         for item in items], np.int32)

    arrays["keys_omni"] = key_index(omni)
    arrays["keys_oriented"] = np.zeros(0, np.int32)
    arrays["keys_directional"] = np.zeros(0, np.int32)
    if omni:
        arrays["omni_position"] = np.array([o[0] for o in omni], np.float32)
        arrays["omni_intensity"] = np.array([o[1] for o in omni], np.float32)
        arrays["omni_spot_axis"] = np.array([o[2] for o in omni], np.float32)
        arrays["omni_spot_cos_half"] = np.array([o[3] for o in omni], np.float32)
        arrays["omni_spot_blend"] = np.array([o[4] for o in omni], np.float32)
    if ies_lights:
        from lightcuts_core.ies import IESLights
        profiles, seen = [], {}
        index = np.full(len(omni), -1, np.int32)
        rotations = np.tile(np.eye(3), (len(omni), 1, 1))
        for i, rot, prof in ies_lights:
            # lights sharing a profile (the same table) share one entry
            content = (prof.h_angles.tobytes(), prof.v_angles.tobytes(), prof.intensity.tobytes())
            if content not in seen:
                seen[content] = len(profiles)
                profiles.append(prof)
            index[i] = seen[content]
            rotations[i] = rot
        arrays["ies_omni"] = IESLights(index, rotations.astype(np.float32), tuple(profiles))
    if areas:
        parts = [conversions.sphere_light_to_oriented(a["center"], a["radius"], a["radiance"], int(n),
                                                      _seed_for(seed, i))
                 if a["shape"] == "SPHERE" else conversions.area_light_to_oriented(
            a["center"], a["normal"], a["u_axis"], a["size_u"], a["size_v"], a["shape"],
            a["radiance"], int(n), _seed_for(seed, i)) for i, (a, n) in enumerate(zip(areas, counts_area))]
        arrays["keys_oriented"] = np.repeat(key_index(areas), [p[0].shape[0] for p in parts]).astype(np.int32)
        first = np.concatenate([[0], np.cumsum([p[0].shape[0] for p in parts])])
        for i, a in enumerate(areas):
            if a["shape"] == "SPHERE":   # the sphere's own oriented lights (Scene.sphere_first/count)
                shapes[a["sphere"]].update(first=int(first[i]), count=int(parts[i][0].shape[0]))
        for key, k in (("oriented_position", 0), ("oriented_normal", 1), ("oriented_intensity", 2)):
            arrays[key] = np.ascontiguousarray(np.concatenate([p[k] for p in parts]), np.float32)
    flat = [a for a in areas if a["shape"] != "SPHERE"]   # (sphere lights: not drawn)
    if flat:
        # the lights' shapes, seen by specular rays (Scene.area_*)
        arrays["area_center"] = np.float32([a["center"] for a in flat])
        arrays["area_u"] = np.float32([a["u_axis"] * 0.5 * a["size_u"] for a in flat])
        arrays["area_v"] = np.float32([a["v_axis"] * 0.5 * a["size_v"] for a in flat])
        arrays["area_normal"] = np.float32([a["normal"] for a in flat])
        arrays["area_radiance"] = np.float32([a["radiance"] for a in flat])
        arrays["area_disk"] = np.int32([a["shape"] in ("DISK", "ELLIPSE") for a in flat])
        arrays["area_visibility"] = np.int32([a["seen_by"] for a in flat])
        # one oriented light of each (its light set: light linking of the shape)
        arrays["area_light"] = np.int32([first[i] for i, a in enumerate(areas) if a["shape"] != "SPHERE"])
    if shapes:
        # point and spot lights' spheres / disks, seen by rays (Scene.sphere_*)
        for field in shapes[0]:
            arrays["sphere_" + field] = np.asarray([sh[field] for sh in shapes],
                                                   np.int32 if field in ("disk", "visibility", "first", "count") else np.float32)
    if sun_disks:
        for field in [f for f in sun_disks[0] if f != "sun"]:
            arrays["sun_" + field] = np.asarray([d[field] for d in sun_disks],
                                                np.int32 if field == "visibility" else np.float32)
    if suns:
        parts = []
        solid_angles = []
        for i, s in enumerate(suns):
            n = count_sun if s["angle"] > 0 else 1
            parts.append(conversions.sun_to_directional(s["direction"], s["angle"], s["irradiance"],
                                                        n, _seed_for(seed, 1_000_000 + i)))
            # each sample stands for its share of the sun's disk (the lobes
            # it lights are widened by it: lightcuts_core.shading.widened_exponent)
            solid_angles.append(np.full(parts[-1][0].shape[0],
                                        conversions.sun_sample_solid_angle(s["angle"], n), np.float32))
        arrays["directional_solid_angle"] = np.concatenate(solid_angles).astype(np.float32)
        arrays["keys_directional"] = np.repeat(key_index(suns), [p[0].shape[0] for p in parts]).astype(np.int32)
        arrays["directional_direction"] = np.ascontiguousarray(np.concatenate([p[0] for p in parts]), np.float32)
        arrays["directional_irradiance"] = np.ascontiguousarray(np.concatenate([p[1] for p in parts]), np.float32)
        if sun_disks:   # each disk's first directional light (its light set: light linking of the disk)
            first = np.concatenate([[0], np.cumsum([p[0].shape[0] for p in parts])])
            arrays["sun_light"] = np.int32([first[d["sun"]] for d in sun_disks])
    arrays["light_keys"] = list(keys)
    return arrays, collapse_instance_warnings(warnings)
