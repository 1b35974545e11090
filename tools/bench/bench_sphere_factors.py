"""What Soft Falloff and a spot's cone on sphere lights cost in eval_mg
(lightcuts_core.sphere_lights): the same pairs shaded with the factors
(Scene.sphere_first/count set) and without (count 0), in one run.

    .venv/bin/python tools/bench/bench_sphere_factors.py [--pairs 2000000] [--repeat 3] [--rays]

The core test scene of tests/core/test_sphere_lights.py (a soft sphere and a
spot sphere, 1,024 oriented lights each) shaded at random floor points:
prints the best seconds of each and their ratios, and of the same spheres
with Soft Falloff only (no cone: Blender's default point light), and with
the soft sphere lowered through the floor (its centre 0.1 m above it: half
the pairs straddle their point's horizon, sphere_lights.horizon_factor). --rays:
shading.eval_mg_rays instead (what the shadow rays are formed by: with
Soft Falloff their ends moved onto the disk, sphere_lights.soft_falloff_rays).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))

from lightcuts_core.shading import eval_mg, eval_mg_rays  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=2_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rays", action="store_true", help="time shading.eval_mg_rays (the shadow rays' M*G and ends)")
    args = ap.parse_args(argv)
    from test_sphere_lights import _floor_points, _scene_with_spheres
    scene = _scene_with_spheres()
    plain = dataclasses.replace(scene, sphere_count=np.zeros(2, np.int32)).validate()
    soft_only = dataclasses.replace(scene, sphere_spot_cos_half=np.float32([-2, -2]),
                                    sphere_disk=np.int32([1, 1])).validate()
    # the soft sphere (r 0.4) lowered to a centre 0.1 m above the floor: it
    # straddles every floor point's horizon (sphere_lights.horizon_factor)
    drop = np.float32([0, 0, soft_only.sphere_center[0, 2] - 0.1])
    pos = soft_only.oriented_position.copy()
    pos[:1024] -= drop
    centre = soft_only.sphere_center.copy()
    centre[0] -= drop
    horizon = dataclasses.replace(soft_only, oriented_position=pos, sphere_center=centre).validate()
    rng = np.random.default_rng(0)
    points = _floor_points(rng.uniform(-2, 2, (4096, 2)).tolist())
    pt = rng.integers(0, 4096, args.pairs)
    li = rng.integers(0, scene.n_oriented, args.pairs)
    best = {}
    for name, s in (("without factors", plain), ("with factors", scene),
                    ("Soft Falloff only", soft_only), ("Soft Falloff through the floor", horizon)) * args.repeat:
        t0 = time.perf_counter()
        if args.rays:
            eval_mg_rays("oriented", points, pt, s, li, 1e-4)
        else:
            eval_mg("oriented", points, pt, s, li)
        best[name] = min(best.get(name, np.inf), time.perf_counter() - t0)
    for name, t in best.items():
        print(f"{name}: {t:.3f} s for {args.pairs:,} pairs ({1e9 * t / args.pairs:.1f} ns/pair)")
    print(f"ratio with / without: {best['with factors'] / best['without factors']:.2f}, "
          f"Soft Falloff only / without: {best['Soft Falloff only'] / best['without factors']:.2f}, "
          f"through the floor / without: {best['Soft Falloff through the floor'] / best['without factors']:.2f}")


if __name__ == "__main__":
    main()
