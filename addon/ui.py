"""Panels: Render Properties > Lightcuts, View Layer > Lightcuts Passes, and
Blender's own camera, light, material and world panels made available to the
engine (the way Blender's Hydra Storm add-on reuses them)."""

import bpy

from .engine import LightcutsRenderEngine
from .passes import EXTRA_PASSES, toggle_owner

ENGINE = LightcutsRenderEngine.bl_idname


class LightcutsPanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self):
        """self.layout with each property's label left of its value and no
        animation decorator (use_property_split, as Cycles' panels)."""
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        return layout


class LIGHTCUTS_RENDER_PT_settings(LightcutsPanel, bpy.types.Panel):
    bl_idname = "LIGHTCUTS_RENDER_PT_settings"
    bl_label = "Lightcuts"
    bl_context = "render"

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.lightcuts

        col = layout.column(align=True)
        col.prop(settings, "error")
        col.prop(settings, "max_cut")
        col.prop(settings, "error_floor")
        col = layout.column(align=True)
        col.prop(settings, "light_budget")
        col.prop(settings, "emission_budget")
        col = layout.column(align=True)
        col.prop(settings, "spp")
        sub = col.column(align=True)
        camera = context.scene.camera
        sub.active = bool(camera and camera.type == 'CAMERA' and camera.data.dof.use_dof)
        sub.prop(settings, "lens_samples")
        col.prop(settings, "glossy_samples")
        col.prop(settings, "seed")
        col = layout.column(align=True)
        col.prop(settings, "tile_size")
        col.prop(settings, "threads")
        col.prop(settings, "use_processes")
        col = layout.column(heading="Extensions", align=True)
        # (lower bounds work with per-pixel cuts: block cuts are off with
        # them, RenderSettings.resolve)
        sub = col.column(align=True)
        sub.active = not settings.use_lower_bounds
        sub.prop(settings, "use_block_cuts")
        sub = col.column(align=True)
        sub.active = settings.use_block_cuts and not settings.use_lower_bounds
        sub.prop(settings, "block_size")
        sub.prop(settings, "block_split_cut")
        sub.prop(settings, "block_coherence")
        col.prop(settings, "use_visibility_grid")
        sub = col.column(align=True)
        sub.active = settings.use_visibility_grid
        sub.prop(settings, "use_adaptive_grid")
        col.prop(settings, "use_lower_bounds")


class LIGHTCUTS_RENDER_PT_viewport(LightcutsPanel, bpy.types.Panel):
    """The viewport's own, faster settings (as Cycles' Sampling > Viewport)."""
    bl_idname = "LIGHTCUTS_RENDER_PT_viewport"
    bl_label = "Viewport"
    bl_context = "render"
    bl_parent_id = "LIGHTCUTS_RENDER_PT_settings"

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.lightcuts
        col = layout.column(align=True)
        col.prop(settings, "viewport_error", text="Error Threshold")
        col.prop(settings, "viewport_spp", text="Samples")
        col.prop(settings, "viewport_use_indirect", text="Indirect Light")


class LIGHTCUTS_RENDER_PT_indirect(LightcutsPanel, bpy.types.Panel):
    bl_idname = "LIGHTCUTS_RENDER_PT_indirect"
    bl_label = "Indirect Light"
    bl_context = "render"
    bl_parent_id = "LIGHTCUTS_RENDER_PT_settings"
    bl_options = {'DEFAULT_CLOSED'}

    def draw_header(self, context):
        self.layout.prop(context.scene.lightcuts, "use_indirect", text="")

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.lightcuts
        col = layout.column(align=True)
        col.active = settings.use_indirect
        col.prop(settings, "indirect_bounces")
        col.prop(settings, "vpl_budget")
        col.prop(settings, "vpl_clamp")
        col.prop(settings, "vpl_compensation")


class LIGHTCUTS_RENDER_PT_motion_blur(LightcutsPanel, bpy.types.Panel):
    """Render > Motion Blur (Blender's settings, as Cycles' panel shows
    them) and the Lightcuts Motion Steps (export/motion.py)."""
    bl_idname = "LIGHTCUTS_RENDER_PT_motion_blur"
    bl_label = "Motion Blur"
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    def draw_header(self, context):
        self.layout.prop(context.scene.render, "use_motion_blur", text="")

    def draw(self, context):
        layout = self.split_layout()
        rd = context.scene.render
        col = layout.column()
        col.active = rd.use_motion_blur
        col.prop(rd, "motion_blur_position", text="Position")
        col.prop(rd, "motion_blur_shutter")
        col.prop(context.scene.lightcuts, "motion_steps")


class LIGHTCUTS_RENDER_PT_motion_blur_curve(LightcutsPanel, bpy.types.Panel):
    bl_idname = "LIGHTCUTS_RENDER_PT_motion_blur_curve"
    bl_label = "Shutter Curve"
    bl_context = "render"
    bl_parent_id = "LIGHTCUTS_RENDER_PT_motion_blur"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        rd = context.scene.render
        layout = self.layout
        layout.active = rd.use_motion_blur
        layout.template_curve_mapping(rd, "motion_blur_shutter_curve")


