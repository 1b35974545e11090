"""The cut strategies behind one small interface, chosen once by name (the
pattern of pbrt-v4's light samplers: one interface, interchangeable
strategies, a `Create` factory by name).

A refiner shades one tile's shading points:

    refiner = create_refiner(refiner_name(settings), settings)
    result = refiner.shade(points, xy, setup, tracer, sample)   # a cuts.CutResult

points: the tile's ShadingPoints (P); xy (P,2) int their pixels, (-1, -1)
for points reached through specular paths (specular.py); setup: what every
tile of a render shares (workers.WorkerSetup: scene, light forest,
visibility grid, FullVisibility, shadow offset); tracer: this thread's or
process's raytrace.Tracer; sample (P,) int or None: each point's sample
(a secondary point's cut is then held to its share of its pixel's
estimate, pixel_threshold.py). A refiner holds only its settings (small, sent
to worker processes once per render inside the set-up).

Strategies (REFINERS):
- "exact": every light, one shadow ray each (reference.py; Walter et al.
  2005, eq. 1). Error bound 0.
- "pixel": a cut per shading point (lightcuts.PointCuts; Walter et al.
  2005, sec. 4), with the visibility grid and lower bounds (De Bodt &
  Dutre 2008, sec. 3.1) when the set-up holds them.
- "block": coherent block cuts (blockcuts.BlockCuts; De Bodt & Dutre 2008,
  sec. 3.2) for camera hits; points reached through specular paths are not
  coherent with their pixel's neighbours and get a cut each ("pixel") in
  the same tile.
Both cut strategies run the one skeleton of cuts.CutRefinement.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


class Refiner(Protocol):
    name: str

    def shade(self, points, xy, setup, tracer, sample=None):
        """The CutResult of a tile's points (see the module docstring)."""


@dataclasses.dataclass(frozen=True)
class ExactRefiner:
    """Every light at every point (the exact reference)."""

    name = "exact"

    @classmethod
    def from_settings(cls, settings) -> "ExactRefiner":
        return cls()

    def shade(self, points, xy, setup, tracer, sample=None):
        from .reference import reference_shade
        return reference_shade(points, setup.scene, tracer, setup.offset_scale)


def split_secondary(xy, sample, pixel_threshold: bool):
    """(primary rows (P,), secondary rows (S,)) of a tile's points when its
    secondary points (xy (-1, -1)) are to be cut after its primary ones
    against their pixel's estimate (pixel_threshold.py), else None."""
    if not pixel_threshold or sample is None or xy is None or len(xy) == 0:
        return None
    secondary = np.asarray(xy)[:, 0] < 0
    if not secondary.any() or secondary.all():
        return None
    return np.flatnonzero(~secondary), np.flatnonzero(secondary)


def secondary_cuts(points, secondary, sample, primary, res_p, floor, shade):
    """The CutResult of the secondary points (rows `secondary`), shaded by
    shade(points, floor) with the floors of pixel_threshold.py from the
    primary points' (rows `primary`) results res_p."""
    from .pixel_threshold import secondary_floors
    sample = np.asarray(sample)
    floors = secondary_floors(res_p.radiance, sample[primary], sample[secondary], floor)
    return shade(points.take(secondary), floors)


# Points per refine_cuts call of a cut per point (PixelRefiner._cuts): the
# largest tile of the 640x480 interior with 8 glossy samples held 73,787
# points and its cuts peaked at 1.3 GB in one call; at 320x240 the largest
# tile (40,790 points) peaked at 357.8 MiB in one call, 309.2 MiB in chunks
# of 16,384 and 154.1 MiB in chunks of 4,096 (docs/PERFORMANCE.md, "The
# glossy bounce's secondary points"). Each call pays its refinement rounds'
# fixed costs: the same interior image at 320x240 took 35.9 CPU s in chunks
# of 4,096 and 33.5 in chunks of 16,384 (second of two alternating runs
# each, load 1.4-1.7; 160x120: 11.3 against 10.0 at 32,768), so a chunk is
# 16,384 points: a 128 x 128 tile's camera points at 1 spp, ~310 MiB.
POINT_CHUNK = 16384


