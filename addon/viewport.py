"""The 3D viewport's Rendered shading: region camera, cached export with
incremental updates, and the progressive session that renders it.

How it works (``LightcutsRenderEngine.view_update`` / ``view_draw`` call
``ViewportState.update`` / ``ViewportState.draw``):

- The camera is the region's own: its view matrix (world -> view) and window
  matrix (view -> clip) become the core scene's ``camera_view_matrix`` /
  ``camera_window_matrix`` (``view_camera``), so perspective, orthographic
  and camera views (with the camera's shift, zoom and offset) all give the
  rays of ``bpy_extras.view3d_utils.region_2d_to_vector_3d`` through each
  pixel centre. In camera view with the render region (Output > Format >
  Render Region) on, only the border inside the camera frame is rendered, as
  Cycles does; in other views the viewport's own render region (Ctrl+B in
  the viewport) does the same.
- The scene is exported once (``ViewportExport``) and then updated from
  ``depsgraph.updates``: a moved or edited light, or the world, re-exports
  only the lights (the light forest is rebuilt; the BVH kept); a material
  only the materials and the emission lights; a moved object only its own
  triangles, an edited mesh the whole geometry (both rebuild the BVH). Changes to the Lightcuts
  settings restart with the new settings.
- Rendering happens in ``lightcuts_core.progressive.ProgressiveSession``'s
  thread, never in Blender's main thread: passes of 1/16, 1/4 and full
  resolution, each drawn as soon as it is ready (the session calls
  ``engine.tag_redraw`` from its thread; Blender redraws the region), with
  the viewport's own settings (``scene.lightcuts.viewport_*``: a larger error
  threshold, no indirect light by default); the visibility grid preprocess
  is never run for the viewport, so it never delays the first image.
- ``draw_image`` uploads the newest finished pass as a float texture and
  draws it through Blender's colour management
  (``bind_display_space_shader``), like Blender's external-engine example.
  It needs a GPU context: it cannot run in the headless tests, and has not
  been run on this project's machines (no display); everything it is given
  is tested below it.
- A part that fails to export with an ExportError (no lights, nothing to
  render, an invalid scene) shows its message in the status bar. Any other
  exception is a bug or a datablock the export does not expect: it is
  caught per part (``exporting``), its traceback printed to the console,
  and the status bar names what was being exported (the object, material,
  lights or world) and the exception; the cached export is dropped, so the
  next update exports everything again, and the image stays the last one
  rendered.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import traceback

import numpy as np

from lightcuts_core.camera import is_perspective, matrix_clip_range
from lightcuts_core.progressive import ProgressiveSession
from lightcuts_core.scene import Scene

from .export import ExportError
from .export.emission import export_emission
from .export.materials import MaterialTable
from .export.mesh import GEOMETRY_TYPES, export_meshes
from .export.scene import LIGHT_GROUPS, _light_arrays


# -- the region's camera ---------------------------------------------------------
def subwindow_matrix(width: int, height: int, rect) -> np.ndarray:
    """The clip-space transform that maps the region pixels rect = (x0, y0,
    x1, y1) (bottom-up, of a width x height region) onto clip space [-1, 1]^2:
    full NDC = a * sub NDC + b with a = size / region size and
    b = (2 x0 + size) / region size - 1, so sub = (full - b w) / a in clip
    coordinates (w the clip w)."""
    x0, y0, x1, y1 = rect
    m = np.eye(4)
    for axis, (lo, hi, size) in enumerate(((x0, x1, width), (y0, y1, height))):
        a = (hi - lo) / size
        b = (2.0 * lo + (hi - lo)) / size - 1.0
        m[axis, axis] = 1.0 / a
        m[axis, 3] = -b / a
    return m


def view_camera(width: int, height: int, view_matrix, window_matrix, rect=None) -> dict:
    """Camera fields of a core Scene for a region of width x height pixels
    with Blender's view and window matrices; rect = (x0, y0, x1, y1) region
    pixels (bottom-up) renders only that part (an image of x1-x0 by y1-y0).

    Perspective: the eye is the view's origin, the clip range the window
    matrix's near/far planes. Orthographic: camera.matrix_rays starts the rays
    on the near plane, so clip_start is 0 and clip_end the depth between the
    planes (2 / |P22|)."""
    view = np.asarray(view_matrix, np.float64)
    window = np.asarray(window_matrix, np.float64)
    w, h = int(width), int(height)
    if rect is not None:
        window = subwindow_matrix(w, h, rect) @ window
        w, h = int(rect[2] - rect[0]), int(rect[3] - rect[1])
    viewinv = np.linalg.inv(view)
    rot = viewinv[:3, :3]
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = rot / np.linalg.norm(rot, axis=0)
    camera_to_world[:3, 3] = viewinv[:3, 3]
    fields = {"camera_to_world": camera_to_world, "width": max(1, w), "height": max(1, h),
              "camera_view_matrix": view, "camera_window_matrix": window,
              "camera_shift": np.zeros(2)}
    if is_perspective(window):
        near, far = matrix_clip_range(window)
        # (the fov field is not used with matrices; a valid one for the record)
        fov = 2.0 * math.atan(1.0 / max(abs(window[0, 0]), abs(window[1, 1]), 1e-9))
        fields.update(camera_type="PERSP", camera_fov=min(max(fov, 1e-6), math.pi - 1e-6),
                      clip_start=max(near, 0.0), clip_end=far)
    else:
        fields.update(camera_type="ORTHO", camera_ortho_scale=2.0 / max(abs(window[0, 0]), 1e-12),
                      clip_start=0.0, clip_end=2.0 / max(abs(window[2, 2]), 1e-12))
    return fields


def camera_frame_rect(region_width, region_height, perspective_matrix, corners) -> tuple:
    """(xmin, ymin, xmax, ymax) region pixels of world-space points
    ``corners`` (K,3) (the camera's frame) projected by the perspective
    matrix (window @ view)."""
    p = np.asarray(perspective_matrix, np.float64)
    c = np.c_[np.asarray(corners, np.float64), np.ones(len(corners))] @ p.T
    ndc = c[:, :2] / c[:, 3:4]
    x = (ndc[:, 0] + 1.0) * 0.5 * region_width
    y = (ndc[:, 1] + 1.0) * 0.5 * region_height
    return float(x.min()), float(y.min()), float(x.max()), float(y.max())


def border_rect(region_width, region_height, frame, border) -> tuple | None:
    """Region pixels (x0, y0, x1, y1) of the part ``border`` = (min_x,
    min_y, max_x, max_y) (fractions) of ``frame`` (xmin, ymin, xmax, ymax
    region pixels), clipped to the region; None when empty."""
    fx0, fy0, fx1, fy1 = frame
    bx0, by0, bx1, by1 = border
    x0 = max(0, int(math.floor(fx0 + bx0 * (fx1 - fx0))))
    x1 = min(int(region_width), int(math.ceil(fx0 + bx1 * (fx1 - fx0))))
    y0 = max(0, int(math.floor(fy0 + by0 * (fy1 - fy0))))
    y1 = min(int(region_height), int(math.ceil(fy0 + by1 * (fy1 - fy0))))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


@dataclasses.dataclass
class RegionView:
    """What the viewport renders: the region size, its matrices and the
    rendered rect (x0, y0, x1, y1 region pixels, bottom-up)."""

    width: int
    height: int
    view_matrix: np.ndarray
    window_matrix: np.ndarray
    rect: tuple

    def camera(self) -> dict:
        full = self.rect == (0, 0, self.width, self.height)
        return view_camera(self.width, self.height, self.view_matrix, self.window_matrix,
                           None if full else self.rect)

    def same_as(self, other: "RegionView | None") -> bool:
        return (other is not None and (self.width, self.height, self.rect)
                == (other.width, other.height, other.rect)
                and np.array_equal(self.view_matrix, other.view_matrix)
                and np.array_equal(self.window_matrix, other.window_matrix))


def region_view(region, rv3d, space, scene) -> RegionView | None:
    """The RegionView of a 3D viewport's region (context.region,
    context.region_data, context.space_data, the scene); None when the
    render border leaves nothing to render."""
    w, h = int(region.width), int(region.height)
    view = np.array(rv3d.view_matrix, np.float64)
    window = np.array(rv3d.window_matrix, np.float64)
    rect = (0, 0, w, h)
    if rv3d.view_perspective == 'CAMERA':
        if scene.render.use_border and scene.camera is not None:
            frame = camera_frame_rect(w, h, np.array(rv3d.perspective_matrix, np.float64),
                                      camera_frame_corners(scene, scene.camera))
            r = scene.render
            rect = border_rect(w, h, frame, (r.border_min_x, r.border_min_y, r.border_max_x, r.border_max_y))
    elif getattr(space, "use_render_border", False):
        rect = border_rect(w, h, (0, 0, w, h), (space.render_border_min_x, space.render_border_min_y,
                                                space.render_border_max_x, space.render_border_max_y))
    if rect is None:
        return None
    return RegionView(w, h, view, window, tuple(int(v) for v in rect))


def panoramic_note(rv3d, scene) -> str:
    """The status-bar note of a camera view through a panoramic camera:
    the viewport renders the region's own projection (the perspective one
    Blender draws the view with), F12 renders the panorama; "" otherwise."""
    ob = scene.camera
    if (getattr(rv3d, "view_perspective", "") != 'CAMERA' or ob is None or ob.type != 'CAMERA'
            or ob.data.type != 'PANO'):
        return ""
    return (f"camera '{ob.name}' is panoramic ({ob.data.panorama_type}): shown in perspective here, "
            "F12 renders the panorama")


def camera_frame_corners(scene, camera_object) -> np.ndarray:
    """(4,3) world-space corners of the camera's frame (Camera.view_frame)."""
    m = np.array(camera_object.matrix_world, np.float64)
    local = np.array([tuple(v) for v in camera_object.data.view_frame(scene=scene)], np.float64)
    return local @ m[:3, :3].T + m[:3, 3]


