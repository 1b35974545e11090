"""The GGX albedo tables shipped with the package (ggx_tables.npz beside
this module), so that a process reads them instead of integrating them.

microfacet.py integrates Cycles' multiscatter tables by quadrature: E
(32 mu x 32 roughness), E_avg (32 roughness) and the Principled dielectric
layer's remap s (16 z x 16 mu x 16 roughness; Kulla & Conty 2017, Cycles'
ggx_gen_schlick_ior_s). They are a pure function of the quadrature and the
grids, but integrating them costs ~1.3 s of CPU per process (E 0.2 s,
each of the 16 z slices 0.07 s), paid by the first export of every
process (a background render, each ``lightcuts-render``) and by every
worker process that shades a Principled surface. ``tools/make_ggx_tables.py``
integrates them once and writes the file; ``shipped()`` loads it (~1 ms).

The file carries its key (FORMAT, the quadrature's _NXI x _NPHI, the grids'
sizes): a file that is missing, damaged (zipfile's CRC check of each
member, shapes, dtype, values outside [0, 1] or not finite) or of another
key is not used, with a warning naming the file and why, and the tables
are integrated as before. tests/core/test_microfacet_tables.py integrates
them again and compares them with the file to float precision.
"""

from __future__ import annotations

import io
import os
import tempfile
import warnings
import zipfile
from dataclasses import dataclass

import numpy as np

TABLES_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ggx_tables.npz")
FORMAT = 1
# a fixed timestamp keeps the file byte-identical between generations
ZIP_DATE = (2025, 1, 1, 0, 0, 0)
_MEMBERS = ("key", "e", "e_avg", "s")


@dataclass(frozen=True)
class GGXTables:
    """e (32 mu, 32 rough) E; e_avg (32 rough,) E_avg; s (16 z, 16 mu,
    16 rough) the remap factor (all float64, read-only)."""
    e: np.ndarray
    e_avg: np.ndarray
    s: np.ndarray


def tables_key() -> np.ndarray:
    """(5,) int64: FORMAT, the quadrature (_NXI, _NPHI), the grids (E, S)."""
    from . import microfacet as mf
    return np.array([FORMAT, mf._NXI, mf._NPHI, mf.E_SIZE, mf.S_SIZE], np.int64)


def integrate() -> GGXTables:
    """Every table by microfacet's quadrature (~1.3 s)."""
    from . import microfacet as mf
    e, e_avg = mf.integrate_e_tables()
    s = np.stack([mf.integrate_s_slice(k) for k in range(mf.S_SIZE)])
    return GGXTables(e, e_avg, s)


def _shapes():
    from . import microfacet as mf
    return {"e": (mf.E_SIZE, mf.E_SIZE), "e_avg": (mf.E_SIZE,), "s": (mf.S_SIZE,) * 3}


def load(path: str = TABLES_FILE) -> GGXTables:
    """The tables of the file at ``path``. Raises OSError (missing,
    unreadable), zipfile.BadZipFile (damaged: not a zip, a CRC failing) or
    ValueError (another key, members, shape, dtype or values)."""
    with np.load(path, allow_pickle=False) as z:
        if sorted(z.files) != sorted(_MEMBERS):
            raise ValueError(f"members {sorted(z.files)}, expected {sorted(_MEMBERS)}")
        arrays = {name: z[name] for name in _MEMBERS}
    key = tables_key()
    if arrays["key"].shape != key.shape or not np.array_equal(arrays["key"], key):
        raise ValueError(f"key {arrays['key'].tolist()} (FORMAT, NXI, NPHI, E, S), this code's {key.tolist()}")
    for name, shape in _shapes().items():
        a = arrays[name]
        if a.dtype != np.float64 or a.shape != shape:
            raise ValueError(f"{name}: {a.dtype} {a.shape}, expected float64 {shape}")
        if not (np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1):
            raise ValueError(f"{name}: values outside [0, 1] or not finite")
        a.flags.writeable = False
    return GGXTables(arrays["e"], arrays["e_avg"], arrays["s"])


_SHIPPED: GGXTables | None = None
_TRIED = False


def shipped() -> GGXTables | None:
    """The shipped tables (loaded once per process), or None with a warning
    when the file cannot be used (the caller integrates them)."""
    global _SHIPPED, _TRIED
    if not _TRIED:
        try:
            _SHIPPED = load(TABLES_FILE)
        except (OSError, EOFError, zipfile.BadZipFile, ValueError) as exc:
            warnings.warn(f"{TABLES_FILE}: the shipped GGX albedo tables are not used ({type(exc).__name__}: "
                          f"{exc}); they are integrated in this process instead (~1.3 s)", RuntimeWarning,
                          stacklevel=2)
        _TRIED = True
    return _SHIPPED


def write(path: str, tables: GGXTables) -> None:
    """The tables and this code's key as an uncompressed .npz (members
    key, e, e_avg, s; fixed timestamps) in a temporary file in the target's
    folder, synced, then renamed onto ``path``. Raises OSError."""
    arrays = {"key": tables_key(), "e": tables.e, "e_avg": tables.e_avg, "s": tables.s}
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            with zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as zf:
                for name in _MEMBERS:
                    buf = io.BytesIO()
                    np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
                    info = zipfile.ZipInfo(f"{name}.npy", ZIP_DATE)
                    info.external_attr = 0o644 << 16
                    zf.writestr(info, buf.getvalue())
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
