"""The Lightcuts RenderEngine: export, render with lightcuts_core, write passes."""

from __future__ import annotations

import dataclasses
import re
import sys
import threading
import time
import traceback

import bpy
import numpy as np

from .passes import (EXTRA_PASSES, aovs_needed, cryptomatte_metadata, enabled_passes, mist_settings,
                     pass_pixels)

# What the last render did (read by the command line tool and the tests):
# "stats" (the core's RenderStats), "times" (EngineTimes), "reports", the
# core's "result", "cancelled", "error", "export_stats"; the exported
# "scene" and "motion" (MotionScene) only with KEEP_EXPORT, else None.
LAST_RENDER: dict = {}

# Whether LAST_RENDER keeps the exported scene (and motion blur's scenes at
# the shutter times) after the render. False: it does not, so Blender holds
# no copy of the scene's arrays once a render is done (during the render the
# exported arrays are the views of the Renderer's shared blocks, core_render,
# closed with it; docs/PERFORMANCE.md, "Memory and scale: the night city"). The add-on tests set it True to
# check what was exported (tests/addon/conftest.py); lightcuts-render
# (addon/cli.py) reads only the result, stats and times.
KEEP_EXPORT = False


@dataclasses.dataclass
class EngineTimes:
    """Wall seconds of the engine's parts of a render: export (Blender data
    -> the core's Scene), render (the core's render and the passes written),
    blender_total (both, from the start of RenderEngine.render)."""

    export: float = 0.0
    render: float = 0.0
    blender_total: float = 0.0

# Set by the lightcuts-render command on Ctrl-C / SIGTERM: the render stops
# as if Esc had been pressed (cancel_requested).
INTERRUPT = threading.Event()

# The Dask scheduler every render's tiles go to (lightcuts-render
# --scheduler tcp://HOST:8786 or local:N; lightcuts_core/cluster.py); None:
# this machine.
SCHEDULER: str | None = None


def core_render(scene, settings, progress=None, cancel=None, **kwargs):
    """lightcuts_core.render.render (a seam so tests can observe the call);
    kwargs: ``pixels`` (a render border's pixels). The exported scene's
    arrays become read-only views of the Renderer's shared blocks once they
    are made (give_up_scene): the export's private copy is freed during the
    render instead of held beside them."""
    from lightcuts_core.render import render
    return render(scene, settings, progress=progress, cancel=cancel, give_up_scene=True, **kwargs)


def core_render_motion(motion, settings, progress=None, cancel=None, **kwargs):
    """lightcuts_core.motion.render_motion (motion blur: the scene at the
    shutter times, export/motion.py), a seam as core_render. The steps are
    given up as core_render's scene, per time (render_motion's
    give_up_scene: each step's private copy freed while it renders, the
    step dropped once rendered), unless LAST_RENDER keeps them
    (KEEP_EXPORT)."""
    from lightcuts_core.motion import render_motion
    return render_motion(motion, settings, progress=progress, cancel=cancel, give_up_scene=not KEEP_EXPORT,
                         **kwargs)


# Material and light previews (the preview sphere and the icons: Blender's
# preview scene, a few objects under area lights and a world, at 128 x 128
# or the panel's size): a light budget for the area lights and suns and one
# for the world (PREVIEW_LIGHT_BUDGET each, instead of light_budget's 4,096),
# PREVIEW_EMISSION_BUDGET emission lights, one camera sample and one lens
# sample (the preview camera has depth of field: 16 lens samples were 16x
# the work), no indirect light, an error of at least PREVIEW_ERROR and
# PREVIEW_TILE px tiles. docs/PERFORMANCE.md (tools/bench/bench_preview.py)
# has the times: 128x128 material preview 61.9 s with the viewport's
# settings and the render's budgets, 3-4 s with these (load 6-7).
PREVIEW_LIGHT_BUDGET = 256
PREVIEW_EMISSION_BUDGET = 128
PREVIEW_ERROR = 0.1
PREVIEW_TILE = 64


class _PreviewProps:
    """scene.lightcuts with the previews' light budgets."""

    def __init__(self, props):
        self._props = props
        self.light_budget = min(int(props.light_budget), PREVIEW_LIGHT_BUDGET)
        self.emission_budget = min(int(getattr(props, "emission_budget", 1024)), PREVIEW_EMISSION_BUDGET)

    def __getattr__(self, name):
        return getattr(self._props, name)


