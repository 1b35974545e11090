"""UDIM images (issue 13): an Image Texture of a tiled image reads each
UV's tile, 1001 + int(u) + 10 int(v), from the tile's file, and a UV in no
tile is Cycles' missing-texture magenta; against Cycles 5.0.1
(tests/addon/texture_scenes.py ``udim``, reference
tests/data/cycles_tex_udim.exr by tests/data/make_texture_refs.py udim).
Packed tiles are read from their packed data; a tile that cannot be read
(a missing file) is magenta, named in a warning with the image and
material."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import texture_scenes  # noqa: E402
from test_textures_cycles import LUMINANCE, compare, reference, render_lightcuts  # noqa: E402

MEAN_REL_ERR, BIAS = 0.015, 0.005


def test_udim_tiles_match_cycles(addon, tmp_path):
    ref = reference("udim")
    img, record = render_lightcuts("udim", tmp_path)
    stats = compare(img, ref)
    warnings = [m for level, m in record.get("reports", []) if level == 'WARNING']
    print(f"udim: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%, "
          f"{stats['pixels']} px; warnings {warnings}")
    assert stats["pixels"] > 1000
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert abs(stats["bias"]) <= BIAS, stats
    assert not any("UDIM" in w for w in warnings), warnings
    # each tile's own colours are there: the missing tile 1012 magenta (R, B >> G)
    magenta = (img[..., 0] > 4 * img[..., 1] + 0.02) & (img[..., 2] > 4 * img[..., 1] + 0.02)
    ref_magenta = (ref[..., 0] > 4 * ref[..., 1] + 0.02) & (ref[..., 2] > 4 * ref[..., 1] + 0.02)
    assert ref_magenta.sum() > 200 and (magenta == ref_magenta).mean() > 0.99
    assert len(record["scene"].textures) >= 3


def test_packed_udim_matches_cycles(addon, tmp_path):
    """Packed tiles are read from their packed data (the tile files deleted
    after packing): the same image as from the files."""
    import os
    ref = reference("udim")
    scene = texture_scenes.build_scene("udim")
    image = bpy.data.images["Tiles"]
    image.pack()
    folder = os.path.dirname(bpy.path.abspath(image.filepath_raw))
    for name in os.listdir(folder):
        os.remove(os.path.join(folder, name))
    from blender_scenes import render_with_lightcuts
    record = render_with_lightcuts(scene)
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert not any("UDIM" in w for w in warnings), warnings
    stats = compare(record["result"].radiance.astype(np.float64), ref)
    print(f"packed udim: mean |rel err| {100 * stats['mean_rel_err']:.3f}%, bias {100 * stats['bias']:+.3f}%")
    assert stats["mean_rel_err"] <= MEAN_REL_ERR and abs(stats["bias"]) <= BIAS, stats


def test_missing_tile_file_is_named(addon, tmp_path):
    """A tile whose file is gone (not packed) is Cycles' missing texture,
    magenta, and the warning names the image, the material and the file."""
    import os
    scene = texture_scenes.build_scene("udim")
    image = bpy.data.images["Tiles"]
    missing = bpy.path.abspath(image.filepath_raw).replace("<UDIM>", "1011")
    os.remove(missing)
    from blender_scenes import render_with_lightcuts
    record = render_with_lightcuts(scene)
    warnings = [m for level, m in record["reports"] if level == 'WARNING']
    assert any("UDIM" in w and "'Tiles'" in w and "'Tiled'" in w and "1011" in w for w in warnings), warnings
    img = record["result"].radiance.astype(np.float64)
    magenta = (img[..., 0] > 4 * img[..., 1] + 0.02) & (img[..., 2] > 4 * img[..., 1] + 0.02)
    ref = reference("udim")
    ref_magenta = (ref[..., 0] > 4 * ref[..., 1] + 0.02) & (ref[..., 2] > 4 * ref[..., 1] + 0.02)
    assert magenta.sum() > 1.8 * ref_magenta.sum()       # tiles 1011 and 1012
