"""The frame's shading points, spooled to a temporary folder batch by batch.

A render traces its camera rays in batches of whole tiles
(render.CAMERA_BATCH_SAMPLES) but its whole-frame pre-passes (the VPL
clamp's probe, the error floor's white, the adaptive grid's cells and
pilot) read the frame's points before the first tile; holding them in
memory made the parent's memory grow with the image (~150 B per point of
ShadingPoints' arrays; docs/PERFORMANCE.md, "Memory and scale: the night
city"). PointSpool writes each batch's ShadingPoints arrays to files (one
raw file per field, the batches appended) as the batch is traced and reads
back only the rows asked for (a tile's points: one read per field; the
pre-passes' samples: per batch, the run of rows that holds them): the
process holds a tile's points, not the frame's (the OS's page cache keeps
what it can spare).

The rows read are the bytes written, so a render's image is the one of
the points held in memory. take(index) is what ShadingPoints.take gives
on the frame's points merged as specular._concat_points merges them (a
batch without smooth normals contributes its shading normals, without
objects -1, without GGX lobes zeros, when another batch has them).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading

import numpy as np

from .microfacet import GGX_COLUMNS, concat_lobes
from .shading import ShadingPoints

_OPTIONAL = ("smooth_normal", "object", "ggx")


class _Column:
    """One field's rows of every batch appended in one raw file: batches[k]
    = (byte offset, rows, dtype, row shape). Reads and writes under the
    spool's lock (tiles are read from several threads)."""

    def __init__(self, path: str):
        self.file = open(path, "w+b")
        self.end = 0
        self.batches: dict = {}

    def write(self, batch: int, a: np.ndarray) -> None:
        a = np.ascontiguousarray(a)
        self.file.seek(self.end)
        if a.size:
            self.file.write(memoryview(a).cast("B"))
        self.batches[batch] = (self.end, len(a), a.dtype, a.shape[1:])
        self.end += a.nbytes

    def read(self, batch: int, lo: int, hi: int) -> np.ndarray:
        """Rows [lo, hi) of one batch (a new array)."""
        offset, _, dtype, tail = self.batches[batch]
        out = np.empty((hi - lo,) + tail, dtype)
        if out.size:
            row = out.nbytes // out.shape[0]
            self.file.seek(offset + lo * row)
            if self.file.readinto(memoryview(out).cast("B")) != out.nbytes:
                raise OSError(f"the spool file {self.file.name} is short")
        return out

    def close(self) -> None:
        self.file.close()


