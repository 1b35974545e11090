"""Images out through OpenImageIO: a multi-channel EXR (RGBA plus the
per-pixel statistics as named channels) and a tone-mapped 8-bit PNG.

Every file is written atomically: to a temporary file beside the target
(``.NAME.tmp-XXXX.ext``, same folder so the rename never crosses file
systems), re-opened and read back in full (a disk that filled up, a write
cut short, a file size limit: the read fails), and only then renamed over
the target with ``os.replace``. A failed write raises ``OutputError`` with
one clear message, leaves the previous file under the target name intact
and no temporary file behind. ``check_output_path`` finds what can be known
before rendering (a folder given as the file, an unknown extension, a folder
that cannot be created or written).

The ErrorBound channel is capped at ERROR_BOUND_CAP (see there), so every
channel written is finite.

OpenImageIO is imported here only, so the rest of the core (and the Blender
add-on, which writes through Blender) runs without it."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile

import numpy as np

from .shading import LUMINANCE64

# The Error Bound pass is the cut's summed error bound over the pixel's
# estimate: unbounded where the estimate is ~0 beside a node whose bound is
# not (a point inside a light cluster's box, an emitter's own surface). It
# is stored capped at this value (1e6 = 10^8 %: "no bound"), so no pass holds
# inf or NaN (inf and NaN propagate through every compositor node).
ERROR_BOUND_CAP = 1e6


class OutputError(RuntimeError):
    """An output file that cannot be written; the message names the file."""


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


def check_output_path(path: str | os.PathLike, extensions=(".exr",)) -> str:
    """The absolute path, after checking what can be known before a render:
    the extension is one of ``extensions``, the path is not a folder, its
    folder exists (created if needed) and is writable (a probe file is
    created and removed). Raises OutputError."""
    path = os.path.abspath(os.fspath(path))
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise OutputError(f"{path}: unknown output extension {ext or '(none)'!r}; "
                          f"expected {' or '.join(extensions)}")
    if os.path.isdir(path):
        raise OutputError(f"{path}: is a folder, expected a file name")
    check_folder_writable(os.path.dirname(path))
    return path


def check_folder_writable(folder: str) -> None:
    """Create ``folder`` if needed and check a file can be created in it
    (OutputError if not): os.access does not see read-only mounts or
    quotas, so a probe file is created and removed."""
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise OutputError(f"{folder}: exists and is not a folder")
    try:
        os.makedirs(folder, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".lightcuts-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write in this folder ({exc.strerror or exc})") from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yields a temporary path beside ``path`` with its extension; when the
    block ends without an exception the file is renamed over ``path``, else
    removed (the previous file stays). The block must verify what it wrote."""
    path = os.path.abspath(os.fspath(path))
    folder, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.tmp-", suffix=ext, dir=folder)
        os.close(fd)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        yield tmp
        try:
            os.chmod(tmp, 0o666 & ~_umask())  # (mkstemp's file is 0600)
            os.replace(tmp, path)
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    from .cache import current_umask
    return current_umask()


def can_read_back(path: str) -> bool:
    """True when OpenImageIO is importable and has a reader for the file's
    extension. Blender's writer makes formats the pinned OpenImageIO cannot
    read (JPEG 2000): a file of such a format cannot be verified, and is not
    reported as broken for it."""
    try:
        import OpenImageIO as oiio
    except ImportError:
        return False
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    readers = oiio.get_string_attribute("extension_list")       # "png:png;tiff:tif,tiff;..."
    return any(ext in entry.partition(":")[2].split(",") for entry in readers.split(";"))


def verify_image(path: str, width: int | None, height: int | None, nchannels: int | None = None,
                 target: str | None = None) -> None:
    """Re-open ``path`` and read every subimage's pixels: OutputError if the
    file cannot be read in full or has another size (a truncated write;
    width None: any size)."""
    oiio = _oiio()
    target = target or path
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OutputError(f"cannot write {target}: the file written does not read back "
                          f"({oiio.geterror().strip()})")
    try:
        spec = inp.spec()
        if ((width is not None and (spec.width, spec.height) != (width, height))
                or (nchannels and spec.nchannels != nchannels)):
            raise OutputError(f"cannot write {target}: the file written reads back as "
                              f"{spec.width}x{spec.height} with {spec.nchannels} channels")
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            # (subimage, miplevel, channels: the 3-argument form reads
            # the first part's pixels for every part)
            data = inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT)
            if data is None or inp.has_error:
                raise OutputError(f"cannot write {target}: the file written is incomplete "
                                  f"({inp.geterror().strip() or 'read failed'}; disk full?)")
            sub += 1
    finally:
        inp.close()


