"""Motion blur: the depsgraph exported at the shutter times (a
``lightcuts_core.motion.MotionScene``), as Cycles 5.0.1 syncs its motion
steps (intern/cycles/blender/sync.cpp, sync_motion).

- On when Render Properties > Motion Blur is on and the view layer's
  Motion Blur (View Layer > Filter) too, for F12 renders (Cycles has none in
  the viewport or previews either).
- The shutter: ``motion_blur_shutter`` frames starting at, centred on or
  ending at the frame (``motion_blur_position``), its times drawn through
  the Shutter Curve (lightcuts_core.camera.shutter_times); the number of
  times is the Lightcuts setting Motion Steps.
- The scene at the shutter's centre (frame + delta: Cycles' "center" sync,
  frame + shutter/2 for START, - shutter/2 for END) is the main export:
  what does not move with time in Cycles comes from it, in every step:
  * lights (lamp objects) and the world: Cycles 5.0.1 syncs them only at
    the centre (measured: a light moving 3 m during the shutter renders as
    the still at the centre time, difference 0); a light that moves gets a
    warning naming it. Emissive meshes move with their geometry;
  * objects whose Object Properties > Visibility > Motion Blur is off, and
    the camera when its own Motion Blur is off (Cycles: no motion steps);
  * the warnings, materials, passes' metadata.
- Every other object, its deformation (Deformation Blur on, Cycles'
  default) and the camera are exported at each shutter time
  (``scene.frame_set(frame, subframe)`` through the render engine) by
  ``export_step``: the geometry, the camera and the emissive triangles'
  lights only, with the main export's material table (materials are not
  converted, textures not read again); every other array of the step's
  Scene is the main's own. Cycles
  interpolates 2^(motion_steps-1)*2+1 positions per object; Lightcuts
  evaluates the animation at each of its shutter times instead (the same
  image for motion linear over the shutter).

- Deformation Blur off (Object > Motion Blur > Deformation): the object's
  shape at the shutter's centre moved by its transform at each time
  (M_time M_centre^-1), as Cycles blurs its transform only; not on
  instanced objects nor when its triangles change during the shutter (a
  warning names it).

Not honoured (unsupported.py names it): the Rolling Shutter.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lightcuts_core.camera import shutter_times
from lightcuts_core.motion import MotionScene, nearest_step
from lightcuts_core.scene import CAMERA_FIELDS, Scene

SHUTTER_CURVE_SAMPLES = 256

# Light fields held at the shutter's centre (lamps and the world: every
# Scene field of these prefixes); the oriented lights are the lamps' first,
# then the emissive triangles' (which move with their geometry).
_HELD_PREFIXES = ("omni_", "directional_", "area_", "sphere_", "sun_", "ies_", "world_color", "world_env_", "world_sun_",
                  "world_visibility", "light_set_omni",
                  "light_set_directional")
_HELD_FIELDS = tuple(f.name for f in dataclasses.fields(Scene) if f.init and f.name.startswith(_HELD_PREFIXES))
_ORIENTED_FIELDS = ("oriented_position", "oriented_normal", "oriented_intensity", "light_set_oriented")


def motion_blur_enabled(scene, view_layer) -> bool:
    """Render > Motion Blur and the view layer's Motion Blur both on (Cycles:
    view_layer.use_motion_blur = b_view_layer.use_motion_blur() &&
    b_render.use_motion_blur())."""
    return bool(scene.render.use_motion_blur) and bool(getattr(view_layer, "use_motion_blur", True))


def shutter_curve(render) -> np.ndarray | None:
    """The Shutter Curve's values (SHUTTER_CURVE_SAMPLES,) over the shutter
    time [0, 1], None when flat (Blender's default)."""
    mapping = getattr(render, "motion_blur_shutter_curve", None)
    if mapping is None:
        return None
    mapping.initialize()
    curve = mapping.curves[0]
    values = np.array([mapping.evaluate(curve, float(x)) for x in np.linspace(0.0, 1.0, SHUTTER_CURVE_SAMPLES)])
    values = np.maximum(values, 0.0)
    if np.allclose(values, values[0]) and values[0] > 0:
        return None
    return values


def shutter_offsets(scene, steps: int) -> tuple[np.ndarray, float]:
    """(the shutter times' frame offsets (K,), the centre's offset delta)."""
    r = scene.render
    shutter = float(r.motion_blur_shutter)
    position = str(r.motion_blur_position)
    delta = {"START": 0.5 * shutter, "CENTER": 0.0, "END": -0.5 * shutter}.get(position, 0.0)
    return shutter_times(steps, shutter, position, shutter_curve(r)), delta


@dataclasses.dataclass
class MotionExport:
    """motion: the MotionScene; main: the ExportResult at the shutter's
    centre; warnings: the main export's and the motion blur's;
    full_exports: the times exported in full (a material appearing only
    then), the others by export_step."""

    motion: MotionScene
    main: object
    warnings: list
    full_exports: int = 0     # shutter times exported in full (export_step could not)


def _split_time(t: float) -> tuple[int, float]:
    frame = math.floor(t)
    return int(frame), float(t - frame)


def _light_matrices(depsgraph) -> dict:
    out = {}
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type == 'LIGHT':
            out.setdefault(ob.name, np.array(inst.matrix_world, np.float64))
    return out


def _motion_switches(ob) -> tuple[str, bool, bool]:
    """(name, Motion Blur, Deformation) of an object's original: its own
    switches (Cycles' ob.cycles, Object > Visibility > Motion Blur), both
    on where it has none."""
    original = getattr(ob, "original", None) or ob
    cycles = getattr(original, "cycles", None)
    if cycles is None:
        return original.name, True, True
    return (original.name, bool(getattr(cycles, "use_motion_blur", True)),
            bool(getattr(cycles, "use_deform_motion", True)))


def _held_objects(depsgraph) -> set:
    """Names of the objects whose Motion Blur (Object > Visibility) is off."""
    return {name for name, blur, _ in map(_motion_switches, depsgraph.objects) if not blur}


def _rigid_objects(depsgraph) -> set:
    """Names of the objects with Motion Blur on and Deformation off (Cycles
    then blurs their transform only)."""
    return {name for name, blur, deform in map(_motion_switches, depsgraph.objects) if blur and not deform}


def _object_matrices(depsgraph, names) -> tuple[dict, set]:
    """({name: matrix_world (4,4) float64} of the objects ``names`` that
    appear once, the names instanced more than once)."""
    seen: dict = {}
    for inst in depsgraph.object_instances:
        name = inst.object.name
        if name in names:
            seen.setdefault(name, []).append(np.array(inst.matrix_world, np.float64))
    return {n: m[0] for n, m in seen.items() if len(m) == 1}, {n for n, m in seen.items() if len(m) > 1}


def _transform_rows(step, main, rows_step, rows_main, a):
    """The main's triangles rows_main moved by the affine a (4,4) into the
    step's rows_step (fields: tri_vertices, tri_normals, world tangents)."""
    lin, move = a[:3, :3], a[:3, 3]
    verts, normals = step.tri_vertices.copy(), step.tri_normals.copy()
    verts[rows_step] = main.tri_vertices[rows_main] @ lin.T.astype(np.float32) + move.astype(np.float32)
    n = main.tri_normals[rows_main] @ np.linalg.inv(lin).astype(np.float32)          # n' = (L^-T) n
    normals[rows_step] = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)
    attributes = dict(step.corner_attributes or {})
    for key, values in attributes.items():
        if key.startswith("tangent:") and main.corner_attributes and key in main.corner_attributes:
            values = values.copy()
            t = main.corner_attributes[key][rows_main]
            xyz = t[..., :3] @ lin.T.astype(np.float32)
            values[rows_step, :, :3] = xyz / np.maximum(np.linalg.norm(xyz, axis=-1, keepdims=True), 1e-30)
            values[rows_step, :, 3:] = t[..., 3:]
            attributes[key] = values
    return dataclasses.replace(step, tri_vertices=verts, tri_normals=normals,
                               corner_attributes=attributes or step.corner_attributes)


