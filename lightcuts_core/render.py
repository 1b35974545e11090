"""The render driver: camera rays, shading points, tiles of shading points
refined in parallel threads, progress, cancel and per-image statistics."""

from __future__ import annotations

import dataclasses
import math
import time
import weakref
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Callable

import numpy as np

from .camera import camera_samples, filter_weights, generate_rays, samples_per_pixel, thin_lens_rays
from .ray_differentials import camera_differentials, needs_differentials
from .cancel import Cancelled
from .lightforest import LightForest
from .raytrace import Tracer, corner_indices, default_threads
from .refiners import POINT_CHUNK, create_refiner, merge_results, refiner_name
from .scene import Scene, face_normals, with_camera
from .settings import RenderSettings
from .shading import ShadingPoints, luminance
from .lightsets import grid_limit
from .shadow import proof_offset, shadow_offset
from .specular import trace_camera_paths
from .clamp_compensation import compensate
from . import path_state
from .surface import SurfaceHit, evaluate_surface
from .stats import RenderStats
from .timing import PHASES, PhaseTimer, PhaseTimes  # noqa: F401  (PHASES: the phases' names)
from . import memory as _memory
from . import scene_block as _scene_block
from . import workers as _workers
from .scene_block import SceneBlocks
from .tile_order import TileOrder

# Shading points at which the energy removed by the VPL clamp is measured
# (every near pair, the far pairs of one VPL in ceil(N / FAR_VPLS), each
# with its shadow ray; instant_radiosity.clamped_energy_fraction):
# up to CLAMP_PROBE_POINTS spread evenly over the image, fewer when that
# would exceed CLAMP_PROBE_PAIRS (point, VPL) pairs, at least 32.
CLAMP_PROBE_POINTS = 256
CLAMP_PROBE_PAIRS = 1 << 23
# Pairs evaluated at once by the probe (clamped_energy_fraction's
# block_pairs): its float64 temporaries are ~110 B per pair, 114 MiB in
# blocks of 2^20 (the conference at 160x120, 36,537 lights), ~29 MiB in
# blocks of 2^18; the same pairs and shadow rays (the sums' last bits only
# differ: per block, in float64).
CLAMP_PROBE_BLOCK_PAIRS = 1 << 18
# Camera samples traced per batch of whole tiles (Renderer._camera_paths):
# the rays, hits, material evaluations and wavefront of a batch are its
# temporaries, so their memory is bounded by the batch, not by the image
# (docs/PERFORMANCE.md, "Memory and scale: the night city"). 2^16 (16
# tiles of 64 x 64 at 1 spp): the conference room's camera rays at 640x480
# peaked at 94.6 MiB against 214.1 MiB with 2^18 (83.6 MiB with 2^14: the
# frame's points and their merge), CPU 0.55-0.81 s either way
# (python -m tools.bench.frame_memory --camera-only 16384,32768,65536,262144).
CAMERA_BATCH_SAMPLES = 1 << 16
# A frame of more than one camera batch spools its shading points to a
# temporary folder batch by batch (point_spool.py) and reads back a tile's
# (and the pre-passes' samples) when asked: the parent holds ~10 B per
# shading point (sample index, flags), not ~150 (False: held in memory,
# as before; the same image either way).
SPOOL_POINTS = True


@dataclasses.dataclass
class Tile:
    """Pixel bounds [x0, x1) x [y0, y1), row 0 at the top; `result` is the
    RenderResult being filled (the tile's pixels are final)."""

    x0: int
    y0: int
    x1: int
    y1: int
    result: "RenderResult | None" = None


@dataclasses.dataclass
class RenderResult:
    """Images (H,W,...) with row 0 at the top and per-image statistics."""

    radiance: np.ndarray
    alpha: np.ndarray
    cut_size: np.ndarray
    shadow_rays: np.ndarray
    error_bound: np.ndarray
    stats: RenderStats
    cancelled: bool = False
    block_size: np.ndarray | None = None
    # (H,W,3) the VPLs' part of radiance (settings.indirect), else None
    indirect: np.ndarray | None = None
    # (H,W,3) emitted radiance seen by camera and specular rays (emissive
    # surfaces), part of radiance; None only in results made elsewhere
    emission: np.ndarray | None = None
    # What the user should know (e.g. worker processes failed: threads used)
    warnings: list = dataclasses.field(default_factory=list)
    # aovs.AOVImages of settings.aovs (None when none asked)
    aovs: object = None
    # (H,W,G,3) each light group's part of radiance (Scene.light_group_names,
    # lightsets.py), None without light groups
    light_groups: np.ndarray | None = None
    # (H,W) the pixel's share covered by holdouts (lightsets.OBJECT_HOLDOUT;
    # part of 1 - alpha: opaque output is 1 - holdout), None without holdouts
    holdout: np.ndarray | None = None
    # shadow_catcher.CatcherImages of the shadow catchers (lightsets.OBJECT_CATCHER),
    # None without them; the film's values: shadow_catcher.py
    shadow_catcher: object = None

    @property
    def direct(self) -> np.ndarray:
        """(H,W,3) the lights' direct light at every shading point of a pixel
        (camera hits and specular paths) and the world background seen:
        radiance - indirect - emission."""
        out = self.radiance
        if self.indirect is not None:
            out = out - self.indirect
        if self.emission is not None:
            out = out - self.emission
        return out

    def summary(self) -> str:
        s = self.stats
        vpl = ""
        if s.vpls:
            vpl = (f" ({s.vpls} VPLs, clamp {s.vpl_clamp:.3g} m removes "
                   f"{100 * s.vpl_clamped_energy:.1f}% of the indirect light"
                   f"{f', compensated by {s.vpl_compensation} rays' if s.vpl_compensation else ''})")
        return (f"{s.width}x{s.height} | {s.lights} lights{vpl} | cut mean {s.cut_mean:.1f} "
                f"max {s.cut_max} | {s.shadow_rays_per_pixel:.1f} shadow rays/px | "
                f"{s.time_total:.2f} s" + (" | CANCELLED" if self.cancelled else ""))


