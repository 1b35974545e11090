"""Images out through OpenImageIO: a multi-channel EXR (RGBA plus the
per-pixel statistics as named channels) and a tone-mapped 8-bit PNG.

OpenImageIO is imported here only, so the rest of the core (and the Blender
add-on, which writes through Blender) runs without it."""

from __future__ import annotations

import json
import os

import numpy as np

# EXR channel name -> RenderResult attribute.
STAT_CHANNELS = {
    "CutSize": "cut_size",
    "ShadowRays": "shadow_rays",
    "ErrorBound": "error_bound",
    "BlockSize": "block_size",
}


def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # pragma: no cover - pinned dependency
        raise RuntimeError("OpenImageIO is needed to write images: pip install openimageio") from exc
    return oiio


def write_exr(path: str | os.PathLike, result) -> None:
    """RGBA + CutSize, ShadowRays, ErrorBound (+ Indirect.RGB with indirect
    light) as float32 channels, and the
    image statistics as JSON in the 'lightcuts:stats' attribute."""
    oiio = _oiio()
    h, w = result.alpha.shape
    planes = [result.radiance[..., 0], result.radiance[..., 1], result.radiance[..., 2], result.alpha]
    names = ["R", "G", "B", "A"]
    for name, attr in STAT_CHANNELS.items():
        plane = getattr(result, attr, None)
        if plane is not None:
            planes.append(plane)
            names.append(name)
    indirect = getattr(result, "indirect", None)
    if indirect is not None:  # the VPLs' part of RGB (settings.indirect)
        for c, ch in enumerate("RGB"):
            planes.append(indirect[..., c])
            names.append(f"Indirect.{ch}")
    pixels = np.ascontiguousarray(np.stack(planes, axis=-1), np.float32)
    spec = oiio.ImageSpec(w, h, len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    spec.alpha_channel = 3
    spec.attribute("compression", "zip")
    spec.attribute("lightcuts:stats", json.dumps(result.stats, sort_keys=True))
    out = oiio.ImageOutput.create(os.fspath(path))
    if out is None:
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    try:
        if not out.open(os.fspath(path), spec):
            raise RuntimeError(f"cannot write {path}: {out.geterror()}")
        if not out.write_image(pixels):
            raise RuntimeError(f"cannot write {path}: {out.geterror()}")
    finally:
        out.close()


def read_exr(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Channel name -> (H,W) float32 of every subimage (multi-part files
    included, e.g. Blender's multilayer EXR)."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(os.fspath(path))
    if inp is None:
        raise RuntimeError(f"cannot read {path}: {oiio.geterror()}")
    channels: dict[str, np.ndarray] = {}
    try:
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            data = inp.read_image(0, spec.nchannels, oiio.FLOAT)
            data = np.asarray(data).reshape(spec.height, spec.width, spec.nchannels)
            for c, name in enumerate(spec.channelnames):
                channels[name] = data[..., c].copy()
            sub += 1
    finally:
        inp.close()
    return channels


def tonemap(radiance: np.ndarray, exposure: float = 0.0) -> np.ndarray:
    """(H,W,3) linear radiance -> (H,W,3) uint8: exposure 2^exposure, clamp,
    sRGB transfer function (IEC 61966-2-1)."""
    x = np.clip(radiance * (2.0 ** exposure), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (srgb * 255 + 0.5).astype(np.uint8)


def auto_exposure(radiance: np.ndarray) -> float:
    """Exposure (stops) that maps the 95th percentile luminance to 0.8."""
    lum = radiance @ np.array([0.2126, 0.7152, 0.0722])
    positive = lum[lum > 0]
    if positive.size == 0:
        return 0.0
    return float(np.log2(0.8 / np.percentile(positive, 95)))


def write_png(path: str | os.PathLike, result, exposure: float | None = None) -> float:
    """Tone-mapped PNG; returns the exposure used (auto when None)."""
    oiio = _oiio()
    if exposure is None:
        exposure = auto_exposure(result.radiance)
    pixels = np.ascontiguousarray(tonemap(result.radiance, exposure))
    h, w = pixels.shape[:2]
    spec = oiio.ImageSpec(w, h, 3, oiio.UINT8)
    out = oiio.ImageOutput.create(os.fspath(path))
    if out is None:
        raise RuntimeError(f"cannot write {path}: {oiio.geterror()}")
    try:
        if not out.open(os.fspath(path), spec) or not out.write_image(pixels):
            raise RuntimeError(f"cannot write {path}: {out.geterror()}")
    finally:
        out.close()
    return exposure
