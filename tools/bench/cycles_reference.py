"""Cycles settings for comparisons against Lightcuts, a Lambert material
both model alike, and RGB EXR files.

The settings of a fair comparison with Cycles: CPU, a fixed seed, no denoising, adaptive sampling, clamping or
persistent data, and the Gaussian 0.01 px pixel filter, so each Cycles
sample lands at the pixel centre like the Lightcuts engine's one sample per
pixel. Shared by the benchmarks (gi.py, cycles.py) and the test
references (tests/addon/matched_scenes.py, tests/data/make_cycles_refs.py).
Also a benchmark's cached two-seed reference (two_seed_reference), the
content hash that keys a cached reference by its file (file_content_hash),
and the mask of the pixels that see an object (object_mask).
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np


def cycles_settings(scene, samples: int, seed: int = 1, threads: int = 2, diffuse_bounces: int = 0,
                    transparent_bounces: int = 0):
    """Cycles on ``scene`` with ``diffuse_bounces`` diffuse bounces after the
    camera hit (0: direct light only; max_bounces the same; glossy,
    transmission and volume bounces 0; ``transparent_bounces`` transparent
    ones, default 0), Standard view transform, 32-bit EXR output. With
    bounces: caustics on and no glossy filter (they act on glossy paths only,
    and there are none with 0 glossy bounces).

    Transparent bounces also count the lights a bounce ray passes: Cycles
    5.0 (kernel/integrator/shade_light.h) counts every light a path's ray
    hits as a transparent bounce and ends the path past the limit, so at 0
    each light's shape absorbs the diffuse bounces that reach it (a room lit
    by area lights under its ceiling loses the light they would pass through
    to the fixtures behind them, about 16% of the second bounce on the
    conference room); Blender's default 8 lets them through, as the
    Lightcuts engine's particles and VPLs always pass."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = int(samples)
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = int(seed)
    c.use_animated_seed = False
    c.max_bounces = int(diffuse_bounces)
    c.diffuse_bounces = int(diffuse_bounces)
    c.glossy_bounces = 0
    c.transmission_bounces = 0
    c.volume_bounces = 0
    c.transparent_max_bounces = int(transparent_bounces)
    c.pixel_filter_type = "GAUSSIAN"
    c.filter_width = 0.01
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    if diffuse_bounces:
        c.blur_glossy = 0.0
        c.caustics_reflective = True
        c.caustics_refractive = True
    scene.render.use_persistent_data = False
    scene.render.threads_mode = "FIXED"
    scene.render.threads = int(threads)
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    return scene


def centre_subpixels(img: np.ndarray, factor: int) -> np.ndarray:
    """(H,W,C) of an (H*factor, W*factor, C) render at ``factor`` times the
    resolution (factor odd): each pixel's centre sub-pixel, whose centre
    (factor x + (factor - 1) / 2 + 1/2) / factor = x + 1/2 is the pixel's.

    Cycles' narrowest pixel filter (Gaussian, width 0.01 px, the setting's
    minimum) still spreads a pixel's samples over +-0.015 px (its filter
    table spans 3 x the width: tools/bench/gi_pixel_footprint.py measures
    it), so a pixel whose centre lies within 0.015 px of a silhouette gets
    a blend of both sides where the Lightcuts engine's one ray at x + 1/2
    sees one. The centre sub-pixel of a render at factor k spreads its
    samples over 0.015 / k px of the frame: k-fold fewer such pixels."""
    if factor < 1 or factor % 2 == 0:
        raise ValueError(f"the supersampling factor must be odd, got {factor}")
    h, w = img.shape[0] // factor, img.shape[1] // factor
    c = factor // 2
    return np.ascontiguousarray(img.reshape(h, factor, w, factor, -1)[:, c, :, c])


def empty_material(name):
    """A new material whose node tree holds only its Material Output:
    (material, node tree, output node)."""
    import bpy
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nt.nodes.remove(node)
    return mat, nt, next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")


def diffuse_material(name, colour):
    """A new material of one Diffuse BSDF, roughness 0 (Lambert), colour
    (r, g, b): both renderers model it alike (rho_d = colour)."""
    mat, nt, out = empty_material(name)
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (*colour, 1.0)
    diffuse.inputs["Roughness"].default_value = 0.0
    nt.links.new(diffuse.outputs[0], out.inputs["Surface"])
    mat.diffuse_color = (*colour, 1.0)
    return mat


def read_rgb(path) -> np.ndarray:
    """(H,W,3) float64 RGB of an image file (OpenImageIO)."""
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT)
    if px is None:
        raise RuntimeError(f"{path}: {buf.geterror()}")
    return np.asarray(px, np.float64)[..., :3]