def _rigid_motion(step, main, names, centre_m, step_m):
    """Deformation off (Cycles' use_deform_motion): each of ``names`` is its
    shape at the shutter's centre moved by its transform at this time
    (M_step M_centre^-1). Returns (scene, problems)."""
    problems = []
    for name in sorted(names):
        if name not in centre_m or name not in step_m or name not in main.object_names \
                or name not in step.object_names:
            continue
        rows_main = np.flatnonzero(main.tri_object == main.object_names.index(name))
        rows_step = np.flatnonzero(step.tri_object == step.object_names.index(name))
        if rows_main.size != rows_step.size:
            problems.append(f"Object '{name}': Deformation Blur off, but its triangles change during the "
                            "shutter; its deformation is motion blurred too")
            continue
        step = _transform_rows(step, main, rows_step, rows_main, step_m[name] @ np.linalg.inv(centre_m[name]))
    return step, problems


def _camera_motion(scene, camera_object) -> bool:
    cam = camera_object or scene.camera
    if cam is None:
        return True
    return _motion_switches(cam)[1]


def _step_scene(step, main, step_stats, main_stats, held_objects, camera_moves):
    """The step's Scene with what Cycles holds at the shutter's centre taken
    from the main export (module docstring). Returns (scene, problem or None)."""
    fields = {name: getattr(main, name) for name in _HELD_FIELDS}
    n_emit_main, n_emit_step = int(main_stats.get("emitters", 0)), int(step_stats.get("emitters", 0))
    lamps = main.oriented_position.shape[0] - n_emit_main
    for name in _ORIENTED_FIELDS:
        a, b = getattr(main, name), getattr(step, name)
        if a is None or b is None:
            fields[name] = a if b is None else None
            continue
        fields[name] = np.ascontiguousarray(np.concatenate([a[:lamps], b[b.shape[0] - n_emit_step:]]))
    for name in ("light_set_flags", "light_set_group", "light_set_receivers", "light_set_blockers"):
        a, b = getattr(main, name), getattr(step, name)
        if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
            return step, "the light sets differ at the shutter times"
    if not camera_moves:
        fields.update({name: getattr(main, name) for name in CAMERA_FIELDS})
    return _hold_objects(dataclasses.replace(step, **fields), main, held_objects)


