"""Lower bounds through full visibility (De Bodt & Dutre 2008, sec. 3.1,
second problem): a node whose shaft to a shading point holds no geometry
is fully visible, so its error is (upper - lower) bound and its
descendants need no shadow rays. The shafts come from shaft.py (Haines &
Wallace 1991), the lower bounds of M*G from lowerbounds.py."""

from __future__ import annotations

import dataclasses

import numpy as np

from .scene import LIGHT_KINDS
from .shading import luminance
from .shaftcells import sorted_lookup


@dataclasses.dataclass
class ShaftGroups:
    """One batch of shading points grouped for shafts (FullVisibility.
    shaft_groups): apex (P,3) float32 where each point's shadow rays start,
    group (P,) int64 of each point, the groups' apex boxes lo, hi (G,3) and
    sizes size (G,), and the proofs so far: sorted keys (group * K + node)
    int64 and their answers vals (bool)."""

    apex: np.ndarray
    group: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    size: np.ndarray
    keys: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    vals: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    cell_key: np.ndarray | None = None   # (P,) int64 surface cells (shaftcells.py), -1: none


class FullVisibility:
    """Lower bounds for nodes proven fully visible (De Bodt & Dutre 2008,
    sec. 3.1, second problem): when the shaft between a shading point and a node's box holds
    no geometry (Haines & Wallace 1991, shaft.shafts_empty), every light of
    the node is visible, the node's contribution is at least its lower bound
    (lowerbounds.lower_bound_mg) and its error at most (upper - lower) bound;
    its descendants are then visible too and need no shadow ray.

    Shafts start where shadow rays start (shadow._ray_origins: the same
    floats, x_i + geo_normal_i * eps_i, eps_i = shadow.point_offset). A
    shadow ray leaves that apex along w = (y - x_i) / |y - x_i| and stops
    eps_i + eps_y short of the light y (shadow.shadowed_mg): it ends at
    y + n eps_i - w (eps_i + eps_y), within 2 eps_i + eps_y <= 3 E of y
    (E = shadow.offset_bound, the largest eps in the scene's box). The node
    boxes are widened by 3 E, and an
    empty shaft then contains every shadow ray to the node's lights. Directional nodes are never proven (their
    shaft is unbounded).

    One shaft per group of points (amortised): the shading points of a batch
    are grouped by a world-space grid of about group_pixels x group_pixels
    pixel footprints (the footprint: the median distance between
    consecutive points of the batch, neighbouring pixels of a tile row) and
    by the dominant axis and side of their geometric normal. A shaft from
    the box of a group's apexes to the node's box (shaft.shafts_empty with
    a box apex: the hull of both boxes) that is empty proves the node
    visible from every point of the group; its answer is kept for the batch
    per (group, node), so later points and rounds of the group reuse it.
    Pairs whose group shaft is not empty get their own point shaft when
    point_fallback is set. group_pixels = 0: one shaft per point.

    cells (the default): one shaft per (surface cell, node) instead, from
    the box of a view-independent surface cell (shaftcells.py) and kept
    across batches and renders (CellShafts); no per-point shafts. The
    proofs stay exact; only cells where they pay are tested."""

    def __init__(self, scene, forest, offset_scale: float, bvh=None,
                 group_pixels: int = 0, point_fallback: bool = True, cells: bool = True,
                 cell_fraction: float | None = None):
        from .lowerbounds import node_spot_free
        from .shaft import TriangleBVH
        self.bvh = bvh if bvh is not None else TriangleBVH(scene.tri_vertices)
        from .shadow import offset_bound
        self.offset = np.float32(offset_scale)     # shadow.shadow_offset: every eps_i >= it
        self.pad = np.float32(3 * offset_bound(scene, offset_scale))   # 3 E >= 2 eps_i + eps_y
        spot_free = np.zeros(forest.rep.shape[0], bool)
        if forest.omni_tree is not None:
            k = forest.omni_tree.node_rep.shape[0]
            cos_half = scene.omni_spot_cos_half
            ies_lights = getattr(scene, "ies_omni", None)
            if ies_lights is not None:
                # an IES light's factor can be 0 anywhere, as a spot's: no lower bound
                cos_half = np.where(ies_lights.profile >= 0, np.float32(1.0), cos_half)
            spot_free[:k] = node_spot_free(forest.omni_tree, cos_half)
        self.spot_free = spot_free
        # nodes over sphere lights with Soft Falloff or a cone: factors <= 1
        # the lower bounds do not include (sphere_lights.py): no lower bound
        from .sphere_lights import node_has_factor
        self.sphere_nodes = node_has_factor(forest, scene)
        self.group_pixels = int(group_pixels)
        self.point_fallback = bool(point_fallback)
        self.shafts_tested = 0
        self.shafts_empty = 0
        # (point, node) pairs given a lower bound, and pairs proven with it
        # (PointCuts.prove; this process's threads only): the cost model's counts
        self.bound_pairs = 0
        self.proofs = 0
        self.cells = None
        if cells:
            from .shaftcells import CELL_FRACTION, CellLayout, CellShafts
            tri = np.asarray(scene.tri_vertices, np.float64).reshape(-1, 3)
            lo = np.minimum(tri.min(0), forest.bbox_min.min(0)) if tri.size else forest.bbox_min.min(0)
            layout = CellLayout.of(lo, max(self.bvh.diagonal, 1e-30), float(self.offset),
                                   CELL_FRACTION if cell_fraction is None else cell_fraction)
            self.cells = CellShafts(layout, forest.rep.shape[0])

    def lower_errors(self, forest, points, pt, nodes):
        """Luminance lower bound (E,) of each (point, node)'s contribution,
        all lights assumed visible; 0 for directional nodes."""
        from .lowerbounds import lower_bound_mg
        out = np.zeros(pt.size, np.float32)
        kinds = np.take(forest.kind, nodes)
        if forest.has_indirect:
            # VPL nodes keep 0: the clamped G has no lower bound here
            kinds = np.where(np.take(forest.group, nodes) == 1, -1, kinds)
        for k, kind in enumerate(LIGHT_KINDS[:2]):  # omni, oriented
            sel = np.flatnonzero(kinds == k)
            if sel.size == 0:
                continue
            nd = np.take(nodes, sel)
            lb = lower_bound_mg(kind, points, np.take(pt, sel), np.take(forest.bbox_min, nd, axis=0),
                                np.take(forest.bbox_max, nd, axis=0), np.take(forest.cone_axis, nd, axis=0),
                                np.take(forest.cone_cos, nd), spot_free=np.take(self.spot_free, nd))
            out[sel] = luminance(lb * np.take(forest.intensity, nd, axis=0))
        if self.sphere_nodes is not None:
            out[np.take(self.sphere_nodes, nodes)] = 0
        if forest.node_partial is not None:   # (lights of some lobes only: no lower bound)
            out[np.take(forest.node_partial, nodes)] = 0
        return out

    def shaft_groups(self, points) -> "ShaftGroups":
        """The groups of a batch of points (ShaftGroups), with no proof yet;
        the refinement of the batch keeps it (each thread its own)."""
        from .shadow import _ray_origins
        apex = np.ascontiguousarray(_ray_origins(points, self.offset)[:, :3])   # x_i + n_i eps_i: the rays' starts
        n = apex.shape[0]
        if self.cells is not None:
            return ShaftGroups(apex=apex, group=np.zeros(0, np.int64), lo=apex[:0], hi=apex[:0],
                               size=np.zeros(0, np.int64),
                               cell_key=self.cells.layout.keys(apex, points.geo_normal))
        size = 0.0
        if self.group_pixels > 0 and n > 1:
            step = np.linalg.norm(np.diff(apex.astype(np.float64), axis=0), axis=1)
            size = float(np.median(step)) * self.group_pixels
        if size > 0:
            cell = np.floor(apex / size).astype(np.int64)
            gn = points.geo_normal
            axis = np.abs(gn).argmax(axis=1)
            side = np.take_along_axis(gn, axis[:, None], axis=1)[:, 0] > 0
            key = np.concatenate([cell, (2 * axis + side)[:, None]], axis=1)
            _, group = np.unique(key, axis=0, return_inverse=True)
            group = group.reshape(-1).astype(np.int64)
        else:
            group = np.arange(n, dtype=np.int64)
        n_groups = int(group.max()) + 1 if n else 0
        order = np.argsort(group, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(group[order]) != 0])
        lo = np.minimum.reduceat(apex[order], starts, axis=0) if n else np.zeros((0, 3), np.float32)
        hi = np.maximum.reduceat(apex[order], starts, axis=0) if n else np.zeros((0, 3), np.float32)
        return ShaftGroups(apex=apex, group=group, lo=lo, hi=hi, size=np.bincount(group, minlength=n_groups))

    def _shafts(self, forest, apex_lo, apex_hi, nodes):
        from .shaft import shafts_empty
        pad = self.pad
        empty = shafts_empty(self.bvh, apex_lo, np.take(forest.bbox_min, nodes, axis=0) - pad,
                             np.take(forest.bbox_max, nodes, axis=0) + pad, apex_max=apex_hi)
        self.shafts_tested += int(nodes.size)
        self.shafts_empty += int(empty.sum())
        return empty

    def cell_state(self, st: "ShaftGroups", pt, nodes):
        """(E,) int8 or None: with cells, what the cache knows of each
        (point's cell, node) pair (CellShafts.state: 1 proven, 0 never,
        2 to be tested); None without cells (every pair may be tested)."""
        if self.cells is None:
            return None
        return self.cells.state(np.take(st.cell_key, pt), nodes)

    def prove(self, forest, st: "ShaftGroups", pt, nodes):
        """(E,) bool: every shadow ray from point pt (of the batch grouped in
        st) to a light of its node lies in an empty shaft (of the point's
        group, or of the point). The answers are added to st's proofs
        (with cells: the point's surface cell, kept in self.cells)."""
        if self.cells is not None:
            return self.cells.prove(np.take(st.cell_key, pt), nodes,
                                    lambda lo, hi, nd: self._shafts(forest, lo, hi, nd))
        n_nodes = np.int64(forest.rep.shape[0])
        key = np.take(st.group, pt) * n_nodes + nodes
        ukey, inv = np.unique(key, return_inverse=True)
        found, answer = sorted_lookup(st.keys, st.vals, ukey)
        new = np.flatnonzero(~found)
        if new.size:
            g, nd = np.divmod(ukey[new], n_nodes)
            answer[new] = self._shafts(forest, np.take(st.lo, g, axis=0), np.take(st.hi, g, axis=0), nd)
            keys = np.concatenate([st.keys, ukey[new]])
            vals = np.concatenate([st.vals, answer[new]])
            order = np.argsort(keys, kind="stable")
            st.keys, st.vals = keys[order], vals[order]
        empty = answer[inv.reshape(-1)]
        if self.point_fallback:
            # the group's shaft is not empty: the point's own (a point
            # alone in its group has had it already)
            redo = np.flatnonzero(~empty & (np.take(st.size, np.take(st.group, pt)) > 1))
            if redo.size:
                a = np.take(st.apex, np.take(pt, redo), axis=0)
                empty[redo] = self._shafts(forest, a, a, np.take(nodes, redo))
        return empty

