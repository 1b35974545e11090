"""The failures found by the audit of docs/RELIABILITY.md, each a test
that fails before its fix: values a driver or a modifier can produce
(each renders what can be rendered, with a warning naming the object,
never an error about something else nor a silently different image), a
cancelled VPL set-up, and lightcuts-render's messages. Through the bpy
module (headless) and the CLI."""

import os

import bpy
import numpy as np
import pytest

from blender_scenes import add_point_light, basic_scene, render_exr_with_lightcuts, render_lightcuts


def _warnings(record):
    return [m for level, m in record["reports"] if level == 'WARNING']


def _triangles_without(mesh, vertex):
    """Blender's own tessellation (RNA loop_triangles): the triangles that
    do not use ``vertex``."""
    mesh.calc_loop_triangles()
    return sum(1 for t in mesh.loop_triangles if vertex not in t.vertices[:])


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -1e30])
def test_bad_vertex_position_drops_its_faces_only(empty_scene, capfd, value):
    """One vertex of the box NaN, infinite (Blender stores FLT_MAX) or
    beyond the core's MAX_COORDINATE. Before: NaN made the batch's diagonal
    NaN, so every triangle failed the zero-area test ('Nothing to render:
    the scene has no visible mesh...', with the floor in view); FLT_MAX made
    the floor's triangles 'degenerate' and the core refused the scene
    ('tri_vertices: coordinate 3.4e+38 at index (0, 2, 0)'). Now the faces
    using that vertex are dropped, with a warning naming the object."""
    floor, box = basic_scene(empty_scene)
    box.data.vertices[0].co = (value, 0.0, 0.0)
    expected = _triangles_without(floor.data, -1) + _triangles_without(box.data, 0)
    record, message = render_lightcuts(expect_error=True)
    out, err = capfd.readouterr()
    assert message is None and record["error"] is None, message
    assert "Traceback" not in out + err and "RuntimeWarning" not in err, err
    warnings = _warnings(record)
    assert any("'Box'" in m and "NaN, infinite" in m for m in warnings), warnings
    assert not any("degenerate" in m for m in warnings), warnings
    assert record["scene"].n_triangles == expected
    assert np.isfinite(record["result"].radiance).all()


def test_bad_vertex_same_image_as_without_those_triangles(empty_scene):
    """The image with a NaN vertex equals the image of a mesh made of
    Blender's own triangles of that mesh (RNA loop_triangles) without the
    ones using that vertex: nothing else changes (a quad keeps its half
    that does not use it, as Blender tessellates it)."""
    floor, box = basic_scene(empty_scene)
    box.data.vertices[0].co = (float("nan"), 0.0, 0.0)
    bad = render_lightcuts()["result"].radiance.copy()
    me = box.data
    me.calc_loop_triangles()
    verts = [tuple(v.co) if i else (0.0, 0.0, 0.0) for i, v in enumerate(me.vertices)]
    tris = [t.vertices[:] for t in me.loop_triangles if 0 not in t.vertices[:]]
    assert 0 < len(tris) < len(me.loop_triangles)
    clean = bpy.data.meshes.new("BoxTriangles")
    clean.from_pydata(verts, [], tris)
    clean.update()
    box.data = clean
    good = render_lightcuts()["result"].radiance
    np.testing.assert_array_equal(bad, good)


def test_infinite_light_power_is_named_and_skipped(empty_scene, capfd):
    """An infinite Power (before: 'Invalid scene: omni_intensity: non-finite
    value (NaN or inf) at index (0, 0)', the frame failed without naming
    the light): the light is skipped with a warning naming it, the others
    render."""
    basic_scene(empty_scene)
    bad = add_point_light(empty_scene, name="Runaway")
    bad.data.energy = float("inf")
    record, message = render_lightcuts(expect_error=True)
    out, err = capfd.readouterr()
    assert message is None and record["error"] is None, message
    assert "Traceback" not in out + err
    assert any("'Runaway'" in m and "infinite" in m for m in _warnings(record)), _warnings(record)
    assert record["scene"].n_lights == 1


def test_vpl_tracing_stopped_is_not_reported_as_no_vpls(empty_scene, monkeypatch):
    """Esc / SIGTERM while the VPLs are traced: the render is cancelled with
    no VPLs. Before: the engine also warned 'no light particle hit a lit
    diffuse surface, so there are no VPLs' (seen with lightcuts-render and a
    4,194,304 VPL budget stopped by SIGTERM), which is false."""
    from lightcuts_addon import engine
    basic_scene(empty_scene)
    empty_scene.lightcuts.use_indirect = True
    empty_scene.lightcuts.use_visibility_grid = False
    calls = []

    def test_break(self):
        calls.append(1)
        return len(calls) > 1  # (after the export's check: the first check in the VPL tracing)

    monkeypatch.setattr(engine.LightcutsRenderEngine, "cancel_requested", test_break)
    record = render_lightcuts(empty_scene)
    assert record["cancelled"] and record["result"].stats.vpls == 0
    assert not any("no VPLs" in m for m in _warnings(record)), _warnings(record)


