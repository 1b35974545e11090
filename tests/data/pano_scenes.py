"""The matched scenes of the panoramic-camera tests
(tests/addon/test_panoramic_cycles.py): the point-light scene of
tests/addon/matched_scenes.py seen by a panoramic camera of each type
Lightcuts renders, standing inside the scene so that it sees the floor,
both boxes and the black sky. ``build_pano_scene(kind)`` resets bpy.
"""

from __future__ import annotations

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", ".."), os.path.join(HERE, "..", "addon")]  # (run as a script)

import matched_scenes  # noqa: E402

KINDS = ("EQUIRECTANGULAR", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "MIRRORBALL",
         "FISHEYE_LENS_POLYNOMIAL", "EQUIANGULAR_CUBEMAP_FACE", "CENTRAL_CYLINDRICAL")
# Blender camera settings of each kind (radians, mm); every camera in the
# same place looking at the boxes
CAMERAS = {
    "EQUIRECTANGULAR": dict(latitude_min=math.radians(-75), latitude_max=math.radians(40),
                            longitude_min=math.radians(-110), longitude_max=math.radians(130),
                            shift_x=0.03, shift_y=-0.02),
    "FISHEYE_EQUIDISTANT": dict(fisheye_fov=math.radians(160)),
    "FISHEYE_EQUISOLID": dict(fisheye_fov=math.radians(180), fisheye_lens=8.0),
    "MIRRORBALL": dict(),
    # (Blender's default k0, k2..k4; k1 steeper, so that the corners fall outside 180 degrees)
    "FISHEYE_LENS_POLYNOMIAL": dict(fisheye_fov=math.radians(180), fisheye_polynomial_k1=-0.08),
    "EQUIANGULAR_CUBEMAP_FACE": dict(shift_x=-0.04),
    "CENTRAL_CYLINDRICAL": dict(central_cylindrical_range_u_min=math.radians(-120),
                                central_cylindrical_range_u_max=math.radians(80),
                                central_cylindrical_range_v_min=-1.5, central_cylindrical_range_v_max=0.6,
                                central_cylindrical_radius=1.2),
}
LOCATION, TARGET = (0.2, -2.4, 1.6), (0.0, 0.0, 0.4)
# depth of field (build_pano_scene(kind, dof=True)): f/0.08 with the 50 mm
# lens (aperture radius 0.31 m), 5 blades rotated 20 deg, focus object BoxA
DOF_KINDS = ("EQUIRECTANGULAR", "MIRRORBALL")
DOF = dict(aperture_fstop=0.08, aperture_blades=5, aperture_rotation=math.radians(20))


def build_pano_scene(kind: str, dof: bool = False):
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    scene = matched_scenes.build_scene("point")
    ob = scene.camera
    ob.location = LOCATION
    matched_scenes._aim(ob, TARGET)
    cam = ob.data
    cam.type = "PANO"
    cam.panorama_type = kind
    for name, value in CAMERAS[kind].items():
        setattr(cam, name, value)
    if dof:
        cam.dof.use_dof = True
        for name, value in DOF.items():
            setattr(cam.dof, name, value)
        cam.dof.focus_object = bpy.data.objects["BoxA"]
    layer = bpy.context.view_layer
    layer.use_pass_z = True
    layer.use_pass_position = True
    layer.use_pass_object_index = True
    for i, name in enumerate(("Floor", "BoxA", "BoxB")):
        bpy.data.objects[name].pass_index = i + 1
    bpy.context.view_layer.update()
    return scene