class PointSpool:
    """ShadingPoints of consecutive batches in files under a new temporary
    folder (``folder``: where to make it, None: the system's). append(points)
    per batch, in order; then len(), take(index), rows(a, b), column(name);
    close() deletes the folder (also at garbage collection)."""

    def __init__(self, folder: str | None = None):
        self.path = tempfile.mkdtemp(prefix="lightcuts-points-", dir=folder)
        self.starts = [0]                 # (B+1,) first row of each batch, then the total
        self.fields: list = []            # per batch: the names of its arrays written
        self.has = {name: False for name in _OPTIONAL}   # (some batch has the optional field)
        self.sample_starts = [0]          # (B+1,) first sample of each batch's per-sample arrays
        self.sample_names: list = []      # per batch: the per-sample arrays written
        self.columns: dict = {}           # name -> _Column
        self.lock = threading.Lock()

    def __len__(self) -> int:
        return int(self.starts[-1])

    def _write(self, batch: int, name: str, a: np.ndarray) -> None:
        with self.lock:
            if name not in self.columns:
                self.columns[name] = _Column(os.path.join(self.path, name + ".bin"))
            self.columns[name].write(batch, a)

    def _rows(self, batch: int, name: str, lo: int, hi: int) -> np.ndarray:
        with self.lock:
            return self.columns[name].read(batch, lo, hi)

    def append(self, points: ShadingPoints) -> None:
        """Write one batch's points (raises OSError when a file cannot be
        written: the caller keeps the points in memory instead)."""
        batch = len(self.fields)
        names = list(ShadingPoints._ARRAYS) + [n for n in _OPTIONAL if getattr(points, n) is not None]
        for name in names:
            self._write(batch, name, getattr(points, name))
        for name in _OPTIONAL:
            self.has[name] = self.has[name] or name in names
        self.fields.append(set(names))
        self.starts.append(self.starts[-1] + len(points))

    def append_samples(self, arrays: dict) -> None:
        """Write one batch's per-sample arrays (name -> (S, ...) array, the
        same S for all; the camera paths' emission, background, alpha...),
        in batch order (raises OSError as append)."""
        batch = len(self.sample_names)
        n = None
        for name, a in arrays.items():
            self._write(batch, "s-" + name, a)
            n = len(a) if n is None else n
        self.sample_names.append(set(arrays))
        self.sample_starts.append(self.sample_starts[-1] + int(n or 0))

    def samples(self, name: str, a: int, b: int) -> np.ndarray:
        """Samples [a, b) of the per-sample array ``name`` (a tile's: one
        batch's run), read batch by batch."""
        starts = self.sample_starts
        pieces = []
        for k in range(len(self.sample_names)):      # (a loop per batch: those overlapping [a, b))
            lo, hi = max(a, starts[k]), min(b, starts[k + 1])
            if lo < hi or (not pieces and k == len(self.sample_names) - 1):
                pieces.append(self._rows(k, "s-" + name, max(lo - starts[k], 0), max(hi - starts[k], lo - starts[k], 0)))
        return np.concatenate(pieces) if len(pieces) > 1 else pieces[0]

    def _read(self, batch: int, name: str, local) -> np.ndarray:
        """Rows ``local`` (an index array or a slice, of the batch) of one
        field: a slice read as it is, an index array as the run of rows
        from its least to its largest (at most the batch's); a missing
        optional field filled as _concat_points fills it."""
        if name not in self.fields[batch]:
            if name == "smooth_normal":
                return self._read(batch, "normal", local)
            n = len(np.arange(self.starts[batch], self.starts[batch + 1])[local])
            return np.full(n, -1, np.int32) if name == "object" else np.zeros((n, GGX_COLUMNS), np.float32)
        if isinstance(local, slice):
            lo, hi, _ = local.indices(self.starts[batch + 1] - self.starts[batch])
            return self._rows(batch, name, lo, max(lo, hi))
        if local.size == 0:
            return self._rows(batch, name, 0, 0)
        lo = int(local.min())
        run = self._rows(batch, name, lo, int(local.max()) + 1)
        return run if run.shape[0] == local.size and local[0] == lo and (np.diff(local) == 1).all() \
            else run[local - lo]

    def _gather(self, index: np.ndarray) -> ShadingPoints:
        index = np.asarray(index, np.int64).reshape(-1)
        starts = np.asarray(self.starts, np.int64)
        batch = np.searchsorted(starts, index, side="right") - 1
        if index.size and (index.min() < 0 or index.max() >= len(self)):
            raise IndexError("PointSpool: row out of range")
        ordered = bool((np.diff(batch) >= 0).all())   # (a tile's rows: one batch, in order)
        order = np.arange(index.size) if ordered else np.argsort(batch, kind="stable")
        sb = batch[order]
        bounds = np.flatnonzero(np.r_[True, sb[1:] != sb[:-1], True]) if index.size else np.zeros(1, np.int64)
        names = list(ShadingPoints._ARRAYS) + [n for n in _OPTIONAL if self.has[n]]
        pieces = {name: [] for name in names}
        for a, b in zip(bounds[:-1], bounds[1:]):      # (a loop per batch holding rows)
            k = int(sb[a])
            local = index[order[a:b]] - starts[k]
            for name in names:
                pieces[name].append(self._read(k, name, local))
        back = None
        if not ordered:
            back = np.empty_like(order)
            back[order] = np.arange(order.size)

        def field(name):
            if not pieces[name]:
                shape = {"exponent": (0,), "object": (0,), "ggx": (0, GGX_COLUMNS)}.get(name, (0, 3))
                return np.zeros(shape, np.int32 if name == "object" else np.float32)
            out = pieces[name][0] if len(pieces[name]) == 1 else (
                concat_lobes(pieces[name]) if name == "ggx" else np.concatenate(pieces[name]))
            return out if back is None else out[back]
        return ShadingPoints(*(field(n) for n in ShadingPoints._ARRAYS),
                             **{n: field(n) if self.has[n] else None for n in _OPTIONAL})

    def take(self, index) -> ShadingPoints:
        """The rows ``index`` (K,) int (any order, repeats allowed) as
        ShadingPoints: the merged frame's points.take(index)."""
        return self._gather(index)

    def rows(self, a: int, b: int) -> ShadingPoints:
        """The rows [a, b) (a tile's points: one batch's run)."""
        return self._gather(np.arange(a, b))

    def column(self, name: str) -> np.ndarray:
        """One field of every row (the grid pre-pass's positions and normals:
        12 B per point), read batch by batch."""
        parts = [self._read(k, name, slice(None)) for k in range(len(self.fields))]
        if not parts:
            return np.zeros((0, 3), np.float32)
        return np.concatenate(parts)

    def close(self) -> None:
        with self.lock:
            for column in self.columns.values():
                column.close()
            self.columns = {}
        shutil.rmtree(self.path, ignore_errors=True)

    def __del__(self):
        if hasattr(self, "lock"):
            self.close()


class SpooledSamples:
    """A per-sample array of the frame (S, ...) in a PointSpool, read by
    slices: column[a:b] (the tiles' runs of samples)."""

    def __init__(self, spool: PointSpool, name: str):
        self.spool, self.name = spool, name

    def __len__(self) -> int:
        return int(self.spool.sample_starts[-1])

    def __getitem__(self, key) -> np.ndarray:
        if not isinstance(key, slice) or key.step not in (None, 1):
            raise TypeError("SpooledSamples: read by slices [a:b]")
        a, b, _ = key.indices(len(self))
        return self.spool.samples(self.name, a, max(a, b))


class SpooledFramePoints:
    """The frame's points as the render's pre-passes and tiles read them
    (a ShadingPoints' interface, the part they use): take(index), len(),
    and ``position`` / ``geo_normal`` (P,3), read from the spool on first
    use and kept until drop_columns() (the pre-passes read them whole;
    the tiles do not)."""

    def __init__(self, spool: PointSpool):
        self.spool = spool
        self._columns: dict = {}

    def __len__(self) -> int:
        return len(self.spool)

    def take(self, index) -> ShadingPoints:
        return self.spool.take(index)

    def _column(self, name):
        if name not in self._columns:
            self._columns[name] = self.spool.column(name)
        return self._columns[name]

    @property
    def position(self) -> np.ndarray:
        return self._column("position")

    @property
    def geo_normal(self) -> np.ndarray:
        return self._column("geo_normal")

    def drop_columns(self) -> None:
        self._columns.clear()

    def close(self) -> None:
        self._columns.clear()
        self.spool.close()
