"""Scenes with node programs saved by one tree's code, and the materials
that code evaluates at fixed hits, for tests/core/test_saved_node_programs.py
(cached scenes made before a change must load and shade the same after it).

    .venv/bin/python tests/data/make_saved_node_programs.py TREE OUT_DIR

TREE: the repository root whose lightcuts_core saves the scenes (e.g. a
`git archive` snapshot). Writes OUT_DIR/saved_node_programs_{NAME}.npz (the
scene, by TREE's save_scene) and saved_node_programs.npz (per scene the hits
and every SurfaceSample field TREE's evaluate_surface gave there; the op
kinds TREE knew and their numbers of outputs).

The scenes: the procedural floor of tests/core/test_procedural_reference.py,
the image-textured, normal-mapped floor of tests/core/test_shader_nodes.py,
and a floor whose program mixes the colour, math, vector, input and shader
ops (a Principled and a Glossy BSDF, Emission, Mix and Add Shader).
"""

import dataclasses
import json
import os
import sys


def _mixed_program(sn):
    ops = [sn.Op("attribute", 0, [], {"name": "uv:"}),
           sn.Op("geometry", 1, [], {"which": "position"}),
           sn.Op("mapping", 2, [1, [0.1, 0.2, 0.0], [0.0, 0.0, 0.4], [2.0, 2.0, 2.0]], {"type": "POINT"}),
           sn.Op("tex_checker", 3, [2, [0.9, 0.2, 0.1], [0.1, 0.3, 0.8], [3.0]]),
           sn.Op("tex_gradient", 5, [0], {"type": "LINEAR"}),
           sn.Op("math", 7, [6, [0.7], None], {"operation": "MULTIPLY", "clamp": True}),
           sn.Op("vector_math", 8, [3, 5, None, None], {"operation": "ADD"}),
           sn.Op("mix", 10, [7, 3, 8], {"data_type": "RGBA", "blend": "MULTIPLY"}),
           sn.Op("invert", 11, [[0.3], 10]),
           sn.Op("fresnel", 12, [[1.45], None], {"kind": "fresnel"}),
           sn.Op("principled", 13, [11, [0.0], 7, [1.5], [1.0], None, [0.5], [1.0, 1.0, 1.0], [0.0],
                                    [0.0, 0.0, 0.0], [0.0]]),
           sn.Op("bsdf_glossy", 14, [[0.8, 0.8, 0.8], 4, None], {}),
           sn.Op("mix_shader", 15, [12, 13, 14]),
           sn.Op("emission", 16, [5, [0.2]]),
           sn.Op("add_shader", 17, [15, 16])]
    return sn.Program(ops, 18, 17, ["uv:"], []).check()


def main(tree: str, out_dir: str) -> None:
    sys.path.insert(0, tree)
    sys.path.insert(0, os.path.join(tree, "tests", "core"))
    import numpy as np
    try:
        from lightcuts_core import node_programs as sn
    except ImportError:   # a tree before the split (6772dc9 and older: the data in tests/data)
        from lightcuts_core import shader_nodes as sn
    from lightcuts_core.scene import save_scene
    from lightcuts_core.surface import SurfaceHit, evaluate_surface
    from lightcuts_core.textures import ImageTexture
    import test_procedural_reference as tp
    import test_shader_nodes as ts

    scenes = {
        "procedural": tp._procedural_scene(),
        "textured": ts._plane_scene(ts._textured_program(normal_map=True),
                                    [ImageTexture("checker", ts.checker(8)), ImageTexture("ridges", ts._ridges())]),
        "mixed": ts._plane_scene(_mixed_program(sn)),
    }
    out = {"kinds": np.array(json.dumps({k: d.n_out for k, d in sn.OPS.items()}))}
    rng = np.random.default_rng(7)
    for name, scene in scenes.items():
        save_scene(os.path.join(out_dir, f"saved_node_programs_{name}.npz"), scene)
        tri = np.flatnonzero(scene.tri_material == 0)
        tri = np.repeat(tri, 24)
        u, v = rng.random(tri.size), rng.random(tri.size)
        flip = u + v > 1
        u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
        c = scene.tri_vertices[tri]
        position = ((1 - u - v)[:, None] * c[:, 0] + u[:, None] * c[:, 1] + v[:, None] * c[:, 2]).astype(np.float32)
        n = scene.tri_normals[tri]
        normal = ((1 - u - v)[:, None] * n[:, 0] + u[:, None] * n[:, 1] + v[:, None] * n[:, 2])
        normal = (normal / np.linalg.norm(normal, axis=1, keepdims=True)).astype(np.float32)
        geo = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
        geo = (geo / np.linalg.norm(geo, axis=1, keepdims=True)).astype(np.float32)
        d = position - np.array([0.3, -0.2, 2.5], np.float32)
        d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(np.float32)
        footprint = np.full(tri.size, 2e-3, np.float32)
        hit = SurfaceHit(tri.astype(np.int64), u.astype(np.float32), v.astype(np.float32), position, d, normal,
                         geo, footprint)
        sample = evaluate_surface(scene, hit)
        for f in ("tri", "u", "v", "position", "direction", "normal", "geo_normal", "footprint"):
            out[f"{name}/hit_{f}"] = getattr(hit, f)
        for f in dataclasses.fields(sample):
            value = getattr(sample, f.name)
            if isinstance(value, np.ndarray):
                out[f"{name}/sample_{f.name}"] = value
    path = os.path.join(out_dir, "saved_node_programs.npz")
    tmp = path + ".tmp.npz"
    np.savez_compressed(tmp, **out)
    os.replace(tmp, path)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
