"""The progressive session (lightcuts_core/progressive.py) and the camera
given as viewport matrices (camera.matrix_rays), built from plain scenes."""

import dataclasses
import math
import time

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.camera import generate_rays, look_at, matrix_rays
from lightcuts_core import progressive
from lightcuts_core.lightforest import LightForest
from lightcuts_core.progressive import ProgressiveSession, first_pass_settings, pass_camera, pass_strides
from lightcuts_core.render import RenderSettings, Renderer, render
from lightcuts_core.scene import Scene, SceneError, load_scene, save_scene

SETTINGS = RenderSettings(processes=False, tile_size=16, visibility_grid=False, threads=2)


def perspective_window(scene: Scene) -> np.ndarray:
    """The window (view -> clip) matrix of the scene's fov/shift camera,
    written from the camera's definition (docs/ARCHITECTURE.md)."""
    d = max(scene.width, scene.height)
    t = math.tan(0.5 * scene.camera_fov)
    tx, ty = t * scene.width / d, t * scene.height / d       # half extents at z = -1
    cx, cy = 2 * t * scene.camera_shift[0], 2 * t * scene.camera_shift[1]
    n, f = scene.clip_start, scene.clip_end
    p = np.zeros((4, 4))
    p[0, 0], p[0, 2] = 1 / tx, cx / tx
    p[1, 1], p[1, 2] = 1 / ty, cy / ty
    p[2, 2], p[2, 3] = -(f + n) / (f - n), -2 * f * n / (f - n)
    p[3, 2] = -1
    return p


def ortho_window(scene: Scene) -> np.ndarray:
    d = max(scene.width, scene.height)
    hx = 0.5 * scene.camera_ortho_scale * scene.width / d
    hy = 0.5 * scene.camera_ortho_scale * scene.height / d
    cx, cy = scene.camera_ortho_scale * scene.camera_shift
    n, f = scene.clip_start, scene.clip_end
    p = np.eye(4)
    p[0, 0], p[0, 3] = 1 / hx, -cx / hx
    p[1, 1], p[1, 3] = 1 / hy, -cy / hy
    p[2, 2], p[2, 3] = -2 / (f - n), -(f + n) / (f - n)
    return p


def _pixels(scene):
    ys, xs = np.divmod(np.arange(scene.width * scene.height), scene.width)
    return xs + 0.5, ys + 0.5


@pytest.mark.parametrize("shift", [(0.0, 0.0), (0.12, -0.07)])
def test_matrix_camera_equals_fov_camera(shift):
    scene = testscenes.room_with_point_lights(20, 40, 30)
    scene.camera_shift = np.array(shift)
    px, py = _pixels(scene)
    o_ref, d_ref = generate_rays(scene, px, py)
    view = np.linalg.inv(scene.camera_to_world)
    o, d = matrix_rays(view, perspective_window(scene), scene.width, scene.height, px, py)
    np.testing.assert_allclose(d, d_ref, atol=2e-6)
    np.testing.assert_allclose(o, o_ref, atol=1e-5)


def test_matrix_camera_ortho_equals_fov_camera():
    scene = testscenes.room_with_point_lights(20, 40, 30)
    scene.camera_type, scene.camera_ortho_scale = "ORTHO", 5.0
    scene.camera_shift = np.array([0.05, 0.1])
    scene.clip_start, scene.clip_end = 0.0, 50.0
    px, py = _pixels(scene)
    o_ref, d_ref = generate_rays(scene, px, py)
    o, d = matrix_rays(np.linalg.inv(scene.camera_to_world), ortho_window(scene), scene.width,
                       scene.height, px, py)
    np.testing.assert_allclose(d, d_ref, atol=1e-6)
    # the same lines (the core's origin is the eye plane, this one the near plane)
    off = (o - o_ref).astype(np.float64)
    perp = off - (off * d_ref).sum(1, keepdims=True) * d_ref
    assert np.abs(perp).max() < 1e-5


def test_matrix_camera_renders_like_fov_camera():
    scene = testscenes.room_with_point_lights(30, 32, 24)
    ref = render(scene, SETTINGS)
    m = dataclasses.replace(scene, camera_view_matrix=np.linalg.inv(scene.camera_to_world),
                            camera_window_matrix=perspective_window(scene))
    got = render(m, SETTINGS)
    np.testing.assert_allclose(got.radiance, ref.radiance, rtol=1e-4, atol=1e-5)


