"""The hit points a program is evaluated at (``Context``) and the side they
are seen from (``backfacing``, ``viewer_side``, ``_normal_arg``).

Follows Cycles' ShaderData (intern/cycles/kernel/types.h) as
shader_setup_from_ray fills it (kernel/geom/shader_data.h: sd->P, sd->N,
sd->Ng, sd->wi; SD_BACKFACING, sd->N and sd->Ng negated on a backfacing
hit).
"""

from __future__ import annotations

import numpy as np

from .. import path_state
from .values import _v


class Context:
    """The hit points one program is evaluated at (P points).

    ``attribute_fn(name) -> (P,C) float32 or None`` interpolates a
    per-corner attribute; ``gradient_fn(name) -> (P,C,3)`` its world-space
    gradient along the triangle (for bump's shifted evaluations).
    ``occluder``: an ambient_occlusion.Occluder (the scene's ray tracer, for
    the Ambient Occlusion node's rays) or None (AO 1: no rays here).
    """

    occluder = None

    def __init__(self, n, position, normal, geo_normal, incoming, footprint, attribute_fn,
                 gradient_fn=None, textures=(), camera_to_world=None, window_fn=None, path=None,
                 triangles_fn=None, dP=None):
        self.n = int(n)
        # (P,) the points' triangles (the Bevel's own object), or None
        self.tri = None
        # (P,) Cycles' min_ray_pdf of the points' paths (the Bevel's rule), or None (inf)
        self.min_ray_pdf = None
        # (P,) Cycles' compact ray differential of position at each point
        # (sd->dP, metres: ray_differentials.py), or None (no camera ray)
        self.dP = dP
        # path_state.PathState of the rays that reached the points (Light
        # Path); None: camera rays of unknown length
        self.path = path_state.PathState.camera(self.n) if path is None else path
        # triangles_fn() -> (P,3,3) world-space corners of each point's triangle, or None
        self.triangles_fn = triangles_fn
        # window_fn(position (P,3)) -> (P,3) the Texture Coordinate's Window, or None
        self.window_fn = window_fn
        # (4,4) Cycles' camera-to-world (Vector Transform's camera space); None = identity
        self.camera_to_world = camera_to_world
        self.position = position
        self.normal = normal
        self.geo_normal = geo_normal
        self.incoming = incoming
        self.footprint = footprint
        self._attribute_fn = attribute_fn
        self._gradient_fn = gradient_fn
        self.textures = textures
        self._cache: dict = {}
        self.offset = None  # (P,3) world shift of a bump evaluation

    def attribute(self, name: str) -> np.ndarray:
        if name not in self._cache:
            value = self._attribute_fn(name)
            if value is None:
                value = np.zeros((self.n, 4 if name.startswith(("color:", "tangent:")) else 3), np.float32)
            if self.offset is not None and self._gradient_fn is not None and not name.startswith("tangent:"):
                grad = self._gradient_fn(name)
                if grad is not None:
                    value = value + np.einsum("pcj,pj->pc", grad, self.offset)
            self._cache[name] = np.asarray(value, np.float32)
        return self._cache[name]

    def shifted(self, offset: np.ndarray) -> "Context":
        """The same points moved by ``offset (P,3)`` along their surface."""
        ctx = Context(self.n, self.position + offset, self.normal, self.geo_normal, self.incoming,
                      self.footprint, self._attribute_fn, self._gradient_fn, self.textures, self.camera_to_world,
                      self.window_fn, self.path, self.triangles_fn, self.dP)
        ctx.offset = offset if self.offset is None else self.offset + offset
        ctx.occluder = self.occluder
        ctx.tri = self.tri
        ctx.min_ray_pdf = self.min_ray_pdf
        return ctx


def _normal_arg(ctx, x):
    """A closure's (or Bump's) Normal input in the engine's convention: the
    unflipped side (render.surface_points faces it to the viewer). Node
    values are Cycles' (sd->N on the viewer's side: Geometry, Normal Map,
    Bump outputs negated on a backfacing hit), so a linked normal is
    negated back there; unlinked: the shading normal."""
    if x is None:
        return ctx.normal
    n = viewer_side(ctx, _v(x, ctx.n))
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 1e-12, n / np.maximum(length, 1e-30), ctx.normal)


def backfacing(ctx) -> np.ndarray:
    """(P,) bool: the hit seen from behind, wi . Ng < 0 (Cycles'
    shader_setup_from_ray, SD_BACKFACING; wi = ctx.incoming points towards
    the viewer)."""
    return np.sum(np.asarray(ctx.geo_normal, np.float64) * np.asarray(ctx.incoming, np.float64), axis=1) < 0


def viewer_side(ctx, v) -> np.ndarray:
    """(P,3) v negated where the hit is backfacing: Cycles' sd->N = -N and
    sd->Ng = -Ng there (shader_setup_from_ray)."""
    return np.where(backfacing(ctx)[:, None], -v, v).astype(np.float32)
