"""Scenes saved before a change load and shade the same after it: three
scenes with node programs saved by main at 6772dc9 (before
lightcuts_core/shader_nodes.py became the node_programs package; made by
tests/data/make_saved_node_programs.py), loaded by this tree's load_scene
(Program.from_json: every op kind must still be known) and evaluated at the
hits main evaluated them at: every SurfaceSample field equal to main's, bit
for bit."""

import dataclasses
import json
import os

import numpy as np
import pytest

from lightcuts_core import node_programs
from lightcuts_core.scene import load_scene
from lightcuts_core.surface import SurfaceHit, evaluate_surface

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
SAVED = np.load(os.path.join(DATA, "saved_node_programs.npz"))


def test_op_kinds_of_saved_programs_are_known_with_their_outputs():
    kinds = json.loads(str(SAVED["kinds"]))
    assert len(kinds) >= 60
    for kind, n_out in kinds.items():
        assert kind in node_programs.OPS, kind
        assert node_programs.OPS[kind].n_out == n_out, kind


@pytest.mark.parametrize("name", ["procedural", "textured", "mixed"])
def test_saved_scene_loads_and_shades_as_when_saved(name):
    scene = load_scene(os.path.join(DATA, f"saved_node_programs_{name}.npz"))
    assert scene.mat_program[0]
    hit = SurfaceHit(**{f: SAVED[f"{name}/hit_{f}"] for f in
                        ("tri", "u", "v", "position", "direction", "normal", "geo_normal", "footprint")})
    sample = evaluate_surface(scene, hit)
    compared = 0
    for f in dataclasses.fields(sample):   # (fields added since: not compared)
        key = f"{name}/sample_{f.name}"
        value = getattr(sample, f.name)
        if key in SAVED.files:
            np.testing.assert_array_equal(value, SAVED[key], err_msg=f.name)
            compared += 1
    assert compared >= 12
    # the floor's material varies over its hits (the program was evaluated, not a constant)
    assert SAVED[f"{name}/sample_diffuse"].std(axis=0).max() > 0.05