def test_camera_matrices_validated_and_saved(tmp_path):
    scene = testscenes.tiny_scene()
    with pytest.raises(SceneError, match="both"):
        dataclasses.replace(scene, camera_view_matrix=np.eye(4)).validate()
    with pytest.raises(SceneError, match="camera_type"):
        dataclasses.replace(scene, camera_view_matrix=np.eye(4), camera_window_matrix=np.eye(4)).validate()
    with pytest.raises(SceneError, match="non-finite"):
        bad = np.eye(4)
        bad[0, 0] = np.nan
        dataclasses.replace(scene, camera_view_matrix=bad, camera_window_matrix=np.eye(4),
                            camera_type="ORTHO").validate()
    good = dataclasses.replace(scene, camera_view_matrix=np.linalg.inv(scene.camera_to_world),
                               camera_window_matrix=perspective_window(scene)).validate()
    save_scene(tmp_path / "m.npz", good)
    back = load_scene(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.camera_window_matrix, good.camera_window_matrix)
    save_scene(tmp_path / "plain.npz", scene)
    assert load_scene(tmp_path / "plain.npz").camera_window_matrix is None


# -- the progressive session ---------------------------------------------------
@pytest.fixture
def room():
    return testscenes.room_with_point_lights(40, 48, 36, seed=3)


def _collect(session_kwargs, scene):
    passes = []
    s = ProgressiveSession(scene, SETTINGS, on_pass=passes.append, **session_kwargs)
    return s, passes


