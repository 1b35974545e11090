"""The light forest: a scene's light trees (lighttree.py) concatenated into
one node space, with the per-node tables the cut refinements read.

Up to four trees: omni, oriented (the scene's own), directional and, when
the scene holds VPLs, a second oriented tree over them (GROUPS "indirect").
With light sets (lightsets.py: light linking, shadow linking, Ray
Visibility, light groups) every kind has one tree per set its lights
belong to, so that no node mixes two sets: ``node_set`` (K,) is the key of
a node's tree, and a shading point's mask of the sets it receives
(``receive_mask``) selects the trees it is lit by.
Every internal node has the child that keeps its representative light
(``shared``, whose visibility it reuses: Walter et al. 2005, sec. 4.1) and
the other one (``other``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import bounds as _bounds
from .cancel import check as check_cancel
from .lighttree import _cone_cos_float32, _cone_union, build_light_tree, node_spot_cones
from .scene import LIGHT_KINDS
from .shading import LUMINANCE

GROUPS = ("direct", "indirect")
# Bound codes (LightForest.bound_tables) beyond the kinds' indices: a leaf
# (error 0) and an internal node of the VPL tree (oriented, G clamped).
CODE_LEAF = len(LIGHT_KINDS)
CODE_VPL = len(LIGHT_KINDS) + 1


@dataclasses.dataclass
class LightForest:
    """The three light trees concatenated into one node space of K nodes.

    Node arrays (K, ...): bbox_min/max (K,3), cone_axis (K,3), cone_cos (K,),
    intensity (K,3) float32, rep (K,) int32 light index within the node's kind,
    kind (K,) int8 index into LIGHT_KINDS, shared (K,) / other (K,) int32 global ids
    of the child that keeps the node's representative and of the other child
    (-1 at leaves), leaf (K,) bool. roots: global ids of the trees' roots."""

    bbox_min: np.ndarray
    bbox_max: np.ndarray
    cone_axis: np.ndarray
    cone_cos: np.ndarray
    intensity: np.ndarray
    rep: np.ndarray
    kind: np.ndarray
    shared: np.ndarray
    other: np.ndarray
    leaf: np.ndarray
    roots: np.ndarray
    n_lights: int
    build_seconds: float = 0.0
    omni_tree: object = None  # the omni LightTree (its node ids are forest ids 0..K_omni-1)
    # (K,) float32 max over channels of I_node / I_parent (0 at roots): a
    # child's error bound is at most its parent's times this ratio.
    parent_ratio: np.ndarray | None = None
    # (K,) int8 GROUPS index: 0 direct light, 1 indirect (the VPL tree, an
    # oriented tree over the scene's last n_vpl oriented lights).
    group: np.ndarray | None = None
    # d_min^2 of the VPLs' clamped G (0: none): bounds the VPL nodes' G.
    vpl_min_d2: float = 0.0
    # WIDEN_SAMPLES / (2 pi) x the largest solid angle of a directional
    # light: the bounds of the lobes they widen (shading.widened_exponent,
    # bounds._glossy_lobe: n' >= n / (1 + n directional_widen))
    directional_widen: float = 0.0
    # (K,) int32 light set of each node's tree (lightsets.py; 0 without sets)
    node_set: np.ndarray | None = None
    # (K,) int32 light group of each node (-1: none); None without groups
    node_group: np.ndarray | None = None
    n_light_groups: int = 0
    # (S+1, O) bool lightsets.LightSets.receives (None: every point receives every set)
    receives: np.ndarray | None = None
    # (K,) bool nodes of sets that light only some lobes (no lower bound;
    # lightsets.SET_NO_DIFFUSE / SET_NO_GLOSSY), None: none
    node_partial: np.ndarray | None = None
    # (K,) bool nodes whose shadow rays are not those of every triangle
    # (lightsets: no shadows, shadow linking, objects casting none): the
    # visibility grid never culls them; None: none
    node_uncullable: np.ndarray | None = None
    # (K, 7) float32 the box of the centres of each node's Soft Falloff
    # spheres and their largest radius (sphere_lights.node_soft_balls), None:
    # no Soft Falloff: points inside a sphere get the disk's light, bounded
    # apart (bounds.soft_inside_bound)
    soft_ball: np.ndarray | None = None
    # (K, bounds.SPOT_COLS) float32 the omni nodes' cones of spot axes
    # (bounds.spot_table of lighttree.node_spot_cones), None: no spot light
    spot_cone: np.ndarray | None = None
    # Tables derived from the node arrays, each built on first use (the
    # arrays are never changed after build): see refine_tables,
    # bound_tables, intensity64.
    _refine_tables: "RefineTables | None" = dataclasses.field(default=None, init=False, repr=False,
                                                              compare=False)
    _bound_tables: tuple | None = dataclasses.field(default=None, init=False, repr=False, compare=False)
    _intensity64: np.ndarray | None = dataclasses.field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def build(cls, scene, seed: int = 0, cancel=None) -> "LightForest":
        """The forest of ``scene``'s lights (and VPLs). cancel: a callback
        checked before each tree and within each tree's build
        (lighttree.build_light_tree); True raises cancel.Cancelled."""
        t0 = time.perf_counter()
        diag = max(scene.diagonal(), 1e-6)
        v0 = scene.vpl_start  # oriented lights [v0, N) are VPLs: their own tree
        sources = [  # (kind index, group, light index offset, position, intensity, normal)
            (0, 0, 0, scene.omni_position, scene.omni_intensity, None),
            (1, 0, 0, scene.oriented_position[:v0], scene.oriented_intensity[:v0],
             scene.oriented_normal[:v0]),
            (2, 0, 0, scene.directional_direction, scene.directional_irradiance, None),
            (1, 1, v0, scene.oriented_position[v0:], scene.oriented_intensity[v0:],
             scene.oriented_normal[v0:]),
        ]
        from .lightsets import LightSets
        rules = LightSets.of(scene)
        parts, offset, roots, omni_tree = [], 0, [], None
        for k, group, light_offset, position, intensity, normal, light_set, index in _split_by_set(
                sources, rules):
            kind = LIGHT_KINDS[k]
            if position.shape[0] == 0:
                continue
            check_cancel(cancel)
            tree = build_light_tree(kind, position, intensity, normal=normal,
                                    seed=seed + k + 3 * group + 7 * light_set, scene_diagonal=diag,
                                    cancel=cancel)
            if kind == "omni" and index is None:
                omni_tree = tree   # (with several omni trees: none, fullvisibility's spot test is skipped)
            n_nodes = tree.node_rep.shape[0]
            left, right = tree.node_left, tree.node_right
            internal = left >= 0
            left_shares = np.zeros(n_nodes, bool)
            left_shares[internal] = tree.node_rep[left[internal]] == tree.node_rep[internal]
            shared = np.where(internal, np.where(left_shares, left, right), -1)
            other = np.where(internal, np.where(left_shares, right, left), -1)
            parts.append(dict(
                bbox_min=tree.node_bbox_min, bbox_max=tree.node_bbox_max,
                cone_axis=tree.node_cone_axis, cone_cos=tree.node_cone_cos,
                intensity=tree.node_intensity,
                rep=tree.node_rep + light_offset if index is None else index[tree.node_rep],
                node_set=np.full(n_nodes, light_set, np.int32),
                kind=np.full(n_nodes, k, np.int8), group=np.full(n_nodes, group, np.int8),
                shared=np.where(shared >= 0, shared + offset, -1),
                other=np.where(other >= 0, other + offset, -1),
                leaf=~internal))
            roots.append(offset)  # root = node 0 of each tree
            offset += n_nodes
        if not parts:
            raise ValueError("the scene has no lights")
        check_cancel(cancel)
        cat = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        for key in ("bbox_min", "bbox_max", "cone_axis", "cone_cos", "intensity"):
            cat[key] = np.ascontiguousarray(cat[key], np.float32)
        for key in ("rep", "shared", "other"):
            cat[key] = cat[key].astype(np.int32)
        cat["parent_ratio"] = _parent_ratio(cat["intensity"], cat["shared"], cat["other"])
        vpl_min_d2 = float(scene.vpl_clamp) ** 2 if scene.n_vpl else 0.0
        from .shading import WIDEN_SAMPLES
        omega = getattr(scene, "directional_solid_angle", None)
        widen = (float(omega.max()) * WIDEN_SAMPLES / (2 * np.pi)
                 if omega is not None and omega.size else 0.0)
        if rules is not None:
            if rules.n_groups:
                cat["node_group"] = rules.group[cat["node_set"]]
            cat["receives"] = rules.receives
            if rules.lobes is not None:
                cat["node_partial"] = rules.lobes[cat["node_set"]] != 0
            if not rules.plain_shadows:
                cat["node_uncullable"] = rules.shadow_class[cat["node_set"]] != 0
        forest = cls(roots=np.asarray(roots, np.int32), n_lights=scene.n_lights,
                     build_seconds=time.perf_counter() - t0, omni_tree=omni_tree,
                     vpl_min_d2=vpl_min_d2, directional_widen=widen,
                     n_light_groups=rules.n_groups if rules is not None else 0, **cat)
        from .sphere_lights import node_soft_balls
        check_cancel(cancel)
        forest.soft_ball = node_soft_balls(forest, scene)
        check_cancel(cancel)
        forest.spot_cone = _spot_cone(forest, scene)
        forest.build_seconds = time.perf_counter() - t0
        return forest

    def receive_mask(self, points, pt, nodes) -> np.ndarray | None:
        """(E,) bool: point pt (E,) receives the set of node nodes (E,)
        (light linking, lightsets.py); None when every point receives every
        set."""
        obj = getattr(points, "object", None)
        if self.receives is None or obj is None:
            return None
        return self.receives[np.take(self.node_set, nodes), np.take(obj, pt)]

    def receive_mask_ranges(self, points, start, end, nodes) -> np.ndarray | None:
        """(E,) bool: some point of the ranges [start, end) (E,) of
        ``points`` receives the set of node nodes (E,) (a block's bound,
        blockcuts); None when every point receives every set."""
        obj = getattr(points, "object", None)
        if self.receives is None or obj is None:
            return None
        cached = getattr(points, "_receive_cumsum", None)
        if cached is None or cached[0] is not self.receives:
            # (P+1, S) running counts of the points receiving each set
            counts = np.zeros((obj.shape[0] + 1, self.receives.shape[0]), np.int32)
            np.cumsum(self.receives[:, obj].T, axis=0, out=counts[1:])
            cached = (self.receives, counts)
            points._receive_cumsum = cached
        counts = cached[1]
        s = np.take(self.node_set, nodes)
        return counts[end, s] > counts[start, s]

    def refit(self, scene) -> "LightForest | None":
        """This forest's trees over ``scene``'s lights after they moved or
        turned: the same clusters, representatives and intensities, with
        every node's box and cone of normals computed again bottom-up from
        its lights (a loop over tree levels). Its bounds hold for the moved
        lights, so cuts keep Walter's criterion; only the clustering is no
        longer the one build() would choose (the viewport's first pass after
        a light move uses it; progressive.py). None when the scene's lights
        differ otherwise (their number or intensities): build() then."""
        t0 = time.perf_counter()
        groups = ((scene.omni_position, scene.omni_intensity, None),
                  (scene.oriented_position, scene.oriented_intensity, scene.oriented_normal),
                  (scene.directional_direction, scene.directional_irradiance, None))
        counts = [g[0].shape[0] for g in groups]
        if self.n_lights != scene.n_lights or self.has_indirect != bool(scene.n_vpl):
            return None
        from .lightsets import LightSets
        rules = LightSets.of(scene)
        receives = None if rules is None else rules.receives
        if not np.array_equal(receives, self.receives):   # (light sets changed: build())
            return None
        if rules is not None and self.node_set is not None:
            # the sets' light groups and lobes, as build() would take them
            group = rules.group[self.node_set] if rules.n_groups else None
            partial = rules.lobes[self.node_set] != 0 if rules.lobes is not None else None
            if (rules.n_groups != self.n_light_groups
                    or (group is None) != (self.node_group is None)
                    or (group is not None and not np.array_equal(group, self.node_group))
                    or (partial is None) != (self.node_partial is None)
                    or (partial is not None and not np.array_equal(partial, self.node_partial))):
                return None
        position = np.zeros((self.rep.shape[0], 3), np.float32)
        normal = None
        for k, (pos, intensity, nrm) in enumerate(groups):
            leaves = np.flatnonzero(self.leaf & (self.kind == k))
            if leaves.size != counts[k]:
                return None
            light = self.rep[leaves]
            sets = np.zeros(counts[k], np.int32) if rules is None else rules.set_of[LIGHT_KINDS[k]]
            if self.node_set is not None and not np.array_equal(self.node_set[leaves], sets[light]):
                return None
            if not np.array_equal(self.intensity[leaves], np.asarray(intensity, np.float32)[light]):
                return None
            position[leaves] = pos[light]
            if nrm is not None and leaves.size:
                normal = np.zeros((self.rep.shape[0], 3))
                n64 = np.asarray(nrm, np.float64)[light]
                normal[leaves] = n64 / np.maximum(np.linalg.norm(n64, axis=1, keepdims=True), 1e-30)
        bbox_min, bbox_max = position.copy(), position.copy()
        oriented = self.kind == LIGHT_KINDS.index("oriented")
        cone_axis, cone_cos = self.cone_axis.copy(), self.cone_cos.copy()
        angle = np.zeros(self.rep.shape[0])
        axis = normal
        # Unions from the deepest level up.
        for internal in reversed(self.internal_levels()):
            s, o = self.shared[internal], self.other[internal]
            bbox_min[internal] = np.minimum(bbox_min[s], bbox_min[o])
            bbox_max[internal] = np.maximum(bbox_max[s], bbox_max[o])
            ori = internal[oriented[internal]]
            if ori.size:
                so, oo = self.shared[ori], self.other[ori]
                axis[ori], angle[ori] = _cone_union(axis[so], angle[so], axis[oo], angle[oo])
        if axis is not None:
            ori = np.flatnonzero(oriented)
            cone_axis[ori] = axis[ori].astype(np.float32)
            cone_cos[ori] = np.where(self.leaf[ori], np.float32(1), _cone_cos_float32(angle[ori]))
        omni_tree = self.omni_tree
        if omni_tree is not None:
            k = omni_tree.node_rep.shape[0]
            omni_tree = dataclasses.replace(omni_tree, node_bbox_min=np.ascontiguousarray(bbox_min[:k]),
                                            node_bbox_max=np.ascontiguousarray(bbox_max[:k]))
        from .shading import WIDEN_SAMPLES
        omega = getattr(scene, "directional_solid_angle", None)
        widen = (float(omega.max()) * WIDEN_SAMPLES / (2 * np.pi)
                 if omega is not None and omega.size else 0.0)
        out = dataclasses.replace(
            self, bbox_min=np.ascontiguousarray(bbox_min), bbox_max=np.ascontiguousarray(bbox_max),
            cone_axis=np.ascontiguousarray(cone_axis), cone_cos=np.ascontiguousarray(cone_cos),
            omni_tree=omni_tree, directional_widen=widen,
            vpl_min_d2=float(scene.vpl_clamp) ** 2 if scene.n_vpl else 0.0)
        from .sphere_lights import node_soft_balls
        out.soft_ball = node_soft_balls(out, scene)        # (the spheres moved with their lights)
        out.spot_cone = _spot_cone(out, scene)             # (the spots turned with their lights)
        # (the tables of the clusters and intensities hold as they are)
        out._refine_tables, out._intensity64 = self._refine_tables, self._intensity64
        out.build_seconds = time.perf_counter() - t0
        return out

    def internal_levels(self) -> list:
        """The internal nodes by depth from the roots down: a list of (n_d,)
        int64 arrays, the roots' internal nodes first, then their internal
        children (shared, other), ... (a loop over tree levels, not nodes;
        bottom-up passes walk it reversed)."""
        level = np.asarray(self.roots, np.int64)
        levels = []
        while level.size:
            internal = level[self.shared[level] >= 0]
            levels.append(internal)
            level = np.concatenate([self.shared[internal], self.other[internal]]).astype(np.int64)
        return levels

    @property
    def has_indirect(self) -> bool:
        return self.group is not None and bool((self.group == 1).any())

    @property
    def refine_tables(self) -> "RefineTables":
        """The refinements' per-node rows (RefineTables)."""
        if self._refine_tables is None:
            self._refine_tables = RefineTables(self)
        return self._refine_tables

    @property
    def bound_tables(self) -> tuple:
        """(bounds.NodeTable, code (K,) intp): the node arrays packed for
        bounds.error_bound, and per node the kind index, CODE_LEAF at
        leaves, CODE_VPL for the VPL tree's internal nodes."""
        if self._bound_tables is None:
            table = _bounds.NodeTable(self.bbox_min, self.bbox_max, self.intensity, self.cone_axis,
                                      self.cone_cos, soft_ball=self.soft_ball, spot=self.spot_cone)
            code = np.where(self.leaf, CODE_LEAF, self.kind).astype(np.intp)
            if self.group is not None:
                code[(self.group == 1) & ~self.leaf] = CODE_VPL
            self._bound_tables = (table, code)
        return self._bound_tables

    @property
    def intensity64(self) -> np.ndarray:
        """(3,K) float64, a row per channel: every node's intensity as the
        exact float64 sum of its leaves' float32 intensities (I_n = I_s +
        I_o exactly; the float32 node intensities differ by at most their
        rounding). The block cuts' running sums use it (blockcuts)."""
        if self._intensity64 is None:
            total = self.intensity.astype(np.float64)
            # Bottom-up by depth (a loop over tree levels, not nodes).
            for internal in reversed(self.internal_levels()):
                total[internal] = total[self.shared[internal]] + total[self.other[internal]]
            self._intensity64 = np.ascontiguousarray(total.T)
        return self._intensity64


