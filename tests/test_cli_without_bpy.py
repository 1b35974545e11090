"""lightcuts-render where the bpy module is not installed: one line naming
what to install and exit code 2 (bad setup, as bad arguments), no
traceback; --help still works. bpy is hidden from the child process by a
sitecustomize whose import hook raises ModuleNotFoundError for it."""

import os
import subprocess
import sys

import pytest

HIDE_BPY = '''
import sys

class _HideBpy:
    def find_spec(self, name, path=None, target=None):
        if name == "bpy" or name.startswith("bpy."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, _HideBpy())
'''


def _run(tmp_path, *args):
    (tmp_path / "sitecustomize.py").write_text(HIDE_BPY)
    paths = [str(tmp_path)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    exe = os.path.join(os.path.dirname(sys.executable), "lightcuts-render")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-c",
                                             "import sys; from lightcuts_addon.cli import main; sys.exit(main())"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)


def test_hook_hides_bpy(tmp_path):
    # (the check below means something only if the child really cannot import bpy)
    (tmp_path / "sitecustomize.py").write_text(HIDE_BPY)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, text=True, env=env,
                          timeout=60)
    assert proc.returncode != 0 and "No module named 'bpy'" in proc.stderr


def test_render_without_bpy_says_what_to_install(tmp_path):
    proc = _run(tmp_path, str(tmp_path / "scene.blend"), "-o", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith("lightcuts-render: error: the bpy module is not installed")
    assert "pip install bpy==5.0.1" in lines[0]
    assert not (tmp_path / "out").exists()


def test_help_without_bpy(tmp_path):
    proc = _run(tmp_path, "--help")
    assert proc.returncode == 0, proc.stderr
    assert "usage: lightcuts-render" in proc.stdout
