"""The core command line: python -m lightcuts_core render SCENE.npz -o OUT.exr."""

import os

import pytest

from lightcuts_core import testscenes
from lightcuts_core.cli import main
from lightcuts_core.scene import save_scene


@pytest.fixture()
def scene_file(tmp_path):
    path = tmp_path / "tiny.npz"
    save_scene(str(path), testscenes.tiny_scene(24, 18))
    return str(path)


def _render(scene_file, tmp_path, *flags):
    out = tmp_path / "out.exr"
    code = main(["render", scene_file, "-o", str(out), "--quiet", "--no-visibility-grid", *flags])
    return code, out


def test_defaults_block_cuts_on(scene_file, tmp_path, capsys):
    code, out = _render(scene_file, tmp_path)
    assert code == 0 and out.exists() and os.path.exists(str(out)[:-4] + ".png")
    assert "cut mean" in capsys.readouterr().out


def test_lower_bounds_alone_switch_to_per_pixel_cuts(scene_file, tmp_path):
    code, out = _render(scene_file, tmp_path, "--lower-bounds")
    assert code == 0 and out.exists()


def test_lower_bounds_with_block_cuts_is_a_clear_error(scene_file, tmp_path, capsys):
    code, out = _render(scene_file, tmp_path, "--lower-bounds", "--block-cuts")
    assert code == 2 and not out.exists()
    assert "block_cuts" in capsys.readouterr().err
