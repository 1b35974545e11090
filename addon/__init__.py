"""Lightcuts: a many-light render engine for Blender (direct light).

The extension package. In an installed extension this package is
``bl_ext.<repo>.lightcuts``; in development (``pip install -e .``) it is
importable as ``lightcuts_addon``. Relative imports only inside it; the
renderer itself is the ``lightcuts_core`` package.
"""

bl_info = {
    "name": "Lightcuts",
    "author": "Lightcuts contributors",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "Render Properties > Render Engine > Lightcuts",
    "description": "Lightcuts many-light renderer (Walter et al. 2005) for direct light",
    "category": "Render",
    "support": "COMMUNITY",
}

try:
    from . import bake, engine, properties, ui, version_update, write_check  # noqa: E402
except ModuleNotFoundError as exc:
    if exc.name != "bpy":
        raise
    # Outside Blender without the bpy module: lightcuts_addon.cli (lightcuts-render)
    # says what to install and exits with code 2; register() needs Blender.
    BPY_MISSING: ModuleNotFoundError | None = exc
else:
    BPY_MISSING = None

_registered = False


def register():
    global _registered
    if _registered:
        return
    properties.register()
    engine.register()
    ui.register()
    bake.register()
    version_update.register()
    write_check.register()
    _registered = True


def unregister():
    global _registered
    if not _registered:
        return
    write_check.unregister()
    version_update.unregister()
    bake.unregister()
    ui.unregister()
    engine.unregister()
    properties.unregister()
    _registered = False
