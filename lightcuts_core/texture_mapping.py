"""A texture node's own texture mapping (Blender's TexMapping,
node.texture_mapping), as Cycles 5.0.1 applies it before the texture
(scene/shader_nodes.cpp: TextureMapping::compute_transform, compiled as
NODE_TEXTURE_MAPPING: kernel/svm/mapping.h svm_node_texture_mapping, then a
normalize for the Normal type).

The mapping is one affine 3 x 4 matrix M = A * P, where P picks the axes
(row i of P selects the input component mapping_x / _y / _z; NONE gives 0)
and, with T = translate(translation), R = Rz Ry Rx (Euler XYZ rotation),
S = scale(scale):

    POINT:   A = T R S
    TEXTURE: A = (T R S)^-1          (the texture moves, not the point)
    VECTOR:  A = R S
    NORMAL:  A = ((R S)^-1)^T, the result normalised

(TEXTURE and NORMAL clamp each |scale| to >= 1e-5, keeping M invertible.)
Blender's sync (blender/shader.cpp get_tex_mapping) passes translation,
rotation, scale, vector type and the three axes only: the min / max
clamping (use_min, use_max) and the projection (mapping) are not read by
Cycles, so they are not read here either (the export names them).

Shapes: vectors (P, 3) float32; the matrix (3, 4) float32.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

TYPES = ("POINT", "TEXTURE", "VECTOR", "NORMAL")
AXES = ("NONE", "X", "Y", "Z")


@dataclasses.dataclass(frozen=True)
class TextureMapping:
    """The settings Cycles reads of a node's TexMapping."""
    translation: tuple = (0.0, 0.0, 0.0)
    rotation: tuple = (0.0, 0.0, 0.0)      # Euler XYZ, radians
    scale: tuple = (1.0, 1.0, 1.0)
    type: str = "POINT"                     # one of TYPES
    axes: tuple = ("X", "Y", "Z")           # mapping_x, _y, _z: each one of AXES

    def skip(self) -> bool:
        """Cycles' TextureMapping::skip: the identity, no node compiled."""
        return (tuple(self.translation) == (0.0, 0.0, 0.0) and tuple(self.rotation) == (0.0, 0.0, 0.0)
                and tuple(self.scale) == (1.0, 1.0, 1.0) and tuple(self.axes) == ("X", "Y", "Z"))

    def matrix(self) -> np.ndarray:
        """(3, 4) float32 M = A * P of the module docstring."""
        if self.type not in TYPES:
            raise ValueError(f"texture mapping type: expected one of {TYPES}, got {self.type!r}")
        pick = np.zeros((4, 4))
        pick[3, 3] = 1.0
        for row, axis in enumerate(self.axes):
            if axis != "NONE":
                pick[row, AXES.index(axis) - 1] = 1.0      # mmat[row][axis - 1] = 1
        scale = np.array(self.scale, np.float64)
        if self.type in ("TEXTURE", "NORMAL"):
            # keep the matrix invertible: |s| >= 1e-5, signf(0) = +1
            small = np.abs(scale) < 1e-5
            scale = np.where(small, np.where(scale < 0, -1e-5, 1e-5), scale)
        rs = np.eye(4)
        rs[:3, :3] = _euler(self.rotation) * scale[None, :]       # R S
        trs = rs.copy()
        trs[:3, 3] = self.translation                              # T R S
        if self.type == "TEXTURE":
            a = np.linalg.inv(trs)
        elif self.type == "POINT":
            a = trs
        elif self.type == "VECTOR":
            a = rs
        else:
            a = np.eye(4)
            a[:3, :3] = np.linalg.inv(rs[:3, :3]).T                # ((R S)^-1)^T
        return (a @ pick)[:3].astype(np.float32)


def _euler(rotation) -> np.ndarray:
    """(3, 3) R = Rz Ry Rx (Cycles' transform_euler)."""
    x, y, z = (float(a) for a in rotation)
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def apply(matrix, vectors, normalize: bool = False) -> np.ndarray:
    """(P, 3) float32 M v (svm transform_point: v.x M0 + v.y M1 + v.z M2 + M3
    in float32), normalised when normalize (the Normal type; 0 stays 0)."""
    m = np.asarray(matrix, np.float32).reshape(3, 4)
    v = np.asarray(vectors, np.float32)
    out = (v[:, 0:1] * m[:, 0] + v[:, 1:2] * m[:, 1] + v[:, 2:3] * m[:, 2] + m[:, 3]).astype(np.float32)
    if normalize:
        length = np.sqrt(np.einsum("pi,pi->p", out, out))
        out = np.where(length[:, None] > 0, out / np.where(length > 0, length, 1)[:, None], 0).astype(np.float32)
    return out
