"""The add-on's smoke test inside one bpy module's virtual environment
(run by tools/test_matrix.py, not by pytest).

    python tools/matrix_smoke.py render OUT_DIR   # register, build, F12, save
    python tools/matrix_smoke.py passes FILE.exr  # the passes in a multilayer EXR

``render``: registers the add-on, builds a tiny scene in a factory-empty
file (a 4 m plane, a point light, a camera; 48 x 36 pixels), renders it
through the engine (``bpy.ops.render.render(write_still=True)``) into
OUT_DIR/engine.exr, saves OUT_DIR/smoke.blend for the command-line check,
prints one ``SMOKE`` line per step (``SMOKE register ok`` ...) and finally
``SMOKE-DONE``, then shuts down as ``lightcuts-render`` does (worker pool
closed, add-on unregistered) and ends the process through
``lightcuts_addon.cli.exit_process``. Whether it exits cleanly is measured
by the caller.

``passes``: prints ``PASSES ok`` if every channel below is in the EXR,
else ``PASSES missing ...``.
"""

import os
import sys

# Channels every Lightcuts render writes (suffixes of the multilayer names).
REQUIRED_CHANNELS = ("Combined.R", "Cut Size.X", "Shadow Rays.X", "Error Bound.X", "Direct.G")


def exr_channels(path: str) -> list[str]:
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OSError(f"{path}: cannot open ({oiio.geterror()})")
    names = []
    sub = 0
    while inp.seek_subimage(sub, 0):
        names += list(inp.spec().channelnames)
        sub += 1
    inp.close()
    return names


def missing_channels(path: str) -> list[str]:
    names = exr_channels(path)
    return [c for c in REQUIRED_CHANNELS if not any(n.endswith(c) for n in names)]


def build_scene():
    """A plane, a point light and a camera looking down at the plane."""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    mesh = bpy.data.meshes.new("Plane")
    mesh.from_pydata([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [], [(0, 1, 2, 3)])
    plane = bpy.data.objects.new("Plane", mesh)
    scene.collection.objects.link(plane)
    light_data = bpy.data.lights.new("Point", type='POINT')
    light_data.energy = 500.0
    light = bpy.data.objects.new("Point", light_data)
    light.location = (0.5, -0.5, 2.0)
    scene.collection.objects.link(light)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.0, -4.0, 3.0)
    cam.rotation_euler = (0.93, 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = 'LIGHTCUTS'
    scene.render.resolution_x = 48
    scene.render.resolution_y = 36
    scene.render.resolution_percentage = 100
    s = scene.render.image_settings
    if hasattr(s, "media_type"):  # before the file format (Blender 5.0+)
        s.media_type = 'MULTI_LAYER_IMAGE'
    s.file_format = 'OPEN_EXR_MULTILAYER'
    s.color_depth = '32'
    from lightcuts_addon.passes import EXTRA_PASSES
    for pdef in EXTRA_PASSES:  # the Lightcuts passes on, as a user ticks them
        if not pdef.blender_toggle:
            setattr(scene.view_layers[0].lightcuts, pdef.prop, True)
    return scene


def render(out_dir: str) -> int:
    import bpy
    import lightcuts_addon
    print(f"SMOKE blender {bpy.app.version_string}", flush=True)
    try:
        lightcuts_addon.register()
        print("SMOKE register ok", flush=True)
        scene = build_scene()
        if scene.render.engine != 'LIGHTCUTS':
            print(f"SMOKE engine-render failed: engine is {scene.render.engine!r}", flush=True)
            return 1
        exr = os.path.join(out_dir, "engine.exr")
        scene.render.filepath = exr
        bpy.ops.render.render(write_still=True)
        if not os.path.isfile(exr):
            print("SMOKE engine-render failed: no EXR written", flush=True)
            return 1
        print("SMOKE engine-render ok", flush=True)
        missing = missing_channels(exr)
        print("SMOKE engine-passes " + ("ok" if not missing else "failed: missing " + ", ".join(missing)),
              flush=True)
        scene.render.engine = 'BLENDER_WORKBENCH'  # lightcuts-render must switch it back
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out_dir, "smoke.blend"), copy=True)
        print("SMOKE-DONE", flush=True)
        return 0 if not missing else 1
    finally:
        from lightcuts_core.workers import close_shared_pool
        close_shared_pool()
        try:
            lightcuts_addon.unregister()
        except Exception as exc:  # (register failed)
            print(f"SMOKE unregister: {exc}", flush=True)


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "render":
        return render(os.path.abspath(argv[1]))
    if len(argv) == 2 and argv[0] == "passes":
        try:
            missing = missing_channels(argv[1])
        except OSError as exc:
            print(f"PASSES failed: {exc}")
            return 1
        print("PASSES ok" if not missing else "PASSES missing " + ", ".join(missing))
        return 0 if not missing else 1
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    code = main(sys.argv[1:])
    if sys.argv[1:2] == ["render"]:
        from lightcuts_addon.cli import exit_process
        exit_process(code)
    sys.exit(code)
