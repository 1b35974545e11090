"""Blender settings that are set and that Lightcuts does not honour: one
warning each, naming the object, light, material, collection, view layer or
setting (nothing is dropped silently).

``unsupported_settings(depsgraph, settings) -> list[str]`` is called by
``export_scene``; its warnings appear in Blender's report and in
``lightcuts-render``'s output. Each check compares a setting with the value
for which Lightcuts and Cycles render the same image; only settings that
change a Cycles render are named:

- render, with motion blur on (it is rendered: motion.py, which names an
  object whose Deformation Blur off it cannot honour): the Rolling Shutter.
- view layer: Blender passes switched on that the engine
  does not produce (the passes it writes are listed in ``passes.py``).
  (Collections set to Indirect Only are honoured: linking.py.)
- objects: Shadow Catcher under motion blur (the catcher is rendered as a
  normal object) or with indirect light on (its unshadowed light holds the
  VPLs of the whole scene; lightcuts_core.shadow_catcher), (Holdout, Shadow
  Catcher, of objects and collections, light and
  shadow linking and light groups of lights and emissive objects are
  honoured: linking.py; with indirect light on, a light's shadow linking
  applies to its direct light only, its VPLs follow its light linking),
  Ray Visibility (Volume Scatter
  off; Diffuse off with indirect light on, as diffuse rays exist only then;
  Camera, Shadow, Glossy and Transmission are honoured), hair particle systems; lights: Ray
  Visibility Volume Scatter off (Camera, Diffuse, Glossy and Transmission
  are honoured: the shapes of area lights and of point and spot lights of
  radius > 0 are drawn for the rays that see them, Diffuse and Glossy off
  for direct light and its VPLs; Cast Shadow is honoured, and Ray Visibility > Shadow of
  a light changes nothing in Cycles either).
- materials: a Volume or Displacement input connected on the Material
  Output; the world: a Volume input connected.

Object types that are not exported at all (volumes, point clouds, the new
hair curves) are named by the mesh export; a panoramic type this build does not
know by the camera export; light-specific limits (spread, square spots, shadows off) by the
light export.
"""

from __future__ import annotations

# Blender passes (view_layer attribute -> pass name) that Lightcuts does not
# produce (those it produces are in passes.py: Depth, Mist, Position, Normal,
# Object Index, Material Index, UV, Denoising Data but its Denoising Depth,
# Cryptomatte Object and Material).
UNSUPPORTED_PASSES = (
    ("use_pass_vector", "Vector"),
    ("use_pass_diffuse_direct", "Diffuse Direct"),
    ("use_pass_diffuse_indirect", "Diffuse Indirect"),
    ("use_pass_diffuse_color", "Diffuse Color"),
    ("use_pass_glossy_direct", "Glossy Direct"),
    ("use_pass_glossy_indirect", "Glossy Indirect"),
    ("use_pass_glossy_color", "Glossy Color"),
    ("use_pass_transmission_direct", "Transmission Direct"),
    ("use_pass_transmission_indirect", "Transmission Indirect"),
    ("use_pass_transmission_color", "Transmission Color"),
    ("use_pass_subsurface_direct", "Subsurface Direct"),
    ("use_pass_subsurface_indirect", "Subsurface Indirect"),
    ("use_pass_subsurface_color", "Subsurface Color"),
    ("use_pass_emit", "Emission"),
    ("use_pass_environment", "Environment"),
    ("use_pass_ambient_occlusion", "Ambient Occlusion"),
    ("use_pass_shadow", "Shadow"),
    ("use_pass_cryptomatte_asset", "Cryptomatte Asset"),
)
# view_layer.cycles attribute -> pass name
UNSUPPORTED_CYCLES_PASSES = (
    ("use_pass_volume_direct", "Volume Direct"),
    ("use_pass_volume_indirect", "Volume Indirect"),
)

# Object Ray Visibility flags whose "off" Lightcuts does not honour, with what
# happens instead. Diffuse only matters with indirect light (see below).
# (Glossy and Transmission off are honoured: lightcuts_core.lightsets)
_GEOMETRY_VISIBILITY = (
    ("visible_volume_scatter", "Volume Scatter", "it is rendered as usual"),
)
_LIGHT_VISIBILITY = (
    ("visible_volume_scatter", "Volume Scatter", "it is rendered as usual"),
)


def _linked(node_tree, socket_name: str) -> bool:
    """True when the active output node's input ``socket_name`` is linked."""
    if node_tree is None:
        return False
    output = None
    for target in ('CYCLES', 'ALL'):
        try:
            output = node_tree.get_output_node(target)
        except (AttributeError, TypeError):
            output = None
        if output is not None:
            break
    if output is None:
        return False
    socket = output.inputs.get(socket_name)
    return bool(socket is not None and socket.is_linked)


def _motion_blur_on(scene, view_layer) -> bool:
    return bool(scene.render.use_motion_blur) and bool(getattr(view_layer, "use_motion_blur", True))


def _render_settings(scene, view_layer, warnings):
    # (motion blur is rendered, export/motion.py, which names a moving light)
    cycles = getattr(scene, "cycles", None)
    if _motion_blur_on(scene, view_layer) and getattr(cycles, "rolling_shutter_type", "NONE") != "NONE":
        warnings.append("Rolling Shutter (Render Properties > Motion Blur) is not supported; every row "
                        "sees the same shutter times")


