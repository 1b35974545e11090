"""Cache keys per cell of the adaptive visibility grid: after an edit, the
cells whose marks can still be trusted are reused, the others rebuilt.

What a cell's entry holds is its marks: (cell c, tested node k) pairs for
which every sampled ray from c's surface points to k's lights was blocked
by an opaque surface (visgrid.py). Pairs it does not mark carry nothing
(plain Lightcuts there), so a stale "not marked" only costs speed, never
accuracy; a stale mark could hide light. A mark (c, k) is the same test
again, with the same answer, as long as

1. the surface in c is unchanged (its sample points are drawn from the
   triangles clipped to c);
2. k's lights are unchanged: the node of the new light forest with the
   same set of lights (position, or direction for directional lights, and
   kind and light set; not intensity, colour or spot cone, which only
   scale what a ray brings: visgrid.VisibilityGrid.cache_key; but a Soft
   Falloff sphere's radius and normals, which move its rays' ends onto
   Cycles' disk: visgrid.RayEnds, _ray_end_pad); and
3. the opaque surfaces that the rays can meet are unchanged: every ray
   from c to k's lights lies in the convex hull of c's box and k's box of
   light positions, inside their axis-aligned bounding box, taken here in
   whole cells, one cell wider on every side (the rays' start offsets);
   for directional lights the box runs from c to the grid's side in each
   direction the node's light directions point to.

A cell is reused when 1. holds and 2. and 3. hold for its top marks (a
marked node whose parent is not marked: its descendants' marks follow
from it, and are propagated again in the new forest's tree); otherwise
it is rebuilt. Lights or triangles edited elsewhere (far from the cell
and from the shafts of its marks) leave it alone. A reused cell can miss
a mark that a rebuild would find (a light moved behind a wall, into a
node the cell sees): conservative, as a cell never built.

The keys are sums of 64-bit mixed hashes (two independent lanes: a 128-bit
key), so that a cell's geometry key is a box sum over a 3-D prefix sum of
per-cell sums: for cell c, G(c) = sum of h(t) over the triangles t whose
box of cells holds c (visgrid._tri_cell_ranges); the shaft sum of a box
B is S(B) = sum of G over B's cells; a node's content N(k) = mix(kind,
set) + sum of h(light) over its lights (contiguous in the forest's
depth-first order: a difference of prefix sums). Cell key:

    key(c) = G(c) + sum over top marks k of mix(N(k) xor S(box(c, k)))  (mod 2^64, per lane)
"""

from __future__ import annotations

import dataclasses

import numpy as np

LANES = np.array([0x9E3779B97F4A7C15, 0xD1B54A32D192ED03], np.uint64)   # (2,) seeds of the two lanes


def mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser, elementwise on a uint64 array (any shape)."""
    x = np.asarray(x, np.uint64).copy()
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return x


# Items (triangles) per run of triangle_hashes, cell_sums and surface_keys:
# their per-item temporaries (words as uint64, hashes, corner indices,
# ~140 B per item) are a run's, not the scene's (the night city's 2.46M
# triangles: ~200 MiB in one run; surface_keys' traced peak 9.1 MiB with
# runs of 2^16, 33.1 MiB with 2^18, in 10.8 and 13.9 s: docs/PERFORMANCE.md).
RUN_ITEMS = 1 << 16


def hash_rows(words: np.ndarray) -> np.ndarray:
    """(R, 2) uint64: the two lanes' hashes of rows of 32-bit words (R, W)
    (a loop over the W columns, not the rows)."""
    words = np.asarray(words).astype(np.uint64)
    h = np.broadcast_to(LANES, (words.shape[0], 2)).copy()
    for j in range(words.shape[1]):
        h = mix(h ^ (words[:, j, None] + np.uint64((j + 1) * 0x632BE59BD9B4E019 % (1 << 64))))
    return h


def triangle_hashes(tri_vertices: np.ndarray, occluder: np.ndarray) -> np.ndarray:
    """(T, 2) uint64: each triangle's vertices (T,3,3) float32 bit
    patterns and whether it blocks the grid's rays (occluder (T,) bool,
    visgrid.grid_occluders)."""
    v = np.ascontiguousarray(tri_vertices, np.float32).reshape(-1, 9).view(np.uint32)
    out = np.empty((v.shape[0], 2), np.uint64)
    for a in range(0, v.shape[0], RUN_ITEMS):   # (a loop per run: its words, 80 B per triangle, are temporaries)
        out[a:a + RUN_ITEMS] = _run_hashes(v, occluder, a)
    return out


def _run_hashes(words: np.ndarray, occluder: np.ndarray, a: int) -> np.ndarray:
    """(R, 2) uint64 triangle_hashes of the run of RUN_ITEMS triangles from
    a: words (T, 9) uint32 the triangles' vertex bits, occluder (T,) bool."""
    b = a + RUN_ITEMS
    return hash_rows(np.c_[words[a:b], np.asarray(occluder[a:b]).astype(np.uint32)])


