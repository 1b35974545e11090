"""The light forest's cancel check (lightcuts_core.lighttree.build_light_tree,
LightForest.build(cancel=)): the forests are bit-identical to those of an
earlier revision's tree builder, and SIGTERM during the build of a forest
over millions of VPLs stops it within one step (docs/RELIABILITY.md):

    .venv/bin/python tools/bench/forest_cancel.py identical --rev 6772dc9
    .venv/bin/python tools/bench/forest_cancel.py sigterm --rev 6772dc9 --vpls 4194304 --delay 20

The earlier builder is read with `git show REV:lightcuts_core/lighttree.py`
and imported beside the current one; LightForest.build is the current
one with either builder (its own change only passes the callback on).
The VPLs are made up, not traced (tracing 4M takes minutes): uniform
points on the inside of the test Cornell box's walls, the wall's normal,
random colours, bounces 1-3; the box's omni light and the VPLs in one
scene (instant_radiosity.with_vpls, clamp 0.05).

``sigterm`` runs the build in a child process whose SIGTERM handler sets
the cancel flag, as lightcuts-render's does (addon INTERRUPT); the child
exits 143 when Cancelled is raised or, the build done, at its next check.
It prints the seconds from the signal to the child's exit, for the
earlier builder (no check inside the build) and the current one."""

import argparse
import importlib.util
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "core")]

from lightcuts_core import lightforest  # noqa: E402
from lightcuts_core.cancel import Cancelled  # noqa: E402
from lightcuts_core.instant_radiosity import VPLs, with_vpls  # noqa: E402
from lightcuts_core.lightforest import LightForest  # noqa: E402
from test_instant_radiosity import CORNELL_RHO, box_tris, make_scene, omni  # noqa: E402


def earlier_builder(rev):
    """build_light_tree of lightcuts_core/lighttree.py at ``rev``, taking
    (and ignoring) the cancel argument the current LightForest passes."""
    src = subprocess.run(["git", "-C", ROOT, "show", f"{rev}:lightcuts_core/lighttree.py"],
                         check=True, capture_output=True, text=True).stdout
    src = re.sub(r"^(\s*)from \.(\w+) import", r"\1from lightcuts_core.\2 import", src, flags=re.M)
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("lighttree_earlier", f.name)
    module = importlib.util.module_from_spec(spec)
    sys.modules["lighttree_earlier"] = module  # (its dataclasses look it up)
    spec.loader.exec_module(module)
    os.unlink(f.name)

    def build(*args, cancel=None, **kwargs):
        return module.build_light_tree(*args, **kwargs)
    return build


def scene_with_vpls(n, seed=0):
    """The test Cornell box lit by one omni light and ``n`` made-up VPLs
    on its walls (see the module docstring)."""
    tris, mat = box_tris()
    scene = make_scene(tris, mat, CORNELL_RHO, **omni([0.5, 0.45, 0.85], (1.0, 1.0, 1.0)))
    rng = np.random.default_rng(seed)
    tri = rng.integers(0, tris.shape[0], n)
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1                                   # uniform on the triangle: fold the square
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tris[tri].astype(np.float64)
    position = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    normal = scene.tri_normals[tri, 0]
    vpls = VPLs(position=position.astype(np.float32), normal=np.ascontiguousarray(normal, np.float32),
                intensity=(rng.random((n, 3)) * 1e-4).astype(np.float32),
                bounce=rng.integers(1, 4, n).astype(np.int8), emitted_power=np.ones(3))
    return with_vpls(scene, vpls, 0.05)


FIELDS = ("roots", "bbox_min", "bbox_max", "cone_axis", "cone_cos", "intensity", "rep", "shared",
          "other", "leaf", "node_set", "kind", "group", "parent_ratio")


def identical(args):
    old = earlier_builder(args.rev)
    new = lightforest.build_light_tree
    same_all = True
    for n in args.sizes:
        scene = scene_with_vpls(n)
        lightforest.build_light_tree = old
        try:
            a = LightForest.build(scene, seed=3)
        finally:
            lightforest.build_light_tree = new
        b = LightForest.build(scene, seed=3, cancel=lambda: False)
        same = all(np.array_equal(getattr(a, k), getattr(b, k)) for k in FIELDS)
        same_all &= same
        print(f"{n:,} VPLs + 1 omni: {a.roots.size} trees, {a.rep.size:,} nodes; {args.rev}'s builder vs "
              f"the current one with a check that never fires, {', '.join(FIELDS)} bit-identical: {same}")
    return 0 if same_all else 1


def child(args):
    """The build under a SIGTERM handler that sets the cancel flag."""
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    scene = scene_with_vpls(args.vpls)
    if args.which == "earlier":
        lightforest.build_light_tree = earlier_builder(args.rev)
    print("ready", flush=True)
    t0 = time.perf_counter()
    try:
        LightForest.build(scene, seed=3, cancel=lambda: bool(stop))
    except Cancelled:
        print(f"cancelled after {time.perf_counter() - t0:.1f} s of build", flush=True)
        return 143
    print(f"built in {time.perf_counter() - t0:.1f} s", flush=True)
    return 143 if stop else 0


def sigterm(args):
    for which in args.builders:
        proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "child", "--rev", args.rev,
                                 "--vpls", str(args.vpls), "--which", which],
                                stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(args.delay)                         # (into the build)
        t_signal = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        out = proc.stdout.read().strip()
        rc = proc.wait()
        print(f"{which} builder ({args.rev if which == 'earlier' else 'this tree'}): {args.vpls:,} VPLs, "
              f"SIGTERM {args.delay:g} s into the build, exit {rc} {time.perf_counter() - t_signal:.2f} s "
              f"after it ({out})", flush=True)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    a = sub.add_parser("identical")
    a.add_argument("--rev", required=True, help="the revision before the check")
    a.add_argument("--sizes", type=int, nargs="+", default=[1000, 100_000, 1_000_000])
    for name in ("sigterm", "child"):
        p = sub.add_parser(name)
        p.add_argument("--rev", required=True)
        p.add_argument("--vpls", type=int, default=4_194_304)
        p.add_argument("--delay", type=float, default=20.0)
        p.add_argument("--which", choices=("earlier", "current"), default="current")
        p.add_argument("--builders", nargs="+", choices=("earlier", "current"), default=["earlier", "current"])
    args = ap.parse_args(argv)
    return {"identical": identical, "sigterm": sigterm, "child": child}[args.mode](args)


if __name__ == "__main__":
    sys.exit(main())