class _Frame:
    """One render's images (`result`, a RenderResult), filled tile by tile
    (add_tile). Samples are in tile order: a tile's samples are a
    contiguous run, and so are its shading points (paths.sample is sorted).
    The per-sample sums of a tile (the light at its shading points, their
    cut sizes, shadow rays, error bounds and blocks) live only while
    add_tile resolves that tile's pixels: the frame keeps the images and
    running totals for the statistics, no per-sample work array of the
    whole image (the camera paths' own per-sample arrays, paths.emission,
    background and alpha, and the filter weights are read per tile, from
    the spool when the frame is spooled). order: the pixels' TileOrder
    (tile_order.py: computed per tile, no (Q,) arrays); weights (Q*spp,)
    the samples' filter weights, an array or point_spool.SpooledSamples."""

    def __init__(self, scene, n_groups, paths, order, spp, weights, warnings):
        w, h = scene.width, scene.height
        point_sample = paths.sample
        self.scene, self.n_groups, self.paths, self.spp, self.weights = scene, n_groups, paths, spp, weights
        self.order, self.point_sample = order, point_sample
        n_samples = order.size * spp
        # Samples whose paths reach a shading point (point_sample is sorted).
        self.hit_samples = int(np.count_nonzero(point_sample[1:] != point_sample[:-1]) + 1) \
            if point_sample.size else 0
        # Running totals of the finished tiles (figures()).
        self.cut_sum = self.block_sum = 0.0
        self.cut_max = 0
        self.shadow_rays = 0.0

        radiance = np.zeros((h, w, 3), np.float32)
        alpha = np.zeros((h, w), np.float32)
        cut_size = np.zeros((h, w), np.float32)
        shadow_rays = np.zeros((h, w), np.float32)
        error_bound = np.zeros((h, w), np.float32)
        block_size = np.zeros((h, w), np.float32)
        emission = np.zeros((h, w, 3), np.float32)
        indirect = np.zeros((h, w, 3), np.float32) if scene.n_vpl else None
        result = RenderResult(radiance, alpha, cut_size, shadow_rays, error_bound, RenderStats(),
                              block_size=block_size,
                              indirect=indirect, emission=emission, warnings=warnings,
                              light_groups=np.zeros((h, w, n_groups, 3), np.float32) if n_groups else None)
        if paths.holdout is not None:
            result.holdout = np.zeros((h, w), np.float32)
        if paths.catcher is not None:
            from .shadow_catcher import CatcherImages
            result.shadow_catcher = CatcherImages.empty(h, w)
        # Tiles: runs of the tile order; the shading points of a tile are
        # those of its samples (point_sample is sorted, samples are in tile
        # order; the sample s is of pixel s // spp).
        self.tiles = order.tile_ids
        sample_start, sample_end = order.tile_start[:-1] * spp, order.tile_start[1:] * spp
        hit_start = np.searchsorted(point_sample, sample_start)
        hit_end = np.searchsorted(point_sample, sample_end)

        self.n_samples, self.result = n_samples, result
        self.sample_start, self.sample_end, self.hit_start, self.hit_end = sample_start, sample_end, hit_start, hit_end

    def add_catcher_free(self, index: np.ndarray, free: np.ndarray) -> None:
        """The shadow catchers' free light (shadow_catcher.shade_free) of the
        shading points ``index`` (F,), free (F,3), summed per sample and
        resolved into result.shadow_catcher.free (filter-weighted means)."""
        n = self.n_samples
        sums = np.stack([np.bincount(self.point_sample[index], weights=free[:, c], minlength=n)
                         for c in range(3)], axis=1).reshape(-1, self.spp, 3)
        wgt = np.asarray(self.weights[0:n]).reshape(-1, self.spp)
        pixel = (sums * wgt[..., None]).sum(1) / wgt.sum(1)[:, None]
        xs, ys = self.order.xy(slice(0, self.order.size))
        self.result.shadow_catcher.free[ys, xs] = pixel

    def figures(self) -> dict:
        """The RenderStats fields of the samples: pixels, samples, cut_mean
        (over samples that hit), cut_max, shadow_rays (total and per pixel),
        block_size_mean, shading_points, secondary_points, specular_rays."""
        paths, n_pixels, n_samples, hits = self.paths, self.order.size, self.n_samples, self.hit_samples
        return dict(
            pixels=int(n_pixels), samples=int(n_samples),
            cut_mean=float(self.cut_sum / hits) if hits else 0.0,
            cut_max=int(self.cut_max),
            shadow_rays=int(self.shadow_rays), shadow_rays_per_pixel=float(self.shadow_rays / max(n_pixels, 1)),
            shading_points=int(len(paths.points)), secondary_points=int(np.count_nonzero(~paths.primary)),
            specular_rays=int(paths.rays),
            block_size_mean=float(self.block_sum / hits) if hits else 0.0)

    def tile_points(self, i: int) -> np.ndarray:
        """The indices of tile i's shading points."""
        return np.arange(self.hit_start[i], self.hit_end[i])

    def add_tile(self, i: int, res, times: PhaseTimes) -> Tile:
        """Tile i's CutResult summed per sample and resolved into its pixels
        (filter-weighted means of their samples); its phase times added to
        times and its figures to the running totals. Returns the tile's
        pixel bounds."""
        scene, paths, spp, weights = self.scene, self.paths, self.spp, self.weights
        n_groups, point_sample, result = self.n_groups, self.point_sample, self.result
        radiance, emission, indirect, alpha = result.radiance, result.emission, result.indirect, result.alpha
        cut_size, shadow_rays, error_bound, block_size = (result.cut_size, result.shadow_rays, result.error_bound,
                                                          result.block_size)
        a, b = self.hit_start[i], self.hit_end[i]
        s0, s1 = self.sample_start[i], self.sample_end[i]
        # Sum every shading point of a sample (camera hit and specular path).
        local = point_sample[a:b] - s0
        m = s1 - s0

        def per_sample(values):
            values = np.asarray(values, np.float64)
            if values.ndim == 1:
                return np.bincount(local, weights=values, minlength=m)
            return np.stack([np.bincount(local, weights=values[:, c], minlength=m)
                             for c in range(values.shape[1])], axis=1)

        # (m,) / (m,3) per sample of this tile
        light = per_sample(res.radiance)
        t_radiance = paths.background[s0:s1] + paths.emission[s0:s1]
        t_radiance += light
        t_cut = per_sample(res.cut_size)
        t_rays = per_sample(res.shadow_rays)
        t_points = np.bincount(local, minlength=m)
        t_indirect = None
        if indirect is not None:
            t_indirect = per_sample(res.indirect) if res.indirect is not None else np.zeros((m, 3))
            if paths.compensation is not None:
                # a compensation point's light is all indirect at its sample
                # (clamp_compensation.py): its direct part moves to Indirect
                comp = paths.compensation[a:b]
                if comp.any():
                    rest = np.asarray(res.radiance, np.float64)[comp]
                    if res.indirect is not None:
                        rest = rest - np.asarray(res.indirect, np.float64)[comp]
                    t_indirect += np.stack([np.bincount(local[comp], weights=rest[:, c], minlength=m)
                                            for c in range(3)], axis=1)
        t_groups = None
        if n_groups:
            t_groups = (per_sample(res.light_groups.reshape(len(local), -1)).reshape(m, n_groups, 3)
                        if res.light_groups is not None else np.zeros((m, n_groups, 3)))
            if scene.world_light_group >= 0:   # (the background seen)
                t_groups[:, scene.world_light_group] += paths.background[s0:s1]
        t_errsum = per_sample(res.error_bound)
        lum = luminance(light)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_err = np.where(t_errsum > 0, t_errsum / lum, 0.0)
        blocks = res.block_size
        if blocks is None:
            t_block = np.where(t_points > 0, 1.0, 0.0)
        else:  # (the largest block among a sample's points)
            t_block = np.zeros(m)
            np.maximum.at(t_block, local, np.asarray(blocks, np.float64))
        times.add(res.stats.times)
        hit = t_points > 0
        self.cut_sum += float(t_cut[hit].sum())
        self.block_sum += float(t_block[hit].sum())
        self.cut_max = max(self.cut_max, int(t_cut.max()) if m else 0)
        self.shadow_rays += float(t_rays.sum())
        # Resolve the tile's pixels: filter-weighted mean of their samples.
        pix = np.arange(s0, s1, spp) // spp
        wgt = weights[s0:s1].reshape(-1, spp)
        norm = wgt.sum(1)

        def resolve(v):
            v = v.reshape(-1, spp, *v.shape[1:])
            ww = wgt.reshape(wgt.shape + (1,) * (v.ndim - 2))
            return (v * ww).sum(1) / norm.reshape(norm.shape + (1,) * (v.ndim - 2))
        xx, yy = self.order.xy(pix)
        radiance[yy, xx] = resolve(t_radiance)
        emission[yy, xx] = resolve(paths.emission[s0:s1])
        if indirect is not None:
            indirect[yy, xx] = resolve(t_indirect)
        if t_groups is not None:
            result.light_groups[yy, xx] = resolve(t_groups)
        alpha[yy, xx] = resolve(paths.alpha[s0:s1])
        if paths.holdout is not None:
            result.holdout[yy, xx] = resolve(paths.holdout[s0:s1])
        if paths.catcher is not None:   # (shadow_catcher.py: the catcher points' share of the light)
            caught = result.shadow_catcher
            shadowed = np.asarray(res.radiance, np.float64) * paths.catcher[a:b, None]
            caught.shadowed[yy, xx] = resolve(per_sample(shadowed))
            caught.coverage[yy, xx] = resolve(paths.catcher_weight[s0:s1])
            caught.background[yy, xx] = resolve(paths.catcher_background[s0:s1])
        cut_size[yy, xx] = t_cut.reshape(-1, spp).mean(1)
        shadow_rays[yy, xx] = t_rays.reshape(-1, spp).mean(1)
        with np.errstate(over="ignore"):  # (a bound beyond float32 is stored as inf)
            error_bound[yy, xx] = t_err.reshape(-1, spp).max(1)
        block_size[yy, xx] = t_block.reshape(-1, spp).max(1)
        return Tile(int(xx.min()), int(yy.min()), int(xx.max()) + 1, int(yy.max()) + 1, result)


