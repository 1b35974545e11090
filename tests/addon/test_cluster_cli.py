"""lightcuts-render --scheduler: one frame's tiles and an animation's frames
on a local Dask cluster write the files of a local render, bit for bit."""

import os
import subprocess

import bpy
import numpy as np
import pytest

from blender_scenes import basic_scene
from test_cli import cli_command

pytest.importorskip("distributed", reason='dask.distributed is not installed: pip install '
                                          '"lightcuts-blender[cluster]" (make test installs it)')
oiio = pytest.importorskip("OpenImageIO")


@pytest.fixture
def blend_file(empty_scene, tmp_path):
    scene = empty_scene
    _, box = basic_scene(scene)
    box.keyframe_insert("location", frame=1)
    box.location.x = 1.5
    box.keyframe_insert("location", frame=2)
    path = tmp_path / "anim.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def _channels(path):
    """Every subimage's pixels of an EXR, by subimage."""
    inp = oiio.ImageInput.open(str(path))
    images, sub = [], 0
    while inp.seek_subimage(sub, 0):
        images.append((tuple(inp.spec().channelnames), inp.read_image(sub, 0, 0, inp.spec().nchannels, "float")))
        sub += 1
    inp.close()
    return images


def _run(blend, out, *flags):
    env = dict(os.environ, LIGHTCUTS_CACHE_DIR=str(out) + "-cache")
    proc = subprocess.run(cli_command() + [str(blend), "-o", str(out), "--error", "0.05", "--max-cut", "50",
                                           "--visibility-grid", "off", *flags],
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_frames_and_tiles_on_the_cluster_write_the_local_files(blend_file, tmp_path):
    local = tmp_path / "local"
    _run(blend_file, local, "--frames", "1-2", "--threads", "1")
    frames = tmp_path / "frames"          # two frames: each frame a task
    out = _run(blend_file, frames, "--frames", "1-2", "--scheduler", "local:2")
    assert len([l for l in out.splitlines() if l.startswith("frame ")]) == 2, out
    tiles = tmp_path / "tiles"            # one frame: its tiles are tasks
    _run(blend_file, tiles, "--frames", "2", "--scheduler", "local:2")
    for name, folder in [("anim_0001.exr", frames), ("anim_0002.exr", frames), ("anim_0002.exr", tiles)]:
        want, got = _channels(local / name), _channels(folder / name)
        assert [c for c, _ in want] == [c for c, _ in got]
        for (chans, a), (_, b) in zip(want, got):
            np.testing.assert_array_equal(a, b, err_msg=f"{folder.name}/{name} {chans}")
        assert (folder / name.replace(".exr", ".png")).read_bytes() == (local / name.replace(".exr", ".png")).read_bytes()
    assert not np.array_equal(_channels(local / "anim_0001.exr")[0][1], _channels(local / "anim_0002.exr")[0][1])


def test_bad_scheduler_is_a_clear_error(blend_file, tmp_path):
    proc = subprocess.run(cli_command() + [str(blend_file), "-o", str(tmp_path / "o"), "--scheduler", "nowhere"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "expected tcp://HOST:PORT or local:N" in proc.stderr, proc.stderr


def test_motion_blurred_frames_render_one_by_one_with_tiles_on_the_cluster(empty_scene, tmp_path):
    """A frame task holds one scene: with motion blur the frames are
    exported here at their shutter times (export/motion.py) and their tiles
    go to the cluster; the files equal a local render's."""
    scene = empty_scene
    _, box = basic_scene(scene)
    box.keyframe_insert("location", frame=1)
    box.location.x = 1.5
    box.keyframe_insert("location", frame=2)
    scene.render.use_motion_blur = True
    scene.lightcuts.motion_steps = 2
    blend = tmp_path / "blur.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    local = tmp_path / "local"
    _run(blend, local, "--frames", "1-2", "--threads", "1")
    remote = tmp_path / "remote"
    out = _run(blend, remote, "--frames", "1-2", "--scheduler", "local:2")
    assert "Motion blur: the frames render one after another" in out, out
    for name in ("blur_0001.exr", "blur_0002.exr"):
        for (chans, a), (_, b) in zip(_channels(local / name), _channels(remote / name)):
            np.testing.assert_array_equal(a, b, err_msg=f"{name} {chans}")
