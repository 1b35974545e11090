"""Render Properties > Light Paths > Caustics: which settings the engine
honours and the warnings for those it cannot.

Cycles 5.0.1 (kernel/svm/closure.h, kernel/osl/closures_setup.h): with
Reflective Caustics off, a glossy closure (GGX reflection, the Principled
BSDF's specular, metallic and coat layers, glass's reflection) is not set
up at a surface reached by a ray scattered from a diffuse closure
(path_flag & PATH_RAY_DIFFUSE); with Refractive Caustics off, likewise a
refraction (glass, Principled transmission). Caustics are therefore light
that went, from the camera, through a diffuse bounce and then a glossy or
a transmission one: light reflected or refracted onto diffuse surfaces.

The engine's paths: camera rays continue through mirrors, glass, alpha and
glossy bounces only (lightcuts_core/specular.py), and the diffuse bounces
are the VPLs' (Indirect Light on; lightcuts_core/instant_radiosity.py),
whose particles leave every surface diffusely and deposit its diffuse
reflection only; shadow rays stop at glass (lightcuts_core/shadow.py). No
path of the engine has a glossy or transmission scattering after a diffuse
one: it renders as Cycles does with both Caustics settings off. So:

- Indirect Light off: no diffuse bounce, nothing a caustic setting changes
  (no warning);
- Indirect Light on: Reflective Caustics on (Cycles' default) changes
  Cycles' image where a material has a glossy lobe that reflects a fair
  share of the light (its rho_s, the lobe's Fresnel bound, at least
  CAUSTIC_MIN_REFLECTANCE in some channel: metals, Glossy BSDFs, glass's
  reflection; not the Principled BSDF's dielectric layer, F0 = 4% at its
  defaults, whose caustic is a few percent of the light it receives: every
  default material would be named), Refractive Caustics on where one
  transmits (light through glass): one warning each, naming the setting and
  the materials; off: as rendered (no warning).

Filter Glossy (blur_glossy) is honoured (engine.make_settings passes it to
lightcuts_core.specular.PathLimits): the glossy lobes a glossy-bounce ray
reaches are blurred as Cycles blurs them, mirrors and glass included
(glass turns rough, lightcuts_core/surface._blurred_glass); no warning.
"""

from __future__ import annotations

import numpy as np

# materials named in a warning (then "and N more")
SHOWN = 3
# the least glossy reflectance (rho_s, some channel) of a material named for
# Reflective Caustics (module docstring)
CAUSTIC_MIN_REFLECTANCE = 0.1


def _named(names: list) -> str:
    shown = ", ".join(f"'{n}'" for n in names[:SHOWN])
    return shown + (f" and {len(names) - SHOWN} more" if len(names) > SHOWN else "")


def transparent_bounce_warnings(scene, indirect: bool) -> list[str]:
    """The warning of Light Paths > Transparent 0 with Indirect Light on, or none.

    Cycles 5.0 (kernel/integrator/shade_light.h) counts every light a
    path's ray hits as a transparent bounce (a workaround kept against
    rays stuck on a light) and ends the path past Light Paths >
    Transparent: at 0 the shape of every light a bounce ray can hit (area
    lights, point and spot lights of a radius > 0, their Ray Visibility >
    Diffuse on) absorbs the diffuse bounces that reach it, so no light
    comes through it from the surfaces behind (a fixture's housing lit by
    the floor). Shadow rays pass lights. The engine's VPLs and their
    particles pass every light (lightcuts_core/instant_radiosity.py), as
    Cycles at 1 or more (the limit counts all the lights of one path
    together with its transparent surfaces; a path crossing more lights
    than that is not modelled either). Measured on the conference room
    (tools/bench/gi.py --transparent 0 / 8, docs/PERFORMANCE.md): at 0
    Cycles' second diffuse bounce is 16% darker."""
    if not indirect:
        return []
    cycles = getattr(scene, "cycles", None)
    if cycles is None or int(getattr(cycles, "transparent_max_bounces", 8)) > 0:
        return []
    shaped = []
    for ob in scene.objects:
        if ob.type != "LIGHT" or ob.hide_render or not getattr(ob, "visible_diffuse", True):
            continue
        light = ob.data
        if light.type == "AREA" or (light.type in {"POINT", "SPOT"} and float(light.shadow_soft_size) > 0):
            shaped.append(ob.name)
    if not shaped:
        return []
    return [f"Light Paths > Transparent 0 is not honoured for lights: Cycles then stops the diffuse bounces "
            f"that hit a light's shape ({_named(sorted(shaped))}), the indirect light passes through them "
            f"as in Cycles with 1 or more"]


def caustics_warnings(scene, lc_scene, indirect: bool) -> list[str]:
    """Warnings for Light Paths > Caustics of the Blender ``scene``
    (scene.cycles; Cycles' defaults without it) given the exported
    ``lc_scene`` (its materials' arrays, the triangles' materials) and
    whether Indirect Light is on (module docstring)."""
    if not indirect:
        return []
    cycles = getattr(scene, "cycles", None)
    used = np.unique(np.asarray(lc_scene.tri_material))
    names = list(lc_scene.mat_names)
    warnings = []
    spec = np.asarray(lc_scene.mat_specular, np.float32).reshape(-1, 3)
    trans = np.zeros_like(spec) if lc_scene.mat_transmission is None else np.asarray(
        lc_scene.mat_transmission, np.float32).reshape(-1, 3)
    refl = np.zeros_like(spec) if lc_scene.mat_transmission_reflection is None else np.asarray(
        lc_scene.mat_transmission_reflection, np.float32).reshape(-1, 3)
    if getattr(lc_scene, "mat_transmission_reflection_constant", None) is not None:
        refl = refl + np.asarray(lc_scene.mat_transmission_reflection_constant, np.float32).reshape(-1, 3)
    glossy = [names[m] for m in used if max(spec[m].max(), refl[m].max()) >= CAUSTIC_MIN_REFLECTANCE]
    refracting = [names[m] for m in used if trans[m].max() > 0]
    if bool(getattr(cycles, "caustics_reflective", True)) and glossy:
        warnings.append("Reflective Caustics (Light Paths > Caustics) is not supported: the indirect light "
                        "(virtual point lights) leaves surfaces diffusely, so the light that glossy materials ("
                        f"{_named(glossy)}) reflect onto diffuse surfaces is missing, as in Cycles with it off")
    if bool(getattr(cycles, "caustics_refractive", True)) and refracting:
        warnings.append("Refractive Caustics (Light Paths > Caustics) is not supported: no light reaches "
                        f"diffuse surfaces through transmitting materials ({_named(refracting)}), as in "
                        "Cycles with it off")
    return warnings
