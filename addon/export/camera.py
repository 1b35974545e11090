"""The active camera -> the core's camera fields.

The core's convention (docs/ARCHITECTURE.md): the camera looks down its local
-Z with +Y up; ``camera_fov`` is the full angle across the *larger* image
dimension, ``camera_ortho_scale`` the extent across the larger dimension and
``camera_shift`` is in units of the larger dimension. Blender measures the
sensor, the ortho scale and the shift across the *sensor-fit* dimension
(AUTO = the larger one), so HORIZONTAL/VERTICAL fits are converted here.

Panoramic cameras (Camera > Type Panoramic): Equirectangular (latitude and
longitude ranges), Fisheye Equidistant (field of view), Fisheye Equisolid
(lens, field of view, sensor), Fisheye Lens Polynomial (k0..k4, field of
view, sensor), Mirror Ball, Equiangular Cubemap Face and Central
Cylindrical (angle and height ranges, radius) are exported as Cycles syncs
them (``panorama``) and rendered as Cycles maps film to directions
(lightcuts_core/camera.py); a panoramic type this build does not know
warns and renders as perspective. Depth of field with a panoramic camera is Cycles' (the same
aperture from Lens and F-Stop, the sphere of focus: camera.py).
"""

from __future__ import annotations

import math

import numpy as np

from . import ExportError


