"""Build the Lightcuts Blender extension: one zip per platform in dist/.

    .venv/bin/python tools/build_extension.py [--platform linux-x64 ...] [--offline]

1. stage addon/ (the extension's package) with manifest.toml as
   blender_manifest.toml in build/extension/lightcuts/;
2. build lightcuts_core into a pure-Python wheel
   (wheels/lightcuts_core-<version>-py3-none-any.whl; only lightcuts_core,
   not the development-only lightcuts_addon alias of pyproject.toml);
3. download the embreex wheels the manifest lists (cp311 and cp313, Linux
   x86_64, Windows x64, macOS arm64 and x86_64) with
   ``pip download --only-binary=:all: --no-deps --platform ... --python-version ...``
   into the cache build/wheels/ (never committed; reused when present);
4. run Blender's extension tool, ``bl_pkg/cli/blender_ext.py`` from the bpy
   module, with this Python: ``validate`` on the staging directory,
   ``build --split-platforms`` into a temporary folder inside dist/ (the
   semantics of ``blender --command extension build --split-platforms``),
   ``validate`` on every zip, then each renamed onto its name in dist/: a
   failed build leaves the previous zips as they were.

A cached wheel in build/wheels/ that is damaged (truncated, not a zip, a
member failing its CRC) is removed with a warning and downloaded again.

Prints the zips and their sizes. Exit status non-zero on any failure.
"""

from __future__ import annotations

import argparse
import base64
import glob
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
BUILD = os.path.join(ROOT, "build")
WHEEL_CACHE = os.path.join(BUILD, "wheels")
STAGING = os.path.join(BUILD, "extension", "lightcuts")
DIST = os.path.join(ROOT, "dist")

EMBREEX = "embreex==4.4.0.post1"
# wheel platform tag in the file name -> pip --platform values to ask for
PIP_PLATFORMS = {
    "manylinux_2_27_x86_64.manylinux_2_28_x86_64": ["manylinux_2_28_x86_64"],
    "win_amd64": ["win_amd64"],
    "macosx_13_0_arm64": ["macosx_13_0_arm64"],
    "macosx_13_0_x86_64": ["macosx_13_0_x86_64"],
}
BLENDER_PLATFORMS = ("linux-x64", "windows-x64", "macos-arm64", "macos-x64")
# a fixed timestamp keeps the core wheel byte-identical between builds
ZIP_DATE = (2025, 1, 1, 0, 0, 0)


def log(msg):
    print(f"[build_extension] {msg}", flush=True)


def find_blender_ext() -> str:
    """Path of bl_pkg/cli/blender_ext.py inside the installed bpy module."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("error: the bpy module is not installed (pip install bpy==5.0.1)")
    base = os.path.dirname(spec.origin)
    hits = sorted(glob.glob(os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")))
    if not hits:
        raise SystemExit(f"error: bl_pkg/cli/blender_ext.py not found under {base}")
    return hits[-1]


def read_manifest() -> dict:
    with open(os.path.join(ROOT, "manifest.toml"), "rb") as fh:
        return tomllib.load(fh)


# ----------------------------------------------------------------------------
# lightcuts_core wheel
# ----------------------------------------------------------------------------
def _record_hash(data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"sha256={digest}"


# the core wheel's files: its modules and its package data (pyproject.toml's
# [tool.setuptools.package-data]: the GGX tables, lightcuts_core/ggx_tables.py)
CORE_WHEEL_SUFFIXES = (".py", ".npz")


def build_core_wheel(version: str, out_dir: str) -> str:
    """A minimal PEP 427 wheel of lightcuts_core only (pure Python)."""
    name = "lightcuts_core"
    dist_info = f"{name}-{version}.dist-info"
    path = os.path.join(out_dir, f"{name}-{version}-py3-none-any.whl")
    src = os.path.join(ROOT, "lightcuts_core")
    files: list[tuple[str, bytes]] = []
    for dirpath, dirnames, filenames in os.walk(src):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
        for fn in sorted(filenames):
            if not fn.endswith(CORE_WHEEL_SUFFIXES):
                continue
            full = os.path.join(dirpath, fn)
            arc = os.path.relpath(full, ROOT).replace(os.sep, "/")
            with open(full, "rb") as fh:
                files.append((arc, fh.read()))
    metadata = (
        "Metadata-Version: 2.1\n"
        f"Name: lightcuts-core\nVersion: {version}\n"
        "Summary: Lightcuts many-light renderer for direct light (numpy + embree)\n"
        "License: GPL-3.0-or-later\nRequires-Python: >=3.11\n"
        # numpy is Blender's, embreex is bundled beside this wheel
    ).encode()
    wheel = ("Wheel-Version: 1.0\nGenerator: lightcuts build_extension\n"
             "Root-Is-Purelib: true\nTag: py3-none-any\n").encode()
    files += [(f"{dist_info}/METADATA", metadata), (f"{dist_info}/WHEEL", wheel),
              (f"{dist_info}/top_level.txt", b"lightcuts_core\n")]
    record = "".join(f"{arc},{_record_hash(data)},{len(data)}\n" for arc, data in files)
    record += f"{dist_info}/RECORD,,\n"
    files.append((f"{dist_info}/RECORD", record.encode()))
    os.makedirs(out_dir, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for arc, data in files:
            info = zipfile.ZipInfo(arc, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return path


# ----------------------------------------------------------------------------
# embreex wheels
# ----------------------------------------------------------------------------
def _wheel_tags(filename: str):
    parts = os.path.basename(filename)[:-4].split("-")
    return parts[-3], parts[-1]          # python tag, platform tag


def wheel_damage(path: str) -> str | None:
    """Why the wheel (a zip) at ``path`` cannot be used, or None: not a zip
    (truncated, garbage bytes) or a member whose CRC fails."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None if bad is None else f"member {bad} fails its CRC"


