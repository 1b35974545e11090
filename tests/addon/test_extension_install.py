"""The extension zip installs into the bpy module and renders.

Builds the linux-x64 zip with tools/build_extension.py (into a temporary
directory; embreex wheels come from the build/wheels cache or pip), then, in
a subprocess with a sandboxed user folder (BLENDER_USER_RESOURCES = a temp
dir) where neither the development lightcuts_core / lightcuts_addon nor the
virtualenv's embreex can be imported (an import hook hides them, so both
must come from the zip's wheels):

1. ``bpy.ops.extensions.package_install_files(filepath=zip,
   repo='user_default', enable_on_install=True)``;
2. the add-on ``bl_ext.user_default.lightcuts`` is enabled and the engine
   LIGHTCUTS is selectable; a tiny scene renders with it to an EXR;
3. a second process enables the installed extension with
   ``addon_utils.enable`` and renders again (what ``blender -b`` does with
   an installed extension).
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("bpy")

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))

SCENE_AND_RENDER = textwrap.dedent("""
    import json, math, sys
    import bpy
    def tiny_scene_render(path):
        # (read_factory_settings would also disable the user's add-ons)
        sc = bpy.context.scene
        for ob in list(bpy.data.objects):
            bpy.data.objects.remove(ob, do_unlink=True)
        me = bpy.data.meshes.new("floor")
        me.from_pydata([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [], [(0, 1, 2, 3)])
        sc.collection.objects.link(bpy.data.objects.new("floor", me))
        light = bpy.data.lights.new("lamp", "POINT"); light.energy = 100.0; light.shadow_soft_size = 0.0
        lo = bpy.data.objects.new("lamp", light); lo.location = (0, 0, 2); sc.collection.objects.link(lo)
        area = bpy.data.lights.new("panel", "AREA"); area.energy = 50.0; area.size = 0.5
        ao = bpy.data.objects.new("panel", area); ao.location = (1, 0, 2.5); sc.collection.objects.link(ao)
        cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam")); cam.location = (0, 0, 6)
        sc.collection.objects.link(cam); sc.camera = cam
        sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 32, 24, 100
        sc.render.engine = "LIGHTCUTS"
        # 12 tiles in 2 worker processes, started from the installed extension
        sc.lightcuts.threads, sc.lightcuts.tile_size = 2, 8
        sc.render.image_settings.file_format = "OPEN_EXR"
        sc.render.filepath = path
        bpy.ops.render.render(write_still=True)
        record = sys.modules["bl_ext.user_default.lightcuts.engine"].LAST_RENDER
        return sc.render.engine, record["stats"].workers, [m for _, m in record["reports"]]
""")

INSTALL = SCENE_AND_RENDER + textwrap.dedent("""
    zip_path, exr = sys.argv[1], sys.argv[2]
    res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                   enable_on_install=True)
    enabled = [a.module for a in bpy.context.preferences.addons]
    engine, workers, reports = tiny_scene_render(exr)
    import lightcuts_core, embreex
    print("RESULT " + json.dumps({"install": sorted(res), "enabled": enabled, "engine": engine,
                                  "workers": workers, "reports": reports,
                                  "core": lightcuts_core.__file__, "embreex": embreex.__file__}))
""")

ENABLE_AGAIN = SCENE_AND_RENDER + textwrap.dedent("""
    import addon_utils
    exr = sys.argv[1]
    mod = addon_utils.enable("bl_ext.user_default.lightcuts", default_set=True)
    engine, workers, reports = tiny_scene_render(exr)
    print("RESULT " + json.dumps({"module": getattr(mod, "__name__", None), "engine": engine,
                                  "workers": workers, "reports": reports}))