def _spot_cone(forest, scene) -> np.ndarray | None:
    """(K, bounds.SPOT_COLS) the forest's spot_table rows, None when no
    omni light is a spot (the omni leaves' rep is the scene's light)."""
    cos_half = np.asarray(scene.omni_spot_cos_half)
    if not (cos_half >= -1).any():
        return None
    omni_leaf = forest.leaf & (forest.kind == LIGHT_KINDS.index("omni"))
    leaf_light = np.where(omni_leaf, forest.rep, -1)
    cones = node_spot_cones(forest.shared, forest.other, leaf_light, forest.roots,
                            scene.omni_spot_axis, cos_half, scene.omni_spot_blend)
    return _bounds.spot_table(cones)


def _split_by_set(sources, rules):
    """The forest's tree sources, each kind's lights split by light set
    (one tree per set present): (kind, group, light offset, position,
    intensity, normal, set, index) where index (n,) maps the tree's lights
    to the kind's light indices (None: the source whole, offset added)."""
    for k, group, light_offset, position, intensity, normal in sources:
        if rules is None or position.shape[0] == 0:
            yield k, group, light_offset, position, intensity, normal, 0, None
            continue
        sets = rules.set_of[LIGHT_KINDS[k]][light_offset:light_offset + position.shape[0]]
        present = np.unique(sets)
        if present.size == 1:
            yield k, group, light_offset, position, intensity, normal, int(present[0]), None
            continue
        for s in present:   # (a loop over the light sets of a kind)
            sel = np.flatnonzero(sets == s)
            yield (k, group, light_offset, position[sel], intensity[sel],
                   None if normal is None else normal[sel], int(s), (sel + light_offset).astype(np.int32))