def test_cli_blend_argument_a_folder_is_named_as_one(tmp_path):
    """lightcuts-render FOLDER -o OUT: exit 2 and a message saying it is a
    folder (before: 'FOLDER: no such file', with the folder there), nothing
    written."""
    import subprocess
    from test_cli import cli_command
    out = tmp_path / "out"
    proc = subprocess.run(cli_command() + [str(tmp_path), "-o", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "is a folder, expected a .blend file" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists() or os.listdir(out) == []


def _image_textured_floor(scene, tmp_path, damage):
    """basic_scene with the floor's Diffuse colour from an Image Texture of
    a 4x4 grey PNG (UV-mapped), then the file damaged (``damage``:
    "missing" removes it, "corrupt" replaces it with its first 40 bytes)
    and the image reloaded; the point light a point (radius 0), so one
    Cycles sample per pixel is its converged direct light."""
    floor, box = basic_scene(scene)
    path = str(tmp_path / f"{damage}.png")
    src = bpy.data.images.new("src", 4, 4)
    src.pixels.foreach_set(np.full(64, 0.5, np.float32))
    src.filepath_raw, src.file_format = path, 'PNG'
    src.save()
    bpy.data.images.remove(src)
    image = bpy.data.images.load(path, check_existing=False)
    image.name = f"{damage}.png"
    if damage == "missing":
        os.remove(path)
    else:
        data = open(path, "rb").read()
        with open(path, "wb") as f:
            f.write(data[:40])
    image.reload()
    assert image.size[0] * image.size[1] == 0  # Blender could not read it
    floor.data.uv_layers.new(name="UVMap")
    mat = bpy.data.materials.new("Textured")
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    for n in list(nodes):
        nodes.remove(n)
    tex = nodes.new('ShaderNodeTexImage')
    tex.name = "Wood"
    tex.image = image
    bsdf = nodes.new('ShaderNodeBsdfDiffuse')
    links.new(tex.outputs["Color"], bsdf.inputs["Color"])
    links.new(bsdf.outputs[0], nodes.new('ShaderNodeOutputMaterial').inputs["Surface"])
    floor.data.materials.append(mat)
    scene.objects["Light"].data.shadow_soft_size = 0.0
    return image


@pytest.mark.parametrize("damage", ["missing", "corrupt"])
def test_missing_or_corrupt_image_renders_as_cycles(empty_scene, tmp_path, damage):
    """An Image Texture whose file is missing or corrupt renders as Cycles
    5.0.1 renders it, magenta (Cycles' image manager puts a 1x1 pink image
    in its place; node_programs.ops_texture_image.TEX_IMAGE_MISSING, the UDIM path's colour),
    with a warning naming the material, the node and the image. Before:
    rendered black (the floor 0 where Cycles has (k, 0, k)). Against a
    Cycles render of the same scene (direct light, pixel-centre filter)."""
    from tools.bench.cycles_reference import cycles_settings, read_rgb
    scene = empty_scene
    _image_textured_floor(scene, tmp_path, damage)
    img, record = render_exr_with_lightcuts(scene, tmp_path / "lightcuts.exr")
    cycles_settings(scene, samples=1)
    scene.cycles.filter_width = 0.01  # the pixel centre, as the Lightcuts engine at spp 1
    scene.render.filepath = str(tmp_path / "cycles.exr")
    bpy.ops.render.render(write_still=True)
    ref = read_rgb(str(tmp_path / "cycles.exr"))
    lit = ref.sum(-1) > 0.05 * ref.sum(-1).max()
    floor = lit & (ref[..., 1] < 1e-4 * ref[..., 0])       # Cycles' magenta pixels (G = 0)
    assert floor.sum() > 200, floor.sum()
    print(f"{damage}: Cycles floor mean {ref[floor].mean(0)}, Lightcuts {img[floor].mean(0)}")
    np.testing.assert_allclose(img[floor], ref[floor], rtol=1e-3, atol=1e-4)
    warnings = _warnings(record)
    assert any("'Textured'" in m and "Wood" in m and f"'{damage}.png'" in m and "magenta" in m
               for m in warnings), warnings


WRITE_STILL = """
import sys
import bpy
sys.path.insert(0, {here!r})
from blender_scenes import basic_scene
bpy.ops.wm.read_factory_settings(use_empty=True)
import lightcuts_addon
lightcuts_addon.register()
from lightcuts_addon import write_check
scene = bpy.context.scene
basic_scene(scene)
scene.render.engine = 'LIGHTCUTS'
scene.render.resolution_x, scene.render.resolution_y = 48, 36
scene.render.resolution_percentage = {percentage}
scene.render.image_settings.file_format = 'PNG'
scene.render.filepath = {path!r}
scene.frame_start = scene.frame_end = 1
bpy.ops.render.render(write_still=True, animation={animation})
print("failed writes:", len(write_check.STATE.failed))
"""


def _write_still(path, percentage, fsize=None, animation=False):
    """A bpy-module process rendering basic_scene with write_still (what
    blender -b -E LIGHTCUTS -f 1 runs) to ``path``, its files limited to
    ``fsize`` bytes (RLIMIT_FSIZE: writes past it fail with EFBIG, as on a
    full disk; Python ignores SIGXFSZ)."""
    import resource
    import subprocess
    import sys

    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    script = WRITE_STILL.format(here=os.path.dirname(os.path.abspath(__file__)), percentage=percentage,
                                path=str(path), animation=animation)
    env = dict(os.environ, LIGHTCUTS_CACHE_DIR=os.path.join(os.path.dirname(str(path)), "cache"))
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          preexec_fn=limit, env=env)


@pytest.mark.parametrize("animation", [False, True])
def test_write_still_on_a_full_disk_is_reported(tmp_path, animation):
    """Blender's own writer on a full disk (still, and -a with a ####
    name) says 'Saved', returns normally
    and leaves a truncated PNG where the previous one was (Cycles alike:
    the writer is Blender's). The add-on's render_write handler reads the
    file back and prints an error naming it on stderr (before: nothing
    but 'Saved'); a write that succeeds reports nothing."""
    # (-a: render.filepath 'frame_####' writes frame_0001.png)
    target = tmp_path / ("frame_####" if animation else "frame.png")
    path = tmp_path / ("frame_0001.png" if animation else "frame.png")
    ok = _write_still(target, 100, animation=animation)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "failed writes: 0" in ok.stdout and "Lightcuts:" not in ok.stderr, ok.stderr
    size = path.stat().st_size
    full = _write_still(target, 400, fsize=size + 1024, animation=animation)
    out = full.stdout + full.stderr
    assert "Saved:" in out, out                          # Blender's message, as before
    assert path.stat().st_size == size + 1024            # truncated at the limit (Blender's in-place write)
    assert "failed writes: 1" in full.stdout, out
    assert f"Error: Lightcuts: cannot write {path}" in full.stderr and "lightcuts-render" in full.stderr, out
    assert "Traceback" not in full.stderr, full.stderr


def test_a_failed_write_exits_1_in_blender_background_only(monkeypatch):
    """The atexit hook ends Blender's background process (blender -b) with
    code 1 after a failed write; never a bpy-module program (this one), nor
    without a failure. (Blender's own program is not on this machine: the
    hook is called here with blender_background stood in for.)"""
    from lightcuts_addon import write_check
    codes = []
    monkeypatch.setattr(write_check.os, "_exit", codes.append)
    monkeypatch.setattr(write_check.STATE, "failed", [])
    write_check._exit_failed()
    monkeypatch.setattr(write_check.STATE, "failed", ["Lightcuts: cannot write x.png"])
    write_check._exit_failed()                           # the bpy module: bpy.app.module
    assert codes == [] and not write_check.blender_background()
    monkeypatch.setattr(write_check, "blender_background", lambda: True)
    write_check._exit_failed()
    assert codes == [1]


@pytest.mark.parametrize("file_format, broken_is_reported", [('PNG', True), ('JPEG2000', False)])
def test_write_check_reports_only_what_it_can_read_back(empty_scene, tmp_path, monkeypatch,
                                                       file_format, broken_is_reported):
    """render_write reads the frame back with OpenImageIO: a broken PNG is
    reported; a JPEG 2000 file (Blender writes it, the pinned OpenImageIO has
    no reader) is not verified, so a good one is never called broken (before:
    every .jp2 frame was 'cannot write', and blender -b exited 1)."""
    from lightcuts_addon import write_check
    r = empty_scene.render
    r.image_settings.file_format = file_format
    r.filepath = str(tmp_path / "frame")
    path = tmp_path / ("frame" + r.file_extension)
    path.write_bytes(b"not an image at all" * 10)
    monkeypatch.setattr(write_check.STATE, "failed", [])
    monkeypatch.setattr(write_check.STATE, "started_ns", 0)
    write_check.render_write(empty_scene)
    assert bool(write_check.STATE.failed) == broken_is_reported, write_check.STATE.failed
    assert all(str(path) in m for m in write_check.STATE.failed)
