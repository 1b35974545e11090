"""View-independent shaft proofs per surface cell (lower bounds that pay).

A conservative shaft test (shaft.shafts_empty) costs 10-60 us in numpy,
against about 0.4 us per refinement it can save: one test per (point,
node) can never pay (docs/PERFORMANCE.md, "Extensions"). Here one test
serves every shading point of a *surface cell*, in every batch, tile and
render of the scene state (the proofs are view independent):

    surface cell g = (ix, iy, iz, a, k):
        (ix, iy, iz) = floor((apex - origin) / c)      the world cell of the apex
        a = 2 * axis + side                            the dominant axis of the
                                                       geometric normal, its sign
        k = floor((apex_axis - origin_axis) / q) mod m the apex's slab along it
    apex box A_g = the world cell (size c) on the two other axes
                   x [origin + K q, origin + (K + 1) q] along the axis
                   (K = ix_axis * m + k; c = m q), widened by q / 8.

Every point's apex (x + geo_normal * offset, where its shadow rays start)
lies in its cell's box A_g (the key is computed from the apex itself; the
widening covers the float rounding), so an empty box-to-box shaft
conv(A_g u B) (Haines & Wallace 1991; shaft.shafts_empty with apex_max)
proves the node's box B fully visible from every point of the cell:
exact, no sampling. The slab is thin (q = offset / 4) so that on a flat,
axis-aligned surface (floors, walls, table tops) the box stays above the
surface the points lie on (by >= offset - 1.125 q) and the surface itself
is separated by the triangle-normal axis. Points whose normal is not
within MAX_TILT of an axis get no cell (their slab would cut through
their own surface: the shaft could never be empty), hence no proof.

Cost model (which pairs are tested): the caller (lightcuts.PointCuts.
prove) tries a proof only for nodes whose bound is PROOF_MIN_RATIO times
above the threshold and that a lower bound could settle. (Stopping the
cells whose first shafts seldom prove was tried, off, and removed: the
pairs tested, hence the image, would depend on the order in which the
tiles reach the cache; docs/PERFORMANCE.md.) The per-cell counts of
shafts tested and proven are kept as statistics.

The cache (CellShafts) is kept by the FullVisibility of a render set-up
across batches, tiles and renders; threads share it under a lock. A
worker process gets the parent's copy with each render's set-up and drops
it at the render's end: its new answers go back with each tile's result
(CellShafts.take_new, ShaftProofs) and the parent merges them
(CellShafts.merge), so the next render's workers start with them.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np

CELL_FRACTION = 1.0 / 32     # world cell c, of the scene diagonal
SLAB_OF_OFFSET = 0.25        # q = offset * SLAB_OF_OFFSET
MAX_TILT = 1e-3              # 1 - |n_axis| below this: the point gets a cell
_BITS = 11                   # per world-cell index (2048 cells per axis)
_SUB = 1 << 14               # slabs per world cell (m < _SUB)


def sorted_lookup(keys: np.ndarray, vals: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Look query (Q,) up in sorted unique keys (K,) holding vals (K,):
    found (Q,) bool, and (Q,) values of vals' dtype (0 / False where not
    found). The pair caches of CellShafts and FullVisibility share it."""
    pos = np.searchsorted(keys, query)
    found = pos < keys.size
    found[found] = keys[pos[found]] == query[found]
    values = np.zeros(query.shape, vals.dtype)
    values[found] = vals[pos[found]]
    return found, values


@dataclasses.dataclass
class ShaftProofs:
    """Shaft answers tested in a worker since its last tile reply:
    surface-cell keys cell_key (N,) int64 (all >= 0), nodes (N,) int64 and
    answers empty (N,) bool (CellShafts.take_new, merged by the parent with
    CellShafts.merge)."""

    cell_key: np.ndarray
    node: np.ndarray
    empty: np.ndarray


