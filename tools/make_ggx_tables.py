"""Integrate the GGX albedo tables (lightcuts_core/microfacet.py's quadrature)
and write them to lightcuts_core/ggx_tables.npz (ggx_tables.write: temp file
+ rename), the file the package ships and every process loads.

    .venv/bin/python tools/make_ggx_tables.py

Run it after changing the quadrature, the grids or the integrands;
tests/core/test_microfacet_tables.py fails while the file and the code part.
Prints the time taken and the file's size and sha256.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time

sys.path.insert(0, os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")))

from lightcuts_core import ggx_tables  # noqa: E402


def main() -> int:
    t0 = time.perf_counter()
    tables = ggx_tables.integrate()
    elapsed = time.perf_counter() - t0
    ggx_tables.write(ggx_tables.TABLES_FILE, tables)
    with open(ggx_tables.TABLES_FILE, "rb") as fh:
        data = fh.read()
    print(f"integrated in {elapsed:.2f} s; wrote {ggx_tables.TABLES_FILE} ({len(data)} bytes, "
          f"sha256 {hashlib.sha256(data).hexdigest()[:16]}), key {ggx_tables.tables_key().tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
