"""Motion blur (motion.py, camera.shutter_times): the shutter times as
Cycles places them, a moving scene rendered at K shutter times equal to
the mean of the exact references of its K stills, a static scene equal to
its still, the data passes and Cryptomatte ranks merged, cancel."""

import dataclasses

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.aovs import CRYPTO_LEVELS
from lightcuts_core.camera import look_at, shutter_times
from lightcuts_core.motion import MotionScene, merge_cryptomatte, nearest_step, render_motion
from lightcuts_core.render import RenderSettings, render
from lightcuts_core.scene import SceneError


def test_shutter_times_follow_cycles_positions():
    # 4 equal shares of a 0.5-frame exposure: their midpoints
    mid = np.array([0.0625, 0.1875, 0.3125, 0.4375])
    np.testing.assert_allclose(shutter_times(4, 0.5, "START"), mid)            # [frame, frame + s]
    np.testing.assert_allclose(shutter_times(4, 0.5, "CENTER"), mid - 0.25)    # [frame - s/2, frame + s/2]
    np.testing.assert_allclose(shutter_times(4, 0.5, "END"), mid - 0.5)        # [frame - s, frame]
    np.testing.assert_allclose(shutter_times(1, 2.0, "CENTER"), [0.0])
    np.testing.assert_allclose(shutter_times(3, 0.0, "START"), [0.0, 0.0, 0.0])


