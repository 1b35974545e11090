"""The pixels of a frame in tile order (a tile's pixels a contiguous run,
tiles row-major, a tile's pixels row-major in it), computed for the runs
asked instead of kept as (Q,) arrays of the whole frame.

The order is that of a stable sort of the pixels by tile id
``(y // ts) * ceil(W / ts) + x // ts`` (render.py sorted them so before):
for every pixel of the frame the q-th pixel in tile order is, with t the
tile whose run [start_t, start_t + w_t h_t) holds q and l = q - start_t,
    x = tx_t ts + l mod w_t,   y = ty_t ts + l div w_t
(w_t, h_t the tile's width and height, clipped at the frame's edges). A
render border's pixels (an explicit (Q,2) list) are sorted and kept: the
caller's list is of that size already.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass
class TileOrder:
    """width, height, tile_size of the frame; pixels (Q,2) int64 (x, y)
    in tile order, or None: every pixel of the frame (computed per run).
    tile_ids (N,) the tiles that hold pixels, sorted; tile_start (N+1,)
    int64 the first pixel index of each in tile order (and Q)."""

    width: int
    height: int
    tile_size: int
    pixels: np.ndarray | None
    tile_ids: np.ndarray
    tile_start: np.ndarray

    @classmethod
    def of_frame(cls, width: int, height: int, tile_size: int, pixels: np.ndarray | None = None) -> "TileOrder":
        """The tile order of every pixel (pixels None) or of the (Q,2)
        (x, y) pixels given (sorted stably by tile id, as a render sorts them)."""
        ts = int(tile_size)
        n_tx, n_ty = -(-int(width) // ts), -(-int(height) // ts)
        if pixels is None:
            tile_ids = np.arange(n_tx * n_ty, dtype=np.int64)
            ty, tx = np.divmod(tile_ids, n_tx)
            # (N,) w_t h_t: each tile's size clipped at the frame's edges
            count = np.minimum(ts, width - tx * ts) * np.minimum(ts, height - ty * ts)
            return cls(int(width), int(height), ts, None, tile_ids,
                       np.concatenate([[0], np.cumsum(count)]).astype(np.int64))
        xs, ys = pixels[:, 0].astype(np.int64), pixels[:, 1].astype(np.int64)
        tile_id = (ys // ts) * n_tx + xs // ts
        order = np.argsort(tile_id, kind="stable")
        tile_id = tile_id[order]
        tile_ids, first = np.unique(tile_id, return_index=True)
        return cls(int(width), int(height), ts, np.stack([xs[order], ys[order]], axis=1), tile_ids,
                   np.concatenate([first, [tile_id.size]]).astype(np.int64))

    @property
    def size(self) -> int:
        """Q, the pixels rendered."""
        return int(self.tile_start[-1])

    def xy(self, q) -> tuple:
        """(xs, ys) int64 of the pixels at tile-order indices q (an int
        array of any shape, or a slice)."""
        if isinstance(q, slice):
            q = np.arange(*q.indices(self.size), dtype=np.int64)
        q = np.asarray(q, np.int64)
        if self.pixels is not None:
            return self.pixels[q, 0], self.pixels[q, 1]
        ts = self.tile_size
        n_tx = -(-self.width // ts)
        t = np.searchsorted(self.tile_start, q, side="right") - 1   # the tile holding q
        ty, tx = np.divmod(self.tile_ids[t], n_tx)
        tw = np.minimum(ts, self.width - tx * ts)                     # w_t
        local_y, local_x = np.divmod(q - self.tile_start[t], tw)      # l div w_t, l mod w_t
        return tx * ts + local_x, ty * ts + local_y

    def batches(self, max_pixels: int) -> list:
        """[(q0, q1)] runs of whole tiles, each at most max_pixels pixels
        unless a single tile is larger (render._tile_batches's rule)."""
        n = self.size
        if n == 0:
            return [(0, 0)]
        starts = self.tile_start[1:-1].tolist()
        bounds = [0]
        for start, end in zip(starts + [n], starts[1:] + [n, n]):
            # (a loop per tile: the next tile [start, end) would overfill the batch)
            if start < n and end - bounds[-1] > max_pixels:
                bounds.append(start)
        bounds.append(n)
        return [(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