def _view_layer_settings(view_layer, produced: set, warnings, indirect=False):
    name = view_layer.name
    # (light groups with indirect light are honoured: each VPL is in its
    # light's group, lightcuts_core.lightsets.vpl_groups)
    for prop, label in UNSUPPORTED_PASSES:
        if getattr(view_layer, prop, False) and label not in produced:
            warnings.append(f"View layer '{name}': the {label} pass is not produced by Lightcuts")
    if (view_layer.use_pass_cryptomatte_object or view_layer.use_pass_cryptomatte_material) and \
            view_layer.pass_cryptomatte_depth != 6:
        warnings.append(f"View layer '{name}': Cryptomatte Levels {view_layer.pass_cryptomatte_depth} is not "
                        "supported; writing 6 levels")
    cycles = getattr(view_layer, "cycles", None)
    for prop, label in UNSUPPORTED_CYCLES_PASSES:
        if cycles is not None and getattr(cycles, prop, False) and label not in produced:
            warnings.append(f"View layer '{name}': the {label} pass is not produced by Lightcuts")

    # (collections set to Indirect Only are honoured: export/linking.py, the
    # camera does not see their objects, as Cycles)


def _object_settings(ob, indirect: bool, warnings, motion: bool = False):
    ob = getattr(ob, "original", None) or ob  # (the evaluated copy drops e.g. lightgroup)
    name = ob.name
    is_light = ob.type == 'LIGHT'
    what = "Light" if is_light else "Object"
    # (a light's Holdout / Shadow Catcher flags mean nothing; new light
    # objects have is_shadow_catcher set)
    if not is_light and getattr(ob, "is_shadow_catcher", False) and not getattr(ob, "is_holdout", False):
        if motion:
            warnings.append(f"{what} '{name}': Shadow Catcher is not supported with motion blur; rendered "
                            "as a normal object")
        elif indirect:
            warnings.append(f"{what} '{name}': Shadow Catcher with Indirect Light: the indirect light "
                            "(virtual point lights) in its shadows' ratio is that of the whole scene, not "
                            "of the catchers alone as in Cycles")
    linking = getattr(ob, "light_linking", None)
    # (with indirect light, a light's receivers (light linking) and its Ray
    # Visibility > Diffuse / Glossy are honoured by its VPLs too:
    # lightcuts_core.lightsets.particle_rules; its blockers are not)
    if linking is not None and is_light and indirect and linking.blocker_collection is not None:
        warnings.append(f"Light '{name}': its shadow linking applies to its direct light; the particles of "
                        "its indirect light (virtual point lights) are blocked by every object")
    if is_light and indirect and not getattr(getattr(ob, "data", None), "use_shadow", True):
        warnings.append(f"Light '{name}': Cast Shadow off applies to its direct light; its indirect light "
                        "(virtual point lights) leaves only the surfaces its particles reach first")
    # (light and shadow linking and light groups of lights and of emissive
    # objects are honoured: linking.py; but an emitter seen is not in its group)
    group = getattr(ob, "lightgroup", "")
    if group and not is_light:
        warnings.append(f"Object '{name}': light group '{group}': the light it emits is in the group's pass, "
                        "its emitting surface seen by the camera is not (it is in the Emission pass)")
    if is_light:
        # (area lights' shapes and point and spot lights' spheres / disks are
        # drawn for the rays their Ray Visibility names: lightcuts_core.specular,
        # light_shapes; Transmission off hides them from refractions and keeps
        # the light off rough glasses' transmission lobes: linking.py,
        # lightsets.SET_NO_TRANSMISSION)
        flags = _LIGHT_VISIBILITY
    else:
        flags = _GEOMETRY_VISIBILITY
        if indirect:
            flags = flags + (("visible_diffuse", "Diffuse", "indirect light still bounces off it"),)
    for prop, label, instead in flags:
        if not getattr(ob, prop, True):
            warnings.append(f"{what} '{name}': Ray Visibility > {label} off is not supported; {instead}")
    for psys in getattr(ob, "particle_systems", ()):
        part = psys.settings
        if part.type == 'HAIR' and part.render_type == 'PATH':
            warnings.append(f"Object '{name}': hair particle system '{psys.name}' is not rendered "
                            "(hair is not supported)")


def _material_settings(material, warnings):
    tree = getattr(material, "node_tree", None)
    if _linked(tree, "Volume"):
        warnings.append(f"Material '{material.name}': the Volume shader is not supported (ignored)")
    if _linked(tree, "Displacement"):
        warnings.append(f"Material '{material.name}': Displacement is not supported (ignored)")


def _world_settings(world, warnings):
    if world is None:
        return
    if _linked(getattr(world, "node_tree", None), "Volume"):
        warnings.append(f"World '{world.name}': the Volume shader is not supported (ignored)")


def unsupported_settings(depsgraph, settings=None, produced_passes=()) -> list[str]:
    """Warnings for the settings of the evaluated ``depsgraph`` that are set
    and not honoured. ``settings`` is ``scene.lightcuts`` (indirect light
    on or off); ``produced_passes`` the Blender pass labels (as in
    UNSUPPORTED_PASSES) the engine writes."""
    warnings: list[str] = []
    scene = depsgraph.scene
    if settings is None:
        settings = getattr(scene, "lightcuts", None)
    indirect = bool(getattr(settings, "use_indirect", False))
    _render_settings(scene, depsgraph.view_layer, warnings)
    _view_layer_settings(depsgraph.view_layer, set(produced_passes), warnings, indirect)
    materials = {}
    for ob in depsgraph.objects:
        _object_settings(ob, indirect, warnings, _motion_blur_on(scene, depsgraph.view_layer))
        for slot in getattr(ob, "material_slots", ()):
            if slot.material is not None:
                original = getattr(slot.material, "original", None) or slot.material
                materials.setdefault(original.name, slot.material)
    for name in sorted(materials):
        _material_settings(materials[name], warnings)
    _world_settings(scene.world, warnings)
    return warnings
