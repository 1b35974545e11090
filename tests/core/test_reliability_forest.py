"""Stopping the light forest's build (lighttree.build_light_tree,
LightForest.build(cancel=)) within one vectorised step: Esc and SIGTERM
waited for a forest over 4.2M VPLs (133 s under load, docs/RELIABILITY.md).
That the check changes no tree: tools/bench/forest_cancel.py identical
(bit-identical to the builder before the check)."""

import numpy as np
import pytest

from lightcuts_core import lightforest, lighttree, testscenes
from lightcuts_core.cancel import Cancelled
from lightcuts_core.render import Renderer
from lightcuts_core.settings import RenderSettings


def _lights(n, seed=0):
    rng = np.random.default_rng(seed)
    normal = rng.normal(size=(n, 3))
    return (rng.random((n, 3)) * 10, rng.random((n, 3)), normal / np.linalg.norm(normal, axis=1, keepdims=True))


def test_a_cancel_during_the_tree_build_stops_within_one_step(monkeypatch):
    """A cancel that fires once the third window pass (one _pair_metric
    over every cluster) is done stops the build before the fourth:
    Cancelled, no further pass (before: no check, the whole tree)."""
    passes = []
    metric = lighttree._pair_metric

    def counting(*args):
        passes.append(1)
        return metric(*args)

    monkeypatch.setattr(lighttree, "_pair_metric", counting)
    position, intensity, normal = _lights(20000)
    with pytest.raises(Cancelled):
        lighttree.build_light_tree("oriented", position, intensity, normal=normal, seed=1,
                                   cancel=lambda: len(passes) >= 3)
    assert len(passes) == 3, f"{len(passes)} passes after the cancel fired at the third"


def test_a_never_firing_check_builds_the_whole_tree():
    """The callback is only read: with one that never fires the build
    completes (2N - 1 nodes, every light a leaf once)."""
    position, intensity, normal = _lights(3000)
    tree = lighttree.build_light_tree("oriented", position, intensity, normal=normal, seed=1,
                                      cancel=lambda: False)
    assert tree.n_nodes == 2 * 3000 - 1
    assert np.array_equal(np.sort(tree.node_light[tree.node_light >= 0]), np.arange(3000))


def test_a_cancel_during_the_vpl_forest_build_stops_the_render(monkeypatch):
    """Esc while the VPLs' forest is built (after their tracing): the render
    stops there, cancelled, no tile; the VPL tree's build did not finish
    (before: the forest was built to the end, then the check between
    phases stopped the render)."""
    scene = testscenes.room_with_point_lights(30, 24, 16)
    renderer = Renderer(scene, threads=1)
    started, finished = [], []
    build = lightforest.build_light_tree

    def watched(kind, position, *args, **kwargs):
        big = position.shape[0] > 30            # (the VPLs' tree: more lights than the room's)
        started.append(big)
        tree = build(kind, position, *args, **kwargs)
        finished.append(big)
        return tree

    monkeypatch.setattr(lightforest, "build_light_tree", watched)
    settings = RenderSettings(indirect=True, vpl_count=20000, visibility_grid=False, threads=1)
    stopped = renderer.render(settings, cancel=lambda: any(started))
    assert any(started), "no VPL tree was built"
    assert stopped.cancelled and stopped.stats.tiles_done == 0
    assert not any(finished), "the VPL tree was built to the end"
