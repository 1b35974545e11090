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
    field: str  # attribute of lightcuts_core.render.RenderResult
    description: str


EXTRA_PASSES = (
    PassDef("Cut Size", "use_pass_cut_size", 1, "X", 'VALUE', "cut_size",
            "Number of light-tree nodes in each pixel's lightcut"),
    PassDef("Shadow Rays", "use_pass_shadow_rays", 1, "X", 'VALUE', "shadow_rays",
            "Shadow rays traced for each pixel"),
    PassDef("Error Bound", "use_pass_error_bound", 1, "X", 'VALUE', "error_bound",
            "Sum of the cut's error bounds relative to the pixel's estimate (capped at 1e6: "
            "no bound, e.g. on an emitter's own surface)"),
    PassDef("Direct", "use_pass_direct", 3, "RGB", 'COLOR', "direct",
            "Direct light (radiance, RGB; the world background included)"),
    PassDef("Indirect", "use_pass_indirect", 3, "RGB", 'COLOR', "indirect",
            "Indirect light from the virtual point lights (radiance, RGB; black without "
            "Indirect Light)"),
    PassDef("Block Size", "use_pass_block_size", 1, "X", 'VALUE', "block_size",
            "Side in pixels of the block whose cut each pixel used (1 = its own cut)"),
)


def enabled_passes(view_layer) -> list[PassDef]:
    """The extra passes switched on in this view layer's Lightcuts settings."""
    settings = getattr(view_layer, "lightcuts", None)
    if settings is None:
        return []
    return [p for p in EXTRA_PASSES if getattr(settings, p.prop, False)]


def pass_pixels(result, name: str, y0: int = 0, y1: int | None = None,
                x0: int = 0, x1: int | None = None) -> np.ndarray | None:
    """Pixels of one pass for a region of a core RenderResult, flipped to
    Blender's bottom-up rows and flattened (float32, C order). Region bounds
    are in the core's top-down pixel coordinates. None for an unknown pass."""
    if name == "Combined":
        rgb = result.radiance[y0:y1, x0:x1]
        alpha = getattr(result, "alpha", None)
        if alpha is None:
            alpha = np.ones(rgb.shape[:2], np.float32)
        else:
            alpha = alpha[y0:y1, x0:x1]
        out = np.empty(rgb.shape[:2] + (4,), np.float32)
        out[..., :3] = rgb
        out[..., 3] = alpha
    else:
        pdef = next((p for p in EXTRA_PASSES if p.name == name), None)
        if pdef is None:
            return None
        data = getattr(result, pdef.field, None)
        if data is None:
            return None
        out = np.asarray(data[y0:y1, x0:x1], np.float32)
        if pdef.field == "error_bound":  # finite: capped (lightcuts_core.output.ERROR_BOUND_CAP)
            from lightcuts_core.output import cap_error_bound
            out = cap_error_bound(out)
        if pdef.channels == 1 and out.ndim == 3:
            out = out[..., 0]
    return np.ascontiguousarray(out[::-1]).ravel()