class LIGHTCUTS_OBJECT_PT_motion_blur(LightcutsPanel, bpy.types.Panel):
    """Object Properties > Motion Blur: the object's (and a camera's) own
    Motion Blur and Deformation switches, Cycles' settings (ob.cycles),
    which the motion export honours (Deformation off only warns)."""
    bl_idname = "LIGHTCUTS_OBJECT_PT_motion_blur"
    bl_label = "Motion Blur"
    bl_context = "object"
    bl_options = {'DEFAULT_CLOSED'}

    @classmethod
    def poll(cls, context):
        ob = context.object
        return (super().poll(context) and ob is not None and getattr(ob, "cycles", None) is not None
                and ob.type in {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META', 'CAMERA'})

    def draw_header(self, context):
        rd = context.scene.render
        self.layout.active = rd.use_motion_blur
        self.layout.prop(context.object.cycles, "use_motion_blur", text="")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        ob = context.object
        layout.active = context.scene.render.use_motion_blur and ob.cycles.use_motion_blur
        if ob.type != 'CAMERA':
            layout.prop(ob.cycles, "use_deform_motion", text="Deformation")


class LIGHTCUTS_VIEWLAYER_PT_passes(LightcutsPanel, bpy.types.Panel):
    bl_idname = "LIGHTCUTS_VIEWLAYER_PT_passes"
    bl_label = "Lightcuts Passes"
    bl_context = "view_layer"

    def draw(self, context):
        layout = self.split_layout()
        col = layout.column(heading="Include", align=True)
        drawn = set()
        for p in EXTRA_PASSES:
            owner, attr = toggle_owner(context.view_layer, p)
            if owner is None or (p.prop in drawn):
                continue
            drawn.add(p.prop)
            text = "Denoising Data" if p.prop.endswith("denoising_store_passes") else p.name
            if p.name.startswith("Crypto"):
                text = f"Cryptomatte {p.name[6:-2]}"
            col.prop(owner, attr, text=text)


classes = (LIGHTCUTS_RENDER_PT_settings, LIGHTCUTS_RENDER_PT_viewport, LIGHTCUTS_RENDER_PT_indirect,
           LIGHTCUTS_RENDER_PT_motion_blur, LIGHTCUTS_RENDER_PT_motion_blur_curve, LIGHTCUTS_OBJECT_PT_motion_blur,
           LIGHTCUTS_VIEWLAYER_PT_passes)


# Built-in panels that apply to this engine. Those drawn for
# 'BLENDER_RENDER' (generic: output, format, colour management, camera lens,
# object data, ...) apply except the excluded ones; from EEVEE we borrow the
# light, material surface and world surface panels, whose settings
# (light type, colour, power, radius, shape, spot cone; the node tree) are
# exactly what the export reads.
EXCLUDE_PANELS = {
    'RENDER_PT_stamp',
    'RENDER_PT_post_processing',
    'RENDER_PT_simplify',
    'RENDER_PT_freestyle',
    'DATA_PT_light',  # only the type selector; DATA_PT_EEVEE_light has it all
    'DATA_PT_falloff_curve',
    'NODE_DATA_PT_light',
    'SCENE_PT_audio',
}
INCLUDE_EEVEE_PANELS = {
    'DATA_PT_EEVEE_light',
    'DATA_PT_spot',
    'MATERIAL_PT_preview',
    'EEVEE_MATERIAL_PT_context_material',
    'EEVEE_MATERIAL_PT_surface',
    'EEVEE_WORLD_PT_surface',
}


def _all_panel_classes():
    seen = set()
    stack = list(bpy.types.Panel.__subclasses__())
    while stack:
        cls = stack.pop()
        if cls in seen:
            continue
        seen.add(cls)
        stack.extend(cls.__subclasses__())
        yield cls


def get_panels():
    """Built-in panel classes to show for the Lightcuts engine."""
    for panel_cls in _all_panel_classes():
        compat = getattr(panel_cls, "COMPAT_ENGINES", None)
        if not isinstance(compat, set) or panel_cls in classes:
            continue
        name = panel_cls.__name__
        if ('BLENDER_RENDER' in compat and name not in EXCLUDE_PANELS) or (
                'BLENDER_EEVEE' in compat and name in INCLUDE_EEVEE_PANELS):
            yield panel_cls


_borrowed = []


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    for panel_cls in get_panels():
        if ENGINE not in panel_cls.COMPAT_ENGINES:
            panel_cls.COMPAT_ENGINES.add(ENGINE)
            _borrowed.append(panel_cls)


def unregister():
    while _borrowed:
        panel_cls = _borrowed.pop()
        panel_cls.COMPAT_ENGINES.discard(ENGINE)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
