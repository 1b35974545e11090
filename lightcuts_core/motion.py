"""Motion blur: a scene evaluated at K shutter times, every pixel sample
shaded at each of them, the K images averaged.

Embree as embreex exposes it has no motion blur (no time-interpolated BVH),
so each shutter time is a whole scene (``MotionScene.steps``: triangles,
lights, camera at that time, camera.shutter_times) with its own BVH and
its own light tree (the add-on holds lamps at the shutter's centre, as
Cycles does; emissive meshes move with their triangles), rendered as a
still (render.Renderer). The pixel samples are spread over the times as
Cycles gives each sample its time: spp = 1 (the pixel centre) is shaded
at each of the K times; spp > 1 makes a stratified pattern of K x
ceil(spp / K) samples per pixel, dealt to the times by a per-pixel random
permutation (camera.camera_samples with settings.motion_step = (k, K)).
Each sample has its own lightcut. The pixel is the mean of its times'
images (the times stand for equal shares of the exposure:
camera.shutter_times draws them through the shutter curve's inverted
CDF, as Cycles draws its ray times). docs/PRODUCTION.md
measures why a BVH per time step rather than anything else, and the share
of cut work a multidimensional cut (Walter et al. 2006) could save.

Merging the K results (``merge_results``): radiance, alpha, emission,
indirect, light groups, holdout, cut size and shadow rays per pixel are
means over the steps; the error bound and block size per pixel the
largest; the data passes' means, but for those Cycles takes from one
sample (aovs.FIRST_SAMPLE: depth, position, object and material index),
which come from one step (``MotionScene.primary``; the add-on's: the one
nearest the shutter's centre);
Cryptomatte's (ID, coverage) ranks are summed per ID over the steps and
re-ranked.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Sequence

import numpy as np

from .aovs import CRYPTO_LEVELS, FIRST_SAMPLE, AOVImages
from .scene import Scene, SceneError
from .stats import RenderStats


@dataclasses.dataclass
class MotionScene:
    """A scene over the shutter: steps[k] (Scene) the scene at frame offset
    times[k] (frames after the frame rendered; (K,) float64, ascending),
    each an equal share of the exposure. primary: the index of the step
    whose first-sample data passes are the image's (module docstring)."""

    steps: list
    times: np.ndarray
    primary: int = 0

    def validate(self) -> "MotionScene":
        """Raises SceneError naming what is wrong: no step, times not (K,)
        finite, steps of different resolutions, a bad step scene."""
        if not self.steps:
            raise SceneError("motion blur: no shutter time to render")
        times = np.asarray(self.times, np.float64)
        if times.shape != (len(self.steps),) or not np.all(np.isfinite(times)):
            raise SceneError(f"motion blur: times must be ({len(self.steps)},) finite, got shape {times.shape}")
        if not 0 <= self.primary < len(self.steps):
            raise SceneError(f"motion blur: primary step {self.primary} not in 0..{len(self.steps) - 1}")
        first = self.steps[0]
        for k, step in enumerate(self.steps):
            if not isinstance(step, Scene):
                raise SceneError(f"motion blur: step {k} is not a Scene")
            if (step.width, step.height) != (first.width, first.height):
                raise SceneError(f"motion blur: step {k} is {step.width}x{step.height}, "
                                 f"step 0 {first.width}x{first.height}")
            step.validate()
        return self


def nearest_step(times) -> int:
    """The index of the time nearest 0, the earlier on a tie."""
    times = np.asarray(times, np.float64)
    return int(np.argmin(np.abs(times)))


