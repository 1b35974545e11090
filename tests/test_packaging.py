"""pyproject.toml's package list against the source tree.

The editable install of the development venv imports any directory below the
checkout, so a package missing from ``[tool.setuptools] packages`` shows only
in a real ``pip install .`` or wheel, which then lacks its modules. These
tests read the list and the tree (no build, no network) and fail when they
part: a directory of modules not listed, or listed but gone.
"""

import os
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _setuptools_table() -> dict:
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        return tomllib.load(fh)["tool"]["setuptools"]


def _package_dir(name: str, package_dir: dict[str, str]) -> str:
    """Directory of a dotted package name, as setuptools maps it: the longest
    prefix named in ``package-dir`` replaced by its directory."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        prefix = ".".join(parts[:cut])
        if prefix in package_dir:
            return os.path.join(ROOT, package_dir[prefix], *parts[cut:])
    return os.path.join(ROOT, *parts)


def _source_dirs() -> dict[str, str]:
    """Every directory under lightcuts_core/ and addon/ holding a .py file
    -> the dotted name it installs as, using pyproject's package-dir."""
    table = _setuptools_table()
    roots = {os.path.normpath(os.path.join(ROOT, d)): name for name, d in table["package-dir"].items()}
    roots.setdefault(os.path.join(ROOT, "lightcuts_core"), "lightcuts_core")
    found = {}
    for top, top_name in roots.items():
        for dirpath, dirnames, filenames in os.walk(top):
            dirnames[:] = [d for d in dirnames if d != "__pycache__" and not d.startswith(".")]
            if any(f.endswith(".py") for f in filenames):
                rel = os.path.relpath(dirpath, top)
                found[dirpath] = top_name if rel == "." else ".".join([top_name, *rel.split(os.sep)])
    return found


def test_every_module_directory_is_a_listed_package():
    table = _setuptools_table()
    listed = set(table["packages"])
    dirs = _source_dirs()
    assert "lightcuts_addon.export" in dirs.values()        # the tree walk sees the sub-packages
    no_init = sorted(d for d in dirs if not os.path.isfile(os.path.join(d, "__init__.py")))
    assert not no_init, f"directories of modules without __init__.py (not installed): {no_init}"
    missing = sorted(set(dirs.values()) - listed)
    assert not missing, f"packages not in pyproject.toml's [tool.setuptools] packages: {missing}"


def test_every_listed_package_exists():
    table = _setuptools_table()
    gone = sorted(name for name in table["packages"]
                  if not os.path.isfile(os.path.join(_package_dir(name, table["package-dir"]), "__init__.py")))
    assert not gone, f"pyproject.toml lists packages with no __init__.py: {gone}"