# -- the cached export -----------------------------------------------------------
class ViewportExportFailed(ExportError):
    """An exception other than ExportError while the viewport exported a
    part of the scene; the message names the part (``exporting``)."""


@contextlib.contextmanager
def exporting(part):
    """Run an export step of ``part`` (a string, or a callable giving it
    once something failed, e.g. the object being exported): ExportError
    passes as it is; any other exception prints its traceback to the
    console and becomes ViewportExportFailed naming the part."""
    try:
        yield
    except ExportError:
        raise
    except Exception as exc:  # (a bug or an unexpected datablock: reported, never dropped)
        what = part() if callable(part) else part
        print(f"Lightcuts viewport: exporting {what} failed:", file=sys.stderr)
        traceback.print_exc()
        raise ViewportExportFailed(f"exporting {what} failed: {type(exc).__name__}: {exc} "
                                   "(traceback in the console)") from exc


class _Tracking:
    """A depsgraph whose object_instances remember the object being
    exported (``current``), for the message of a failed export; every other
    attribute is the depsgraph's."""

    def __init__(self, depsgraph):
        self._depsgraph, self.current = depsgraph, None

    def __getattr__(self, name):
        return getattr(self._depsgraph, name)

    @property
    def object_instances(self):
        for inst in self._depsgraph.object_instances:
            self.current = inst.object.name
            yield inst

    def what(self) -> str:
        return f"object '{self.current}'" if self.current is not None else "the geometry"