class _PointPixels:
    """The pixel (x, y) of a frame's shading points, gathered when asked
    instead of kept as a (P,2) array of the whole frame: pixels[index] ->
    (K,2) int64 for the points ``index`` (K,) (of ``rows`` when given: the
    pre-pass's points are the frame's points rows); (-1, -1) for points
    reached through specular paths (they get cuts of their own,
    workers.shade_tile). order: the pixels in tile order (a
    tile_order.TileOrder); the sample s is of pixel s // spp."""

    def __init__(self, order, spp, point_sample, primary, rows=None):
        self.order, self.spp, self.point_sample, self.primary, self.rows = order, spp, point_sample, primary, rows

    def __getitem__(self, index) -> np.ndarray:
        index = np.asarray(index) if self.rows is None else self.rows[index]
        pixel = self.point_sample[index] // self.spp
        xy = np.stack(self.order.xy(pixel), axis=1)
        xy[~self.primary[index]] = -1
        return xy

    def of_rows(self, rows) -> "_PointPixels":
        return _PointPixels(self.order, self.spp, self.point_sample, self.primary, rows)


@dataclasses.dataclass
class _PointRows:
    """The rows ``rows`` (K,) of a frame's ShadingPoints ``points`` for the
    grid's pre-pass (visgrid_frame.frame_grid reads positions and geometric
    normals and takes subsets to shade): position and geo_normal (K,3)
    gathered (24 B per row), take(index) = points.take(rows[index]); no copy
    of the other fields (the frame's camera hits among its glossy bounce's
    secondary points)."""

    points: ShadingPoints
    rows: np.ndarray

    def __post_init__(self):
        self.position = self.points.position[self.rows]
        self.geo_normal = self.points.geo_normal[self.rows]

    def take(self, index) -> ShadingPoints:
        return self.points.take(self.rows[index])


def _tile_batches(tile_id: np.ndarray, max_pixels: int) -> list:
    """[(q0, q1)] runs of whole tiles over pixels in tile order (tile_id
    (Q,) sorted), each at most max_pixels pixels unless a single tile is
    larger (TileOrder.batches, of the runs of equal tile id)."""
    first = np.flatnonzero(np.r_[True, tile_id[1:] != tile_id[:-1]]) if tile_id.size else np.zeros(0, np.int64)
    order = TileOrder(0, 0, 1, None, tile_id[first], np.concatenate([first, [tile_id.size]]).astype(np.int64))
    return order.batches(max_pixels)


def _add_aovs(images, scene: Scene, settings: RenderSettings, part, xs: np.ndarray, ys: np.ndarray, spp: int,
              weights: np.ndarray) -> None:
    """The data passes (settings.aovs) of one batch of camera paths (part,
    its samples numbered from 0) resolved into its pixels xs, ys (B,) of
    `images` (aovs.AOVImages, each pass allocated at the first batch);
    weights (B*spp,) the batch's filter weights."""
    from .aovs import resolve_aovs, sample_aovs
    batch = resolve_aovs(sample_aovs(scene, settings.aovs, part.camera_hit, xs.size * spp, part.camera_tri,
                                     part.camera_points, settings.mist),
                         xs, ys, spp, weights, (scene.height, scene.width), scene)
    for field in dataclasses.fields(batch):
        image = getattr(batch, field.name)
        if image is None:
            continue
        out = getattr(images, field.name)
        if out is None:   # (the first batch's image: zeros beyond its pixels, as resolve_aovs leaves them)
            setattr(images, field.name, image)
        else:
            out[ys, xs] = image[ys, xs]


# The camera paths' per-sample arrays that a spooled frame writes with its
# points (read per tile, _Frame.add_tile); None ones are not written.
_SAMPLE_ARRAYS = ("emission", "background", "alpha", "holdout", "catcher_weight", "catcher_background")


def _spool_part(spool, part, weights: np.ndarray) -> None:
    """Write one batch's points, per-sample arrays and filter weights
    (weights (S,), as "weight") to ``spool`` (point_spool.PointSpool) and
    drop them from ``part`` (raises OSError)."""
    spool.append(part.points)
    arrays = {n: getattr(part, n) for n in _SAMPLE_ARRAYS if getattr(part, n) is not None}
    spool.append_samples(dict(arrays, weight=weights))
    part.points = None
    for n in _SAMPLE_ARRAYS:
        setattr(part, n, None)


def _unspool(spool, parts: list, weights: list) -> None:
    """The batches ``parts`` written to ``spool`` (all but a last one whose
    write failed) read back into memory, their filter weights into
    ``weights`` (one (S,) array per batch); the spool deleted."""
    for k, p in enumerate(parts):
        p.points = spool.rows(spool.starts[k], spool.starts[k + 1])
        for n in spool.sample_names[k]:
            values = spool.samples(n, spool.sample_starts[k], spool.sample_starts[k + 1])
            if n == "weight":
                weights[k] = values
            else:
                setattr(p, n, values)
    spool.close()


def _close_points(points) -> None:
    """Delete a spooled frame's files (point_spool.py); nothing for points in memory."""
    if hasattr(points, "close"):
        points.close()


def _points_bytes(points) -> int:
    """The bytes of a ShadingPoints' arrays (its fields; None ones 0)."""
    return sum(int(getattr(v, "nbytes", 0)) for v in vars(points).values() if isinstance(v, np.ndarray))


def _merge_paths(parts: list, starts: list, keep_camera_points: bool = True, spool=None):
    """One specular.CameraPaths of batches of consecutive samples (parts[k]
    starting at sample starts[k]): sample indices shifted, arrays
    concatenated in order (still sorted by sample). The parts are emptied
    field by field as they are merged (the merge's peak is the parts plus
    one merged field, not twice the paths). spool: the parts' points
    written to a point_spool.PointSpool (their ``points`` None): the
    paths' points are read from it (SpooledFramePoints)."""
    from .specular import CameraPaths, _concat_points
    if len(parts) == 1 and starts[0] == 0 and spool is None:
        return parts[0]

    def merged(name, join=np.concatenate, shift=False):
        values = [getattr(p, name) for p in parts]
        if shift:
            values = [v + s for v, s in zip(values, starts)]
        out = join(values)
        del values
        for p in parts:
            setattr(p, name, None)
        return out

    per_sample = ()
    if spool is not None:   # (the points and per-sample arrays read from the spool)
        from .point_spool import SpooledFramePoints, SpooledSamples
        fields = dict(points=SpooledFramePoints(spool))
        per_sample = (spool.sample_names[0] - {"weight"}) if spool.sample_names else ()
        fields.update({name: SpooledSamples(spool, name) for name in per_sample})
    else:
        fields = dict(points=merged("points", _concat_points))
    if keep_camera_points:   # (and the camera hits' samples and triangles: the data passes')
        fields["camera_points"] = merged("camera_points", _concat_points)
        fields["camera_tri"] = merged("camera_tri")
        fields["camera_hit"] = merged("camera_hit", shift=True)
    for name in ("emission", "background", "alpha", "primary"):
        if name not in per_sample:
            fields[name] = merged(name)
    # (P,) the points' sample indices: int32 when every index fits (4 B
    # per point, not 8; the same values)
    top = max((int(s) + int(p.sample.max()) for p, s in zip(parts, starts) if p.sample.size), default=0)
    index_type = np.int32 if top < np.iinfo(np.int32).max else np.int64
    samples = []
    for p, s in zip(parts, starts):   # (a loop per batch: each shifted and narrowed, then dropped)
        samples.append((p.sample + s).astype(index_type, copy=False))
        p.sample = None
    fields["sample"] = np.concatenate(samples)
    del samples
    if parts[0].holdout is not None and "holdout" not in per_sample:
        fields["holdout"] = merged("holdout")
    if parts[0].compensation is not None:   # (the clamp's compensation: clamp_compensation.py)
        fields["compensation"] = merged("compensation")
    if parts[0].catcher is not None:   # (shadow catchers: shadow_catcher.py)
        for name in ("catcher", "catcher_weight", "catcher_background"):
            if name not in per_sample:
                fields[name] = merged(name)
    return CameraPaths(rays=int(sum(p.rays for p in parts)), **fields)


