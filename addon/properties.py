"""Scene and view layer settings: ``scene.lightcuts``, ``view_layer.lightcuts``.

The render settings' defaults and hard ranges are the core's
(lightcuts_core.settings.RenderSettings, through ``_core``); soft ranges
and the light budgets (export settings) are the add-on's own."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

from lightcuts_core.settings import RenderSettings

from .passes import EXTRA_PASSES


def _core(name, **extra):
    """default, min and max of the core's setting ``name`` (None: no bound),
    as property keywords, with the add-on's ``extra`` ones."""
    lo, hi = RenderSettings.limits(name)
    default = RenderSettings.default(name)
    out = {"default": 0 if default is None else default}
    if lo is not None:
        out["min"] = lo
    if hi is not None:
        out["max"] = hi
    return {**out, **extra}


class LightcutsRenderSettings(bpy.types.PropertyGroup):
    """Render settings of the Lightcuts engine (``scene.lightcuts``)."""

    error: FloatProperty(
        name="Error Threshold",
        description="Relative error allowed per light-tree node in a cut "
                    "(Walter et al. use 0.02: 2%)",
        **_core("error", soft_max=0.2, precision=3, step=0.1))
    max_cut: IntProperty(
        name="Max Cut",
        description="Maximum number of nodes in a pixel's lightcut",
        **_core("max_cut", soft_max=10000))
    error_floor: FloatProperty(
        name="Error Floor",
        description="Black pixels stop refining: a cut's error may reach Error x this fraction of "
                    "the frame's white (the luminance automatic exposure shows as white) instead of "
                    "Error x the pixel; pixels brighter than this keep the relative error (0: off)",
        **_core("error_floor", soft_max=0.1, precision=4, step=0.01))
    light_budget: IntProperty(
        name="Light Budget",
        description="How many point lights area lights, suns and the world are "
                    "converted into (in total for the lights; the world gets the "
                    "same budget of directional lights)",
        default=4096, min=1, soft_max=65536)
    emission_budget: IntProperty(
        name="Emission Lights",
        description="How many points emissive surfaces (Emission shader, Principled "
                    "emission) are converted into (each a pair of oriented lights, "
                    "at least one per emissive triangle)",
        default=1024, min=1, soft_max=65536)
    spp: IntProperty(
        name="Samples",
        description="Camera samples per pixel",
        **_core("spp", soft_max=64))
    lens_samples: IntProperty(
        name="Lens Samples",
        description="With the camera's Depth of Field on: lens (aperture) samples traced for each "
                    "camera sample, each shaded with its own lightcut",
        **_core("lens_samples", soft_max=1024))
    motion_steps: IntProperty(
        name="Motion Steps",
        description="With Motion Blur on: the shutter times at which the scene is exported and every "
                    "camera sample shaded (each its own geometry and lightcut); more steps, smoother "
                    "blur of fast motion, each step costs a full render",
        **_core("motion_steps", soft_max=128))
    glossy_samples: IntProperty(
        name="Glossy Samples",
        description="Reflection rays sampled from each rough glossy lobe (GGX rougher than a mirror) at a "
                    "path's first glossy bounce, their hits shaded by Lightcuts: the glossy indirect light "
                    "that Cycles' Glossy bounces (Light Paths) include; later bounces take one ray each. "
                    "0: the lobes are lit by the lights alone",
        **_core("glossy_samples", soft_max=64))
    seed: IntProperty(
        name="Seed",
        description="Seed of the light conversions and pixel samples",
        **_core("seed"))
    tile_size: IntProperty(
        name="Tile Size",
        description="Pixels per side of a render tile (progress and cancel happen between tiles)",
        **_core("tile_size", soft_min=4, soft_max=512))
    threads: IntProperty(
        name="Threads",
        description="Render threads (0 = all cores)",
        **_core("threads", soft_max=64))
    use_processes: BoolProperty(
        name="Worker Processes",
        description="Refine the tiles in one worker process per thread (each its own Python, so "
                    "the cores do not wait for each other); each worker holds a copy of the scene "
                    "and its own BVH. Off: threads of Blender's process",
        **_core("processes"))
    # The extensions of De Bodt & Dutre 2008, sec. 3.
    use_block_cuts: BoolProperty(
        name="Coherent Block Cuts",
        description="One cut per block of pixels, its error bounded for the whole block at "
                    "once; a block that is no longer coherent splits in 4 (every pixel still "
                    "shades every node of its cut with its own shadow rays). Off while Lower Bounds "
                    "are on (they work with per-pixel cuts)",
        **_core("block_cuts"))
    block_size: EnumProperty(
        name="Block Size",
        description="Side of the largest block, in pixels",
        items=[(str(n), f"{n} px", f"{n} x {n} pixels") for n in (2, 4, 8, 16, 32)],
        default=str(RenderSettings.default("block_size")))
    use_visibility_grid: BoolProperty(
        name="Visibility Grid",
        description="Preprocess a view-independent grid of light clusters invisible from each "
                    "cell (sampled; cached on disk and reused for other cameras and frames while "
                    "geometry and lights stay put); invisible clusters get an error bound of 0",
        **_core("visibility_grid"))
    use_adaptive_grid: BoolProperty(
        name="Adaptive Grid",
        description="Build only the grid cells this frame's shading points fall in, and only those "
                    "that a short pilot measures to save more render time than they cost (none where "
                    "few shadow rays are blocked); cached per cell for other cameras and frames. Off: "
                    "the whole grid before the first pixel (pays off over many frames of a still scene)",
        **_core("visibility_grid_adaptive"))
    use_lower_bounds: BoolProperty(
        name="Lower Bounds",
        description="Prove light clusters fully visible by shaft culling and bound their error by "
                    "(upper - lower) bound; their sub-clusters need no shadow rays. Works with "
                    "per-pixel cuts: Coherent Block Cuts are off while it is on",
        **_core("lower_bounds"))
    # Indirect light (instant radiosity, Walter et al. 2005, sec. 6).
    use_indirect: BoolProperty(
        name="Indirect Light",
        description="Trace light particles from every light and deposit virtual point lights "
                    "(VPLs) at their diffuse bounces; the VPLs are cut like any other light",
        **_core("indirect"))
    indirect_bounces: IntProperty(
        name="Bounces",
        description="Diffuse bounces of indirect light (Cycles' Light Paths > Diffuse)",
        **_core("indirect_bounces", soft_max=8))
    vpl_budget: IntProperty(
        name="VPL Budget",
        description="Virtual point lights to deposit (0 = 8 x the direct lights, at least 4,096)",
        **_core("vpl_count", soft_max=262144))
    vpl_clamp: FloatProperty(
        name="Clamp Distance",
        description="VPLs closer than this to a surface light it as if at this distance (removes "
                    "the bright blotches near VPLs at the cost of some energy in corners; the "
                    "removed share is reported). 0 = 2% of the scene's diagonal",
        subtype='DISTANCE', unit='LENGTH', **_core("vpl_clamp", soft_max=1.0, precision=3))
    vpl_compensation: IntProperty(
        name="Clamp Compensation",
        description="Rays per shading point that gather back, from surfaces closer than the clamp "
                    "distance, the light the clamp removes (Kollig & Keller 2004); 0 = none",
        **_core("vpl_compensation", soft_max=16))
    block_split_cut: IntProperty(
        name="Split at Cut",
        description="A block still refining with this many nodes in its cut splits in 4",
        **_core("block_split_cut", soft_max=1000))
    block_coherence: FloatProperty(
        name="Coherence",
        description="A block still refining splits in 4 when its darkest pixel's estimate is "
                    "below this fraction of the block's mean (1: always split, 0: never)",
        **_core("block_coherence"))
    # The 3D viewport's Rendered shading and the material/light previews
    # (viewport.py): faster than F12, as Cycles' viewport samples are.
    viewport_error: FloatProperty(
        name="Viewport Error",
        description="Error threshold of the viewport's Rendered shading and of material and light "
                    "previews (larger than the render's: faster, coarser)",
        default=0.05, min=0.0, max=1.0, soft_max=0.2, precision=3, step=0.1)
    viewport_spp: IntProperty(
        name="Viewport Samples",
        description="Camera samples per pixel in the viewport's Rendered shading",
        default=1, min=1, soft_max=16)
    viewport_use_indirect: BoolProperty(
        name="Viewport Indirect Light",
        description="Indirect light (VPLs) in the viewport's Rendered shading as well (slower to "
                    "update: the VPLs are traced again after every light or material change)",
        default=False)

    # The settings' version the file was saved with (version_update.py).
    data_version: IntProperty(
        name="Settings Version", description="Version of these settings when the file was saved",
        default=0, min=0, options={'HIDDEN'})

    @classmethod
    def register(cls):
        bpy.types.Scene.lightcuts = PointerProperty(
            name="Lightcuts", description="Lightcuts render settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Scene.lightcuts


def _update_passes(self, context):
    """Re-register the passes so the compositor's Render Layers node shows them."""
    scene = self.id_data  # the Scene owning the view layer
    me = self.as_pointer()
    for view_layer in getattr(scene, "view_layers", ()):
        if view_layer.lightcuts.as_pointer() == me:
            view_layer.update_render_passes()
            return
    if getattr(context, "view_layer", None) is not None:
        context.view_layer.update_render_passes()


def _pass_annotations():
    return {
        p.prop: BoolProperty(name=p.name, description=p.description,
                             default=False, update=_update_passes)
        for p in EXTRA_PASSES if not p.blender_toggle
    }


LightcutsViewLayerSettings = type(
    "LightcutsViewLayerSettings",
    (bpy.types.PropertyGroup,),
    {
        "__doc__": "Lightcuts render passes of a view layer (``view_layer.lightcuts``)",
        "__annotations__": _pass_annotations(),
    },
)


classes = (LightcutsRenderSettings, LightcutsViewLayerSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.ViewLayer.lightcuts = PointerProperty(
        name="Lightcuts", description="Lightcuts render passes",
        type=LightcutsViewLayerSettings)


def unregister():
    del bpy.types.ViewLayer.lightcuts
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
