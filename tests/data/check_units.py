"""Check the add-on's light/world unit conventions against Cycles, without
the Lightcuts engine: export the lights of each matched scene with
addon/export/lights.py and world.py, render them exactly (every light, one
shadow ray each, Lambert shading, pixel centres; a minimal numpy + embree
renderer written here, tests only) and compare with the converged Cycles
references in tests/data/cycles_<kind>.exr.

    .venv/bin/python tests/data/check_units.py [KIND ...] [--budget N]

Prints, per kind: the global ratio sum(exact)/sum(Cycles) (luminance and per
channel), the mean per-pixel relative luminance error, over pixels whose
reference luminance exceeds 1% of the mean.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]  # (run as a script)

import bpy  # noqa: E402
from embreex import rtcore_scene as rtcs  # noqa: E402
from embreex.mesh_construction import TriangleMesh  # noqa: E402

import matched_scenes  # noqa: E402

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def _load(name, relpath):
    """Import an add-on export module by path (works before addon/__init__.py exists)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, relpath))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


lights_mod = _load("_lc_export_lights", "addon/export/lights.py")
# (a package module: the world's node graphs go through addon/export/nodes.py)
world_mod = importlib.import_module("addon.export.world")


# --------------------------------------------------------------------------
# scene -> triangles, albedo, camera rays
# --------------------------------------------------------------------------
def _material_albedo(mat):
    if mat is None:
        return np.full(3, 0.8)
    if mat.node_tree is not None:
        for node in mat.node_tree.nodes:
            if node.bl_idname in ("ShaderNodeBsdfDiffuse", "ShaderNodeBsdfPrincipled"):
                key = "Color" if node.bl_idname == "ShaderNodeBsdfDiffuse" else "Base Color"
                return np.array(node.inputs[key].default_value[:3], np.float64)
    return np.array(mat.diffuse_color[:3], np.float64)


def scene_triangles(depsgraph):
    """(tri (T,3,3) float32 world space, albedo (T,3) float64)."""
    tris, albedos = [], []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type != "MESH":
            continue
        m = np.array(inst.matrix_world, np.float64)
        me = ob.to_mesh()
        try:
            me.calc_loop_triangles()
            nv, nt = len(me.vertices), len(me.loop_triangles)
            co = np.empty(nv * 3, np.float32)
            me.vertices.foreach_get("co", co)
            idx = np.empty(nt * 3, np.int32)
            me.loop_triangles.foreach_get("vertices", idx)
            mi = np.empty(nt, np.int32)
            me.loop_triangles.foreach_get("material_index", mi)
            co = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
            tris.append(co[idx.reshape(-1, 3)])
            colours = np.array([_material_albedo(s.material) for s in ob.material_slots] or [[0.8] * 3])
            albedos.append(colours[np.minimum(mi, len(colours) - 1)])
        finally:
            ob.to_mesh_clear()
    return np.concatenate(tris).astype(np.float32), np.concatenate(albedos)