def cell_sums(values: np.ndarray, i0: np.ndarray, i1: np.ndarray, res) -> np.ndarray:
    """(nz, ny, nx, 2) uint64: per grid cell, the sum of values (T, 2) of the
    items whose inclusive cell box [i0, i1] (T, 3) (x, y, z) holds it: a 3-D
    difference array (8 signed corners per item) then running sums."""
    d = _difference_array(res)
    for r in range(0, len(values), RUN_ITEMS):   # (a loop per run of items; sums mod 2^64: any order)
        _add_boxes(d, values[r:r + RUN_ITEMS], i0[r:r + RUN_ITEMS], i1[r:r + RUN_ITEMS], res)
    return _running_sums(d, res)


def _difference_array(res) -> np.ndarray:
    """((nz+1)(ny+1)(nx+1), 2) uint64 zeros: cell_sums' difference array."""
    nx, ny, nz = (int(r) for r in res)
    return np.zeros(((nz + 1) * (ny + 1) * (nx + 1), 2), np.uint64)


def _add_boxes(d: np.ndarray, values: np.ndarray, i0: np.ndarray, i1: np.ndarray, res) -> None:
    """Add values (R, 2) over the inclusive cell boxes [i0, i1] (R, 3) to the
    difference array d (_difference_array), in place: +h or -h at each
    box's 8 corners."""
    nx, ny, nz = (int(r) for r in res)
    a, b = np.asarray(i0, np.int64), np.asarray(i1, np.int64) + 1
    pos = np.asarray(values).astype(np.uint64)
    neg = (np.uint64(0) - pos)                      # (two's complement: -h mod 2^64)
    for cx in (0, 1):
        for cy in (0, 1):
            for cz in (0, 1):                       # (the 8 corners of each box)
                x, y, z = (b if cx else a)[:, 0], (b if cy else a)[:, 1], (b if cz else a)[:, 2]
                flat = (z * (ny + 1) + y) * (nx + 1) + x
                np.add.at(d, flat, neg if (cx + cy + cz) % 2 else pos)


def _running_sums(d: np.ndarray, res) -> np.ndarray:
    """(nz, ny, nx, 2) uint64 per-cell sums of a difference array d."""
    nx, ny, nz = (int(r) for r in res)
    d = d.reshape(nz + 1, ny + 1, nx + 1, 2)
    return d.cumsum(0, dtype=np.uint64).cumsum(1, dtype=np.uint64).cumsum(2, dtype=np.uint64)[:nz, :ny, :nx]


def prefix_sums(per_cell: np.ndarray) -> np.ndarray:
    """(nz+1, ny+1, nx+1, 2) uint64: P[z, y, x] = sum of per_cell (nz, ny,
    nx, 2) over [0, z) x [0, y) x [0, x)."""
    nz, ny, nx, _ = per_cell.shape
    p = np.zeros((nz + 1, ny + 1, nx + 1, 2), np.uint64)
    p[1:, 1:, 1:] = per_cell.cumsum(0, dtype=np.uint64).cumsum(1, dtype=np.uint64).cumsum(2, dtype=np.uint64)
    return p


def box_sums(prefix: np.ndarray, i0: np.ndarray, i1: np.ndarray) -> np.ndarray:
    """(E, 2) uint64: sums over the inclusive cell boxes [i0, i1] (E, 3)
    (x, y, z) of the per-cell values behind ``prefix`` (prefix_sums)."""
    a, b = np.asarray(i0, np.int64), np.asarray(i1, np.int64) + 1
    out = np.zeros((a.shape[0], 2), np.uint64)
    for cx in (0, 1):
        for cy in (0, 1):
            for cz in (0, 1):
                x, y, z = (b if cx else a)[:, 0], (b if cy else a)[:, 1], (b if cz else a)[:, 2]
                term = prefix[z, y, x]
                if (3 - cx - cy - cz) % 2:
                    out -= term
                else:
                    out += term
    return out


