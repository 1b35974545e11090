"""The inside split's rays merged back after their first hits
(lightcuts_core/specular.py: INSIDE_SPLIT_MERGE, _merge_inside_split; measured,
not the default: docs/MATERIALS.md, "Merging the split rays back"): the
rays continuing from a split ray's first hit go on with probability
1 / INSIDE_SPLIT and carry INSIDE_SPLIT x their weight (Arvo & Kirk 1990's
Russian roulette), so the expectation is that of every split ray going on
as a path, for about one path's cost below the split."""

import numpy as np
import pytest

from lightcuts_core import specular


def test_merge_keeps_the_expected_weight_of_the_split_rays_continuations():
    """Over 200,000 continued rays of split level 2 (the split rays' first
    hits): the kept weights' mean equals the weights' within 4 standard
    errors, the kept fraction is 1 / INSIDE_SPLIT within 4 standard
    errors, a kept ray carries INSIDE_SPLIT x its weight and a dropped one
    0, and all become level 3 (no split again); rays of the other levels
    are left as they are."""
    k = 200_000
    rng = np.random.default_rng(3)
    beta = rng.uniform(0.01, 0.2, (k, 3))
    parent = np.where(np.arange(k) % 5 == 0, 1, 2).astype(np.int8)      # a fifth not from a split ray
    split = parent.copy()
    path = specular._mix(np.arange(k, dtype=np.uint64), np.uint64(7))
    out = beta.copy()
    specular._merge_inside_split(parent, out, split, path)
    fresh, other = parent == 2, parent != 2
    np.testing.assert_array_equal(out[other], beta[other])
    np.testing.assert_array_equal(split[other], parent[other])
    assert np.all(split[fresh] == 3)
    n = specular.INSIDE_SPLIT
    kept = out[fresh, 0] > 0
    np.testing.assert_allclose(out[fresh][kept], n * beta[fresh][kept])
    p, m = 1 / n, int(fresh.sum())
    assert abs(kept.mean() - p) <= 4 * np.sqrt(p * (1 - p) / m), kept.mean()
    for c in range(3):
        d = out[fresh, c] - beta[fresh, c]
        assert abs(d.mean()) <= 4 * d.std() / np.sqrt(m), (c, d.mean(), d.std() / np.sqrt(m))


def _rough_pane(rough):
    """test_specular's glass slab (IOR 1.5) of roughness ``rough`` before
    its sunlit wall: refraction rays beyond the critical angle inside, whose
    glossy bounces there split."""
    from test_specular import _pane_scene, _rough_glass_program
    scene = _pane_scene(1.5)
    scene.mat_program = ("", _rough_glass_program((0.9, 1.0, 0.95), rough))
    return scene.validate()


@pytest.mark.parametrize("merged", [specular.MERGE_FIRST, specular.MERGE_EXIT])
def test_merged_split_renders_the_split_paths_image_for_fewer_points(merged, monkeypatch):
    """The rough pane (roughness 0.6, 4 Glossy Samples, the exact
    reference's shading), seeds 0-7: the image's light with the split rays
    merged back (at their first hits, or at their first hits not near total
    internal reflection) equals that with every split ray going on, the seeds'
    paired differences' mean within 4 of its standard errors, for fewer
    secondary points at every seed; the test can see a bias of that size:
    dropping the split rays' continuations altogether changes the light by
    more than 8 of those standard errors."""
    from test_specular import render
    scene = _rough_pane(0.6)
    merge = specular._merge_inside_split

    def dropped(parent_split, beta, split, path):     # (the merged continuations lost: a biased merge)
        beta[parent_split == 2] = 0.0
        split[parent_split == 2] = 3

    light = {"paths": [], "merged": [], "dropped": []}
    points = {"paths": [], "merged": []}
    for seed in range(8):
        for how in light:
            monkeypatch.setattr(specular, "INSIDE_SPLIT_MERGE", specular.MERGE_NEVER if how == "paths" else merged)
            monkeypatch.setattr(specular, "_merge_inside_split", dropped if how == "dropped" else merge)
            res = render(scene, glossy_samples=4, seed=seed)
            light[how].append(float(res.radiance.astype(np.float64).sum()))
            if how in points:
                points[how].append(res.stats.secondary_points)
    paths, merged, lost = (np.array(light[h]) for h in ("paths", "merged", "dropped"))
    d = merged - paths
    se = d.std(ddof=1) / np.sqrt(d.size)
    assert abs(d.mean()) <= 4 * se, (d.mean(), se)
    assert (paths - lost).mean() > 8 * se, ((paths - lost).mean(), se)
    assert all(m < p for m, p in zip(points["merged"], points["paths"])), points