class _RecordingTable(MaterialTable):
    """A MaterialTable that remembers its materials in index order (so the
    materials can be converted again without touching the triangles)."""

    def __init__(self):
        super().__init__()
        self.order: list = []

    def index(self, material) -> int:
        n = len(self.infos)
        idx = super().index(material)
        if len(self.infos) > n:
            self.order.append((getattr(material, "original", None) or material).name_full)
        return idx


def classify_updates(updates, moved: set | None = None) -> set:
    """What a batch of depsgraph updates changed: a subset of {'geometry',
    'materials', 'lights', 'settings'}, and 'edited' when the geometry
    changed otherwise than by moving objects; ``moved`` receives the names
    of the geometry objects that moved."""
    import bpy
    kinds = set()
    for u in updates:
        item = u.id
        if isinstance(item, bpy.types.Object):
            if item.type == 'LIGHT':
                kinds.add('lights')
            elif item.type in GEOMETRY_TYPES:
                if u.is_updated_geometry:
                    kinds |= {'geometry', 'edited'}
                elif u.is_updated_transform:
                    kinds.add('geometry')
                    if moved is not None:
                        moved.add(item.name)
            elif item.type != 'CAMERA' and u.is_updated_transform:
                kinds |= {'geometry', 'edited', 'lights'}  # e.g. an empty instancing a collection
        elif isinstance(item, bpy.types.Light):
            kinds.add('lights')
        elif isinstance(item, bpy.types.World):
            kinds.add('lights')
        elif isinstance(item, bpy.types.Material):
            kinds.add('materials')
        elif isinstance(item, (bpy.types.Mesh, bpy.types.Curve, bpy.types.MetaBall)):
            if u.is_updated_geometry:  # (a material edit tags its meshes' shading only)
                kinds |= {'geometry', 'edited'}
        elif isinstance(item, bpy.types.Collection):
            kinds |= {'geometry', 'edited', 'lights'}
        elif isinstance(item, (bpy.types.NodeTree, bpy.types.Image)):
            kinds |= {'materials', 'lights'}
        elif isinstance(item, bpy.types.Scene):
            kinds.add('settings')
    return kinds