def _parent_ratio(intensity, shared, other):
    """(K,) max_c I_child,c / I_parent,c for every node (0 at the roots).

    The upper bound of M*G over a parent's box holds for every light of its
    children (Walter et al. 2005, sec. 4.1: bounds only shrink down the tree),
    so err_child = lum(ub_child * I_child) <= lum(ub_parent * I_child)
    <= err_parent * max_c (I_child,c / I_parent,c)."""
    ratio = np.zeros(intensity.shape[0], np.float32)
    parents = np.flatnonzero(shared >= 0)
    for children in (shared[parents], other[parents]):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(intensity[parents] > 0, intensity[children] / intensity[parents], 0)
        # float32 safety: a little above the exact ratio.
        ratio[children] = r.max(axis=1) * np.float32(1 + 1e-6)
    return ratio


class RefineTables:
    """Per-node tables of a forest for the refinement (built once per forest).

    children (K, 8) int32 rows (32 bytes: one gather per refined node):
    shared child, other child, their bound ratios (float32 bits; 0 at a
    leaf child, whose error is 0), the other child's representative and
    kind, and 1 where the children may take lazy bounds.
    ilum (K, 4) float32: intensity * LUMINANCE (and 0), so that a node's luminance
    contribution is a 4-wide gather and a dot product.
    single_kind: the kind index when the forest has one light kind, else None."""

    def __init__(self, forest):
        k = forest.rep.shape[0]
        children = np.zeros((k, 8), np.int32)
        internal = np.flatnonzero(forest.shared >= 0)
        sh, ot = forest.shared[internal], forest.other[internal]
        children[internal, 0] = sh
        children[internal, 1] = ot
        ratio = np.where(forest.leaf, np.float32(0), forest.parent_ratio).astype(np.float32)
        cf = children.view(np.float32)
        cf[internal, 2] = ratio[sh]
        cf[internal, 3] = ratio[ot]
        children[internal, 4] = forest.rep[ot]
        children[internal, 5] = forest.kind[ot]
        # lazy bounds below the node (cuts.LAZY_FACTOR): not under oriented
        # nodes, whose children's cones often cull what the parent's does not
        children[internal, 6] = forest.kind[internal] != LIGHT_KINDS.index("oriented")
        self.children = children
        ilum = np.zeros((k, 4), np.float32)
        ilum[:, :3] = forest.intensity * LUMINANCE
        self.ilum = ilum
        present = np.unique(forest.kind)
        self.single_kind = int(present[0]) if present.size == 1 else None