def render_motion(motion: MotionScene, settings=None,
                  progress: Callable | None = None, cancel: Callable[[], bool] | None = None,
                  pixels: np.ndarray | None = None, give_up_scene: bool = False):
    """Render ``motion`` (MotionScene) with motion blur: each step as a
    still (render.Renderer, its own BVH and light forest; the settings the
    same but settings.motion_step = (k, K): its share of the pixel
    samples; the error floor's pre-pass, error_floor.py, runs at the first
    time and its floor serves every time), merged by merge_results. progress(fraction,
    tile): tile is None while a step renders (the fraction covers every
    step); after each step a render.Tile over the region whose result is the
    merge of the steps done. Cancelled: the merge of the finished steps (the
    cancelled step's partial image when none had finished), cancelled=True.
    give_up_scene (render.render's, per time): the caller gives ``motion``
    up (the add-on's export): its steps are taken out of motion.steps
    (left empty), each step's arrays become the read-only views of its
    Renderer's shared blocks once they are made (SceneBlocks.give_up) and
    the step is dropped once rendered, so that neither its private copy
    nor, through those views, its closed blocks outlive its render; False:
    motion is left as it is."""
    from .render import Renderer, RenderSettings, Tile
    motion.validate()
    settings = (settings or RenderSettings()).validate()
    steps = list(motion.steps)
    n = len(steps)
    width, height = steps[0].width, steps[0].height
    # (the light forest is kept from the previous time when the lights
    # are the same: the add-on holds lamps at the shutter's centre; known
    # before any step is dropped)
    same = [bool(k) and same_lights(steps[k - 1], steps[k]) for k in range(n)]
    if give_up_scene:
        motion.steps.clear()
    results = []
    forest = None
    t0 = time.perf_counter()
    for k in range(n):
        def step_progress(fraction, tile=None, k=k):
            if progress is not None:
                progress((k + float(fraction)) / n, None)
        shared = forest if same[k] else None
        # (its scene in shared blocks when the tiles may go to worker
        # processes, as render() makes them; none in threads, scene_block.py)
        renderer = Renderer(steps[k], threads=settings.threads, seed=settings.seed, forest=shared,
                            processes=settings.processes)
        if give_up_scene:
            renderer._blocks.give_up(steps[k])
            steps[k] = None      # (the Renderer holds what it renders)
        try:
            res = renderer.render(dataclasses.replace(settings, motion_step=(k, n)), progress=step_progress,
                                  cancel=cancel, pixels=pixels)
        finally:
            renderer.close()
        # (the forest kept only for a next time that shares it; the closed
        # Renderer, its scene's views, let go before the next is made)
        forest = renderer.forest if k + 1 < n and same[k + 1] else None
        del renderer
        if res.cancelled:
            if not results:
                return res
            break
        results.append(res)
        if (not k and settings.error_floor > 0 and settings.error_floor_luminance is None
                and res.stats.error_floor_luminance > 0):
            # one floor for the frame (error_floor.py): the first time's pre-pass serves every time
            settings = dataclasses.replace(settings, error_floor_luminance=res.stats.error_floor_luminance)
        if progress is not None and k + 1 < n:
            merged = merge_results(results, motion.primary if motion.primary < len(results) else 0)
            progress((k + 1) / n, _region_tile(width, height, pixels, merged, Tile))
    primary = motion.primary if motion.primary < len(results) else 0
    merged = merge_results(results, primary)
    merged.cancelled = len(results) < n
    merged.stats.time_total = float(time.perf_counter() - t0)
    return merged


_LIGHT_PREFIXES = ("omni_", "oriented_", "directional_", "light_set_")


def same_lights(a: Scene, b: Scene) -> bool:
    """True when a and b hold the same lights (every omni, oriented,
    directional and light-set array equal, the same IES profiles object):
    one light forest serves both."""
    if a.ies_omni is not b.ies_omni or (a.n_vpl, a.vpl_clamp) != (b.n_vpl, b.vpl_clamp):
        return False
    for f in dataclasses.fields(Scene):
        if f.init and f.name.startswith(_LIGHT_PREFIXES):
            x, y = getattr(a, f.name), getattr(b, f.name)
            if (x is None) != (y is None) or (x is not None and not np.array_equal(x, y)):
                return False
    return True


def _region_tile(width, height, pixels, result, tile_type):
    if pixels is None or not len(pixels):
        return tile_type(0, 0, width, height, result)
    p = np.asarray(pixels)
    return tile_type(int(p[:, 0].min()), int(p[:, 1].min()), int(p[:, 0].max()) + 1, int(p[:, 1].max()) + 1,
                     result)


def _mean(arrays):
    if arrays[0] is None:
        return None
    out = np.zeros(arrays[0].shape, np.float64)
    for a in arrays:
        out += a
    out /= len(arrays)
    return out.astype(arrays[0].dtype)


def _max(arrays):
    if arrays[0] is None:
        return None
    out = arrays[0].copy()
    for a in arrays[1:]:
        np.maximum(out, a, out=out)
    return out


