"""The path state a material is evaluated under: what the Light Path node
reads (Cycles 5.0's kernel/svm/light_path.h, integrator/path_state.h).

Cycles evaluates a surface's shader with a ``path_flag`` and the bounce
counters of the path that reached the point. The engine evaluates a
material in four places, each with the state Cycles has there
(docs/MATERIALS.md, "Light Path: the ray kinds"):

- camera and specular-chain hits (specular.py): the camera ray's flags
  (CAMERA), after a mirror or smooth-glass bounce REFLECT / TRANSMIT with
  GLOSSY | SINGULAR, after a glossy (rough) ray REFLECT | GLOSSY, after a
  rough refraction TRANSMIT | GLOSSY; a straight-through (transparent) ray
  keeps its flags and counts a transparent bounce (path_state_next);
- a shadow ray's transparent blockers (shadow.py): flags SHADOW only
  (shade_shadow.h: ``surface_shader_eval(..., PATH_RAY_SHADOW)``), the
  depths of the path at the shading point, the transparent depth counting
  the blockers crossed, the ray length from the shading point;
- the emission of a mesh light for next-event estimation (addon's
  mesh-light export): flags EMISSION only (light/sample.h
  light_sample_shader_eval), the depths of the shading point;
- the surface a diffuse bounce meets (instant_radiosity.py, a VPL's
  albedo; shadow rays to VPLs stand for those bounce rays): DIFFUSE |
  REFLECT, bounce 1, diffuse bounce 1.

Ray Depth is the path's bounce, plus 1 under SHADOW or EMISSION ("for
light emission and shadow evaluation we are effectively one bounce
further", svm_node_light_path).
"""

from __future__ import annotations

import dataclasses

import numpy as np

# Cycles' PathRayFlag bits (kernel/types.h), the ones Light Path reads.
CAMERA = 1 << 0
REFLECT = 1 << 1
TRANSMIT = 1 << 2
DIFFUSE = 1 << 3
GLOSSY = 1 << 4
SINGULAR = 1 << 5
TRANSPARENT = 1 << 6
VOLUME_SCATTER = 1 << 7
SHADOW = 1 << 8           # PATH_RAY_SHADOW_OPAQUE | _TRANSPARENT as one bit here
EMISSION = 1 << 9


@dataclasses.dataclass
class PathState:
    """The state of P rays at their hits.

    flags        (P,) uint32 the bits above.
    bounce       (P,) int32  Cycles' path bounce (diffuse + glossy + transmission).
    diffuse, glossy, transmission, transparent  (P,) int32 the per-kind counts.
    ray_length   (P,) float32 the hit's distance along its ray (sd->ray_length),
                 or None where no ray is traced (the Light Path output is
                 then 0, and the export warns: addon/export/nodes.py).
    """

    flags: np.ndarray
    bounce: np.ndarray
    diffuse: np.ndarray
    glossy: np.ndarray
    transmission: np.ndarray
    transparent: np.ndarray
    ray_length: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.flags.shape[0])

    @staticmethod
    def of(n: int, flags: int, bounce=0, diffuse=0, glossy=0, transmission=0, transparent=0,
           ray_length=None) -> "PathState":
        """n rays of the same flags; each count an int or an (n,) array."""
        def col(x, dtype=np.int32):
            return np.broadcast_to(np.asarray(x, dtype), (n,)).copy()
        return PathState(col(flags, np.uint32), col(bounce), col(diffuse), col(glossy), col(transmission),
                         col(transparent), None if ray_length is None else col(ray_length, np.float32))

    @staticmethod
    def camera(n: int, ray_length=None) -> "PathState":
        """Camera rays at their first hit."""
        return PathState.of(n, CAMERA, ray_length=ray_length)

    @staticmethod
    def emission(n: int) -> "PathState":
        """A mesh light's emission for next-event estimation from a camera hit
        (PATH_RAY_EMISSION, the shading point's bounce 0); no ray length."""
        return PathState.of(n, EMISSION)

    @staticmethod
    def diffuse_bounce(n: int, ray_length=None, transparent=0) -> "PathState":
        """The hit of a diffuse reflection ray from a camera hit."""
        return PathState.of(n, DIFFUSE | REFLECT, bounce=1, diffuse=1, transparent=transparent,
                            ray_length=ray_length)

    @staticmethod
    def shadow(n: int, transparent=0, ray_length=None) -> "PathState":
        """A shadow ray from a camera hit at a blocker (transparent: the
        blockers crossed before it)."""
        return PathState.of(n, SHADOW, transparent=transparent, ray_length=ray_length)

    def take(self, rows) -> "PathState":
        return PathState(*(None if getattr(self, f.name) is None else getattr(self, f.name)[rows]
                           for f in dataclasses.fields(self)))

    def ray_depth(self) -> np.ndarray:
        """(P,) float32 Light Path's Ray Depth: bounce, + 1 under SHADOW or EMISSION."""
        further = (self.flags & (SHADOW | EMISSION)) != 0
        return (self.bounce + further).astype(np.float32)


def continued_flags(parent: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """(R,) uint32 the flags of continued rays (specular.py): ``flags`` the
    bounce's kind bits, 0 for a straight-through ray, which keeps its
    ``parent``'s (R,) and adds TRANSPARENT (path_state_next's transparent
    case: no bounce counted, the transparent one is)."""
    parent = np.asarray(parent, np.uint32)
    return np.where(np.asarray(flags) == 0, parent | np.uint32(TRANSPARENT), flags).astype(np.uint32)
