"""The render driver: camera rays, shading points, tiles of shading points
refined in parallel threads, progress, cancel and per-image statistics."""

from __future__ import annotations

import dataclasses
import math
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Callable

import numpy as np

from .camera import filter_weights, generate_rays, sample_offsets
from .blockcuts import refine_block_cuts
from .lightcuts import LUM, LightForest, refine_cuts
from .raytrace import Tracer, default_threads
from .reference import reference_shade
from .scene import Scene, face_normals
from .shading import ShadingPoints
from .shadow import shadow_offset
from .timing import PhaseTimer, merge_timings

PHASES = ("bvh_build", "tree_build", "preprocess", "camera_rays", "cut_selection", "shaft_culling",
          "shadow_rays", "shading")


@dataclasses.dataclass
class RenderSettings:
    """error: relative error on luminance per shading point (Walter 2005: 2%).
    max_cut: the largest cut. spp: camera samples per pixel (1 = the pixel
    centre). filter: 'box' or 'gaussian' (width in pixels). reference: render
    exactly (every light, every shadow ray) instead of with Lightcuts."""

    error: float = 0.02
    max_cut: int = 1000
    spp: int = 1
    filter: str = "box"
    filter_width: float = 1.0
    tile_size: int = 64
    threads: int | None = None
    seed: int = 0
    reference: bool = False
    # Coherent block cuts (De Bodt & Dutre 2008, sec. 3.2): one cut per
    # block_size x block_size pixels, split in 4 when no longer coherent.
    # Off by default: bench_extensions measured it slower here (README).
    block_cuts: bool = False
    block_size: int = 8
    block_split_cut: int = 128
    # Invisible clusters (seed sec. 3.1): a view-independent, cached
    # visibility grid; nodes invisible from a point's cell get bound 0.
    # On by default: bench_extensions measured it faster on both scenes (README).
    visibility_grid: bool = True
    visibility_cache_dir: str | None = None
    # Lower bounds (seed sec. 3.1): a node whose shaft to the point is empty
    # is fully visible: its error is (upper - lower) bound and its
    # descendants need no shadow rays. Per-pixel cuts only.
    lower_bounds: bool = False

    def validate(self) -> "RenderSettings":
        if not (self.error >= 0 and math.isfinite(self.error)):
            raise ValueError(f"error must be a finite number >= 0, got {self.error}")
        if self.max_cut < 1:
            raise ValueError(f"max_cut must be >= 1, got {self.max_cut}")
        if self.spp < 1:
            raise ValueError(f"spp must be >= 1, got {self.spp}")
        if self.tile_size < 1:
            raise ValueError(f"tile_size must be >= 1, got {self.tile_size}")
        if self.block_size < 1 or self.block_size & (self.block_size - 1):
            raise ValueError(f"block_size must be a power of two >= 1, got {self.block_size}")
        if self.lower_bounds and self.block_cuts:
            raise ValueError("lower_bounds (shaft culling) works with per-pixel cuts: "
                             "turn block_cuts off to use it")
        if self.block_split_cut < 1:
            raise ValueError(f"block_split_cut must be >= 1, got {self.block_split_cut}")
        filter_weights(np.zeros((1, 2)), self.filter, self.filter_width)  # checks the name
        return self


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
    stats: dict
    cancelled: bool = False
    block_size: np.ndarray | None = None

    def summary(self) -> str:
        s = self.stats
        return (f"{s['width']}x{s['height']} | {s['lights']} lights | cut mean {s['cut_mean']:.1f} "
                f"max {s['cut_max']} | {s['shadow_rays_per_pixel']:.1f} shadow rays/px | "
                f"{s['time_total']:.2f} s" + (" | CANCELLED" if self.cancelled else ""))


