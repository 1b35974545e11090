"""On-disk cache helpers for view-independent preprocesses (the visibility
grid): a content key (sha256 over named arrays and a parameter dict) and
atomic ``.npz`` files in a cache folder.

The folder is ``$LIGHTCUTS_CACHE_DIR`` when set, else ``~/.cache/lightcuts``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile

import numpy as np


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


def save_npz(path: str, **arrays) -> None:
    """Write a compressed ``.npz`` atomically (temporary file in the same
    folder, then ``os.replace``), creating the folder if needed."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load_npz(path: str) -> dict | None:
    """The arrays of a ``.npz`` as a dict, or None when the file is missing
    or unreadable (a damaged cache entry is rebuilt, not fatal)."""
    if not os.path.isfile(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError):
        return None