def camera_rays(scene):
    """Pixel-centre rays (H*W, 3) origin and unit direction, row 0 = top."""
    cam_ob = scene.camera
    cam = cam_ob.data
    w, h = scene.render.resolution_x, scene.render.resolution_y
    m = np.array(cam_ob.matrix_world, np.float64)
    m[:3, :3] /= np.linalg.norm(m[:3, :3], axis=0)
    big = max(w, h)
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    sx = (jj - w / 2) / big           # in units of the larger dimension
    sy = (h / 2 - ii) / big
    if cam.type == "ORTHO":
        local_o = np.stack([sx * cam.ortho_scale, sy * cam.ortho_scale, np.zeros_like(sx)], -1)
        local_d = np.broadcast_to([0.0, 0.0, -1.0], local_o.shape)
    else:
        t = 2.0 * math.tan(cam.angle / 2)
        local_d = np.stack([sx * t, sy * t, -np.ones_like(sx)], -1)
        local_o = np.zeros_like(local_d)
    o = local_o.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    d = local_d.reshape(-1, 3) @ m[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return o, d


# --------------------------------------------------------------------------
# exact renderer
# --------------------------------------------------------------------------
def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def render_exact(tri, albedo, arrays, world_color, origin, direction, shape):
    """Every light, one shadow ray each, Lambert, both sides shaded (the
    geometric normal flipped towards the viewer, as Cycles' Diffuse BSDF)."""
    es = rtcs.EmbreeScene()
    TriangleMesh(es, np.ascontiguousarray(tri, np.float32))
    res = es.run(origin.astype(np.float32), direction.astype(np.float32), output=1)
    prim = np.asarray(res["primID"])
    tfar = np.asarray(res["tfar"], np.float64)
    hit = prim >= 0
    radiance = np.zeros((origin.shape[0], 3))
    radiance[~hit] = np.asarray(world_color, np.float64)
    p_idx = np.nonzero(hit)[0]
    t = tri[prim[hit]].astype(np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = direction[hit]
    n[np.einsum("ij,ij->i", n, d) > 0] *= -1
    x = origin[hit] + tfar[hit, None] * d
    diag = float(np.linalg.norm(tri.reshape(-1, 3).max(0) - tri.reshape(-1, 3).min(0)))
    eps = 1e-4 * diag
    xo = x + eps * n
    brdf = albedo[prim[hit]] / math.pi
    P = x.shape[0]

    groups = []
    if arrays["omni_position"].shape[0]:
        groups.append(("omni", arrays["omni_position"], arrays["omni_intensity"]))
    if arrays["oriented_position"].shape[0]:
        groups.append(("oriented", arrays["oriented_position"], arrays["oriented_intensity"]))
    if arrays["directional_direction"].shape[0]:
        groups.append(("directional", arrays["directional_direction"], arrays["directional_irradiance"]))
    out = np.zeros((P, 3))
    for kind, pos, inten in groups:
        pos = pos.astype(np.float64)
        inten = inten.astype(np.float64)
        n_l = pos.shape[0]
        block = max(1, (1 << 20) // P)
        for l0 in range(0, n_l, block):
            l1 = min(n_l, l0 + block)
            k = l1 - l0
            if kind == "directional":
                wi = np.broadcast_to(pos[None, l0:l1], (P, k, 3))
                dist = np.full((P, k), 1e4)
                g = np.ones((P, k))
            else:
                v = pos[None, l0:l1] - x[:, None]
                d2 = np.einsum("ijk,ijk->ij", v, v)
                dist = np.sqrt(d2)
                wi = v / dist[..., None]
                if kind == "omni":
                    axis = arrays["omni_spot_axis"][l0:l1].astype(np.float64)
                    cos_half = arrays["omni_spot_cos_half"][l0:l1].astype(np.float64)
                    blend = arrays["omni_spot_blend"][l0:l1].astype(np.float64)
                    c = -np.einsum("ijk,jk->ij", wi, axis)
                    soft = blend > 0
                    width = np.where(soft, (1 - cos_half) * blend, 1.0)
                    spot = np.where(soft, _smoothstep((c - cos_half) / width), (c > cos_half).astype(float))
                    spot = np.where(cos_half < -1, 1.0, spot)
                    g = spot / d2
                else:
                    ln = arrays["oriented_normal"][l0:l1].astype(np.float64)
                    g = np.maximum(0.0, -np.einsum("ijk,jk->ij", wi, ln)) / d2
            cos_r = np.maximum(0.0, np.einsum("ijk,ik->ij", wi, n))
            w = g * cos_r
            live = w > 0
            pi, li = np.nonzero(live)
            vis = np.zeros_like(w)
            if pi.size:
                o = np.ascontiguousarray(xo[pi], np.float32)
                dd = np.ascontiguousarray(wi[pi, li], np.float32)
                far = np.ascontiguousarray(dist[pi, li] * (1 - 1e-5) - eps, np.float32)
                occ = np.asarray(es.run(o, dd, dists=far, query="OCCLUDED"))
                vis[pi, li] = (occ != 0).astype(float)   # 0 = blocked, -1 = clear
            out += (w * vis) @ inten[l0:l1]
    radiance[p_idx] = brdf * out
    return radiance.reshape(*shape, 3)


# --------------------------------------------------------------------------
def export_all(depsgraph, budget, seed=0):
    arrays, warnings = lights_mod.export_lights(depsgraph, budget, seed)
    world_color, world_arrays, w2 = world_mod.export_world(depsgraph, budget, seed)
    for key in ("directional_direction", "directional_irradiance"):
        arrays[key] = np.concatenate([arrays[key], world_arrays[key]]).astype(np.float32)
    return arrays, world_color, warnings + w2


def exact_render_kind(kind, budget=4096, seed=0):
    scene = matched_scenes.build_scene(kind)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    arrays, world_color, warnings = export_all(depsgraph, budget, seed)
    tri, albedo = scene_triangles(depsgraph)
    o, d = camera_rays(scene)
    img = render_exact(tri, albedo, arrays, world_color, o, d,
                       (scene.render.resolution_y, scene.render.resolution_x))
    return img, arrays, warnings


def read_reference(kind):
    import OpenImageIO as oiio
    path = os.path.join(os.environ.get("LC_REF_DIR", HERE), f"cycles_{kind}.exr")
    px = oiio.ImageBuf(path).get_pixels(oiio.FLOAT)
    if px is None:
        raise FileNotFoundError(path)
    return np.asarray(px, np.float64)[..., :3]


def compare(img, ref):
    """dict: ratio (luminance), ratio_rgb, mean_rel_err, bias, pixels."""
    y, yr = img @ LUMINANCE, ref @ LUMINANCE
    mask = yr > 0.01 * yr.mean()
    return {
        "ratio": float(y[mask].sum() / yr[mask].sum()),
        "ratio_rgb": tuple(float(img[mask, c].sum() / ref[mask, c].sum()) for c in range(3)),
        "mean_rel_err": float(np.mean(np.abs(y[mask] - yr[mask]) / yr[mask])),
        "bias": float((y[mask] - yr[mask]).sum() / yr[mask].sum()),
        "p95_rel_err": float(np.percentile(np.abs(y[mask] - yr[mask]) / yr[mask], 95)),
        "pixels": int(mask.sum()),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kinds", nargs="*", default=list(matched_scenes.KINDS))
    ap.add_argument("--budget", type=int, default=4096)
    ap.add_argument("--save", default=None, help="directory for the exact renders (EXR)")
    args = ap.parse_args(argv)
    for kind in args.kinds:
        img, arrays, warnings = exact_render_kind(kind, args.budget)
        c = compare(img, read_reference(kind))
        n = {g: arrays[f"{g}_{'irradiance' if g == 'directional' else 'intensity'}"].shape[0]
             for g in ("omni", "oriented", "directional")}
        print(f"{kind:6s} lights {n}: ratio exact/Cycles {c['ratio']:.4f} "
              f"(RGB {c['ratio_rgb'][0]:.4f} {c['ratio_rgb'][1]:.4f} {c['ratio_rgb'][2]:.4f}), "
              f"mean |rel err| {100 * c['mean_rel_err']:.3f}%, p95 {100 * c['p95_rel_err']:.2f}%, "
              f"bias {100 * c['bias']:+.3f}% over {c['pixels']} px", flush=True)
        for w in warnings:
            print("   warning:", w)
        if args.save:
            sys.path.insert(0, HERE)
            from make_cycles_refs import write_rgb
            write_rgb(os.path.join(args.save, f"exact_{kind}.exr"), img)


if __name__ == "__main__":
    main()
