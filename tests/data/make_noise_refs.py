"""Cycles' own values of its procedural textures at points (run once).

    .venv/bin/python tests/data/make_noise_refs.py

One Cycles render (bpy 5.0.1, CPU, 1 sample, 40 x 40 pixels, orthographic)
of a tilted plane whose material writes, per pixel, the hit's Geometry
Position into the shader AOV "P" and each texture case of CASES (a node
fed by that position, W = one of its coordinates) into a Color AOV of its
own. Saved as tests/data/cycles_noise_points.npz: "P" (N, 3) and one
(N, 3) array per case (a Noise Texture's Color output: its Fac is the red
channel; a Voronoi Texture's outputs as "<case>:<output>", a float output
in all three channels; a Wave's Color as "wave_<case>", a Magic's Color and
Fac as "magic_<case>" and "magic_<case>:Fac", a Brick's likewise as
"brick_<case>"; a texture with its own TexMapping as "texmap_<case>"; a
Gabor's outputs as "gabor_<case>:<output>"), with the cases' settings as
JSON ("cases", "voronoi_cases", "wave_cases", "magic_cases", "brick_cases",
"texmap_cases", "gabor_cases");
tests/core/test_noise.py, test_voronoi.py, test_wave_magic.py and
test_brick.py, test_texture_mapping.py, test_gabor.py evaluate
lightcuts_core.noise, .voronoi, .wave, .magic, .brick, .texture_mapping and
.gabor at the same positions.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "..")]

import bpy  # noqa: E402

RES = 40
# name -> Noise Texture settings (inputs by name; "w": the Position's axis feeding W)
NOISE_CASES = {
    "fbm_1d": dict(dims="1D", type="FBM", w=1, Scale=3.1, Detail=2.5, Roughness=0.6, Lacunarity=2.2),
    "fbm_2d": dict(dims="2D", type="FBM", Scale=2.3, Detail=3.0, Roughness=0.5, Lacunarity=2.0),
    "fbm_3d": dict(dims="3D", type="FBM", Scale=4.2, Detail=2.3, Roughness=0.55, Lacunarity=1.9),
    "fbm_4d": dict(dims="4D", type="FBM", w=0, Scale=2.7, Detail=1.6, Roughness=0.45, Lacunarity=2.4),
    "fbm_3d_raw": dict(dims="3D", type="FBM", normalize=False, Scale=3.3, Detail=4.7, Roughness=0.7,
                       Lacunarity=2.1),
    "fbm_3d_detail0": dict(dims="3D", type="FBM", Scale=5.0, Detail=0.0),
    "fbm_3d_distorted": dict(dims="3D", type="FBM", Scale=2.9, Detail=1.5, Distortion=0.8),
    "fbm_2d_distorted": dict(dims="2D", type="FBM", Scale=2.1, Detail=2.0, Distortion=1.7),
    "fbm_1d_distorted": dict(dims="1D", type="FBM", w=2, Scale=3.0, Detail=1.0, Distortion=0.6),
    "fbm_4d_distorted": dict(dims="4D", type="FBM", w=1, Scale=1.8, Detail=2.2, Distortion=0.9),
    "multifractal_3d": dict(dims="3D", type="MULTIFRACTAL", Scale=3.5, Detail=3.4, Roughness=0.6,
                            Lacunarity=2.0),
    "multifractal_2d": dict(dims="2D", type="MULTIFRACTAL", Scale=2.5, Detail=2.0, Roughness=0.8),
    "hybrid_3d": dict(dims="3D", type="HYBRID_MULTIFRACTAL", Scale=3.0, Detail=4.5, Roughness=0.6,
                      Offset=0.8, Gain=1.4),
    "hybrid_4d": dict(dims="4D", type="HYBRID_MULTIFRACTAL", w=2, Scale=2.0, Detail=3.2, Offset=0.3,
                      Gain=2.5),
    "ridged_3d": dict(dims="3D", type="RIDGED_MULTIFRACTAL", Scale=2.6, Detail=3.7, Roughness=0.5,
                      Offset=1.0, Gain=2.0),
    "ridged_1d": dict(dims="1D", type="RIDGED_MULTIFRACTAL", w=0, Scale=4.0, Detail=2.0, Offset=0.9,
                      Gain=1.5),
    "hetero_3d": dict(dims="3D", type="HETERO_TERRAIN", Scale=2.2, Detail=3.5, Roughness=0.5,
                      Offset=0.7, Lacunarity=2.3),
    "hetero_2d": dict(dims="2D", type="HETERO_TERRAIN", Scale=3.4, Detail=2.8, Offset=0.4),
}

# name -> Voronoi Texture settings ("outputs": the outputs recorded; "link_smoothness": the
# Smoothness input fed by the Position's x)
VORONOI_CASES = {
    "f1_3d": dict(dims="3D", feature="F1", metric="EUCLIDEAN", Scale=3.3, outputs=("Distance", "Color", "Position")),
    "f1_2d_manhattan_fractal": dict(dims="2D", feature="F1", metric="MANHATTAN", normalize=True, Scale=2.4,
                                    Detail=2.5, Roughness=0.6, Lacunarity=2.2,
                                    outputs=("Distance", "Color", "Position")),
    "f2_3d_chebychev": dict(dims="3D", feature="F2", metric="CHEBYCHEV", Scale=3.1, Randomness=0.8,
                            outputs=("Distance", "Color", "Position")),
    "f1_4d_minkowski": dict(dims="4D", feature="F1", metric="MINKOWSKI", w=1, Scale=2.2, Exponent=1.5,
                            outputs=("Distance", "Color", "Position", "W")),
    "f1_1d_fractal": dict(dims="1D", feature="F1", w=0, Scale=4.1, Detail=1.7, normalize=True,
                          outputs=("Distance", "Color", "W")),
    "f2_4d_fractal": dict(dims="4D", feature="F2", w=2, Scale=1.9, Detail=1.3, Randomness=0.7,
                          outputs=("Distance", "Color", "Position", "W")),
    "smooth_3d_fractal": dict(dims="3D", feature="SMOOTH_F1", Scale=2.8, Smoothness=0.6, Detail=1.5,
                              normalize=True, outputs=("Distance", "Color", "Position")),
    "smooth_2d": dict(dims="2D", feature="SMOOTH_F1", metric="MANHATTAN", Scale=3.6, Smoothness=1.4,
                      outputs=("Distance", "Color", "Position")),
    "smooth_1d": dict(dims="1D", feature="SMOOTH_F1", w=1, Scale=3.0, Smoothness=0.5,
                      outputs=("Distance", "Color", "W")),
    "edge_3d_fractal": dict(dims="3D", feature="DISTANCE_TO_EDGE", Scale=2.6, Detail=2.3, Roughness=0.7,
                            normalize=True, outputs=("Distance",)),
    "edge_2d": dict(dims="2D", feature="DISTANCE_TO_EDGE", Scale=4.0, Randomness=0.9, outputs=("Distance",)),
    "edge_1d": dict(dims="1D", feature="DISTANCE_TO_EDGE", w=2, Scale=5.0, outputs=("Distance",)),
    "edge_4d": dict(dims="4D", feature="DISTANCE_TO_EDGE", w=0, Scale=2.0, outputs=("Distance",)),
    "radius_3d": dict(dims="3D", feature="N_SPHERE_RADIUS", Scale=3.2, outputs=("Radius",)),
    "radius_2d": dict(dims="2D", feature="N_SPHERE_RADIUS", Scale=4.4, Randomness=0.6, outputs=("Radius",)),
    "radius_1d": dict(dims="1D", feature="N_SPHERE_RADIUS", w=1, Scale=4.0, outputs=("Radius",)),
    "f1_3d_smoothness_linked": dict(dims="3D", feature="F1", Scale=2.5, Detail=2.0, Lacunarity=2.6,
                                    link_smoothness=True, outputs=("Distance", "Color")),
}

# name -> Wave / Magic Texture settings (their Color output)
WAVE_CASES = {
    "bands_x_sin": dict(wave_type="BANDS", bands_direction="X", wave_profile="SIN", Scale=1.3),
    "bands_diagonal_saw": dict(wave_type="BANDS", bands_direction="DIAGONAL", wave_profile="SAW", Scale=0.9,
                               **{"Phase Offset": 0.7}),
    "rings_spherical_tri": dict(wave_type="RINGS", rings_direction="SPHERICAL", wave_profile="TRI", Scale=1.1),
    "rings_z_distorted": dict(wave_type="RINGS", rings_direction="Z", wave_profile="SIN", Scale=0.8, Distortion=3.0,
                              Detail=2.5, **{"Detail Scale": 1.7, "Detail Roughness": 0.6}),
    "bands_y_distorted_tri": dict(wave_type="BANDS", bands_direction="Y", wave_profile="TRI", Scale=1.2,
                                  Distortion=5.0, Detail=1.0),
}
MAGIC_CASES = {
    "depth_0": dict(turbulence_depth=0, Scale=2.0, Distortion=1.0),
    "depth_2": dict(turbulence_depth=2, Scale=3.0, Distortion=1.5),
    "depth_5": dict(turbulence_depth=5, Scale=1.7, Distortion=2.2),
    "depth_10": dict(turbulence_depth=10, Scale=1.2, Distortion=0.8),
}

# name -> Brick Texture settings (its Color, with the colours below, and Fac)
BRICK_CASES = {
    "default": dict(Scale=3.0),
    "offset_squash": dict(offset=0.3, offset_frequency=3, squash=1.6, squash_frequency=2, Scale=2.5,
                          **{"Mortar Size": 0.04, "Mortar Smooth": 0.3, "Bias": 0.2, "Brick Width": 0.7,
                             "Row Height": 0.3}),
    "sharp_mortar": dict(offset=0.0, Scale=3.7, **{"Mortar Size": 0.05, "Mortar Smooth": 0.0, "Bias": -0.3}),
}
BRICK_COLOURS = {"Color1": (0.8, 0.3, 0.1, 1.0), "Color2": (0.2, 0.6, 0.9, 1.0), "Mortar": (0.05, 0.9, 0.4, 1.0)}


# name -> a texture node with its own TexMapping (node.texture_mapping): "node" the kind
# (Noise 3D, Voronoi 3D F1 or Checker, at the node's settings of "inputs"), the mapping's
# vector type, translation, rotation, scale and axes
TEXMAP_CASES = {
    "point_trs": dict(node="ShaderNodeTexNoise", inputs={"Scale": 2.5, "Detail": 1.0}, type="POINT",
                      translation=(0.3, -0.2, 0.5), rotation=(0.4, -0.7, 1.1), scale=(1.5, 0.7, 2.0)),
    "texture_trs": dict(node="ShaderNodeTexNoise", inputs={"Scale": 2.5, "Detail": 1.0}, type="TEXTURE",
                        translation=(0.3, -0.2, 0.5), rotation=(0.4, -0.7, 1.1), scale=(1.5, 0.7, 2.0)),
    "vector_axes": dict(node="ShaderNodeTexNoise", inputs={"Scale": 3.0, "Detail": 0.5}, type="VECTOR",
                        translation=(1.0, 1.0, 1.0), rotation=(0.2, 0.5, -0.3), scale=(2.0, 1.0, 0.5),
                        axes=("Z", "X", "NONE")),
    "normal": dict(node="ShaderNodeTexNoise", inputs={"Scale": 2.0, "Detail": 1.0}, type="NORMAL",
                   rotation=(0.3, 0.0, 0.8), scale=(1.0, 3.0, 0.5)),
    "checker_texture": dict(node="ShaderNodeTexChecker", inputs={"Scale": 3.0}, type="TEXTURE",
                            rotation=(0.0, 0.0, 0.5), scale=(2.0, 1.0, -1.0), axes=("Y", "X", "Z")),
    "voronoi_point": dict(node="ShaderNodeTexVoronoi", inputs={"Scale": 2.0}, type="POINT",
                          translation=(0.0, 0.4, 0.0), rotation=(0.0, 0.6, 0.0), scale=(0.5, 2.0, 1.0)),
}


# name -> Gabor Texture settings (gabor_type; inputs by identifier); Value, Phase, Intensity recorded
GABOR_CASES = {
    "2d_default": dict(gabor_type="2D"),
    "2d_isotropic": dict(gabor_type="2D", Scale=3.0, Frequency=3.0, Anisotropy=0.3, **{"Orientation 2D": 1.1}),
    "2d_low_frequency": dict(gabor_type="2D", Scale=4.0, Frequency=0.5, Anisotropy=0.0),
    "3d_anisotropic": dict(gabor_type="3D", Scale=2.5, Frequency=1.5, **{"Orientation 3D": (0.3, 0.5, 0.8)}),
    "3d_isotropic": dict(gabor_type="3D", Scale=3.0, Anisotropy=0.0),
    "3d_partial": dict(gabor_type="3D", Scale=2.0, Frequency=2.5, Anisotropy=0.6),
}


def build():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(0.3, -0.2, 0.5),
                                     rotation=(math.radians(28), math.radians(-17), math.radians(11)))
    plane = bpy.context.object
    mat = bpy.data.materials.new("Cases")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    black = nt.nodes.new("ShaderNodeEmission")
    black.inputs["Strength"].default_value = 0.0
    nt.links.new(black.outputs[0], out.inputs["Surface"])
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(geo.outputs["Position"], sep.inputs[0])
    layer = scene.view_layers[0]

    def aov(name, socket):
        layer.aovs.add()
        layer.aovs[-1].name = name
        layer.aovs[-1].type = "COLOR"
        node = nt.nodes.new("ShaderNodeOutputAOV")
        node.aov_name = name
        nt.links.new(socket, node.inputs["Color"])

    aov("P", geo.outputs["Position"])
    for name, case in NOISE_CASES.items():
        node = nt.nodes.new("ShaderNodeTexNoise")
        node.noise_dimensions = case["dims"]
        node.noise_type = case["type"]
        node.normalize = case.get("normalize", True)
        sockets = {s.name: s for s in node.inputs}     # (Blender 5.0 finds no disabled socket by name)
        if case["dims"] != "1D":
            nt.links.new(geo.outputs["Position"], sockets["Vector"])
        if "w" in case:
            nt.links.new(sep.outputs[case["w"]], sockets["W"])
        for key, value in case.items():
            if key[0].isupper():
                sockets[key].default_value = value
        aov(name, node.outputs["Color"])
    for name, case in VORONOI_CASES.items():
        node = nt.nodes.new("ShaderNodeTexVoronoi")
        node.voronoi_dimensions = case["dims"]
        node.feature = case["feature"]
        node.distance = case.get("metric", "EUCLIDEAN")
        node.normalize = case.get("normalize", False)
        sockets = {s.name: s for s in node.inputs}
        if case["dims"] != "1D":
            nt.links.new(geo.outputs["Position"], sockets["Vector"])
        if "w" in case:
            nt.links.new(sep.outputs[case["w"]], sockets["W"])
        if case.get("link_smoothness"):
            nt.links.new(sep.outputs[0], sockets["Smoothness"])
        for key, value in case.items():
            if key[0].isupper():
                sockets[key].default_value = value
        outputs = {s.name: s for s in node.outputs}
        for out_name in case["outputs"]:
            aov(f"{name}:{out_name}", outputs[out_name])
    for kind, cases in (("ShaderNodeTexWave", WAVE_CASES), ("ShaderNodeTexMagic", MAGIC_CASES)):
        for name, case in cases.items():
            node = nt.nodes.new(kind)
            sockets = {s.name: s for s in node.inputs}
            nt.links.new(geo.outputs["Position"], sockets["Vector"])
            for key, value in case.items():
                if key[0].isupper():
                    sockets[key].default_value = value
                else:
                    setattr(node, key, value)
            prefix = "wave" if kind == "ShaderNodeTexWave" else "magic"
            aov(f"{prefix}_{name}", node.outputs["Color"])
            if prefix == "magic":
                aov(f"{prefix}_{name}:Fac", node.outputs[1])
    for name, case in BRICK_CASES.items():
        node = nt.nodes.new("ShaderNodeTexBrick")
        sockets = {s.name: s for s in node.inputs}
        nt.links.new(geo.outputs["Position"], sockets["Vector"])
        for key, value in {**BRICK_COLOURS, **case}.items():
            if key[0].isupper():
                sockets[key].default_value = value
            else:
                setattr(node, key, value)
        aov(f"brick_{name}", node.outputs["Color"])
        aov(f"brick_{name}:Fac", node.outputs[1])
    for name, case in GABOR_CASES.items():
        node = nt.nodes.new("ShaderNodeTexGabor")
        node.gabor_type = case["gabor_type"]
        sockets = {s.identifier: s for s in node.inputs}
        nt.links.new(geo.outputs["Position"], sockets["Vector"])
        for key, value in case.items():
            if key[0].isupper():
                sockets[key].default_value = value
        for out in node.outputs:
            aov(f"gabor_{name}:{out.name}", out)
    for name, case in TEXMAP_CASES.items():
        node = nt.nodes.new(case["node"])
        sockets = {s.name: s for s in node.inputs}
        nt.links.new(geo.outputs["Position"], sockets["Vector"])
        for key, value in case["inputs"].items():
            sockets[key].default_value = value
        tm = node.texture_mapping
        tm.vector_type = case["type"]
        tm.translation = case.get("translation", (0.0, 0.0, 0.0))
        tm.rotation = case.get("rotation", (0.0, 0.0, 0.0))
        tm.scale = case.get("scale", (1.0, 1.0, 1.0))
        tm.mapping_x, tm.mapping_y, tm.mapping_z = case.get("axes", ("X", "Y", "Z"))
        aov(f"texmap_{name}", node.outputs["Color"])
    plane.data.materials.append(mat)
    cam = bpy.data.cameras.new("Cam")
    cam.type = "ORTHO"
    cam.ortho_scale = 2.5
    cam_ob = bpy.data.objects.new("Cam", cam)
    scene.collection.objects.link(cam_ob)
    cam_ob.location = (0.3, -0.2, 5.0)
    scene.camera = cam_ob
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.render.resolution_x = scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    return scene


def main():
    from lightcuts_core.output import read_exr
    scene = build()
    with tempfile.TemporaryDirectory() as tmp:
        scene.render.filepath = os.path.join(tmp, "cases.exr")
        bpy.ops.render.render(write_still=True)
        planes = read_exr(scene.render.filepath)
    arrays = {}
    voronoi = [f"{name}:{out}" for name, case in VORONOI_CASES.items() for out in case["outputs"]]
    others = [f"wave_{n}" for n in WAVE_CASES] + [x for n in MAGIC_CASES for x in (f"magic_{n}", f"magic_{n}:Fac")]
    others += [x for n in BRICK_CASES for x in (f"brick_{n}", f"brick_{n}:Fac")]
    others += [f"texmap_{n}" for n in TEXMAP_CASES]
    others += [f"gabor_{n}:{o}" for n in GABOR_CASES for o in ("Value", "Phase", "Intensity")]
    for name in ["P", *NOISE_CASES, *voronoi, *others]:
        chans = [next(v for k, v in planes.items() if k.split(".")[-2:] == [name, c]) for c in "RGB"]
        arrays[name] = np.stack(chans, axis=-1).reshape(-1, 3).astype(np.float32)
    arrays["cases"] = np.array(json.dumps(NOISE_CASES))
    arrays["voronoi_cases"] = np.array(json.dumps(VORONOI_CASES))
    arrays["wave_cases"] = np.array(json.dumps(WAVE_CASES))
    arrays["magic_cases"] = np.array(json.dumps(MAGIC_CASES))
    arrays["gabor_cases"] = np.array(json.dumps(GABOR_CASES))
    arrays["texmap_cases"] = np.array(json.dumps(TEXMAP_CASES))
    arrays["brick_cases"] = np.array(json.dumps({"cases": BRICK_CASES, "colours": BRICK_COLOURS}))
    target = os.path.join(HERE, "cycles_noise_points.npz")
    tmp_target = target + ".tmp.npz"
    np.savez_compressed(tmp_target, **arrays)
    os.replace(tmp_target, target)
    print(f"wrote {target}: {len(NOISE_CASES)} + {len(VORONOI_CASES)} cases x {arrays['P'].shape[0]} points")


if __name__ == "__main__":
    main()
