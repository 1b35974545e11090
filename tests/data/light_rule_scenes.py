"""The matched scenes of the light-rule tests (tests/addon/test_light_rules_cycles.py):
the point-light scene of tests/addon/matched_scenes.py (a floor, BoxA,
BoxB; PointWarm, PointExposure, PointTemperature) with

- ``visibility``: BoxB's Ray Visibility > Shadow off (it casts no shadow),
  PointWarm's Cast Shadow off (no shadow rays: BoxA's shadow from it is
  gone; the light object's Ray Visibility > Shadow, also off, changes
  nothing in Cycles), BoxA's Ray Visibility > Camera off (the camera sees
  the floor through it; its shadows stay);
- ``linking``: PointWarm lights only the Floor and BoxB (light linking:
  a receiver collection including them), PointExposure's shadows are
  blocked by BoxA only (shadow linking: a blocker collection including
  BoxA; BoxB casts none of its shadows);
- ``lobes``: the Floor a Principled BSDF (base 0.8 grey, roughness 0.35),
  every light's Ray Visibility > Glossy off (the floor shows no highlight)
  and PointExposure's Diffuse off (it lights nothing: every surface is
  diffuse but the floor's lobe it does not light);
- ``lobes_glossy``: the same Principled floor, every light's Ray
  Visibility > Diffuse off (only the floor's glossy lobe is lit);
- ``holdout``: BoxA a holdout (transparent and black where seen; it
  still casts its shadows), BoxB in a collection set to Holdout in the view
  layer;
- ``groups``: the view layer's light groups "warm" (PointWarm) and "cool"
  (PointExposure, PointTemperature), their Combined_<group> passes on.

``build(name)`` resets bpy.
"""

from __future__ import annotations

import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "addon"))

import matched_scenes  # noqa: E402

NAMES = ("visibility", "linking", "lobes", "lobes_glossy", "holdout", "groups")
GROUPS = {"warm": ("PointWarm",), "cool": ("PointExposure", "PointTemperature")}


def _collection(scene, name, objects):
    coll = bpy.data.collections.new(name)
    for ob in objects:
        coll.objects.link(ob)
    return coll


def build(name: str):
    if name not in NAMES:
        raise ValueError(f"name: expected one of {NAMES}, got {name!r}")
    scene = matched_scenes.build_scene("point")
    obs = bpy.data.objects
    if name == "visibility":
        obs["BoxB"].visible_shadow = False
        obs["PointWarm"].data.use_shadow = False
        obs["PointWarm"].visible_shadow = False     # (ignored by Cycles 5.0.1)
        obs["BoxA"].visible_camera = False
    elif name == "linking":
        obs["PointWarm"].light_linking.receiver_collection = _collection(scene, "WarmReceivers",
                                                                         [obs["Floor"], obs["BoxB"]])
        obs["PointExposure"].light_linking.blocker_collection = _collection(scene, "ExposureBlockers",
                                                                            [obs["BoxA"]])
    elif name == "holdout":
        obs["BoxA"].is_holdout = True
        coll = bpy.data.collections.new("Masked")
        scene.collection.children.link(coll)
        coll.objects.link(obs["BoxB"])
        bpy.context.view_layer.layer_collection.children["Masked"].holdout = True
    elif name in ("lobes", "lobes_glossy"):
        nt = bpy.data.materials["Floor"].node_tree
        out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
        bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        bsdf.inputs["Roughness"].default_value = 0.35
        nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
        for light in ("PointWarm", "PointExposure", "PointTemperature"):
            if name == "lobes":
                obs[light].visible_glossy = False
            else:
                obs[light].visible_diffuse = False
        if name == "lobes":
            obs["PointExposure"].visible_diffuse = False
    else:
        layer = bpy.context.view_layer
        for group, lights in GROUPS.items():
            layer.lightgroups.add(name=group)
            for light in lights:
                obs[light].lightgroup = group
    bpy.context.view_layer.update()
    return scene
