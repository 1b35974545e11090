"""Shadow rays in scenes with a few partly covering surfaces
(shadow.see_through_tracer): a blocked ray that crosses none of the
see-through triangles is blocked by an opaque one (V = 0) and skips the
walk through the layers (shadow.transmittance); the others walk as before.
The images equal those of walking every blocked ray, bit for bit, and
only the rays that cross the alpha card walk."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import shadow, testscenes
from lightcuts_core.render import Renderer, RenderSettings

CARD = testscenes._MAT["cabinet_blue"]      # (a material the partition room does not use)


def _card_room(kind: str, n_lights=300, width=48, height=36):
    """The partition room with its first partition (x = 2.8, the camera looks
    at it) made of CARD: alpha 0.5 ('alpha'), or its cover known per point
    only ('per_point': uniform_shadow NaN, its material evaluated at every
    crossing)."""
    scene = testscenes.partition_room(n_lights, width, height)
    n_shell = scene.n_triangles - 7 * 12
    t = np.arange(scene.n_triangles)
    first = (t >= n_shell) & (t < n_shell + 36)
    mat = scene.tri_material.copy()
    mat[first] = CARD
    alpha = np.ones(len(scene.mat_names), np.float32)
    alpha[CARD] = 0.5
    scene = dataclasses.replace(scene, tri_material=mat, mat_alpha=alpha).validate()
    if kind == "per_point":
        from lightcuts_core import surface
        factor = surface.uniform_shadow(scene).copy()
        factor[CARD] = np.nan
        scene._uniform_shadow = factor
    return scene, first


def _render(scene, **kw):
    renderer = Renderer(scene, threads=1)
    try:
        return renderer.render(RenderSettings(threads=1, processes=False, visibility_grid=False, **kw))
    finally:
        renderer.close()


@pytest.mark.parametrize("kind", ["alpha", "per_point"])
@pytest.mark.parametrize("reference", [False, True])
def test_only_the_rays_crossing_the_card_walk_and_the_image_is_unchanged(kind, reference, monkeypatch):
    scene, card = _card_room(kind)
    assert shadow.see_through_triangles(scene).sum() == card.sum()
    walked = []
    inner = shadow.transmittance

    def counting(scene_, tracer, origin, direction, tfar, offset_scale, *a, **k):
        # every walked ray: does it cross a card triangle within its length?
        from lightcuts_core.lightsets import subset_tracer
        crosses = subset_tracer(tracer, card).occluded(origin, direction, tfar)
        walked.append((len(origin), int(crosses.sum())))
        return inner(scene_, tracer, origin, direction, tfar, offset_scale, *a, **k)

    monkeypatch.setattr(shadow, "transmittance", counting)
    settings = dict(reference=True) if reference else dict(error=0.0)
    fast = _render(scene, **settings)
    fast_walked = list(walked)
    walked.clear()
    # the walk for every blocked ray (as before see_through_tracer)
    monkeypatch.setattr(shadow, "see_through_tracer", lambda sc, tracer: tracer)
    slow = _render(scene, **settings)
    np.testing.assert_array_equal(fast.radiance, slow.radiance)
    n_fast = sum(n for n, _ in fast_walked)
    n_slow = sum(n for n, _ in walked)
    # every walked ray crosses the card; the rays blocked by the walls and
    # the second partition alone (0.31 of the blocked at alpha) did not walk
    assert n_fast > 0 and all(n == c for n, c in fast_walked), fast_walked
    assert n_slow > 1.2 * n_fast, (n_slow, n_fast)
    # the card lets light through: the control that the walk matters
    opaque = dataclasses.replace(scene, mat_alpha=np.ones_like(scene.mat_alpha)).validate()
    assert _render(opaque, **settings).radiance.sum() < 0.99 * fast.radiance.sum()


def test_no_see_through_triangle_no_walk(monkeypatch):
    """A partly covering material no triangle uses: every blocked ray is
    blocked by an opaque surface, none walks."""
    scene = testscenes.partition_room(300, 32, 24)
    alpha = np.ones(len(scene.mat_names), np.float32)
    alpha[CARD] = 0.5
    scene = dataclasses.replace(scene, mat_alpha=alpha).validate()
    assert shadow.has_transparency(scene) and not shadow.see_through_triangles(scene).any()
    calls = []
    monkeypatch.setattr(shadow, "transmittance", lambda *a, **k: calls.append(1))
    res = _render(scene, error=0.0)
    want = _render(dataclasses.replace(scene, mat_alpha=np.ones_like(alpha)).validate(), error=0.0)
    assert not calls
    np.testing.assert_array_equal(res.radiance, want.radiance)
