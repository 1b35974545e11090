"""The Glossy BSDF's distributions against Cycles (issue 13: which lobe a
Blender distribution renders as).

    .venv/bin/python tools/bench/bench_glossy_distribution.py [--roughness 0.3 0.6]
        [--distributions MULTI_GGX GGX BECKMANN ASHIKHMIN_SHIRLEY] [--samples 1024]
        [--glossy-samples 32] [--ref-dir /tmp/lightcuts_distribution_refs]
    .venv/bin/python tools/bench/bench_glossy_distribution.py --principled [--metallic 1]
        --distributions MULTI_GGX GGX

The specular matched scene ``glossy_floor`` (tests/addon/specular_scenes.py:
a Glossy BSDF floor reflecting a lit red wall, the point light and the area
light; direct light plus specular and glossy bounces, no diffuse bounce)
with the floor's distribution and roughness set to each value, rendered by
Cycles (--samples, pixel-centre sampling, cached in --ref-dir) and by the
Lightcuts engine (spp 1, --glossy-samples) with the export's two mappings of
a distribution (addon/export/nodes_shader.MULTISCATTER): "multi" (the lobe of the
distribution times GGX's multiscatter weight, Multiscatter GGX as Cycles
renders it) and "single" (the single-scattering lobe: GGX, or Beckmann and
Ashikhmin-Shirley's own lobes, microfacet.py; as Cycles renders all but
Multiscatter GGX). Prints per (roughness,
distribution, mapping) the mean relative luminance error and bias over the
pixels above 1% of the mean, and over the floor's pixels (below the wall's
foot in the image: the rows under the horizon of the scene's camera, found
as the rows where the reference's floor is; see _floor_mask).

--principled: the floor a Principled BSDF instead (Base Color 0.8, Metallic
--metallic) of each distribution (MULTI_GGX, GGX); "multi" / "single" then
force the engine's Principled lobes with / without their multiscatter
weight (node_programs' "principled" op's params), whatever the node says.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
# (not this folder: its cycles.py would hide Blender's Cycles add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data")]

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


PRINCIPLED = {}   # {"metallic": m} with --principled


def _scene(rough, distribution):
    import bpy
    import specular_scenes
    scene = specular_scenes.build_scene("glossy_floor")
    nt = bpy.data.materials["GlossyFloor"].node_tree
    node = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfAnisotropic")
    if PRINCIPLED:
        out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        nt.nodes.remove(node)
        node = nt.nodes.new("ShaderNodeBsdfPrincipled")
        node.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        node.inputs["Metallic"].default_value = PRINCIPLED["metallic"]
        nt.links.new(node.outputs[0], out.inputs["Surface"])
    node.distribution = distribution
    node.inputs["Roughness"].default_value = rough
    return scene


def _cycles(rough, distribution, samples, path):
    import specular_scenes
    from tools.bench.cycles_reference import two_seed_reference
    return two_seed_reference(lambda: _scene(rough, distribution), specular_scenes.cycles_settings_specular,
                              samples, path)


def _lightcuts(rough, distribution, multiscatter, glossy_samples, out):
    import bpy
    import lightcuts_addon.export.nodes_shader as nodes_shader
    from tools.bench.cycles_reference import read_rgb
    from lightcuts_core import node_programs
    saved = dict(nodes_shader.MULTISCATTER)
    principled = node_programs.OPS["principled"]
    if PRINCIPLED:
        def forced(ctx, args, p, fn=principled.fn):
            return fn(ctx, args, {**p, "multiscatter": multiscatter})
        node_programs.OPS["principled"] = node_programs.OpDef(forced, principled.n_out)
    else:
        nodes_shader.MULTISCATTER[distribution] = multiscatter
    try:
        scene = _scene(rough, distribution)
        scene.render.engine = "LIGHTCUTS"
        p = scene.lightcuts
        p.spp, p.light_budget, p.seed, p.use_processes = 1, 4096, 0, False
        p.glossy_samples = glossy_samples
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_depth = "32"
        scene.view_settings.view_transform = "Standard"
        scene.render.filepath = out
        bpy.ops.render.render(write_still=True)
    finally:
        nodes_shader.MULTISCATTER.clear()
        nodes_shader.MULTISCATTER.update(saved)
        node_programs.OPS["principled"] = principled
    return read_rgb(out)


def _floor_mask(rough, distribution):
    """(H,W) bool: pixels whose camera ray hits the floor (ray-cast)."""
    from tools.bench.cycles_reference import object_mask
    return object_mask(_scene(rough, distribution), "Floor")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roughness", type=float, nargs="+", default=[0.3, 0.6])
    ap.add_argument("--distributions", nargs="+", default=["MULTI_GGX", "GGX", "BECKMANN", "ASHIKHMIN_SHIRLEY"])
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--glossy-samples", type=int, default=32)
    ap.add_argument("--ref-dir", default="/tmp/lightcuts_distribution_refs")
    ap.add_argument("--principled", action="store_true")
    ap.add_argument("--metallic", type=float, default=1.0)
    args = ap.parse_args(argv)
    if args.principled:
        PRINCIPLED["metallic"] = args.metallic
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    os.makedirs(args.ref_dir, exist_ok=True)
    print(f"{'roughness':>9} {'distribution':>17} {'mapping':>7} {'mean':>7} {'bias':>7} "
          f"{'floor mean':>10} {'floor bias':>10}", flush=True)
    floor = None
    for rough in args.roughness:
        for dist in args.distributions:
            tag = f"principled{args.metallic:g}_" if args.principled else ""
            ref = _cycles(rough, dist, args.samples,
                          os.path.join(args.ref_dir, f"floor_{tag}{dist}_{rough:g}_{args.samples}.exr"))
            if floor is None:
                floor = _floor_mask(rough, dist)
            for multi in (True, False):
                img = _lightcuts(rough, dist, multi, args.glossy_samples,
                                 os.path.join(args.ref_dir, f"lc_{tag}{dist}_{rough:g}_{multi}.exr"))
                y, yr = img @ LUMINANCE, ref @ LUMINANCE
                m = yr > 0.01 * yr.mean()
                f = m & floor
                rel = np.abs(y[m] - yr[m]) / yr[m]
                frel = np.abs(y[f] - yr[f]) / yr[f]
                mapping = "multi" if multi else "single"
                print(f"{rough:9.3g} {dist:>17} {mapping:>7} {100 * rel.mean():6.2f}% "
                      f"{100 * (y[m] - yr[m]).sum() / yr[m].sum():+6.2f}% {100 * frel.mean():9.2f}% "
                      f"{100 * (y[f] - yr[f]).sum() / yr[f].sum():+9.2f}%", flush=True)


if __name__ == "__main__":
    main()
