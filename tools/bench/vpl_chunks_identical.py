"""The VPLs of instant_radiosity.generate_vpls with the per-chunk cancel
check (never firing) against those of an earlier revision's module, bit
for bit (docs/RELIABILITY.md, the VPL tracing's stop latency):

    .venv/bin/python tools/bench/vpl_chunks_identical.py --rev fb0f67a

The earlier module is read with `git show REV:lightcuts_core/instant_radiosity.py`
and imported beside the current one. Scenes: tests/core/test_vpl_cancel's
Cornell box with an alpha 0.4 sheet, and the open box lit by every light
kind (omni, spot, oriented, directional); 3 bounces, seed 5."""

import argparse
import importlib.util
import os
import re
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "core")]

from lightcuts_core import instant_radiosity as ir  # noqa: E402
from lightcuts_core.raytrace import Tracer  # noqa: E402
from test_instant_radiosity import CORNELL_RHO, box_tris, make_scene  # noqa: E402
from test_vpl_cancel import cornell_with_a_sheet  # noqa: E402

FIELDS = ("position", "normal", "intensity", "bounce", "source")


def earlier_module(rev):
    src = subprocess.run(["git", "-C", ROOT, "show", f"{rev}:lightcuts_core/instant_radiosity.py"],
                         check=True, capture_output=True, text=True).stdout
    src = re.sub(r"^(\s*)from \.(\w+) import", r"\1from lightcuts_core.\2 import", src, flags=re.M)
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("ir_earlier", f.name)
    module = importlib.util.module_from_spec(spec)
    sys.modules["ir_earlier"] = module  # (its dataclasses look it up)
    spec.loader.exec_module(module)
    os.unlink(f.name)
    return module


def every_light_kind():
    """The Cornell box lit by a plain omni, a spot, an oriented (area-like)
    light and a directional one (the box open: the sun reaches it)."""
    tris, mat = box_tris()
    keep = mat != 5                                             # no ceiling
    f32 = lambda a: np.array(a, np.float32)  # noqa: E731
    return make_scene(tris[keep], mat[keep], CORNELL_RHO,
                      omni_position=f32([[0.3, 0.5, 0.8], [0.7, 0.5, 0.8]]),
                      omni_intensity=f32([[1, 1, 1], [2, 1, 0.5]]),
                      omni_spot_axis=f32([[0, 0, -1], np.array([0, 0.3, -1]) / np.linalg.norm([0, 0.3, -1])]),
                      omni_spot_cos_half=f32([-2.0, 0.8]), omni_spot_blend=f32([0.0, 0.2]),
                      oriented_position=f32([[0.5, 0.5, 0.99]]), oriented_normal=f32([[0, 0, -1]]),
                      oriented_intensity=f32([[1.0, 0.9, 0.8]]),
                      directional_direction=f32([np.array([0.2, 0.1, 1.0]) / np.linalg.norm([0.2, 0.1, 1.0])]), directional_irradiance=f32([[0.5, 0.5, 0.5]]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", required=True, help="the revision to compare with (before the chunks)")
    args = ap.parse_args(argv)
    old = earlier_module(args.rev)
    same_all = True
    for name, scene, budget, chunk in (("sheet", cornell_with_a_sheet(), 20000, 200),
                                       ("sheet", cornell_with_a_sheet(), 400000, ir.PARTICLE_CHUNK),
                                       ("every light kind", every_light_kind(), 50000, 500)):
        tracer = Tracer(scene.tri_vertices, threads=2)
        try:
            a = old.generate_vpls(scene, tracer, budget, bounces=3, seed=5, cancel=lambda: False)
            default, ir.PARTICLE_CHUNK = ir.PARTICLE_CHUNK, chunk
            try:
                b = ir.generate_vpls(scene, tracer, budget, bounces=3, seed=5, cancel=lambda: False)
            finally:
                ir.PARTICLE_CHUNK = default
        finally:
            tracer.close()
        same = all(np.array_equal(getattr(a, k), getattr(b, k)) for k in FIELDS)
        same_all &= same
        print(f"{name}: budget {budget:,}, chunks of {chunk:,}: {len(a):,} VPLs from {a.stats['n_particles']:,} particles; "
              f"{args.rev} vs chunked, {', '.join(FIELDS)} bit-identical: {same}")
    return 0 if same_all else 1


if __name__ == "__main__":
    sys.exit(main())
