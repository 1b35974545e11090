"""Rough glass against Cycles 5.0.1: the Lightcuts engine on the rough glass
matched scenes of tests/addon/specular_scenes.py (pixel-centre sampling, spp
1, 32 glossy samples, as tests/addon/test_specular_cycles.py renders them)
against their converged references tests/data/cycles_spec_<kind>.exr, and
the same scenes with every Glass BSDF's roughness set to 0 (``--smooth``:
the glass as the engine rendered it before rough transmission).

    .venv/bin/python tools/bench/bench_rough_glass.py [KIND ...] [--smooth]

Prints, per scene, the mean relative luminance error, its bias, the
brightest pixel against Cycles' and the largest 4x4 block's error.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# (this directory's cycles.py would shadow Blender's Cycles add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]
sys.path[:0] = [os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data"), ROOT]

KINDS = ("rough_glass_pane", "rough_glass_sphere", "rough_glass_backlit")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=list(KINDS))
    ap.add_argument("--smooth", action="store_true", help="render the glass with roughness 0")
    args = ap.parse_args(argv)
    import bpy
    import lightcuts_addon
    lightcuts_addon.register()
    import check_units
    import specular_scenes
    import test_specular_cycles as t
    build = specular_scenes.build_scene

    def build_smooth(kind):
        scene = build(kind)
        for mat in bpy.data.materials:
            for node in (mat.node_tree.nodes if mat.node_tree else []):
                if node.bl_idname == "ShaderNodeBsdfGlass":
                    node.inputs["Roughness"].default_value = 0.0
        return scene

    if args.smooth:
        specular_scenes.build_scene = build_smooth
    for kind in args.kinds:
        ref = t._reference(kind)
        img, _ = t.render_lightcuts(kind, pathlib.Path(tempfile.mkdtemp()), lightcuts_addon)
        s = check_units.compare(img, ref)
        y, yr = img @ t.LUMINANCE, ref @ t.LUMINANCE
        print(f"{kind}{' (as smooth glass)' if args.smooth else ''}: mean |rel err| {100 * s['mean_rel_err']:.2f}%, "
              f"bias {100 * s['bias']:+.2f}%, brightest {y.max():.4g} / Cycles {yr.max():.4g}, "
              f"largest 4x4 block {100 * t.block_errors(img, ref).max():.2f}%", flush=True)


if __name__ == "__main__":
    main()