# "<Kind> '<name>'" at the start of a warning: the datablock it is about
_NAMED = re.compile(r"^(Material|Light|Object|World|Image) '(.*?)'")


def preview_warnings(warnings, depsgraph) -> list:
    """The warnings a material or light preview reports: only those naming
    the previewed data. Blender renders previews from its own preview
    scene (a separate Main: the sphere, the floor, their materials, its
    lamps, view layer and render settings) holding a copy of the previewed
    material, light or world under its own name; the user set none of the
    rest for the preview (its floor's material hides itself from the
    camera with a Light Path node; any warning about it is not the user's).
    Kept: a warning naming a material, world or image of the user's file
    (bpy.data), or an object (or light) whose light data is one of the
    file's lights; dropped: the others and those naming no datablock
    (the preview scene's settings)."""
    user = {"Material": bpy.data.materials, "World": bpy.data.worlds, "Image": bpy.data.images}
    lit = {ob.name for ob in depsgraph.objects
           if ob.type == 'LIGHT' and ob.data is not None
           and (getattr(ob.data, "original", None) or ob.data).name in bpy.data.lights}
    kept = []
    for message in warnings:
        m = _NAMED.match(message)
        if m is None:
            continue
        kind, name = m.groups()
        if kind in user:
            if name in user[kind]:
                kept.append(message)
        elif name in lit:
            kept.append(message)
    return kept


def preview_settings(props):
    """The RenderSettings of a material or light preview: the viewport's
    (viewport.viewport_settings) with one camera and one lens sample, no
    indirect light, an error of at least PREVIEW_ERROR, PREVIEW_TILE px
    tiles."""
    import dataclasses
    from .viewport import viewport_settings
    settings = viewport_settings(props)
    return dataclasses.replace(settings, spp=1, lens_samples=1, indirect=False, tile_size=PREVIEW_TILE,
                               error=max(float(settings.error), PREVIEW_ERROR))


def make_settings(props):
    """scene.lightcuts -> lightcuts_core.render.RenderSettings; the specular
    paths' bounce limits and Filter Glossy from the scene's Light Paths
    settings (scene.cycles, Cycles' defaults without it)."""
    from lightcuts_core.render import RenderSettings
    cycles = getattr(getattr(props, "id_data", None), "cycles", None)
    limits = {}
    for key, name in (("max_bounces", "max_bounces"), ("glossy_bounces", "glossy_bounces"),
                      ("transmission_bounces", "transmission_bounces"),
                      ("transparent_bounces", "transparent_max_bounces")):
        if cycles is not None and hasattr(cycles, name):
            limits[key] = max(int(getattr(cycles, name)), 0)
    if cycles is not None and hasattr(cycles, "blur_glossy"):   # Light Paths > Caustics > Filter Glossy
        limits["blur_glossy"] = max(float(cycles.blur_glossy), 0.0)
    return RenderSettings(**limits,
        error=float(props.error), max_cut=int(props.max_cut), spp=int(props.spp),
        lens_samples=int(getattr(props, "lens_samples", 16)),
        motion_steps=int(getattr(props, "motion_steps", 16)),
        glossy_samples=int(getattr(props, "glossy_samples", RenderSettings.default("glossy_samples"))),
        error_floor=float(props.error_floor),
        tile_size=int(props.tile_size), threads=int(props.threads) or None,
        processes=bool(props.use_processes),
        seed=int(props.seed), block_cuts=bool(props.use_block_cuts),
        block_size=int(props.block_size), block_split_cut=int(props.block_split_cut),
        block_coherence=float(props.block_coherence),
        visibility_grid=bool(props.use_visibility_grid),
        visibility_grid_adaptive=bool(props.use_adaptive_grid),
        lower_bounds=bool(props.use_lower_bounds),
        indirect=bool(props.use_indirect), indirect_bounces=int(props.indirect_bounces),
        vpl_count=int(props.vpl_budget), vpl_clamp=float(props.vpl_clamp),
        vpl_compensation=int(getattr(props, "vpl_compensation", RenderSettings.default("vpl_compensation"))),
        scheduler=SCHEDULER)


