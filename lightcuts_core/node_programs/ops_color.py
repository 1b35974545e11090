"""Colour nodes: Mix (the blend modes), Invert, Gamma, Brightness/Contrast,
Hue/Saturation/Value, Separate / Combine Color in HSV and HSL, Color Ramp
and RGB / Vector / Float Curves (256-entry tables), Blackbody, Wavelength.

Follows Cycles' intern/cycles/kernel/svm/mix.h and color_util.h (svm_mix),
invert.h, gamma.h, brightness.h, hsv.h, sepcomb_color.h, ramp.h (linear
lookup, extrapolation), blackbody.h, wavelength.h.
"""

from __future__ import annotations

import numpy as np

from .. import blackbody as _blackbody
from ..wavelength import wavelength_rgb as _wavelength_rgb
from .op_table import _op
from .values import _f, _fract_d, _v


@_op("mix", 1)
def _mix(ctx, args, p):
    """params: data_type FLOAT | VECTOR | RGBA, blend (RGBA), clamp_factor,
    clamp_result, uniform (VECTOR: one factor). args: factor, a, b."""
    n = ctx.n
    dt = p["data_type"]
    if dt == "VECTOR" and not p.get("uniform", True):
        f = _v(args[0], n)
    else:
        f = _f(args[0], n)[:, None]
    if p.get("clamp_factor", True):
        f = np.clip(f, 0.0, 1.0)
    if dt == "FLOAT":
        a, b = _f(args[1], n)[:, None], _f(args[2], n)[:, None]
        return (a + (b - a) * f)[:, 0].astype(np.float32),
    a, b = _v(args[1], n), _v(args[2], n)
    if dt == "VECTOR":
        return (a + (b - a) * f).astype(np.float32),
    r = blend(p.get("blend", "MIX"), f, a, b)
    if p.get("clamp_result"):
        r = np.clip(r, 0.0, 1.0)
    return r.astype(np.float32),


def blend(mode, f, a, b):
    """Cycles' svm_mix (color_util.h) for the common blend modes."""
    with np.errstate(all="ignore"):
        if mode == "MIX": return a + (b - a) * f
        if mode == "ADD": return a + f * b
        if mode == "MULTIPLY": return a * (1 - f + f * b)
        if mode == "SUBTRACT": return a - f * b
        if mode == "SCREEN": return 1 - (1 - f + f * (1 - b)) * (1 - a)
        if mode == "DIVIDE": return np.where(b != 0, (1 - f) * a + f * a / np.where(b != 0, b, 1), a)
        if mode == "DIFFERENCE": return a + (np.abs(a - b) - a) * f
        if mode == "EXCLUSION": return np.maximum(a + (a + b - 2 * a * b - a) * f, 0)
        if mode == "DARKEN": return a + (np.minimum(a, b) - a) * f
        if mode == "LIGHTEN": return a + (np.maximum(a, b) - a) * f
        if mode == "OVERLAY":
            return np.where(a < 0.5, a * (1 - f + 2 * f * b), 1 - (1 - f + 2 * f * (1 - b)) * (1 - a))
        if mode == "LINEAR_LIGHT": return a + f * (2 * b - 1)
        if mode == "DODGE":
            # svm_mix_dodge: a != 0: tmp = 1 - f b; tmp <= 0: 1, else min(a / tmp, 1)
            tmp = 1 - f * b
            return np.where(a != 0, np.where(tmp <= 0, 1.0, np.minimum(a / np.where(tmp > 0, tmp, 1), 1)), a)
        if mode == "BURN":
            # svm_mix_burn: tmp = (1 - f) + f b; tmp <= 0: 0, else clamp(1 - (1 - a) / tmp, 0, 1)
            tmp = (1 - f) + f * b
            return np.where(tmp <= 0, 0.0, np.clip(1 - (1 - a) / np.where(tmp > 0, tmp, 1), 0, 1))
        if mode == "SOFT_LIGHT":
            # svm_mix_soft: scr = 1 - (1 - b)(1 - a); (1 - f) a + f ((1 - a) b a + a scr)
            scr = 1 - (1 - b) * (1 - a)
            return (1 - f) * a + f * ((1 - a) * b * a + a * scr)
        if mode in ("HUE", "SATURATION", "VALUE", "COLOR"):
            return _blend_hsv(mode, f, a, b)
    raise ValueError(f"mix: blend mode {mode} is not supported")


