"""Invisible clusters (De Bodt & Dutre 2008, sec. 3.1, first problem): a view-independent
visibility grid over the scene.

The scene's bounds are discretised into a uniform grid of cells. For every
cell that holds scene surface, the light-tree nodes down to depth
``max_depth`` of each tree (the "tested nodes") are tested for complete
invisibility from the cell. While refining a cut, a node known to be
invisible from its shading point's cell can get an upper bound of 0.

How invisibility is decided -- a SAMPLED test, NOT a conservative one
----------------------------------------------------------------------
For cell c and node k, S_c surface points x_i of the cell and L sample
lights y_j of the node give S_c * L shadow rays x_i -> y_j. The node is
marked invisible from the cell only when every one of them is blocked:

    invisible(c, k)  <=>  V(x_i, y_j) = 0  for all i < S_c, j < L.

Points of a cell: the vertices of every triangle clipped to the cell
(Sutherland-Hodgman, moved 1 % towards the piece's centroid) alternating
with area-weighted random points of the triangles binned to the cell, each
kind taken round-robin over the cell's 2x2x2 sub-cells. The clipped vertices
are the extreme points of the cell's surface: for a planar convex piece and
one convex occluder the shadow is convex, so if any point of the piece is
lit, one of its vertices is. Cluttered cells get more points:
S_c = clip(points_per_triangle * (triangle pieces in c), points_per_cell,
max_points_per_cell) (defaults 2, 64, 512). Lights of a node: L_k =
clip(1 + 8 + ceil(sqrt(lights of k)), 16, 64) (big nodes get more, since a
false mark high in a tree hides its whole subtree): its representative, its 8 extreme lights (largest dot(y, u) over the node's
lights for the 8 box diagonals u = (+-1, +-1, +-1), found bottom-up: the
analogue of the clipped vertices, since for one convex occluder a point that
sees any light of a cluster sees a vertex of the cluster's hull) and L_k - 9
random lights, one per stratum of the node's lights in depth-first order
(spatially coherent), drawn afresh per ray. Directional nodes get no
extremes, only random lights (a window shows an interior patch of the sky).

Each ray starts at x_i + s * n_i * eps_i, n_i the triangle's geometric normal,
s = sign(dot(n_i, y_j - x_i)) (for a directional light: dot(n_i, d_j)) and
eps_i = ``shadow.point_offset(x_i)`` (the render's), and stops
point_offset(y_j) short of the light. A
shading point lies on a surface and is offset along its viewer-side normal;
either side of a surface may face the camera, but only the side facing the
light can receive it (M = f * max(0, dot(n, wi)) is 0 on the other side), so
the ray of the light's side is the one that matters.

This can mark a node invisible that some point of the cell does see (light
leaking through a gap onto a small part of the cell, a light of the node no
sample hit): its effect on the image error must be measured against the
exact reference. ``false_invisible_rate`` measures how often it happens with
fresh points and lights (``python -m lightcuts_core.visgrid``; 4000 marked
pairs, 128 fresh points x 16 lights each): 0.03-0.1 % of the marked pairs in
the partition room and the point-light room, ~0.2 % in the mixed room and
1.3 % in the cluttered conference room (floor under tables and chairs),
where a false pair is seen from about 2 % of its cell's points (0.03 % of
all checked (pair, point) combinations). Cells
with no surface sample get no entry (``cell_of`` gives -1 there): nothing is
ever invisible from them.

What blocks the grid's rays: opaque surfaces only
-------------------------------------------------
The render's shadow rays go on through partly covering surfaces (alpha < 1,
the Transparent BSDF: shadow.transmittance, V = prod (1 - alpha)), so a
light behind an alpha card is dimmed, not hidden. The grid's rays are
traced against the opaque triangles only (``grid_occluders``: a material
that blocks every shadow ray at every point, surface.uniform_shadow == 0,
and lets no light through by transmission), an Embree scene of their own
(``occluder_tracer``). Everything else is transparent to them: partly
covering materials, materials whose cover is evaluated per point (an
image's alpha) and glass (transmission > 0; the render's shadow rays stop
at it today, as Cycles' do, but a mark behind it would be wrong the day
they go through it, and glass hides little). A mark can then only say
"every sampled ray meets an opaque surface", never less than the render's
shadow rays see: the marks stay as conservative as in an opaque scene. The
occluder mask is part of the cache key (a material edit rebuilds).

Testing top-down, with early exit
---------------------------------
Levels are tested top-down from the roots. A node invisible from a cell makes
all its descendants invisible from it (their lights are a subset), so its
children are not tested; they are marked by propagation. A visible pair stops
at its first clear ray (rays are traced in rounds of 1, 2, 4, ... per pending
pair), and the clear ray's light (the "witness") lies in one of the node's
children, which is then visible with no ray at all; only the other child is
tested at the next level. Invisible pairs cost S_c * L_k rays; visible ones
a few.

Lookup
------
``marks (C, N_t) bool``: C surface cells x N_t tested nodes, True = invisible
(the node itself, or propagated from a tested ancestor). ``node_tested (K,)``
maps every forest node to its deepest tested ancestor-or-self, so
``invisible(cell, node) = marks[cell, node_tested[node]]``, O(1) per pair;
descendants of a tested node inherit its mark.

Cache
-----
``VisibilityGrid.load_or_build`` keys the result by sha256 of the triangles,
all light arrays, the light forest's structure, the occluder mask and the
build parameters (not the camera), stored as ``.npz`` in ``$LIGHTCUTS_CACHE_DIR`` or
``~/.cache/lightcuts``. An entry that cannot be read, fails its checksum or
does not fit the scene's light trees (shapes, dtypes, index ranges) is
rebuilt and replaced with a warning; a cache folder that cannot be written
gives a warning at every render (the grid is then recomputed each time). The
folder is kept under ``$LIGHTCUTS_CACHE_MAX_MB`` (default 2048 MB) by
removing the least recently used entries (cache.py).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
import weakref

import numpy as np

from . import cache as _cache
from .cancel import check as check_cancel
from .shadow import point_offset, shadow_offset
from .sphere_lights import grid_ray_ends, ray_end_radius

FORMAT_VERSION = 5          # 5: per-point ray offsets (shadow.point_offset); 4: opaque occluders only; bump when the build changes its result (or the entry's layout)
CACHE_TAG = f"lightcuts-visgrid-v{FORMAT_VERSION}"
CACHE_PREFIX = "visgrid-"   # entry file names: visgrid-<key[:40]>.npz

# Build parameters and their defaults (the cache key holds all of them).
DEFAULT_PARAMS = dict(
    cell_size=None,          # float (cubic cells) or (3,) metres; None: from max_cells
    resolution=None,         # (nx, ny, nz); overrides cell_size
    max_cells=32,            # cells along the longest axis when neither is given
    max_depth=7,             # test every node of depth <= max_depth of each tree
    points_per_cell=64,      # S: fewest surface sample points per cell
    max_points_per_cell=512,  # most points per cell (cluttered cells)
    points_per_triangle=2,   # S_c = clip(2 * triangle pieces in the cell, S, max)
    lights_per_node=16,      # L sample lights per node (representative + L-1)
    max_lights_per_node=64,  # big nodes: L_k = clip(1 + E + ceil(sqrt(lights)), L, this)
    extreme_lights=8,        # of which the node's extreme lights along the 8 box diagonals
    oversample=1.0,          # area samples drawn per cell ~ oversample * S
    min_cell_points=1,       # cells with fewer surface samples get no entry
    seed=0,
    chunk_rays=1 << 20,      # rays per tracer call
)


# --------------------------------------------------------------------------
# light lists of the forest's nodes
# --------------------------------------------------------------------------
@dataclasses.dataclass
class ForestLayout:
    """Depth-first leaf order of a LightForest, computed level by level.

    Per node (K,): depth int32 (root 0), parent int32 (-1 at roots), start
    int64 (depth-first position of its first light), count int64 (its number
    of lights), rep_pos int64 (position of its representative). leaf_node
    (n_leaves,) int32: the leaf at each position; the lights of node k are
    ``forest.rep[leaf_node[start[k] : start[k] + count[k]]]`` (of kind
    ``forest.kind[k]``). levels: list of node-id arrays, one per depth."""

    depth: np.ndarray
    parent: np.ndarray
    start: np.ndarray
    count: np.ndarray
    rep_pos: np.ndarray
    leaf_node: np.ndarray
    levels: list

    @classmethod
    def of(cls, forest) -> "ForestLayout":
        n_nodes = forest.rep.shape[0]
        depth = np.full(n_nodes, -1, np.int32)
        parent = np.full(n_nodes, -1, np.int32)
        levels = []
        level = np.asarray(forest.roots, np.int64)
        d = 0
        while level.size:
            depth[level] = d
            levels.append(level)
            inner = level[~forest.leaf[level]]
            s, o = forest.shared[inner], forest.other[inner]
            parent[s] = inner
            parent[o] = inner
            level = np.concatenate([s, o]).astype(np.int64)
            d += 1
        # count: bottom-up, count(k) = count(shared) + count(other), 1 at a leaf
        count = forest.leaf.astype(np.int64)
        rep_pos = np.zeros(n_nodes, np.int64)
        for level in reversed(levels):
            inner = level[~forest.leaf[level]]
            count[inner] = count[forest.shared[inner]] + count[forest.other[inner]]
        # start: top-down, shared child first, then the other child
        start = np.zeros(n_nodes, np.int64)
        roots = np.asarray(forest.roots, np.int64)
        start[roots] = np.concatenate([[0], np.cumsum(count[roots])[:-1]])
        for level in levels:
            inner = level[~forest.leaf[level]]
            start[forest.shared[inner]] = start[inner]
            start[forest.other[inner]] = start[inner] + count[forest.shared[inner]]
        leaves = np.flatnonzero(forest.leaf)
        leaf_node = np.empty(int(count[roots].sum()), np.int32)
        leaf_node[start[leaves]] = leaves
        # the representative is the leaf reached through shared children
        rep_pos[leaves] = start[leaves]
        for level in reversed(levels):
            inner = level[~forest.leaf[level]]
            rep_pos[inner] = rep_pos[forest.shared[inner]]
        return cls(depth, parent, start, count, rep_pos, leaf_node, levels)

    def lights(self, forest, node: int) -> np.ndarray:
        """Light indices (within the node's kind) of one node (for tests)."""
        a = int(self.start[node])
        return forest.rep[self.leaf_node[a:a + int(self.count[node])]]


def light_targets(scene, forest, layout: ForestLayout):
    """Per depth-first position (n_leaves,): target (n_leaves,3) float32 (the
    light's position, or its unit direction towards the light for directional
    lights) and is_dir (n_leaves,) bool."""
    leaf = layout.leaf_node
    light = forest.rep[leaf]
    kind = forest.kind[leaf]
    sources = (scene.omni_position, scene.oriented_position, scene.directional_direction)
    target = np.zeros((leaf.size, 3), np.float32)
    for k, arr in enumerate(sources):
        sel = kind == k
        if sel.any():
            target[sel] = arr[light[sel]]
    return target, kind == 2


# --------------------------------------------------------------------------
# surface samples
# --------------------------------------------------------------------------
def surface_samples(tri_vertices, density: float, rng):
    """Area-weighted uniform points on the triangles: about ``density`` per
    square metre (stochastic rounding per triangle, at least one on every
    non-degenerate triangle). Returns position (N,3) float64, geometric unit
    normal (N,3) float64, triangle (N,) int64."""
    v = np.asarray(tri_vertices, np.float64)
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area2 = np.linalg.norm(cross, axis=1)                 # 2 * area
    ok = area2 > 1e-14 * max(float(area2.max(initial=0.0)), 1e-30)
    n_per = np.floor(0.5 * area2 * density + rng.random(area2.size)).astype(np.int64)
    n_per = np.where(ok, np.maximum(n_per, 1), 0)
    tri = np.repeat(np.arange(area2.size), n_per)
    # uniform barycentrics: s = sqrt(r1), (1 - s, s (1 - r2), s r2)
    r1, r2 = rng.random(tri.size), rng.random(tri.size)
    s = np.sqrt(r1)
    b1, b2 = s * (1 - r2), s * r2
    vt = v[tri]
    pos = vt[:, 0] + b1[:, None] * (vt[:, 1] - vt[:, 0]) + b2[:, None] * (vt[:, 2] - vt[:, 0])
    nrm = cross[tri] / area2[tri, None]
    return pos, nrm, tri


def clip_triangles_to_cells(tri_vertices, lo, cell_size, res, max_pairs=1 << 24, cells=None):
    """Each triangle clipped to each grid cell its bounding box overlaps
    (Sutherland-Hodgman against the cell's 6 planes, vectorised over the
    (triangle, cell) pairs); cells (sorted flat ids) or None: only the pairs
    of those cells. Returns tri (Q,) int64, cell_flat (Q,) int64,
    polygon (Q,9,3) float64 and count (Q,) int64 (vertices; < 3 when the
    triangle misses or only touches the cell)."""
    v = np.asarray(tri_vertices, np.float64)
    i0 = np.clip(np.floor((v.min(1) - lo) / cell_size).astype(np.int64), 0, res - 1)
    i1 = np.clip(np.floor((v.max(1) - lo) / cell_size).astype(np.int64), 0, res - 1)
    span = i1 - i0 + 1                                   # (T,3)
    n_pairs = span.prod(1)
    if int(n_pairs.sum()) > max_pairs:
        raise ValueError(f"visibility grid: {int(n_pairs.sum())} triangle-cell pairs; use larger cells")
    tri = np.repeat(np.arange(v.shape[0]), n_pairs)
    k = np.arange(tri.size) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    s = span[tri]
    ijk = i0[tri] + np.stack([k % s[:, 0], (k // s[:, 0]) % s[:, 1], k // (s[:, 0] * s[:, 1])], 1)
    cell_flat = ijk[:, 0] + res[0] * (ijk[:, 1] + res[1] * ijk[:, 2])
    if cells is not None:
        sel = np.isin(cell_flat, cells)
        tri, ijk, cell_flat, n_pairs = tri[sel], ijk[sel], cell_flat[sel], n_pairs
    poly = np.zeros((tri.size, 9, 3))
    poly[:, :3] = v[tri]
    count = np.full(tri.size, 3, np.int64)
    # a triangle inside one cell is its own polygon: clip only the others
    span_many = np.flatnonzero(n_pairs[tri] > 1)
    if span_many.size:
        poly[span_many], count[span_many] = _clip_polygons(
            poly[span_many], lo + ijk[span_many] * cell_size, lo + (ijk[span_many] + 1) * cell_size)
    return tri, cell_flat, poly, count


def _clip_polygons(poly, c_lo, c_hi):
    """Sutherland-Hodgman: triangles poly (Q,9,3) (first 3 slots used)
    clipped to boxes c_lo..c_hi (Q,3). Returns polygons (Q,9,3), count (Q,).
    Per plane only the polygons it cuts are processed; each edge (v_k,
    v_k+1) emits v_k if inside and the crossing v_k + t (v_k+1 - v_k),
    t = f_k / (f_k - f_k+1), if it crosses (f >= 0 inside)."""
    poly = poly.copy()
    q = poly.shape[0]
    count = np.full(q, 3, np.int64)
    slot = np.arange(9)
    for axis in range(3):
        for sign, bound in ((1.0, c_lo[:, axis]), (-1.0, c_hi[:, axis])):
            f_all = sign * (poly[:, :, axis] - bound[:, None])
            valid_all = slot[None, :] < count[:, None]
            rows = np.flatnonzero(np.any(valid_all & (f_all < 0), axis=1))
            if rows.size == 0:
                continue
            pr, f, cnt, valid = poly[rows], f_all[rows], count[rows], valid_all[rows]
            nxt = np.where(slot[None, :] + 1 < cnt[:, None], slot[None, :] + 1, 0)
            f_n = np.take_along_axis(f, nxt, 1)
            p_n = np.take_along_axis(pr, nxt[:, :, None], 1)
            inside, inside_n = f >= 0, f_n >= 0
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(inside != inside_n, f / (f - f_n), 0.0)
            cut = pr + t[:, :, None] * (p_n - pr)
            out = np.stack([pr, cut], 2).reshape(rows.size, 18, 3)
            keep = np.stack([valid & inside, valid & (inside != inside_n)], 2).reshape(rows.size, 18)
            dest = np.cumsum(keep, axis=1) - 1                          # compacted slot
            r, c = np.nonzero(keep & (dest < 9))
            new = np.zeros_like(pr)
            new[r, dest[r, c]] = out[r, c]
            poly[rows] = new
            count[rows] = np.minimum(keep.sum(1), 9)
    return poly, count


def polygon_points(tri_vertices, lo, cell_size, res, inset=0.01):
    """Vertices of every triangle clipped to every cell, moved ``inset`` of
    the way towards their polygon's centroid (inside the cell and the
    triangle, off its edges). A triangle inside one cell is its own polygon
    (no clipping, little memory for big meshes of small triangles). Returns
    position (N,3), unit geometric normal (N,3) float64, cell_flat (N,) int64
    (the clipped cell) and poly_cell (Q,) int64, the cell of every clipped
    polygon (one per triangle piece)."""
    v = np.asarray(tri_vertices, np.float64)
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-14 * max(float(area2.max(initial=0.0)), 1e-30)
    normal = cross / np.maximum(area2, 1e-300)[:, None]
    i0 = np.clip(np.floor((v.min(1) - lo) / cell_size).astype(np.int64), 0, res - 1)
    i1 = np.clip(np.floor((v.max(1) - lo) / cell_size).astype(np.int64), 0, res - 1)
    one = ok & np.all(i0 == i1, axis=1)
    # triangles inside one cell
    ts = np.flatnonzero(one)
    c1 = i0[ts, 0] + res[0] * (i0[ts, 1] + res[1] * i0[ts, 2])
    vt = v[ts]
    p1 = vt + inset * (vt.mean(1, keepdims=True) - vt)
    # the others, clipped
    tm = np.flatnonzero(ok & ~one)
    tri, cell_m, poly, count = clip_triangles_to_cells(v[tm], lo, cell_size, res)
    keep = count >= 3
    tri, cell_m, poly, count = tm[tri[keep]], cell_m[keep], poly[keep], count[keep]
    valid = np.arange(9)[None, :] < count[:, None]
    centroid = (poly * valid[:, :, None]).sum(1) / count[:, None]
    pm = poly + inset * (centroid[:, None, :] - poly)
    q, k = np.nonzero(valid)
    pos = np.concatenate([p1.reshape(-1, 3), pm[q, k]])
    nrm = np.concatenate([np.repeat(normal[ts], 3, axis=0), normal[tri[q]]])
    cell = np.concatenate([np.repeat(c1, 3), cell_m[q]])
    return pos, nrm, cell, np.concatenate([c1, cell_m])


def cell_samples(tri_vertices, lo, cell_size, res, cells, density, rng, inset=0.01):
    """The surface samples of the cells ``cells`` (sorted flat ids) only:
    every triangle clipped to each of them (clip_triangles_to_cells), the
    pieces' vertices moved ``inset`` towards their centroid (as
    polygon_points) and area-uniform random points on the pieces, about
    ``density`` per square metre (stochastic rounding per fan triangle of
    a piece, at least one per piece). Work and memory scale with the
    cells asked for, not with the triangles' whole area. Returns area
    points pos (N,3), normals (N,3), then vertex points v_pos (V,3), v_nrm
    (V,3), v_cell (V,) and poly_cell (Q,) as polygon_points."""
    v = np.asarray(tri_vertices, np.float64)
    cross = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    ok = np.flatnonzero(area2 > 1e-14 * max(float(area2.max(initial=0.0)), 1e-30))
    normal = cross / np.maximum(area2, 1e-300)[:, None]
    tri, cell_m, poly, count = clip_triangles_to_cells(v[ok], lo, cell_size, res, cells=cells)
    keep = count >= 3
    tri, cell_m, poly, count = ok[tri[keep]], cell_m[keep], poly[keep], count[keep]
    valid = np.arange(9)[None, :] < count[:, None]
    centroid = (poly * valid[:, :, None]).sum(1) / count[:, None]
    pm = poly + inset * (centroid[:, None, :] - poly)
    q, k = np.nonzero(valid)
    v_pos, v_nrm, v_cell = pm[q, k], normal[tri[q]], cell_m[q]
    # fan triangles (0, i, i + 1), i = 1 .. count - 2, of every piece
    q, i = np.nonzero(np.arange(1, 8)[None, :] < (count - 1)[:, None])
    i = i + 1
    a, b, c = poly[q, 0], poly[q, i], poly[q, i + 1]
    fan_area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    n_per = np.floor(fan_area * density + rng.random(q.size)).astype(np.int64)
    # at least one point per piece: on its first fan triangle
    n_per[np.r_[True, q[1:] != q[:-1]]] = np.maximum(n_per[np.r_[True, q[1:] != q[:-1]]], 1)
    f = np.repeat(np.arange(q.size), n_per)
    r1, r2 = rng.random(f.size), rng.random(f.size)
    sq = np.sqrt(r1)
    b1, b2 = sq * (1 - r2), sq * r2
    pos = a[f] + b1[:, None] * (b[f] - a[f]) + b2[:, None] * (c[f] - a[f])
    return pos, normal[tri[q[f]]], v_pos, v_nrm, v_cell, cell_m


def _rank_in_runs(keys_sorted):
    """Rank of each element within its run of equal keys (keys sorted)."""
    n = keys_sorted.size
    if n == 0:
        return np.zeros(0, np.int64)
    run_start = np.flatnonzero(np.r_[True, keys_sorted[1:] != keys_sorted[:-1]])
    run_len = np.diff(np.r_[run_start, n])
    return np.arange(n) - np.repeat(run_start, run_len)


# --------------------------------------------------------------------------
# what blocks the grid's rays
# --------------------------------------------------------------------------
def opaque_materials(scene) -> np.ndarray:
    """(M,) bool per material: it blocks every shadow ray at every point of
    its surface (surface.uniform_shadow == 0: covers all, or a mirror; NaN,
    evaluated per point, is not) and transmits nothing (transmission == 0
    in its constants and, for a node program of constant value, in the
    program's). Kept on the scene (as uniform_shadow)."""
    cached = getattr(scene, "_grid_opaque_materials", None)
    if cached is not None:
        return cached
    from . import node_programs
    from .surface import _programs, uniform_shadow
    blocks = uniform_shadow(scene) == 0                                    # (M,) (NaN: False)
    transmission = np.asarray(scene.mat_transmission, np.float32).reshape(blocks.size, -1)
    transmissive = transmission.max(axis=1, initial=0.0) > 0
    for m, program in enumerate(_programs(scene)):     # (one per material, a handful)
        if program is not None and blocks[m]:
            # (uniform_shadow gave 0: a program of constant value)
            t = node_programs.evaluate_constant(program)
            transmissive[m] |= float(np.max(np.asarray(t.transmission, np.float32))) > 0 or (
                t.rough_transmission is not None and float(np.max(t.rough_transmission)) > 0)
    out = blocks & ~transmissive
    try:
        scene._grid_opaque_materials = out
    except AttributeError:   # (a stand-in without the field)
        pass
    return out


def grid_occluders(scene) -> np.ndarray:
    """(T,) bool: the triangles that may block the grid's rays, those of
    opaque_materials (see the module docstring)."""
    return opaque_materials(scene)[np.asarray(scene.tri_material, np.int64)]


class _NoOccluder:
    """The tracer of a scene with nothing opaque: no ray is blocked."""

    def occluded(self, origin, direction, tfar, threads=None):
        return np.zeros(np.shape(origin)[0], bool)


def occluder_tracer(scene, tracer):
    """The tracer the grid's rays are traced with: ``tracer`` itself when
    every triangle is opaque, else an Embree scene of the opaque triangles
    (lightsets.subset_tracer, built once per tracer and mask)."""
    mask = grid_occluders(scene)
    if mask.all():
        return tracer
    if not mask.any():
        return _NoOccluder()
    from .lightsets import subset_tracer
    return subset_tracer(tracer, mask)


# --------------------------------------------------------------------------
# shadow rays from cell samples to node lights
# --------------------------------------------------------------------------
@dataclasses.dataclass
class RayEnds:
    """The render's shadow-ray ends for the grid's rays: scene (its Soft
    Falloff spheres, sphere_lights.py), light (n_leaves,) int64 the oriented
    light at each depth-first position (-1: another kind), tracer the
    scene's (all triangles: sphere_lights.cut_rows)."""
    scene: object
    light: np.ndarray
    tracer: object

    @classmethod
    def of(cls, scene, forest, layout, tracer) -> "RayEnds | None":
        """None when no light has Soft Falloff (every ray ends on its light)."""
        from .scene import LIGHT_KINDS
        leaf = layout.leaf_node
        oriented = forest.kind[leaf] == LIGHT_KINDS.index("oriented")
        light = np.where(oriented, forest.rep[leaf], -1).astype(np.int64)
        r = ray_end_radius(scene, np.maximum(light, 0))
        if r is None or not (r[oriented] > 0).any():
            return None
        return cls(scene, light, tracer)

    def apply(self, origin, normal, lpos, direction, tfar, eps) -> None:
        """direction (R,3), tfar (R,) of rays from origin (R,3) (normal (R,3)
        on the light's side) to the lights at lpos (R,), set in place."""
        grid_ray_ends(origin, normal, self.light[lpos], self.scene, direction, tfar, eps, self.tracer)


def _clear_rays(tracer, x, n, target, is_dir, eps, chunk_rays, ends=None, lpos=None):
    """(R,) bool: True where the ray from surface point x (R,3) towards the
    light target (R,3) is clear. eps: shadow.shadow_offset(scene), the
    offsets' ray-length term; each ray's own are the render's
    (shadow.point_offset): the origin is offset by e_x = point_offset(x)
    along the geometric normal n (R,3) on the light's side,
    o = x + sign(dot(n, y - x)) * e_x * n; the ray stops e_y =
    point_offset(y) short of a positional light (tfar = |y - o| - e_y);
    directional rays (is_dir, y the unit direction towards the light) are
    unbounded. ends (RayEnds or None) with lpos (R,) the lights' depth-first
    positions: the rays to Soft Falloff spheres' lights end where the
    render's do (on Cycles' disk, sphere_lights.grid_ray_ends). float32
    throughout."""
    out = np.empty(x.shape[0], bool)
    for a in range(0, x.shape[0], chunk_rays):
        b = min(a + chunk_rays, x.shape[0])
        xa, na, ya, da = x[a:b], n[a:b], target[a:b], is_dir[a:b]
        any_dir = bool(da.any())
        e_x = point_offset(xa, eps)                                     # (r,) eps at the start
        w = np.where(da[:, None], ya, ya - xa) if any_dir else ya - xa
        side = np.where(np.einsum("ij,ij->i", na, w) >= 0, np.float32(1), np.float32(-1))
        origin = xa + (side * e_x)[:, None] * na
        if any_dir:
            w = np.where(da[:, None], ya, ya - origin)
        else:
            w = ya - origin
        dist = np.sqrt(np.einsum("ij,ij->i", w, w))
        direction = w / np.maximum(dist, np.float32(1e-30))[:, None]
        tfar = dist
        if ends is not None:
            ends.apply(origin, side[:, None] * na, lpos[a:b], direction, tfar, np.float32(0))
        tfar = tfar - point_offset(ya, eps)                             # - e_y
        if any_dir:
            tfar = np.where(da, np.float32(1e30), tfar)
        blocked = tracer.occluded(origin, direction, tfar)
        # a light (almost) on the surface point counts as seen
        out[a:b] = ~blocked | (tfar <= e_x)
    return out


# Directions for the extreme lights of a node: the 8 box diagonals, then the
# 6 axes (order of use when fewer sample lights are asked for).
EXTREME_DIRECTIONS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
                              + [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                              np.float64)


def node_extremes(forest, layout, target, directions=EXTREME_DIRECTIONS):
    """(K, D) int64: for every node and direction u_d the depth-first position
    of the node's light with the largest dot(y, u_d) (y the light's position
    or direction), bottom-up: ext(k) = the better of ext(shared), ext(other).
    These approximate the vertices of the convex hull of the node's lights:
    for one convex occluder, if a point sees any light of a convex cluster it
    sees one of the hull's vertices."""
    n_nodes = forest.rep.shape[0]
    proj = target.astype(np.float64) @ directions.T                  # (n_leaves, D)
    ext = np.zeros((n_nodes, directions.shape[0]), np.int64)
    leaves = np.flatnonzero(forest.leaf)
    ext[leaves] = layout.start[leaves][:, None]
    cols = np.arange(directions.shape[0])
    for level in reversed(layout.levels):
        inner = level[~forest.leaf[level]]
        a, b = ext[forest.shared[inner]], ext[forest.other[inner]]
        ext[inner] = np.where(proj[a, cols] >= proj[b, cols], a, b)
    return ext


def _sample_positions(layout, extremes, use_ext, nodes, j, n_lights_per_node, rng):
    """Depth-first light positions (R,) for sample index j (R,) of nodes (R,):
    j = 0 is the representative, j = 1..E the node's extreme lights
    (extremes (K, E)) where use_ext[node] (E = 0 elsewhere), j > E a random
    light of stratum j - 1 - E of the L - 1 - E strata over the node's
    depth-first range."""
    n_ext = np.where(use_ext[nodes], extremes.shape[1], 0)
    start, count = layout.start[nodes], layout.count[nodes]
    strata = np.maximum(n_lights_per_node - 1 - n_ext, 1)
    u = (np.maximum(j - 1 - n_ext, 0) + rng.random(nodes.size)) / strata
    pos = start + np.minimum((u * count).astype(np.int64), count - 1)
    if extremes.shape[1]:
        e = extremes[nodes, np.clip(j - 1, 0, extremes.shape[1] - 1)]
        pos = np.where((j >= 1) & (j <= n_ext), e, pos)
    return np.where(j == 0, layout.rep_pos[nodes], pos)


# --------------------------------------------------------------------------
# the grid
# --------------------------------------------------------------------------
@dataclasses.dataclass
class VisibilityGrid:
    """Uniform grid with, per surface cell, the tested nodes invisible from it.

    lo (3,) float64 grid origin, cell_size (3,) float64, resolution (3,)
    int64 (nx, ny, nz); cell_flat (C,) int64 sorted flat ids
    ix + nx * (iy + ny * iz) of the C surface cells; tested_nodes (N_t,)
    int32 forest ids of the tested nodes; node_tested (K,) int32 index into
    tested_nodes of each node's deepest tested ancestor-or-self (-1: none);
    marks (C, N_t) bool, True = invisible from the cell; stats: dict of build
    figures; from_cache: loaded from disk; key / path: cache key and file."""

    lo: np.ndarray
    cell_size: np.ndarray
    resolution: np.ndarray
    cell_flat: np.ndarray
    tested_nodes: np.ndarray
    node_tested: np.ndarray
    marks: np.ndarray
    stats: dict = dataclasses.field(default_factory=dict)
    params: dict = dataclasses.field(default_factory=dict)
    from_cache: bool = False
    key: str = ""
    path: str = ""
    # What went wrong with the cache when this grid was loaded or built (a
    # damaged entry rebuilt, a store that failed): reported by every render
    # that uses the grid.
    warnings: list = dataclasses.field(default_factory=list)
    # (C,) int64: the shadow rays the build traced for each cell (row of
    # cell_flat; what a cell's build cost, for the adaptive grid's pilot,
    # visgrid_frame.py); None for a grid read from the cache
    cell_rays: np.ndarray | None = None

    def __post_init__(self):
        n_grid = int(np.prod(self.resolution))
        self._dense = None
        if n_grid <= (1 << 24):
            self._dense = np.full(n_grid, -1, np.int32)
            self._dense[self.cell_flat] = np.arange(self.cell_flat.size, dtype=np.int32)

    # -- lookups -------------------------------------------------------------
    @property
    def n_cells(self) -> int:
        return int(self.cell_flat.size)

    def cell_of(self, position) -> np.ndarray:
        """Surface-cell index (P,) int32 of positions (P,3); -1 outside the
        grid or in a cell with no entry (nothing is invisible from there)."""
        p = np.asarray(position, np.float64).reshape(-1, 3)
        idx = np.floor((p - self.lo) / self.cell_size)
        inside = np.all((idx >= 0) & (idx < self.resolution), axis=1) & np.all(np.isfinite(idx), axis=1)
        idx = np.where(inside[:, None], idx, 0).astype(np.int64)
        flat = idx[:, 0] + self.resolution[0] * (idx[:, 1] + self.resolution[1] * idx[:, 2])
        if self._dense is not None:
            cell = self._dense[flat]
        else:
            k = np.minimum(np.searchsorted(self.cell_flat, flat), max(self.cell_flat.size - 1, 0))
            cell = np.where(self.cell_flat[k] == flat, k, -1).astype(np.int32) if self.cell_flat.size \
                else np.full(flat.size, -1, np.int32)
        return np.where(inside, cell, -1).astype(np.int32)

    def invisible(self, cell, node) -> np.ndarray:
        """(E,) bool for pairs cell (E,) (from cell_of), node (E,) forest ids:
        True if the node or one of its tested ancestors is marked invisible
        from the cell. O(1) per pair: marks[cell, node_tested[node]]. Nodes
        beyond the grid's forest (the VPL tree that render.Renderer appends
        after the direct trees the grid was built on) are never invisible."""
        cell = np.asarray(cell, np.int64)
        node = np.asarray(node, np.int64)
        n_known = self.node_tested.shape[0]
        if node.size and node.max() >= n_known:
            t = np.full(node.shape, -1, self.node_tested.dtype)
            known = node < n_known
            t[known] = self.node_tested[node[known]]
        else:
            t = self.node_tested[node]
        ok = (cell >= 0) & (t >= 0)
        out = np.zeros(cell.shape, bool)
        out[ok] = self.marks[cell[ok], t[ok]]
        return out

    def invisible_at(self, position, node) -> np.ndarray:
        """invisible(cell_of(position (E,3)), node (E,))."""
        return self.invisible(self.cell_of(position), node)

    @property
    def invisible_fraction(self) -> float:
        """Fraction of (surface cell, tested node) pairs marked invisible."""
        return float(self.marks.mean()) if self.marks.size else 0.0

    # -- build ---------------------------------------------------------------
    @classmethod
    def build(cls, scene, forest, tracer, cancel=None, cells=None, cell_budget=None, **params) -> "VisibilityGrid":
        """Sampled visibility preprocess (see the module docstring).

        cancel: a callback checked between batches of rays; True raises
        cancel.Cancelled (nothing is built or cached). cells: optional flat
        cell ids (ix + nx * (iy + ny * iz) of grid_geometry): build only
        those of them that hold surface (the adaptive frame grid,
        visgrid_frame.py); None: every surface cell. cell_budget (M,)
        float, with cells (M,): the most shadow rays each cell may cost
        (what it can save, visgrid_frame.py; inf: no cap); a cell whose
        rays pass it is abandoned at the end of the ray round that passed
        it (the round doubles the pair's rays, so a cell costs at most
        about twice its budget plus one level's first rays) and left out
        of the grid (nothing is invisible from it: plain Lightcuts, never
        wrong); its rays stay in stats["rays"] and its flat id in
        stats["abandoned"].

        params (defaults in DEFAULT_PARAMS): cell_size (float or (3,)) or
        resolution (nx, ny, nz) or max_cells (cells along the longest axis);
        max_depth (nodes of depth <= max_depth are tested); points_per_cell S;
        max_points_per_cell, points_per_triangle (S_c = clip(points_per_triangle
        * triangle pieces, S, max_points_per_cell)); lights_per_node L,
        max_lights_per_node, extreme_lights (L_k = clip(1 + E + ceil(sqrt(
        count_k)), L, max_lights_per_node), E extremes of positional nodes);
        oversample (area samples drawn ~ oversample * S per cell-sized patch);
        min_cell_points; seed; chunk_rays."""
        p = _resolve_params(params)
        t0 = time.perf_counter()
        scene_tracer = tracer
        tracer = occluder_tracer(scene, tracer)     # (only opaque surfaces block the grid's rays)
        rng = np.random.default_rng(p["seed"])
        layout, target, is_dir = _forest_lights(scene, forest)
        ends = RayEnds.of(scene, forest, layout, scene_tracer)   # (Soft Falloff: the render's ray ends)
        eps = shadow_offset(scene)
        lo, cell_size, res = _grid_geometry(scene, p)
        # Surface samples: density so that a cell-sized planar patch
        # (area ~ h^2, h the middle cell extent) gets ~ oversample * S points.
        h2 = float(np.sort(cell_size)[1]) ** 2
        density = p["oversample"] * p["points_per_cell"] / h2
        if cells is None:
            pos, nrm, _ = surface_samples(scene.tri_vertices, density, rng)
            # Plus the vertices of the triangles clipped to the cells: the
            # extreme points of the cell's surface (for one convex occluder the
            # lit part of a convex patch, if any, holds one of its vertices).
            v_pos, v_nrm, v_cell, poly_cell = polygon_points(scene.tri_vertices, lo, cell_size, res)
        else:
            # Only these cells (flat ids): the same two kinds of points, on
            # the triangles' pieces in them, with a seed of their own (a
            # cell's samples depend on the batch it was built in, never on
            # the camera: statistically the same test).
            cell_budget_cells = np.asarray(cells, np.int64).ravel()   # (M,) the budget's order
            cells = np.unique(np.asarray(cells, np.int64))
            rng = np.random.default_rng([p["seed"], cells.size, int(cells[0]) if cells.size else 0,
                                         int(cells.sum() % (1 << 62))])
            tri_vertices = scene.tri_vertices[_triangles_touching(scene.tri_vertices, lo, cell_size, res, cells)]
            pos, nrm, v_pos, v_nrm, v_cell, poly_cell = cell_samples(tri_vertices, lo, cell_size, res, cells,
                                                                     density, rng)
        cell_flat, cell_off, pts, nrms = _pick_cell_points(
            pos, nrm, v_pos, v_nrm, v_cell, poly_cell, lo, cell_size, res, p["points_per_cell"],
            p["max_points_per_cell"], p["points_per_triangle"], p["min_cell_points"], rng)
        if cells is not None:
            keep = np.isin(cell_flat, cells)
            n_c = np.diff(cell_off)
            rows = np.repeat(keep, n_c)
            cell_flat, pts, nrms = cell_flat[keep], pts[rows], nrms[rows]
            cell_off = np.r_[0, np.cumsum(n_c[keep])]
        n_cells = cell_flat.size
        budget = None                                   # (C,) most rays per built cell, or None
        if cells is not None and cell_budget is not None:
            cb = np.broadcast_to(np.asarray(cell_budget, np.float64), (np.size(cell_budget),))
            order_b = np.argsort(np.asarray(cell_budget_cells, np.int64), kind="stable")
            sorted_ids = np.asarray(cell_budget_cells, np.int64)[order_b]
            k = np.minimum(np.searchsorted(sorted_ids, cell_flat), max(sorted_ids.size - 1, 0))
            budget = np.where(sorted_ids[k] == cell_flat, cb[order_b][k], np.inf) if sorted_ids.size else None
        # (N, 3) float32: point i of cell c at row cell_off[c] + i
        pts_flat = np.ascontiguousarray(pts, np.float32)
        nrms_flat = np.ascontiguousarray(nrms, np.float32)
        t_samples = time.perf_counter() - t0

        # Tested nodes: every node of depth <= max_depth, in level order.
        n_levels = min(p["max_depth"] + 1, len(layout.levels))
        tested = np.concatenate(layout.levels[:n_levels]).astype(np.int32)
        tested_index = np.full(forest.rep.shape[0], -1, np.int32)
        tested_index[tested] = np.arange(tested.size, dtype=np.int32)
        node_tested = _deepest_tested(forest, layout, tested_index)
        marks = np.zeros((n_cells, tested.size), bool)

        L = p["lights_per_node"]
        n_ext = min(p["extreme_lights"], L - 1, EXTREME_DIRECTIONS.shape[0])
        fc = _tri_cache(forest.rep)
        if ("extremes", n_ext) not in fc:
            fc[("extremes", n_ext)] = node_extremes(forest, layout, target, EXTREME_DIRECTIONS[:n_ext])
        extremes = fc[("extremes", n_ext)]
        # Not for directional lights: the sky seen through a window is an
        # interior patch of directions, found by the random samples (measured:
        # 5x more false-invisible points with extremes on room_with_mixed_lights).
        use_ext = forest.kind != 2
        # Lights per node: L, more for big nodes, whose few visible lights
        # (a subtree seen through a doorway) the random samples must hit:
        # L_k = clip(1 + E_k + ceil(sqrt(count_k)), L, max_lights_per_node).
        n_ext_node = np.where(use_ext, extremes.shape[1], 0)
        L_node = np.clip(1 + n_ext_node + np.ceil(np.sqrt(layout.count)).astype(np.int64), L,
                         max(L, p["max_lights_per_node"]))
        rays = pairs_traced = 0
        cell_rays = np.zeros(n_cells, np.int64)        # (C,) rays traced per cell
        pc = np.repeat(np.arange(n_cells, dtype=np.int64), len(forest.roots))
        pn = np.tile(np.asarray(forest.roots, np.int64), n_cells)
        pw = np.full(pc.size, -1, np.int64)             # witness position, -1: none
        abandoned = np.zeros(n_cells, bool)            # (C,) over its budget: left out
        for d in range(n_levels):
            if budget is not None:                      # (the abandoned cells' pairs: no more rays)
                live = ~abandoned[pc]
                pc, pn, pw = pc[live], pn[live], pw[live]
            if pc.size == 0:
                break
            need = pw < 0
            q = np.flatnonzero(need)
            pairs_traced += q.size
            left = None if budget is None else budget - cell_rays       # (C,) rays each cell may still cost
            vis_q, wit_q, pair_rays = _test_pairs(tracer, pts_flat, nrms_flat, cell_off, pc[q], pn[q], layout,
                                                  extremes, use_ext, target, is_dir, L_node, eps,
                                                  p["chunk_rays"], rng, cancel, ends, left)
            rays += int(pair_rays.sum())
            cell_rays += np.bincount(pc[q], weights=pair_rays, minlength=n_cells).astype(np.int64)
            if budget is not None:
                abandoned |= cell_rays > budget
            visible = ~need
            visible[q] = vis_q
            pw[q] = wit_q
            inv = ~visible & ~abandoned[pc]
            marks[pc[inv], tested_index[pn[inv]]] = True
            if d + 1 >= n_levels:
                break
            # visible inner nodes: both children go to the next level; the
            # child holding the witness light is visible already.
            go = visible & ~forest.leaf[pn]
            c_cell, c_node, c_wit = pc[go], pn[go], pw[go]
            kids = np.stack([forest.shared[c_node], forest.other[c_node]], 1).astype(np.int64)
            k_start = layout.start[kids]
            k_wit = np.where((c_wit[:, None] >= k_start) & (c_wit[:, None] < k_start + layout.count[kids]),
                             c_wit[:, None], -1)
            pc = np.repeat(c_cell, 2)
            pn = kids.reshape(-1)
            pw = k_wit.reshape(-1)

        # Children of invisible nodes were not tested: they inherit the mark.
        for level in layout.levels[1:n_levels]:
            marks[:, tested_index[level]] |= marks[:, tested_index[layout.parent[level]]]
        abandoned_flat = cell_flat[abandoned]
        if abandoned.any():                             # (over budget: no entry, nothing invisible from them)
            cell_flat, marks, cell_rays = cell_flat[~abandoned], marks[~abandoned], cell_rays[~abandoned]
            n_cells = cell_flat.size

        stats = dict(
            seconds=time.perf_counter() - t0, sample_seconds=t_samples, rays=int(rays),
            surface_samples=int(pos.shape[0]), cells=int(n_cells), grid_cells=int(np.prod(res)),
            cells_requested=int(cells.size) if cells is not None else -1,
            tested_nodes=int(tested.size), pairs=int(marks.size), pairs_traced=int(pairs_traced),
            invisible_pairs=int(marks.sum()),
            invisible_fraction=float(marks.mean()) if marks.size else 0.0,
            abandoned=[int(c) for c in abandoned_flat])
        return cls(lo=lo, cell_size=cell_size, resolution=res, cell_flat=cell_flat, tested_nodes=tested,
                   node_tested=node_tested, marks=marks, stats=stats, params=p, cell_rays=cell_rays)

    # -- cache ---------------------------------------------------------------
    @staticmethod
    def cache_key(scene, forest, **params) -> str:
        """sha256 of the triangles, every light array, the forest structure,
        the occluders (grid_occluders) and the resolved build parameters.
        The camera is not part of it."""
        p = _resolve_params(params)
        arrays = {name: getattr(scene, name) for name in (
            "tri_vertices", "omni_position", "omni_intensity", "omni_spot_axis", "omni_spot_cos_half",
            "omni_spot_blend", "oriented_position", "oriented_normal", "oriented_intensity",
            "directional_direction", "directional_irradiance")}
        for name in ("rep", "kind", "shared", "other", "leaf", "roots", "bbox_min", "bbox_max"):
            arrays["forest_" + name] = getattr(forest, name)
        # The spheres' fields: the forest is built from the light arrays
        # above alone (lightforest.py reads none of them); a spot's cone and
        # Soft Falloff's factor only scale what a ray brings, by factors <= 1
        # (sphere_lights.py), and are left out; but a Soft Falloff sphere's
        # rays end on Cycles' disk (the render's and the grid's:
        # RayEnds), whose radius r decides where (with the lights' positions
        # and normals above, c = y - r n_y, and the triangles: cut_rows), so
        # each oriented light's r (0: no Soft Falloff) is in the key (a grid
        # proven for rays to the sphere is not for rays to the disk)
        ray_r = ray_end_radius(scene, np.arange(scene.oriented_position.shape[0]))
        if ray_r is not None:               # (none: the key of a scene without Soft Falloff is unchanged)
            arrays["ray_end_radius"] = ray_r
        arrays["occluders"] = np.packbits(grid_occluders(scene))     # (a material edit rebuilds)
        return _cache.content_key(CACHE_TAG, arrays, p)

    @classmethod
    def load_or_build(cls, scene, forest, tracer, cache_dir: str | None = None, cancel=None,
                      **params) -> "VisibilityGrid":
        """The grid from ``cache_dir`` (default ``cache.default_cache_dir()``)
        when an entry with this scene's key exists (``from_cache`` True),
        else built and stored (``from_cache`` False). An entry that cannot be
        read or does not pass _from_arrays' checks is rebuilt and replaced;
        a store that fails (a read-only or full cache folder) leaves the grid
        usable. Both add a message to ``grid.warnings`` (the render reports
        them); the cache folder is then kept under cache.max_cache_bytes()."""
        t0 = time.perf_counter()
        p = _resolve_params(params)
        key = cls.cache_key(scene, forest, **p)
        folder = cache_dir or _cache.default_cache_dir()
        path = os.path.join(folder, f"{CACHE_PREFIX}{key[:40]}.npz")
        warnings = []
        try:
            data = _cache.load_entry(path)
            grid = None if data is None else cls._from_arrays(data, forest, key)
        except _cache.DamagedEntry as exc:
            warnings.append(f"Visibility grid: the cache entry {path} is damaged ({exc}); "
                            "it was rebuilt and replaced")
            grid = None
        if grid is not None:
            grid.from_cache, grid.key, grid.path = True, key, path
            grid.stats["load_seconds"] = time.perf_counter() - t0      # key + read
            return grid
        grid = cls.build(scene, forest, tracer, cancel=cancel, **p)
        grid.key, grid.path = key, path
        try:
            _cache.save_npz(path, **grid._to_arrays())
            _cache.evict(folder, prefix=CACHE_PREFIX, keep=path)
        except (OSError, ValueError) as exc:         # a read-only cache is not fatal
            grid.stats["cache_error"] = str(exc)
            reason = getattr(exc, "strerror", None) or str(exc)
            warnings.append(f"Visibility grid: cannot save the preprocess in the cache folder {folder} "
                            f"({reason}); it is recomputed at every render (set LIGHTCUTS_CACHE_DIR "
                            "to a writable folder)")
        grid.warnings = warnings
        return grid

    def _to_arrays(self) -> dict:
        return dict(
            key=np.asarray(self.key), format=np.asarray(FORMAT_VERSION), lo=self.lo,
            cell_size=self.cell_size, resolution=self.resolution, cell_flat=self.cell_flat,
            tested_nodes=self.tested_nodes, marks_packed=np.packbits(self.marks, axis=1),
            n_tested=np.asarray(self.tested_nodes.size),
            stats=np.asarray(json.dumps(self.stats)), params=np.asarray(json.dumps(self.params)))

    @classmethod
    def _from_arrays(cls, data: dict, forest, key: str) -> "VisibilityGrid":
        """The grid of a cache entry, checked against this forest: every
        field present with its dtype kind and shape, finite grid geometry,
        sorted unique cells inside the grid, tested nodes inside the forest,
        marks of shape (C, ceil(N_t / 8)). cache.DamagedEntry if not."""
        def field(name, kind, ndim):
            if name not in data:
                raise _cache.DamagedEntry(f"field {name!r} missing")
            a = data[name]
            if a.dtype.kind not in kind or a.ndim != ndim:
                raise _cache.DamagedEntry(f"field {name!r} has dtype {a.dtype} and shape {a.shape}")
            return a
        if str(field("key", "U", 0)) != key:
            raise _cache.DamagedEntry("its key does not match its name")
        if int(field("format", "iu", 0)) != FORMAT_VERSION:
            raise _cache.DamagedEntry(f"format {int(data['format'])}, expected {FORMAT_VERSION}")
        lo = field("lo", "f", 1).astype(np.float64)
        cell_size = field("cell_size", "f", 1).astype(np.float64)
        res = field("resolution", "iu", 1).astype(np.int64)
        if lo.shape != (3,) or cell_size.shape != (3,) or res.shape != (3,):
            raise _cache.DamagedEntry("grid geometry is not 3-dimensional")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(cell_size)) and np.all(cell_size > 0)
                and np.all(res >= 1) and np.all(res <= 1 << 20)):
            raise _cache.DamagedEntry("grid geometry out of range")
        cell_flat = field("cell_flat", "iu", 1).astype(np.int64)
        if cell_flat.size and (cell_flat[0] < 0 or cell_flat[-1] >= int(np.prod(res))
                               or np.any(np.diff(cell_flat) <= 0)):
            raise _cache.DamagedEntry("cell ids out of range or not sorted")
        tested = field("tested_nodes", "iu", 1).astype(np.int64)
        n_tested = int(field("n_tested", "iu", 0))
        n_nodes = forest.rep.shape[0]
        if tested.size != n_tested or (tested.size and (tested.min() < 0 or tested.max() >= n_nodes)) \
                or np.unique(tested).size != tested.size:
            raise _cache.DamagedEntry("tested nodes out of range for this scene's light trees")
        packed = field("marks_packed", "u", 2)
        if packed.dtype != np.uint8 or packed.shape != (cell_flat.size, (n_tested + 7) // 8):
            raise _cache.DamagedEntry(f"marks of shape {packed.shape}, expected "
                                      f"({cell_flat.size}, {(n_tested + 7) // 8})")
        try:
            stats = json.loads(str(field("stats", "U", 0)))
            params = json.loads(str(field("params", "U", 0)))
        except ValueError as exc:
            raise _cache.DamagedEntry(f"unreadable stats: {exc}") from None
        marks = np.unpackbits(packed, axis=1, count=n_tested).astype(bool)
        tested = tested.astype(np.int32)
        tested_index = np.full(n_nodes, -1, np.int32)
        tested_index[tested] = np.arange(tested.size, dtype=np.int32)
        node_tested = _deepest_tested(forest, ForestLayout.of(forest), tested_index)
        return cls(lo=lo, cell_size=cell_size, resolution=res, cell_flat=cell_flat, tested_nodes=tested,
                   node_tested=node_tested, marks=marks, stats=stats if isinstance(stats, dict) else {},
                   params=params if isinstance(params, dict) else {})


def merged(a: "VisibilityGrid | None", b: "VisibilityGrid") -> "VisibilityGrid":
    """One grid holding the cells of a and b (built with the same geometry
    and tested nodes; a cell in both keeps a's marks). a None: b."""
    if a is None:
        return b
    if not (np.array_equal(a.resolution, b.resolution) and np.array_equal(a.tested_nodes, b.tested_nodes)
            and np.allclose(a.lo, b.lo) and np.allclose(a.cell_size, b.cell_size)):
        raise ValueError("visibility grids of different geometry or tested nodes cannot be merged")
    new = ~np.isin(b.cell_flat, a.cell_flat)
    cell_flat = np.concatenate([a.cell_flat, b.cell_flat[new]])
    marks = np.concatenate([a.marks, b.marks[new]])
    order = np.argsort(cell_flat, kind="stable")
    stats = dict(a.stats)
    for name in ("seconds", "rays", "invisible_pairs", "pairs_traced"):
        stats[name] = a.stats.get(name, 0) + b.stats.get(name, 0)
    stats["cells"] = int(cell_flat.size)
    stats["pairs"] = int(marks.size)
    stats["invisible_fraction"] = float(marks.mean()) if marks.size else 0.0
    cell_rays = None
    if a.cell_rays is not None and b.cell_rays is not None:
        cell_rays = np.concatenate([a.cell_rays, b.cell_rays[new]])[order]
    return VisibilityGrid(lo=a.lo, cell_size=a.cell_size, resolution=a.resolution,
                          cell_flat=cell_flat[order], tested_nodes=a.tested_nodes, node_tested=a.node_tested,
                          marks=marks[order], stats=stats, params=a.params, key=a.key, path=a.path,
                          cell_rays=cell_rays)


def grid_geometry(scene, **params):
    """lo (3,) float64, cell_size (3,) float64, resolution (3,) int64 of the
    grid that VisibilityGrid.build lays over the scene with these params."""
    return _grid_geometry(scene, _resolve_params(params))


def flat_cell_ids(position, lo, cell_size, res) -> np.ndarray:
    """(P,) int64 flat cell id ix + nx * (iy + ny * iz) of positions (P,3);
    -1 outside the grid."""
    p = np.asarray(position, np.float64).reshape(-1, 3)
    idx = np.floor((p - lo) / cell_size)
    inside = np.all((idx >= 0) & (idx < res), axis=1) & np.all(np.isfinite(idx), axis=1)
    idx = np.where(inside[:, None], idx, 0).astype(np.int64)
    flat = idx[:, 0] + res[0] * (idx[:, 1] + res[1] * idx[:, 2])
    return np.where(inside, flat, -1)


# Positions per batch of cell_counts and points_in_cells: their temporaries
# (~100 B per position in flat_cell_ids) are bounded by a batch, not by the
# frame's shading points (docs/PERFORMANCE.md, "Memory and scale").
CELL_BATCH_POINTS = 1 << 16


def cell_counts(position, lo, cell_size, res) -> tuple:
    """(cells (M,) int64 sorted, counts (M,) int64): the flat ids of the
    cells holding positions (P,3) and how many positions each holds
    (outside the grid: not counted), in batches of CELL_BATCH_POINTS (no
    per-position array of all P). = np.unique(ids[ids >= 0], return_counts=True)."""
    cells, counts = np.zeros(0, np.int64), np.zeros(0, np.int64)
    for a in range(0, len(position), CELL_BATCH_POINTS):   # (a loop per batch of positions)
        ids = flat_cell_ids(position[a:a + CELL_BATCH_POINTS], lo, cell_size, res)
        c, k = np.unique(ids[ids >= 0], return_counts=True)
        cells, where = np.unique(np.concatenate([cells, c]), return_inverse=True)
        counts = np.bincount(where, weights=np.concatenate([counts, k]), minlength=cells.size).astype(np.int64)
    return cells, counts


def points_in_cells(position, lo, cell_size, res, cells) -> np.ndarray:
    """(K,) int64 sorted indices of the positions (P,3) inside ``cells``
    (flat ids), in batches of CELL_BATCH_POINTS
    (= np.flatnonzero(np.isin(flat_cell_ids(position, ...), cells)))."""
    parts = [np.flatnonzero(np.isin(flat_cell_ids(position[a:a + CELL_BATCH_POINTS], lo, cell_size, res),
                                    cells)) + a
             for a in range(0, len(position), CELL_BATCH_POINTS)]
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


# Per triangle array (by identity, while it lives): its bounds and the
# triangles' ranges of cells per grid geometry. The adaptive frame grid
# builds a few batches of cells per render; these are the same every time.
_TRI_CACHE: dict = {}


def _tri_cache(tri_vertices) -> dict:
    entry = _TRI_CACHE.get(id(tri_vertices))
    if entry is None or entry[0]() is not tri_vertices:
        key = id(tri_vertices)
        entry = (weakref.ref(tri_vertices, lambda _ref, key=key: _TRI_CACHE.pop(key, None)), {})
        _TRI_CACHE[key] = entry
    return entry[1]


def _forest_lights(scene, forest):
    """(ForestLayout, light targets, is_dir), kept per forest (by its rep
    array) and light arrays."""
    c = _tri_cache(forest.rep)
    key = ("lights", id(scene.omni_position), id(scene.oriented_position), id(scene.directional_direction))
    if key not in c:
        layout = ForestLayout.of(forest)
        c[key] = (layout,) + light_targets(scene, forest, layout)
    return c[key]


def _scene_bounds(scene):
    """scene.bounds(): (min (3,), max (3,)) float64 of the triangles'
    vertices. Scene.bounds is their one home (scene._vertex_bounds, kept
    per triangle array there); this name stays for _shadow_offset alone."""
    return scene.bounds()


# Triangles per run of _tri_cell_ranges' float64 bounds (its temporaries:
# ~100 B per triangle of a run, not of the scene).
RANGE_BATCH_TRIANGLES = 1 << 18


def _tri_cell_ranges(tri_vertices, lo, cell_size, res):
    """Per triangle (T,3): the first and last cell index along each axis of
    its bounding box (kept per triangle array and geometry), int16 when
    every index fits (resolution < 2^15 on every axis), else int32: 12 B
    per triangle (48 B as int64; 113 MiB at the night city's 2.46M
    triangles, docs/PERFORMANCE.md), computed in runs of
    RANGE_BATCH_TRIANGLES (the same values)."""
    c = _tri_cache(tri_vertices)
    key = ("ranges", tuple(np.asarray(lo, np.float64)), tuple(np.asarray(cell_size, np.float64)),
           tuple(np.asarray(res, np.int64)))
    if key not in c:
        v = np.asarray(tri_vertices)
        res = np.asarray(res, np.int64)
        dtype = np.int16 if int(res.max()) < (1 << 15) else np.int32
        i0 = np.empty((v.shape[0], 3), dtype)
        i1 = np.empty((v.shape[0], 3), dtype)
        for a in range(0, v.shape[0], RANGE_BATCH_TRIANGLES):   # (a loop per run of triangles)
            t = v[a:a + RANGE_BATCH_TRIANGLES]
            vmin = np.minimum(np.minimum(t[:, 0], t[:, 1]), t[:, 2]).astype(np.float64)
            vmax = np.maximum(np.maximum(t[:, 0], t[:, 1]), t[:, 2]).astype(np.float64)
            # i = clip(floor((v - lo) / cell_size), 0, res - 1)
            i0[a:a + RANGE_BATCH_TRIANGLES] = np.clip(np.floor((vmin - lo) / cell_size), 0, res - 1)
            i1[a:a + RANGE_BATCH_TRIANGLES] = np.clip(np.floor((vmax - lo) / cell_size), 0, res - 1)
        c[key] = (i0, i1)
    return c[key]


def _triangles_touching(tri_vertices, lo, cell_size, res, cells) -> np.ndarray:
    """(T,) bool: triangles whose bounding box of cells holds one of the flat
    cell ids ``cells``: one lookup per triangle in a 3-D prefix sum of the
    wanted cells, only for the triangles whose range meets the wanted
    cells' bounding box of cells (the others touch none: a few wanted cells
    of a large scene, the night city's 6 of 2.46M triangles, test a few
    hundred thousand triangles instead of all)."""
    i0, i1 = _tri_cell_ranges(tri_vertices, lo, cell_size, res)
    out = np.zeros(i0.shape[0], bool)
    cells = np.asarray(cells, np.int64)
    if cells.size == 0:
        return out
    res = np.asarray(res, np.int64)
    # the wanted cells' indices (ix, iy, iz) from flat = ix + nx * (iy + ny * iz)
    cell_idx = np.stack([cells % res[0], (cells // res[0]) % res[1], cells // (res[0] * res[1])], 1)   # (W,3)
    w0, w1 = cell_idx.min(0), cell_idx.max(0)                                  # (3,) the wanted box
    want = np.zeros(int(np.prod(res)), np.int64)
    want[cells] = 1
    # S[x, y, z] = wanted cells in [0, x) x [0, y) x [0, z) (flat id: x fastest)
    s = np.zeros((res[2] + 1, res[1] + 1, res[0] + 1), np.int64)
    s[1:, 1:, 1:] = want.reshape(res[2], res[1], res[0]).cumsum(0).cumsum(1).cumsum(2)
    for r in range(0, i0.shape[0], RANGE_BATCH_TRIANGLES):   # (a loop per run: its lookups are temporaries)
        a, b = i0[r:r + RANGE_BATCH_TRIANGLES], i1[r:r + RANGE_BATCH_TRIANGLES]
        # the range [a, b] meets the box [w0, w1] on every axis
        meets = (b[:, 0] >= w0[0]) & (a[:, 0] <= w1[0])                       # (R,) (per axis: no (R,3) temporaries)
        for k in (1, 2):
            meets &= (b[:, k] >= w0[k]) & (a[:, k] <= w1[k])
        near = np.flatnonzero(meets)                                            # (R_n,)
        if near.size == 0:
            continue
        a, b = a[near], b[near] + 1
        count = (s[b[:, 2], b[:, 1], b[:, 0]] - s[a[:, 2], b[:, 1], b[:, 0]] - s[b[:, 2], a[:, 1], b[:, 0]]
                 - s[b[:, 2], b[:, 1], a[:, 0]] + s[a[:, 2], a[:, 1], b[:, 0]] + s[a[:, 2], b[:, 1], a[:, 0]]
                 + s[b[:, 2], a[:, 1], a[:, 0]] - s[a[:, 2], a[:, 1], a[:, 0]])
        out[r + near] = count > 0
    return out


def _resolve_params(params: dict) -> dict:
    unknown = set(params) - set(DEFAULT_PARAMS)
    if unknown:
        raise TypeError(f"VisibilityGrid: unknown parameters {sorted(unknown)}")
    p = dict(DEFAULT_PARAMS)
    p.update(params)
    for name in ("cell_size", "resolution"):
        v = p[name]
        if v is not None and np.ndim(v) > 0:
            p[name] = [float(x) if name == "cell_size" else int(x) for x in np.asarray(v).ravel()]
        elif v is not None:
            p[name] = float(v) if name == "cell_size" else int(v)
    for name in ("max_cells", "max_depth", "points_per_cell", "max_points_per_cell", "points_per_triangle",
                 "extreme_lights", "max_lights_per_node",
                 "lights_per_node", "min_cell_points",
                 "seed", "chunk_rays"):
        p[name] = int(p[name])
    p["oversample"] = float(p["oversample"])
    if p["points_per_cell"] < 1 or p["lights_per_node"] < 1 or p["max_depth"] < 0:
        raise ValueError("VisibilityGrid: points_per_cell, lights_per_node >= 1 and max_depth >= 0")
    return p


def _grid_geometry(scene, p):
    """lo (3,), cell_size (3,), resolution (3,) int64 over the scene bounds,
    padded by 1e-4 of the diagonal so that surfaces on the bounds are inside."""
    lo, hi = scene.bounds()
    pad = 1e-4 * max(float(np.linalg.norm(hi - lo)), 1e-3)
    lo, hi = lo - pad, hi + pad
    ext = hi - lo
    if p["resolution"] is not None:
        res = np.broadcast_to(np.asarray(p["resolution"], np.int64), (3,)).copy()
    else:
        if p["cell_size"] is not None:
            h = np.broadcast_to(np.asarray(p["cell_size"], np.float64), (3,))
        else:
            h = np.full(3, ext.max() / p["max_cells"])
        res = np.ceil(ext / h - 1e-9).astype(np.int64)
    res = np.maximum(res, 1)
    return lo, ext / res, res


def _pick_cell_points(pos, nrm, v_pos, v_nrm, v_cell, poly_cell, lo, cell_size, res, S, S_max, per_tri,
                      min_points, rng):
    """Bin the area samples pos (N,3) to cells, add the clipped-polygon
    vertices v_pos (V,3) of cells v_cell (V,), and keep S_c points in cell c,

        S_c = clip(per_tri * (triangle pieces in c), S, S_max),

    so that cluttered cells get more: vertices and area samples alternate,
    each class taken round-robin over the cell's 2x2x2 sub-cells in random
    order (cells with fewer than S_c candidates repeat theirs cyclically).
    Cells with fewer than min_points candidates are dropped. Returns
    cell_flat (C,) sorted, cell_off (C+1,) int64 (the points of cell c are
    rows cell_off[c]:cell_off[c+1]), points (sum S_c, 3), normals (same)."""
    g = (pos - lo) / cell_size
    idx = np.clip(np.floor(g).astype(np.int64), 0, res - 1)
    a_cell = idx[:, 0] + res[0] * (idx[:, 1] + res[1] * idx[:, 2])
    pos = np.concatenate([v_pos, pos])
    nrm = np.concatenate([v_nrm, nrm])
    flat = np.concatenate([v_cell, a_cell])
    cls = np.r_[np.zeros(v_cell.size, np.int64), np.ones(a_cell.size, np.int64)]
    # sub-cell of each candidate, from its cell's corner
    ijk = np.stack([flat % res[0], (flat // res[0]) % res[1], flat // (res[0] * res[1])], 1)
    frac = (pos - lo) / cell_size - ijk
    sub = ((frac >= 0.5).astype(np.int64) * np.array([1, 2, 4])).sum(1)
    key = rng.random(flat.size)
    group = (flat * 2 + cls) * 8 + sub
    # rank within (cell, class, sub-cell) in random order
    o = np.lexsort((key, group))
    rank = np.empty(flat.size, np.int64)
    rank[o] = _rank_in_runs(group[o])
    # rank within (cell, class): round-robin over sub-cells
    o = np.lexsort((key, rank, flat * 2 + cls))
    rank_c = np.empty(flat.size, np.int64)
    rank_c[o] = _rank_in_runs((flat * 2 + cls)[o])
    # within a cell: the two classes alternate
    o = np.lexsort((cls, rank_c, flat))
    flat_s = flat[o]
    cells, first, count = np.unique(flat_s, return_index=True, return_counts=True)
    keep = count >= max(min_points, 1)
    cells, first, count = cells[keep], first[keep], count[keep]
    pieces = np.zeros(cells.size, np.int64)
    pc, pn = np.unique(poly_cell, return_counts=True)
    at = np.searchsorted(cells, pc)
    ok = (at < cells.size) & (cells[np.minimum(at, cells.size - 1)] == pc)
    pieces[at[ok]] = pn[ok]
    s_c = np.clip(per_tri * pieces, S, max(S, S_max))
    cell_off = np.r_[0, np.cumsum(s_c)]
    row_cell = np.repeat(np.arange(cells.size), s_c)
    i = np.arange(row_cell.size) - cell_off[row_cell]
    sel = o[first[row_cell] + i % count[row_cell]]
    return cells.astype(np.int64), cell_off, pos[sel], nrm[sel]


def _deepest_tested(forest, layout, tested_index):
    """(K,) int32: tested_index of each node's deepest tested ancestor-or-self,
    top-down level by level; -1 for the nodes whose shadow rays are not
    blocked by every triangle (LightForest.node_uncullable, light sets:
    the grid's rays see every surface), which are never invisible."""
    out = np.full(forest.rep.shape[0], -1, np.int32)
    for level in layout.levels:
        par = layout.parent[level]
        inherited = np.where(par >= 0, out[np.maximum(par, 0)], -1)
        out[level] = np.where(tested_index[level] >= 0, tested_index[level], inherited)
    uncullable = getattr(forest, "node_uncullable", None)
    if uncullable is not None:
        out[uncullable] = -1
    return out


def _test_pairs(tracer, pts_flat, nrms_flat, cell_off, cell, node, layout, extremes, use_ext, target, is_dir,
                L_node, eps, chunk_rays, rng, cancel=None, ends=None, cell_left=None):
    """Sampled visibility of pairs cell (P,), node (P,): S_c * L rays each
    (S_c = cell_off[c+1] - cell_off[c] points of the cell, L = L_node[node]
    lights of the node), in rounds of 1, 2, 4, ... rays per still-undecided pair; a pair is
    visible at its first clear ray. Ray m of a pair uses point
    (m // L + a) mod S_c and light (m + m // L + b) mod L, a and b random per
    pair: a bijection of [0, S_c L) onto the (point, light) combinations.
    Returns visible (P,) bool, witness (P,) int64 (depth-first position of
    the light of a clear ray, -1 if none) and rays (P,) int64, the rays
    traced per pair. cell_left (C,) float or None: the rays each cell may
    still cost; after a round, the undecided pairs of a cell whose rays in
    this call passed it get no more rays (the caller abandons the cell)."""
    n = cell.size
    visible = np.zeros(n, bool)
    witness = np.full(n, -1, np.int64)
    n_pts = (cell_off[cell + 1] - cell_off[cell]).astype(np.int64)
    n_l = L_node[node].astype(np.int64)
    total = n_pts * n_l
    rot_i = (rng.random(n) * n_pts).astype(np.int64)
    rot_j = (rng.random(n) * n_l).astype(np.int64)
    undecided = np.arange(n)
    m0, step = 0, 1
    rays = np.zeros(n, np.int64)
    while undecided.size:
        m1 = m0 + step
        width = np.minimum(total[undecided], m1) - m0               # (U,) rays this round
        cum = np.cumsum(width)
        chunk = (cum - width) // chunk_rays                         # chunk of each pair's first ray
        edges = np.flatnonzero(np.r_[True, chunk[1:] != chunk[:-1], True])
        for a, b in zip(edges[:-1], edges[1:]):
            check_cancel(cancel)
            q, w = undecided[a:b], width[a:b]
            r_pair = np.repeat(q, w)
            m = np.arange(r_pair.size) - np.repeat(np.cumsum(w) - w - m0, w)
            lr = n_l[r_pair]
            k = m // lr
            i = (k + rot_i[r_pair]) % n_pts[r_pair]
            j = (m + k + rot_j[r_pair]) % lr
            lpos = _sample_positions(layout, extremes, use_ext, node[r_pair], j, lr, rng)
            flat = cell_off[cell[r_pair]] + i
            clear = _clear_rays(tracer, pts_flat[flat], nrms_flat[flat], target[lpos], is_dir[lpos], eps,
                                max(r_pair.size, 1), ends, lpos)
            rays[q] += w                                                # (q: distinct pairs)
            hit = np.flatnonzero(clear)
            if hit.size:
                # first clear ray per pair (r_pair is sorted by pair)
                first = hit[np.r_[True, r_pair[hit][1:] != r_pair[hit][:-1]]]
                visible[r_pair[first]] = True
                witness[r_pair[first]] = lpos[first]
        undecided = undecided[~visible[undecided] & (total[undecided] > m1)]
        if cell_left is not None and undecided.size:
            spent = np.bincount(cell, weights=rays, minlength=cell_left.size)      # (C,) this call's rays
            undecided = undecided[spent[cell[undecided]] <= cell_left[cell[undecided]]]
        m0, step = m1, step * 2
    return visible, witness, rays


# --------------------------------------------------------------------------
# measurement
# --------------------------------------------------------------------------
def false_invisible_rate(grid: VisibilityGrid, scene, forest, tracer, n_pairs: int = 4000,
                         points: int = 32, lights: int = 16, seed: int = 12345) -> dict:
    """Check marked pairs against fresh samples: up to n_pairs random
    (cell, tested node) pairs marked invisible (directly or inherited);
    for each, ``points`` fresh surface points of the cell (a new surface
    sampling with ``seed``, uniform within the cell) and ``lights`` lights of
    the node (its representative and uniform random ones), every point x
    every light traced. A pair with any clear ray is a false invisible.

    Returns dict(checked, false, rate = false / checked, point_rate (the
    fraction of checked (pair, point) combinations where the point sees a
    sampled light: how much of the cells' surface is wrong), rays,
    clear_rays)."""
    rng = np.random.default_rng(seed)
    layout = ForestLayout.of(forest)
    ends = RayEnds.of(scene, forest, layout, tracer)    # (Soft Falloff: the render's ray ends)
    tracer = occluder_tracer(scene, tracer)     # (what the render's shadow rays cannot see through)
    target, is_dir = light_targets(scene, forest, layout)
    eps = float(shadow_offset(scene))
    cell_m, tn_m = np.nonzero(grid.marks)
    if cell_m.size == 0:
        return dict(checked=0, false=0, rate=0.0, rays=0, clear_rays=0)
    if cell_m.size > n_pairs:
        pick = rng.choice(cell_m.size, n_pairs, replace=False)
        cell_m, tn_m = cell_m[pick], tn_m[pick]
    # fresh surface samples, binned with the grid's own lookup
    h2 = float(np.sort(grid.cell_size)[1]) ** 2
    pos, nrm, _ = surface_samples(scene.tri_vertices, 4.0 * points / h2, rng)
    cell = grid.cell_of(pos)
    ok = cell >= 0
    pos, nrm, cell = pos[ok], nrm[ok], cell[ok]
    order = np.argsort(cell, kind="stable")
    pos, nrm, cell = pos[order], nrm[order], cell[order]
    first = np.searchsorted(cell, np.arange(grid.n_cells))
    count = np.searchsorted(cell, np.arange(grid.n_cells), side="right") - first
    has = count[cell_m] > 0
    cell_m, tn_m = cell_m[has], tn_m[has]
    nodes = grid.tested_nodes[tn_m].astype(np.int64)
    n = cell_m.size
    # rays: pair x point x light
    # points (n, points): uniform among the cell's fresh samples
    k_pt = (rng.random((n, points)) * count[cell_m][:, None]).astype(np.int64)
    pt_sample = first[cell_m][:, None] + k_pt
    # lights (n, lights): the representative and uniform random lights
    u = rng.random((n, lights))
    lp = layout.start[nodes][:, None] + np.minimum((u * layout.count[nodes][:, None]).astype(np.int64),
                                                   layout.count[nodes][:, None] - 1)
    lp[:, 0] = layout.rep_pos[nodes]
    r_pair = np.repeat(np.arange(n), points * lights)
    sample = np.repeat(pt_sample.reshape(-1), lights)
    lpos = np.repeat(lp[:, None, :], points, axis=1).reshape(-1)
    clear = _clear_rays(tracer, pos[sample].astype(np.float32), nrm[sample].astype(np.float32), target[lpos],
                        is_dir[lpos], eps, 1 << 20, ends, lpos)
    seeing = clear.reshape(n, points, lights).any(axis=2)              # (pair, point) sees a light
    false_pair = seeing.any(axis=1)
    return dict(checked=int(n), false=int(false_pair.sum()), rate=float(false_pair.mean()) if n else 0.0,
                point_rate=float(seeing.mean()) if n else 0.0, rays=int(r_pair.size),
                clear_rays=int(clear.sum()))


def apply_invisibility(err, grid, cell, nodes):
    """Invisible clusters (De Bodt & Dutre 2008, sec. 3.1): a node known to be invisible from the cell of its
    shading point (or block) gets an upper bound of 0. err (E,) is changed in
    place; cell (E,) from VisibilityGrid.cell_of (-1: unknown)."""
    if grid is not None and err.size:
        err[grid.invisible(cell, nodes)] = 0
    return err