class LightcutsRenderEngine(bpy.types.RenderEngine):
    bl_idname = "LIGHTCUTS"
    bl_label = "Lightcuts"
    bl_use_preview = True  # material and light previews render through render() (preview_settings)
    bl_use_postprocess = True
    bl_use_shading_nodes_custom = False  # use Blender's shader nodes
    bl_use_eevee_viewport = True  # Material Preview / viewport shading through EEVEE

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._reports: list = []
        self._viewport = None

    def __del__(self):
        try:
            state = self._viewport
        except (AttributeError, ReferenceError):
            return
        if state is not None:
            state.free()

    # -- the viewport's Rendered shading (viewport.py) -------------------------------
    def view_update(self, context, depsgraph):
        from .viewport import ViewportState
        if self._viewport is None:
            self._viewport = ViewportState(redraw=self.tag_redraw)
        self._viewport.update(depsgraph)

    def view_draw(self, context, depsgraph):
        if self._viewport is not None:
            self._viewport.draw(self, context, depsgraph)

    # -- passes ----------------------------------------------------------------
    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", 'COLOR')
        for p in enabled_passes(renderlayer):
            self.register_pass(scene, renderlayer, p.name, p.channels, p.chan_id, p.kind)

    def cancel_requested(self) -> bool:
        """Esc pressed (``test_break``); polled between batches. A Python
        method so tests can stand in for Blender's test_break."""
        return INTERRUPT.is_set() or bool(self.test_break())

    # -- reports ---------------------------------------------------------------
    def _report(self, level: str, message: str) -> None:
        self._reports.append((level, message))
        self.report({level}, message)

    # -- render ----------------------------------------------------------------
    def render(self, depsgraph):
        from .export import ExportError
        from .export.scene import export_scene

        global LAST_RENDER
        self._reports = []
        LAST_RENDER = {"reports": self._reports, "stats": None, "scene": None, "result": None,
                       "cancelled": False, "error": None, "times": None}
        scene = depsgraph.scene
        props = scene.lightcuts
        t_start = time.perf_counter()


        self.update_stats("", "Lightcuts | exporting scene")
        motion = None
        try:
            from .export.motion import ExportCancelled, export_motion, motion_blur_enabled
            if not self.is_preview and motion_blur_enabled(scene, depsgraph.view_layer):
                # the scene at the shutter times (export/motion.py), the main
                # export at the shutter's centre
                try:
                    exported_motion = export_motion(
                        depsgraph, props, self.frame_set,
                        lambda dg, p, cam: export_scene(dg, p, camera_object=cam), camera_object=self.camera_override,
                        cancel=self.cancel_requested)
                except ExportCancelled:
                    LAST_RENDER["cancelled"] = True
                    return
                exported, motion = exported_motion.main, exported_motion.motion
                LAST_RENDER["motion_full_exports"] = exported_motion.full_exports
                export_warnings = exported_motion.warnings
                exported_motion = None     # (held by the names above; let go with them)
            else:
                # (previews render through Blender's camera override)
                exported = export_scene(depsgraph, _PreviewProps(props) if self.is_preview else props,
                                        camera_object=self.camera_override)
                export_warnings = (preview_warnings(exported.warnings, depsgraph) if self.is_preview
                                   else exported.warnings)
        except ExportError as exc:
            messages = list(getattr(exc, "warnings", ()))
            for message in (preview_warnings(messages, depsgraph) if self.is_preview else messages):
                self._report('WARNING', message)
            return self._fail(str(exc))
        except Exception as exc:  # never a traceback in the user's face
            traceback.print_exc()
            return self._fail(f"Scene export failed: {type(exc).__name__}: {exc}")
        for message in export_warnings:
            self._report('WARNING', message)
        if not self.is_preview:
            from .bake import take_warnings      # (the pre-render bake's: what it could not bake and why)
            for message in take_warnings(scene):
                self._report('WARNING', message)
        lc_scene = exported.scene
        LAST_RENDER["scene"] = lc_scene if KEEP_EXPORT else None
        LAST_RENDER["motion"] = motion if KEEP_EXPORT else None
        LAST_RENDER["export_stats"] = exported.stats
        t_export = time.perf_counter() - t_start
        if self.cancel_requested():
            LAST_RENDER["cancelled"] = True
            return

        width, height = lc_scene.width, lc_scene.height
        self._border = _border_rect(scene, width, height)
        layer_name = depsgraph.view_layer.name
        passes = enabled_passes(depsgraph.view_layer)
        pass_names = ["Combined"] + [p.name for p in passes]
        self._passes = passes
        # (Cycles: an opaque film gives alpha 1 but for holdouts)
        self._opaque = not bool(getattr(scene.render, "film_transparent", False))
        # EXR header fields written with the final image (Cryptomatte manifests)
        self._stamp = cryptomatte_metadata(lc_scene, layer_name, enabled_passes(depsgraph.view_layer))
        n_lights = lc_scene.n_lights
        t_render = time.perf_counter()

        def progress(fraction, tile=None, result=None):
            self.update_progress(min(max(float(fraction), 0.0), 1.0))
            partial = result if result is not None else getattr(tile, "result", None)
            if tile is not None and partial is not None:
                self._write(partial, layer_name, pass_names, width, height,
                            (tile.x0, tile.y0, tile.x1, tile.y1))
            cut = _cut_mean(partial)
            self.update_stats("", _stats_line(n_lights, cut, time.perf_counter() - t_start,
                                              getattr(partial, "stats", None)))

        try:
            # material/light previews and icons: their own fast settings
            settings = preview_settings(props) if self.is_preview else make_settings(props)
            settings.aovs = aovs_needed(enabled_passes(depsgraph.view_layer))
            settings.mist = mist_settings(scene.world)
            self.update_stats("", _stats_line(n_lights, None, time.perf_counter() - t_start))
            region = {}
            if self._border != (0, 0, width, height):
                # Only the render region's pixels are rendered (no camera
                # ray, cut or shadow ray outside it).
                from lightcuts_core.camera import region_pixels
                region["pixels"] = region_pixels(*self._border)
            if motion is not None:
                # (the main export at the shutter's centre is not rendered:
                # let go, its arrays that no step shares are freed)
                exported = lc_scene = None
                result = core_render_motion(motion, settings, progress=progress, cancel=self.cancel_requested,
                                            **region)
            else:
                result = core_render(lc_scene, settings, progress=progress, cancel=self.cancel_requested,
                                     **region)
        except Exception as exc:
            traceback.print_exc()
            return self._fail(f"Render failed: {type(exc).__name__}: {exc}")
        elapsed = time.perf_counter() - t_start
        for message in getattr(result, "warnings", ()):
            self._report('WARNING', message)

        self._write(result, layer_name, pass_names, width, height, None)
        self._write_metadata()
        stats = result.stats
        cut = _cut_mean(result)
        if settings.indirect and not stats.vpls and not getattr(result, "cancelled", False):
            # (a render stopped in its VPL tracing has none either: not this warning)
            self._report('WARNING', "Indirect Light: no light particle hit a lit diffuse surface, "
                                    "so there are no VPLs and the image has direct light only")
        LAST_RENDER.update(result=result, stats=stats, cancelled=bool(getattr(result, "cancelled", False)),
                           times=EngineTimes(export=t_export, render=time.perf_counter() - t_render,
                                             blender_total=elapsed))
        self.update_progress(1.0)
        self.update_stats("", _stats_line(n_lights, cut, elapsed, stats)
                          + (" | cancelled" if LAST_RENDER["cancelled"] else ""))

    def _write_metadata(self):
        """The EXR header fields (Cryptomatte manifests) on the engine's
        render result, as Cycles writes them (``get_result``)."""
        stamp = getattr(self, "_stamp", None)
        if not stamp:
            return
        render_result = self.get_result()
        for key, value in stamp.items():
            render_result.stamp_data_add_field(key, value)

    def _fail(self, message: str):
        LAST_RENDER["error"] = message
        self._report('ERROR', message)
        if not self.is_preview:
            # (when the report does not reach Blender's render, as after a
            # pre-render bake, the frame Blender writes anyway is removed:
            # write_check.py)
            from .write_check import STATE
            STATE.render_failed = message
            self._blank_result()

    def _blank_result(self):
        """Begin and end a result over the frame, its pixels zero. Blender
        5.0.1 segfaults writing an OpenEXR still of a render that began no
        result (write_still, measured with a minimal RenderEngine whose
        render() returns: exit 139; PNG: a transparent frame, no crash),
        which it does when the engine's error report does not reach it
        (after the pre-render bake: write_check.py). So a failed render
        leaves a blank result; the frame is not kept (write_check.py removes
        it, lightcuts-render reports the frame FAILED)."""
        try:
            render_result = self.begin_result(0, 0, int(self.resolution_x), int(self.resolution_y))
            self.end_result(render_result)
        except (RuntimeError, ReferenceError, AttributeError) as exc:   # (nothing to write into)
            print(f"Lightcuts: no blank result for the failed render ({type(exc).__name__}: {exc})",
                  file=sys.stderr)

    def _write(self, result, layer_name, pass_names, width, height, region):
        """Write ``pass_names`` of a core result: a region (x0, y0, x1, y1,
        core top-down pixel bounds) or the whole frame, clipped to the render
        region (border) when there is one."""
        bx0, by0, bx1, by1 = getattr(self, "_border", None) or (0, 0, width, height)
        if region is None:
            region = (0, 0, width, height)
        x0, y0, x1, y1 = (int(v) for v in region)
        x0, y0, x1, y1 = max(x0, bx0), max(y0, by0), min(x1, bx1), min(y1, by1)
        w, h = x1 - x0, y1 - y0
        if w <= 0 or h <= 0:
            return
        # Result coordinates are relative to the render region's lower-left
        # corner, rows counting from the bottom.
        render_result = self.begin_result(x0 - bx0, by1 - y1, w, h, layer=layer_name)
        try:
            layer = render_result.layers[0]
            for name in pass_names:
                bpass = layer.passes.get(name) if hasattr(layer.passes, "get") else None
                if bpass is None:
                    bpass = next((p for p in layer.passes if p.name == name), None)
                if bpass is None:
                    continue
                pixels = pass_pixels(result, name, y0, y1, x0, x1, getattr(self, "_passes", ()),
                                     getattr(self, "_opaque", False))
                if pixels is None:
                    continue
                bpass.rect.foreach_set(pixels)
        finally:
            self.end_result(render_result)


