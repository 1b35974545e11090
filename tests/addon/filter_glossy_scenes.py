"""The matched scene of Filter Glossy (Light Paths > Caustics > Filter
Glossy, scene.cycles.blur_glossy), built in code with bpy and rendered by
Cycles once per value (tests/data/make_filter_glossy_refs.py) and by the
Lightcuts engine (tests/addon/test_filter_glossy_cycles.py).

The matched scenes' floor and boxes (tests/addon/matched_scenes.py), the
floor a Glossy BSDF of roughness FLOOR_ROUGHNESS (GGX) reflecting a sharp
metal plate (Glossy BSDF, roughness 0.05: a mirror to the engine) standing
behind the boxes, lit by area lights (a lamp in front of the plate, a key
over the boxes, a fill on a diffuse wall behind the camera, which is what
the plate shows; out of the camera's view; a black world). The floor's light is mostly its
glossy bounce: its rays see the plate, which Cycles blurs there by Filter
Glossy (a GGX lobe lit by the lamps) and leaves sharp without it (showing
the area light's shape and the lit boxes). Cycles as the specular matched
scenes (specular_scenes.cycles_settings_specular: direct light plus
specular bounces, no diffuse bounces), Filter Glossy as given, 80 x 60.

The glass variant (``plate="glass"``): the plate a smooth 3 cm Glass BSDF
pane (IOR 1.5) before a lit checker wall (a Checker Texture) 1 m behind it:
the floor's glossy rays see the wall through the pane, which Filter Glossy
turns into rough glass there (blurred, the lamp a highlight on it).
"""

from __future__ import annotations

import bpy

import matched_scenes as ms
import specular_scenes as ss

FLOOR_ROUGHNESS = 0.3
PLATE_ROUGHNESS = 0.05
BLUR_VALUES = (1.0, 0.0)   # Cycles' default, off


PLATES = ("metal", "glass")


def build_scene(blur_glossy: float, floor_roughness: float = FLOOR_ROUGHNESS, plate: str = "metal"):
    """A fresh bpy state holding the scene, scene.cycles.blur_glossy set;
    plate: "metal" or "glass" (the module docstring)."""
    if plate not in PLATES:
        raise ValueError(f"plate: expected one of {PLATES}, got {plate!r}")
    scene = ms._base_scene()
    scene.render.resolution_x, scene.render.resolution_y = ss.WIDTH, ss.HEIGHT
    floor = ss._material("GlossyFloor", "ShaderNodeBsdfGlossy", Color=(0.8, 0.8, 0.8), Roughness=floor_roughness)
    bpy.data.objects["Floor"].data.materials[0] = floor
    if plate == "metal":
        metal = ss._material("Plate", "ShaderNodeBsdfGlossy", Color=(0.9, 0.85, 0.8), Roughness=PLATE_ROUGHNESS)
        ss._quad(scene, "Plate", [(-2.6, 1.4, 0.0), (2.6, 1.4, 0.0), (2.6, 1.4, 4.5), (-2.6, 1.4, 4.5)], metal)
    else:
        glass = ss._material("PlateGlass", "ShaderNodeBsdfGlass", Color=(1.0, 1.0, 1.0), Roughness=0.0, IOR=1.5)
        ss._box(scene, "Plate", glass, (-2.6, 1.4, 0.0), (2.6, 1.43, 4.5))
        checker = ss._checker_material("Behind", (0.8, 0.7, 0.5), (0.1, 0.12, 0.2), 6.0)
        ss._quad(scene, "Behind", [(-6, 2.4, 0), (6, 2.4, 0), (6, 2.4, 6), (-6, 2.4, 6)], checker)
        ms._light(scene, "Back", "AREA", (0.0, 1.9, 4.0), 300.0, target=(0.0, 2.4, 1.5), shape="SQUARE", size=1.5)
    ms._light(scene, "Lamp", "AREA", (0.6, -1.2, 2.2), 400.0, target=(0.0, 1.4, 0.9), shape="SQUARE", size=1.5)
    # a lit wall behind the camera: what the plate shows (and the floor, in the plate)
    wall = ms._diffuse_material("Wall", (0.7, 0.65, 0.55))
    ss._quad(scene, "Wall", [(6, -5.6, 0), (-6, -5.6, 0), (-6, -5.6, 16), (6, -5.6, 16)], wall)
    # (area lights only: a point light in the near-mirror plate is a highlight
    # the engine's mirrors do not show, lightcuts_core/surface.MIRROR_ROUGHNESS)
    ms._light(scene, "Fill", "AREA", (0.0, -4.0, 7.0), 800.0, target=(0.0, -5.6, 8.0), colour=(0.9, 0.95, 1.0),
              shape="SQUARE", size=2.0)
    ms._light(scene, "Key", "AREA", (-1.5, -2.0, 3.0), 200.0, target=(-0.6, 0.3, 0.0), colour=(1.0, 0.95, 0.9),
              shape="SQUARE", size=1.0)
    bpy.context.view_layer.update()
    ss.set_bounces(scene)
    scene.cycles.blur_glossy = float(blur_glossy)
    return scene


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2):
    """specular_scenes.cycles_settings_specular with the scene's Filter Glossy
    kept (it sets none)."""
    blur = scene.cycles.blur_glossy
    ss.cycles_settings_specular(scene, samples, seed, threads)
    scene.cycles.blur_glossy = blur
    return scene