def test_passes_coarse_to_fine_final_equals_render(room):
    session, passes = _collect({"strides": (8, 4, 2, 1)}, room)
    session.start()
    try:
        final = session.wait(timeout=120)
    finally:
        assert session.stop(timeout=5)
    assert session.error is None and final is not None
    assert [p.stride for p in passes] == [8, 4, 2, 1]
    assert [p.image.shape[:2] for p in passes] == [(5, 6), (9, 12), (18, 24), (36, 48)]
    assert passes[0].index == 0 and final.final and final.seconds > passes[0].seconds
    ref = render(room, dataclasses.replace(SETTINGS, visibility_grid=False))
    np.testing.assert_array_equal(final.image[..., :3], ref.radiance)
    np.testing.assert_array_equal(final.image[..., 3], ref.alpha)
    # each pass is the exact image of its coarser view (the first with the
    # first pass's cheaper settings) ...
    first = first_pass_settings(SETTINGS, progressive.FIRST_PASS_ERROR, progressive.FIRST_PASS_MAX_CUT)
    assert first.error == pytest.approx(0.2) and first.max_cut == 64 and not first.block_cuts
    assert first.glossy_samples == 0
    for p in passes[:-1]:
        coarse = render(pass_camera(room, p.stride), first if p.index == 0 else SETTINGS)
        np.testing.assert_allclose(p.image[..., :3], coarse.radiance, rtol=1e-5, atol=1e-7)
    # ... and each comes closer to the final image (shown scaled up to the view)
    lum = lambda img: img[..., :3] @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    ys, xs = np.mgrid[0:36, 0:48]
    errors = []
    for p in passes:
        h, w = p.image.shape[:2]
        up = lum(p.image)[(ys * h) // 36, (xs * w) // 48]
        errors.append(np.abs(up - lum(final.image)).mean())
    assert errors[-1] == 0 and all(a > b for a, b in zip(errors, errors[1:])), errors


def test_light_move_restarts_without_bvh(room):
    session, passes = _collect({"strides": (4, 1)}, room)
    session.start()
    try:
        assert session.wait(timeout=120) is not None
        moved = dataclasses.replace(room, omni_position=room.omni_position + np.float32([0.3, -0.2, 0.0]))
        session.update_scene(moved)
        final = session.wait(timeout=120)
        assert final is not None and final.generation == 1
        # the first pass refined the refitted forest, the others a new one
        assert session.stats.forest_refits == 1
        assert session.stats.bvh_builds == 1 and session.stats.forest_builds == 2
        np.testing.assert_array_equal(final.image[..., :3], render(moved, SETTINGS).radiance)
        # a material edit: neither the BVH nor the forest is rebuilt
        painted = dataclasses.replace(moved, mat_diffuse=moved.mat_diffuse[::-1].copy())
        session.update_scene(painted)
        final = session.wait(timeout=120)
        assert session.stats.bvh_builds == 1 and session.stats.forest_builds == 2
        np.testing.assert_array_equal(final.image[..., :3], render(painted, SETTINGS).radiance)
        # geometry: a new BVH
        lifted = dataclasses.replace(painted, tri_vertices=painted.tri_vertices + np.float32(0.05))
        session.update_scene(lifted, geometry=True)
        final = session.wait(timeout=120)
        assert session.stats.bvh_builds == 2
        np.testing.assert_array_equal(final.image[..., :3], render(lifted, SETTINGS).radiance)
    finally:
        assert session.stop(timeout=5)
    assert session.error is None
    # the first pass after every change is the coarse one
    starts = [p.stride for p in passes if p.index == 0]
    assert starts == [4, 4, 4, 4]


def test_camera_change_restarts(room):
    session, passes = _collect({"strides": (4, 1)}, room)
    session.start()
    try:
        assert session.wait(timeout=120) is not None
        other = dataclasses.replace(room, camera_to_world=look_at((1.0, 1.0, 1.6), (6.0, 4.0, 1.0)),
                                    width=40, height=30)
        session.set_camera(other)
        final = session.wait(timeout=120)
        assert final.image.shape[:2] == (30, 40)
        np.testing.assert_array_equal(final.image[..., :3], render(other, SETTINGS).radiance)
        assert session.stats.bvh_builds == 1 and session.stats.forest_builds == 1
    finally:
        assert session.stop(timeout=5)


class _CountingTracer:
    """A Tracer recording when each of its ray batches starts."""

    def __init__(self, tracer):
        self._tracer, self.starts = tracer, []

    def intersect(self, *args, **kwargs):
        self.starts.append(time.perf_counter())
        return self._tracer.intersect(*args, **kwargs)

    def occluded(self, *args, **kwargs):
        self.starts.append(time.perf_counter())
        return self._tracer.occluded(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._tracer, name)


def test_stop_within_a_ray_batch():
    """A stop ends the session at the running tiles' next ray batch: no
    batch starts after the stop request but those already checked (at most
    one per thread), whatever the machine's load; the stop's time is a
    benchmark figure (tools/bench/bench_viewport.py --stop)."""
    big = testscenes.room_with_point_lights(200, 320, 240)
    tracers = []

    def factory(*args, **kwargs):
        r = Renderer(*args, **kwargs)
        r.tracer = _CountingTracer(r.tracer)
        tracers.append(r.tracer)
        return r

    session = ProgressiveSession(big, SETTINGS, strides=(16, 1), renderer_factory=factory).start()
    first = session.wait(lambda p: True, timeout=120)
    assert first is not None and first.stride == 16
    n0 = len(tracers[0].starts)
    deadline = time.monotonic() + 60   # inside the full-resolution pass's tiles
    while len(tracers[0].starts) < n0 + 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert session.alive and session.latest.stride == 16
    t_stop = time.perf_counter()
    assert session.stop(timeout=60)
    late = [t for t in tracers[0].starts if t > t_stop]
    assert len(late) <= SETTINGS.threads, late
    assert session.error is None and session.stats.passes == 1   # (the full pass alone: > 10 s)


def test_change_while_rendering_cancels_the_pass():
    big = testscenes.room_with_point_lights(100, 240, 180)
    session = ProgressiveSession(big, SETTINGS, strides=(16, 1)).start()
    try:
        assert session.wait(lambda p: True, timeout=120) is not None
        time.sleep(0.1)
        t0 = time.perf_counter()
        session.set_camera(pass_camera(big, 8))  # a small view: its passes come fast
        first = session.wait(lambda p: p.generation == 1, timeout=60)
        assert first is not None and first.stride == 16
        # (the old full-resolution pass alone takes > 10 s on a loaded machine)
        assert time.perf_counter() - t0 < 5.0
        assert session.stats.passes == 2  # the old full-resolution pass never finished
    finally:
        assert session.stop(timeout=5)


def test_first_pass_stride_follows_the_view_size():
    assert pass_strides((16, 4, 1), 960, 540, 1024) == (32, 4, 1)    # 30 x 17 pixels
    assert pass_strides((16, 4, 1), 480, 270, 1024) == (16, 4, 1)    # 30 x 17
    assert pass_strides((8, 4, 2, 1), 48, 36, 1024) == (8, 4, 2, 1)
    assert pass_strides((2, 1), 4000, 4000, 1024) == (128, 1)
    assert pass_strides((16, 4, 1), 960, 540, None) == (16, 4, 1)
    assert pass_strides((1,), 960, 540, 1024) == (1,)


@pytest.mark.parametrize("make", [
    lambda: testscenes.room_with_point_lights(60, 24, 18, seed=5),
    lambda: testscenes.room_with_mixed_lights(40, 40, 8, 16, 24, 18)])
def test_refitted_forest_bounds_the_moved_lights(make):
    """LightForest.refit: every node's box and cone hold its moved lights,
    and Lightcuts on it at error 0 equals the exact reference."""
    scene = make()
    rng = np.random.default_rng(2)
    forest = LightForest.build(scene)
    moved = dataclasses.replace(
        scene, omni_position=(scene.omni_position + rng.uniform(-0.4, 0.4, scene.omni_position.shape)
                              ).astype(np.float32),
        oriented_position=(scene.oriented_position + rng.uniform(-0.4, 0.4, scene.oriented_position.shape)
                           ).astype(np.float32))
    refit = forest.refit(moved)
    assert refit is not None
    np.testing.assert_array_equal(refit.rep, forest.rep)
    # every light lies in the box (and cone) of each node above it
    kinds = [(moved.omni_position, None), (moved.oriented_position, moved.oriented_normal),
             (moved.directional_direction, None)]
    leaves = np.flatnonzero(refit.leaf)
    node = leaves.copy()
    pos = np.concatenate([kinds[k][0][r][None] for k, r in zip(refit.kind[leaves], refit.rep[leaves])])
    parent = np.full(refit.rep.shape[0], -1)
    internal = np.flatnonzero(~refit.leaf)
    parent[refit.shared[internal]] = internal
    parent[refit.other[internal]] = internal
    while (node >= 0).any():
        on = node >= 0
        assert np.all(refit.bbox_min[node[on]] <= pos[on]) and np.all(pos[on] <= refit.bbox_max[node[on]])
        ori = on & (refit.kind[np.maximum(node, 0)] == 1)
        if ori.any():
            nrm = np.concatenate([moved.oriented_normal[r][None] for r in refit.rep[leaves[ori]]])
            cos = (nrm * refit.cone_axis[node[ori]]).sum(1)
            assert np.all(cos >= refit.cone_cos[node[ori]] - 1e-6)
        node = np.where(on, parent[np.maximum(node, 0)], -1)
    r = Renderer(scene, threads=1)
    try:
        r.update_scene(moved, forest=refit)
        got = r.render(dataclasses.replace(SETTINGS, error=0.0, threads=1))
        ref = r.render(dataclasses.replace(SETTINGS, reference=True, threads=1))
    finally:
        r.close()
    np.testing.assert_allclose(got.radiance, ref.radiance, rtol=2e-4, atol=1e-6)
    # other intensities: no refit
    brighter = dataclasses.replace(moved, omni_intensity=moved.omni_intensity * np.float32(2))
    assert scene.n_omni == 0 or forest.refit(brighter) is None


def test_bad_strides():
    with pytest.raises(ValueError, match="end with 1"):
        ProgressiveSession(testscenes.tiny_scene(), SETTINGS, strides=(4, 2))


def test_error_in_thread_is_reported(room):
    def broken(*args, **kwargs):
        raise RuntimeError("no BVH today")
    session = ProgressiveSession(room, SETTINGS, renderer_factory=broken).start()
    assert session.wait(timeout=10) is None
    assert isinstance(session.error, RuntimeError)
    assert session.stop(timeout=5)