def _hold_objects(step, main, held_objects):
    """The triangles of the objects held (Motion Blur off) put back where
    the main export has them. Returns (scene, problem or None)."""
    problem = None
    fields = {}
    if held_objects:
        verts, normals = step.tri_vertices.copy(), step.tri_normals.copy()
        for name in sorted(held_objects):
            if name not in main.object_names or name not in step.object_names:
                continue
            rows_main = np.flatnonzero(main.tri_object == main.object_names.index(name))
            rows_step = np.flatnonzero(step.tri_object == step.object_names.index(name))
            if rows_main.size != rows_step.size:
                problem = f"Object '{name}': Motion Blur off, but its triangles change during the shutter; blurred"
                continue
            verts[rows_step] = main.tri_vertices[rows_main]
            normals[rows_step] = main.tri_normals[rows_main]
        fields.update(tri_vertices=verts, tri_normals=normals)
    return dataclasses.replace(step, **fields), problem


def export_step(depsgraph, main, camera_object=None, camera_moves=True):
    """The Scene at the depsgraph's current time as the main export (an
    ExportResult with its parts) plus what moves: the geometry (the main's
    material table: nothing converted or read again), the camera (when it
    moves), the emissive triangles' lights and the light sets over them;
    lamps, the world, materials and textures are the main's own arrays
    (shared, not copied). Returns (Scene or None when a material the main
    export lacks appears: then a full export is needed, warnings)."""
    from . import linking
    from .camera import export_camera
    from .emission import export_emission
    from .mesh import export_meshes
    parts, base = main.parts, main.scene
    n_materials = len(base.mat_names)      # (the table may hold more: materials met at other times)
    meshes = export_meshes(depsgraph, parts.materials, parts.extra_attributes)
    warnings = list(meshes.warnings)
    if meshes.tri_vertices.shape[0] == 0 or int(meshes.tri_material.max()) >= n_materials:
        return None, warnings
    fields = dict(tri_vertices=meshes.tri_vertices, tri_normals=meshes.tri_normals,
                  tri_material=_same(meshes.tri_material, base.tri_material),
                  tri_object=_same(meshes.tri_object, base.tri_object),
                  object_names=meshes.object_names if meshes.object_names != base.object_names else base.object_names,
                  object_pass_index=_same(meshes.object_pass_index, base.object_pass_index),
                  corner_attributes=_shared_attributes(meshes.attributes, base.corner_attributes))
    if camera_moves:
        camera_fields, camera_warnings = export_camera(depsgraph.scene, base.width, base.height, camera_object)
        fields.update(camera_fields)
        warnings += camera_warnings
    emitters, emission_warnings = export_emission(meshes.tri_vertices, meshes.tri_material,
                                                  parts.materials.emission()[:n_materials], base.mat_names,
                                                  parts.emission_budget, parts.seed)
    warnings += emission_warnings
    lamps = base.oriented_position.shape[0] - int(main.stats.get("emitters", 0))
    for name in ("oriented_position", "oriented_normal", "oriented_intensity"):
        fields[name] = np.ascontiguousarray(np.concatenate([getattr(base, name)[:lamps], emitters[name]]),
                                            np.float32)
    fields.update(linking.scene_fields(parts.set_inputs, parts.light_arrays, emitters, parts.n_world,
                                       meshes.object_names, meshes.tri_object))
    return dataclasses.replace(base, **fields), warnings


