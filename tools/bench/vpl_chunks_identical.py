"""The VPLs of instant_radiosity.generate_vpls with the per-chunk cancel
check (never firing) against those of an earlier revision's module, bit
for bit (docs/RELIABILITY.md, the VPL tracing's stop latency):

    .venv/bin/python tools/bench/vpl_chunks_identical.py --rev fb0f67a

The earlier module is read with `git show REV:lightcuts_core/instant_radiosity.py`
and imported beside the current one. Scene: tests/core/test_vpl_cancel's
Cornell box with an alpha 0.4 sheet, 3 bounces, seed 5."""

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", required=True, help="the revision to compare with (before the chunks)")
    args = ap.parse_args(argv)
    old = earlier_module(args.rev)
    scene = cornell_with_a_sheet()
    same_all = True
    for budget, chunk in ((20000, 200), (400000, ir.PARTICLE_CHUNK)):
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
        print(f"budget {budget:,}, chunks of {chunk:,}: {len(a):,} VPLs from {a.stats['n_particles']:,} particles; "
              f"{args.rev} vs chunked, {', '.join(FIELDS)} bit-identical: {same}")
    return 0 if same_all else 1


if __name__ == "__main__":
    sys.exit(main())
