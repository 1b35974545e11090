"""On-disk cache helpers for view-independent preprocesses (the visibility
grid): a content key (sha256 over named arrays and a parameter dict) and
atomic, checksummed ``.npz`` entries in a cache folder.

The folder is ``$LIGHTCUTS_CACHE_DIR`` when set, else ``~/.cache/lightcuts``.

Reliability: an entry is written to a temporary file in the folder and
renamed into place (a crash or a full disk never leaves half an entry under
its name; two renders storing the same entry at once both succeed). Each
entry holds a sha256 of its payload (``_checksum``): an entry that cannot be
read (a bit flip that breaks zlib, a truncated file) or whose checksum does
not match is reported by ``load_entry`` as damaged, and the caller rebuilds
it and replaces the entry (with a warning), never a failed render.

Size: the folder is kept under ``max_cache_bytes()`` by removing the least
recently used entries (an entry's modification time is set when it is
used) after every store. The bound is ``$LIGHTCUTS_CACHE_MAX_MB`` megabytes
when set (0: no bound), else DEFAULT_MAX_MB.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time

import numpy as np

DEFAULT_MAX_MB = 2048   # a visibility grid entry is 0.01-20 MB: ~100+ scenes
CHECKSUM = "_checksum"  # the payload's sha256 (payload_checksum), stored in each entry
STALE_TEMP_SECONDS = 3600.0  # temporary files older than this are left-overs of a crash


def default_cache_dir() -> str:
    """``$LIGHTCUTS_CACHE_DIR`` or ``~/.cache/lightcuts``."""
    env = os.environ.get("LIGHTCUTS_CACHE_DIR")
    if env:
        return env
    return os.path.join(os.path.expanduser("~"), ".cache", "lightcuts")


def content_key(tag: str, arrays: dict, params: dict) -> str:
    """sha256 hex digest of ``tag``, every array of ``arrays`` (name, dtype,
    shape and C-order bytes, in sorted name order) and ``params`` (JSON with
    sorted keys; values must be JSON-serialisable)."""
    h = hashlib.sha256()
    h.update(tag.encode())
    for name in sorted(arrays):
        arr = np.ascontiguousarray(np.asarray(arrays[name]))
        h.update(f"|{name}|{arr.dtype.str}|{arr.shape}|".encode())
        h.update(arr.tobytes())
    h.update(json.dumps(params, sort_keys=True, default=_jsonable).encode())
    return h.hexdigest()


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cache key: cannot serialise {type(value).__name__}")


def payload_checksum(arrays: dict) -> str:
    """sha256 hex digest of the arrays (name, dtype, shape, bytes; sorted by
    name), the entry's ``_checksum`` left out."""
    return content_key("payload", {k: v for k, v in arrays.items() if k != CHECKSUM}, {})


def save_npz(path: str, **arrays) -> None:
    """Write a compressed ``.npz`` atomically (write_npz_atomic) with the
    payload's checksum, creating the folder if needed. Raises OSError (a
    read-only folder, a full disk)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    arrays[CHECKSUM] = np.asarray(payload_checksum(arrays))
    write_npz_atomic(path, arrays)


def write_npz_atomic(path, arrays: dict) -> None:
    """np.savez_compressed of ``arrays`` into a temporary file in the target's
    folder, synced, then renamed onto ``path`` (os.replace): a failed or
    interrupted write leaves the previous file intact and no partial one.
    Raises OSError."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~current_umask())    # (mkstemp's file is 0600)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def current_umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class DamagedEntry(Exception):
    """A cache entry that exists but cannot be used; the message says why."""


def load_entry(path: str) -> dict | None:
    """The arrays of a cache entry (without ``_checksum``), None when there
    is no entry; DamagedEntry when it cannot be read or its checksum does not
    match. A used entry's modification time is set to now (LRU order)."""
    if not os.path.exists(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # zlib.error, BadZipFile, EOFError, ValueError, OSError ...
        raise DamagedEntry(f"unreadable: {type(exc).__name__}: {exc}") from None
    stored = arrays.pop(CHECKSUM, None)
    if stored is None or stored.shape != () or stored.dtype.kind != "U":
        raise DamagedEntry("no checksum")
    if str(stored) != payload_checksum(arrays):
        raise DamagedEntry("checksum mismatch (the file was altered)")
    try:
        os.utime(path)
    except OSError:
        pass
    return arrays


def load_npz(path: str) -> dict | None:
    """The arrays of an entry, or None when it is missing or damaged."""
    try:
        return load_entry(path)
    except DamagedEntry:
        return None


def max_cache_bytes() -> int:
    """The cache folder's bound in bytes: ``$LIGHTCUTS_CACHE_MAX_MB`` (0 = no
    bound) or DEFAULT_MAX_MB; a value that is not a number is the default."""
    text = os.environ.get("LIGHTCUTS_CACHE_MAX_MB", "").strip()
    try:
        mb = float(text) if text else DEFAULT_MAX_MB
    except ValueError:
        mb = DEFAULT_MAX_MB
    if not mb >= 0:
        mb = DEFAULT_MAX_MB
    return int(mb * (1 << 20)) if mb else 0


def evict(folder: str, max_bytes: int | None = None, prefix: str = "", keep: str | None = None) -> list:
    """Remove the least recently used ``prefix*.npz`` entries of ``folder``
    until they take at most ``max_bytes`` (default max_cache_bytes(); 0: no
    bound); ``keep`` (a path) is never removed. Temporary files older than
    STALE_TEMP_SECONDS (a crashed write) go too. Returns the removed paths."""
    max_bytes = max_cache_bytes() if max_bytes is None else max_bytes
    removed = []
    entries = []
    now = time.time()
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        path = os.path.join(folder, name)
        try:
            st = os.stat(path)
        except OSError:
            continue
        if name.startswith(".tmp-") and now - st.st_mtime > STALE_TEMP_SECONDS:
            try:
                os.unlink(path)
                removed.append(path)
            except OSError:
                pass
        elif name.startswith(prefix) and name.endswith(".npz"):
            entries.append((st.st_mtime, st.st_size, path))
    if not max_bytes:
        return removed
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):  # oldest use first
        if total <= max_bytes:
            break
        if keep is not None and os.path.abspath(path) == os.path.abspath(keep):
            continue
        try:
            os.unlink(path)
            removed.append(path)
            total -= size
        except OSError:
            pass
    return removed