class ViewportExport:
    """The exported scene kept between viewport updates, by part: geometry
    (triangles and which material each uses), materials, emission lights,
    lights and world. ``refresh(depsgraph, kinds)`` re-exports only the parts
    named; ``scene(camera)`` assembles a core Scene (the same arrays while a
    part is unchanged) the way export.scene.export_scene does for F12."""

    def __init__(self, depsgraph, props):
        self.warnings: list = []
        # full geometry exports, moved objects re-exported alone, materials, lights
        self.counts = {"geometry": 0, "objects": 0, "materials": 0, "lights": 0}
        self._budgets = None
        self.refresh(depsgraph, props, {'geometry', 'lights'})

    def refresh(self, depsgraph, props, kinds, moved=None) -> set:
        """Re-export the parts ``kinds`` names (geometry implies materials;
        new light budgets imply lights). ``moved``: names of objects that
        only moved (classify_updates): when that is all the geometry change,
        only their triangles are exported again (``_splice``). Returns the
        parts re-exported."""
        budgets = (int(props.light_budget), int(props.emission_budget), int(props.seed))
        kinds = set(kinds)
        if budgets != self._budgets:
            kinds |= {'lights', 'emission'}
            self._budgets = budgets
        if 'geometry' in kinds and 'edited' not in kinds and moved and self._splice(depsgraph, moved):
            kinds.add('emission')  # (the moved objects' emitters move too)
            self.counts['objects'] += 1
        elif 'geometry' in kinds:
            self._export_geometry(depsgraph)
            kinds |= {'materials', 'emission'}
            self.counts['geometry'] += 1
        elif 'materials' in kinds:
            if not self._export_materials(depsgraph):
                self._export_geometry(depsgraph)  # a material was removed: start over
                kinds.add('geometry')
                self.counts['geometry'] += 1
            kinds.add('emission')
        if 'emission' in kinds:
            d, s, e, names = self._material_arrays
            with exporting("the emissive surfaces' lights"):
                self._emitters, self._emission_warnings = export_emission(
                    self.tri_vertices, self.tri_material, self._emission, names, budgets[1], budgets[2])
        if 'lights' in kinds:
            self._export_lights(depsgraph)
        from .export import linking
        with exporting("the light linking and Ray Visibility"):
            self._set_inputs = linking.set_inputs(depsgraph)   # (light sets: Ray Visibility, linking, holdout)
        self.warnings = (self._mesh_warnings + self._material_warnings + self._light_warnings
                         + self._emission_warnings)
        for k in ('materials', 'lights'):
            self.counts[k] += k in kinds
        return kinds

    def _export_geometry(self, depsgraph):
        table = _RecordingTable()
        tracking = _Tracking(depsgraph)
        with exporting(tracking.what):
            meshes = export_meshes(tracking, table)
        if meshes.tri_vertices.shape[0] == 0:
            raise ExportError("Nothing to render: the scene has no visible mesh, curve, text or "
                              "metaball geometry")
        self.tri_vertices, self.tri_normals, self.tri_material = (
            meshes.tri_vertices, meshes.tri_normals, meshes.tri_material)
        self._objects = {"tri_object": meshes.tri_object, "object_names": meshes.object_names,
                         "object_pass_index": meshes.object_pass_index,
                         "corner_attributes": meshes.attributes}  # UVs, colours, tangents (programs)
        self._mesh_warnings = list(meshes.warnings)
        self._set_materials(table)

    def _splice(self, depsgraph, names) -> bool:
        """Export again only the triangles of the objects ``names`` (moved)
        and put them in place of theirs (tri_object tells which triangles
        are whose). False (nothing changed) when that cannot be done
        exactly: an object drawn more than once or instanced, objects
        without ids, per-corner attributes, or a material not seen before."""
        objs = self._objects
        tri_object = objs["tri_object"]
        if tri_object is None or objs.get("corner_attributes"):
            return False
        index = {n: i for i, n in enumerate(objs["object_names"])}
        if len(index) != len(objs["object_names"]) or any(n not in index for n in names):
            return False
        drawn = dict.fromkeys(names, 0)
        for inst in depsgraph.object_instances:
            name = inst.object.name
            if name in drawn:
                if inst.is_instance:
                    return False
                drawn[name] += 1
        if any(n != 1 for n in drawn.values()):
            return False
        n_materials = len(self._table.infos)
        with exporting(lambda: "the moved object" + ("s " if len(names) > 1 else " ")
                       + ", ".join(f"'{n}'" for n in sorted(names))):
            part = export_meshes(_OnlyObjects(depsgraph, set(names)), self._table)
        if len(self._table.infos) != n_materials or part.tri_object is None or part.attributes:
            return False
        remap = np.array([index[n] for n in part.object_names], np.int32)
        keep = ~np.isin(tri_object, [index[n] for n in names])
        cat = np.concatenate
        self.tri_vertices = np.ascontiguousarray(cat([self.tri_vertices[keep], part.tri_vertices]))
        self.tri_normals = np.ascontiguousarray(cat([self.tri_normals[keep], part.tri_normals]))
        self.tri_material = np.ascontiguousarray(cat([self.tri_material[keep], part.tri_material]))
        objs["tri_object"] = np.ascontiguousarray(cat([tri_object[keep], remap[part.tri_object]]))
        return True

    def _set_materials(self, table):
        self._table = table
        self._material_order = list(table.order)
        self._material_arrays = table.arrays()
        self._material_fields = {**table.surface_arrays(), **table.program_fields(),
                                 "mat_pass_index": np.array(table.pass_indices, np.int32)}
        self._attributes = table.attributes()  # the per-corner attributes the geometry export read
        self._emission = table.emission()
        self._material_warnings = list(table.warnings)

    def _export_materials(self, depsgraph) -> bool:
        """Convert the same materials again, in the same order (the
        triangles' indices stay valid); False when one no longer exists or
        they now read other mesh attributes (UVs, colours)."""
        import bpy
        table = MaterialTable()
        for name in self._material_order:
            material = bpy.data.materials.get(name)
            if material is None:
                return False
            with exporting(f"material '{name}'"):
                table.index(material.evaluated_get(depsgraph))
        if table.attributes() != self._attributes:
            return False  # the materials read other mesh attributes: export the geometry again
        table.order = self._material_order
        self._set_materials(table)
        return True

    def _export_lights(self, depsgraph):
        from .export import lights as lights_module
        from .export import world as world_module
        budget, _, seed = self._budgets
        tracking = _Tracking(depsgraph)
        with exporting(lambda: "the lights" + ("" if tracking.current is None
                                                     else f" (at object '{tracking.current}')")):
            self._lights, warnings = lights_module.export_lights(tracking, budget, seed)
        world = getattr(depsgraph.scene, "world", None)
        with exporting(f"world '{world.name}'" if world is not None else "the world"):
            self._world_color, self._world, world_warnings = world_module.export_world(depsgraph, budget, seed)
        self._light_warnings = list(warnings) + list(world_warnings)

    def scene(self, camera: dict) -> Scene:
        """The core Scene seen through ``camera`` (Scene camera fields);
        raises ExportError when it cannot be rendered (e.g. no lights)."""
        from lightcuts_core.scene import SceneError
        fields = {}
        fields.update(_light_arrays(self._lights, LIGHT_GROUPS["omni"]))
        lights_or = _light_arrays(self._lights, LIGHT_GROUPS["oriented"])
        for name in LIGHT_GROUPS["oriented"]:
            fields[name] = np.concatenate([lights_or[name], self._emitters[name]]).astype(np.float32)
        lights_dir = _light_arrays(self._lights, LIGHT_GROUPS["directional"])
        world_dir = _light_arrays(self._world, LIGHT_GROUPS["directional"])
        for name in LIGHT_GROUPS["directional"]:
            fields[name] = np.concatenate([lights_dir[name], world_dir[name]]).astype(np.float32)
        # the lights' shapes and the world's map, seen by specular rays
        fields.update({k: v for k, v in self._lights.items() if k.startswith(("area_", "sphere_", "sun_"))})
        fields.update({k: v for k, v in (self._world or {}).items()
                       if k.startswith(("world_env_", "world_sun_", "world_visibility"))})
        from .export import linking
        fields.update(linking.scene_fields(self._set_inputs, self._lights, self._emitters,
                                           int(world_dir["directional_direction"].shape[0]),
                                           self._objects["object_names"], self._objects["tri_object"]))
        d, s, e, names = self._material_arrays
        world = self._world_color if self._world_color is not None else np.zeros(3)
        scene = Scene(tri_vertices=self.tri_vertices, tri_normals=self.tri_normals,
                      tri_material=self.tri_material, mat_diffuse=d, mat_specular=s, mat_exponent=e,
                      mat_names=names, world_color=np.asarray(world, np.float32).reshape(3),
                      emission_as_lights=1, world_as_lights=int(world_dir["directional_direction"].shape[0] > 0),
                      **self._material_fields, **self._objects, **camera, **fields)
        if scene.n_lights == 0:
            raise ExportError("No lights: add a point, spot, area or sun light, or give the world "
                              "a non-black background")
        try:
            return scene.validate()
        except SceneError as exc:
            raise ExportError(f"Invalid scene: {exc}") from None