class ExportCancelled(Exception):
    """Esc pressed while the shutter times were exported (the frame is restored)."""


def _same(array, base):
    """base when array holds the same values (one copy in memory for all
    the shutter times), else array."""
    if array is None or base is None:
        return array
    return base if array.shape == base.shape and np.array_equal(array, base) else array


def _shared_attributes(attributes, base):
    """The per-corner attributes, each the main export's own array when it
    holds the same values (UVs and colours do not move)."""
    if not attributes or not base:
        return attributes
    return {key: _same(values, base.get(key)) for key, values in attributes.items()}


def export_motion(depsgraph, props, frame_set, export, camera_object=None, steps: int | None = None,
                  cancel=None) -> MotionExport:
    """Export ``depsgraph`` at the shutter's centre and at ``steps`` shutter
    times (default props.motion_steps). frame_set(frame, subframe):
    re-evaluates the depsgraph (RenderEngine.frame_set); export(depsgraph,
    props, camera_object) -> ExportResult (export.scene.export_scene). The
    frame is restored afterwards. Raises ExportError as export does, and
    ExportCancelled when cancel() turns true between two times."""
    scene = depsgraph.scene
    steps = int(steps if steps is not None else getattr(props, "motion_steps", 16))
    offsets, delta = shutter_offsets(scene, steps)
    frame0, sub0 = int(scene.frame_current), float(scene.frame_subframe)
    t0 = frame0 + sub0
    warnings: list[str] = []
    held = _held_objects(depsgraph)
    rigid = _rigid_objects(depsgraph) - held
    camera_moves = _camera_motion(scene, camera_object)
    try:
        if delta != 0.0:
            frame_set(*_split_time(t0 + delta))
        main = export(depsgraph, props, camera_object)
        warnings += main.warnings
        lights_centre = _light_matrices(depsgraph)
        rigid_centre, instanced = _object_matrices(depsgraph, rigid)
        for name in sorted(instanced):
            warnings.append(f"Object '{name}': Deformation Blur off is not supported on an instanced object; "
                            "its deformation is motion blurred too")
        moved_lights = set()
        scenes = []
        full = 0
        for offset in offsets:
            if cancel is not None and cancel():
                raise ExportCancelled()
            frame_set(*_split_time(t0 + float(offset)))
            lc, step_warnings = (export_step(depsgraph, main, camera_object, camera_moves)
                                 if main.parts is not None else (None, []))
            if lc is not None:
                lc, problem = _hold_objects(lc, main.scene, held)
            else:     # (a full export: a material appears only at this time)
                step = export(depsgraph, props, camera_object)
                step_warnings = step.warnings
                full += 1
                lc, problem = _step_scene(step.scene, main.scene, step.stats, main.stats, held, camera_moves)
            if rigid_centre:
                lc, rigid_problems = _rigid_motion(lc, main.scene, set(rigid_centre), rigid_centre,
                                                   _object_matrices(depsgraph, set(rigid_centre))[0])
                step_warnings = list(step_warnings) + rigid_problems
            for message in step_warnings:
                if message not in warnings:
                    warnings.append(message)
            for name, m in _light_matrices(depsgraph).items():
                if name in lights_centre and not np.allclose(m, lights_centre[name], rtol=0, atol=1e-6):
                    moved_lights.add(name)
            if problem and problem not in warnings:
                warnings.append(problem)
            scenes.append(lc.validate())
    finally:
        frame_set(frame0, sub0)
    for name in sorted(moved_lights):
        warnings.append(f"Light '{name}': it moves during the shutter; rendered where it is at the shutter's "
                        "centre, as Cycles renders lights (not motion blurred)")
    times = np.asarray(offsets, np.float64)
    return MotionExport(MotionScene(scenes, times, nearest_step(times - delta)), main, warnings, full)