def shading_points(scene: Scene, tri_normal_geo: np.ndarray, origin, direction, hits) -> tuple:
    """ShadingPoints for the rays that hit. Returns (hit index (P,), points)."""
    hit = np.flatnonzero(hits.tri >= 0)
    tri = hits.tri[hit]
    d = direction[hit]
    position = origin[hit] + d * hits.t[hit, None]
    u, v = hits.u[hit, None], hits.v[hit, None]
    n = scene.tri_normals[tri]
    shading_n = (1 - u - v) * n[:, 0] + u * n[:, 1] + v * n[:, 2]
    shading_n /= np.maximum(np.linalg.norm(shading_n, axis=1, keepdims=True), 1e-30)
    geo_n = tri_normal_geo[tri]
    wo = -d
    # Both sides shade (as Cycles' Diffuse BSDF): face the normals to the viewer.
    geo_n = np.where(((geo_n * wo).sum(1) < 0)[:, None], -geo_n, geo_n)
    shading_n = np.where(((shading_n * geo_n).sum(1) < 0)[:, None], -shading_n, shading_n)
    mat = scene.tri_material[tri]
    points = ShadingPoints(
        position=np.ascontiguousarray(position, np.float32),
        normal=np.ascontiguousarray(shading_n, np.float32),
        geo_normal=np.ascontiguousarray(geo_n, np.float32),
        wo=np.ascontiguousarray(wo, np.float32),
        diffuse=scene.mat_diffuse[mat],
        specular=scene.mat_specular[mat],
        exponent=scene.mat_exponent[mat],
    )
    return hit, points