def shading_points(scene: Scene, tri_normal_geo: np.ndarray, origin, direction, hits) -> tuple:
    """ShadingPoints for the rays that hit. Returns (hit index (P,), points)."""
    hit, points, _ = surface_points(scene, tri_normal_geo, origin, direction, hits)
    return hit, points


def pixel_footprint(scene: Scene, t: np.ndarray, direction: np.ndarray, geo_normal: np.ndarray) -> np.ndarray:
    """(P,) width (metres) of one pixel's footprint at camera-ray hits, for
    the textures' mip levels: the pixel's width at the hit's distance
    (perspective: (t + clip_start) 2 tan(fov/2) / max(W, H); orthographic:
    ortho_scale / max(W, H)), widened by 1/sqrt(|cos|) on slanted surfaces
    (the geometric mean of the footprint's two axes, |cos| >= 0.05)."""
    d = max(scene.width, scene.height)
    if scene.camera_type == "PANO":   # the pixel's angle at the centre (camera.panorama_pixel_angle)
        from .camera import panorama_pixel_angle
        width = (np.asarray(t, np.float32) + np.float32(scene.clip_start)) * np.float32(
            panorama_pixel_angle(scene))
    elif scene.camera_type == "ORTHO":
        width = np.full(t.shape[0], scene.camera_ortho_scale / d, np.float32)
    else:
        width = (np.asarray(t, np.float32) + np.float32(scene.clip_start)) * np.float32(
            2 * math.tan(0.5 * scene.camera_fov) / d)
    cos = np.abs(np.einsum("ij,ij->i", direction, geo_normal))
    return (width / np.sqrt(np.maximum(cos, 0.05))).astype(np.float32)


def surface_points(scene: Scene, tri_normal_geo: np.ndarray, origin, direction, hits,
                   alpha_floor: np.ndarray | None = None, path=None, occluder=None, dP=None,
                   min_ray_pdf=None) -> tuple:
    """ShadingPoints for the rays that hit, their materials evaluated at the
    hits (surface.evaluate_surface). alpha_floor (R,) or None: the rays'
    glossy-lobe alpha floor (Filter Glossy, specular.py). path: the rays'
    path_state.PathState (R rows) or None (camera rays: Light Path's
    Ray Length then the hit's t). occluder: an ambient_occlusion.Occluder
    for the Ambient Occlusion node's rays (None: AO 1). dP (R,) or None: the
    rays' compact differential of position at their hits (ray_differentials.py).
    min_ray_pdf (R,) or None: Cycles' min_ray_pdf of the rays' paths (the Bevel's rule).
    Returns (hit index (P,), points, SurfaceSample of the hits)."""
    hit = np.flatnonzero(hits.tri >= 0)
    tri = hits.tri[hit]
    d = direction[hit]
    position = origin[hit] + d * hits.t[hit, None]
    u, v = hits.u[hit, None], hits.v[hit, None]
    n = scene.tri_normals[tri]
    shading_n = (1 - u - v) * n[:, 0] + u * n[:, 1] + v * n[:, 2]
    shading_n /= np.maximum(np.linalg.norm(shading_n, axis=1, keepdims=True), 1e-30)
    geo_n = tri_normal_geo[tri]
    surface = evaluate_surface(scene, SurfaceHit(
        tri=tri, u=hits.u[hit], v=hits.v[hit], position=np.ascontiguousarray(position, np.float32),
        direction=np.ascontiguousarray(d, np.float32), normal=np.ascontiguousarray(shading_n, np.float32),
        geo_normal=geo_n, footprint=pixel_footprint(scene, hits.t[hit], d, geo_n),
        alpha_floor=None if alpha_floor is None else np.asarray(alpha_floor)[hit],
        path=(path_state.PathState.camera(hit.size, np.asarray(hits.t, np.float32)[hit]) if path is None
              else path.take(hit)),
        dP=None if dP is None else np.asarray(dP, np.float32)[hit],
        min_ray_pdf=None if min_ray_pdf is None else np.asarray(min_ray_pdf)[hit]), occluder=occluder)
    smooth_n = shading_n
    mapped = surface.normal is not smooth_n and bool(np.any(surface.normal != smooth_n))
    shading_n = surface.normal
    wo = -d
    # Both sides shade (as Cycles' Diffuse BSDF): face the normals to the viewer.
    geo_n = np.where(((geo_n * wo).sum(1) < 0)[:, None], -geo_n, geo_n)
    if mapped:
        # the smooth normal's side decides the flip of both (a normal map
        # keeps its tilt relative to the smooth normal)
        flip = ((smooth_n * geo_n).sum(1) < 0)[:, None]
        smooth_n = np.where(flip, -smooth_n, smooth_n)
        shading_n = np.where(flip, -shading_n, shading_n)
    else:
        shading_n = np.where(((shading_n * geo_n).sum(1) < 0)[:, None], -shading_n, shading_n)
    points = ShadingPoints(
        position=np.ascontiguousarray(position, np.float32),
        normal=np.ascontiguousarray(shading_n, np.float32),
        geo_normal=np.ascontiguousarray(geo_n, np.float32),
        wo=np.ascontiguousarray(wo, np.float32),
        diffuse=surface.diffuse,
        specular=surface.specular,
        exponent=surface.exponent,
        smooth_normal=np.ascontiguousarray(smooth_n, np.float32) if mapped else None,
        object=None if scene.tri_object is None else scene.tri_object[tri],   # (light linking)
        ggx=surface.ggx,
    )
    return hit, points, surface


MIN_AUTO_VPLS = 4096


@dataclasses.dataclass
class LightSetup:
    """What the renders of one set of lights share: the scene (with its VPLs
    when indirect light is on), its light forest, and the extensions'
    preprocesses built for that forest."""

    scene: Scene
    forest: LightForest
    vpls: object = None               # instant_radiosity.VPLs or None
    visibility: object = None         # visgrid.VisibilityGrid
    full_visibility: object = None    # fullvisibility.FullVisibility
    clamped_energy: float | None = None  # measured at the first render


def _extends(forest: LightForest, base: LightForest) -> bool:
    """True when ``forest`` starts with exactly the nodes of ``base``."""
    k = base.rep.shape[0]
    return (forest.rep.shape[0] >= k and np.array_equal(forest.rep[:k], base.rep[:k])
            and np.array_equal(forest.shared[:k], base.shared[:k])
            and np.array_equal(forest.bbox_min[:k], base.bbox_min[:k]))