def surface_keys(tri_vertices, occluder, tri_ranges, res) -> np.ndarray:
    """(nz, ny, nx, 2) uint64 G per grid cell: the sum of triangle_hashes
    over the triangles whose cell box tri_ranges (i0, i1) holds it; the
    hashes of a run of RUN_ITEMS triangles at a time, added to the cells
    and dropped (no (T, 2) array of every triangle's: 16 B per triangle,
    37.6 MiB at the night city's 2.46M)."""
    v = np.ascontiguousarray(tri_vertices, np.float32).reshape(-1, 9).view(np.uint32)
    i0, i1 = tri_ranges
    d = _difference_array(res)
    for a in range(0, v.shape[0], RUN_ITEMS):   # (a loop per run of triangles; sums mod 2^64: any order)
        _add_boxes(d, _run_hashes(v, occluder, a), i0[a:a + RUN_ITEMS], i1[a:a + RUN_ITEMS], res)
    return _running_sums(d, res)


def light_hashes(scene, forest, layout, target) -> tuple[np.ndarray, np.ndarray | None]:
    """(light_h (n_leaves, 2) uint64, pad (K,) float64 or None): h of each
    light in depth-first order (its target's bits and kind) and the forest
    nodes' Soft Falloff pads (_ray_end_pad). Soft Falloff spheres' lights:
    their rays end on Cycles' disk of radius r through c = y - r n_y
    (visgrid.RayEnds), so r and n_y are in their h, and their node's box
    holds the ball |p - c| <= r (within 2 r of y: pad); the cut test
    (sphere_lights.cut_rows) sees the triangles in that ball, inside the
    shaft (3. of the module docstring)."""
    kind = forest.kind[layout.leaf_node].astype(np.uint32)
    light_h = hash_rows(np.c_[np.ascontiguousarray(target, np.float32).view(np.uint32), kind])
    return light_h, _ray_end_pad(scene, forest, layout, light_h)


def cell_surface_keys(tri_vertices, occluder, tri_ranges, res, flat: np.ndarray, touching: np.ndarray) -> np.ndarray:
    """(C, 2) uint64 G of the flat cells (C,) alone: surface_keys over the
    triangles touching them (touching (T,) bool: their cell box holds one of
    the cells, visgrid._triangles_touching), the same values as the whole
    surface's (the other triangles add nothing there), at the cost of those
    triangles only (an entry with no built cell needs no other cell's G)."""
    i0, i1 = tri_ranges
    g = surface_keys(np.asarray(tri_vertices)[touching], np.asarray(occluder)[touching],
                     (i0[touching], i1[touching]), res)
    return g.reshape(-1, 2)[np.asarray(flat, np.int64)]


