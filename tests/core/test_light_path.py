"""Light Path (node_programs 'light_path') under the path states of
lightcuts_core/path_state.py, against the values Cycles 5.0's
svm_node_light_path gives there (docs/MATERIALS.md, "Light Path: the ray
kinds"): camera hit, a mirror bounce's hit, a shadow ray's second
transparent blocker, a mesh light's emission, a diffuse bounce's hit."""

import numpy as np

from lightcuts_core import path_state as ps
from lightcuts_core import node_programs

OUT = node_programs.ops_input.LIGHT_PATH_OUTPUTS


def _outputs(state):
    n = len(state)
    prog = node_programs.Program([node_programs.Op("light_path", 0, [], {}),
                                 node_programs.Op("bsdf_diffuse", len(OUT), [[0.5, 0.5, 0.5], None], {})],
                                len(OUT) + 1, len(OUT)).check()
    ctx = node_programs.Context(n, np.zeros((n, 3), np.float32), np.tile([[0, 0, 1.0]], (n, 1)).astype(np.float32),
                               np.tile([[0, 0, 1.0]], (n, 1)).astype(np.float32),
                               np.tile([[0, 0, 1.0]], (n, 1)).astype(np.float32), None, lambda name: None,
                               path=state)
    regs = [None] * prog.n_registers
    for op in prog.ops[:1]:
        for k, value in enumerate(node_programs.OPS[op.kind].fn(ctx, op.args, op.params)):
            regs[op.out + k] = value
    return {name: np.asarray(regs[k], np.float32) for k, name in enumerate(OUT)}


def _expect(out, row, **values):
    for name, want in values.items():
        assert out[name][row] == np.float32(want), (name, out[name][row], want)


def test_light_path_outputs_are_cycles_per_place():
    # Cycles' values (kernel/svm/light_path.h, integrator/path_state.h) written out per place
    camera = ps.PathState.camera(1, ray_length=np.float32(3.5))
    mirror = ps.PathState.of(1, int(ps.continued_flags(camera.flags, [ps.REFLECT | ps.GLOSSY | ps.SINGULAR])[0]),
                             bounce=1, glossy=1, ray_length=np.float32(2.25))
    through = ps.PathState.of(1, int(ps.continued_flags(mirror.flags, [0])[0]), bounce=1, glossy=1,
                              transparent=1)
    shadow = ps.PathState.shadow(1, transparent=1, ray_length=np.float32(1.75))
    emission = ps.PathState.emission(1)
    bounce = ps.PathState.diffuse_bounce(1)
    zero_flags = dict.fromkeys(OUT[:8], 0.0)
    _expect(_outputs(camera), 0, **{**zero_flags, "Is Camera Ray": 1, "Ray Length": 3.5, "Ray Depth": 0,
                                    "Glossy Depth": 0, "Transparent Depth": 0})
    _expect(_outputs(mirror), 0, **{**zero_flags, "Is Glossy Ray": 1, "Is Singular Ray": 1,
                                    "Is Reflection Ray": 1, "Ray Length": 2.25, "Ray Depth": 1, "Glossy Depth": 1,
                                    "Diffuse Depth": 0, "Transmission Depth": 0})
    # a transparent continuation keeps its flags, counts a transparent bounce, not a bounce
    _expect(_outputs(through), 0, **{**zero_flags, "Is Glossy Ray": 1, "Is Singular Ray": 1,
                                     "Is Reflection Ray": 1, "Ray Depth": 1, "Transparent Depth": 1})
    # shadow rays: PATH_RAY_SHADOW only, one bounce further
    _expect(_outputs(shadow), 0, **{**zero_flags, "Is Shadow Ray": 1, "Ray Length": 1.75, "Ray Depth": 1,
                                    "Transparent Depth": 1})
    # a mesh light's emission: PATH_RAY_EMISSION only (no Light Path flag), one bounce further
    _expect(_outputs(emission), 0, **{**zero_flags, "Ray Depth": 1, "Ray Length": 0})
    _expect(_outputs(bounce), 0, **{**zero_flags, "Is Diffuse Ray": 1, "Is Reflection Ray": 1, "Ray Depth": 1,
                                    "Diffuse Depth": 1})


def test_context_default_is_a_camera_ray_and_shifted_keeps_the_state():
    n = 2
    z = np.tile([[0, 0, 1.0]], (n, 1)).astype(np.float32)
    state = ps.PathState.shadow(n, transparent=np.array([0, 2]))
    ctx = node_programs.Context(n, np.zeros((n, 3), np.float32), z, z, z, None, lambda name: None, path=state)
    assert ctx.shifted(np.zeros((n, 3), np.float32)).path is state
    default = node_programs.Context(n, np.zeros((n, 3), np.float32), z, z, z, None, lambda name: None)
    assert (default.path.flags == ps.CAMERA).all() and default.path.ray_length is None