def copy_image(source: str | os.PathLike, path: str | os.PathLike) -> None:
    """Copy the image file ``source`` (e.g. one Blender's writer saved in a
    scratch folder) to ``path`` through a temporary file beside it, read
    back in full (verify_image: Blender says 'Saved' for a truncated file)
    before the rename: OutputError, the previous file at ``path`` intact,
    when the source or the copy is incomplete or cannot be written."""
    import shutil
    target = os.fspath(path)
    with atomic_path(target) as tmp:
        try:
            shutil.copyfile(source, tmp)
        except OSError as exc:
            raise OutputError(f"cannot write {target}: {exc.strerror or exc}") from None
        verify_image(tmp, None, None, target=target)


def _write_pixels(path: str, spec, pixels, target: str) -> None:
    oiio = _oiio()
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise OutputError(f"cannot write {target}: {oiio.geterror().strip()}")
    ok, error = True, ""
    try:
        ok = bool(out.open(path, spec)) and bool(out.write_image(pixels))
        error = out.geterror() if not ok else ""
    finally:
        closed = out.close()
    if not ok or closed is False:
        raise OutputError(f"cannot write {target}: {(error or out.geterror()).strip() or 'write failed'}")


def exr_planes(result) -> tuple[list, list]:
    """(channel names, (H,W) float32 planes) of a result as write_exr
    stores them; ErrorBound capped at ERROR_BOUND_CAP, every plane finite."""
    planes = [result.radiance[..., 0], result.radiance[..., 1], result.radiance[..., 2], result.alpha]
    names = ["R", "G", "B", "A"]
    for name, attr in STAT_CHANNELS.items():
        plane = getattr(result, attr, None)
        if plane is not None:
            if name == "ErrorBound":
                plane = cap_error_bound(plane)
            planes.append(plane)
            names.append(name)
    indirect = getattr(result, "indirect", None)
    if indirect is not None:  # the VPLs' part of RGB (settings.indirect)
        for c, ch in enumerate("RGB"):
            planes.append(indirect[..., c])
            names.append(f"Indirect.{ch}")
    emission = getattr(result, "emission", None)
    if emission is not None and emission.any():  # emitters seen by camera and specular rays
        for c, ch in enumerate("RGB"):
            planes.append(emission[..., c])
            names.append(f"Emission.{ch}")
    return names, planes


def cap_error_bound(plane: np.ndarray) -> np.ndarray:
    """The Error Bound pass as written: NaN and values above
    ERROR_BOUND_CAP (inf included) become ERROR_BOUND_CAP."""
    plane = np.asarray(plane, np.float32)
    return np.where(np.isnan(plane), np.float32(ERROR_BOUND_CAP),
                    np.minimum(plane, np.float32(ERROR_BOUND_CAP))).astype(np.float32)


def write_exr(path: str | os.PathLike, result) -> None:
    """RGBA + CutSize, ShadowRays, ErrorBound (capped, ERROR_BOUND_CAP) (+
    Indirect.RGB with indirect light, + Emission.RGB when emitters are seen)
    as float32 channels, and the image
    statistics as JSON in the 'lightcuts:stats' attribute. Atomic (see the
    module docstring); raises OutputError."""
    oiio = _oiio()
    h, w = result.alpha.shape
    names, planes = exr_planes(result)
    pixels = np.ascontiguousarray(np.stack(planes, axis=-1), np.float32)
    spec = oiio.ImageSpec(w, h, len(names), oiio.FLOAT)
    spec.channelnames = tuple(names)
    spec.alpha_channel = 3
    spec.attribute("compression", "zip")
    spec.attribute("lightcuts:stats", json.dumps(result.stats.as_dict(), sort_keys=True, default=str))
    target = os.path.abspath(os.fspath(path))
    with atomic_path(target) as tmp:
        _write_pixels(tmp, spec, pixels, target)
        verify_image(tmp, w, h, len(names), target=target)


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
            data = inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT)   # (as verify_image)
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
    x = np.clip(np.nan_to_num(radiance * (2.0 ** exposure), nan=0.0), 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (srgb * 255 + 0.5).astype(np.uint8)


def auto_exposure(radiance: np.ndarray) -> float:
    """Exposure (stops) that maps the 95th percentile luminance to 0.8."""
    lum = radiance @ LUMINANCE64
    positive = lum[lum > 0]
    if positive.size == 0:
        return 0.0
    return float(np.log2(0.8 / np.percentile(positive, 95)))


def write_png(path: str | os.PathLike, result, exposure: float | None = None) -> float:
    """Tone-mapped PNG; returns the exposure used (auto when None). Atomic
    (see the module docstring); raises OutputError."""
    oiio = _oiio()
    if exposure is None:
        exposure = auto_exposure(result.radiance)
    pixels = np.ascontiguousarray(tonemap(result.radiance, exposure))
    h, w = pixels.shape[:2]
    spec = oiio.ImageSpec(w, h, 3, oiio.UINT8)
    target = os.path.abspath(os.fspath(path))
    with atomic_path(target) as tmp:
        _write_pixels(tmp, spec, pixels, target)
        verify_image(tmp, w, h, 3, target=target)
    return exposure