def test_shutter_curve_is_the_time_density():
    # density c(tau) = tau: CDF tau^2, so tau_k = sqrt((k + 1/2) / K)
    k = 8
    u = (np.arange(k) + 0.5) / k
    got = shutter_times(k, 1.0, "START", curve=np.linspace(0, 1, 5))
    np.testing.assert_allclose(got, np.sqrt(u), atol=1e-12)
    # a flat curve of any level is the default
    np.testing.assert_allclose(shutter_times(k, 1.0, "CENTER", curve=[0.3] * 7), shutter_times(k, 1.0, "CENTER"))
    # a trapezoid (Blender's curve presets): symmetric times, denser in the middle
    t = shutter_times(k, 1.0, "CENTER", curve=[0, 1, 1, 0])
    np.testing.assert_allclose(t, -t[::-1], atol=1e-12)
    assert np.all(np.diff(t)[k // 2 - 1:k // 2 + 1] < np.diff(shutter_times(k, 1.0, "CENTER"))[0])


@pytest.mark.parametrize("args,match", [((0, 0.5), "steps"), ((4, -1.0), "shutter"), ((4, float("nan")), "shutter"),
                                        ((4, 0.5, "MIDDLE"), "position")])
def test_bad_shutter_settings_are_clear_errors(args, match):
    with pytest.raises(ValueError, match=match):
        shutter_times(*args)
    with pytest.raises(ValueError, match="shutter curve"):
        shutter_times(4, 0.5, "CENTER", curve=[0, 0, 0])


def _moved(scene, offset, light_offset=None, camera_offset=None):
    """The scene with the occluder (triangles 4, 5), the omni light and the
    camera translated."""
    off = np.float32(offset)
    tris = scene.tri_vertices.copy()
    tris[4:6] += off
    cam = scene.camera_to_world.copy()
    if camera_offset is not None:
        cam[:3, 3] += camera_offset
    omni = scene.omni_position + np.float32(light_offset if light_offset is not None else 0.0)
    return dataclasses.replace(scene, tri_vertices=tris, omni_position=omni, camera_to_world=cam).validate()


def _motion(k=6):
    base = testscenes.tiny_scene(40, 30)
    times = np.linspace(-0.25, 0.25, k)
    steps = [_moved(base, (2.4 * t, 0.0, 0.0), (0.0, 1.6 * t, 0.0), (0.8 * t, 0.0, 0.0)) for t in times]
    return MotionScene(steps, times, nearest_step(times))


def test_moving_scene_is_the_mean_of_its_stills_exact_references():
    motion = _motion()
    settings = RenderSettings(error=0.0, processes=False, threads=1)
    got = render_motion(motion, settings)
    # the exact reference of each still, averaged here
    refs = [render(s, RenderSettings(reference=True, processes=False, threads=1)) for s in motion.steps]
    want = np.mean([r.radiance.astype(np.float64) for r in refs], axis=0)
    np.testing.assert_allclose(got.radiance, want, rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(got.alpha, np.mean([r.alpha for r in refs], axis=0), atol=1e-6)
    assert got.stats.motion_steps == len(motion.steps)
    assert got.stats.samples == len(motion.steps) * 40 * 30
    # the blur is there: the still at the frame differs from the blurred image
    still = refs[motion.primary].radiance.astype(np.float64)
    assert np.abs(still - want).max() > 0.05 * want.max()


def test_static_steps_give_the_still():
    """spp = 6 over 3 times: each renders 2 of the still's 6 stratified
    pixel samples (dealt per pixel), so a scene that does not move gives the
    still of 6 samples."""
    scene = testscenes.tiny_scene(32, 24)
    settings = RenderSettings(processes=False, threads=1, spp=6, aovs=("normal", "crypto_object"))
    still = render(scene, settings)
    got = render_motion(MotionScene([scene] * 3, np.array([-0.1, 0.0, 0.1]), 1), settings)
    assert got.stats.samples == still.stats.samples == 6 * 32 * 24
    np.testing.assert_allclose(got.radiance, still.radiance, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(got.cut_size, still.cut_size, rtol=1e-6)
    np.testing.assert_allclose(got.aovs.normal, still.aovs.normal, atol=1e-6)
    np.testing.assert_allclose(got.aovs.crypto_object[..., 1::2], still.aovs.crypto_object[..., 1::2], atol=1e-6)
    np.testing.assert_array_equal(got.aovs.crypto_object[..., 0::2], still.aovs.crypto_object[..., 0::2])
    assert got.stats.shadow_rays == still.stats.shadow_rays
    # the pixel centre (spp = 1): the still at every time
    centre = render_motion(MotionScene([scene] * 2, np.array([-0.1, 0.1]), 0), RenderSettings(processes=False,
                                                                                               threads=1))
    np.testing.assert_allclose(centre.radiance, render(scene, RenderSettings(processes=False, threads=1)).radiance,
                               rtol=1e-6, atol=1e-7)


def test_pixel_samples_are_dealt_to_the_times():
    from lightcuts_core.camera import camera_samples, sample_offsets
    scene = testscenes.tiny_scene(8, 6)
    pattern = sample_offsets(8, 3, 5)
    parts = [camera_samples(scene, 8, 1, 3, 5, (k, 4))[0] for k in range(4)]
    assert all(p.shape == (5, 2, 2) for p in parts)
    got = np.sort(np.concatenate(parts, axis=1)[..., 0] * 10 + np.concatenate(parts, axis=1)[..., 1], axis=1)
    np.testing.assert_allclose(got, np.sort(pattern[..., 0] * 10 + pattern[..., 1], axis=1))
    # every time gets one sample when spp < K; the times' samples differ per pixel
    few = [camera_samples(scene, 3, 1, 0, 50, (k, 4))[0] for k in range(4)]
    assert all(p.shape == (50, 1, 2) for p in few)
    assert np.unique(np.floor(few[0][:, 0] * 2), axis=0).shape[0] > 1
    with pytest.raises(ValueError, match="motion_step"):
        RenderSettings(motion_step=(4, 4)).validate()


def test_first_sample_passes_come_from_the_step_at_the_frame():
    motion = _motion(3)
    settings = RenderSettings(processes=False, threads=1, aovs=("depth", "normal"))
    got = render_motion(motion, settings)
    stills = [render(s, settings) for s in motion.steps]
    np.testing.assert_array_equal(got.aovs.depth, stills[motion.primary].aovs.depth)
    np.testing.assert_allclose(got.aovs.normal, np.mean([s.aovs.normal for s in stills], axis=0), atol=1e-6)
    assert not np.array_equal(stills[0].aovs.depth, stills[2].aovs.depth)


def _ids(*names):
    return [np.float32(np.frombuffer(np.uint32(v).tobytes(), np.float32)[0]) for v in names]


def test_cryptomatte_ranks_are_summed_per_id_and_reranked():
    a, b, c = _ids(10, 20, 30)
    one = np.zeros((1, 2, 2 * CRYPTO_LEVELS), np.float32)
    two = np.zeros_like(one)
    one[0, 0, :4] = [a, 0.75, b, 0.25]
    two[0, 0, :4] = [c, 0.5, b, 0.5]
    one[0, 1, :2] = [a, 1.0]
    two[0, 1, :2] = [a, 1.0]
    out = merge_cryptomatte([one, two])
    # pixel 0: b 0.375, a 0.375, c 0.25 (tie a/b: the lower ID first)
    np.testing.assert_array_equal(out[0, 0, :6].view(np.uint32)[[0, 2, 4]], [10, 20, 30])
    np.testing.assert_allclose(out[0, 0, [1, 3, 5]], [0.375, 0.375, 0.25])
    np.testing.assert_allclose(out[0, 1, :2], [a, 1.0])
    assert not out[0, :, 6:].any()


def test_cancel_returns_the_finished_steps():
    motion = _motion(3)
    done_steps = []

    def progress(fraction, tile=None):
        if tile is not None:
            done_steps.append(fraction)

    def cancel():   # (polled while the second step renders)
        return len(done_steps) >= 1

    got = render_motion(motion, RenderSettings(processes=False, threads=1), progress=progress, cancel=cancel)
    assert got.cancelled
    first = render(motion.steps[0], RenderSettings(processes=False, threads=1))
    np.testing.assert_allclose(got.radiance, first.radiance, rtol=1e-6, atol=1e-7)


def test_the_light_forest_is_shared_while_the_lights_stand_still(monkeypatch):
    from lightcuts_core.lightforest import LightForest
    from lightcuts_core.motion import same_lights
    base = testscenes.tiny_scene(16, 12)
    held = [_moved(base, (0.1 * k, 0, 0)) for k in range(3)]          # the occluder moves, the lights not
    assert same_lights(held[0], held[2])
    moving = [_moved(base, (0, 0, 0), (0.1 * k, 0, 0)) for k in range(3)]
    assert not same_lights(moving[0], moving[1])
    builds = []
    real = LightForest.build
    monkeypatch.setattr(LightForest, "build", classmethod(lambda cls, *a, **kw: builds.append(1) or real(*a, **kw)))
    settings = RenderSettings(processes=False, threads=1, error=0.0)
    render_motion(MotionScene(held, np.zeros(3)), settings)
    assert len(builds) == 1
    got = render_motion(MotionScene(moving, np.zeros(3)), settings)
    assert len(builds) == 4
    want = np.mean([render(s, RenderSettings(reference=True, processes=False, threads=1)).radiance for s in moving],
                   axis=0)
    np.testing.assert_allclose(got.radiance, want, rtol=2e-5, atol=1e-6)


def test_bad_motion_scenes_are_clear_errors():
    scene = testscenes.tiny_scene(16, 12)
    with pytest.raises(SceneError, match="no shutter time"):
        MotionScene([], np.zeros(0)).validate()
    with pytest.raises(SceneError, match="times"):
        MotionScene([scene, scene], np.zeros(3)).validate()
    with pytest.raises(SceneError, match="16x12"):
        MotionScene([scene, testscenes.tiny_scene(8, 6)], np.zeros(2)).validate()


def test_a_region_renders_only_its_pixels_at_every_time():
    from lightcuts_core.camera import region_pixels
    motion = _motion(3)
    settings = RenderSettings(processes=False, threads=1, error=0.0)
    full = render_motion(motion, settings)
    region = region_pixels(5, 4, 21, 17)
    got = render_motion(motion, settings, pixels=region)
    assert got.stats.samples == 3 * len(region) and got.stats.pixels == len(region)
    np.testing.assert_allclose(got.radiance[4:17, 5:21], full.radiance[4:17, 5:21], rtol=1e-6, atol=1e-7)
    outside = np.ones(got.radiance.shape[:2], bool)
    outside[4:17, 5:21] = False
    assert not got.radiance[outside].any() and not got.cut_size[outside].any()


def test_one_error_floor_serves_every_time(monkeypatch):
    from lightcuts_core.render import Renderer
    calls = []
    real = Renderer.frame_error_floor

    def counted(self, *args, **kwargs):
        calls.append(1)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Renderer, "frame_error_floor", counted)
    motion = _motion(3)
    got = render_motion(motion, RenderSettings(processes=False, threads=1, error_floor=0.03))
    assert len(calls) == 1 and got.stats.error_floor_luminance > 0


def test_each_times_renderer_holds_shared_blocks_only_for_worker_processes(monkeypatch):
    """render_motion's Renderers are made as render()'s: the scene in shared
    blocks when the tiles may go to worker processes (scene_block.py), none
    in threads (a block would be a second copy of the step beside the
    caller's)."""
    from lightcuts_core import render as render_module, shared_arrays
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 1)   # (the tiny scene's arrays are small)
    made = []

    class Spy(render_module.Renderer):
        def render(self, settings, **kwargs):
            made.append((settings.processes, self._blocks.names()))
            return super().render(settings, **kwargs)

    monkeypatch.setattr(render_module, "Renderer", Spy)
    base = testscenes.tiny_scene(16, 12)
    steps = [_moved(base, (0.1 * k, 0, 0)) for k in range(2)]
    for processes in (False, True):
        render_motion(MotionScene(steps, np.zeros(2)),
                      RenderSettings(processes=processes, threads=2, visibility_grid=False))
    assert [p for p, _ in made] == [False, False, True, True]
    assert all(names == [] for p, names in made if not p)
    assert all(len(names) == 2 for p, names in made if p)


@pytest.mark.parametrize("processes", [True, False])
def test_given_up_steps_are_freed_as_they_render(monkeypatch, processes):
    """render_motion(give_up_scene=True) (the add-on's export): the steps
    are taken out of motion.steps; while step k renders, the Scene objects
    of steps 0..k and their own arrays (the moved vertices, the light's
    position) are freed (weak references dead: step k's arrays are the
    views of its Renderer's blocks, the earlier steps dropped with their
    closed blocks; in threads, no blocks, step k's are those rendered),
    those of the later steps alive; the image is the one of a render that
    keeps the steps."""
    import gc
    import weakref

    from lightcuts_core import shared_arrays
    monkeypatch.setattr(shared_arrays, "SHARED_MIN_BYTES", 64)    # (the tiny scene's arrays are small)
    settings = RenderSettings(processes=processes, threads=2, visibility_grid=False, error=0.0)
    expected = render_motion(_motion(4), settings)
    motion = _motion(4)
    refs = [(weakref.ref(s), weakref.ref(s.tri_vertices), weakref.ref(s.omni_position)) for s in motion.steps]
    during = []

    def progress(fraction, tile=None):
        if tile is None:
            gc.collect()
            during.append((max(int(np.ceil(fraction * 4 - 1e-9)) - 1, 0),    # (the step: (k + f) / 4, 0 < f <= 1)
                           [i for i, r in enumerate(refs) if any(x() is not None for x in r)]))

    got = render_motion(motion, settings, progress=progress, give_up_scene=True)
    assert motion.steps == []
    assert {k for k, _ in during} == {0, 1, 2, 3}
    for k, alive in during:
        # (in threads there are no blocks: the Renderer renders step k's own arrays)
        assert alive == list(range(k + 1 if processes else k, 4)), (k, alive)
    for name in ("radiance", "alpha", "cut_size"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
    kept = _motion(4)
    render_motion(kept, settings)
    assert len(kept.steps) == 4 and all(s.tri_vertices.flags.writeable for s in kept.steps)