def fetch_wheel(filename: str, offline: bool) -> str:
    """Path of a wheel the manifest lists, from the cache or pip download."""
    cached = os.path.join(WHEEL_CACHE, filename)
    if os.path.exists(cached):
        damage = wheel_damage(cached)
        if damage is None:
            return cached
        log(f"warning: the cached wheel {cached} is damaged ({damage}); it is removed and downloaded again")
        os.remove(cached)
    if offline:
        raise SystemExit(f"error: {filename} is not in {WHEEL_CACHE} and --offline was given")
    py_tag, plat = _wheel_tags(filename)
    if plat not in PIP_PLATFORMS:
        raise SystemExit(f"error: no pip platform known for wheel {filename}")
    py_version = f"{py_tag[2]}.{py_tag[3:]}"
    cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:", "--no-deps",
           "--python-version", py_version, "-d", WHEEL_CACHE]
    for p in PIP_PLATFORMS[plat]:
        cmd += ["--platform", p]
    cmd.append(EMBREEX)
    log(" ".join(cmd[2:]))
    os.makedirs(WHEEL_CACHE, exist_ok=True)
    subprocess.run(cmd, check=True)
    if not os.path.exists(cached):
        got = sorted(os.listdir(WHEEL_CACHE))
        raise SystemExit(f"error: pip did not produce {filename} (cache holds {got}); update manifest.toml")
    damage = wheel_damage(cached)
    if damage is not None:
        os.remove(cached)
        raise SystemExit(f"error: the downloaded wheel {filename} is damaged ({damage}); removed, run again")
    return cached


# ----------------------------------------------------------------------------
def stage(manifest: dict, offline: bool) -> str:
    if os.path.exists(STAGING):
        shutil.rmtree(STAGING)
    shutil.copytree(os.path.join(ROOT, "addon"), STAGING,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".*"))
    shutil.copyfile(os.path.join(ROOT, "manifest.toml"), os.path.join(STAGING, "blender_manifest.toml"))
    wheels_dir = os.path.join(STAGING, "wheels")
    os.makedirs(wheels_dir, exist_ok=True)
    core = build_core_wheel(manifest["version"], wheels_dir)
    log(f"core wheel {os.path.basename(core)} ({os.path.getsize(core)} bytes)")
    for entry in manifest.get("wheels", []):
        filename = os.path.basename(entry)
        target = os.path.join(STAGING, entry)
        if os.path.exists(target):
            continue
        if not filename.startswith("embreex-"):
            raise SystemExit(f"error: manifest lists {entry}, which this build does not make")
        shutil.copyfile(fetch_wheel(filename, offline), target)
    return STAGING


def run_ext(blender_ext: str, *args) -> str:
    cmd = [sys.executable, blender_ext, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    out = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise SystemExit(f"error: {' '.join(args[:1])} failed ({proc.returncode}):\n{out}")
    return out


def build(platforms=None, offline=False, out_dir=DIST) -> list[str]:
    """Build, validate and put in place the zips; returns their paths.

    Blender's builder writes into a temporary folder inside ``out_dir``
    (the same file system), every zip is validated there, then each is
    renamed onto its final name (os.replace): a failed build or validation
    leaves the zips ``out_dir`` held before byte-identical, and no temporary
    folder. Zips of platforms not rebuilt are kept."""
    manifest = read_manifest()
    blender_ext = find_blender_ext()
    staging = stage(manifest, offline)
    log("validate staging: " + run_ext(blender_ext, "validate", staging))
    os.makedirs(out_dir, exist_ok=True)
    stem = f"{manifest['id']}-{manifest['version']}"
    tmp_dir = tempfile.mkdtemp(prefix=".tmp-build-", dir=out_dir)
    try:
        out = run_ext(blender_ext, "build", "--source-dir", staging, "--output-dir", tmp_dir, "--split-platforms")
        log("build:\n" + "\n".join("    " + line for line in out.splitlines() if line.strip()))
        built = sorted(glob.glob(os.path.join(tmp_dir, f"{stem}-*.zip")))
        if platforms:
            wanted = {p.replace("-", "_") for p in platforms}
            built = [z for z in built if any(z.endswith(f"-{w}.zip") for w in wanted)]
        for z in built:
            run_ext(blender_ext, "validate", z)
        zips = []
        for z in built:                       # every zip validated: now put in place
            final = os.path.join(out_dir, os.path.basename(z))
            os.replace(z, final)
            zips.append(final)
            log(f"{os.path.relpath(final, ROOT)}: {os.path.getsize(final) / 1e6:.1f} MB, validated")
    finally:
        shutil.rmtree(tmp_dir, ignore_errors=True)
    return zips


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", action="append", choices=BLENDER_PLATFORMS,
                    help="keep only these platforms' zips (default: all four)")
    ap.add_argument("--offline", action="store_true", help="use only the wheel cache in build/wheels")
    ap.add_argument("--out", default=DIST)
    args = ap.parse_args(argv)
    zips = build(args.platform, args.offline, args.out)
    if not zips:
        raise SystemExit("error: no zip was written")


if __name__ == "__main__":
    main()