def _border_rect(scene, width, height):
    """The render region (border) in the core's top-down pixel bounds
    (x0, y0, x1, y1), rounded as Blender does (truncation); the full frame
    without a border. Only the region is rendered and written (Blender's
    render result covers only the region, cropped or not)."""
    r = scene.render
    if not r.use_border:
        return (0, 0, width, height)
    x0, x1 = int(r.border_min_x * width), int(r.border_max_x * width)
    ymin, ymax = int(r.border_min_y * height), int(r.border_max_y * height)
    if x1 <= x0 or ymax <= ymin:
        return (0, 0, width, height)
    return (x0, height - ymax, x1, height - ymin)


def _cut_mean(result):
    if result is None:
        return None
    stats = getattr(result, "stats", None)
    if stats is not None and stats.tiles:   # (the final figures; partial results have none yet)
        return float(stats.cut_mean)
    cut = getattr(result, "cut_size", None)
    if cut is not None and cut.size and np.any(cut > 0):
        return float(cut[cut > 0].mean())
    return None


def _stats_line(n_lights, cut_mean, seconds, stats=None) -> str:
    """The status-bar line; with indirect light the VPL count and the share
    of the indirect light the clamp removed."""
    cut = "-" if cut_mean is None else f"{cut_mean:.0f}"
    lights = f"{n_lights} lights"
    if stats is not None and stats.vpls:
        lights += (f" + {stats.vpls} VPLs (clamp removes "
                   f"{100 * stats.vpl_clamped_energy:.1f}%"
                   f"{', compensated' if getattr(stats, 'vpl_compensation', 0) else ''})")
    return f"Lightcuts | {lights} | avg cut {cut} | {seconds:.1f} s"


def register():
    bpy.utils.register_class(LightcutsRenderEngine)


def unregister():
    bpy.utils.unregister_class(LightcutsRenderEngine)
