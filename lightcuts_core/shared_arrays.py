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

A block the parent keeps (`SharedArrays`, render.Renderer's scene and light
forest, made once per Renderer): the object is copied once into a block
that lives until `close`, and the parent uses the copy whose large arrays
are read-only views of it in place of its own arrays. A later
`SharedPickle` of anything holding those views pickles references into
that block instead of copying them again (`_owned_ref`): the scene is held
once on the machine, the parent's views and every worker's mapping on the
same pages.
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


# The blocks this process made and keeps (SharedArrays): name ->
# (SharedMemory, address of its first byte, size). Their views are pickled
# by reference (_owned_ref), and unpickled here onto the same pages.
_OWNED: dict = {}


def _block_base(block) -> int:
    return int(np.frombuffer(block.buf, np.uint8, count=1).__array_interface__["data"][0])


def _owned_ref(a: np.ndarray):
    """(name, offset) of a C-contiguous array lying wholly in a block this
    process keeps (SharedArrays), else None."""
    if not a.flags.c_contiguous or a.nbytes == 0:
        return None
    start = a.__array_interface__["data"][0]
    for name, (_block, base, size) in _OWNED.items():
        if base <= start and start + a.nbytes <= base + size:
            return name, start - base
    return None


def in_kept_block(a) -> bool:
    """Whether `a` is an array lying wholly in a block this process keeps
    (SharedArrays not closed)."""
    return isinstance(a, np.ndarray) and _owned_ref(a) is not None


def _attach(name: str, offset: int, dtype: str, shape: tuple) -> np.ndarray:
    """Unpickling: the read-only view of an array in block `name` (one this
    process keeps, or mapped here until release())."""
    owned = _OWNED.get(name)
    block = owned[0] if owned is not None else _MAPPED.get(name)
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
    or keeps (SharedArrays) (0 for a private array): how the tests and the benchmark tell a view of
    shared memory from a copy."""
    if not isinstance(a, np.ndarray) or a.nbytes == 0:
        return 0
    start = a.__array_interface__["data"][0]
    for block in _MAPPED.values():
        base = np.frombuffer(block.buf, np.uint8, count=1).__array_interface__["data"][0]
        if base <= start < base + block.size:
            return int(a.nbytes)
    for _block, base, size in _OWNED.values():
        if base <= start < base + size:
            return int(a.nbytes)
    return 0


def mapped_blocks() -> list:
    """Names of the blocks this process maps through loads()."""
    return sorted(_MAPPED)


class _Collector(pickle.Pickler):
    """Pickles an object with its large arrays replaced by references into
    a block not yet created (offsets assigned in order of first sight)."""

    def __init__(self, file, name: str, min_bytes: int, reference=None):
        super().__init__(file, protocol=pickle.HIGHEST_PROTOCOL)
        self.name, self.min_bytes, self.reference = name, min_bytes, reference
        self.arrays: list = []   # (offset, array) to copy into the block
        self.size = 0
        self.n_referenced = 0    # arrays pickled as references into a block this process keeps

    def reducer_override(self, obj):
        if type(obj) in (np.ndarray, np.memmap) and obj.nbytes >= self.min_bytes and not obj.dtype.hasobject:
            ref = _owned_ref(obj) if _OWNED else None
            if ref is not None and self.reference is not None and ref[0] not in self.reference:
                ref = None
            if ref is not None:   # (already in a kept block: no second copy)
                self.n_referenced += 1
                return _attach, (ref[0], ref[1], obj.dtype.str, tuple(obj.shape))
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
    reference: arrays that lie in a block this process keeps (SharedArrays)
              are pickled as references into it, not copied: into any
              such block (None) or into the blocks named in `reference`
              only (the others' arrays copied like any other).
    n_referenced how many arrays were pickled so.
    Raises OSError when the block cannot be created or its pages reserved
    (nothing is left behind)."""

    def __init__(self, obj, min_bytes: int | None = None, reference=None):
        from multiprocessing import shared_memory
        min_bytes = max(int(SHARED_MIN_BYTES if min_bytes is None else min_bytes), 1)
        # (POSIX names: at most 31 characters on macOS)
        name = f"lc{os.getpid():x}_{secrets.token_hex(5)}"
        buf = io.BytesIO()
        collector = _Collector(buf, name, min_bytes, reference)
        collector.dump(obj)
        self.name = name
        self.n_referenced = collector.n_referenced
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


def _detach(block) -> None:
    """Let go of `block`'s mapping without unmapping it under a view: close
    its file descriptor and drop its memoryview and mmap, which the views
    made on them keep alive (numpy holds the memoryview as their base):
    the pages are unmapped when the last view is freed, at once when there
    is none. (SharedMemory.close unmaps even while numpy views of it are
    alive, and a read through them would then crash the process.)"""
    fd = getattr(block, "_fd", -1)
    if fd >= 0:
        os.close(fd)
        block._fd = -1
    block._buf = None
    block._mmap = None


class SharedArrays:
    """`obj` copied once into a block of shared memory that this process
    keeps until close(): `.obj` is the copy, its arrays of at least
    min_bytes read-only views of the block (numpy writeable False), the
    rest copies by value. SharedPickles made while the block is kept
    reference these views instead of copying them (a worker maps the
    block by name). Arrays that lie in another kept block are copied,
    except in the blocks named in `reference` (kept by the caller at
    least as long as this one): they stay views of those.

    nbytes   bytes of the arrays in the block (0: none large enough, no
             block; .obj is then a plain copy).
    name     the block's name (on Linux /dev/shm/NAME), None without one.
    Raises OSError (or another error of shared memory) when the block cannot
    be made; nothing is left behind."""

    def __init__(self, obj, min_bytes: int | None = None, reference=()):
        packed = SharedPickle(obj, min_bytes, reference=frozenset(reference))
        self.nbytes, self.n_arrays = packed.nbytes, packed.n_arrays
        block, packed._block = packed._block, None
        self.name = None if block is None else packed.name
        self._block = block
        if block is not None:
            _OWNED[self.name] = (block, _block_base(block), block.size)
        try:
            self.obj = pickle.loads(packed.payload)
        except BaseException:
            self.close()
            raise

    @property
    def closed(self) -> bool:
        return self._block is None

    def close(self) -> None:
        """Remove the block's name (no worker can map it any more; its
        pages stay while something maps them) and unmap it here once the
        views in this process are gone. Idempotent."""
        block, self._block = self._block, None
        if block is None:
            return
        _OWNED.pop(self.name, None)
        try:
            block.unlink()
        except FileNotFoundError:
            pass
        finally:
            _detach(block)


def owned_blocks() -> list:
    """Names of the blocks this process keeps (SharedArrays not closed)."""
    return sorted(_OWNED)
