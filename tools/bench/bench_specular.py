"""Specular paths: what they cost and what they change (issue 13, item 4).

    .venv/bin/python tools/bench/bench_specular.py scaling [--width 160 --height 120]
    .venv/bin/python tools/bench/bench_specular.py conference [--scale 25] [--samples 1024]
        [--ref PATH] [--out PATH] [--mirror-roughness R]

scaling (core only): the benchmark room of 1,000 point lights
(lightcuts_core.testscenes.room_with_point_lights) with a mirror on the far
wall whose size covers 0% to ~60% of the image; for each, the shading
points reached through it, the continuation rays, the wavefront's time
(phase camera_rays) and the whole render's time. Specular paths should cost
in proportion to the pixels that need them: the extra time per secondary
point stays about constant and a scene without mirrors pays nothing.

conference (bpy): blend_scenes/conference.blend at --scale percent, rendered
by Cycles (direct light plus specular bounces, no diffuse bounces,
pixel-centre sampling: tests/addon/specular_scenes.cycles_settings_specular)
with --samples (cached in --ref), and by the Lightcuts engine at its
defaults; prints the mean relative luminance error (pixels above 1% of the
mean), the bias and the 95th percentile. Run it once with the code before
the specular paths on PYTHONPATH (e.g. an export of the commit before) and
once after, with the same --ref, to compare. --mirror-roughness sets
lightcuts_core.surface.MIRROR_ROUGHNESS in this process (worker processes
off, so that it holds).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def _errors(img, ref):
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    m = yr > 0.01 * yr.mean()
    rel = np.abs(y[m] - yr[m]) / yr[m]
    return dict(mean_rel_err=float(rel.mean()), bias=float((y[m] - yr[m]).sum() / yr[m].sum()),
                p95=float(np.percentile(rel, 95)), pixels=int(m.sum()))


def scaling(args):
    from lightcuts_core import testscenes
    from lightcuts_core.render import Renderer, RenderSettings
    print(f"{'mirror':>8} {'2nd pts':>8} {'2nd/px':>7} {'spec rays':>9} {'t_paths':>8} {'t_total':>8} "
          f"{'extra s':>8} {'us/2nd pt':>9}")
    base_total = None
    for half in (0.0, 0.4, 0.8, 1.2, 1.6, 2.0):
        scene = testscenes.room_with_point_lights(1000, args.width, args.height)
        if half > 0:
            # a mirror on the far wall (x = 8, facing the camera)
            c = np.array([7.98, 3.0, 1.5])
            u, v = np.array([0, half * 1.4, 0]), np.array([0, 0, min(half, 1.45)])
            p = [c - u - v, c + u - v, c + u + v, c - u + v]
            quad = np.array([[p[0], p[2], p[1]], [p[0], p[3], p[2]]], np.float32)
            fn = np.cross(quad[:, 1] - quad[:, 0], quad[:, 2] - quad[:, 0])
            fn /= np.linalg.norm(fn, axis=1, keepdims=True)
            m = scene.mat_diffuse.shape[0]
            scene.tri_vertices = np.concatenate([scene.tri_vertices, quad])
            scene.tri_normals = np.concatenate([scene.tri_normals, np.repeat(fn[:, None], 3, 1)])
            scene.tri_material = np.concatenate([scene.tri_material, np.full(2, m, np.int32)])
            scene.mat_diffuse = np.concatenate([scene.mat_diffuse, np.zeros((1, 3), np.float32)])
            scene.mat_specular = np.concatenate([scene.mat_specular, np.full((1, 3), 0.9, np.float32)])
            scene.mat_exponent = np.concatenate([scene.mat_exponent, np.float32([1e4])])
            scene.mat_names = tuple(scene.mat_names) + ("mirror",)
            for name in ("mat_alpha", "mat_emission", "mat_transmission", "mat_ior",
                         "mat_transmission_reflection"):
                setattr(scene, name, None)      # (their defaults: one row per material)
            if scene.mat_pass_index is not None:
                scene.mat_pass_index = np.concatenate([scene.mat_pass_index, np.zeros(1, np.int32)])
            if scene.mat_program:
                scene.mat_program = tuple(scene.mat_program) + ("",)
            scene.validate()
        renderer = Renderer(scene, threads=args.threads)
        settings = RenderSettings(threads=args.threads, visibility_grid=False)
        renderer.render(settings)  # (warm-up: worker start, imports)
        best = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = renderer.render(settings)
            dt = time.perf_counter() - t0
            if best is None or dt < best[0]:
                best = (dt, res)
        renderer.close()
        dt, res = best
        s = res.stats
        n2 = s.secondary_points
        if base_total is None:
            base_total = dt
        extra = dt - base_total
        per = 1e6 * extra / n2 if n2 else float("nan")
        print(f"{half:8.1f} {n2:8d} {n2 / s.pixels:7.3f} {s.specular_rays:9d} "
              f"{s.times.camera_rays:8.3f} {dt:8.3f} {extra:8.3f} {per:9.1f}", flush=True)


def conference(args):
    # not tools/bench itself (python puts a script's folder first): its
    # cycles.py would shadow Blender's Cycles add-on (no scene.cycles)
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
    sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]
    import bpy
    import specular_scenes
    from tools.bench.cycles_reference import read_rgb, write_rgb
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    blend = os.path.join(ROOT, "blend_scenes", "conference.blend")

    def load():
        bpy.ops.wm.open_mainfile(filepath=blend)
        scene = bpy.context.scene
        scene.render.resolution_percentage = args.scale
        specular_scenes.set_bounces(scene)
        return scene

    ref_path = args.ref
    if not os.path.exists(ref_path):
        scene = load()
        specular_scenes.cycles_settings_specular(scene, args.samples // 2, 1)
        images = []
        t0 = time.perf_counter()
        for seed in (1, 2):
            scene.cycles.seed = seed
            scene.render.filepath = ref_path + f".seed{seed}.exr"
            bpy.ops.render.render(write_still=True)
            images.append(read_rgb(scene.render.filepath))
        write_rgb(ref_path, 0.5 * (images[0] + images[1]), {"lightcuts:samples": args.samples})
        y = (images[0] - images[1]) @ LUMINANCE
        yr = 0.5 * (images[0] + images[1]) @ LUMINANCE
        m = yr > 0.01 * yr.mean()
        print(f"Cycles {args.samples} spp: {time.perf_counter() - t0:.1f} s, per-pixel noise (rms) "
              f"{100 * np.sqrt(np.mean((np.abs(y[m]) / 2 / yr[m]) ** 2)):.2f}% -> {ref_path}", flush=True)
    ref = read_rgb(ref_path)
    scene = load()
    scene.render.engine = "LIGHTCUTS"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = args.out
    if args.mirror_roughness is not None:
        from lightcuts_core import surface
        surface.MIRROR_ROUGHNESS = args.mirror_roughness
        scene.lightcuts.use_processes = False
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    bpy.ops.render.render(write_still=True)
    dt = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    import importlib
    engine = importlib.import_module(lightcuts_addon.__name__ + ".engine")
    record = engine.LAST_RENDER
    if record.get("error"):
        raise SystemExit(f"Lightcuts render failed: {record['error']}")
    img = read_rgb(args.out)
    e = _errors(img, ref)
    stats = record.get("stats")
    print(f"Lightcuts ({os.path.dirname(engine.__file__)}): {dt:.1f} s (this process's CPU {cpu:.1f} s), "
          f"mean |rel err| "
          f"{100 * e['mean_rel_err']:.2f}%, bias {100 * e['bias']:+.2f}%, p95 {100 * e['p95']:.1f}%, "
          f"{e['pixels']} px, secondary points {getattr(stats, 'secondary_points', 'n/a')}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("scaling")
    a.add_argument("--width", type=int, default=160)
    a.add_argument("--height", type=int, default=120)
    a.add_argument("--threads", type=int, default=2)
    a.add_argument("--repeat", type=int, default=2)
    b = sub.add_parser("conference")
    b.add_argument("--scale", type=int, default=25)
    b.add_argument("--samples", type=int, default=1024)
    b.add_argument("--ref", default="/tmp/lightcuts_bench_conference_ref.exr")
    b.add_argument("--out", default="/tmp/lightcuts_bench_conference.exr")
    b.add_argument("--mirror-roughness", type=float, default=None,
                   help="lightcuts_core.surface.MIRROR_ROUGHNESS for this render (worker processes off)")
    args = ap.parse_args(argv)
    {"scaling": scaling, "conference": conference}[args.what](args)


if __name__ == "__main__":
    main()
