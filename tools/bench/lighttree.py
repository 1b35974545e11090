"""The light tree's build (lightcuts_core.lighttree): its time for N random
lights of each kind, and its quality, the sum of Walter's metric over the
internal nodes, against the exact greedy build of the tests
(tests/core/test_lighttree.py).

    python -m tools.bench.lighttree [N ...]      (default 64000 1000000)
"""

from __future__ import annotations

import sys
import time

import numpy as np

from lightcuts_core.lighttree import build_light_tree, tree_metric
from lightcuts_core.scene import LIGHT_KINDS
from tests.core import test_lighttree as t


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    sizes = [int(a) for a in argv] or [64_000, 1_000_000]
    for kind in LIGHT_KINDS:
        for n_lights in sizes:
            rng = np.random.default_rng(1)
            p = rng.random((n_lights, 3)) * [10.0, 8.0, 3.0]
            nrm = rng.normal(size=(n_lights, 3))
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
            if kind == "directional":
                p = nrm
            it = rng.random((n_lights, 3))
            t0 = time.perf_counter()
            tree = build_light_tree(kind, p, it, nrm, seed=0, scene_diagonal=13.2)
            dt = time.perf_counter() - t0
            print(f"{kind:12s} N={n_lights:8d}  build {dt:6.2f} s  K={tree.n_nodes}")

    # Quality: sum of the metric over the internal nodes, PLOC vs. the exact
    # greedy build (the reference lives in the tests).
    for kind in LIGHT_KINDS:
        for clustered in (False, True):
            pos, it, nrm = t.random_lights(500, seed=21, clustered=clustered)
            pos = nrm if kind == "directional" else pos
            c = 13.0 if kind == "oriented" else 0.0
            tree = build_light_tree(kind, pos, it, nrm, scene_diagonal=13.0)
            ploc = tree_metric(tree, 13.0)[tree.node_left >= 0].sum()
            greedy = t.greedy_total_metric(kind, pos, it, nrm, c)
            print(f"{kind:12s} N=500 {'clustered' if clustered else 'uniform  '}"
                  f"  metric PLOC / greedy = {ploc / greedy:.3f}")


if __name__ == "__main__":
    main()
