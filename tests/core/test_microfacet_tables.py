"""The GGX albedo tables shipped in lightcuts_core/ggx_tables.npz
(lightcuts_core/ggx_tables.py) against the quadrature that makes them, and
their use: a process reads them instead of integrating them, a damaged or
stale file is not used (a warning, the tables integrated), and the core
wheel and pyproject's package data carry the file.

    .venv/bin/python -m pytest -q tests/core/test_microfacet_tables.py
"""

import importlib.util
import os
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest

from lightcuts_core import ggx_tables, microfacet

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_shipped_tables_equal_the_quadrature():
    """Integrated again (microfacet's quadrature, ~1.3 s) the tables equal
    the file's to float precision (this machine: bit for bit); a change of
    the integrands without tools/make_ggx_tables.py fails here."""
    shipped = ggx_tables.load()
    fresh = ggx_tables.integrate()
    for name in ("e", "e_avg", "s"):
        a, b = getattr(shipped, name), getattr(fresh, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13, err_msg=name)
    # the file holds real tables (not zeros): E(rough 0) = 1, E falls with roughness
    assert np.allclose(shipped.e[:, 0], 1, atol=2e-3)
    assert shipped.e_avg[-1] < 0.6 < shipped.e_avg[0]


def test_lookups_read_the_file_without_integrating(monkeypatch):
    """E, E_avg and every remap slice come from the file: the quadrature is
    never run (it raises here), and the lookups equal the file's cells."""
    monkeypatch.setattr(microfacet, "_E_TABLE", None)
    monkeypatch.setattr(microfacet, "_EAVG_TABLE", None)
    monkeypatch.setattr(microfacet, "_S_TABLES", {})

    def no_quadrature(*args):
        raise AssertionError("the tables were integrated")
    monkeypatch.setattr(microfacet, "_in_runs", no_quadrature)
    shipped = ggx_tables.load()
    # at the grid's nodes (rough 5/31, mu 9/31): the cells themselves
    np.testing.assert_allclose(microfacet.albedo_e(np.array([5 / 31]), np.array([9 / 31])), shipped.e[9, 5],
                               rtol=1e-12)
    np.testing.assert_allclose(microfacet.albedo_e_avg(np.array([4 / 31])), shipped.e_avg[4], rtol=1e-12)
    z = np.array([0.0, 1 / 15, 0.5, 0.99])
    eta = (1 + z * z) / (1 - z * z)                       # z = sqrt((eta - 1) / (eta + 1))
    s = microfacet.remap_s(np.full(4, 0.3), np.full(4, 0.6), eta)
    assert s.shape == (4,) and np.all((s >= 0) & (s <= 1))
    assert np.isclose(s[1], microfacet._read_2d(shipped.s[1], 0.3, 0.6))


def _child(code, tables_file=None):
    """Run ``code`` in a fresh interpreter (ggx_tables.TABLES_FILE replaced
    by ``tables_file`` first); returns its stdout and stderr."""
    prelude = "import warnings; warnings.simplefilter('always')\nfrom lightcuts_core import ggx_tables\n"
    if tables_file is not None:
        prelude += f"ggx_tables.TABLES_FILE = {tables_file!r}\n"
    proc = subprocess.run([sys.executable, "-c", prelude + code], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout, proc.stderr


_LOOKUP = ("import numpy as np\nfrom lightcuts_core import microfacet as m\n"
           "r, mu, eta = np.array([0.2, 0.7]), np.array([0.3, 0.9]), np.array([1.45, 2.2])\n"
           "print(m.albedo_e(r, mu).tobytes().hex(), m.albedo_e_avg(r).tobytes().hex(), "
           "m.remap_s(r, mu, eta).tobytes().hex(), m._E_TABLE.flags.writeable)\n")


def _damaged(tmp_path, kind):
    with open(ggx_tables.TABLES_FILE, "rb") as fh:
        data = bytearray(fh.read())
    path = tmp_path / f"{kind}.npz"
    if kind == "flipped byte":
        data[len(data) // 2] ^= 0x20
    elif kind == "truncated":
        data = data[: len(data) // 3]
    elif kind == "stale key":
        t = ggx_tables.load()
        ggx_tables.write(str(path), t)
        with zipfile.ZipFile(path) as zf:
            members = {n: zf.read(n) for n in zf.namelist()}
        key = ggx_tables.tables_key()
        key[1] += 1                                           # another quadrature
        import io
        buf = io.BytesIO()
        np.save(buf, key)
        members["key.npy"] = buf.getvalue()
        with zipfile.ZipFile(path, "w") as zf:
            for n, b in members.items():
                zf.writestr(n, b)
        return str(path)
    elif kind == "missing":
        return str(path)
    path.write_bytes(bytes(data))
    return str(path)


@pytest.mark.parametrize("kind", ["flipped byte", "truncated", "stale key", "missing"])
def test_damaged_or_stale_file_warns_and_integrates(tmp_path, kind):
    """A file that cannot be used: a warning naming it, the tables
    integrated, the lookups the same bytes as with the good file."""
    bad = _damaged(tmp_path, kind)
    with pytest.raises((OSError, zipfile.BadZipFile, ValueError, EOFError)):
        ggx_tables.load(bad)
    good_out, good_err = _child(_LOOKUP)
    assert "not used" not in good_err
    out, err = _child(_LOOKUP, bad)
    assert bad in err and "GGX albedo tables are not used" in err, err
    assert out.split()[:3] == good_out.split()[:3]
    assert good_out.split()[3] == "False"                 # the file's arrays are read-only


def test_write_is_byte_identical_and_atomic(tmp_path):
    """tools/make_ggx_tables.py's write: the same bytes as the shipped file
    (fixed timestamps), no temporary file left."""
    path = tmp_path / "t.npz"
    ggx_tables.write(str(path), ggx_tables.load())
    with open(ggx_tables.TABLES_FILE, "rb") as fh:
        assert path.read_bytes() == fh.read()
    assert sorted(os.listdir(tmp_path)) == ["t.npz"]


def test_wheel_and_package_data_carry_the_file(tmp_path):
    """The extension's core wheel (tools/build_extension.build_core_wheel)
    holds the file byte for byte; pyproject.toml lists it as package data."""
    spec = importlib.util.spec_from_file_location("build_extension_tables",
                                                  os.path.join(ROOT, "tools", "build_extension.py"))
    be = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(be)
    wheel = be.build_core_wheel("0.0.0", str(tmp_path))
    with zipfile.ZipFile(wheel) as zf, open(ggx_tables.TABLES_FILE, "rb") as fh:
        assert zf.read("lightcuts_core/ggx_tables.npz") == fh.read()
        record = zf.read("lightcuts_core-0.0.0.dist-info/RECORD").decode()
    assert "lightcuts_core/ggx_tables.npz,sha256=" in record
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        data = tomllib.load(fh)["tool"]["setuptools"]["package-data"]
    assert "ggx_tables.npz" in data["lightcuts_core"]
