"""The procedural textures evaluated per hit (Noise, Voronoi, Magic, Wave,
Brick, Gabor, Wireframe, a node's own texture mapping and an Environment
Texture of the points' directions: lightcuts_core.noise, .voronoi, .magic,
.wave, .brick, .gabor, .texture_mapping, .environment_texture) share the
shading of the exact reference and of Lightcuts: at error 0 both images
agree to float precision, per-pixel and block cuts, on a floor whose
colour is a Brick (on mapped Object coordinates, its Bias a 3D Gabor's
Value, its Mortar Smooth a Wireframe's Fac) of a Noise colour, a Voronoi colour and a Magic mortar on Object
coordinates (no UV map read), times an Environment Texture of the Object
coordinates."""

import numpy as np
import pytest

from lightcuts_core import node_programs as sn
from lightcuts_core import testscenes
from lightcuts_core.textures import ImageTexture


def _procedural_scene():
    scene = testscenes.room_with_mixed_lights(width=48, height=36)
    scene.corner_attributes = {"object": scene.tri_vertices.copy()}
    ops = [sn.Op("attribute", 0, [], {"name": "object"}),
           sn.Op("tex_noise", 1, [0, [0.0], [2.0], [3.5], [0.6], [2.0], [0.0], [1.0], [0.3]],
                 {"dimensions": 3, "type": "FBM", "normalize": True, "color": True}),
           sn.Op("tex_voronoi", 3, [0, [0.0], [1.5], [0.0], [0.5], [2.0], [1.0], [0.5], [1.0]],
                 {"dimensions": 3, "feature": "F1", "metric": "EUCLIDEAN", "normalize": False}),
           sn.Op("tex_magic", 8, [0, [1.0], [1.2]], {"depth": 3}),
           sn.Op("tex_wave", 10, [0, [0.8], [1.0], [2.0], [1.0], [0.5], [0.0]],
                 {"wave_type": "RINGS", "bands_direction": "X", "rings_direction": "SPHERICAL", "profile": "SIN"}),
           sn.Op("tex_mapping", 15, [0], {"matrix": [0.8, -0.3, 0.0, 0.2, 0.3, 0.8, 0.0, -0.1, 0.0, 0.0, 1.0, 0.0],
                                          "normalize": False}),
           sn.Op("tex_gabor", 16, [0, [1.5], [2.0], [0.5], [0.7], [0.0, 0.0, 1.0]], {"dimensions": 3}),
           sn.Op("wireframe", 19, [[0.3]]),
           sn.Op("tex_brick", 12, [15, 2, 4, 8, [1.2], [0.03], 19, 16, [0.5], [0.25]],
                 {"offset": 0.5, "offset_frequency": 2, "squash": 1.0, "squash_frequency": 2}),
           sn.Op("tex_environment", 20, [0], {"texture": 0, "projection": "EQUIRECTANGULAR"}),
           sn.Op("vector_math", 22, [12, 20, None, None], {"operation": "MULTIPLY"}),
           sn.Op("bsdf_diffuse", 14, [22, None])]
    prog = sn.Program(ops, 24, 14, ["object"], [0]).check()
    progs = [""] * scene.mat_diffuse.shape[0]
    progs[0] = prog.to_json()
    scene.mat_program = tuple(progs)
    u, v = np.meshgrid(np.linspace(0, 1, 16), np.linspace(0, 1, 8))
    env = np.stack([0.6 + 0.4 * np.sin(2 * np.pi * u), 0.5 + 0.5 * v, 0.3 + 0.7 * u, np.ones_like(u)], -1)
    scene.textures = [ImageTexture("surroundings", env.astype(np.float32))]
    return scene.validate()


@pytest.mark.parametrize("block", [False, True])
def test_error_zero_equals_reference_with_procedural_textures(block, exact_and_reference):
    scene = _procedural_scene()
    exact, ref = exact_and_reference(scene, block)
    np.testing.assert_allclose(exact.radiance, ref.radiance, rtol=2e-5, atol=1e-7)
    # the material's colour varies over its triangles (the textures are read, not one colour)
    rows = np.flatnonzero(scene.tri_material == 0)
    assert rows.size
    rng = np.random.default_rng(0)
    bary = rng.dirichlet(np.ones(3), 2000).astype(np.float32)                 # points on its triangles
    tri = scene.tri_vertices[rows[rng.integers(0, rows.size, 2000)]]
    centres = np.einsum("pc,pcj->pj", bary, tri).astype(np.float32)
    up = np.tile(np.array([[0, 0, 1.0]], np.float32), (len(centres), 1))
    ctx = sn.Context(len(centres), centres, up, up, up, None, lambda name: centres if name == "object" else None,
                     textures=scene.textures)
    albedo = sn.evaluate(sn.Program.from_json(scene.mat_program[0]), ctx).diffuse
    assert albedo.std(axis=0).max() > 0.1, albedo.std(axis=0)