""")


# Runs first in the subprocess: a meta-path hook ahead of every other finder
# (including the editable install's) looks embreex and lightcuts_* up
# everywhere except the virtualenv's site-packages, so they must come from
# the extension's wheels; bpy and numpy still come from the virtualenv.
BOOTSTRAP = textwrap.dedent("""
    import importlib.machinery, os, sys
    VENV_SITE = os.path.realpath(os.environ["LC_SITE"])
    class _HideDevelopmentCopies:
        names = ("embreex", "lightcuts_core", "lightcuts_addon")
        def find_spec(self, name, path=None, target=None):
            if path is not None or name.split(".")[0] not in self.names:
                return None
            paths = [p for p in sys.path if os.path.realpath(p or ".") != VENV_SITE]
            spec = importlib.machinery.PathFinder.find_spec(name, paths)
            if spec is None:
                raise ModuleNotFoundError(f"{name} (the virtualenv's copy is hidden)", name=name)
            return spec
    sys.meta_path.insert(0, _HideDevelopmentCopies())
    script = sys.argv[1]
    sys.argv = sys.argv[1:]
    exec(compile(open(script).read(), script, "exec"))
""")


def _venv_site():
    """The virtualenv's site-packages (where embreex and bpy are installed)."""
    import embreex
    return os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))


def _run(code, args, env, tmp_path, name):
    script = tmp_path / f"{name}.py"
    script.write_text(code)
    proc = subprocess.run([sys.executable, "-c", BOOTSTRAP, str(script), *args],
                          env=env, capture_output=True, text=True, timeout=600, cwd=str(tmp_path))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, f"{name} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(lines[-1][len("RESULT "):])


def _read(path):
    import OpenImageIO as oiio
    px = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
    assert px is not None, f"{path} was not written"
    return np.asarray(px)[..., :3]


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"),
                           "--platform", "linux-x64", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = sorted(out.glob("lightcuts-*-linux_x64.zip"))
    assert len(zips) == 1, (list(out.iterdir()), proc.stdout)
    return zips[0]


def test_install_enable_and_render(linux_zip, tmp_path):
    sandbox = tmp_path / "user"
    sandbox.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["BLENDER_USER_RESOURCES"] = str(sandbox)
    env["LC_SITE"] = _venv_site()

    first = _run(INSTALL, [str(linux_zip), str(tmp_path / "first.exr")], env, tmp_path, "install")
    assert first["install"] == ["FINISHED"]
    assert "bl_ext.user_default.lightcuts" in first["enabled"]
    assert first["engine"] == "LIGHTCUTS"
    assert first["workers"] == "2 processes", first["reports"]
    # both packages come from the extension's wheels, not the development tree
    assert str(sandbox) in first["core"], first
    assert str(sandbox) in first["embreex"], first
    img = _read(tmp_path / "first.exr")
    assert img.shape == (24, 32, 3) and np.isfinite(img).all() and img.mean() > 0.01

    second = _run(ENABLE_AGAIN, [str(tmp_path / "second.exr")], env, tmp_path, "enable")
    assert second["module"] == "bl_ext.user_default.lightcuts"
    assert second["engine"] == "LIGHTCUTS"
    assert second["workers"] == "2 processes", second["reports"]
    np.testing.assert_allclose(_read(tmp_path / "second.exr"), img, rtol=1e-5, atol=1e-7)


def test_zip_and_core_wheel_ship_no_benchmarks(linux_zip):
    """Benchmarks, the demo and their helpers live in tools/bench/, outside
    both packages: neither the zip nor the core wheel inside it holds them."""
    import io
    import zipfile

    dev_only = ("bench", "demo", "objscene", "cycles_reference", "tools/")
    with zipfile.ZipFile(linux_zip) as zf:
        names = zf.namelist()
        wheels = [n for n in names if n.endswith(".whl") and "lightcuts_core" in n]
        assert len(wheels) == 1, names
        with zipfile.ZipFile(io.BytesIO(zf.read(wheels[0]))) as wf:
            names += wf.namelist()
    assert any(n.endswith("lightcuts_core/render.py") for n in names)
    assert not [n for n in names if any(d in n for d in dev_only)]