class Renderer:
    """Holds what a scene's renders share: the BVH and the light trees.
    Reuse it for several renders of one scene (e.g. Lightcuts and the exact
    reference in one benchmark run)."""

    def __init__(self, scene: Scene, threads: int | None = None, seed: int = 0):
        self.scene = scene.validate()
        self.threads = threads or default_threads()
        self.timings: dict = {}
        timer = PhaseTimer(self.timings)
        with timer("bvh_build"):
            self.tracer = Tracer(scene.tri_vertices, threads=self.threads)
            self.tri_normal_geo = face_normals(scene.tri_vertices)
        with timer("tree_build"):
            self.forest = LightForest.build(scene, seed=seed)
        self.offset_scale = shadow_offset(scene)
        self.seed = seed
        self.visibility = None
        self.full_visibility = None

    def lower_bounds(self):
        """The FullVisibility helper (a triangle BVH for shaft culling), built once."""
        if self.full_visibility is None:
            from .lightcuts import FullVisibility
            timer = PhaseTimer(self.timings)
            with timer("preprocess"):
                self.full_visibility = FullVisibility(self.scene, self.forest, self.offset_scale)
        return self.full_visibility

    def visibility_grid(self, cache_dir: str | None = None):
        """The scene's VisibilityGrid, loaded from the cache or built once."""
        if self.visibility is None:
            from .visgrid import VisibilityGrid
            timer = PhaseTimer(self.timings)
            with timer("preprocess"):
                self.visibility = VisibilityGrid.load_or_build(self.scene, self.forest, self.tracer,
                                                               cache_dir=cache_dir)
        return self.visibility

    def close(self):
        self.tracer.close()

    def render(self, settings: RenderSettings | None = None,
               progress: Callable[[float, Tile], None] | None = None,
               cancel: Callable[[], bool] | None = None,
               pixels: np.ndarray | None = None) -> RenderResult:
        """Render the scene. pixels: optional (Q,2) int array of (x, y) to
        render only those pixels (the others stay 0), e.g. for a reference on a
        fixed pixel subset."""
        settings = (settings or RenderSettings()).validate()
        scene = self.scene
        visibility = None
        if settings.visibility_grid and not settings.reference:
            visibility = self.visibility_grid(settings.visibility_cache_dir)
        full_visibility = None
        if settings.lower_bounds and not settings.reference:
            full_visibility = self.lower_bounds()
            tested0, empty0 = full_visibility.shafts_tested, full_visibility.shafts_empty
        t_start = time.perf_counter()
        timings = {k: v for k, v in self.timings.items()}
        timer = PhaseTimer(timings)
        w, h, spp = scene.width, scene.height, settings.spp
        ts = settings.tile_size

        with timer("camera_rays"):
            if pixels is None:
                ys, xs = np.divmod(np.arange(w * h, dtype=np.int64), w)
            else:
                xs, ys = pixels[:, 0].astype(np.int64), pixels[:, 1].astype(np.int64)
            # Pixels in tile order so that a tile is a contiguous run.
            tile_id = (ys // ts) * ((w + ts - 1) // ts) + xs // ts
            order = np.argsort(tile_id, kind="stable")
            xs, ys, tile_id = xs[order], ys[order], tile_id[order]
            offsets = sample_offsets(spp, settings.seed, xs.size)  # (Q, spp, 2)
            weights = filter_weights(offsets, settings.filter, settings.filter_width).reshape(-1)
            px = (xs[:, None] + offsets[..., 0]).reshape(-1)
            py = (ys[:, None] + offsets[..., 1]).reshape(-1)
            origin, direction = generate_rays(scene, px, py)
            origin = origin + direction * np.float32(scene.clip_start)
            hits = self.tracer.intersect(origin, direction)
            hits.t[hits.t > scene.clip_end] = np.inf
            hits.tri[~np.isfinite(hits.t)] = -1
            hit, points = shading_points(scene, self.tri_normal_geo, origin, direction, hits)

        n_samples = xs.size * spp
        pixel_of_sample = np.repeat(np.arange(xs.size), spp)
        sample_tile = np.repeat(tile_id, spp)
        # Per-sample results; misses keep the background.
        s_radiance = np.broadcast_to(scene.world_color.astype(np.float64), (n_samples, 3)).copy()
        s_alpha = np.zeros(n_samples)
        s_alpha[hit] = 1.0
        s_cut = np.zeros(n_samples)
        s_rays = np.zeros(n_samples)
        s_err = np.zeros(n_samples)

        radiance = np.zeros((h, w, 3), np.float32)
        alpha = np.zeros((h, w), np.float32)
        cut_size = np.zeros((h, w), np.float32)
        shadow_rays = np.zeros((h, w), np.float32)
        error_bound = np.zeros((h, w), np.float32)
        block_size = np.zeros((h, w), np.float32)
        s_block = np.zeros(n_samples)
        result = RenderResult(radiance, alpha, cut_size, shadow_rays, error_bound, {}, block_size=block_size)
        sample_xy = np.stack([np.repeat(xs, spp)[hit], np.repeat(ys, spp)[hit]], axis=1)

        # Tiles: runs of equal tile id; the shading points of a tile are the
        # hits among its samples (hit is sorted, samples are in tile order).
        tiles = np.unique(tile_id)
        sample_start = np.searchsorted(sample_tile, tiles, side="left")
        sample_end = np.searchsorted(sample_tile, tiles, side="right")
        hit_start = np.searchsorted(hit, sample_start)
        hit_end = np.searchsorted(hit, sample_end)

        def shade(i):
            idx = np.arange(hit_start[i], hit_end[i])
            sub = points.take(idx)
            if settings.reference:
                return i, reference_shade(sub, scene, self.tracer, self.offset_scale)
            if settings.block_cuts:
                return i, refine_block_cuts(sub, sample_xy[idx], self.forest, scene, self.tracer,
                                            settings.error, settings.max_cut, self.offset_scale,
                                            block_size=settings.block_size,
                                            split_cut=settings.block_split_cut, visibility=visibility)
            return i, refine_cuts(sub, self.forest, scene, self.tracer, settings.error,
                                  settings.max_cut, self.offset_scale, visibility=visibility,
                                  full_visibility=full_visibility)

        def finish(i, res):
            a, b = hit_start[i], hit_end[i]
            sample = hit[a:b]
            s_radiance[sample] = res.radiance
            s_cut[sample] = res.cut_size
            s_rays[sample] = res.shadow_rays
            lum = res.radiance @ LUM.astype(np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                s_err[sample] = np.where(res.error_bound > 0, res.error_bound / lum, 0.0)
            blocks = res.timings.pop("block_size", None)
            res.timings.pop("shafts_tested", None)
            res.timings.pop("shafts_empty", None)
            s_block[sample] = 1.0 if blocks is None else blocks
            merge_timings(timings, res.timings)
            # Resolve the tile's pixels: filter-weighted mean of their samples.
            s0, s1 = sample_start[i], sample_end[i]
            pix = pixel_of_sample[s0:s1:spp]
            wgt = weights[s0:s1].reshape(-1, spp)
            norm = wgt.sum(1)
            def resolve(values):
                v = values[s0:s1].reshape(-1, spp, *values.shape[1:])
                ww = wgt.reshape(wgt.shape + (1,) * (v.ndim - 2))
                return (v * ww).sum(1) / norm.reshape(norm.shape + (1,) * (v.ndim - 2))
            yy, xx = ys[pix], xs[pix]
            radiance[yy, xx] = resolve(s_radiance)
            alpha[yy, xx] = resolve(s_alpha)
            cut_size[yy, xx] = s_cut[s0:s1].reshape(-1, spp).mean(1)
            shadow_rays[yy, xx] = s_rays[s0:s1].reshape(-1, spp).mean(1)
            error_bound[yy, xx] = s_err[s0:s1].reshape(-1, spp).max(1)
            block_size[yy, xx] = s_block[s0:s1].reshape(-1, spp).max(1)
            return Tile(int(xx.min()), int(yy.min()), int(xx.max()) + 1, int(yy.max()) + 1, result)

        cancelled = False
        n_tiles = len(tiles)
        done = 0
        with ThreadPoolExecutor(self.threads) as pool:
            pending = set()
            next_tile = 0
            while next_tile < n_tiles or pending:
                while next_tile < n_tiles and len(pending) < 2 * self.threads and not cancelled:
                    pending.add(pool.submit(shade, next_tile))
                    next_tile += 1
                if not pending:
                    break
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    i, res = f.result()
                    tile = finish(i, res)
                    done += 1
                    if progress is not None:
                        progress(done / n_tiles, tile)
                if not cancelled and cancel is not None and cancel():
                    cancelled = True
                    next_tile = n_tiles  # submit nothing more; running tiles finish

        hit_mask = s_alpha > 0
        n_pixels = xs.size
        timings["total"] = time.perf_counter() - t_start + sum(self.timings.values())
        result.cancelled = cancelled
        result.stats = {
            "width": w, "height": h, "pixels": int(n_pixels), "samples": int(n_samples),
            "lights": int(scene.n_lights),
            "lights_omni": scene.n_omni, "lights_oriented": scene.n_oriented,
            "lights_directional": scene.n_directional,
            "cut_mean": float(s_cut[hit_mask].mean()) if hit_mask.any() else 0.0,
            "cut_max": int(s_cut.max()) if n_samples else 0,
            "shadow_rays": int(s_rays.sum()),
            "shadow_rays_per_pixel": float(s_rays.sum() / max(n_pixels, 1)),
            "reference": settings.reference, "error": settings.error, "max_cut": settings.max_cut,
            "block_cuts": bool(settings.block_cuts and not settings.reference),
            "visibility_grid": visibility is not None,
            "lower_bounds": full_visibility is not None,
            "shafts_tested": (full_visibility.shafts_tested - tested0) if full_visibility else 0,
            "shafts_empty": (full_visibility.shafts_empty - empty0) if full_visibility else 0,
            "visibility_from_cache": bool(visibility is not None and visibility.from_cache),
            "block_size_mean": float(s_block[hit_mask].mean()) if hit_mask.any() else 0.0,
            "tiles_done": done, "tiles": n_tiles,
        }
        for phase in PHASES:
            result.stats[f"time_{phase}"] = float(timings.get(phase, 0.0))
        result.stats["time_total"] = float(timings["total"])
        return result


def render(scene: Scene, settings: RenderSettings | None = None,
           progress: Callable[[float, Tile], None] | None = None,
           cancel: Callable[[], bool] | None = None) -> RenderResult:
    """Render a scene with Lightcuts (or exactly, with settings.reference)."""
    settings = (settings or RenderSettings()).validate()
    renderer = Renderer(scene, threads=settings.threads, seed=settings.seed)
    try:
        return renderer.render(settings, progress=progress, cancel=cancel)
    finally:
        renderer.close()