@dataclasses.dataclass
class CellLayout:
    """The surface-cell layout of a scene: origin (3,) float64, world cell
    c, slab q, m = c / q slabs per cell (c = m q exactly)."""

    origin: np.ndarray
    cell: float
    slab: float
    m: int

    @classmethod
    def of(cls, scene_lo, diagonal: float, offset: float, cell_fraction: float = CELL_FRACTION):
        q = float(offset) * SLAB_OF_OFFSET
        if not q > 0:
            raise ValueError("CellLayout: the shadow offset must be > 0")
        m = int(np.clip(round(diagonal * cell_fraction / q), 1, _SUB - 1))
        c = m * q
        origin = np.asarray(scene_lo, np.float64) - c
        return cls(origin=origin, cell=c, slab=q, m=m)

    def keys(self, apex, geo_normal) -> np.ndarray:
        """(P,) int64 surface-cell keys of apexes (P,3) with geometric
        normals (P,3); -1 where the point gets no cell (tilted normal,
        outside the layout's range)."""
        apex = np.asarray(apex, np.float64)
        gn = np.asarray(geo_normal, np.float64)
        n = apex.shape[0]
        axis = np.abs(gn).argmax(axis=1)
        rows = np.arange(n)
        along = gn[rows, axis]
        side = (along > 0).astype(np.int64)
        rel = apex - self.origin
        cell = np.floor(rel / self.cell).astype(np.int64)
        k_global = np.floor(rel[rows, axis] / self.slab).astype(np.int64)
        # the axis's cell from the slab index, so that both agree exactly
        cell[rows, axis] = k_global // self.m
        sub = k_global - cell[rows, axis] * self.m
        ok = (np.abs(along) >= 1 - MAX_TILT) & np.all((cell >= 0) & (cell < (1 << _BITS)), axis=1)
        key = (((cell[:, 0] << _BITS | cell[:, 1]) << _BITS | cell[:, 2]) * 8 + 2 * axis + side) * _SUB + sub
        return np.where(ok, key, -1)

    def boxes(self, keys) -> tuple[np.ndarray, np.ndarray]:
        """Apex boxes (lo, hi) (G,3) float32 of surface-cell keys (G,)
        (all >= 0): each contains every apex with that key (widened by
        q / 8 plus the float32 rounding of the corners)."""
        keys = np.asarray(keys, np.int64)
        sub = keys % _SUB
        rest = keys // _SUB
        a = rest % 8
        rest = rest // 8
        iz = rest & ((1 << _BITS) - 1)
        iy = (rest >> _BITS) & ((1 << _BITS) - 1)
        ix = rest >> (2 * _BITS)
        cell = np.stack([ix, iy, iz], axis=1).astype(np.float64)
        lo = self.origin + cell * self.cell
        hi = lo + self.cell
        axis = a // 2
        rows = np.arange(keys.size)
        k_global = cell[rows, axis] * self.m + sub
        lo[rows, axis] = self.origin[axis] + k_global * self.slab
        hi[rows, axis] = lo[rows, axis] + self.slab
        widen = self.slab / 8 + 4e-7 * np.maximum(np.abs(lo), np.abs(hi))
        lo = np.nextafter((lo - widen).astype(np.float32), np.float32(-np.inf))
        hi = np.nextafter((hi + widen).astype(np.float32), np.float32(np.inf))
        return lo, hi