class Renderer:
    """Holds what a scene's renders share: the BVH and the light trees.
    Reuse it for several renders of one scene (e.g. Lightcuts and the exact
    reference in one benchmark run). With more than one thread its scene
    and forest are read-only views of shared memory (scene_block.py), kept
    until close(): nothing may write into them (update_scene for edits)."""

    def __init__(self, scene: Scene, threads: int | None = None, seed: int = 0,
                 forest: LightForest | None = None, processes: bool = True):
        """forest: the light forest of ``scene``'s lights built by the caller
        (motion.py: the shutter times share it when the lights are the
        same), else built here. processes: whether its renders may use
        worker processes (RenderSettings.processes); False keeps the scene
        in private arrays (no blocks: in threads they would be a second
        copy beside the caller's, for nothing)."""
        scene = scene.validate()
        self.threads = threads or default_threads()
        self.times = PhaseTimes()   # the set-up phases' seconds (BVH, trees, VPLs, preprocesses)
        timer = PhaseTimer(self.times)
        # The scene held once on the machine (scene_block.py): its arrays
        # and the forest's read-only views of shared memory that the worker
        # processes map, when it may render in them; the blocks live until
        # close() (or until this Renderer is collected).
        self._blocks = SceneBlocks(_scene_block.SCENE_BLOCK and _workers.SHARE_MEMORY and self.threads > 1
                                   and processes)
        self._finalizer = weakref.finalize(self, self._blocks.close)
        with timer("bvh_build"):
            _memory.check_bvh(scene.n_triangles, self.threads)  # (Embree would crash, not fail)
            # (T,3,3) vertices and (T,3) Embree corner indices, the block's
            # views when held: the BVH reads them in place
            vertices, self.tri_corners = self._blocks.hold_geometry(
                scene.tri_vertices, corner_indices(scene.n_triangles))
            self.tracer = Tracer(vertices, threads=self.threads, corners=self.tri_corners)
            self.tri_normal_geo = face_normals(vertices)
        with timer("tree_build"):
            forest = forest if forest is not None else LightForest.build(scene, seed=seed)
            self.scene, self.forest = self._blocks.hold_content(scene, forest)
        del scene, forest
        self.offset_scale = shadow_offset(self.scene)       # (the rays' offsets: shadow.point_offset)
        self.proof_offset_scale = proof_offset(self.scene)  # (with lower bounds: shadow.proof_offset)
        self.seed = seed
        self._setups = {None: LightSetup(self.scene, self.forest)}
        # CPU seconds of worker processes spent on this renderer's tiles
        # (their start-up and BVH builds included); their Embree CPU and
        # rays are counted in self.tracer.
        self.worker_cpu_seconds = 0.0

    @property
    def visibility(self):
        return self._setups[None].visibility

    def light_setup(self, settings: "RenderSettings", cancel=None) -> LightSetup:
        """The direct lights, or (settings.indirect) the lights plus VPLs
        traced once per (count, bounces, clamp, seed) and kept. cancel:
        checked while the VPLs are traced and their forest is built
        (raises cancel.Cancelled)."""
        if not settings.indirect:
            return self._setups[None]
        n_vpl = settings.vpl_count or max(8 * self.scene.n_lights, MIN_AUTO_VPLS)
        compensated = bool(settings.vpl_compensation)
        key = (n_vpl, settings.indirect_bounces, settings.vpl_clamp, settings.seed, compensated)
        if key not in self._setups:
            from .instant_radiosity import clamp_distance, generate_vpls, with_vpls
            timer = PhaseTimer(self.times)
            with timer("vpl_generation"):
                vpls = generate_vpls(self.scene, self.tracer, n_vpl, bounces=settings.indirect_bounces,
                                     seed=settings.seed, cancel=cancel)
                clamp = settings.vpl_clamp or clamp_distance(vpls, self.scene)
            with timer("tree_build"):
                # compensated: its level-l points see copies of the VPLs
                # within the bounce limit, depth <= k - l, in trees of their
                # own (with_vpls, lightsets._with_vpl_levels); the camera
                # points' VPL tree is the one over every VPL
                scene = (with_vpls(self.scene, vpls, clamp, settings.indirect_bounces if compensated else None,
                                   cancel=cancel) if len(vpls) else self.scene)
                forest = LightForest.build(scene, seed=self.seed, cancel=cancel) if len(vpls) else self.forest
            self._setups[key] = LightSetup(scene, forest, vpls)
        return self._setups[key]

    def lower_bounds(self, setup: LightSetup | None = None):
        """The FullVisibility helper (a triangle BVH for shaft culling), built
        once (the BVH shared by every light setup)."""
        setup = setup or self._setups[None]
        if setup.full_visibility is None:
            from .fullvisibility import FullVisibility
            timer = PhaseTimer(self.times)
            bvh = next((s.full_visibility.bvh for s in self._setups.values() if s.full_visibility), None)
            with timer("preprocess"):
                setup.full_visibility = FullVisibility(setup.scene, setup.forest, self.proof_offset_scale, bvh=bvh)
        return setup.full_visibility

    def visibility_grid(self, cache_dir: str | None = None, setup: LightSetup | None = None, cancel=None):
        """The light setup's VisibilityGrid, loaded from the cache or built
        once. cancel: checked while it is built (raises cancel.Cancelled)."""
        setup = setup or self._setups[None]
        if setup.visibility is None:
            direct = self._setups[None]
            if setup is not direct and _extends(setup.forest, direct.forest):
                # With VPLs the forest is the direct trees (same node ids)
                # plus the VPL tree: the direct lights' grid serves it, and
                # VPL nodes are never marked invisible (visgrid.invisible).
                setup.visibility = self.visibility_grid(cache_dir, direct, cancel)
                return setup.visibility
            from .visgrid import VisibilityGrid
            timer = PhaseTimer(self.times)
            with timer("preprocess"):
                setup.visibility = VisibilityGrid.load_or_build(setup.scene, setup.forest, self.tracer,
                                                                cache_dir=cache_dir, cancel=cancel)
        return setup.visibility

    def frame_error_floor(self, setup: LightSetup, points, settings: "RenderSettings"):
        """(settings with error_floor_luminance set, the frame's white): the
        floor from a pre-pass over the frame's shading points (error_floor.py;
        per-point Lightcuts, no floor, no grid)."""
        from .error_floor import PREPASS_ERROR, PREPASS_MAX_CUT, frame_floor
        from .lightcuts import refine_cuts

        def shade(index):
            return refine_cuts(points.take(index), setup.forest, setup.scene, self.tracer,
                               max(settings.error, PREPASS_ERROR), min(settings.max_cut, PREPASS_MAX_CUT),
                               self.offset_scale).radiance

        floor, white = frame_floor(len(points), shade, settings.error_floor)
        return dataclasses.replace(settings, error_floor_luminance=floor), white

    def frame_visibility(self, setup: LightSetup, points, xy, settings: "RenderSettings", cancel=None):
        """The adaptive visibility grid of one frame (visgrid_frame.py):
        (grid or None, stats, PilotShading or None: the pilot's points,
        shaded for the image). points: the frame's ShadingPoints (or
        _PointRows of them), xy their pixels: xy[index] (K,2) for the points
        index (K,) (an array or _PointPixels). Built on the direct lights
        (the VPL tree's nodes are never invisible, as with the whole grid)."""
        from .visgrid_frame import frame_grid_shaded
        direct = self._setups[None]
        if setup is not direct and not _extends(setup.forest, direct.forest):
            direct = setup

        refiner = create_refiner(refiner_name(settings), settings)

        def shade(index, grid, tracer):
            # (the pilot's points, 1% of the frame's, in runs of at most
            # POINT_CHUNK, a tile's camera points: its work is a tile's,
            # not a share of the image; a run's blocks stay within it)
            tile_setup = _workers.WorkerSetup(setup.scene, setup.forest, grid, None, self.offset_scale, refiner)

            def run(rows):
                return _workers.shade_tile(tile_setup, tracer, _workers.TileTask(points.take(rows), xy[rows]))
            if len(index) <= POINT_CHUNK:
                return run(index)
            return merge_results(len(index), *[(np.arange(a, min(a + POINT_CHUNK, len(index))),
                                                run(index[a:a + POINT_CHUNK]))
                                               for a in range(0, len(index), POINT_CHUNK)])   # (a loop per run)

        blocks = cut_blocks = None      # (the window and the block of points rows)
        if refiner.name == "block":
            side = 1 << max(0, int(np.ceil(np.log2(max(settings.block_size, 1)))))

            def square(rows, size):
                p = xy[rows]
                return (p[:, 1] // size) * (self.scene.width // size + 1) + p[:, 0] // size

            def cut_blocks(rows):       # (their pixels' block_size square: the points sharing a cut)
                return square(rows, side)

            def blocks(rows):           # (the window of four blocks: blockcuts._normal_groups's unit)
                return square(rows, 2 * side)
        grid, stats, shaded = frame_grid_shaded(direct.scene, direct.forest, self.tracer, points, shade,
                                                cache_dir=settings.visibility_cache_dir, cancel=cancel,
                                                seed=settings.seed, blocks=blocks, interior_blocks=cut_blocks,
                                                max_cut=settings.max_cut)
        if blocks is not None and settings.tile_size % (2 * side):
            shaded = None               # (a tile's blocks are not the pilot's)
        return grid, stats, shaded

    def _clamped_energy(self, setup: LightSetup, points, rows=None) -> float:
        """Fraction of the VPLs' light that the clamp removes, measured at
        up to CLAMP_PROBE_POINTS shading points of this view (diffuse part,
        shadow rays; far pairs sampled, instant_radiosity.FAR_VPLS): of the points ``rows`` (K,) of
        ``points`` (None: all of them)."""
        from .instant_radiosity import clamped_energy_fraction
        n = len(points) if rows is None else len(rows)
        k = min(n, CLAMP_PROBE_POINTS, max(32, CLAMP_PROBE_PAIRS // max(len(setup.vpls), 1)))
        # evenly spaced in tile order: spread over the whole image
        probe = np.unique(np.linspace(0, n - 1, k).round().astype(np.int64))
        if rows is not None:   # (the probe's points only: no copy of the rows)
            probe = rows[probe]
        at = points.take(probe)
        return clamped_energy_fraction(at.position, at.geo_normal, at.diffuse, setup.vpls, self.tracer,
                                       setup.scene.vpl_clamp, offset=self.offset_scale,
                                       block_pairs=CLAMP_PROBE_BLOCK_PAIRS)

    def close(self):
        """Stop the tracer's threads and close the scene's blocks of shared
        memory (the views this Renderer's objects hold keep their pages
        until they are freed)."""
        self.tracer.close()
        self._finalizer()

    @property
    def scene_warnings(self) -> list:
        """Warnings about how the scene is held (scene_block.py), added to
        every render's result."""
        return [self._blocks.warning] if self._blocks.warning else []

    # -- the viewport (progressive.py): one BVH for many views and edits -------
    def set_view(self, camera: Scene) -> None:
        """Render through ``camera``'s camera and resolution from now on
        (scene.CAMERA_FIELDS). The BVH, the light forest, the VPLs and the
        preprocesses are kept: none depends on the view."""
        for setup in self._setups.values():
            setup.scene = with_camera(setup.scene, camera)
        self.scene = self._setups[None].scene

    def update_scene(self, scene: Scene, forest: LightForest | None = None) -> bool:
        """The same triangles with new materials and/or lights. The BVH is
        kept; the light forest is rebuilt only when the lights changed (or
        is ``forest``, built by the caller for ``scene``'s lights: the
        viewport's refitted trees, LightForest.refit); the VPLs and the
        preprocesses (they depend on both) are dropped. Returns True when
        the forest changed."""
        scene = scene.validate()
        if not np.array_equal(scene.tri_vertices, self.scene.tri_vertices):
            raise ValueError("Renderer.update_scene keeps the BVH: the triangles must not change "
                             "(build a new Renderer)")
        lights = [f.name for f in dataclasses.fields(Scene)
                  if f.name.startswith(("omni_", "oriented_", "directional_", "light_set_"))] + ["n_vpl", "vpl_clamp"]
        changed = any(not np.array_equal(getattr(scene, f), getattr(self.scene, f)) for f in lights)
        if forest is not None:
            self.forest, changed = forest, True
        elif changed:
            with PhaseTimer(self.times)("tree_build"):
                self.forest = LightForest.build(scene, seed=self.seed)
        # (held: the new arrays copied into a new block, the old one closed;
        # the views are never written into)
        self.scene, self.forest = self._blocks.hold_content(scene, self.forest)
        self._setups = {None: LightSetup(self.scene, self.forest)}
        return changed

    def _run_in_threads(self, tiles, shade, tile_done, should_stop):
        """Refine `tiles` (indices) in self.threads threads, in order, until
        should_stop(); shade(i) -> (i, CutResult), tile_done(i, result)."""
        with ThreadPoolExecutor(self.threads) as pool:
            pending = set()
            todo = iter(tiles)
            stopped = False
            while True:
                while not stopped and len(pending) < 2 * self.threads:
                    i = next(todo, None)
                    if i is None:
                        break
                    pending.add(pool.submit(shade, i))
                if not pending:
                    break
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    if not f.cancelled():
                        tile_done(*f.result())
                stopped = stopped or should_stop()  # (submit nothing more; running tiles finish)
                if stopped:  # tiles queued but not started are dropped
                    pending = {f for f in pending if not f.cancel()}

    def _run_in_workers(self, settings, worker_setup, tile_task, n_tiles, tile_done, should_stop):
        """Refine the tiles in the tile runner chosen once here: the Dask
        cluster of settings.scheduler (cluster.py) or the shared pool of
        self.threads worker processes (workers.py), which receive
        worker_setup (a WorkerSetup, its refiner chosen by the render) once
        and tile_task(i) (a TileTask) per tile; returns the tiles not done
        after a stop. Their CPU, Embree CPU and rays are added to this
        renderer's, their shafts (lower bounds) to the set-up's
        FullVisibility counts and their new shaft proofs to its cache
        (shaftcells.CellShafts.merge)."""
        full_visibility = worker_setup.full_visibility
        if settings.scheduler:
            from . import cluster
            pool = cluster.tile_pool(settings.scheduler)
        else:
            _workers.check_memory(self.threads, worker_setup)
            pool = _workers.shared_pool(self.threads)
        self.tile_runner = pool  # (its stats: the cluster's scatter figures)
        self.workers_label = getattr(pool, "label", f"{self.threads} processes")

        def on_done(i, res, cpu, embree_cpu, rays):
            self.worker_cpu_seconds += cpu
            self.tracer.count_remote(rays, embree_cpu)
            if full_visibility is not None:  # (the worker's copy counted the tile's shafts)
                full_visibility.shafts_tested += int(res.stats.shafts_tested)
                full_visibility.shafts_empty += int(res.stats.shafts_empty)
                if full_visibility.cells is not None:   # (its new proofs: the next render's workers get them)
                    full_visibility.cells.merge(res.shaft_proofs)
                res.shaft_proofs = None
            tile_done(i, res)

        return pool.run(worker_setup, tile_task, n_tiles, on_done, should_stop)

    def _cancelled_result(self, t_start: float) -> RenderResult:
        """The result of a render cancelled before its first tile: every
        image empty (alpha 0), no tile done."""
        w, h = self.scene.width, self.scene.height
        zeros = lambda *shape: np.zeros((h, w) + shape, np.float32)  # noqa: E731
        stats = RenderStats(width=w, height=h, lights=int(self.scene.n_lights), times=self.times.copy(),
                            time_total=time.perf_counter() - t_start)
        return RenderResult(zeros(3), zeros(), zeros(), zeros(), zeros(), stats, cancelled=True,
                            block_size=zeros(), emission=zeros(3))

    def _camera_paths(self, scene: Scene, settings: RenderSettings, pixels, aovs=None,
                      warnings: list | None = None) -> tuple:
        """(order, weights, paths): order the pixels in tile order (a
        tile_order.TileOrder: a tile is a contiguous run); weights (Q*spp,)
        their samples' filter weights (an array, or read from the spool:
        point_spool.SpooledSamples); paths: specular.CameraPaths of every
        sample, its shading points sorted by sample. pixels: (Q,2) or None
        (every pixel). aovs: an aovs.AOVImages to fill with settings.aovs,
        batch by batch (the per-sample values of a batch are its
        temporaries), or None. The sub-pixel and lens samples, the pixels'
        coordinates and the filter weights are made per camera batch
        (camera.camera_samples' rows: the same values as the frame's), so
        nothing per sample is held for the whole frame but the points'
        sample indices. More than one batch (SPOOL_POINTS): the points and
        weights are spooled batch by batch (point_spool.py; paths.points a
        SpooledFramePoints); a spool that cannot be written keeps them in
        memory, with a note in ``warnings``."""
        w, h, ts = scene.width, scene.height, settings.tile_size
        # Pixels in tile order so that a tile is a contiguous run.
        order = TileOrder.of_frame(w, h, ts, pixels)
        n_pixels = order.size
        spp = samples_per_pixel(scene, settings.spp, settings.lens_samples, settings.motion_step)
        parts, starts, batch_weights = [], [], []
        batches = order.batches(max(CAMERA_BATCH_SAMPLES // max(spp, 1), 1))
        limits = settings.path_limits()
        secondary = held = 0   # (the secondary points of the batches so far, and their kept bytes)
        spool = None
        if SPOOL_POINTS and len(batches) > 1:
            from .point_spool import PointSpool
            try:
                spool = PointSpool()
            except OSError as exc:
                if warnings is not None:
                    warnings.append(f"The frame's shading points are held in memory: no temporary folder ({exc})")
        for b, (q0, q1) in enumerate(batches):
            xs, ys = order.xy(slice(q0, q1))
            # (B, spp, 2) the batch's sub-pixel offsets and lens positions
            offsets, lens_uv = camera_samples(scene, settings.spp, settings.lens_samples, settings.seed,
                                              n_pixels, settings.motion_step, rows=(q0, q1))
            weights = filter_weights(offsets, settings.filter, settings.filter_width).reshape(-1)
            px = (xs[:, None] + offsets[:, :, 0]).reshape(-1)
            py = (ys[:, None] + offsets[:, :, 1]).reshape(-1)
            origin, direction = generate_rays(scene, px, py)
            if lens_uv is not None:  # depth of field: rays through the aperture
                origin, direction = thin_lens_rays(scene, origin, direction, lens_uv.reshape(-1, 2))
            # Camera rays and their specular continuations (specular.py):
            # the shading points of every sample, sorted by sample.
            # (a panoramic camera's pixels outside its image: no ray, camera.py)
            valid = direction.any(axis=1) if scene.camera_type == "PANO" else None
            # (the glossy rays' random numbers per pixel and sample: a region's are the frame's)
            key = ((ys * w + xs)[:, None] * spp + np.arange(spp)).reshape(-1)
            # (Cycles' ray differentials of the camera rays, for a Wireframe's Pixel Size)
            differentials = camera_differentials(scene, px, py) if needs_differentials(scene) else None
            part = trace_camera_paths(scene, self.tracer, self.tri_normal_geo, origin, direction,
                                      surface_points, limits, self.offset_scale, valid, key, differentials)
            if settings.vpl_compensation and scene.n_vpl and scene.vpl_clamp > 0:
                # the clamp's removed light, gathered back (clamp_compensation.py)
                part = compensate(part, scene, self.tracer, self.tri_normal_geo, surface_points,
                                  float(scene.vpl_clamp), settings.vpl_compensation, self.offset_scale, key,
                                  settings.seed)
            if aovs is not None:   # (the unweighted camera hits serve the data passes only)
                _add_aovs(aovs, scene, settings, part, xs, ys, spp, weights)
            # (the camera hits' own records serve the data passes only)
            part.camera_points = part.camera_hit = part.camera_tri = None
            if int(limits.glossy_samples) > 0:
                secondary += int(np.count_nonzero(~part.primary))
                held += _points_bytes(part.points)
            batch_weights.append(weights)
            if spool is not None:
                try:
                    _spool_part(spool, part, weights)
                    batch_weights[b] = None
                except OSError as exc:   # (the batches spooled so far read back: the frame in memory)
                    _unspool(spool, parts, batch_weights)
                    spool = None
                    if warnings is not None:
                        warnings.append(f"The frame's shading points are held in memory: the temporary "
                                        f"folder could not be written ({exc})")
            parts.append(part)
            starts.append(q0 * spp)
            del origin, direction, px, py, offsets, lens_uv, weights, xs, ys
            if int(limits.glossy_samples) > 0 and b + 1 < len(batches):
                # the frame keeps every secondary point: refuse before the
                # points still to come would exhaust memory (memory.py);
                # spooled, the points so far are on disk, never merged
                _memory.check_secondary_points(secondary, q1 * spp, n_pixels * spp, held if spool is None else 0,
                                               int(limits.glossy_samples), w, h)
        paths = _merge_paths(parts, starts, keep_camera_points=False, spool=spool)
        if spool is not None:   # (the weights read per tile, as the paths' per-sample arrays)
            from .point_spool import SpooledSamples
            weights = SpooledSamples(spool, "weight")
        else:
            weights = np.concatenate(batch_weights) if len(batch_weights) > 1 else batch_weights[0]
        del batch_weights
        return order, weights, paths

    def render(self, settings: RenderSettings | None = None,
               progress: Callable[[float, Tile], None] | None = None,
               cancel: Callable[[], bool] | None = None,
               pixels: np.ndarray | None = None) -> RenderResult:
        """Render the scene. pixels: optional (Q,2) int array of (x, y) to
        render only those pixels (the others stay 0), e.g. for a reference on a
        fixed pixel subset."""
        settings, notes = (settings or RenderSettings()).resolve()
        _memory.check_pixels(self.scene.width, self.scene.height, settings.spp,
                             None if pixels is None else len(pixels))
        t_start = time.perf_counter()
        try:
            # (VPL tracing and the visibility preprocess can take long: Esc
            # stops them too, with an empty image)
            setup = self.light_setup(settings, cancel)
            visibility = None
            grid_warning = None
            if settings.visibility_grid and not settings.reference:
                limit = grid_limit(self.scene)
                if limit:
                    # (its sampled shadow rays see every opaque surface, as every light's should)
                    grid_warning = f"Invisible clusters (the visibility grid) are off: {limit}"
                elif not settings.visibility_grid_adaptive:
                    visibility = self.visibility_grid(settings.visibility_cache_dir, setup, cancel)
        except Cancelled:
            return self._cancelled_result(t_start)
        scene, forest = setup.scene, setup.forest
        full_visibility = None
        if settings.lower_bounds and not settings.reference:
            full_visibility = self.lower_bounds(setup)
            tested0, empty0 = full_visibility.shafts_tested, full_visibility.shafts_empty
        t_start = time.perf_counter()  # (the set-ups above are timed in self.times)
        times = self.times.copy()
        timer = PhaseTimer(times)
        # samples per pixel: spp pixel samples (a shutter time's share with
        # motion blur, motion.py) x lens samples (depth of field)
        w, h, spp = scene.width, scene.height, samples_per_pixel(scene, settings.spp, settings.lens_samples,
                                                                 settings.motion_step)
        aov_images = None
        if settings.aovs:  # data passes of the camera rays' first hits (aovs.py), batch by batch
            from .aovs import AOVImages
            aov_images = AOVImages()
        notes = list(notes)
        with timer("camera_rays"):
            order, weights, paths = self._camera_paths(scene, settings, pixels, aov_images, notes)
            points, point_sample = paths.points, paths.sample
        # The camera hits (None: every point is one); the pre-passes read
        # the frame's points through them without a copy of the points.
        prim = None if paths.primary.all() else np.flatnonzero(paths.primary)
        if setup.vpls is not None and len(setup.vpls) and setup.clamped_energy is None and len(points):
            with timer("vpl_generation"):
                # (the camera's own points: not the compensation's weighted ones)
                setup.clamped_energy = self._clamped_energy(setup, points, prim)

        frame = _Frame(scene, forest.n_light_groups, paths, order, spp, weights, notes)
        result = frame.result
        result.warnings.extend(self.scene_warnings)
        if grid_warning:
            result.warnings.append(grid_warning)
        result.aovs = aov_images
        # Pixel of each shading point, per tile (_PointPixels: no (P,2) array).
        pixels_of = _PointPixels(order, spp, point_sample, paths.primary)
        floor_white = 0.0
        if not settings.reference and settings.error_floor_luminance is None and settings.error_floor > 0:
            with timer("error_floor"):
                settings, floor_white = self.frame_error_floor(setup, points, settings)
        frame_grid_stats = None
        pilot_shading = None  # (visgrid_frame.PilotShading: points the tiles skip)
        if (settings.visibility_grid and settings.visibility_grid_adaptive and not settings.reference
                and not grid_limit(self.scene)):
            try:
                with timer("preprocess"):
                    # (the camera hits; no copy when every point is one)
                    if prim is None:
                        prim_points, prim_xy = points, pixels_of
                    else:
                        prim_points, prim_xy = _PointRows(points, prim), pixels_of.of_rows(prim)
                    visibility, frame_grid_stats, pilot_shading = self.frame_visibility(
                        setup, prim_points, prim_xy, settings, cancel)
                    del prim_points, prim_xy
                    if full_visibility is not None:
                        pilot_shading = None    # (the pilot shades without the lower bounds)
                    elif pilot_shading is not None and prim is not None:
                        # (rows of the frame's points; not the points of samples
                        # with secondary points, whose cuts refine against them)
                        pilot_shading.index = prim[pilot_shading.index]
                        secondary = np.unique(point_sample[~paths.primary])
                        pilot_shading = pilot_shading.restricted(
                            ~np.isin(point_sample[pilot_shading.index], secondary))
            except Cancelled:
                _close_points(points)
                return self._cancelled_result(t_start)
        if hasattr(points, "drop_columns"):   # (spooled: the pre-passes' positions and normals, no longer needed)
            points.drop_columns()

        # What every tile is refined with, the strategy chosen once here
        # (refiners.py): the same set-up in threads and in worker processes.
        # (with lower bounds the rays start where the shafts' proofs need,
        # shadow.proof_offset; so does the exact reference asked for with them)
        offset_scale = self.proof_offset_scale if settings.lower_bounds else self.offset_scale
        tile_setup = _workers.WorkerSetup(scene, forest, visibility, full_visibility, float(offset_scale),
                                          create_refiner(refiner_name(settings), settings),
                                          tri_corners=self.tri_corners)

        def tile_task(i):
            idx = frame.tile_points(i)
            if pilot_shading is not None:
                idx = pilot_shading.remaining(idx)
            return _workers.TileTask(points.take(idx), pixels_of[idx], point_sample[idx])

        def shade(i):
            return i, _workers.shade_tile(tile_setup, self.tracer, tile_task(i))

        # Known before the first tile (the add-on's status line shows them).
        result.stats = RenderStats(vpls=scene.n_vpl_traced, vpl_clamp=float(scene.vpl_clamp),
                                   vpl_clamped_energy=float(setup.clamped_energy or 0.0),
                                   vpl_compensation=int(settings.vpl_compensation)
                                   if scene.n_vpl and scene.vpl_clamp > 0 else 0)
        n_tiles = len(frame.tiles)
        done = 0
        cancelled = False

        def should_stop():
            nonlocal cancelled
            if not cancelled and cancel is not None and cancel():
                cancelled = True
            return cancelled

        def tile_done(i, res):
            nonlocal done
            if pilot_shading is not None:
                res = pilot_shading.spliced(frame.tile_points(i), res)
            tile = frame.add_tile(i, res, times)
            done += 1
            if progress is not None:
                progress(done / n_tiles, tile)

        worker_cpu0 = self.worker_cpu_seconds
        remaining = list(range(n_tiles))
        in_workers = bool(settings.scheduler) or (settings.processes and self.threads > 1 and n_tiles > 1)
        if in_workers:
            try:
                remaining = self._run_in_workers(settings, tile_setup, tile_task, n_tiles, tile_done, should_stop)
                if not self._blocks.warning:    # (its "held in private memory" says it already)
                    result.warnings.extend(getattr(self.tile_runner, "notes", ()))   # (no shared memory)
            except _workers.WorkerError as exc:
                remaining = getattr(exc, "unfinished", remaining)
                in_workers = False
                where = "on the cluster" if settings.scheduler else "in worker processes"
                result.warnings.append(f"The tiles rendered in threads, not {where}: {exc}")
        if remaining and not cancelled:
            self._run_in_threads(remaining, shade, tile_done, should_stop)

        if paths.catcher is not None and paths.catcher.any() and not cancelled:
            # Shadow catchers: their points again, shadows of catchers only
            from .lightsets import LightSets
            from .shadow_catcher import shade_free
            with timer("shading"):   # (the catchers' free pass)
                caught = np.flatnonzero(paths.catcher)
                free = shade_free(points.take(caught), pixels_of[caught], tile_setup, self.tracer,
                                  LightSets.of(scene).catcher_mask, self.threads, cancel)
                frame.add_catcher_free(caught, free)
        _close_points(points)
        time_total = time.perf_counter() - t_start + self.times.total()
        result.cancelled = cancelled
        result.warnings.extend(getattr(visibility, "warnings", ()))  # (its cache: damaged, not saved)
        if visibility is None and frame_grid_stats:   # (the adaptive grid's cache, no cell built)
            result.warnings.extend(frame_grid_stats.warnings)
        result.stats = RenderStats(
            **frame.figures(),
            width=w, height=h,
            # (the VPLs traced: not the compensation levels' copies, Scene.vpl_level)
            lights=int(scene.n_lights - scene.n_vpl + scene.n_vpl_traced), lights_omni=scene.n_omni,
            lights_oriented=int(scene.n_oriented - scene.n_vpl + scene.n_vpl_traced),
            lights_directional=scene.n_directional, lights_direct=int(scene.n_lights - scene.n_vpl),
            reference=settings.reference, error=settings.error, max_cut=settings.max_cut,
            block_cuts=bool(settings.block_cuts and not settings.reference),
            visibility_grid=visibility is not None, lower_bounds=full_visibility is not None,
            shafts_tested=(full_visibility.shafts_tested - tested0) if full_visibility else 0,
            shafts_empty=(full_visibility.shafts_empty - empty0) if full_visibility else 0,
            visibility_from_cache=bool(visibility is not None and visibility.from_cache),
            visibility_frame=frame_grid_stats,
            error_floor_luminance=float(settings.error_floor_luminance or 0.0), frame_white=float(floor_white),
            tiles_done=done, tiles=n_tiles,
            workers=(self.workers_label if in_workers
                     else f"{self.threads} thread{'s' if self.threads > 1 else ''}"),
            worker_cpu_seconds=float(self.worker_cpu_seconds - worker_cpu0),
            indirect=scene.n_vpl > 0, vpls=scene.n_vpl_traced, vpl_clamp=float(scene.vpl_clamp),
            vpl_clamped_energy=float(setup.clamped_energy or 0.0),
            vpl_compensation=int(settings.vpl_compensation) if scene.n_vpl and scene.vpl_clamp > 0 else 0,
            indirect_bounces=int(settings.indirect_bounces) if scene.n_vpl else 0,
            times=times, time_total=float(time_total))
        return result


def render(scene: Scene, settings: RenderSettings | None = None,
           progress: Callable[[float, Tile], None] | None = None,
           cancel: Callable[[], bool] | None = None,
           pixels: np.ndarray | None = None, give_up_scene: bool = False) -> RenderResult:
    """Render a scene with Lightcuts (or exactly, with settings.reference).
    pixels: optional (Q,2) (x, y) to render only those (Renderer.render),
    e.g. camera.region_pixels of a render border. give_up_scene: once the
    Renderer holds the scene in shared memory, the scene's arrays become
    read-only views of its blocks (SceneBlocks.give_up), so that the
    caller's private copies are freed during the render (the add-on's
    exported scene); False: the scene is left as it is."""
    settings = (settings or RenderSettings()).validate()
    renderer = Renderer(scene, threads=settings.threads, seed=settings.seed, processes=settings.processes)
    if give_up_scene:
        renderer._blocks.give_up(scene)
    del scene   # (the caller's, unless given up, stays as it is)
    try:
        return renderer.render(settings, progress=progress, cancel=cancel, pixels=pixels)
    finally:
        renderer.close()
