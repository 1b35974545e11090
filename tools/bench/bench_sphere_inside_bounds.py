"""Why points inside a Soft Falloff sphere stay dark (docs/MATERIALS.md):
the light tree's upper bounds of the nodes holding the sphere's lights,
at floor points inside the sphere sunk into the floor of
tests/core/test_sphere_lights.py (_floor_sphere_scene: centre 0.05 m up,
r 0.35 m). Cycles' disk lights such a point (kernel/light/point.h: the
disk faces it whatever its distance), but every oriented light of the
sphere faces away from it, so the nodes whose box does not hold the
point get a bound of 0 from their cone of normals: light given to those
lights there would not be bounded.

    .venv/bin/python tools/bench/bench_sphere_inside_bounds.py

Prints, per point, the nodes of the sphere's lights only, how many hold
the point in their box (bound inf: refined), how many are bounded by 0,
and how many by a finite positive value.
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))

from lightcuts_core.bounds import upper_bound_mg  # noqa: E402
from lightcuts_core.lightforest import LightForest  # noqa: E402
from lightcuts_core.visgrid import ForestLayout  # noqa: E402


def main():
    import test_sphere_lights as t
    scene = t._floor_sphere_scene()
    first, count = int(scene.sphere_first[0]), int(scene.sphere_count[0])
    forest = LightForest.build(scene)
    layout = ForestLayout.of(forest)
    light = forest.rep[layout.leaf_node]
    oriented = np.flatnonzero(forest.kind == 1)
    # (a loop per node: a measurement, not a hot path)
    pure = np.array([k for k in oriented
                     if np.all((light[layout.start[k]:layout.start[k] + layout.count[k]] >= first)
                               & (light[layout.start[k]:layout.start[k] + layout.count[k]] < first + count))])
    for xy in [(0.8, 0.2), (0.95, 0.2), (0.8, 0.45), (1.05, 0.3)]:
        x = t._floor_points([xy])
        ub = upper_bound_mg("oriented", x, np.zeros(pure.size, np.int64), forest.bbox_min[pure],
                            forest.bbox_max[pure], forest.cone_axis[pure], forest.cone_cos[pure])[:, 0]
        d = float(np.linalg.norm(x.position[0] - scene.sphere_center[0]))
        print(f"floor point {xy} ({d:.3f} m from the centre, r {float(scene.sphere_radius[0]):.2f}): "
              f"{pure.size} nodes of the sphere's lights; x in the box (inf) {int(np.isinf(ub).sum())}, "
              f"bound 0 {int((ub == 0).sum())}, finite > 0 {int((np.isfinite(ub) & (ub > 0)).sum())}")


if __name__ == "__main__":
    main()
