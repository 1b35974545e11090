"""Fixtures for the add-on tests (bpy module, headless): the add-on is
registered once per session; each test builds its scene in code."""

import os

import pytest

bpy = pytest.importorskip("bpy")

# The visibility grid is on by default: keep its cache out of the home directory.
if "LIGHTCUTS_CACHE_DIR" not in os.environ:
    import tempfile
    os.environ["LIGHTCUTS_CACHE_DIR"] = tempfile.mkdtemp(prefix="lightcuts-test-cache-")


@pytest.fixture(scope="session")
def addon():
    import lightcuts_addon
    lightcuts_addon.register()
    yield lightcuts_addon
    # Unregistered at interpreter exit by Blender; unregistering here would
    # break other test modules sharing the session.


@pytest.fixture(autouse=True)
def keep_export(monkeypatch):
    """The tests read the exported scene of a render (LAST_RENDER["scene"],
    ["motion"]), which the engine keeps only with KEEP_EXPORT
    (test_engine.py checks that it keeps none by default)."""
    from lightcuts_addon import engine
    monkeypatch.setattr(engine, "KEEP_EXPORT", True)


@pytest.fixture
def empty_scene(addon):
    """A factory-empty file with the Lightcuts engine selected."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'LIGHTCUTS'
    scene.render.resolution_x = 48
    scene.render.resolution_y = 36
    scene.render.resolution_percentage = 100
    return scene
