"""A scene the export refuses (no visible geometry, every triangle
degenerate, no lights, no camera) ends the render with its message and a
clean exit, never a crash, in every entry point that a farm uses:
``bpy.ops.render.render(write_still=True)`` and ``animation=True`` (what
``blender -b file.blend -E LIGHTCUTS -f 1`` / ``-a`` run) and
``lightcuts-render``. Each render runs in its own process, so that a crash
(a signal) fails the test instead of taking the test runner down."""

import os
import subprocess
import sys

import pytest

from test_cli import cli_command

HERE = os.path.dirname(os.path.abspath(__file__))

# A bpy-module process: the add-on registered, a 48x36 scene of one case,
# then Blender's render operator; prints what the operator did.
SCRIPT = r"""
import sys
sys.path.insert(0, {here!r})
import bpy
import lightcuts_addon
lightcuts_addon.register()
from blender_scenes import add_camera, add_point_light, link
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.engine = 'LIGHTCUTS'
scene.render.resolution_x, scene.render.resolution_y = 48, 36
scene.render.resolution_percentage = 100
case = {case!r}
if case != "no_camera":
    add_camera(scene)
if case != "no_lights":
    add_point_light(scene)
if case in ("degenerate", "no_lights", "no_camera"):
    # (degenerate: three vertices on one line; otherwise a real triangle)
    far = (2.0, 0.0, 0.0) if case == "degenerate" else (0.0, 1.0, 0.0)
    me = bpy.data.meshes.new("Tri")
    me.from_pydata([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), far], [], [(0, 1, 2)])
    link(bpy.data.objects.new("Tri", me), scene)
if {sky!r}:
    # a Hosek / Wilkie sky: baked by Cycles before the render (bake_world.py, render_init)
    world = bpy.data.worlds.new("Sky")
    scene.world = world
    nodes = world.node_tree.nodes
    sky = nodes.new("ShaderNodeTexSky")
    sky.sky_type = "HOSEK_WILKIE"
    world.node_tree.links.new(sky.outputs[0], nodes["Background"].inputs[0])
if {fmt!r} == "OPEN_EXR_MULTILAYER":
    scene.render.image_settings.media_type = 'MULTI_LAYER_IMAGE'   # (Blender 5.0: before the format)
scene.render.image_settings.file_format = {fmt!r}
scene.frame_start, scene.frame_end = 1, 2
scene.render.filepath = {path!r}
if {save!r}:
    bpy.ops.wm.save_as_mainfile(filepath={save!r})
    sys.exit(0)
try:
    bpy.ops.render.render(write_still=True, animation={animation!r})
    print("RENDER RETURNED")
except RuntimeError as exc:
    print("RENDER FAILED:", exc)
sys.stdout.flush()
"""

# (case, the message's words)
CASES = [
    ("no_geometry", "Nothing to render: the scene has no visible mesh"),
    ("degenerate", "Nothing to render: every triangle of the scene is degenerate"),
    ("no_lights", "No lights"),
    # (Blender's own check, before the engine runs)
    ("no_camera", "no camera"),
]


def _run(tmp_path, case, animation=False, save="", sky=False, fmt="PNG"):
    script = SCRIPT.format(here=HERE, case=case, path=str(tmp_path / "frame_####"),
                           animation=animation, save=save, sky=sky, fmt=fmt)
    env = dict(os.environ, LIGHTCUTS_CACHE_DIR=str(tmp_path / "cache"))
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          env=env)


def _frames(folder):
    return sorted(name for name in os.listdir(folder) if name.startswith("frame_"))


@pytest.mark.parametrize("case, words", CASES, ids=[c for c, _ in CASES])
def test_a_refused_scene_fails_the_render_without_a_crash(tmp_path, case, words):
    """write_still: the operator raises with the message (exit 0 of the
    Python program that catches it, no signal), no image file is written
    (none is left for a farm to take as a frame) and no traceback."""
    proc = _run(tmp_path, case)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"exit {proc.returncode} (a negative code is a signal):\n{out[-3000:]}"
    assert "RENDER FAILED:" in proc.stdout, out[-3000:]
    assert words.lower() in proc.stdout.lower(), out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert _frames(tmp_path) == []


def test_an_animation_of_a_scene_without_geometry_stops_at_its_first_frame(tmp_path):
    """animation=True (blender -b -a): the first frame's error stops the
    job, no frame file written, no crash."""
    proc = _run(tmp_path, "no_geometry", animation=True)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{out[-3000:]}"
    assert "RENDER FAILED:" in proc.stdout and "Nothing to render" in proc.stdout, out[-3000:]
    assert _frames(tmp_path) == []


def test_lightcuts_render_of_a_scene_without_geometry_exits_1(tmp_path):
    """lightcuts-render: 'frame 1: FAILED: Nothing to render ...', exit 1,
    nothing in the output folder."""
    blend = tmp_path / "empty.blend"
    saved = _run(tmp_path, "no_geometry", save=str(blend))
    assert saved.returncode == 0 and blend.exists(), saved.stderr[-3000:]
    out_dir = tmp_path / "out"
    proc = subprocess.run(cli_command() + [str(blend), "-o", str(out_dir)], capture_output=True, text=True,
                          timeout=300, env=dict(os.environ, LIGHTCUTS_CACHE_DIR=str(tmp_path / "cache")))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, f"exit {proc.returncode}:\n{out[-3000:]}"
    assert "frame 1: FAILED: Nothing to render" in out, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert not out_dir.exists() or os.listdir(out_dir) == []


@pytest.mark.parametrize("fmt", ["PNG", "OPEN_EXR_MULTILAYER"])
def test_a_failed_frame_after_the_pre_render_bake_leaves_no_image(tmp_path, fmt):
    """After the pre-render bake (a Hosek / Wilkie world, baked in
    render_init) Blender's bake operator has emptied the render's report
    list (RE_SetReports(re, nullptr), object_bake_api.cc), so the engine's
    error no longer fails the operator and Blender writes a blank,
    transparent frame and says 'Saved' (measured before the fix: a 48x36
    PNG of zeros, exit 0). The engine leaves a blank result (Blender's
    writer crashes on a multilayer EXR of a render that began none: see
    the lightcuts-render test below); the render_write handler removes the
    frame and prints the error (blender -b then exits 1, write_check.py)."""
    proc = _run(tmp_path, "no_geometry", sky=True, fmt=fmt)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{out[-3000:]}"
    assert "Nothing to render" in out, out[-3000:]
    assert "Error: Lightcuts: frame 1 was not rendered (Nothing to render" in proc.stderr, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert _frames(tmp_path) == []


def test_lightcuts_render_after_the_pre_render_bake_fails_the_frame_without_a_crash(tmp_path):
    """lightcuts-render of a scene without geometry under a baked sky
    (before: Segmentation fault, exit 139/-11, in Blender's EXR writer):
    'frame 1: FAILED: Nothing to render', exit 1, no file left."""
    blend = tmp_path / "sky.blend"
    saved = _run(tmp_path, "no_geometry", save=str(blend), sky=True)
    assert saved.returncode == 0 and blend.exists(), saved.stderr[-3000:]
    out_dir = tmp_path / "out"
    proc = subprocess.run(cli_command() + [str(blend), "-o", str(out_dir)], capture_output=True, text=True,
                          timeout=600, env=dict(os.environ, LIGHTCUTS_CACHE_DIR=str(tmp_path / "cache")))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, f"exit {proc.returncode} (a negative code is a signal):\n{out[-3000:]}"
    assert "frame 1: FAILED: Nothing to render" in out, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert not out_dir.exists() or os.listdir(out_dir) == []
