"""The write audit of docs/RELIABILITY.md: output.copy_image, which the
reference scripts (tests/data/make_pano_refs.py, make_pass_refs.py) use
in place of shutil.copyfile to put the EXR Blender saved in a scratch
folder into tests/data: a truncated source (Blender's writer says 'Saved'
for one on a full disk) is a failure and the previous reference stays."""

import os

import numpy as np
import pytest

from lightcuts_core.output import OutputError, _oiio, copy_image


def _exr(path, value):
    oiio = _oiio()
    out = oiio.ImageOutput.create(str(path))
    assert out is not None
    out.open(str(path), oiio.ImageSpec(16, 8, 3, oiio.FLOAT))
    out.write_image(np.full((8, 16, 3), value, np.float32))
    out.close()


def test_a_good_copy_is_the_source(tmp_path):
    src, dst = tmp_path / "scratch.exr", tmp_path / "ref.exr"
    _exr(src, 0.5)
    _exr(dst, 0.25)
    copy_image(src, dst)
    assert dst.read_bytes() == src.read_bytes()
    assert sorted(os.listdir(tmp_path)) == ["ref.exr", "scratch.exr"]


@pytest.mark.parametrize("keep", [0.5, 0.0])
def test_a_truncated_source_fails_and_keeps_the_previous_file(tmp_path, keep):
    """The source cut to half (or empty): OutputError naming the target,
    the previous reference byte-identical, no temporary file left (before,
    shutil.copyfile: the broken file in place of the reference, no error)."""
    src, dst = tmp_path / "scratch.exr", tmp_path / "ref.exr"
    _exr(src, 0.5)
    data = src.read_bytes()
    src.write_bytes(data[:int(len(data) * keep)])
    _exr(dst, 0.25)
    before = dst.read_bytes()
    with pytest.raises(OutputError, match="cannot write .*ref.exr"):
        copy_image(src, dst)
    assert dst.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["ref.exr", "scratch.exr"]
