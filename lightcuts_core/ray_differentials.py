"""Cycles' compact ray differentials (kernel/geom/differential.h): how wide
one pixel is at a hit, for the Wireframe node's Pixel Size
(svm/wireframe.h).

Cycles carries one float per ray for each differential: dP (metres, the
spread of the ray's origin) and dD (the spread of its unit direction, per
pixel). A camera ray's are the mean lengths over the pixel's x and y steps
(differential_make_compact): perspective and panoramic cameras dP = 0,

    dD = (|D(x+1, y) - D(x, y)| + |D(x, y+1) - D(x, y)|) / 2,

D the unit direction through a raster position (kernel/camera/camera.h:
normalize(Dcenter + cam.dx) - normalize(Dcenter), the pinhole's even with
depth of field); orthographic dP = the pixel's width, dD = 0. Moving the
origin to the near clip plane adds nearclip dD to dP, and each hit adds
t dD (differential_transfer_compact: dP' = dP + t dD); a bounce keeps dD
and starts from the hit's dP (integrate_surface_bsdf_bssrdf_bounce), so on
a camera path

    dP(hit) = dP_0 + dD * (distance travelled from the camera),

which is what ``camera_differentials`` and specular.trace_camera_paths
compute. Rays with no camera behind them (shadow rays, light samples, the
light particles that place VPLs) carry no differential here (None: the
Wireframe's Pixel Size width is then 0, as Cycles' at a light sample:
differential_zero_compact; named by the export).
"""

from __future__ import annotations

import numpy as np


def camera_differentials(scene, px: np.ndarray, py: np.ndarray) -> tuple:
    """(dP_0 (R,), dD (R,)) float32 of the camera rays through raster
    positions (px, py) (R,) in pixels (camera.generate_rays' convention):
    the mean length of the origin's and of the unit direction's steps to
    (px + 1, py) and (px, py + 1). A panoramic camera's rays without a
    neighbour in the image get 0."""
    from .camera import generate_rays
    o, d = generate_rays(scene, px, py)
    ox, dx = generate_rays(scene, px + 1.0, py)
    oy, dy = generate_rays(scene, px, py + 1.0)
    ok = d.any(axis=1) & dx.any(axis=1) & dy.any(axis=1)

    def compact(a, b, c):   # differential_make_compact: (|a - b| + |a - c|) / 2
        return 0.5 * (np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - a, axis=1))

    dp0 = np.where(ok, compact(o.astype(np.float64), ox, oy), 0.0)
    dd = np.where(ok, compact(d.astype(np.float64), dx, dy), 0.0)
    return dp0.astype(np.float32), dd.astype(np.float32)


def needs_differentials(scene) -> bool:
    """Whether a material's program reads the rays' differentials (a
    Wireframe with Pixel Size)."""
    for prog in getattr(scene, "programs", None) or ():
        if prog is not None and any(op.kind == "wireframe" and op.params.get("pixel_size") for op in prog.ops):
            return True
    return False


def pixel_width(dp: np.ndarray, geo_normal: np.ndarray, incoming: np.ndarray) -> np.ndarray:
    """(P,) float32 the Wireframe's pixel width at hits of compact
    differential dp (P,): differential_from_compact(Ng, dP) gives dx = dP a,
    dy = dP b with (a, b) = make_orthonormals(Ng); each projected on the plane
    normal to wi (the direction to the viewer),

        w = (|dx - (dx . wi) wi| + |dy - (dy . wi) wi|) / 2,

    i.e. dP (sqrt(1 - (a . wi)^2) + sqrt(1 - (b . wi)^2)) / 2 for unit wi.
    geo_normal (P,3) the face normal (either side: |a . wi| is the same);
    incoming (P,3) unit, towards the viewer."""
    from .ambient_occlusion import make_orthonormals
    ng = np.asarray(geo_normal, np.float64)
    ng = ng / np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-30)
    wi = np.asarray(incoming, np.float64)
    a, b = make_orthonormals(ng)
    dp = np.asarray(dp, np.float64)
    widths = []
    for axis in (a, b):
        step = dp[:, None] * axis                                                   # dx = dP a
        widths.append(np.linalg.norm(step - np.einsum("pj,pj->p", step, wi)[:, None] * wi, axis=1))
    return (0.5 * (widths[0] + widths[1])).astype(np.float32)                       # (w_x + w_y) / 2
