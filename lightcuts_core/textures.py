"""Image textures: float pixel arrays read once, a mip-map pyramid, and
vectorised lookups.

An ``ImageTexture`` holds linear RGBA pixels ``(H,W,4) float32`` (row 0 at
the image's **bottom**, as Blender's ``Image.pixels`` and UV v = 0) and the
pyramid of box-filtered halvings built once from them (Williams 1983).
``lookup(tex, uv, footprint, interpolation, extension)`` returns ``(P,4)``
colours at P points:

- ``uv (P,2)``: texture coordinates, texel centres at ``(i + 0.5) / W``
  (Cycles' convention: bilinear weights from ``u W - 0.5``).
- ``footprint (P,)`` or None: the width of each lookup's footprint in UV
  units. The level is ``log2(footprint * max(W, H))`` and two levels are
  blended (trilinear); below one texel (magnified), level 0, which is
  exactly Cycles' own unfiltered lookup. None: level 0 everywhere.
- ``interpolation``: ``"Linear"`` (bilinear), ``"Closest"`` (nearest);
  ``"Cubic"`` and ``"Smart"`` are looked up as ``"Linear"`` (the add-on
  warns).
- ``extension``: ``"REPEAT"`` (wrap), ``"EXTEND"`` (clamp to the edge),
  ``"CLIP"`` (transparent black outside [0,1]^2), ``"MIRROR"``.

Colour spaces: pixels are linear, except for ``srgb`` textures (8-bit
sRGB images), whose pixels hold the sRGB-encoded values: they are
interpolated as such and converted to linear after the lookup, as Cycles
does with the byte images it keeps compressed
(``NODE_IMAGE_COMPRESS_AS_SRGB``). The add-on converts other colour spaces
when it reads the pixels and keeps Non-Color data as it is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")
INTERPOLATIONS = ("Linear", "Closest", "Cubic", "Smart")


@dataclasses.dataclass
class ImageTexture:
    """pixels (H,W,4) float32 linear RGBA; levels: the mip pyramid, level 0
    = pixels, each next level half the size (at least 1 x 1), built on the
    first lookup that needs it (an export never pays for it)."""

    name: str
    pixels: np.ndarray
    srgb: bool = False
    levels: list = dataclasses.field(default_factory=list)

    def __post_init__(self):
        px = np.ascontiguousarray(self.pixels, np.float32)
        if px.ndim != 3 or px.shape[2] != 4 or px.shape[0] < 1 or px.shape[1] < 1:
            raise ValueError(f"texture '{self.name}': pixels must be (H,W,4), got {px.shape}")
        self.pixels = px

    def pyramid(self) -> list:
        if not self.levels:
            self.levels = build_pyramid(self.pixels)
        return self.levels

    def packed(self) -> "PackedPyramid":
        """The pyramid's levels in one array (built with the pyramid)."""
        packed = self.__dict__.get("_packed")
        if packed is None:
            packed = PackedPyramid.of(self.pyramid())
            self.__dict__["_packed"] = packed
        return packed

    def __getstate__(self):
        # the pyramid is rebuilt where it is needed, not pickled
        return {"name": self.name, "pixels": self.pixels, "srgb": self.srgb, "levels": []}

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])


