"""A worker set-up's large arrays in one block of shared memory, pickled by
reference instead of by value.

A render sends its WorkerSetup (scene, light forest, visibility grid, the
lower bounds' shaft BVH) to every worker process (workers.py). Pickled by
value, each worker would hold a private copy of every array: with N workers
N copies beside the parent's. `SharedPickle.dumps` instead copies every
array of at least SHARED_MIN_BYTES once into one block of shared memory
(multiprocessing.shared_memory; on Linux a file in /dev/shm) and pickles a
reference to it (block name, offset, dtype, shape); `loads` in a worker maps
the block and rebuilds each such array as a read-only view of it, so the
OS holds one copy for every worker (each worker's PSS counts a 1/N share of
it). The rest of the set-up (small arrays, the refiner, Python objects) is
pickled by value as before.

Lifetime: the parent owns the block (`SharedPickle.close` unmaps and
unlinks it after the render); a worker maps it while it holds the set-up
and unmaps it when the set-up is dropped (`release`). Unlinking while a
worker still maps it is safe (POSIX keeps the pages until the last
mapping goes). The parent reserves the block's pages up front
(posix_fallocate where the OS has it): a /dev/shm too small for the scene
(e.g. a container's 64 MiB) is an OSError here, never a SIGBUS later while
copying; the caller (workers.WorkerPool) then pickles by value.

Views are read-only: a worker that wrote into a set-up array would change
every worker's copy and the parent's block, so an in-place write raises
(ValueError) instead.
"""

from __future__ import annotations

import io
import os
import pickle
import secrets

import numpy as np

SHARED_MIN_BYTES = 1 << 16   # arrays at least this big go into shared memory (smaller: by value)
ALIGN = 64                   # bytes; every array starts on a cache line


def _align(n: int) -> int:
    return (n + ALIGN - 1) // ALIGN * ALIGN


def _open_block(name: str):
    """Map an existing block without registering it with this process's
    multiprocessing resource tracker (Python < 3.13 registers blocks it only
    attaches to, and its tracker would unlink the parent's block, with a
    warning, when this worker exits)."""
    from multiprocessing import resource_tracker, shared_memory
    try:
        return shared_memory.SharedMemory(name=name, track=False)   # Python >= 3.13
    except TypeError:
        pass
    register = resource_tracker.register
    resource_tracker.register = lambda *args, **kwargs: None   # (this thread only runs: set-up time)
    try:
        return shared_memory.SharedMemory(name=name)
    finally:
        resource_tracker.register = register


# The worker's mapped blocks: name -> SharedMemory (mapped on the first
# array that refers to it, unmapped by release()).
_MAPPED: dict = {}


def _attach(name: str, offset: int, dtype: str, shape: tuple) -> np.ndarray:
    """Unpickling: the read-only view of an array in block `name`."""
    block = _MAPPED.get(name)
    if block is None:
        block = _MAPPED[name] = _open_block(name)
    a = np.ndarray(shape, np.dtype(dtype), buffer=block.buf, offset=offset)
    a.flags.writeable = False
    return a


def loads(payload: bytes):
    """The object pickled by SharedPickle.dumps, its large arrays views of
    the shared block (mapped here until release())."""
    return pickle.loads(payload)


def release() -> None:
    """Unmap the blocks mapped by loads(). Call after the objects holding
    views were dropped; a block some array still views stays mapped (its
    pages are freed with that array)."""
    for name in list(_MAPPED):
        block = _MAPPED.pop(name)
        try:
            block.close()
        except BufferError:   # a view is still alive somewhere: unmapped with it
            _LINGERING.append(block)


_LINGERING: list = []   # blocks release() could not unmap yet (kept so that __del__ does not complain)


def shared_bytes(a: np.ndarray) -> int:
    """Bytes of `a` that lie in a block this process mapped through loads()
    (0 for a private array): how the tests and the benchmark tell a view of
    shared memory from a copy."""
    if not isinstance(a, np.ndarray) or a.nbytes == 0:
        return 0
    start = a.__array_interface__["data"][0]
    for block in _MAPPED.values():
        base = np.frombuffer(block.buf, np.uint8, count=1).__array_interface__["data"][0]
        if base <= start < base + block.size:
            return int(a.nbytes)
    return 0


def mapped_blocks() -> list:
    """Names of the blocks this process maps through loads()."""
    return sorted(_MAPPED)


class _Collector(pickle.Pickler):
    """Pickles an object with its large arrays replaced by references into
    a block not yet created (offsets assigned in order of first sight)."""

    def __init__(self, file, name: str, min_bytes: int):
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.name, self.min_bytes = name, min_bytes
        self.arrays: list = []   # (offset, array) to copy into the block
        self.size = 0

    def reducer_override(self, obj):
        if type(obj) in (np.ndarray, np.memmap) and obj.nbytes >= self.min_bytes and not obj.dtype.hasobject:
            offset = self.size
            self.arrays.append((offset, obj))
            self.size = _align(offset + obj.nbytes)
            return _attach, (self.name, offset, obj.dtype.str, tuple(obj.shape))
        return NotImplemented


class SharedPickle:
    """One object pickled with its large arrays in one shared block.

    payload   bytes: the pickle (references into the block, the rest by value).
    nbytes    the arrays' bytes in the block (0: none was large enough, no block).
    n_arrays  how many arrays went into the block.
    min_bytes the smallest array shared (default SHARED_MIN_BYTES; empty
              arrays are always pickled by value).
    Raises OSError when the block cannot be created or its pages reserved
    (nothing is left behind)."""

    def __init__(self, obj, min_bytes: int | None = None):
        from multiprocessing import shared_memory
        min_bytes = max(int(SHARED_MIN_BYTES if min_bytes is None else min_bytes), 1)
        # (POSIX names: at most 31 characters on macOS)
        name = f"lc{os.getpid():x}_{secrets.token_hex(5)}"
        buf = io.BytesIO()
        collector = _Collector(buf, name, min_bytes)
        collector.dump(obj)
        self.payload = buf.getvalue()
        self.nbytes = int(sum(a.nbytes for _, a in collector.arrays))
        self.n_arrays = len(collector.arrays)
        self._block = None
        if not collector.arrays:
            return
        block = shared_memory.SharedMemory(name=name, create=True, size=max(collector.size, 1))
        try:
            fd = getattr(block, "_fd", -1)
            if hasattr(os, "posix_fallocate") and fd >= 0:
                os.posix_fallocate(fd, 0, block.size)   # ENOSPC now, not SIGBUS while copying
            for offset, a in collector.arrays:
                view = np.ndarray(a.shape, a.dtype, buffer=block.buf, offset=offset)
                view[...] = a
                del view
        except BaseException:
            block.close()
            block.unlink()
            raise
        self._block = block

    def close(self) -> None:
        """Unmap and remove the block (workers that still map it keep their
        pages until they release it)."""
        block, self._block = self._block, None
        if block is not None:
            try:
                block.close()
            finally:
                try:
                    block.unlink()
                except FileNotFoundError:
                    pass
