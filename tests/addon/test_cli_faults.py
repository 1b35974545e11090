"""Fault injection on ``lightcuts-render``: a disk that fills up during the
write, a bad output folder, Ctrl-C / SIGTERM during a batch, bad arguments.
Each test asserts the outcome: one clear message (no traceback), the exit
code, no partial file under a final name, the previous output intact."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time

import bpy
import numpy as np
import pytest

from blender_scenes import basic_scene
from test_cli import cli_command

pytest.importorskip("lightcuts_core.render")
oiio = pytest.importorskip("OpenImageIO")


@pytest.fixture
def blend_file(empty_scene, tmp_path):
    _, box = basic_scene(empty_scene)
    path = tmp_path / "faults.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def run_cli(*args, fsize=None, timeout=300, **kw):
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return subprocess.run(cli_command() + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, **kw)


def _leftovers(folder):
    return sorted(n for n in os.listdir(folder) if ".tmp-" in n or n.startswith(".lightcuts-probe"))


def test_disk_full_is_a_failure_and_keeps_the_previous_files(blend_file, tmp_path):
    out = tmp_path / "out"
    first = run_cli(blend_file, "-o", out, "--threads", "1", "--visibility-grid", "off")
    assert first.returncode == 0, first.stdout + first.stderr
    exr, png = out / "faults_0001.exr", out / "faults_0001.png"
    before = exr.read_bytes(), png.read_bytes()
    # 8x the pixels: the EXR no longer fits in the file size limit.
    proc = run_cli(blend_file, "-o", out, "--threads", "1", "--visibility-grid", "off",
                   "--resolution-percentage", "800", fsize=60_000)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert "cannot write" in proc.stderr and str(exr) in proc.stderr
    assert not any(line.startswith("frame 1: ") and "FAILED" not in line for line in proc.stdout.splitlines())
    assert (exr.read_bytes(), png.read_bytes()) == before
    assert _leftovers(out) == []


@pytest.mark.parametrize("case", ["file", "unwritable"])
def test_bad_output_folder_before_rendering(blend_file, tmp_path, case):
    if case == "file":
        out = tmp_path / "a_file"
        out.write_text("x")
    else:
        out = "/proc/self/lightcuts_out"
    proc = run_cli(blend_file, "-o", out, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "lightcuts-render: error: -o:" in proc.stderr and "Traceback" not in proc.stderr
    assert not any(line.startswith("frame ") for line in proc.stdout.splitlines())


def test_error_bound_pass_is_finite():
    from lightcuts_addon.passes import pass_pixels
    from lightcuts_core.output import ERROR_BOUND_CAP
    from lightcuts_core.render import RenderResult, RenderStats
    err = np.float32([[np.inf, np.nan], [2.0, 0.0]])
    z = np.zeros((2, 2), np.float32)
    result = RenderResult(np.zeros((2, 2, 3), np.float32), z, z, z, err, RenderStats())
    got = pass_pixels(result, "Error Bound")
    assert np.all(np.isfinite(got))
    assert sorted(got.tolist()) == [0.0, 2.0, ERROR_BOUND_CAP, ERROR_BOUND_CAP]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_stops_the_batch_without_partial_files(blend_file, tmp_path, sig, code):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or
    SIGTERM during the second of 3 frames: exit 130 / 143, one line on
    stderr, frame 1 written, no file under frame 2's or 3's name."""
    out = tmp_path / "out"
    proc = subprocess.Popen(cli_command() + [str(blend_file), "-o", str(out), "--frames", "1-3",
                                             "--threads", "2", "--processes", "on", "--visibility-grid", "off",
                                             "--resolution-percentage", "800", "--spp", "8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        seen = []
        for line in proc.stdout:  # (Blender logs lines of its own)
            seen.append(line)
            if line.startswith("frame "):
                break
        assert seen[-1].startswith("frame 1: "), "".join(seen)  # frame 1 done: frame 2 starts now
        time.sleep(1.0)  # (frame 2's export and tiles under way)
        t0 = time.monotonic()
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        rest, err = proc.communicate(timeout=120)
        stopped_in = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == code, rest + err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and f"interrupted ({signal.Signals(sig).name}) at frame 2" in lines[0], err
    assert not any(l.startswith("frame 2: ") for l in rest.splitlines()), rest
    names = sorted(n for n in os.listdir(out))
    assert names == ["faults_0001.exr", "faults_0001.png"], names
    # (the tiles stop within ~1 s; the camera-ray phase before them is not
    # interruptible, hence the margin on a loaded machine)
    assert stopped_in < 60, stopped_in


@pytest.mark.parametrize("args, expect", [
    (["--frames", "2000000"], "outside Blender's frames"),
    (["--frames", "1-100000000"], "outside Blender's frames"),
    (["--frames", ""], "no frames given"),
    (["--frames", "x-3"], "not a frame number"),
    (["--threads", "-2"], "--threads: must lie in"),
    (["--spp", "0"], "--spp: must lie in"),
    (["--error", "nan"], "--error: must be a finite number"),
    (["--resolution-percentage", "0"], "--resolution-percentage: must lie in"),
])
def test_bad_arguments_are_clear_errors(blend_file, tmp_path, args, expect):
    proc = run_cli(blend_file, "-o", tmp_path / "out", *args, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert expect in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()  # refused before anything rendered or was created


def test_exr_settings_without_media_type():
    """Blender 4.2 / 4.5 have no ImageFormatSettings.media_type (before:
    AttributeError in lightcuts-render)."""
    from types import SimpleNamespace
    from lightcuts_addon.cli import _set_exr

    class Settings4x:  # (slots: setting media_type would fail as in bpy 4.2)
        __slots__ = ("file_format", "color_depth", "exr_codec")

    settings = Settings4x()
    _set_exr(SimpleNamespace(render=SimpleNamespace(image_settings=settings)))
    assert (settings.file_format, settings.color_depth, settings.exr_codec) == ('OPEN_EXR_MULTILAYER', '32', 'ZIP')