def render_resolution(scene) -> tuple[int, int]:
    """Pixel resolution of the render (resolution_percentage applied the way
    Blender does it)."""
    r = scene.render
    width = max(1, (r.resolution_x * r.resolution_percentage) // 100)
    height = max(1, (r.resolution_y * r.resolution_percentage) // 100)
    return int(width), int(height)


def _fit_is_horizontal(sensor_fit: str, width_aspect: float, height_aspect: float) -> bool:
    if sensor_fit == 'HORIZONTAL':
        return True
    if sensor_fit == 'VERTICAL':
        return False
    return width_aspect >= height_aspect


def export_camera(scene, width: int, height: int, camera_object=None) -> tuple[dict, list[str]]:
    """Camera fields of a Scene (keyword arguments) and warnings.

    ``scene`` is the evaluated scene (``depsgraph.scene``); the camera is
    ``scene.camera`` unless ``camera_object`` is given. Raises ExportError
    when there is no usable camera.
    """
    warnings: list[str] = []
    ob = camera_object if camera_object is not None else scene.camera
    if ob is None:
        raise ExportError("No camera: set an active camera in Scene Properties > Scene > Camera")
    if ob.type != 'CAMERA':
        raise ExportError(f"The active camera '{ob.name}' is a {ob.type.lower()} object, not a camera")
    cam = ob.data

    m = np.array(ob.matrix_world, dtype=np.float64)
    if not np.all(np.isfinite(m)):
        raise ExportError(f"Camera '{ob.name}': its transform contains NaN or infinite values")
    rot = m[:3, :3]
    lengths = np.linalg.norm(rot, axis=0)
    if np.any(lengths < 1e-12):
        raise ExportError(f"Camera '{ob.name}': its transform is singular (zero scale)")
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3] = rot / lengths  # scale removed, columns unit
    camera_to_world[:3, 3] = m[:3, 3]

    r = scene.render
    aspect_x = float(r.pixel_aspect_x)
    aspect_y = float(r.pixel_aspect_y)
    if abs(aspect_x - aspect_y) > 1e-6:
        warnings.append("Camera: non-square pixel aspect is not supported; rendering square pixels")
        aspect_x = aspect_y = 1.0
    w_extent = width * aspect_x
    h_extent = height * aspect_y
    larger = max(w_extent, h_extent)
    horizontal = _fit_is_horizontal(cam.sensor_fit, w_extent, h_extent)
    fit = w_extent if horizontal else h_extent
    # Blender's sensor size for the fit dimension.
    if cam.sensor_fit == 'VERTICAL':
        sensor = cam.sensor_height
    else:
        sensor = cam.sensor_width
    ratio = larger / fit  # >= 1 when the fit dimension is the smaller one

    out = {
        "camera_to_world": camera_to_world,
        "clip_start": float(cam.clip_start),
        "clip_end": float(cam.clip_end),
        "width": int(width),
        "height": int(height),
        "camera_shift": np.array([cam.shift_x, cam.shift_y], np.float64) / ratio,
    }
    if cam.type == 'PERSP':
        half_tan = 0.5 * sensor / cam.lens * ratio
        out["camera_type"] = "PERSP"
        out["camera_fov"] = 2.0 * math.atan(half_tan)
    elif cam.type == 'ORTHO':
        out["camera_type"] = "ORTHO"
        out["camera_ortho_scale"] = float(cam.ortho_scale) * ratio
    elif getattr(cam, "panorama_type", "") in PANORAMA_TYPES:
        out.update(panorama(cam, w_extent, h_extent))
    else:
        kind = getattr(cam, "panorama_type", "") or cam.type
        warnings.append(f"Camera '{ob.name}': the panoramic type {kind} is not supported (equirectangular, "
                        "the fisheyes, mirror ball and equiangular cubemap face are); rendering as perspective")
        out["camera_type"] = "PERSP"
        out["camera_fov"] = 2.0 * math.atan(0.5 * sensor / cam.lens * ratio)
    if out["camera_type"] == "PERSP" and not (0.0 < out["camera_fov"] < math.pi - 1e-6):
        raise ExportError(f"Camera '{ob.name}': field of view out of range")
    out.update(depth_of_field(ob, cam, camera_to_world, warnings))
    return out, warnings


# Blender's panorama_type values the core renders (lightcuts_core.camera)
PANORAMA_TYPES = ("EQUIRECTANGULAR", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID", "MIRRORBALL",
                  "FISHEYE_LENS_POLYNOMIAL", "EQUIANGULAR_CUBEMAP_FACE", "CENTRAL_CYLINDRICAL")


def panorama(cam, w_extent: float, h_extent: float) -> dict:
    """The fields of a panoramic camera as Cycles syncs them
    (blender/camera.cpp): the type and its ranges, fov and lens as set;
    the shift in film units (an F12 render's panorama viewplane is [0,1]^2,
    offset by shift_x, shift_y); the fisheye sensor fitted as Cycles does:
    the fit dimension (AUTO: the larger one, with the sensor width) gets
    the sensor size, the other that size times its share of the image."""
    if cam.sensor_fit == 'AUTO':
        horizontal, size = w_extent > h_extent, float(cam.sensor_width)
    elif cam.sensor_fit == 'HORIZONTAL':
        horizontal, size = True, float(cam.sensor_width)
    else:
        horizontal, size = False, float(cam.sensor_height)
    radius = max(float(cam.central_cylindrical_radius), 1e-12)
    if horizontal:
        sensor_w, sensor_h = size, size * h_extent / w_extent
    else:
        sensor_w, sensor_h = size * w_extent / h_extent, size
    return {"camera_type": "PANO", "camera_panorama_type": str(cam.panorama_type),
            "camera_shift": np.array([cam.shift_x, cam.shift_y], np.float64),
            "camera_latitude_min": float(cam.latitude_min), "camera_latitude_max": float(cam.latitude_max),
            "camera_longitude_min": float(cam.longitude_min), "camera_longitude_max": float(cam.longitude_max),
            "camera_fisheye_fov": float(cam.fisheye_fov), "camera_fisheye_lens": float(cam.fisheye_lens),
            "camera_sensor_width": sensor_w, "camera_sensor_height": sensor_h,
            **{f"camera_fisheye_polynomial_k{i}": float(getattr(cam, f"fisheye_polynomial_k{i}"))
               for i in range(5)},
            "camera_cylinder_u_min": float(cam.central_cylindrical_range_u_min),
            "camera_cylinder_u_max": float(cam.central_cylindrical_range_u_max),
            # (Cycles divides the height range by the radius)
            "camera_cylinder_v_min": float(cam.central_cylindrical_range_v_min) / radius,
            "camera_cylinder_v_max": float(cam.central_cylindrical_range_v_max) / radius}


def depth_of_field(ob, cam, camera_to_world: np.ndarray, warnings: list) -> dict:
    """The thin-lens fields of a Scene for a camera with Depth of Field on
    ({} without), as Cycles derives them (blender/camera.cpp):
    aperture radius = lens (m) / (2 f-stop) for perspective and panoramic cameras,
    1 / (2 f-stop) for orthographic ones; focus distance = the focus
    object's distance along the view axis, |dot(view axis, camera - object)|,
    or Focus Distance; Blades (< 3: round) and Rotation."""
    dof = cam.dof
    if not dof.use_dof:
        return {}
    fstop = max(float(dof.aperture_fstop), 1e-5)
    if cam.type == 'ORTHO':
        radius = 1.0 / (2.0 * fstop)
    else:
        radius = float(cam.lens) * 1e-3 / (2.0 * fstop)     # aperturesize = lens / (2 N)
    focus = float(dof.focus_distance)
    if dof.focus_object is not None:
        if getattr(dof, "focus_subtarget", ""):
            warnings.append(f"Camera '{ob.name}': the focus bone '{dof.focus_subtarget}' is not supported; "
                            f"focusing on the origin of '{dof.focus_object.name}'")
        target = np.array(dof.focus_object.matrix_world.translation, np.float64)
        view_axis = camera_to_world[:3, 2]
        focus = abs(float(np.dot(view_axis, camera_to_world[:3, 3] - target)))
    if abs(float(dof.aperture_ratio) - 1.0) > 1e-6:
        warnings.append(f"Camera '{ob.name}': aperture ratio {dof.aperture_ratio:g} (anamorphic bokeh) is not "
                        "supported; rendering a round aperture")
    if not focus > 0:
        warnings.append(f"Camera '{ob.name}': depth of field with focus distance 0; rendered in focus")
        return {}
    blades = int(dof.aperture_blades)
    return {"camera_aperture_radius": radius, "camera_focus_distance": focus,
            "camera_aperture_blades": blades if blades >= 3 else 0,
            "camera_aperture_rotation": float(dof.aperture_rotation)}