def _blend_hsv(mode, f, a, b):
    """Cycles' svm_mix_hue / _sat / _val / _color (color_util.h), (P,3):
    Hue takes b's hue (where b has saturation), Color its hue and
    saturation, both mixed by f; Saturation and Value mix a's saturation /
    value with b's (Saturation only where a has saturation)."""
    f = np.broadcast_to(np.asarray(f, np.float64), a.shape)[:, :1]
    h1, s1, v1 = _rgb_to_hsv(np.asarray(a, np.float64))
    h2, s2, v2 = _rgb_to_hsv(np.asarray(b, np.float64))
    g = f[:, 0]
    if mode == "HUE":
        return np.where((s2 != 0)[:, None], a + (_hsv_to_rgb(h2, s1, v1) - a) * f, a)
    if mode == "COLOR":
        return np.where((s2 != 0)[:, None], a + (_hsv_to_rgb(h2, s2, v1) - a) * f, a)
    if mode == "SATURATION":
        return np.where((s1 != 0)[:, None], _hsv_to_rgb(h1, (1 - g) * s1 + g * s2, v1), a)
    return _hsv_to_rgb(h1, s1, (1 - g) * v1 + g * v2)          # VALUE


BLEND_MODES = frozenset("MIX ADD MULTIPLY SUBTRACT SCREEN DIVIDE DIFFERENCE EXCLUSION DARKEN LIGHTEN "
                        "OVERLAY LINEAR_LIGHT DODGE BURN SOFT_LIGHT HUE SATURATION VALUE COLOR".split())


@_op("invert", 1)
def _invert(ctx, args, p):
    f = _f(args[0], ctx.n)[:, None]
    c = _v(args[1], ctx.n)
    return c + (1 - c - c) * f,


@_op("gamma", 1)
def _gamma(ctx, args, p):
    c = _v(args[0], ctx.n)
    g = _f(args[1], ctx.n)[:, None]
    with np.errstate(all="ignore"):
        # Cycles svm_math_gamma_color: gamma 0 is white; else c^gamma where c > 0
        out = np.where(c > 0, np.power(np.maximum(c, 1e-30), g), c)
        return np.where(g == 0, 1.0, out).astype(np.float32),


@_op("bright_contrast", 1)
def _bright_contrast(ctx, args, p):
    c = _v(args[0], ctx.n)
    bright = _f(args[1], ctx.n)[:, None]
    contrast = _f(args[2], ctx.n)[:, None]
    a = 1 + contrast
    b = bright - contrast * 0.5
    return np.maximum(a * c + b, 0).astype(np.float32),


def _rgb_to_hsv(c):
    r, g, b = c[:, 0], c[:, 1], c[:, 2]
    cmax = c.max(axis=1)
    cmin = c.min(axis=1)
    delta = cmax - cmin
    v = cmax
    s = np.where(cmax != 0, delta / np.where(cmax != 0, cmax, 1), 0)
    safe = np.where(delta != 0, delta, 1)
    cr, cg, cb = (cmax - r) / safe, (cmax - g) / safe, (cmax - b) / safe
    h = np.where(r == cmax, cb - cg, np.where(g == cmax, 2 + cr - cb, 4 + cg - cr)) / 6.0
    h = np.where(h < 0, h + 1, h)
    h = np.where(s != 0, h, 0)
    return h, s, v


def _hsv_to_rgb(h, s, v):
    h = np.where(h == 1, 0, h) * 6
    i = np.floor(h)
    f = h - i
    p_ = v * (1 - s)
    q = v * (1 - s * f)
    t = v * (1 - s * (1 - f))
    i = i.astype(int) % 6
    r = np.choose(i, [v, q, p_, p_, t, v])
    g = np.choose(i, [t, v, v, q, p_, p_])
    b = np.choose(i, [p_, p_, t, v, v, q])
    out = np.stack([r, g, b], axis=1)
    grey = (s == 0)[:, None]
    return np.where(grey, v[:, None], out)


@_op("hue_sat", 1)
def _hue_sat(ctx, args, p):
    n = ctx.n
    hue, sat, val, fac = (_f(a, n).astype(np.float64) for a in args[:4])
    c = _v(args[4], n).astype(np.float64)
    h, s, v = _rgb_to_hsv(c)
    h = _fract_d(h + hue + 0.5)
    s = np.clip(s * sat, 0, 1)            # Cycles svm_node_hsv: saturatef(s * sat)
    v = v * val
    out = _hsv_to_rgb(h, s, v)
    out = c + (out - c) * fac[:, None]
    return np.maximum(out, 0).astype(np.float32),


