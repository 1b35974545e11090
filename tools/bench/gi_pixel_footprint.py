"""Where Cycles' camera samples land within a pixel, and what its spread does
to the conference's direct light against the Lightcuts engine's one ray
through the pixel centre.

    .venv/bin/python -m tools.bench.gi_pixel_footprint [--probe-only] [--supersample 3]
        [--ref-samples 512] [--supersample-samples 256] [--seeds 0,1,2,3] [--cache DIR]

1. The probe: an orthographic camera (1 unit per pixel) over a black world
   and an emissive half-plane whose edge crosses pixel column 50 from
   x = -1.5 to +1.5 px (from the pixel's left edge) down 300 rows, 1,024
   spp. Pixel (row j, column 50) is the share of its samples right of the
   edge, so 1 - value is the distribution function of the samples' x in the
   pixel (and the transposed plane for y): its mean and quantiles, for
   Gaussian 0.01 px (the comparisons' setting, cycles_reference), Box 1 px
   and Blackman-Harris 1.5 px (Cycles' default).
2. The conference at 160 x 120 (gi.py --scale 25), direct light only
   (gi.py's reference settings with 0 bounces, caustics off): Lightcuts over
   --seeds against Cycles' converged 1x render and against the centre
   sub-pixels of one at --supersample times the resolution
   (cycles_reference.centre_subpixels); per reference its noise (two
   seeds), the direct bias and systematic RMS relative to the direct
   reference's mean (noise removed: the seeds' variance / n and the
   reference's noise^2), the share of sum e^2 in the worst 1% of the
   pixels, and the pixels off by more than 20%.
3. The trace (--trace N): for the N pixels of the largest direct error
   against the 1x reference, Cycles renders the pixel alone (a border crop)
   and its neighbours at 9 x the resolution (64 spp): its centre sub-pixel is Cycles' sample
   at the pixel centre within 0.0017 px. Printed relative to the 1x
   reference: the 9 x 9 sub-pixels' mean (a box filter), the centre
   sub-pixel, their range, and Lightcuts' value.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import types

import numpy as np

PROBE_ROWS = 300


def probe(filter_type: str, width: float, spp: int, axis: str, tmp: str) -> np.ndarray:
    """(PROBE_ROWS,) the share of each probe row's samples right of (x) or
    below (y, transposed) the edge; row j's edge at -1.5 + (j + 1/2) / 100 px
    from the pixel's left (top) edge."""
    import bpy
    from tools.bench.cycles_reference import cycles_settings, empty_material, read_rgb
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    w, h = (100, PROBE_ROWS) if axis == "x" else (PROBE_ROWS, 100)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = w, h, 100
    cam = bpy.data.objects.new("probe_camera", bpy.data.cameras.new("probe_camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = float(PROBE_ROWS)      # the larger side: 1 unit per pixel

    def edge(y):        # x_e(y) = -1.5 + (150 - y) / 100: the edge, in px from column 50's left side
        return -1.5 + (0.5 * PROBE_ROWS - y) / 100.0
    far = 0.5 * PROBE_ROWS + 10
    if axis == "x":     # white right of the edge
        verts = [(edge(far), far, -10), (60, far, -10), (60, -far, -10), (edge(-far), -far, -10)]
    else:               # the transpose: white below the edge (y down the image)
        verts = [(far, -edge(far), -10), (far, -60, -10), (-far, -60, -10), (-far, -edge(-far), -10)]
    mesh = bpy.data.meshes.new("probe_plane")
    mesh.from_pydata(verts, [], [(0, 1, 2, 3)])
    scene.collection.objects.link(bpy.data.objects.new("probe_plane", mesh))
    mat, nt, out = empty_material("probe_emission")
    nt.links.new(nt.nodes.new("ShaderNodeEmission").outputs[0], out.inputs["Surface"])
    mesh.materials.append(mat)
    scene.world = bpy.data.worlds.new("probe_black")
    scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    cycles_settings(scene, spp, 1, 2)
    scene.cycles.pixel_filter_type = filter_type
    scene.cycles.filter_width = float(width)
    scene.render.filepath = os.path.join(tmp, f"probe_{filter_type}_{width}_{axis}.exr")
    bpy.ops.render.render(write_still=True)
    img = read_rgb(scene.render.filepath)[..., 0]
    return img[:, 50] if axis == "x" else img[50, ::-1]


def trace_pixel(row: int, col: int, tmp: str, factor: int = 9, spp: int = 64) -> np.ndarray:
    """(factor, factor) luminance of conference pixel (row, col) of the 160
    x 120 frame rendered alone at ``factor`` x the resolution (gi.py's
    direct-only reference settings)."""
    import bpy
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench import gi
    from tools.bench.cycles_reference import cycles_settings, read_rgb
    w, h = 160, 120
    scene = gi.open_scene(gi.DEFAULT_BLEND, 25 * factor)
    cycles_settings(scene, spp, 1, 2, diffuse_bounces=0,
                    transparent_bounces=int(scene.cycles.transparent_max_bounces))
    scene.cycles.caustics_reflective = scene.cycles.caustics_refractive = False
    r = scene.render
    r.use_border = r.use_crop_to_border = True
    # the pixel and its 8 neighbours; the border from the frame's bottom-left corner, rows from the top
    # (a quarter sub-pixel up: Blender truncates border x w, and k / w x w may fall just below k)
    ex, ey = 0.25 / (factor * w), 0.25 / (factor * h)
    r.border_min_x, r.border_max_x = (col - 1) / w + ex, (col + 2) / w + ex
    r.border_min_y, r.border_max_y = 1 - (row + 2) / h + ey, 1 - (row - 1) / h + ey
    r.filepath = os.path.join(tmp, f"trace_{row}_{col}.exr")
    bpy.ops.render.render(write_still=True)
    y = read_rgb(r.filepath) @ LUMINANCE64
    if y.shape != (3 * factor, 3 * factor):
        return y                        # (the border rounded to other pixels: the caller skips it)
    return y[factor:2 * factor, factor:2 * factor]


def spread(right: np.ndarray) -> tuple[float, list]:
    """(mean, [1, 25, 50, 75, 99%] quantiles) of the samples' position in
    the pixel (0..1, its centre 0.5) from a probe's shares ``right``."""
    edges = -1.5 + (np.arange(right.size) + 0.5) / 100.0
    cdf = np.maximum.accumulate(1.0 - right)          # F(x_e) = 1 - share right of x_e
    mean = -1.5 + float(right.sum()) / 100.0          # E[u] = -1.5 + integral (1 - F)
    q = [float(edges[min(np.searchsorted(cdf, p), right.size - 1)]) for p in (0.01, 0.25, 0.5, 0.75, 0.99)]
    return mean, q


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--probe-only", action="store_true")
    parser.add_argument("--supersample", type=int, default=3)
    parser.add_argument("--ref-samples", type=int, default=512)
    parser.add_argument("--supersample-samples", type=int, default=256)
    parser.add_argument("--seeds", default="0,1,2,3")
    parser.add_argument("--trace", type=int, default=6, help="pixels to trace at 9x (0: none)")
    parser.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "lightcuts_bench_gi"))
    args = parser.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="gi_pixel_footprint_")
    for filter_type, width in (("GAUSSIAN", 0.01), ("BOX", 1.0), ("BLACKMAN_HARRIS", 1.5)):
        for axis in ("x", "y"):
            mean, q = spread(probe(filter_type, width, 1024, axis, tmp))
            print(f"Cycles {filter_type} {width} px, {axis}: samples' position in the pixel (centre 0.5): mean "
                  f"{mean:.3f}, quantiles 1/25/50/75/99%: {' '.join(f'{v:.3f}' for v in q)} (+-0.005: the probe's "
                  f"steps)", flush=True)
    if args.probe_only:
        return
    from lightcuts_addon import register
    from lightcuts_core.shading import LUMINANCE64
    from tools.bench import gi
    register()
    g = types.SimpleNamespace(blend=gi.DEFAULT_BLEND, scale=25, diffuse=False, ref_samples=args.ref_samples,
                              bounces=0, caustics="off", transparent="file", threads=2, vpl_budget=0,
                              vpl_clamp=None, compensation=None, visibility_grid=False, cache=args.cache)
    refs = []
    for k, samples in ((1, args.ref_samples), (args.supersample, args.supersample_samples)):
        ref, noise, secs, cached = gi.converged_reference(g, tmp, k, samples)
        refs.append((k, samples, ref.astype(np.float64) @ LUMINANCE64, noise))
        print(f"Cycles direct only at {k}x{' (centre sub-pixels)' if k > 1 else ''}, {samples} spp: noise "
              f"{100 * noise:.2f}%, {'cached' if cached else f'{secs:.0f} s'}", flush=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    ys = []
    for s in seeds:
        img, _ = gi.render_lightcuts(types.SimpleNamespace(**dict(vars(g), bounces=4)), False, tmp, seed=s)
        ys.append(img.astype(np.float64) @ LUMINANCE64)
    ys = np.stack(ys)
    y = ys.mean(0)
    var = float(ys.var(0, ddof=1).mean()) if len(seeds) > 1 else 0.0
    for k, samples, yr, noise in refs:
        m = yr.mean()
        e = y - yr
        noise2 = var / len(seeds) + (noise * m) ** 2
        sys_rms = math.sqrt(max(float(np.mean(e ** 2)) - noise2, 0.0)) / m
        n = max(1, int(round(0.01 * e.size)))
        worst = np.sort((e ** 2).ravel())[::-1][:n].sum() / (e ** 2).sum()
        lit = yr > 0.01 * m
        off = int(np.sum(lit & (np.abs(e) > 0.2 * np.maximum(yr, 1e-12))))
        print(f"Lightcuts direct ({len(seeds)} seeds) against Cycles at {k}x, {samples} spp: bias "
              f"{100 * e.mean() / m:+.2f}%, systematic RMS {100 * sys_rms:.2f}% of the direct mean (raw RMS "
              f"{100 * math.sqrt(float(np.mean(e ** 2))) / m:.2f}%, noise removed {100 * math.sqrt(noise2) / m:.2f}%), "
              f"worst 1% hold {100 * worst:.0f}% of sum e^2, pixels off by > 20%: {off}", flush=True)
    k1, _, yr1, _ = refs[0]
    e1 = y - yr1
    for idx in np.argsort((e1 ** 2).ravel())[::-1][:args.trace]:
        row, col = divmod(int(idx), yr1.shape[1])
        sub = trace_pixel(row, col, tmp)
        if sub.shape != (9, 9):
            print(f"  pixel (row {row}, col {col}): crop {sub.shape}, not 9 x 9: skipped")
            continue
        ref = yr1[row, col]
        print(f"  pixel (row {row}, col {col}), relative to Cycles 1x ({ref:.4f}): Cycles 9x mean {sub.mean() / ref:.2f}, "
              f"centre sub-pixel {sub[4, 4] / ref:.2f} (sub-pixels {sub.min() / ref:.2f}..{sub.max() / ref:.2f}); "
              f"Lightcuts {y[row, col] / ref:.2f}", flush=True)
    print(f"images: {tmp}")


if __name__ == "__main__":
    main()
