"""Direct-light benchmark against the peer: Lightcuts and Cycles on one many-light room.

    .venv/bin/python -m tools.bench.cycles [--lights 4000] [--width 320 --height 240]
        [--samples 16,64,256] [--threads 2] [--visibility-grid] [--save DIR]

Builds a room in Blender (8 x 6 x 3 m, a table, two cabinets and a
partition; Diffuse BSDF materials, so both renderers model the same
surfaces; a black world) lit by --lights point lights (radius 0, seeded
positions under the ceiling, powers and colours), and renders it, direct
light only, with the same pixel-centre sampling, in one run:

1. Lightcuts through the engine (bpy.ops.render.render, the default
   settings; the visibility grid off unless --visibility-grid, which then
   uses the user's cache): time of the whole render (export included) and
   CPU seconds (Blender's process and the worker processes);
2. the exact reference: every light and every shadow ray, in the core, of
   the scene the engine exported (lightcuts_core.render, reference=True);
3. Cycles (CPU, light tree, direct light only, Gaussian 0.01 px filter, no
   denoising or adaptive sampling; addon/cycles_reference.py) over a sweep
   of sample counts, each timed.

Errors against the exact reference, on luminance (Rec. 709): relative RMSE
= sqrt(mean (Y - Y_ref)^2) / mean(Y_ref) over all pixels, and the mean
relative error over the pixels brighter than 1% of the mean (the tests'
measure). Cycles' error is noise, ~ 1/sqrt(spp): from the sweep point of
nearest error, the samples and time Cycles needs for the Lightcuts image's
error ("Cycles at equal error", bench_gi.cycles_at_equal_error). The ratio
of Cycles' mean luminance (at the sweep's largest count) to the exact
image's checks that both see the same lights.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import time

import bpy
import numpy as np

from lightcuts_core.shading import LUMINANCE64

from tools.bench.gi import cycles_at_equal_error, mean_rel_err, rel_rmse, timed_engine_render
from tools.bench.cycles_reference import cycles_settings, diffuse_material, read_rgb, write_rgb

ROOM = (8.0, 6.0, 3.0)


def _box(scene, name, lo, hi, material, inward=False, bottom=True):
    """An axis-aligned box lo..hi as a mesh object (faces facing in for the room)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
         (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    f = [(4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    if bottom:
        f.append((3, 2, 1, 0))
    if inward:
        f = [tuple(reversed(face)) for face in f]
    me = bpy.data.meshes.new(name)
    me.from_pydata(v, [], f)
    me.validate()
    me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    scene.collection.objects.link(ob)
    return ob


def build_room(n_lights: int, width: int, height: int, seed: int = 1):
    """A fresh bpy state holding the benchmark room with n_lights point lights."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    world = bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Strength"].default_value = 0.0
    sx, sy, sz = ROOM
    _box(scene, "Room", (0, 0, 0), (sx, sy, sz), diffuse_material("Walls", (0.75, 0.72, 0.68)), inward=True)
    _box(scene, "Table", (2.5, 2.0, 0.0), (4.5, 3.2, 0.75), diffuse_material("Table", (0.55, 0.35, 0.2)), bottom=False)
    _box(scene, "CabinetA", (0.3, 4.8, 0.0), (1.5, 5.7, 1.6), diffuse_material("CabinetA", (0.2, 0.3, 0.7)), bottom=False)
    _box(scene, "CabinetB", (6.3, 0.4, 0.0), (7.6, 1.2, 1.2), diffuse_material("CabinetB", (0.7, 0.2, 0.15)), bottom=False)
    _box(scene, "Partition", (5.2, 2.5, 0.0), (5.35, 5.9, 2.2), diffuse_material("Partition", (0.6, 0.6, 0.6)), bottom=False)
    cam = bpy.data.cameras.new("Camera")
    cam.lens_unit = "FOV"
    cam.angle = math.radians(70.0)
    cam.clip_start, cam.clip_end = 0.05, 100.0
    cam_ob = bpy.data.objects.new("Camera", cam)
    cam_ob.location = (0.6, 0.5, 1.7)
    scene.collection.objects.link(cam_ob)
    from mathutils import Vector
    cam_ob.rotation_euler = (Vector((5.5, 4.0, 0.9)) - cam_ob.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam_ob
    rng = np.random.default_rng(seed)
    position = np.column_stack([rng.uniform(0.3, sx - 0.3, n_lights), rng.uniform(0.3, sy - 0.3, n_lights),
                                rng.uniform(2.3, sz - 0.15, n_lights)])
    # 2,000 W in all (about a brightly lit room), each light within x4 of the mean
    power = 2000.0 / n_lights * np.exp(rng.uniform(-0.7, 0.7, n_lights))
    colour = 1.0 - 0.3 * rng.random((n_lights, 3))
    for i in range(n_lights):  # (building the scene: one Blender object per light)
        light = bpy.data.lights.new(f"L{i}", "POINT")
        light.energy = float(power[i])
        light.color = tuple(float(c) for c in colour[i])
        light.shadow_soft_size = 0.0
        ob = bpy.data.objects.new(f"L{i}", light)
        ob.location = tuple(float(c) for c in position[i])
        if hasattr(ob, "visible_camera"):
            ob.visible_camera = False
        scene.collection.objects.link(ob)
    bpy.context.view_layer.update()
    return scene


def render_lightcuts(scene, tmp, visibility_grid):
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.use_visibility_grid = bool(visibility_grid)
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = os.path.join(tmp, "lightcuts.exr")
    img, stats, record = timed_engine_render(scene)
    return img, stats, record["scene"]


def render_exact(lc_scene):
    """The exact image (H,W,3) of the exported scene and its seconds."""
    from lightcuts_core.render import Renderer, RenderSettings
    renderer = Renderer(lc_scene)
    try:
        t0 = time.perf_counter()
        result = renderer.render(RenderSettings(reference=True))
        return np.asarray(result.radiance, np.float64), time.perf_counter() - t0
    finally:
        renderer.close()


def render_cycles(scene, samples, threads, tmp):
    cycles_settings(scene, samples, seed=3, threads=threads)
    scene.render.filepath = os.path.join(tmp, f"cycles_{samples}.exr")
    t0, c0 = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    return read_rgb(scene.render.filepath), time.perf_counter() - t0, time.process_time() - c0


def run(n_lights, width, height, sweep, threads, visibility_grid=False, save=None, out=print):
    from lightcuts_addon import register
    register()
    scene = build_room(n_lights, width, height)
    out(f"bench_cycles: the room at {width} x {height}, {n_lights:,} point lights, direct light, "
        f"Lightcuts defaults (visibility grid {'on' if visibility_grid else 'off'}), Cycles {threads} threads")
    with tempfile.TemporaryDirectory() as scratch:
        tmp = save or scratch
        if save:
            os.makedirs(save, exist_ok=True)
        lc_img, lc, lc_scene = render_lightcuts(scene, tmp, visibility_grid)
        out(f"  lightcuts: cut {lc['cut_mean']:.1f}, {lc['time_wall']:.1f} s ({lc['time_cpu']:.1f} CPU s, "
            f"{lc.get('workers', '?')})")
        exact, t_exact = render_exact(lc_scene)
        if save:
            write_rgb(os.path.join(save, "exact.exr"), exact)
        out(f"  exact reference: {t_exact:.1f} s")
        rows = []
        for n in sweep:
            img, seconds, cpu = render_cycles(scene, n, threads, tmp)
            rows.append((n, seconds, rel_rmse(img, exact), None, mean_rel_err(img, exact), cpu, img))
            out(f"  cycles {n} spp: {seconds:.1f} s ({cpu:.1f} CPU s), relative RMSE {100 * rows[-1][2]:.2f}%")
    e_lc, m_lc = rel_rmse(lc_img, exact), mean_rel_err(lc_img, exact)
    out("")
    out("| render | cut | time | CPU time | relative RMSE | mean rel. error |")
    out("|---|---:|---:|---:|---:|---:|")
    out(f"| Lightcuts | {lc['cut_mean']:.1f} | {lc['time_wall']:.1f} s | {lc['time_cpu']:.1f} s | "
        f"{100 * e_lc:.2f}% | {100 * m_lc:.2f}% |")
    out(f"| exact reference | {n_lights:,} | {t_exact:.1f} s | | 0 | 0 |")
    for n, seconds, e, _, m, cpu, _img in rows:
        out(f"| Cycles {n} spp | | {seconds:.1f} s | {cpu:.1f} s | {100 * e:.2f}% | {100 * m:.2f}% |")
    out("")
    result = {"lightcuts": lc, "rmse": e_lc, "mean_rel": m_lc, "exact_seconds": t_exact, "cycles": rows,
              "equal_error": {}}
    if rows:
        top = rows[-1]
        ratio = float((top[6] @ LUMINANCE64).mean() / (exact @ LUMINANCE64).mean())
        result["cycles_over_exact"] = ratio
        out(f"Cycles {top[0]} spp / exact mean luminance: {ratio:.4f}")
        for label, lc_err, col in (("relative RMSE", e_lc, 2), ("mean relative error", m_lc, 4)):
            eq = cycles_at_equal_error(rows, lc_err, col)
            if eq is None:
                continue
            n, n_eq, t_eq, cpu_eq = eq
            result["equal_error"][label] = eq
            out(f"Cycles at equal error ({label} {100 * lc_err:.2f}%): {n_eq:.0f} spp (from {n} spp), about "
                f"{t_eq:.1f} s / {cpu_eq:.1f} CPU s against Lightcuts' {lc['time_wall']:.1f} s / "
                f"{lc['time_cpu']:.1f} CPU s: Cycles takes x{t_eq / lc['time_wall']:.1f} "
                f"(CPU x{cpu_eq / lc['time_cpu']:.1f}).")
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lights", type=int, default=4000)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--samples", default="16,64,256", help="Cycles sample counts of the sweep")
    parser.add_argument("--threads", type=int, default=2, help="Cycles render threads")
    parser.add_argument("--visibility-grid", action="store_true",
                        help="Lightcuts with the visibility grid (default off: no cached preprocess)")
    parser.add_argument("--save", default=None, help="directory to keep every image in (EXR)")
    args = parser.parse_args(argv)
    sweep = [int(s) for s in args.samples.split(",") if s.strip()]
    run(args.lights, args.width, args.height, sweep, args.threads, args.visibility_grid, args.save)


if __name__ == "__main__":
    main()
