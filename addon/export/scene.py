"""Assemble the evaluated depsgraph into a validated ``lightcuts_core.scene.Scene``."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from lightcuts_core.scene import Scene, SceneError

from . import ExportError
from .camera import export_camera, render_resolution
from .emission import export_emission
from .materials import MaterialTable
from .mesh import GEOMETRY_TYPES, UV_PASS, export_meshes
from .unsupported import unsupported_settings

LIGHT_GROUPS = {
    "omni": ("omni_position", "omni_intensity", "omni_spot_axis", "omni_spot_cos_half",
             "omni_spot_blend", "ies_omni"),
    "oriented": ("oriented_position", "oriented_normal", "oriented_intensity"),
    "directional": ("directional_direction", "directional_irradiance"),
}
_VECTOR_FIELDS = {"omni_position", "omni_intensity", "omni_spot_axis", "oriented_position",
                  "oriented_normal", "oriented_intensity", "directional_direction",
                  "directional_irradiance"}


@dataclasses.dataclass
class ExportParts:
    """What a motion step's export (motion.export_step) reuses from the
    main export: the material table (materials converted, textures read),
    the lamps' arrays (their light-set keys), the world's directional light
    count, the light-set inputs, the extra mesh attributes, the emission
    budget and seed."""

    materials: MaterialTable
    light_arrays: dict
    n_world: int
    set_inputs: object
    extra_attributes: tuple
    emission_budget: int
    seed: int


@dataclasses.dataclass
class ExportResult:
    scene: Scene
    warnings: list
    stats: dict  # triangles, instances, lights per group, time_<part> seconds
    parts: ExportParts | None = None


def _empty_field(name):
    return np.zeros((0, 3) if name in _VECTOR_FIELDS else (0,), np.float32)


def _light_arrays(arrays: dict | None, fields) -> dict:
    out = {}
    for name in fields:
        value = None if arrays is None else arrays.get(name)
        if name == "ies_omni":       # (lightcuts_core.ies.IESLights or None)
            out[name] = value
            continue
        out[name] = _empty_field(name) if value is None else np.asarray(value, np.float32)
    return out


def _zero_power_lights(depsgraph) -> list[str]:
    """Names of lights whose power (energy) is zero or negative."""
    names = []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type == 'LIGHT' and ob.data.energy <= 0:
            names.append(ob.name)
    return names


def export_scene(depsgraph, settings=None, width: int | None = None,
                 height: int | None = None, camera_object=None) -> ExportResult:
    """Export ``depsgraph`` (evaluated, render mode when called by the
    engine). ``settings`` is ``scene.lightcuts`` (light_budget, seed), default
    taken from the scene. ``camera_object``: the camera to use instead of the
    scene's (``RenderEngine.camera_override``, set for previews). Raises
    ExportError with a user-facing message; its ``warnings`` attribute holds
    the warnings gathered before it."""
    warnings: list[str] = []
    try:
        return _export_scene(depsgraph, settings, width, height, warnings, camera_object)
    except ExportError as exc:
        exc.warnings = warnings
        raise


def _export_scene(depsgraph, settings, width, height, warnings, camera_object=None) -> ExportResult:
    from . import lights as lights_module  # written beside this module
    from . import world as world_module

    scene = depsgraph.scene
    if settings is None:
        settings = scene.lightcuts
    if width is None or height is None:
        width, height = render_resolution(scene)
    stats: dict = {}

    objects = list(depsgraph.objects)
    if not objects:
        raise ExportError("Empty scene: there are no objects to render")

    t0 = time.perf_counter()
    camera_fields, cam_warnings = export_camera(scene, width, height, camera_object)
    warnings += cam_warnings
    warnings += unsupported_settings(depsgraph, settings)

    t1 = time.perf_counter()
    materials = MaterialTable()
    # the UV pass reads the active render UV map of every mesh
    uv_pass = bool(getattr(depsgraph.view_layer, "use_pass_uv", False))
    extra_attributes = (UV_PASS,) if uv_pass else ()
    meshes = export_meshes(depsgraph, materials, extra_attributes)
    warnings += meshes.warnings
    warnings += materials.warnings
    warnings += materials.textures.warnings
    t2 = time.perf_counter()
    stats.update({k: v for k, v in meshes.stats.items()})
    if meshes.tri_vertices.shape[0] == 0 and meshes.stats.get("degenerate", 0):
        # (the mesh export dropped them: the geometry is there, all of zero area)
        raise ExportError("Nothing to render: every triangle of the scene is degenerate "
                          f"({meshes.stats['degenerate']} zero-area triangles dropped)")
    if meshes.tri_vertices.shape[0] == 0:
        kinds = sorted({ob.type.lower() for ob in objects if ob.type not in GEOMETRY_TYPES})
        found = f" (found only: {', '.join(kinds)})" if kinds else ""
        raise ExportError("Nothing to render: the scene has no visible mesh, curve, text or "
                          f"metaball geometry{found}")

    budget = int(settings.light_budget)
    seed = int(settings.seed)
    light_arrays, light_warnings = lights_module.export_lights(depsgraph, budget, seed)
    warnings += list(light_warnings)
    world_color, world_arrays, world_warnings = world_module.export_world(depsgraph, budget, seed)
    warnings += list(world_warnings)
    t3 = time.perf_counter()

    zero = _zero_power_lights(depsgraph)
    for name in zero:
        if not any(f"'{name}'" in w for w in warnings):
            warnings.append(f"Light '{name}': zero or negative power; ignored")

    mat_diffuse, mat_specular, mat_exponent, mat_names = materials.arrays()
    emitters, emission_warnings = export_emission(
        meshes.tri_vertices, meshes.tri_material, materials.emission(), mat_names,
        int(getattr(settings, "emission_budget", 1024)), seed)
    warnings += emission_warnings
    t4 = time.perf_counter()

    fields = {}
    fields.update(_light_arrays(light_arrays, LIGHT_GROUPS["omni"]))
    lights_or = _light_arrays(light_arrays, LIGHT_GROUPS["oriented"])
    for name in LIGHT_GROUPS["oriented"]:
        fields[name] = np.concatenate([lights_or[name], emitters[name]]).astype(np.float32)
    # area lights' shapes, seen by specular rays (lightcuts_core.specular)
    fields.update({k: v for k, v in light_arrays.items() if k.startswith(("area_", "sphere_", "sun_"))})
    # the world's environment map, seen by escaping rays (envmap.background_radiance)
    fields.update({k: v for k, v in (world_arrays or {}).items()
                   if k.startswith(("world_env_", "world_sun_", "world_visibility"))})
    lights_dir = _light_arrays(light_arrays, LIGHT_GROUPS["directional"])
    world_dir = _light_arrays(world_arrays, LIGHT_GROUPS["directional"])
    for name in LIGHT_GROUPS["directional"]:
        fields[name] = np.concatenate([lights_dir[name], world_dir[name]]).astype(np.float32)
    # the solid angle each directional light stands for (0 where not given)
    fields["directional_solid_angle"] = np.concatenate([
        np.asarray((arr or {}).get("directional_solid_angle", np.zeros(part["directional_direction"].shape[0])),
                   np.float32) for arr, part in ((light_arrays, lights_dir), (world_arrays, world_dir))])

    # light sets (linking.py): the lights' keys (emitters: plain; the
    # world's lights: its light group) and the objects' Ray Visibility
    from . import linking
    set_inputs = linking.set_inputs(depsgraph)
    n_world = int(world_dir["directional_direction"].shape[0])
    set_fields = linking.scene_fields(set_inputs, light_arrays, emitters, n_world, meshes.object_names,
                                      meshes.tri_object)

    lc_scene = Scene(
        tri_vertices=meshes.tri_vertices,
        tri_normals=meshes.tri_normals,
        tri_material=meshes.tri_material,
        mat_diffuse=mat_diffuse,
        mat_specular=mat_specular,
        mat_exponent=mat_exponent,
        world_color=np.asarray(world_color if world_color is not None else np.zeros(3),
                               np.float32).reshape(3),
        mat_names=mat_names,
        **materials.surface_arrays(),
        mat_pass_index=np.array(materials.pass_indices, np.int32),
        tri_object=meshes.tri_object,
        object_names=meshes.object_names,
        object_pass_index=meshes.object_pass_index,
        **materials.program_fields(),
        corner_attributes=meshes.attributes,
        # every emissive surface lights the scene as emitters (emission.py) and
        # the world as directional lights: glossy rays gather neither (specular.py)
        emission_as_lights=1,
        world_as_lights=int(world_dir["directional_direction"].shape[0] > 0),
        **camera_fields,
        **fields,
        **set_fields,
    )
    if lc_scene.n_lights == 0:
        detail = f" ('{zero[0]}' has zero or negative power)" if zero else ""
        raise ExportError("No lights: add a point, spot, area or sun light, or give the world "
                          f"a non-black background{detail}")
    # Degenerate triangles were dropped per unique mesh by the mesh export
    # (Scene.drop_degenerate_triangles would cost ~0.3 s per 1M triangles).
    removed = meshes.stats.get("degenerate", 0)
    if removed:
        warnings.append(f"{removed} degenerate (zero-area) triangles were dropped")
    if lc_scene.n_triangles == 0:
        raise ExportError("Nothing to render: every triangle of the scene is degenerate")
    try:
        lc_scene.validate()
    except SceneError as exc:
        raise ExportError(f"Invalid scene: {exc}") from None
    # Light Paths > Caustics: the engine renders as Cycles with them off (light_paths.py)
    from .light_paths import caustics_warnings, transparent_bounce_warnings
    warnings += caustics_warnings(scene, lc_scene, bool(getattr(settings, "use_indirect", False)))
    warnings += transparent_bounce_warnings(scene, bool(getattr(settings, "use_indirect", False)))
    warnings += materials.light_path_warnings(bool(getattr(settings, "use_indirect", False)))
    t5 = time.perf_counter()
    stats.update(
        lights=lc_scene.n_lights, omni=lc_scene.n_omni, oriented=lc_scene.n_oriented,
        directional=lc_scene.n_directional, materials=len(mat_names),
        emitters=int(emitters["oriented_position"].shape[0]),
        textures=len(materials.textures.textures), texture_reads=materials.textures.reads,
        time_camera=t1 - t0, time_meshes=t2 - t1, time_lights=t3 - t2,
        time_emission=t4 - t3, time_assemble=t5 - t4, time_total=t5 - t0)
    parts = ExportParts(materials, light_arrays, n_world, set_inputs, extra_attributes,
                        int(getattr(settings, "emission_budget", 1024)), seed)
    return ExportResult(lc_scene, warnings, stats, parts)
