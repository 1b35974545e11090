"""Scene and view layer settings: ``scene.lightcuts``, ``view_layer.lightcuts``."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

from .passes import EXTRA_PASSES


class LightcutsRenderSettings(bpy.types.PropertyGroup):
    """Render settings of the Lightcuts engine (``scene.lightcuts``)."""

    error: FloatProperty(
        name="Error Threshold",
        description="Relative error allowed per light-tree node in a cut "
                    "(Walter et al. use 0.02: 2%)",
        default=0.02, min=0.0, max=1.0, soft_max=0.2, precision=3, step=0.1)
    max_cut: IntProperty(
        name="Max Cut",
        description="Maximum number of nodes in a pixel's lightcut",
        default=1000, min=1, soft_max=10000)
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
        default=1, min=1, soft_max=64)
    lens_samples: IntProperty(
        name="Lens Samples",
        description="With the camera's Depth of Field on: lens (aperture) samples traced for each "
                    "camera sample, each shaded with its own lightcut",
        default=16, min=1, soft_max=1024)
    seed: IntProperty(
        name="Seed",
        description="Seed of the light conversions and pixel samples",
        default=0, min=0)
    tile_size: IntProperty(
        name="Tile Size",
        description="Pixels per side of a render tile (progress and cancel happen between tiles)",
        default=64, min=4, soft_max=512)
    threads: IntProperty(
        name="Threads",
        description="Render threads (0 = all cores)",
        default=0, min=0, soft_max=64)
    use_processes: BoolProperty(
        name="Worker Processes",
        description="Refine the tiles in one worker process per thread (each its own Python, so "
                    "the cores do not wait for each other); each worker holds a copy of the scene "
                    "and its own BVH. Off: threads of Blender's process",
        default=True)
    # The seed's extensions (De Bodt & Dutre 2008, sec. 3).
    use_block_cuts: BoolProperty(
        name="Coherent Block Cuts",
        description="One cut per block of pixels, its error bounded for the whole block at "
                    "once; a block that is no longer coherent splits in 4 (every pixel still "
                    "shades every node of its cut with its own shadow rays)",
        default=True)
    block_size: EnumProperty(
        name="Block Size",
        description="Side of the largest block, in pixels",
        items=[(str(n), f"{n} px", f"{n} x {n} pixels") for n in (2, 4, 8, 16, 32)],
        default="4")
    use_visibility_grid: BoolProperty(
        name="Visibility Grid",
        description="Preprocess a view-independent grid of light clusters invisible from each "
                    "cell (sampled; cached on disk and reused for other cameras and frames while "
                    "geometry and lights stay put); invisible clusters get an error bound of 0",
        default=True)
    use_lower_bounds: BoolProperty(
        name="Lower Bounds",
        description="Prove light clusters fully visible by shaft culling and bound their error by "
                    "(upper - lower) bound; their sub-clusters need no shadow rays. Works with "
                    "per-pixel cuts (not with coherent block cuts)",
        default=False)
    # Indirect light (instant radiosity, Walter et al. 2005, sec. 6).
    use_indirect: BoolProperty(
        name="Indirect Light",
        description="Trace light particles from every light and deposit virtual point lights "
                    "(VPLs) at their diffuse bounces; the VPLs are cut like any other light",
        default=False)
    indirect_bounces: IntProperty(
        name="Bounces",
        description="Diffuse bounces of indirect light (Cycles' Light Paths > Diffuse)",
        default=4, min=1, soft_max=8, max=32)
    vpl_budget: IntProperty(
        name="VPL Budget",
        description="Virtual point lights to deposit (0 = 8 x the direct lights, at least 4,096)",
        default=0, min=0, soft_max=262144, max=4194304)
    vpl_clamp: FloatProperty(
        name="Clamp Distance",
        description="VPLs closer than this to a surface light it as if at this distance (removes "
                    "the bright blotches near VPLs at the cost of some energy in corners; the "
                    "removed share is reported). 0 = 2% of the scene's diagonal",
        default=0.0, min=0.0, soft_max=1.0, subtype='DISTANCE', unit='LENGTH', precision=3)
    block_split_cut: IntProperty(
        name="Split at Cut",
        description="A block still refining with this many nodes in its cut splits in 4",
        default=1000, min=1, soft_max=1000)
    block_coherence: FloatProperty(
        name="Coherence",
        description="A block still refining splits in 4 when its darkest pixel's estimate is "
                    "below this fraction of the block's mean (1: always split, 0: never)",
        default=0.8, min=0.0, max=1.0)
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