@dataclasses.dataclass
class CellKeys:
    """What the keys of one scene state need, computed once per state:
    surface (nz, ny, nx, 2) uint64 G per grid cell; prefix, its prefix
    sums; node_hash (K, 2) uint64 N per forest node; node_lo, node_hi (K, 3)
    int64 cell box of each node's light positions (directional nodes: the
    grid's sides their directions point to, per axis: -1 low side, res
    high side, -2 the cell's own); directional (K,) bool; res (3,);
    light_hash (L, 2) uint64 h of each light (depth-first order)."""

    surface: np.ndarray
    prefix: np.ndarray
    node_hash: np.ndarray
    node_lo: np.ndarray
    node_hi: np.ndarray
    directional: np.ndarray
    res: np.ndarray
    light_hash: np.ndarray

    @classmethod
    def of(cls, scene, forest, layout, target, lo, cell_size, res, occluder, tri_ranges,
           surface=None) -> "CellKeys":
        """scene's triangles and forest's nodes; layout, target: visgrid's
        ForestLayout and light targets (depth-first order); lo, cell_size,
        res: the grid; occluder (T,) bool; tri_ranges: (i0, i1) (T, 3) of
        visgrid._tri_cell_ranges; surface: G of these triangles if known
        (surface_keys; 1 CPU s per million triangles on 2 shared cores)."""
        res = np.asarray(res, np.int64)
        if surface is None:
            surface = surface_keys(scene.tri_vertices, occluder, tri_ranges, res)
        # Lights: h(target bits, kind); a node's content is the sum over
        # its depth-first range, plus its kind and light set.
        light_h, pad = light_hashes(scene, forest, layout, target)
        run = np.zeros((light_h.shape[0] + 1, 2), np.uint64)
        run[1:] = light_h.cumsum(0, dtype=np.uint64)
        start, count = layout.start, layout.count
        node_set = getattr(forest, "node_set", None)
        node_set = np.zeros(forest.rep.shape[0], np.int64) if node_set is None else node_set
        node_hash = run[start + count] - run[start] + hash_rows(np.c_[forest.kind.astype(np.uint32),
                                                                       np.asarray(node_set, np.uint32),
                                                                       count.astype(np.uint32)])
        directional = forest.kind == 2
        bmin = np.asarray(forest.bbox_min, np.float64)
        bmax = np.asarray(forest.bbox_max, np.float64)
        if pad is not None:
            bmin, bmax = bmin - pad[:, None], bmax + pad[:, None]
        node_lo = np.clip(np.floor((bmin - lo) / cell_size), -1, res).astype(np.int64)
        node_hi = np.clip(np.floor((bmax - lo) / cell_size), -1, res).astype(np.int64)
        # (directional: the box of unit directions; a component < 0 reaches
        # the low side, > 0 the high side; -2 marks "the cell's own")
        node_lo[directional] = np.where(bmin[directional] < 0, -1, -2)
        node_hi[directional] = np.where(bmax[directional] > 0, res, -2)
        return cls(surface, prefix_sums(surface), node_hash, node_lo, node_hi, directional, res, light_h)

    def cell_surface(self, flat: np.ndarray) -> np.ndarray:
        """(C, 2) uint64 G of flat cell ids (C,)."""
        return self.surface.reshape(-1, 2)[np.asarray(flat, np.int64)]

    def shaft_terms(self, flat: np.ndarray, node: np.ndarray) -> np.ndarray:
        """(E, 2) uint64 mix(N(k) xor S(box(c, k))) of pairs (cell flat id
        (E,), forest node (E,))."""
        res = self.res
        flat = np.asarray(flat, np.int64)
        ijk = np.stack([flat % res[0], (flat // res[0]) % res[1], flat // (res[0] * res[1])], 1)
        n_lo, n_hi = self.node_lo[node], self.node_hi[node]
        lo = np.where(n_lo == -2, ijk, np.minimum(ijk, n_lo)) - 1
        hi = np.where(n_hi == -2, ijk, np.maximum(ijk, n_hi)) + 1
        lo, hi = np.clip(lo, 0, res - 1), np.clip(hi, 0, res - 1)
        return mix(self.node_hash[node] ^ box_sums(self.prefix, lo, hi))

    def keys(self, flat: np.ndarray, marks: np.ndarray, tested: np.ndarray, tested_parent: np.ndarray):
        """(C, 2) uint64 key of cells flat (C,) with marks (C, N_t) over the
        tested nodes tested (N_t,) (forest ids), tested_parent (N_t,) index
        of each one's parent among them (-1: a root)."""
        top = marks.copy()
        has_parent = tested_parent >= 0
        top[:, has_parent] &= ~marks[:, tested_parent[has_parent]]
        row, col = np.nonzero(top)
        out = self.cell_surface(flat).copy()
        if row.size:
            terms = self.shaft_terms(np.asarray(flat, np.int64)[row], tested[col])
            np.add.at(out, row, terms)
        return out


def _ray_end_pad(scene, forest, layout, light_h) -> np.ndarray | None:
    """(K,) float64 per forest node: 2 r_max, r_max the largest Soft Falloff
    radius among its oriented lights (their rays' ends lie within 2 r of y),
    or None when no light has Soft Falloff; light_h (n_leaves, 2) gets, in
    place, those lights' r and n_y hashed in (the others' h unchanged)."""
    from .scene import LIGHT_KINDS
    from .sphere_lights import ray_end_radius
    leaf = layout.leaf_node
    oriented = np.flatnonzero(forest.kind[leaf] == LIGHT_KINDS.index("oriented"))
    if not oriented.size:
        return None
    light = forest.rep[leaf[oriented]]
    r = ray_end_radius(scene, light)
    if r is None or not (r > 0).any():
        return None
    soft = r > 0
    pos, li = oriented[soft], light[soft]
    normal = np.ascontiguousarray(scene.oriented_normal[li], np.float32).view(np.uint32)
    light_h[pos] += hash_rows(np.c_[np.asarray(r[soft], np.float32).view(np.uint32)[:, None], normal])
    # per node: the max over its lights, bottom-up one tree level at a time
    node_pad = np.zeros(forest.rep.shape[0], np.float64)
    leaves = leaf[pos]
    node_pad[leaves] = 2.0 * r[soft]
    for level in reversed(layout.levels):
        inner = level[~forest.leaf[level]]
        node_pad[inner] = np.maximum(node_pad[forest.shared[inner]], node_pad[forest.other[inner]])
    return node_pad
