"""The gaps between with_vpls' cancel checks, and that the check changes
no array (instant_radiosity.with_vpls(cancel=)):

    .venv/bin/python tools/bench/with_vpls_cancel.py [--vpls 4194304] [--rev REV]

Made-up VPLs (uniform in the unit cube, up-facing, bounce 1-3) on the test
Cornell box with one omni (tools/bench/forest_cancel.py's scene); without
and with the clamp compensation's copies (bounces 3). Prints the time
from the call to each check and to the return, the longest gap, and
whether every array of the scene equals that of with_vpls at git
revision REV (default main: its instant_radiosity.py imported beside the
current one, no cancel)."""

import argparse
import importlib.util
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "core"), os.path.join(ROOT, "tools", "bench")]
from forest_cancel import CORNELL_RHO, box_tris, make_scene, omni  # noqa: E402
from lightcuts_core.instant_radiosity import VPLs, with_vpls  # noqa: E402


def earlier_with_vpls(rev):
    """with_vpls of lightcuts_core/instant_radiosity.py at ``rev``."""
    src = subprocess.run(["git", "-C", ROOT, "show", f"{rev}:lightcuts_core/instant_radiosity.py"],
                         check=True, capture_output=True, text=True).stdout
    src = re.sub(r"^(\s*)from \.(\w+) import", r"\1from lightcuts_core.\2 import", src, flags=re.M)
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("instant_radiosity_earlier", f.name)
    module = importlib.util.module_from_spec(spec)
    sys.modules["instant_radiosity_earlier"] = module  # (its dataclasses look it up)
    spec.loader.exec_module(module)
    os.unlink(f.name)
    return module.with_vpls, module.VPLs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vpls", type=int, default=4194304)
    ap.add_argument("--rev", default="main")
    args = ap.parse_args(argv)
    old_with_vpls, OldVPLs = earlier_with_vpls(args.rev)
    n = args.vpls
    tris, mat = box_tris()
    scene = make_scene(tris, mat, CORNELL_RHO, **omni([0.5, 0.45, 0.85], (1.0, 1.0, 1.0)))
    rng = np.random.default_rng(0)
    vpls = VPLs(position=rng.random((n, 3)).astype(np.float32), normal=np.tile(np.float32([0, 0, 1]), (n, 1)),
                intensity=(rng.random((n, 3)) * 1e-4).astype(np.float32),
                bounce=rng.integers(1, 4, n).astype(np.int8), emitted_power=np.ones(3))
    same_all = True
    for bounces in (None, 3):
        marks = []
        t0 = time.perf_counter()
        got = with_vpls(scene, vpls, 0.05, bounces, cancel=lambda: marks.append(time.perf_counter() - t0) or False)
        end = time.perf_counter() - t0
        times = [0.0] + marks + [end]
        gaps = np.diff(times)
        ref = old_with_vpls(scene, OldVPLs(**{f: getattr(vpls, f) for f in
                                              ("position", "normal", "intensity", "bounce", "emitted_power")}),
                            0.05, bounces)
        same = all(np.array_equal(getattr(ref, f), getattr(got, f)) for f in
                   ("oriented_position", "oriented_normal", "oriented_intensity", "vpl_level", "vpl_light_group")
                   ) and (ref.n_vpl, ref.vpl_clamp, ref.vpl_bounces) == (got.n_vpl, got.vpl_clamp, got.vpl_bounces)
        same_all &= same
        print(f"{n:,} VPLs, bounces {bounces}: {got.n_vpl:,} oriented VPL lights, {end:.2f} s, "
              f"{len(marks)} checks at {', '.join(f'{m:.2f}' for m in marks)} s; longest gap {gaps.max():.2f} s; "
              f"arrays equal to {args.rev}'s with_vpls: {same}")
    return 0 if same_all else 1


if __name__ == "__main__":
    sys.exit(main())