class CellShafts:
    """The proofs of (surface cell, node) pairs, kept across batches.

    Sorted arrays, no Python loop per pair: cell keys -> dense cell ids
    (with per-cell counts of shafts tested and proven), and pair keys
    (cell id * n_nodes + node) -> answer. ``prove`` looks pairs up, tests
    the unknown ones in one vectorised shaft traversal and records the
    answers."""

    def __init__(self, layout: CellLayout, n_nodes: int):
        self.layout = layout
        self.n_nodes = np.int64(n_nodes)
        self._lock = threading.Lock()
        self._reset()

    def _reset(self):
        self.cell_keys = np.zeros(0, np.int64)      # sorted
        self.cell_ids = np.zeros(0, np.int64)       # dense id of each sorted key
        self.tested = np.zeros(0, np.int64)         # per dense id
        self.proven = np.zeros(0, np.int64)
        self.pair_keys = np.zeros(0, np.int64)      # sorted
        self.pair_vals = np.zeros(0, bool)
        self.record = False                         # (a worker's copy: log new answers for take_new)
        self._log = []                              # ShaftProofs not yet taken

    def __getstate__(self):
        state = self.__dict__.copy()
        del state["_lock"]
        state["_log"] = []
        state["record"] = False
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def _cell_ids(self, ukeys):
        """Dense ids (U,) of sorted unique cell keys, registering new ones."""
        pos = np.searchsorted(self.cell_keys, ukeys)
        found = pos < self.cell_keys.size
        found[found] = self.cell_keys[pos[found]] == ukeys[found]
        new = ukeys[~found]
        if new.size:
            first = self.tested.size
            keys = np.concatenate([self.cell_keys, new])
            ids = np.concatenate([self.cell_ids, first + np.arange(new.size, dtype=np.int64)])
            order = np.argsort(keys, kind="stable")
            self.cell_keys, self.cell_ids = keys[order], ids[order]
            self.tested = np.concatenate([self.tested, np.zeros(new.size, np.int64)])
            self.proven = np.concatenate([self.proven, np.zeros(new.size, np.int64)])
            pos = np.searchsorted(self.cell_keys, ukeys)
        return self.cell_ids[pos]

    def state(self, cell_key, nodes) -> np.ndarray:
        """(E,) int8 of (surface cell, node) pairs, without testing: 1
        proven, 0 not proven (or no cell, key -1), 2 unknown (``prove``
        would test it)."""
        out = np.zeros(cell_key.size, np.int8)
        sel = np.flatnonzero(cell_key >= 0)
        if sel.size == 0:
            return out
        with self._lock:
            known, ids = sorted_lookup(self.cell_keys, self.cell_ids, cell_key[sel])
            st = np.full(sel.size, 2, np.int8)
            k = np.flatnonzero(known)
            if k.size:
                pk = ids[k] * self.n_nodes + np.take(nodes, sel[k])
                hit, val = sorted_lookup(self.pair_keys, self.pair_vals, pk)
                st[k] = np.where(hit, val.astype(np.int8), np.int8(2))
        out[sel] = st
        return out

    def prove(self, cell_key, nodes, test) -> np.ndarray:
        """(E,) bool: node nodes[i] is proven fully visible from every
        point of surface cell cell_key[i] (-1: no cell, never proven).
        test(apex_lo, apex_hi, nodes) -> (N,) bool runs the shafts."""
        out = np.zeros(cell_key.size, bool)
        sel = np.flatnonzero(cell_key >= 0)
        if sel.size == 0:
            return out
        with self._lock:
            ukeys, inv_c = np.unique(cell_key[sel], return_inverse=True)
            ids = self._cell_ids(ukeys)[inv_c.reshape(-1)]
            pk = ids * self.n_nodes + np.take(nodes, sel)
            upk, inv = np.unique(pk, return_inverse=True)
            found, answer = sorted_lookup(self.pair_keys, self.pair_vals, upk)
            new = np.flatnonzero(~found)
            u_id, u_node = np.divmod(upk[new], self.n_nodes)
            rev = np.empty_like(self.cell_ids)
            rev[self.cell_ids] = self.cell_keys
            u_key = rev[u_id]
        if new.size:
            lo, hi = self.layout.boxes(u_key)
            empty = test(lo, hi, u_node)
            answer[new] = empty
            with self._lock:
                # (new arrays: a worker's copy may be read-only shared memory)
                self.tested = self.tested + np.bincount(u_id, minlength=self.tested.size)
                self.proven = self.proven + np.bincount(u_id, weights=empty, minlength=self.proven.size).astype(np.int64)
                keys = np.concatenate([self.pair_keys, upk[new]])
                vals = np.concatenate([self.pair_vals, empty])
                keys, first = np.unique(keys, return_index=True)   # (another thread's duplicates)
                self.pair_keys, self.pair_vals = keys, vals[first]
                if self.record:
                    self._log.append(ShaftProofs(u_key, u_node.astype(np.int64), empty.astype(bool)))
        out[sel] = answer[inv.reshape(-1)]
        return out

    def take_new(self) -> "ShaftProofs | None":
        """The answers tested since the last call (a worker's copy, record
        set), None if none; the log is emptied."""
        with self._lock:
            log, self._log = self._log, []
        if not log:
            return None
        return ShaftProofs(np.concatenate([p.cell_key for p in log]), np.concatenate([p.node for p in log]),
                           np.concatenate([p.empty for p in log]))

    def merge(self, proofs: "ShaftProofs | None") -> None:
        """Add answers tested elsewhere (a worker's take_new) to this cache;
        pairs already known keep their answer (the test is deterministic:
        both agree)."""
        if proofs is None or proofs.cell_key.size == 0:
            return
        with self._lock:
            ukeys, inv_c = np.unique(proofs.cell_key, return_inverse=True)
            ids = self._cell_ids(ukeys)[inv_c.reshape(-1)]
            pk = ids * self.n_nodes + proofs.node
            known, _ = sorted_lookup(self.pair_keys, self.pair_vals, pk)
            add = np.flatnonzero(~known)
            if add.size == 0:
                return
            pk, empty, ids = pk[add], proofs.empty[add], ids[add]
            keys, first = np.unique(np.concatenate([self.pair_keys, pk]), return_index=True)
            vals = np.concatenate([self.pair_vals, empty])[first]
            new = first >= self.pair_keys.size     # (the pairs added, once each)
            j = first[new] - self.pair_keys.size
            self.tested = self.tested + np.bincount(ids[j], minlength=self.tested.size)
            self.proven = self.proven + np.bincount(ids[j], weights=empty[j],
                                                    minlength=self.proven.size).astype(np.int64)
            self.pair_keys, self.pair_vals = keys, vals