def merge_results(results: Sequence, primary: int = 0, scene: Scene | None = None):
    """One RenderResult from the results (K,) of the same pixels at K
    shutter times of equal weight (module docstring); primary: the step
    whose first-sample data passes are kept. Statistics: samples, shadow
    rays, shading points, rays, tiles, CPU and phase times summed; cut_mean,
    shadow rays per pixel, block size means; cut_max the largest;
    everything else from the primary step; stats.motion_steps = K."""
    from .render import RenderResult
    if not results:
        raise ValueError("merge_results: no result")
    k = len(results)
    first = results[primary]
    field = lambda name: [getattr(r, name) for r in results]   # noqa: E731
    out = RenderResult(
        radiance=_mean(field("radiance")), alpha=_mean(field("alpha")), cut_size=_mean(field("cut_size")),
        shadow_rays=_mean(field("shadow_rays")), error_bound=_max(field("error_bound")),
        stats=_merge_stats([r.stats for r in results], primary),
        cancelled=any(r.cancelled for r in results), block_size=_max(field("block_size")),
        indirect=_mean(field("indirect")), emission=_mean(field("emission")),
        warnings=_unique(w for r in results for w in r.warnings),
        aovs=_merge_aovs([r.aovs for r in results], primary) if first.aovs is not None else None,
        light_groups=_mean(field("light_groups")), holdout=_mean(field("holdout")))
    out.stats.motion_steps = k
    return out


def _unique(items):
    seen, out = set(), []
    for item in items:
        if item not in seen:
            seen.add(item)
            out.append(item)
    return out


def _merge_stats(stats: list, primary: int) -> RenderStats:
    base = dataclasses.replace(stats[primary])
    k = len(stats)
    for name in ("samples", "shadow_rays", "shading_points", "secondary_points", "specular_rays",
                 "shafts_tested", "shafts_empty", "tiles_done", "tiles"):
        setattr(base, name, int(sum(getattr(s, name) for s in stats)))
    base.worker_cpu_seconds = float(sum(s.worker_cpu_seconds for s in stats))
    base.time_total = float(sum(s.time_total for s in stats))
    for name in ("cut_mean", "shadow_rays_per_pixel", "block_size_mean"):
        setattr(base, name, float(sum(getattr(s, name) for s in stats) / k))
    base.cut_max = int(max(s.cut_max for s in stats))
    times = stats[0].times.copy()
    for s in stats[1:]:
        times.add(s.times)
    base.times = times
    return base


def _merge_aovs(aovs: list, primary: int) -> AOVImages:
    out = AOVImages()
    for f in dataclasses.fields(AOVImages):
        images = [getattr(a, f.name) for a in aovs]
        if images[0] is None:
            continue
        if f.name.startswith("crypto_"):
            value = merge_cryptomatte(images)
        elif f.name in FIRST_SAMPLE:
            value = images[primary]
        else:
            value = _mean(images)
        setattr(out, f.name, value)
    return out


def merge_cryptomatte(images: Sequence[np.ndarray], levels: int = CRYPTO_LEVELS) -> np.ndarray:
    """Cryptomatte ranks (H,W,2L) float32 of K images of equal weight
    ((ID, coverage) pairs by falling coverage, the ID a float32 bit pattern)
    merged: each ID's coverage is the mean of its coverages over the K
    images, the IDs re-ranked by falling coverage (ties: lower ID bits
    first), the first L kept."""
    k = len(images)
    h, w, c = images[0].shape
    n = h * w
    pairs = np.concatenate([im.reshape(n, c // 2, 2) for im in images], axis=1)   # (N, K L, 2)
    ids = np.ascontiguousarray(pairs[..., 0]).view(np.uint32).astype(np.int64)
    cov = pairs[..., 1].astype(np.float64) / k
    pix = np.broadcast_to(np.arange(n, dtype=np.int64)[:, None], ids.shape)
    keep = cov > 0
    key = (pix[keep] << 32) | ids[keep]
    uniq, inverse = np.unique(key, return_inverse=True)
    total = np.bincount(inverse, weights=cov[keep], minlength=uniq.size)
    upix, uid = uniq >> 32, uniq & 0xFFFFFFFF
    order = np.lexsort((uid, -total, upix))            # by pixel, falling coverage, ID
    upix, uid, total = upix[order], uid[order], total[order]
    start = np.searchsorted(upix, upix, side="left")
    rank = np.arange(upix.size) - start                 # rank within its pixel
    sel = rank < levels
    out = np.zeros((n, levels, 2), np.float32)
    out[upix[sel], rank[sel], 0] = uid[sel].astype(np.uint32).view(np.float32)
    out[upix[sel], rank[sel], 1] = total[sel]
    return out.reshape(h, w, 2 * levels)
