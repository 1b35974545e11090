"""Stopping instant_radiosity.with_vpls (the scene lit by the lights and the
VPLs: three concatenations and Scene.validate, 2-5 s at 4.2M VPLs) between
its steps: before, Esc and SIGTERM waited for it (docs/RELIABILITY.md).
That the check changes no array: tools/bench/with_vpls_cancel.py --rev main
(equal to the function before the check)."""

import numpy as np
import pytest

from lightcuts_core import instant_radiosity, testscenes
from lightcuts_core.cancel import Cancelled
from lightcuts_core.instant_radiosity import VPLs, with_vpls
from lightcuts_core.render import Renderer
from lightcuts_core.settings import RenderSettings


def _vpls(n, seed=0):
    rng = np.random.default_rng(seed)
    return VPLs(position=rng.random((n, 3)).astype(np.float32), normal=np.tile(np.float32([0, 0, 1]), (n, 1)),
                intensity=(rng.random((n, 3)) * 1e-3).astype(np.float32),
                bounce=rng.integers(1, 4, n).astype(np.int8), emitted_power=np.ones(3))


@pytest.mark.parametrize("fire_at", [1, 2, 3, 4, 5])
def test_a_cancel_stops_with_vpls_at_the_next_check(monkeypatch, fire_at):
    """A cancel that says stop at its k-th call raises Cancelled there: no
    further concatenation, no validation after it."""
    scene = testscenes.room_with_point_lights(5, 8, 6)
    steps = []
    concatenate = np.concatenate
    monkeypatch.setattr(instant_radiosity.np, "concatenate",
                        lambda *a, **k: steps.append("cat") or concatenate(*a, **k))
    validate = type(scene).validate
    monkeypatch.setattr(type(scene), "validate", lambda self: steps.append("validate") or validate(self))
    vpls = _vpls(500)
    steps.clear()          # (the set-up's own concatenations)
    calls = []

    def cancel():
        calls.append(len(steps))
        return len(calls) >= fire_at
    with pytest.raises(Cancelled):
        with_vpls(scene, vpls, 0.05, cancel=cancel)
    assert len(calls) == fire_at
    # checks: 1 at the start, 2-4 before each concatenation, 5 before validate
    assert "validate" not in steps and steps.count("cat") == max(fire_at - 2, 0)


def test_a_cancel_after_the_vpls_are_traced_stops_in_with_vpls(monkeypatch):
    """Esc once the VPLs are traced: the render's cancel reaches with_vpls
    (Renderer.light_setup), which stops before its first concatenation;
    no forest over the VPLs is built, no tile rendered."""
    scene = testscenes.room_with_point_lights(30, 24, 16)
    renderer = Renderer(scene, threads=1)
    traced, entered = [], []
    generate = instant_radiosity.generate_vpls
    inner = instant_radiosity.with_vpls

    def generate_watched(*args, **kwargs):
        vpls = generate(*args, **kwargs)
        traced.append(True)
        return vpls

    def with_vpls_watched(*args, **kwargs):
        entered.append(kwargs.get("cancel") is not None)
        return inner(*args, **kwargs)
    monkeypatch.setattr(instant_radiosity, "generate_vpls", generate_watched)
    monkeypatch.setattr(instant_radiosity, "with_vpls", with_vpls_watched)
    from lightcuts_core import lightforest
    built = []
    build = lightforest.LightForest.build
    monkeypatch.setattr(lightforest.LightForest, "build",
                        classmethod(lambda cls, s, *a, **k: built.append(s.n_vpl) or build.__func__(cls, s, *a, **k)))
    settings = RenderSettings(indirect=True, vpl_count=2000, visibility_grid=False, threads=1)
    stopped = renderer.render(settings, cancel=lambda: bool(traced))
    assert traced and entered == [True], "with_vpls was not given the render's cancel"
    assert stopped.cancelled and stopped.stats.tiles_done == 0
    assert not any(built), "a forest over the VPLs was built after the cancel"