def _rgb_to_hsl(c):
    """Cycles' rgb_to_hsl (util/color.h): h, s, l (P,) of colours (P,3)."""
    r, g, b = c[:, 0], c[:, 1], c[:, 2]
    cmax, cmin = c.max(axis=1), c.min(axis=1)
    lum = np.minimum(1.0, (cmax + cmin) / 2)
    d = cmax - cmin
    grey = cmax == cmin
    safe = np.where(grey, 1.0, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        # s = l > 0.5 ? d / (2 - cmax - cmin) : d / (cmax + cmin)
        s = np.where(lum > 0.5, d / np.where(grey, 1.0, 2 - cmax - cmin), d / np.where(grey, 1.0, cmax + cmin))
    h = np.where(cmax == r, (g - b) / safe + np.where(g < b, 6.0, 0.0),
                 np.where(cmax == g, (b - r) / safe + 2, (r - g) / safe + 4))
    return np.where(grey, 0.0, h) / 6, np.where(grey, 0.0, s), lum


def _hsl_to_rgb(h, s, lum):
    """Cycles' hsl_to_rgb: n = clamp((|6h - 3| - 1, 2 - |6h - 2|, 2 - |6h - 4|), 0, 1);
    (n - 0.5) (1 - |2l - 1|) s + l."""
    n = np.clip(np.stack([np.abs(h * 6 - 3) - 1, 2 - np.abs(h * 6 - 2), 2 - np.abs(h * 6 - 4)], axis=1), 0, 1)
    chroma = (1 - np.abs(2 * lum - 1)) * s
    return (n - 0.5) * chroma[:, None] + lum[:, None]


@_op("color_mode", 1)
def _color_mode(ctx, args, p):
    """Combine / Separate Color in HSV or HSL mode (Cycles svm_combine_color /
    svm_separate_color). params mode HSV | HSL, to_rgb (Combine: the args'
    (h, s, v / l) -> RGB; Separate: RGB -> (h, s, v / l)). args (P,3)."""
    c = _v(args[0], ctx.n).astype(np.float64)
    hsv = p["mode"] == "HSV"
    if p["to_rgb"]:
        out = (_hsv_to_rgb if hsv else _hsl_to_rgb)(c[:, 0], c[:, 1], c[:, 2])
    else:
        out = np.stack((_rgb_to_hsv if hsv else _rgb_to_hsl)(c), axis=1)
    return out.astype(np.float32),


@_op("table", 1)
def _table(ctx, args, p):
    """A 256-entry lookup table, as Cycles bakes Color Ramp and RGB Curves
    (ramp.h: f clamped to [0, 1], linear between entries unless
    interpolate is False). params: table (K,4 or K,3) values; mode 'ramp'
    (args: fac; outputs colour, alpha in registers out, out+1 via
    'ramp_alpha') or 'curves' (args: fac, colour; per channel; range
    [min_x, max_x] the table spans, extrapolate past its ends: Cycles'
    RGB Curves)."""
    table = np.asarray(p["table"], np.float32)
    k = table.shape[0]
    interp = p.get("interpolate", True)

    def look(x, ch):
        x = np.clip(np.nan_to_num(x), 0.0, 1.0) * (k - 1)
        i = np.clip(x.astype(np.int64), 0, k - 1)
        t = (x - i).astype(np.float32)
        v0 = table[i, ch]
        if not interp:
            return v0
        v1 = table[np.minimum(i + 1, k - 1), ch]
        return v0 + (v1 - v0) * t

    if p["mode"] == "ramp":
        f = _f(args[0], ctx.n)
        out = np.stack([look(f, c) for c in range(table.shape[1])], axis=1)
        return out.astype(np.float32),
    fac = _f(args[0], ctx.n)[:, None]
    c = _v(args[1], ctx.n)
    lo, hi = p.get("range", (0.0, 1.0))
    x = (c - lo) / max(hi - lo, 1e-9)                      # Cycles svm_node_curves: relpos
    curved = np.stack([look(x[:, ch], ch) for ch in range(3)], axis=1)
    if p.get("extrapolate", False):
        # Cycles rgb_ramp_lookup(..., extrapolate): past an end t0 the end
        # segment goes on, t0 + (t0 - t_next) |x - end| (K - 1)
        first, last = table[0, :3], table[-1, :3]
        below = first + (first - table[1, :3]) * (-x) * (k - 1)
        above = last + (last - table[-2, :3]) * (x - 1) * (k - 1)
        curved = np.where(x < 0, below, np.where(x > 1, above, curved))
    return (c + (curved - c) * fac).astype(np.float32),


@_op("wavelength", 1)
def _wavelength(ctx, args, p):
    """Wavelength (svm_node_wavelength): the CIE 1931 colour of args[0] nm
    (lightcuts_core/wavelength.py)."""
    return _wavelength_rgb(_f(args[0], ctx.n)),


@_op("blackbody", 1)
def _blackbody_op(ctx, args, p):
    """Blackbody (svm_node_blackbody): args temperature (K) -> the colour of
    lightcuts_core.blackbody (Cycles' fit, scene linear Rec.709, >= 0)."""
    return _blackbody.blackbody_rgb(_f(args[0], ctx.n)).astype(np.float32),
