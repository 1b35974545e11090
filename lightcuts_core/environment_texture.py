"""The Environment Texture on a surface, as Cycles 5.0's
svm_node_tex_environment (kernel/svm/image.h): the Vector, normalised
(safe_normalize: a zero vector stays zero), is a direction mapped to the
image's (u, v) by the node's projection and looked up with the node's
interpolation and Repeat extension (EnvironmentTextureNode::image_params),
unfiltered (Cycles' SVM images have no mip levels), sRGB bytes converted
after the interpolation (NODE_IMAGE_COMPRESS_AS_SRGB, textures.lookup).

Projections (kernel/camera/projection.h):

- EQUIRECTANGULAR, direction_to_equirectangular: u = 0.5 - atan2(y, x) /
  (2 pi), v = 0.5 + asin(z) / pi (``envmap.direction_to_uv``, the world's
  convention: one home);
- MIRROR_BALL, direction_to_mirrorball (the inverse of the mirror ball seen
  from -Y): d.y -= 1, d /= 2 sqrt(max(-d.y / 2, 0)) where that is > 0,
  u = (d.x + 1) / 2, v = (d.z + 1) / 2.

On a surface the Vector's default is the hit's world position
(SocketType::LINK_POSITION: the direction from the world origin to the
hit); the add-on links it (addon/export/nodes.py).
"""

from __future__ import annotations

import numpy as np

from . import textures as _textures
from .envmap import direction_to_uv

PROJECTIONS = ("EQUIRECTANGULAR", "MIRROR_BALL")


def safe_normalize(v: np.ndarray) -> np.ndarray:
    """(P,3) float64 v / |v|, zero where |v| = 0 (Cycles' safe_normalize)."""
    v = np.asarray(v, np.float64)
    length = np.sqrt(np.sum(v * v, axis=1, keepdims=True))
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def direction_to_mirrorball(d: np.ndarray) -> np.ndarray:
    """(P,2) float64 the mirror ball's (u, v) of (P,3) unit directions."""
    d = np.array(d, np.float64)
    d[:, 1] -= 1.0                                                  # dir.y -= 1
    div = 2.0 * np.sqrt(np.maximum(-0.5 * d[:, 1], 0.0))           # 2 sqrt(max(-dir.y / 2, 0))
    d = np.divide(d, div[:, None], out=d, where=div[:, None] > 0)
    return np.stack([0.5 * (d[:, 0] + 1.0), 0.5 * (d[:, 2] + 1.0)], axis=1)   # ((x + 1) / 2, (z + 1) / 2)


def environment_uv(vector: np.ndarray, projection: str) -> np.ndarray:
    """(P,2) float64 the image coordinates of (P,3) Vector values."""
    if projection not in PROJECTIONS:
        raise ValueError(f"environment texture: projection {projection!r}, expected one of {PROJECTIONS}")
    d = safe_normalize(vector)
    if projection == "MIRROR_BALL":
        return direction_to_mirrorball(d)
    u, v = direction_to_uv(d)
    return np.stack([u, v], axis=1)


def tex_environment(tex: _textures.ImageTexture, vector: np.ndarray, projection: str = "EQUIRECTANGULAR",
                    interpolation: str = "Linear") -> np.ndarray:
    """(P,4) float32 RGBA of the environment image ``tex`` for (P,3) Vector values."""
    return _textures.lookup(tex, environment_uv(vector, projection), None, interpolation, "REPEAT")