@dataclasses.dataclass(frozen=True)
class PixelRefiner:
    """A cut per point: error (relative), max_cut (nodes), floor (the
    threshold's absolute floor, luminance; error_floor.py), pixel_threshold
    (secondary points against their pixel's estimate, pixel_threshold.py;
    needs the points' samples)."""

    error: float = 0.02
    max_cut: int = 1000
    floor: float = 0.0
    pixel_threshold: bool = True
    name = "pixel"

    @classmethod
    def from_settings(cls, settings) -> "PixelRefiner":
        return cls(settings.error, settings.max_cut, float(settings.error_floor_luminance or 0.0),
                   bool(settings.pixel_threshold))

    def _cuts(self, points, setup, tracer, floor):
        """refine_cuts over the points in chunks of at most POINT_CHUNK
        (a cut per point: each point's cut is the same in any chunk; the
        wavefront's work arrays grow with points x cut, so a tile dense with
        secondary points is bounded by the chunk, not by its points)."""
        from .lightcuts import refine_cuts

        def cuts(pts, fl):
            return refine_cuts(pts, setup.forest, setup.scene, tracer, self.error, self.max_cut,
                               setup.offset_scale, visibility=setup.visibility,
                               full_visibility=setup.full_visibility, floor=fl)

        n = points.position.shape[0]
        if n <= POINT_CHUNK:
            return cuts(points, floor)
        parts = []
        for a in range(0, n, POINT_CHUNK):
            rows = np.arange(a, min(a + POINT_CHUNK, n))
            fl = floor[rows] if np.ndim(floor) else floor
            parts.append((rows, cuts(points.take(rows), fl)))
        return merge_results(n, *parts)

    def shade(self, points, xy, setup, tracer, sample=None):
        """sample (P,) int or None: each point's sample (render.py); with it
        the secondary points refine against their pixel (pixel_threshold)."""
        split = split_secondary(xy, sample, self.pixel_threshold and self.error > 0)
        if split is None:
            return self._cuts(points, setup, tracer, self.floor)
        primary, secondary = split
        res_p = self._cuts(points.take(primary), setup, tracer, self.floor)
        res_s = secondary_cuts(points, secondary, sample, primary, res_p, self.floor,
                               lambda pts, floors: self._cuts(pts, setup, tracer, floors))
        return merge_results(len(points), (primary, res_p), (secondary, res_s))


@dataclasses.dataclass(frozen=True)
class BlockRefiner:
    """Coherent block cuts: as PixelRefiner, plus block_size (pixels, a
    power of two), split_cut (nodes) and coherence (RenderSettings.block_*)."""

    error: float = 0.02
    max_cut: int = 1000
    floor: float = 0.0
    block_size: int = 4
    split_cut: int = 1000
    coherence: float = 0.8
    pixel_threshold: bool = True
    name = "block"

    @classmethod
    def from_settings(cls, settings) -> "BlockRefiner":
        return cls(settings.error, settings.max_cut, float(settings.error_floor_luminance or 0.0),
                   settings.block_size, settings.block_split_cut, settings.block_coherence,
                   bool(settings.pixel_threshold))

    def _blocks(self, points, xy, setup, tracer):
        from .blockcuts import refine_block_cuts
        return refine_block_cuts(points, xy, setup.forest, setup.scene, tracer, self.error, self.max_cut,
                                 setup.offset_scale, block_size=self.block_size, split_cut=self.split_cut,
                                 visibility=setup.visibility, coherence=self.coherence, floor=self.floor)

    def shade(self, points, xy, setup, tracer, sample=None):
        """sample (P,) int or None: as PixelRefiner.shade."""
        xy = np.asarray(xy)
        secondary = xy[:, 0] < 0 if len(xy) else np.zeros(0, bool)
        if not secondary.any():
            return self._blocks(points, xy, setup, tracer)
        primary = np.flatnonzero(~secondary)
        secondary = np.flatnonzero(secondary)
        res_p = self._blocks(points.take(primary), xy[primary], setup, tracer)
        per_point = PixelRefiner(self.error, self.max_cut, self.floor)
        if self.pixel_threshold and self.error > 0 and sample is not None and primary.size:
            res_s = secondary_cuts(points, secondary, sample, primary, res_p, self.floor,
                                   lambda pts, floors: per_point._cuts(pts, setup, tracer, floors))
        else:
            res_s = per_point._cuts(points.take(secondary), setup, tracer, self.floor)
        return merge_results(len(points), (primary, res_p), (secondary, res_s))


REFINERS = {cls.name: cls for cls in (ExactRefiner, PixelRefiner, BlockRefiner)}


def refiner_name(settings) -> str:
    """The strategy a render's settings ask for (RenderSettings, resolved:
    lower bounds have already turned block cuts off)."""
    if settings.reference:
        return "exact"
    return "block" if settings.block_cuts else "pixel"


def create_refiner(name: str, settings) -> Refiner:
    """The refiner `name` (REFINERS) with its parameters from `settings`."""
    try:
        cls = REFINERS[name]
    except KeyError:
        raise ValueError(f"unknown cut strategy {name!r} (one of {', '.join(sorted(REFINERS))})") from None
    return cls.from_settings(settings)


def merge_results(n, *parts):
    """One CutResult of n points from (rows, CutResult) parts; the block
    size of the points with cuts of their own is 1."""
    from .cuts import CutResult, CutStats
    radiance = np.zeros((n, 3))
    cut = np.zeros(n, np.int32)
    rays = np.zeros(n, np.int32)
    err = np.zeros(n)
    indirect = None
    light_groups = None
    blocks = np.ones(n)
    stats = CutStats()
    for rows, res in parts:
        radiance[rows] = res.radiance
        cut[rows] = res.cut_size
        rays[rows] = res.shadow_rays
        err[rows] = res.error_bound
        if res.indirect is not None:
            if indirect is None:
                indirect = np.zeros((n, 3))
            indirect[rows] = res.indirect
        if res.light_groups is not None:
            if light_groups is None:
                light_groups = np.zeros((n,) + res.light_groups.shape[1:])
            light_groups[rows] = res.light_groups
        if res.block_size is not None:
            blocks[rows] = res.block_size
        stats = stats + res.stats
    return CutResult(radiance, cut, rays, err, stats, indirect, blocks, light_groups=light_groups)
