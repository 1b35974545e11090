"""tools/bench/gi.py's cached Cycles reference is keyed by the .blend's
content and the settings the render reads, not by the file's path or time:
an edited file (even one of the same size and time) is a new reference, a
copy elsewhere is the same one."""

import argparse
import os
import shutil

import pytest

pytest.importorskip("bpy")

from tools.bench import gi  # noqa: E402


def _args(blend, **kw):
    base = dict(blend=blend, scale=50, ref_samples=1024, bounces=4, diffuse=False, caustics="on",
                cache="/nonexistent-cache")
    base.update(kw)
    return argparse.Namespace(**base)


def test_key_follows_the_content_and_the_settings(tmp_path):
    blend = tmp_path / "a.blend"
    shutil.copyfile(gi.DEFAULT_BLEND, blend)
    key, path = gi.reference_key(_args(str(blend)), 0, 1024)
    st = os.stat(blend)
    # the same bytes elsewhere, at another time: the same reference
    other = tmp_path / "b.blend"
    shutil.copyfile(blend, other)
    os.utime(other, (st.st_atime + 100, st.st_mtime + 100))
    assert gi.reference_key(_args(str(other)), 0, 1024) == (key, path)
    # one byte changed, the size and the time kept: a new reference
    data = bytearray(blend.read_bytes())
    data[len(data) // 2] ^= 1
    blend.write_bytes(bytes(data))
    os.utime(blend, (st.st_atime, st.st_mtime))
    assert os.stat(blend).st_size == st.st_size
    assert gi.reference_key(_args(str(blend)), 0, 1024)[1] != path
    # each setting the render reads
    for change in (dict(scale=100), dict(bounces=2), dict(diffuse=True), dict(caustics="off")):
        assert gi.reference_key(_args(str(other), **change), 0, 1024)[1] != path, change
    assert gi.reference_key(_args(str(other)), 3, 1024)[1] != path          # transparent bounces
    assert gi.reference_key(_args(str(other)), 0, 512)[1] != path           # samples
    assert gi.reference_key(_args(str(other)), 0, 1024, 3)[1] != path       # supersample
