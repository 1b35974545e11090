"""Shadow catchers (Blender's Object > Visibility > Shadow Catcher) with
Cycles 5.0.1's film conventions.

Cycles splits a camera path where it first meets a catcher object
(kernel/integrator/shadow_catcher.h: camera rays and their straight
continuations only; a holdout is no catcher): one path goes on as usual
and adds to Combined; the other (the *catcher pass* path) sees only
catcher objects, so its light on the catcher is unshadowed by the rest of
the scene. The film then holds, per pixel (kernel/film/write.h, read.h):

- the *matte*: what the path saw before the split (the other objects, the
  background); the split sample adds its throughput average to the
  matte's transparency;
- Combined - matte: the catcher's light with the objects' shadows (its
  *shadowed* light); the catcher pass: its light without them (*free*).

Here (lightsets.OBJECT_CATCHER, specular.CameraPaths.catcher) the shading
points of camera (or straight) rays on a catcher are shaded as usual, then
once more by the same cut strategy with shadow rays that only catcher
triangles block (``shade_free``: a tracer over the catcher triangles; no
visibility grid, which saw every occluder). ``CatcherImages`` holds the
pixel means of both; the film values follow Cycles' formulas:

    shadow_catcher = 1 where no sample hit a catcher, else
                     (1 - alpha) + alpha * safe_divide(shadowed, free)
                     (safe_divide: 1 where free is 0; alpha: Combined's)
    matte          = (Combined - shadowed, alpha_m), alpha_m = alpha - coverage
    approximate    = (matte RGB, (1 - alpha_m) (1 - clamp(mean(shadow_catcher))) + alpha_m)
                     (film opaque: matte RGB + background (1 - that alpha), alpha 1)

Blender's Combined is the *approximate* shadow catcher (the matte with the
shadows as alpha) unless the view layer's Shadow Catcher pass is on; then
Combined is the matte and the pass holds ``shadow_catcher``
(blender/sync.cpp: use_approximate_shadow_catcher = !use_pass_shadow_catcher).

Not modelled: the light of reflections and refractions continued from a
catcher hit counts as matte (Cycles: on the catcher's side), and the VPLs'
indirect light at the catcher is shaded unshadowed by the catcher-only
tracer but was traced in the whole scene.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np

# Catcher shading points shaded per task of the free pass (shade_free)
FREE_CHUNK_POINTS = 4096


@dataclasses.dataclass
class CatcherImages:
    """The shadow catchers of a render, pixel means (row 0 at the top).

    coverage   (H,W) float32 share of the pixel's camera samples that hit a
               catcher (Cycles' matte transparency of the split).
    shadowed   (H,W,3) float32 the catcher points' light as rendered (part
               of RenderResult.radiance).
    free       (H,W,3) float32 their light with only catchers blocking
               shadow rays (Cycles' catcher pass).
    background (H,W,3) float32 the world behind the catcher samples.
    """

    coverage: np.ndarray
    shadowed: np.ndarray
    free: np.ndarray
    background: np.ndarray

    @classmethod
    def empty(cls, height: int, width: int) -> "CatcherImages":
        z = lambda *shape: np.zeros((height, width) + shape, np.float32)  # noqa: E731
        return cls(z(), z(3), z(3), z(3))


def shade_free(points, xy, worker_setup, tracer, catcher_mask: np.ndarray, threads: int,
               cancel=None) -> np.ndarray:
    """(P,3) float64 the light of the catcher shading points ``points`` (xy
    (P,2) their pixels) when only the triangles ``catcher_mask`` (T,) block
    shadow rays, refined as ``worker_setup`` refines tiles (its grid and
    lower bounds dropped), in chunks of FREE_CHUNK_POINTS over ``threads``
    threads. cancel: checked between chunks (the rest stays 0)."""
    from .lightsets import subset_tracer
    from .workers import TileTask, WorkerSetup, shade_tile
    n = len(points)
    out = np.zeros((n, 3))
    if n == 0:
        return out
    setup = WorkerSetup(worker_setup.scene, worker_setup.forest, None, None, worker_setup.offset_scale,
                        worker_setup.refiner)
    catcher_tracer = subset_tracer(tracer, catcher_mask)
    chunks = [(a, min(n, a + FREE_CHUNK_POINTS)) for a in range(0, n, FREE_CHUNK_POINTS)]

    def run(chunk):
        a, b = chunk
        if cancel is not None and cancel():
            return
        idx = np.arange(a, b)
        out[a:b] = shade_tile(setup, catcher_tracer, TileTask(points.take(idx), xy[a:b])).radiance

    with ThreadPoolExecutor(max(1, int(threads))) as pool:
        list(pool.map(run, chunks))
    return out


def safe_divide(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a / b per channel, 1 where b is 0 (Cycles' safe_divide_shadow_catcher)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(b != 0, a / np.where(b != 0, b, 1), 1.0)


def shadow_catcher_pass(images: CatcherImages, alpha: np.ndarray) -> np.ndarray:
    """(H,W,3) float32 Cycles' Shadow Catcher pass: 1 where no sample hit a
    catcher, else the ratio shadowed / free alpha-overed on white with
    Combined's alpha (H,W):  (1 - alpha) + alpha * safe_divide(shadowed, free)."""
    a = np.asarray(alpha, np.float64)[..., None]
    ratio = safe_divide(images.shadowed.astype(np.float64), images.free.astype(np.float64))
    out = (1 - a) + a * ratio
    return np.where(images.coverage[..., None] > 0, out, 1.0).astype(np.float32)


def matte(radiance: np.ndarray, alpha: np.ndarray, images: CatcherImages) -> tuple:
    """(rgb (H,W,3), alpha (H,W)) float32: Cycles' shadow-catcher matte, the
    image without the catcher's light, its share transparent:
    rgb = radiance - shadowed, alpha_m = alpha - coverage (alpha: Combined's,
    film transparent or opaque as the caller's film)."""
    rgb = np.maximum(radiance.astype(np.float64) - images.shadowed, 0.0)
    a = np.clip(np.asarray(alpha, np.float64) - images.coverage, 0.0, 1.0)
    return rgb.astype(np.float32), a.astype(np.float32)


def approximate(radiance: np.ndarray, alpha: np.ndarray, images: CatcherImages, opaque: bool) -> np.ndarray:
    """(H,W,4) float32 Cycles' approximate shadow catcher (Combined when the
    Shadow Catcher pass is off; read.h film_calculate_shadow_catcher_matte_with_shadow):
    the matte with the shadow as alpha,
        A = (1 - alpha_m) (1 - clamp(mean(shadow_catcher), 0, 1)) + alpha_m;
    film opaque: (matte RGB + background (1 - A), 1). alpha (H,W): Combined's
    (the film's: transparent background or opaque)."""
    rgb, a_m = matte(radiance, alpha, images)
    sc = shadow_catcher_pass(images, alpha).astype(np.float64)
    a_m = a_m.astype(np.float64)
    a_out = (1 - a_m) * (1 - np.clip(sc.mean(-1), 0.0, 1.0)) + a_m
    out = np.empty(rgb.shape[:2] + (4,), np.float32)
    if opaque:
        out[..., :3] = rgb + images.background * (1 - a_out)[..., None]
        out[..., 3] = 1.0
    else:
        out[..., :3] = rgb
        out[..., 3] = a_out
    return out
