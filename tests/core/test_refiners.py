"""Every cut strategy (refiners.REFINERS), chosen by name, on the same small
scene: each within its error bound of the exact reference (the pattern of
pbrt-v4's one test over every light sampler). The scene has point, oriented
and directional lights and glossy surfaces; every 7th point is marked as
reached through a specular path (xy -1), so the block strategy meets both
kinds of shading point."""

import numpy as np
import pytest

from cut_bounds import assert_within_cut_bound
from lightcuts_core import refiners, testscenes
from lightcuts_core.raytrace import Tracer
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.workers import WorkerSetup


@pytest.fixture(scope="module")
def tile():
    """The shading points of a whole small render as one tile, their pixels,
    the set-up every strategy shades them with, and the exact light there
    (every light, every shadow ray, computed here rather than through the
    "exact" strategy)."""
    scene = testscenes.room_with_mixed_lights(n_omni=400, n_oriented=400, n_sun=8, n_sky=64, width=24, height=18)
    renderer = Renderer(scene, threads=1)
    captured = {}
    original = refiners.BlockRefiner.shade

    def capture(self, points, xy, setup, tracer, sample=None):
        captured.setdefault("points", []).append(points)
        captured.setdefault("xy", []).append(np.asarray(xy))
        return original(self, points, xy, setup, tracer, sample)

    refiners.BlockRefiner.shade = capture
    try:
        renderer.render(RenderSettings(threads=1, processes=False, visibility_grid=False, tile_size=64))
    finally:
        refiners.BlockRefiner.shade = original
    [points], [xy] = captured["points"], captured["xy"]
    xy = xy.copy()
    xy[::7] = -1
    setup = WorkerSetup(renderer.scene, renderer.forest, offset_scale=renderer.offset_scale)
    exact = _every_light(points, renderer)
    yield points, xy, setup, renderer.tracer, exact
    renderer.close()


def _every_light(points, renderer):
    """(P,3) sum over every light of M*G*V*I, one shadow ray each (shadow.shadowed_mg)."""
    from lightcuts_core.scene import LIGHT_KINDS
    from lightcuts_core.shadow import shadowed_mg
    from lightcuts_core.timing import PhaseTimer
    scene, n = renderer.scene, points.position.shape[0]
    out = np.zeros((n, 3))
    intensity = {"omni": scene.omni_intensity, "oriented": scene.oriented_intensity,
                 "directional": scene.directional_irradiance}
    for kind in LIGHT_KINDS:
        m = intensity[kind].shape[0]
        if m == 0:
            continue
        pt = np.repeat(np.arange(n, dtype=np.int32), m)
        light = np.tile(np.arange(m, dtype=np.int32), n)
        mgv, _ = shadowed_mg(kind, points, pt, light, scene, renderer.tracer, renderer.offset_scale, PhaseTimer())
        contrib = mgv * intensity[kind][light]
        out += np.stack([np.bincount(pt, weights=contrib[:, c], minlength=n) for c in range(3)], axis=1)
    return out


def test_the_factory_knows_every_strategy_and_refuses_others():
    assert sorted(refiners.REFINERS) == ["block", "exact", "pixel"]
    settings = RenderSettings()
    for name in refiners.REFINERS:
        assert refiners.create_refiner(name, settings).name == name
    with pytest.raises(ValueError, match="unknown cut strategy 'greedy'"):
        refiners.create_refiner("greedy", settings)
    assert refiners.refiner_name(RenderSettings(reference=True)) == "exact"
    assert refiners.refiner_name(RenderSettings(block_cuts=True)) == "block"
    assert refiners.refiner_name(RenderSettings(block_cuts=False)) == "pixel"


@pytest.mark.parametrize("with_samples", [False, True])
@pytest.mark.parametrize("name", sorted(refiners.REFINERS))
@pytest.mark.parametrize("error", [0.02, 0.0])
def test_every_strategy_is_within_its_bound_of_the_exact_light(tile, name, error, with_samples):
    """with_samples: the points' samples given (each specular point in the
    next camera point's sample): secondary points refine against their
    pixel's estimate (pixel_threshold.py), their cut bounds still hold."""
    points, xy, setup, tracer, exact = tile
    assert (xy[:, 0] < 0).any() and (xy[:, 0] >= 0).any()   # specular and camera points both
    refiner = refiners.create_refiner(name, RenderSettings(error=error, max_cut=10 ** 7))
    sample = None
    if with_samples:
        sample = np.arange(len(xy))
        sample[xy[:, 0] < 0] += 1
    got = refiner.shade(points, xy, setup, tracer, sample)
    n = points.position.shape[0]
    assert got.radiance.shape == (n, 3) and got.cut_size.shape == got.error_bound.shape == (n,)
    lum = got.radiance @ np.array([0.2126, 0.7152, 0.0722])
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(got.error_bound > 0, got.error_bound / lum, 0.0)
    as_pixels = type("Result", (), {"radiance": got.radiance, "error_bound": relative})
    assert_within_cut_bound(as_pixels, type("Ref", (), {"radiance": exact}), name)
    if name == "exact" or error == 0.0:
        # no error allowed: the exact light (the same shading and shadow rays)
        np.testing.assert_allclose(got.radiance, exact, rtol=1e-5, atol=1e-6 * exact.max())
    else:
        assert got.cut_size.mean() < 0.5 * setup.scene.n_lights   # (a cut, not every light)
    if name == "block":
        assert got.block_size is not None and got.block_size.max() > 1
        assert np.all(got.block_size[xy[:, 0] < 0] == 1)