class _OnlyObjects:
    """A depsgraph's object instances of some objects only (for export_meshes)."""

    def __init__(self, depsgraph, names):
        self._depsgraph, self._names = depsgraph, names

    def __getattr__(self, name):  # (the scene, for Particle Info's frame; the rest as the depsgraph's)
        return getattr(self._depsgraph, name)

    @property
    def object_instances(self):
        for inst in self._depsgraph.object_instances:  # (each valid while it is the current one)
            if not inst.is_instance and inst.object.name in self._names:
                yield inst


# -- settings ------------------------------------------------------------------------
def viewport_settings(props):
    """scene.lightcuts -> the viewport's RenderSettings: the render settings
    with the viewport's error threshold, samples and indirect light, threads
    (worker processes would receive the scene for every pass) and 32 px
    tiles (a change waits for at most one tile per thread)."""
    from .engine import make_settings
    settings = make_settings(props)
    use_indirect = bool(getattr(props, "viewport_use_indirect", False))
    return dataclasses.replace(
        settings, error=float(getattr(props, "viewport_error", 0.05)),
        spp=int(getattr(props, "viewport_spp", 1)), indirect=use_indirect,
        processes=False, tile_size=32, visibility_grid=False)  # (lower bounds: RenderSettings.resolve)


# -- the state behind one viewport engine ---------------------------------------------
class ViewportState:
    """One viewport's export, session and drawn texture. ``update`` runs in
    view_update (Blender's main thread: the export reads bpy), ``draw`` in
    view_draw; the rendering runs in the session's thread."""

    def __init__(self, redraw=None, session_factory=ProgressiveSession):
        self.redraw = redraw                  # called from the session's thread
        self.session_factory = session_factory
        self.export: ViewportExport | None = None
        self.session: ProgressiveSession | None = None
        self.view: RegionView | None = None
        self.settings = None
        self.error: str | None = None
        self._texture = None                  # (Pass, GPUTexture)
        self.note = ""                        # (panoramic_note)

    def update(self, depsgraph, updates=None):
        """view_update: export the scene the first time, then apply
        ``updates`` (default depsgraph.updates) to the cached export."""
        props = depsgraph.scene.lightcuts
        try:
            if self.export is None:
                self.export = ViewportExport(depsgraph, props)
                kinds = {'geometry'}
            else:
                moved = set()
                kinds = classify_updates(depsgraph.updates if updates is None else updates, moved)
                kinds = (self.export.refresh(depsgraph, props, kinds - {'settings'}, moved)
                         if kinds else set())
            with exporting("the Lightcuts settings"):
                settings = viewport_settings(props)
            self.error = None
        except ViewportExportFailed as exc:
            self.error = str(exc)
            self.export = None   # (possibly half updated: the next update exports everything)
            return
        except ExportError as exc:
            self.error = str(exc)
            return
        if self.session is not None and settings != self.settings:
            self.session.set_settings(settings)
        self.settings = settings
        if kinds & {'geometry', 'materials', 'lights', 'emission'} and self.view is not None:
            self._push_scene(geometry='geometry' in kinds)

    def set_view(self, view: RegionView | None) -> None:
        """view_draw: the region's camera; restarts the session when it moved."""
        if view is None or view.same_as(self.view):
            return
        first = self.view is None
        self.view = view
        if self.export is None:
            return
        if self.session is None or first:
            self._push_scene(geometry=True)
        else:
            self.session.set_camera(view.camera())

    def _push_scene(self, geometry: bool):
        try:
            with exporting("the scene of this view"):
                scene = self.export.scene(self.view.camera())
        except ExportError as exc:
            self.error = str(exc)
            return
        self.error = None
        if self.session is None:
            self.session = self.session_factory(scene, self.settings, on_pass=self._on_pass).start()
        else:
            self.session.update_scene(scene, geometry=geometry)

    def _on_pass(self, _pass):
        if self.redraw is not None:
            try:
                self.redraw()
            except ReferenceError:  # the engine is gone
                pass

    @property
    def latest(self):
        """The newest finished pass of the current view, or None."""
        return None if self.session is None else self.session.latest

    def status(self) -> str:
        text = self._status()
        return f"{text} | {self.note}" if self.note else text

    def _status(self) -> str:
        if self.error:
            return f"Lightcuts | {self.error}"
        if self.session is not None and self.session.error is not None:
            e = self.session.error
            return f"Lightcuts | render failed: {type(e).__name__}: {e} (traceback in the console)"
        p = self.latest
        if p is None:
            return "Lightcuts | rendering"
        n = self.session.strides
        what = "done" if p.final and p.generation == self.session.generation else f"pass {p.index + 1}/{len(n)}"
        return f"Lightcuts | {what} | {p.seconds:.2f} s"

    def draw(self, engine, context, depsgraph):
        """view_draw: follow the region's camera, draw the newest pass."""
        scene = depsgraph.scene
        self.set_view(region_view(context.region, context.region_data, context.space_data, scene))
        self.note = panoramic_note(context.region_data, scene)
        engine.update_stats("", self.status())
        p = self.latest
        if p is None or self.view is None:
            return
        if self._texture is None or self._texture[0] is not p:
            self._texture = (p, draw_image(engine, scene, p.image, self.view.rect))
        else:
            redraw_texture(engine, scene, self._texture[1], self.view.rect)

    def free(self):
        if self.session is not None:
            self.session.stop()
            self.session = None
        self._texture = None


def draw_image(engine, scene, image: np.ndarray, rect) -> object:
    """Draw a finished pass: ``image`` (h, w, 4) float32 linear RGBA, row 0
    at the top, stretched over region pixels rect = (x0, y0, x1, y1), with
    Blender's view transform and look (bind_display_space_shader). Returns
    the texture (keep it while the same image is drawn). Needs a GPU context
    (view_draw): not run in the headless tests."""
    import gpu
    h, w = image.shape[:2]
    flat = np.ascontiguousarray(image[::-1], np.float32).reshape(-1)  # GPU rows bottom-up
    texture = gpu.types.GPUTexture((w, h), format='RGBA16F', data=gpu.types.Buffer('FLOAT', flat.size, flat))
    return redraw_texture(engine, scene, texture, rect)


def redraw_texture(engine, scene, texture, rect):
    from gpu_extras.presets import draw_texture_2d
    import gpu
    x0, y0, x1, y1 = rect
    gpu.state.blend_set('ALPHA_PREMULT')
    engine.bind_display_space_shader(scene)
    draw_texture_2d(texture, (x0, y0), x1 - x0, y1 - y0)
    engine.unbind_display_space_shader()
    gpu.state.blend_set('NONE')
    return texture
