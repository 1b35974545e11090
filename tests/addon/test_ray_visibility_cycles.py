"""Object Ray Visibility > Glossy and Transmission off against Cycles 5.0.1
(tests/data/make_ray_visibility_refs.py, tests/data/ray_visibility_scenes.py):
the mirror scene with BoxA hidden from glossy rays (the mirror shows no
BoxA) and the glass-pane scene with BoxB hidden from refracted rays (the
pane shows the wall behind it). Mean relative luminance error <= 3% over
the pixels above 1% of the mean (as test_specular_cycles.py) and, over
the pixels where the hidden object's image was (the rule changes Cycles'
image by > 5% there), <= 3% too; the plain scene (the rule ignored) is far
from Cycles there, so the test can fail."""

import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

import check_units  # noqa: E402
import ray_visibility_scenes  # noqa: E402
import specular_scenes  # noqa: E402
from test_specular_cycles import render_lightcuts  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
MEAN_REL_ERR = 0.03


def _read(name):
    path = os.path.join(DATA, name)
    if not os.path.exists(path):
        pytest.fail(f"{path} is missing: run tests/data/make_ray_visibility_refs.py")
    from tools.bench.cycles_reference import read_rgb
    return read_rgb(path)


@pytest.mark.parametrize("name", ray_visibility_scenes.NAMES)
def test_ray_visibility_matches_cycles(name, addon, tmp_path, monkeypatch):
    ref = _read(f"cycles_vis_{name}.exr")
    plain_ref = _read(f"cycles_spec_{ray_visibility_scenes.BASE[name]}.exr")
    # the engine's render of the scene with the rule (specular_scenes' kinds, rebuilt here)
    monkeypatch.setattr(specular_scenes, "build_scene", lambda kind, _b=specular_scenes.build_scene:
                        ray_visibility_scenes.build(name) if kind == name else _b(kind))
    img, last = render_lightcuts(name, tmp_path, addon)
    assert not [m for level, m in last["reports"] if "Ray Visibility" in m], last["reports"]
    plain, _ = render_lightcuts(ray_visibility_scenes.BASE[name], tmp_path, addon)
    stats = check_units.compare(img, ref)
    y, yr, yp = img @ LUMINANCE, ref @ LUMINANCE, plain_ref @ LUMINANCE
    gone = (np.abs(yr - yp) > 0.05 * np.maximum(yr, 1e-6)) & (yr > 0.01 * yr.mean())
    err = float(np.mean(np.abs(y[gone] - yr[gone]) / yr[gone]))
    yq = plain @ LUMINANCE
    err_plain = float(np.mean(np.abs(yq[gone] - yr[gone]) / yr[gone]))
    print(f"{name}: mean |rel err| {100 * stats['mean_rel_err']:.2f}%, bias {100 * stats['bias']:+.2f}% over "
          f"{stats['pixels']} px; where the object's image was ({gone.sum()} px): {100 * err:.2f}%, the rule "
          f"ignored {100 * err_plain:.1f}%")
    assert gone.sum() > 50
    assert stats["mean_rel_err"] <= MEAN_REL_ERR, stats
    assert err <= MEAN_REL_ERR
    assert err_plain > 3 * MEAN_REL_ERR