def build_pyramid(pixels: np.ndarray) -> list:
    """Mip levels of (H,W,4) pixels: each level the 2x2 box average of the
    previous one (an odd last row or column is folded into its neighbour)."""
    levels = [pixels]
    cur = pixels
    while cur.shape[0] > 1 or cur.shape[1] > 1:
        h, w = cur.shape[:2]
        if h > 1:
            even = cur[: h // 2 * 2]
            nxt = 0.5 * (even[0::2] + even[1::2])
            if h % 2:
                nxt[-1] = (2 * nxt[-1] + cur[-1]) / 3.0
            cur = nxt
        if w > 1:
            even = cur[:, : w // 2 * 2]
            nxt = 0.5 * (even[:, 0::2] + even[:, 1::2])
            if w % 2:
                nxt[:, -1] = (2 * nxt[:, -1] + cur[:, -1]) / 3.0
            cur = nxt
        levels.append(np.ascontiguousarray(cur, np.float32))
    return levels


@dataclasses.dataclass
class PackedPyramid:
    """Every mip level's texels in one (sum of H_k W_k, 4) float32 array, so
    that one gather serves points at different levels: level k's texel
    (x, y) is row offset[k] + y width[k] + x."""

    flat: np.ndarray       # (N,4) float32
    offset: np.ndarray     # (L,) int64 first row of each level
    width: np.ndarray      # (L,) int64
    height: np.ndarray     # (L,) int64

    @staticmethod
    def of(levels: list) -> "PackedPyramid":
        sizes = [lv.shape[0] * lv.shape[1] for lv in levels]
        return PackedPyramid(
            flat=np.ascontiguousarray(np.concatenate([lv.reshape(-1, 4) for lv in levels]), np.float32),
            offset=np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
            width=np.array([lv.shape[1] for lv in levels], np.int64),
            height=np.array([lv.shape[0] for lv in levels], np.int64))


def _wrap(i: np.ndarray, n, extension: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Texel indices i (any int array) -> valid indices in [0, n) and, for
    CLIP, a mask of the texels inside; n an int or an array like i."""
    if extension == "REPEAT":
        return np.mod(i, n), None
    if extension == "MIRROR":
        period = 2 * n
        m = np.mod(i, period)
        return np.where(m >= n, period - 1 - m, m), None
    inside = (i >= 0) & (i < n) if extension == "CLIP" else None
    return np.clip(i, 0, n - 1), inside


def _lookup_level(img: np.ndarray, u: np.ndarray, v: np.ndarray, interpolation: str,
                  extension: str, size=None, offset=0) -> np.ndarray:
    """(P,4) lookups of one level at texture coordinates u, v (P,) float64.
    img (H,W,4) one level, or with ``size`` = (w (P,), h (P,)) int64 and
    ``offset`` (P,) the PackedPyramid.flat rows of each point's own level."""
    if size is None:
        h, w = img.shape[:2]
        flat = img.reshape(-1, 4)
    else:
        (w, h), flat = size, img
    x = u * w
    y = v * h
    if interpolation == "Closest":
        ix, inx = _wrap(np.floor(x).astype(np.int64), w, extension)
        iy, iny = _wrap(np.floor(y).astype(np.int64), h, extension)
        out = np.take(flat, iy * w + ix + offset, axis=0)
        if inx is not None:
            out = out * (inx & iny)[:, None]
        return out
    # bilinear: texel centres at (i + 0.5)
    x -= 0.5
    y -= 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)[:, None]
    fy = (y - y0).astype(np.float32)[:, None]
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    ix0, inx0 = _wrap(x0, w, extension)
    ix1, inx1 = _wrap(x0 + 1, w, extension)
    iy0, iny0 = _wrap(y0, h, extension)
    iy1, iny1 = _wrap(y0 + 1, h, extension)
    row0 = iy0 * w + offset
    row1 = iy1 * w + offset
    c00 = np.take(flat, row0 + ix0, axis=0)
    c10 = np.take(flat, row0 + ix1, axis=0)
    c01 = np.take(flat, row1 + ix0, axis=0)
    c11 = np.take(flat, row1 + ix1, axis=0)
    if inx0 is not None:
        c00 = c00 * (inx0 & iny0)[:, None]
        c10 = c10 * (inx1 & iny0)[:, None]
        c01 = c01 * (inx0 & iny1)[:, None]
        c11 = c11 * (inx1 & iny1)[:, None]
    top = c00 + (c10 - c00) * fx
    bottom = c01 + (c11 - c01) * fx
    return top + (bottom - top) * fy


def lookup(tex: ImageTexture, uv: np.ndarray, footprint: np.ndarray | None = None,
           interpolation: str = "Linear", extension: str = "REPEAT") -> np.ndarray:
    """(P,4) float32 RGBA of ``tex`` at ``uv (P,2)``; see the module docstring."""
    uv = np.asarray(uv, np.float64)
    p = uv.shape[0]
    if p == 0:
        return np.zeros((0, 4), np.float32)
    u = uv[:, 0].copy()
    v = uv[:, 1].copy()
    bad = ~(np.isfinite(u) & np.isfinite(v))
    if bad.any():
        u[bad] = 0.0
        v[bad] = 0.0
    size = max(tex.width, tex.height)
    fp = None if footprint is None else np.asarray(footprint, np.float64) * size
    if fp is None or size == 1 or not np.any(fp > 1.0):
        out = _lookup_level(tex.pixels, u, v, interpolation, extension)
    else:
        pyr = tex.packed()
        n_levels = pyr.width.shape[0]
        level = np.log2(np.maximum(fp, 1.0))           # 0 when magnified (footprint < 1 texel)
        level = np.clip(level, 0, n_levels - 1)
        lo = np.floor(level).astype(np.int64)
        frac = (level - lo).astype(np.float32)
        # every point at its own level lo in one gather (PackedPyramid), then
        # level lo + 1 for the points between two levels (trilinear):
        # a + (b - a) f
        out = _lookup_level(pyr.flat, u, v, interpolation, extension,
                            (np.take(pyr.width, lo), np.take(pyr.height, lo)), np.take(pyr.offset, lo))
        b_rows = np.flatnonzero(frac > 0)                # (lo + 1 exists: level < n_levels - 1 there)
        if b_rows.size:
            hi = lo[b_rows] + 1
            b = _lookup_level(pyr.flat, u[b_rows], v[b_rows], interpolation, extension,
                              (np.take(pyr.width, hi), np.take(pyr.height, hi)), np.take(pyr.offset, hi))
            a = out[b_rows]
            a += (b - a) * frac[b_rows, None]
            out[b_rows] = a
    if bad.any():
        out[bad] = 0.0
    if tex.srgb:
        rgb = np.maximum(out[:, :3], 0)
        out[:, :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return out.astype(np.float32, copy=False)
