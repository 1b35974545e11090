"""The visibility grid in scenes with partly transparent surfaces and glass:
only opaque surfaces block its rays (visgrid.grid_occluders), so a light
seen through an alpha card or a glass pane is never marked invisible, and
the render with the grid keeps plain Lightcuts' error against the exact
reference (the grid used to be switched off with a warning there)."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import lightsets, surface, testscenes
from lightcuts_core.lightforest import LightForest
from lightcuts_core.raytrace import Tracer
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.visgrid import ForestLayout, VisibilityGrid, grid_occluders, opaque_materials

LUM = np.array([0.2126, 0.7152, 0.0722])
CARD = testscenes._MAT["cabinet_blue"]      # (a material the partition room does not use)
SECTION_1_X = 2.70                          # cells below this x lie in the camera's section
SECTION_2_X = (2.90, 5.30)                  # lights between the partitions


def _first_partition(scene) -> np.ndarray:
    """(T,) bool: the triangles of the first partition (x = 2.8, its
    doorway's two walls and lintel: the first 3 boxes after the shell)."""
    n_shell = scene.n_triangles - 7 * 12
    t = np.arange(scene.n_triangles)
    return (t >= n_shell) & (t < n_shell + 36)


def _with_card(scene, kind: str):
    """The partition room with its first partition made of CARD: 'opaque'
    (alpha 1), 'alpha' (alpha 0.5: an alpha card, shadow rays go through
    dimmed) or 'glass' (transmission 1)."""
    mat = scene.tri_material.copy()
    mat[_first_partition(scene)] = CARD
    alpha = np.ones(len(scene.mat_names), np.float32)
    transmission = np.zeros((len(scene.mat_names), 3), np.float32)
    if kind == "alpha":
        alpha[CARD] = 0.5
    elif kind == "glass":
        transmission[CARD] = 1.0
    return dataclasses.replace(scene, tri_material=mat, mat_alpha=alpha, mat_transmission=transmission).validate()


def test_only_opaque_materials_block_the_grid():
    scene = testscenes.partition_room(50, 16, 12)
    assert grid_occluders(scene).all()
    for kind in ("alpha", "glass"):
        card = _with_card(scene, kind)
        occ = grid_occluders(card)
        assert not occ[_first_partition(card)].any() and occ[~_first_partition(card)].all(), kind
    # a mirror blocks shadow rays everywhere: it stays an occluder
    mirror = _with_card(scene, "opaque")
    mirror.mat_specular = mirror.mat_specular.copy()
    mirror.mat_specular[CARD] = 1.0
    mirror.mat_exponent = mirror.mat_exponent.copy()
    mirror.mat_exponent[CARD] = 1e6
    assert surface.uniform_shadow(mirror)[CARD] == 0 and opaque_materials(mirror)[CARD]


def test_cover_evaluated_per_point_does_not_block(monkeypatch):
    """A material whose cover is known only per point (an image's alpha:
    surface.uniform_shadow gives NaN) may let light through somewhere."""
    scene = _with_card(testscenes.partition_room(50, 16, 12), "opaque")
    factor = surface.uniform_shadow(scene).copy()
    factor[CARD] = np.nan
    scene._uniform_shadow = factor
    assert not opaque_materials(scene)[CARD] and opaque_materials(scene).sum() == len(scene.mat_names) - 1


def test_no_fallback_for_transparency():
    scene = _with_card(testscenes.partition_room(50, 16, 12), "alpha")
    assert lightsets.grid_limit(scene) is None


@pytest.fixture(scope="module")
def rooms():
    """The partition room (2000 lights) with its first partition opaque,
    an alpha card and a glass pane: (scene, forest, whole grid) each."""
    base = testscenes.partition_room(2000, 32, 24)
    out = {}
    for kind in ("opaque", "alpha", "glass"):
        scene = _with_card(base, kind)
        forest = LightForest.build(scene)
        tracer = Tracer(scene.tri_vertices)
        out[kind] = scene, forest, VisibilityGrid.build(scene, forest, tracer, max_depth=5)
        tracer.close()
    return out


def _section_marks(scene, forest, grid):
    """(marks of nodes whose lights all lie between the partitions, from
    the cells that lie wholly in the camera's section; how many such
    pairs)."""
    layout = ForestLayout.of(forest)
    x = scene.omni_position[forest.rep[layout.leaf_node], 0]          # (n_leaves,) depth-first
    starts, counts = layout.start[grid.tested_nodes], layout.count[grid.tested_nodes]
    lo_x = np.array([x[s:s + c].min() for s, c in zip(starts, counts)])   # (N_t,) (a test: a loop)
    hi_x = np.array([x[s:s + c].max() for s, c in zip(starts, counts)])
    behind = (lo_x > SECTION_2_X[0]) & (hi_x < SECTION_2_X[1])             # (N_t,)
    ix = grid.cell_flat % grid.resolution[0]
    cell_hi_x = grid.lo[0] + (ix + 1) * grid.cell_size[0]
    front = cell_hi_x < SECTION_1_X                                        # (C,)
    sub = grid.marks[np.ix_(front, behind)]
    return int(sub.sum()), int(sub.size)


def test_a_light_behind_an_alpha_card_or_glass_is_never_invisible(rooms):
    """From the camera's section the lights of the middle section are seen
    only through the first partition: opaque, the grid hides most of them
    (the control: the test can fail); an alpha card or a glass pane, none."""
    marked, pairs = _section_marks(*rooms["opaque"])
    assert pairs > 1000 and marked > 0.3 * pairs, (marked, pairs)
    for kind in ("alpha", "glass"):
        marked, pairs = _section_marks(*rooms[kind])
        assert pairs > 1000 and marked == 0, (kind, marked, pairs)
        # the second partition (opaque) still hides the far section
        assert rooms[kind][2].invisible_fraction > 0.1, kind


def test_cache_key_follows_the_cover():
    scene = testscenes.partition_room(50, 16, 12)
    forest = LightForest.build(scene)
    keys = {kind: VisibilityGrid.cache_key(_with_card(scene, kind), forest) for kind in ("opaque", "alpha")}
    assert keys["opaque"] != keys["alpha"]


@pytest.fixture(scope="module")
def card_room():
    """The partition room seen through its alpha card, with its exact
    reference and plain Lightcuts (no grid) at error 0.5%."""
    scene = _with_card(testscenes.partition_room(1000, 96, 72), "alpha")
    renderer = Renderer(scene, threads=2)
    ref = renderer.render(RenderSettings(reference=True, threads=2))
    plain = renderer.render(RenderSettings(error=0.005, threads=2, visibility_grid=False))
    yield renderer, ref, plain
    renderer.close()


@pytest.mark.parametrize("adaptive", [False, True], ids=["whole grid", "adaptive"])
def test_render_through_an_alpha_card_against_the_reference(tmp_path, card_room, adaptive, monkeypatch):
    """The camera looks through the alpha card into the middle section; the
    far section is behind an opaque partition. With the grid (no warning,
    it is used) the error against the exact reference is plain Lightcuts'
    (the same settings without the grid), and the cut falls."""
    from lightcuts_core import visgrid_frame
    # (at 96x72 the adaptive pilot finds too few of its cut blocks whole in
    # its cells and stops before its build: the gate off, so that the grid
    # this test is about is built)
    monkeypatch.setattr(visgrid_frame, "PILOT_MIN_INTERIOR_BLOCKS", 0)
    renderer, ref, plain = card_room
    grid = renderer.render(RenderSettings(error=0.005, threads=2, visibility_cache_dir=str(tmp_path),
                                          visibility_grid_adaptive=adaptive))
    assert grid.stats.visibility_grid and not any("visibility grid" in w for w in grid.warnings), grid.warnings
    lum_ref = ref.radiance @ LUM
    lit = lum_ref > 1e-3 * np.median(lum_ref[lum_ref > 0])

    def rel(res):
        return np.abs(res.radiance @ LUM - lum_ref)[lit] / lum_ref[lit]

    assert rel(grid).mean() <= 1.1 * rel(plain).mean() + 1e-4, (rel(grid).mean(), rel(plain).mean())
    assert np.percentile(rel(grid), 99) <= 1.1 * np.percentile(rel(plain), 99) + 1e-3
    assert (rel(grid) > 0.1).sum() <= (rel(plain) > 0.1).sum()
    assert grid.stats.cut_mean < plain.stats.cut_mean
