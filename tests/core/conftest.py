"""Shared fixtures of the core tests."""

import pytest


@pytest.fixture
def exact_and_reference():
    """render(scene, block) -> (exact, reference): the scene rendered by the
    exact reference and by Lightcuts at error 0 (no grid, no cap on the cut,
    per-pixel or block cuts), one Renderer, in this process. The tests of
    "error 0 equals the reference" compare the two radiances."""
    from lightcuts_core.render import Renderer, RenderSettings

    def render(scene, block):
        renderer = Renderer(scene)
        try:
            ref = renderer.render(RenderSettings(reference=True, processes=False))
            exact = renderer.render(RenderSettings(error=0.0, max_cut=10 ** 7, block_cuts=block,
                                                   visibility_grid=False, processes=False))
        finally:
            renderer.close()
        return exact, ref
    return render
