"""Fault injection on the core: a disk that fills up during the write, an
unwritable or wrong output path, damaged cache entries, a failing render in
the worker pool, damaged scene files. Each test asserts the outcome: a clear
message (no traceback), the exit code, no partial file under a final name,
the previous output intact."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import numpy as np
import pytest

from lightcuts_core import testscenes
from lightcuts_core.scene import save_scene

pytest.importorskip("OpenImageIO")


def core_cli(*args, fsize: int | None = None, env=None, timeout=300):
    """python -m lightcuts_core ARGS in a subprocess; fsize: the largest
    file it may write (RLIMIT_FSIZE, as `ulimit -f`: a disk that fills up)."""
    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    return subprocess.run([sys.executable, "-m", "lightcuts_core", *args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, env=env)


@pytest.fixture()
def scene_file(tmp_path):
    path = tmp_path / "tiny.npz"
    save_scene(str(path), testscenes.tiny_scene(24, 18))
    return str(path)


def _leftovers(folder):
    return sorted(n for n in os.listdir(folder) if ".tmp-" in n or n.startswith(".lightcuts-probe"))


def _render_args(scene_file, out, *extra):
    return ["render", scene_file, "-o", str(out), "--quiet", "--no-visibility-grid", "--no-processes",
            "--threads", "1", *extra]


# -- outputs -----------------------------------------------------------------

def test_disk_full_during_write_keeps_the_previous_files(scene_file, tmp_path):
    out = tmp_path / "img.exr"
    png = tmp_path / "img.png"
    first = core_cli(*_render_args(scene_file, out))
    assert first.returncode == 0, first.stderr
    before = out.read_bytes(), png.read_bytes()
    # A bigger image than the file size limit allows (the previous one is small).
    proc = core_cli(*_render_args(scene_file, out, "--width", "160", "--height", "120"), fsize=8000)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert "cannot write" in proc.stderr and str(out) in proc.stderr
    assert (out.read_bytes(), png.read_bytes()) == before  # the previous output intact
    assert _leftovers(tmp_path) == []


def test_write_verified_then_renamed(scene_file, tmp_path):
    from lightcuts_core.output import read_exr
    out = tmp_path / "sub" / "img.exr"
    proc = core_cli(*_render_args(scene_file, out))
    assert proc.returncode == 0, proc.stderr
    channels = read_exr(out)
    assert channels["R"].shape == (18, 24) and "ErrorBound" in channels
    assert oct(out.stat().st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode
    assert _leftovers(out.parent) == []


@pytest.mark.parametrize("case", ["folder", "extension", "readonly", "unwritable", "parent_is_file"])
def test_output_path_errors_before_rendering(scene_file, tmp_path, case):
    if case == "folder":
        out = tmp_path / "adir.exr"
        out.mkdir()
        expect = "is a folder"
    elif case == "extension":
        out = tmp_path / "img.jpeg"
        expect = "unknown output extension"
    elif case == "readonly":
        if os.geteuid() == 0:
            pytest.skip("root writes into read-only folders")
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        out = ro / "img.exr"
        expect = "cannot write in this folder"
    elif case == "unwritable":  # (even for root)
        if not os.path.isdir("/proc/self"):
            pytest.skip("needs /proc")
        out = "/proc/self/img.exr"
        expect = "cannot write in this folder"
    else:
        (tmp_path / "file").write_text("x")
        out = tmp_path / "file" / "img.exr"
        expect = "not a folder"
    # A scene too big to render quickly: the error must come before rendering.
    proc = core_cli(*_render_args(scene_file, out, "--width", "4000", "--height", "3000"), timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert expect in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1  # one line


def test_error_bound_pass_is_capped_and_finite(tmp_path):
    from lightcuts_core.output import ERROR_BOUND_CAP, read_exr, write_exr
    from lightcuts_core.render import RenderResult
    h, w = 4, 5
    err = np.zeros((h, w), np.float32)
    err[0, 0], err[1, 1], err[2, 2] = np.inf, np.nan, 3.0
    z = np.zeros((h, w), np.float32)
    result = RenderResult(np.zeros((h, w, 3), np.float32), z, z, z, err, {})
    write_exr(tmp_path / "e.exr", result)
    got = read_exr(tmp_path / "e.exr")["ErrorBound"]
    assert np.all(np.isfinite(got))
    assert got[0, 0] == ERROR_BOUND_CAP and got[1, 1] == ERROR_BOUND_CAP and got[2, 2] == 3.0
