"""The near-specular threshold of GGX lobes against Cycles (issue 13, item 4).

    .venv/bin/python tools/bench/bench_mirror_threshold.py [--roughness 0.02 0.05 ...]
        [--thresholds 0 0.095 0.1414] [--samples 1024] [--ref-dir /tmp/lightcuts_mirror_refs]
        [--panel-scale 1] [--glossy-samples N]

The specular matched scene ``metal`` (tests/addon/specular_scenes.py: a
Principled metal plate reflecting the area light, the point light and the
lit wall) with its plate's roughness set to each --roughness, rendered by
Cycles (direct light plus specular bounces, pixel-centre sampling;
--samples, cached in --ref-dir) and by the Lightcuts engine with
lightcuts_core.surface.MIRROR_ROUGHNESS at each --thresholds (a GGX lobe of
roughness <= the threshold is a delta mirror: the specular paths reflect
what it faces, the area light's shape included; above it the lobe is shaded
by the lights, the area light as its stratified samples). Prints, per
(roughness, threshold), the mean relative luminance error and bias (pixels
above 1% of the mean), the mean over the plate's pixels and how many
of them the engine renders black (0) where Cycles does not, and the
brightest pixel against Cycles' (spikes: an area light's samples
seen as dots in a sharp lobe), and the render's time (the engine's render
seconds and this process's CPU seconds: worker processes are off, the
threshold is set in this process). Glossy Samples are the add-on's default
(--glossy-samples to change them): a GGX lobe rougher than the threshold
also takes the glossy bounce (docs/MATERIALS.md, "The glossy bounce").
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
# (not this folder: its cycles.py would hide Blender's Cycles add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data")]

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


PANEL = {}   # {"scale": s}: the area light's sides times s (--panel-scale), its power the same


def _scene(rough):
    import bpy
    import specular_scenes
    scene = specular_scenes.build_scene("metal")
    node = next(n for n in bpy.data.materials["Metal"].node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    node.inputs["Roughness"].default_value = rough
    if PANEL:
        panel = bpy.data.objects["Panel"].data
        panel.size *= PANEL["scale"]
        panel.size_y *= PANEL["scale"]
    return scene


def _cycles(rough, samples, path):
    import specular_scenes
    from tools.bench.cycles_reference import two_seed_reference
    return two_seed_reference(lambda: _scene(rough), specular_scenes.cycles_settings_specular, samples, path)


def _lightcuts(rough, threshold, out, glossy_samples=None):
    """(image (H,W,3), render seconds, CPU seconds) of the engine at ``threshold``."""
    import bpy
    import lightcuts_addon
    from lightcuts_core import surface
    from tools.bench.cycles_reference import read_rgb
    surface.MIRROR_ROUGHNESS = threshold
    scene = _scene(rough)
    scene.render.engine = "LIGHTCUTS"
    p = scene.lightcuts
    p.spp, p.light_budget, p.seed, p.use_processes = 1, 4096, 0, False
    if glossy_samples is not None:
        p.glossy_samples = glossy_samples
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.filepath = out
    cpu0 = time.process_time()
    bpy.ops.render.render(write_still=True)
    cpu = time.process_time() - cpu0
    engine = importlib.import_module(lightcuts_addon.__name__ + ".engine")
    return read_rgb(out), float(engine.LAST_RENDER["times"].render), cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roughness", type=float, nargs="+", default=[0.02, 0.05, 0.07, 0.085, 0.1, 0.12])
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.0, 0.095, 0.1414])
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--ref-dir", default="/tmp/lightcuts_mirror_refs")
    ap.add_argument("--panel-scale", type=float, default=1.0,
                    help="the area light's sides times this (a smaller light: sharper spikes)")
    ap.add_argument("--glossy-samples", type=int, default=None,
                    help="the add-on's Glossy Samples (default: the add-on's default)")
    args = ap.parse_args(argv)
    import bpy
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    os.makedirs(args.ref_dir, exist_ok=True)
    tag = ""
    if args.panel_scale != 1.0:
        PANEL["scale"] = args.panel_scale
        tag = f"panel{args.panel_scale:g}_"
    print(f"{'roughness':>9} {'threshold':>9} {'lobe':>7} {'mean':>7} {'bias':>7} {'plate mean':>10} "
          f"{'plate 0':>7} {'brightest':>9} {'Cycles':>8} {'render s':>8} {'CPU s':>6}", flush=True)
    for rough in args.roughness:
        ref = _cycles(rough, args.samples, os.path.join(args.ref_dir, f"metal_{tag}{rough:g}_{args.samples}.exr"))
        for t in args.thresholds:
            img, seconds, cpu = _lightcuts(rough, t, os.path.join(args.ref_dir, f"lc_{tag}{rough:g}_{t:g}.exr"),
                                           args.glossy_samples)
            y, yr = img @ LUMINANCE, ref @ LUMINANCE
            m = yr > 0.01 * yr.mean()
            rel = np.abs(y[m] - yr[m]) / yr[m]
            plate = _plate_mask(rough)
            pm = m & plate
            prel = np.abs(y[pm] - yr[pm]) / yr[pm]
            print(f"{rough:9.3g} {t:9.4g} {'mirror' if rough <= t else 'GGX':>7} {100 * rel.mean():6.2f}% "
                  f"{100 * (y[m] - yr[m]).sum() / yr[m].sum():+6.2f}% {100 * prel.mean():9.2f}% "
                  f"{int(np.sum(y[pm] == 0)):7d} {y.max():9.4g} {yr.max():8.4g} {seconds:8.2f} {cpu:6.2f}", flush=True)


_PLATE = {}


def _plate_mask(rough):
    """(H,W) bool: pixels whose camera ray hits the metal plate (the
    engine's Material Index pass would need a pass index; ray-cast here)."""
    if rough in _PLATE:
        return _PLATE[rough]
    from tools.bench.cycles_reference import object_mask
    mask = object_mask(_scene(rough), "MetalPlate")
    _PLATE[rough] = mask
    return mask


if __name__ == "__main__":
    main()