def read_layers(path) -> dict:
    """{pass name: {channel: (H,W) float64}} of a Blender multilayer EXR
    ("ViewLayer.Combined.R" -> ["Combined"]["R"]; lightcuts_core.output.read_exr)."""
    from lightcuts_core.output import read_exr
    layers: dict = {}
    for name, plane in read_exr(path).items():
        layer, _, chan = name.rpartition(".")
        layers.setdefault(layer.split(".", 1)[-1], {})[chan] = plane.astype(np.float64)
    return layers


def write_rgb(path, rgb, attributes=None) -> None:
    """Write (H,W,C) float pixels (RGB, or RGBA and more) as a float32
    zip-compressed EXR with ``attributes`` in its header, through a
    temporary file renamed into place."""
    import OpenImageIO as oiio
    h, w, c = rgb.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    spec.attribute("compression", "zip")
    for key, value in (attributes or {}).items():
        spec.attribute(key, value)
    tmp = f"{path}.tmp.exr"
    out = oiio.ImageOutput.create(tmp)
    if out is None or not out.open(tmp, spec):
        raise RuntimeError(f"{path}: {oiio.geterror()}")
    out.write_image(np.ascontiguousarray(rgb, np.float32))
    out.close()
    os.replace(tmp, str(path))


def file_content_hash(path, chunk: int = 1 << 20) -> str:
    """The sha256 hex digest of the file's bytes: a cached reference's key
    names what was rendered, not where it lies or when it was written (a
    checkout rewrites the time; an edit within a second, or one that keeps
    the size, keeps them both)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk), b""):
            digest.update(block)
    return digest.hexdigest()


def write_json(path, data) -> None:
    """Write ``data`` as JSON through a temporary file renamed into place."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh)
    os.replace(tmp, str(path))


def two_seed_reference(build_scene, settings, samples: int, path) -> np.ndarray:
    """(H,W,3) float64 Cycles reference of ``build_scene()`` at ``samples``
    samples per pixel: the mean of two renders of ``samples // 2`` samples,
    seeds 1 and 2 (each written as ``{path}.seed{seed}.exr``), cached in
    ``path`` (EXR, ``lightcuts:samples`` = samples in its header) and read
    back from it when it exists.

    build_scene() -> a new bpy scene (built once per seed);
    settings(scene, samples, seed) sets its Cycles up (e.g.
    matched_scenes.cycles_settings, specular_scenes.cycles_settings_specular).
    """
    import bpy
    if os.path.exists(path):
        return read_rgb(path)
    images = []
    for seed in (1, 2):
        scene = build_scene()
        settings(scene, samples // 2, seed)
        scene.render.filepath = f"{path}.seed{seed}.exr"
        bpy.ops.render.render(write_still=True)
        images.append(read_rgb(scene.render.filepath))
    ref = 0.5 * (images[0] + images[1])   # ref = (I_seed1 + I_seed2) / 2
    write_rgb(path, ref, {"lightcuts:samples": samples})
    return ref


def object_mask(scene, object_name: str) -> np.ndarray:
    """(H,W) bool, row 0 the image's top (as read_rgb's): the pixels whose
    camera ray through the pixel centre first hits the object named
    ``object_name`` (Scene.ray_cast on the evaluated depsgraph).

    bpy casts one ray per call (Scene.ray_cast, BVHTree.ray_cast): the loop
    over pixels is the API's, kept here only; a benchmark's mask, not a hot
    path (80 x 60 rays for the specular scenes)."""
    import bpy
    cam = scene.camera
    w, h = scene.render.resolution_x, scene.render.resolution_y
    depsgraph = bpy.context.evaluated_depsgraph_get()
    # view_frame: top-right, bottom-right, bottom-left, top-left (camera space)
    tr, br, bl, tl = [cam.matrix_world @ v for v in cam.data.view_frame(scene=scene)]
    origin = cam.matrix_world.translation
    mask = np.zeros((h, w), bool)
    for j in range(h):
        for i in range(w):
            u, v = (i + 0.5) / w, (j + 0.5) / h   # pixel centre, v down from the top
            top = tl + (tr - tl) * u
            bottom = bl + (br - bl) * u
            p = top + (bottom - top) * v          # p = lerp(lerp(tl, tr, u), lerp(bl, br, u), v)
            hit, _, _, _, ob, _ = scene.ray_cast(depsgraph, origin, (p - origin).normalized())
            mask[j, i] = hit and ob is not None and ob.name == object_name
    return mask
