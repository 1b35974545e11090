"""Small scenes built with bpy for the add-on tests, and an independent
(slow, RNA-based) reference of what Blender itself reports for them."""

import math
import os

import bpy
import numpy as np
from mathutils import Matrix, Vector


def link(obj, scene=None):
    (scene or bpy.context.scene).collection.objects.link(obj)
    return obj


def add_camera(scene, location=(0.0, -8.0, 3.0), rotation=(math.radians(75), 0.0, 0.0), **data):
    cam = bpy.data.cameras.new("Camera")
    for key, value in data.items():
        setattr(cam, key, value)
    ob = link(bpy.data.objects.new("Camera", cam), scene)
    ob.location = location
    ob.rotation_euler = rotation
    scene.camera = ob
    return ob


def add_point_light(scene, location=(1.0, -2.0, 4.0), energy=1000.0, name="Light"):
    light = bpy.data.lights.new(name, 'POINT')
    light.energy = energy
    light.shadow_soft_size = 0.0
    ob = link(bpy.data.objects.new(name, light), scene)
    ob.location = location
    return ob


def grid_mesh(name, nx=4, ny=3, size=1.0, z=0.0, quads=True):
    """A planar grid of nx*ny quads (or 2 triangles per cell)."""
    xs = np.linspace(-size, size, nx + 1)
    ys = np.linspace(-size, size, ny + 1)
    gx, gy = np.meshgrid(xs, ys)
    verts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], 1)
    faces = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            quad = (a, a + 1, a + nx + 2, a + nx + 1)
            if quads:
                faces.append(quad)
            else:
                faces += [quad[:3], (quad[0], quad[2], quad[3])]
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts.tolist(), [], faces)
    me.update()
    return me


def box_mesh(name, size=0.5):
    bpy_mesh = bpy.data.meshes.new(name)
    s = size
    v = [(-s, -s, -s), (s, -s, -s), (s, s, -s), (-s, s, -s),
         (-s, -s, s), (s, -s, s), (s, s, s), (-s, s, s)]
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    bpy_mesh.from_pydata(v, [], f)
    bpy_mesh.update()
    return bpy_mesh


def diffuse_material(name, color=(0.8, 0.8, 0.8)):
    mat = bpy.data.materials.new(name)  # has a node tree in Blender 5.0
    nodes = mat.node_tree.nodes
    for n in list(nodes):
        nodes.remove(n)
    out = nodes.new('ShaderNodeOutputMaterial')
    bsdf = nodes.new('ShaderNodeBsdfDiffuse')
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    mat.node_tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat


def basic_scene(scene):
    """A floor, a box, a camera and a point light."""
    floor = link(bpy.data.objects.new("Floor", grid_mesh("Floor", 2, 2, size=5.0)), scene)
    box = link(bpy.data.objects.new("Box", box_mesh("Box")), scene)
    box.location = (0, 0, 0.5)
    add_camera(scene)
    add_point_light(scene)
    return floor, box


def blender_reference(depsgraph, skip=lambda ob: False):
    """Triangles and world bounds as Blender reports them, through the RNA
    ``loop_triangles`` of each evaluated instance (slow, independent of the
    add-on's fast paths). Returns (n_triangles, lo (3,), hi (3,), corners
    of the transformed bound boxes (N,3))."""
    count = 0
    points = []
    boxes = []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in {'MESH', 'CURVE', 'FONT', 'SURFACE', 'META'} or not inst.show_self:
            continue
        if skip(ob):
            continue
        mw = Matrix(inst.matrix_world)
        me = ob.to_mesh()
        try:
            tris = me.loop_triangles
            if len(tris) == 0:
                continue
            count += len(tris)
            co = np.array([tuple(mw @ v.co) for v in me.vertices])
            used = np.unique(np.array([t.vertices[:] for t in tris]).ravel())
            points.append(co[used])
        finally:
            ob.to_mesh_clear()
        boxes.append(np.array([tuple(mw @ Vector(c)) for c in ob.bound_box]))
    if not points:
        return 0, np.zeros(3), np.zeros(3), np.zeros((0, 3))
    allp = np.concatenate(points)
    return count, allp.min(0), allp.max(0), np.concatenate(boxes)


def render_lightcuts(scene=None, expect_error=False):
    """bpy.ops.render.render() with the engine; returns the engine module's
    LAST_RENDER record. With expect_error, returns (record, message)."""
    from lightcuts_addon import engine
    try:
        bpy.ops.render.render()
    except RuntimeError as exc:
        if not expect_error:
            raise
        return engine.LAST_RENDER, str(exc)
    if expect_error:
        return engine.LAST_RENDER, None
    return engine.LAST_RENDER


DATA = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data"))


def cycles_reference(filename, script):
    """(H, W, 3) float64 RGB of the Cycles reference tests/data/<filename>,
    made by tests/data/<script>; the test fails (naming the script) when
    the file is missing."""
    import pytest
    path = os.path.join(DATA, filename)
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/{script}")
    return read_rgb(path)


def read_rgb(path):
    """(H, W, 3) float64 RGB of the image at path (OpenImageIO);
    FileNotFoundError where it cannot be read."""
    import OpenImageIO as oiio
    px = oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)
    if px is None:
        raise FileNotFoundError(path)
    return np.asarray(px, np.float64)[..., :3]


def render_with_lightcuts(scene, spp=1):
    """The scene through the Lightcuts engine at spp samples per pixel (the
    matched tests' pixel centres at 1); its LAST_RENDER record, asserted
    to be without error."""
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.spp = spp
    # the references' Light Paths (tools/bench/cycles_reference.cycles_settings:
    # direct light, no glossy bounce): the engine reads scene.cycles
    scene.cycles.glossy_bounces = 0
    record = render_lightcuts(scene)
    assert record["error"] is None, record["reports"]
    return record


def render_exr_with_lightcuts(scene, path, error=0.002):
    """The scene through the Lightcuts engine as the matched texture tests
    render it (spp 1 at pixel centres, a light budget of 4,096, the given
    error, no glossy bounce as in the references' Light Paths: the engine
    reads scene.cycles), written as a 32-bit EXR with the Standard view to
    path: ((H, W, 3) float64 RGB read back, its LAST_RENDER record),
    asserted without error and rendered by the Lightcuts engine (a bake in
    render_pre once made Blender render it with Cycles)."""
    from lightcuts_addon import engine
    from tools.bench.cycles_reference import read_rgb
    scene.render.engine = "LIGHTCUTS"
    scene.cycles.glossy_bounces = 0
    props = scene.lightcuts
    props.spp = 1
    props.light_budget = 4096
    props.error = error
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = str(path)
    engine.LAST_RENDER = {}
    bpy.ops.render.render(write_still=True)
    record = engine.LAST_RENDER
    assert record.get("error") is None, record.get("error")
    assert record.get("stats") is not None and record["stats"].lights > 0, f"the Lightcuts engine did not render {path}"
    return read_rgb(str(path)), record


def block_errors(img, ref, size=4):
    """Relative error (B,) of each size x size block's summed luminance
    (Rec. 709) of img against ref, (H, W, 3) each, over the blocks whose
    reference is above 1% of the blocks' mean: issue 13's "no blotches"."""
    lum = np.array([0.2126, 0.7152, 0.0722])
    y, yr = img @ lum, ref @ lum
    h, w = (y.shape[0] // size) * size, (y.shape[1] // size) * size
    by = y[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    br = yr[:h, :w].reshape(h // size, size, w // size, size).sum((1, 3))
    keep = br > 0.01 * br.mean()
    return np.abs(by - br)[keep] / br[keep]
