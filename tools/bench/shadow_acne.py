"""Shadow acne against the shadow rays' start offset: a fixed one (the
engine's before session 18, 1e-4 of the scene's diagonal: shadow.proof_offset)
and one scaled to the float precision of each camera hit,

    eps_i = k * (max_c |P_i,c| + t_i) * 2^-23        (t_i: the camera ray's length)

the rounding error of P_i = o + t_i d in float32 (and of Embree's t),
along the geometric normal on the viewer's side; and the engine's own,
shadow.point_offset (k = 2, t bounded by the scene's T = 2 D: row "engine").

    python -m tools.bench.shadow_acne [--scale 4] [--rays 8] [--translate 1e4] [--ks 0,1,4]
    python -m tools.bench.shadow_acne --scale 2 --rays 16 --ks 1,1.5,2,3,4,8   (docs/ACCURACY.md)

For every camera hit at pixel centres (the image at 1/scale of the
scene's resolution), `--rays` directions uniform on the hemisphere of the
geometric normal (grazing ones included: the acne's worst case), traced
to infinity from P_i + eps_i n. Counts per k: rays whose first hit is the
point's own triangle (self-shadowing: a ray leaving a plane cannot meet it
again), and rays whose first hit lies at t < 10 eps_i on any triangle
(acne on a coplanar neighbour, or a genuine contact within 10 eps).
Scenes: the conference room, the benchmark room (boxes sunk into the
floor), and each translated by `--translate` metres along (1, 1, 1)
(large coordinates: the same geometry, |P| ~ 1.7e4).
"""

from __future__ import annotations

import argparse

import numpy as np

from lightcuts_core.camera import generate_rays
from lightcuts_core.raytrace import Tracer
from lightcuts_core.scene import face_normals
from lightcuts_core.shadow import point_offset, proof_offset, shadow_offset

ULP = 2.0 ** -23
KS = (0.0, 0.25, 1.0, 4.0, 16.0, 64.0, 256.0)


def camera_hits(scene, tracer, scale: int, shift: np.ndarray):
    """Camera hits at pixel centres: position (P,3) float32 (as
    render.surface_points: o + t d in float32), t (P,), tri (P,), geometric
    normal (P,3) on the viewer's side."""
    w, h = scene.width // scale, scene.height // scale
    ys, xs = np.mgrid[0:h, 0:w]
    px = ((xs.ravel() + 0.5) * scale).astype(np.float64)
    py = ((ys.ravel() + 0.5) * scale).astype(np.float64)
    o, d = generate_rays(scene, px, py)
    o = (o.astype(np.float64) + shift).astype(np.float32)
    hits = tracer.intersect(o, d)
    ok = hits.tri >= 0
    o, d, t, tri = o[ok], d[ok], hits.t[ok], hits.tri[ok]
    p = (o + d * t[:, None]).astype(np.float32)
    n = face_normals((scene.tri_vertices.astype(np.float64) + shift).astype(np.float32))[tri]
    n = np.where(((n * d).sum(1) > 0)[:, None], -n, n)
    return p, t, tri, n


def hemisphere(n: np.ndarray, rays: int, rng) -> np.ndarray:
    """(P*rays,3) directions uniform on the hemisphere around n (P,3)."""
    n = np.repeat(n.astype(np.float64), rays, axis=0)
    v = rng.normal(size=n.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v = np.where(((v * n).sum(1) < 0)[:, None], -v, v)
    return v.astype(np.float32)


def measure(name, scene, shift, scale, rays, rng, ks=KS):
    verts = (scene.tri_vertices.astype(np.float64) + shift).astype(np.float32)
    tracer = Tracer(verts)
    p, t, tri, n = camera_hits(scene, tracer, scale, shift)
    d = hemisphere(n, rays, rng)
    p_r, n_r, tri_r = np.repeat(p, rays, 0), np.repeat(n, rays, 0), np.repeat(tri, rays)
    unit = (np.abs(p).max(1) + t) * ULP                        # (max|P| + t) 2^-23
    unit_r = np.repeat(unit, rays).astype(np.float64)
    fixed = proof_offset(scene)          # (the engine's offset before shadow.point_offset; with lower bounds now)
    engine = point_offset(p_r, shadow_offset(scene)).astype(np.float64)   # the engine's own (R,)
    print(f"{name}: {p.shape[0]} camera hits, {d.shape[0]} rays, max|P| {np.abs(p).max():.4g} m, "
          f"unit (max|P|+t) 2^-23: median {np.median(unit):.3g} m, max {unit.max():.3g} m; "
          f"fixed offset {fixed:.3g} m")
    rows = ([(f"k={k:g}", k * unit_r) for k in ks] + [("fixed 1e-4 diag", np.full(d.shape[0], fixed))]
            + [("engine", engine)])
    for label, eps in rows:
        origin = (p_r + n_r * eps[:, None].astype(np.float32)).astype(np.float32)
        hits = tracer.intersect(origin, d)
        hit = hits.tri >= 0
        own = hit & (hits.tri == tri_r)
        near = hit & (hits.t < 10 * np.maximum(eps, unit_r))    # (k = 0: 10 units)
        print(f"  {label:>16}: own-triangle hits {own.sum():7d} ({100 * own.mean():.3f}%), "
              f"first hit at t < 10 eps {near.sum():7d} ({100 * near.mean():.3f}%), "
              f"eps median {np.median(eps):.3g} m")
    tracer.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=int, default=4)
    ap.add_argument("--rays", type=int, default=8)
    ap.add_argument("--translate", type=float, default=1e4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", default="conference,room", help="conference, room or a saved .npz scene")
    ap.add_argument("--ks", default=",".join(f"{k:g}" for k in KS), help="the k to measure")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    for name in a.scenes.split(","):
        if name.endswith(".npz"):             # (a saved scene: e.g. tools.bench.city's city.npz)
            from lightcuts_core.scene import load_scene
            scene = load_scene(name)
        elif name == "conference":
            from tools.bench.objscene import conference_scene
            scene = conference_scene(n_lights=64)
        else:
            from lightcuts_core.testscenes import room_with_point_lights
            scene = room_with_point_lights(n_lights=64)
        for shift in (0.0, a.translate):
            measure(f"{name} + {shift:g} m", scene, np.full(3, shift), a.scale, a.rays, rng,
                    tuple(float(k) for k in a.ks.split(",")))


if __name__ == "__main__":
    main()
