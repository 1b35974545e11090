"""The render passes the engine writes, beside Combined.

One table drives pass registration (``update_render_passes``), the view
layer toggles (``properties.py``), the View Layer panel (``ui.py``) and the
pixel writing (``engine.py``).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class PassDef:
    name: str  # Blender pass name (appears on the Render Layers node)
    prop: str  # BoolProperty on view_layer.lightcuts
    channels: int
    chan_id: str
    kind: str  # 'VALUE' or 'COLOR'
    field: str  # attribute of lightcuts_core.render.RenderResult ("aovs.x": of its AOVImages)
    description: str
    # True: ``prop`` is Blender's own toggle on the view layer (a dotted
    # path, e.g. "use_pass_z", "cycles.denoising_store_passes"), as Cycles
    # uses it; False: a BoolProperty on view_layer.lightcuts.
    blender_toggle: bool = False
    aov: str = ""  # the core AOV it needs (lightcuts_core.aovs), "" for none
    first_channel: int = 0  # where its channels start in the field's last axis


SHADOW_CATCHER_PASS = "Shadow Catcher"

EXTRA_PASSES = (
    PassDef("Cut Size", "use_pass_cut_size", 1, "X", 'VALUE', "cut_size",
            "Light-tree nodes in the lightcuts of each pixel, summed over all its shading points "
            "(the camera hit and the points seen through mirrors, glass and alpha)"),
    PassDef("Shadow Rays", "use_pass_shadow_rays", 1, "X", 'VALUE', "shadow_rays",
            "Shadow rays traced for each pixel, summed over all its shading points"),
    PassDef("Error Bound", "use_pass_error_bound", 1, "X", 'VALUE', "error_bound",
            "Sum of the cuts' error bounds over all shading points of the pixel, relative to the "
            "pixel's estimate (capped at 1e6: no bound, e.g. on an emitter's own surface)"),
    PassDef("Direct", "use_pass_direct", 3, "RGB", 'COLOR', "direct",
            "Direct light at every shading point of the pixel (radiance, RGB; the world background "
            "included, emitters seen excluded: Combined = Direct + Indirect + Emission)"),
    PassDef("Emission", "use_pass_emission", 3, "RGB", 'COLOR', "emission",
            "Emissive surfaces and light shapes seen by camera rays and through mirrors, glass and "
            "alpha (radiance, RGB)"),
    PassDef("Indirect", "use_pass_indirect", 3, "RGB", 'COLOR', "indirect",
            "Indirect light from the virtual point lights (radiance, RGB; black without "
            "Indirect Light)"),
    PassDef("Block Size", "use_pass_block_size", 1, "X", 'VALUE', "block_size",
            "Side in pixels of the block whose cut each pixel used (1 = its own cut)"),
    # Blender's data passes, with Cycles' names and toggles (lightcuts_core.aovs)
    PassDef("Depth", "use_pass_z", 1, "Z", 'VALUE', "aovs.depth",
            "Distance along the camera's view axis (1e10 where nothing is hit)", True, "depth"),
    PassDef("Mist", "use_pass_mist", 1, "Z", 'VALUE', "aovs.mist",
            "World > Mist Pass: 0 at its start, 1 from start + depth on", True, "mist"),
    PassDef("Position", "use_pass_position", 3, "XYZ", 'VECTOR', "aovs.position",
            "World-space position of the camera hit", True, "position"),
    PassDef("Normal", "use_pass_normal", 3, "XYZ", 'VECTOR', "aovs.normal",
            "World-space shading normal", True, "normal"),
    PassDef("Object Index", "use_pass_object_index", 1, "X", 'VALUE', "aovs.object_index",
            "The object's pass index", True, "object_index"),
    PassDef("Material Index", "use_pass_material_index", 1, "X", 'VALUE', "aovs.material_index",
            "The material's pass index", True, "material_index"),
    PassDef("UV", "use_pass_uv", 3, "UVA", 'VECTOR', "aovs.uv",
            "The active render UV map at the camera hit (U, V; A = 1 where the mesh has a UV map)",
            True, "uv"),
    PassDef("Denoising Normal", "cycles.denoising_store_passes", 3, "XYZ", 'VECTOR', "aovs.denoising_normal",
            "Shading normal in camera space (the Denoise node's Normal)", True, "denoising_normal"),
    PassDef("Denoising Albedo", "cycles.denoising_store_passes", 3, "RGB", 'COLOR', "aovs.albedo",
            "Surface albedo (the Denoise node's Albedo)", True, "albedo"),
    # Cycles' Shadow Catcher pass (lightcuts_core.shadow_catcher): with it on,
    # Combined is the matte (the catchers transparent) and the pass the
    # factor the catchers' shadows multiply the backdrop by
    PassDef(SHADOW_CATCHER_PASS, "cycles.use_pass_shadow_catcher", 3, "RGB", 'COLOR', "shadow_catcher",
            "The shadow catchers' light with the objects' shadows over their light without them "
            "(1 where no catcher is seen); multiply the backdrop by it", True),
) + tuple(
    # Cryptomatte (lightcuts_core.cryptomatte): 6 ranks, 2 (ID, coverage) pairs per layer
    PassDef(f"Crypto{kind}{layer:02d}", f"use_pass_cryptomatte_{kind.lower()}", 4, "rgba", 'COLOR',
            f"aovs.crypto_{kind.lower()}", f"Cryptomatte {kind} ranks {2 * layer} and {2 * layer + 1}",
            True, f"crypto_{kind.lower()}", 4 * layer)
    for kind in ("Object", "Material") for layer in range(3))


def cryptomatte_metadata(scene_lc, view_layer_name: str, passes) -> dict:
    """The EXR header fields of the Cryptomatte layers among ``passes``
    (lightcuts_core.cryptomatte.metadata), for the exported scene."""
    from lightcuts_core.aovs import crypto_names
    from lightcuts_core.cryptomatte import metadata
    out = {}
    for aov in dict.fromkeys(p.aov for p in passes if p.aov.startswith("crypto_")):
        kind = "Object" if aov == "crypto_object" else "Material"
        out.update(metadata(f"{view_layer_name}.Crypto{kind}", crypto_names(scene_lc, aov)))
    return out


def toggle_owner(view_layer, pdef: PassDef):
    """(owner, attribute) of a pass's toggle on this view layer; owner None
    when it does not exist (e.g. the Cycles add-on is disabled)."""
    if pdef.blender_toggle:
        owner = view_layer
        *path, attr = pdef.prop.split(".")
        for part in path:
            owner = getattr(owner, part, None)
        return owner, attr
    return getattr(view_layer, "lightcuts", None), pdef.prop


def aovs_needed(passes) -> tuple:
    """The core AOV names (lightcuts_core.aovs) the passes need."""
    return tuple(dict.fromkeys(p.aov for p in passes if p.aov))


# World > Mist Pass falloff -> exponent (Cycles' film mist_falloff)
MIST_FALLOFF = {'QUADRATIC': 2.0, 'LINEAR': 1.0, 'INVERSE_QUADRATIC': 0.5}


def mist_settings(world):
    """lightcuts_core.aovs.MistSettings of a world's Mist Pass settings
    (Blender's defaults without a world)."""
    from lightcuts_core.aovs import MistSettings
    mist = getattr(world, "mist_settings", None)
    if mist is None:
        return MistSettings()
    return MistSettings(float(mist.start), float(mist.depth), MIST_FALLOFF.get(mist.falloff, 2.0))


# Light groups (View Layer > Light Groups): one Combined_<group> pass each,
# as Cycles names them (RenderResult.light_groups[..., index, :]).
LIGHT_GROUP_PREFIX = "Combined_"


def light_group_passes(view_layer) -> list[PassDef]:
    """A PassDef per light group of the view layer, in its order (the
    exported Scene's light_group_names)."""
    return [PassDef(LIGHT_GROUP_PREFIX + g.name, "", 3, "RGB", 'COLOR', "light_groups",
                    f"The light of light group '{g.name}'", first_channel=i)
            for i, g in enumerate(getattr(view_layer, "lightgroups", ()))]


def enabled_passes(view_layer) -> list[PassDef]:
    """The extra passes switched on in this view layer's Lightcuts settings,
    and its light groups' passes."""
    out = []
    for p in EXTRA_PASSES:
        owner, attr = toggle_owner(view_layer, p)
        if owner is not None and getattr(owner, attr, False):
            out.append(p)
    return out + light_group_passes(view_layer)


def _combined_alpha(result, y0, y1, x0, x1, opaque: bool) -> np.ndarray:
    """(h,w) Combined's alpha of a region: the coverage, or (opaque film) 1
    but where holdouts leave the pixel transparent."""
    shape = result.radiance[y0:y1, x0:x1].shape[:2]
    alpha = getattr(result, "alpha", None)
    holdout = getattr(result, "holdout", None)
    if opaque:
        return np.ones(shape, np.float32) if holdout is None else 1 - holdout[y0:y1, x0:x1]
    return np.ones(shape, np.float32) if alpha is None else alpha[y0:y1, x0:x1]


def _catcher_region(images, y0, y1, x0, x1):
    """shadow_catcher.CatcherImages of a region."""
    import dataclasses as _dc
    return type(images)(**{f.name: getattr(images, f.name)[y0:y1, x0:x1] for f in _dc.fields(images)})


def pass_pixels(result, name: str, y0: int = 0, y1: int | None = None,
                x0: int = 0, x1: int | None = None, passes=(), opaque: bool = False) -> np.ndarray | None:
    """Pixels of one pass for a region of a core RenderResult, flipped to
    Blender's bottom-up rows and flattened (float32, C order). Region bounds
    are in the core's top-down pixel coordinates. None for an unknown pass.
    opaque (the film is not transparent): Combined's alpha is Cycles', 1
    but where holdouts leave the pixel transparent (RenderResult.holdout)."""
    caught = getattr(result, "shadow_catcher", None)
    if name == "Combined":
        rgb = result.radiance[y0:y1, x0:x1]
        alpha = _combined_alpha(result, y0, y1, x0, x1, opaque)
        if caught is not None:
            # Shadow catchers (lightcuts_core.shadow_catcher): the matte, the
            # shadows as alpha unless the Shadow Catcher pass is on (Cycles)
            from lightcuts_core import shadow_catcher
            images = _catcher_region(caught, y0, y1, x0, x1)
            if any(p.name == SHADOW_CATCHER_PASS for p in passes):
                rgb, alpha = shadow_catcher.matte(rgb, alpha, images)
            else:
                out = shadow_catcher.approximate(rgb, alpha, images, opaque)
                return np.ascontiguousarray(out[::-1]).ravel()
        out = np.empty(rgb.shape[:2] + (4,), np.float32)
        out[..., :3] = rgb
        out[..., 3] = alpha
    elif name == SHADOW_CATCHER_PASS:
        shape = result.radiance[y0:y1, x0:x1].shape
        if caught is None:   # (no catcher seen: 1, as Cycles)
            out = np.ones(shape, np.float32)
        else:
            from lightcuts_core.shadow_catcher import shadow_catcher_pass
            out = shadow_catcher_pass(_catcher_region(caught, y0, y1, x0, x1),
                                      _combined_alpha(result, y0, y1, x0, x1, opaque))
    else:
        pdef = next((p for p in tuple(passes) + EXTRA_PASSES if p.name == name), None)
        if pdef is None:
            return None
        if pdef.field == "light_groups":   # (H,W,G,3): group first_channel
            groups = getattr(result, "light_groups", None)
            if groups is None or pdef.first_channel >= groups.shape[2]:
                return None
            out = np.asarray(groups[y0:y1, x0:x1, pdef.first_channel], np.float32)
            return np.ascontiguousarray(out[::-1]).ravel()
        data = result
        for part in pdef.field.split("."):
            data = getattr(data, part, None)
        if data is None:
            return None
        out = np.asarray(data[y0:y1, x0:x1], np.float32)
        if pdef.field == "error_bound":  # finite: capped (lightcuts_core.output.ERROR_BOUND_CAP)
            from lightcuts_core.output import cap_error_bound
            out = cap_error_bound(out)
        if out.ndim == 3:
            out = out[..., pdef.first_channel:pdef.first_channel + pdef.channels]
            if pdef.channels == 1:
                out = out[..., 0]
    return np.ascontiguousarray(out[::-1]).ravel()
