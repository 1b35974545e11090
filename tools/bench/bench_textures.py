"""What per-hit materials cost: the benchmark room (lightcuts_core.testscenes,
1,000 point lights) rendered with plain per-material colours, then with
every material a node program: an image texture (512 x 512, mip-mapped,
UV-mapped in metres) on its colour through a Mapping rotation and a Color
Ramp mix, and a tangent-space normal map (512 x 512). Prints both render
times, the surface-evaluation time inside the textured one, and the
overhead (issue 13's target: <= 15%) against the plain scene and
against the same node programs with the plain colours and no normal map
("plain nodes": the same Diffuse and Glossy (GGX) BSDF nodes, so only
the textures, the normal map and their nodes differ).

    .venv/bin/python tools/bench/bench_textures.py [--width 320 --height 240] [--lights 1000] [--repeat 2] [--split]
        [--threads N] [--glossy-samples N] [--per-pixel] [--skip-plain] [--counts]

(--split: also textures only and the normal map only; --threads: tile
threads, default one per core; --glossy-samples: RenderSettings.glossy_samples,
default the engine's (the GGX lobes of the node programs get the glossy
bounce, the plain scene's Phong lobes do not); --per-pixel: also plain nodes
and the normal map only with a cut per pixel (block cuts off), whose cut
sizes are what the image itself asks for: what block cuts add on top is
their bounds' and splits' doing; --skip-plain: not the plain scene (the
overheads against plain nodes only); --counts: the first round's pairs
of the single-point bounds (bounds.error_bound) and of the block bounds
(blockcuts.group_upper_bound_mg), counted in wrappers.) Every render uses
the same settings (block cuts, visibility grid off so no cache is
involved, worker processes off: the shading points are made in this
process either way). The times are the render's wall times and process
CPU, best of --repeat, the scenes interleaved (the machine's load
drifts), their order reversed every other round; then each render's median
and range, and its CPU against plain nodes of the same round (the pairs of
renders closest in time; their median and range over the rounds).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np

from lightcuts_core import blockcuts, bounds
from lightcuts_core import node_programs as sn
from lightcuts_core import surface as surface_module
from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.textures import ImageTexture


def _images(n=512, seed=1):
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    wood = np.ones((n, n, 4), np.float32)
    grain = 0.5 + 0.5 * np.sin(i / n * 40 * math.pi + 3 * np.sin(j / n * 6 * math.pi))
    wood[..., 0] = 0.35 + 0.3 * grain
    wood[..., 1] = 0.22 + 0.2 * grain
    wood[..., 2] = 0.12 + 0.1 * grain
    wood[..., :3] += rng.uniform(-0.03, 0.03, (n, n, 3))
    u = (i + 0.5) / n
    slope = 0.4 * np.cos(2 * math.pi * 12 * u)
    nrm = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    normal = np.ones((n, n, 4), np.float32)
    normal[..., :3] = 0.5 + 0.5 * nrm
    return ImageTexture("wood", np.clip(wood, 0, 1)), ImageTexture("ridges", normal)


def _program(base_colour, specular, exponent, textures=True, normal_map=True):
    """uv -> Mapping (rotation 20 deg, scale 1.5) -> wood texture; a Color
    Ramp on its luminance mixed in; the normal map; a Diffuse BSDF (plus the
    material's own glossy lobe, as in the plain scene, a Glossy BSDF: GGX).
    textures False: the material's plain colour instead of the texture
    chain; normal_map False: the interpolated normal."""
    ramp = np.linspace(0, 1, 256)[:, None] * np.array([[1.0, 0.9, 0.8, 1.0]]) + np.array([[0.1, 0.1, 0.1, 0]])
    ops = [sn.Op("attribute", 0, [], {"name": "uv:"})] if textures or normal_map else []
    colour = [float(c) for c in base_colour]
    if textures:
        ops += [
            sn.Op("mapping", 1, [0, [0.0, 0.0, 0.0], [0.0, 0.0, math.radians(20)], [1.5, 1.5, 1.0]],
                  {"type": "POINT"}),
            sn.Op("tex_image", 2, [1], {"texture": 0, "interpolation": "Linear", "extension": "REPEAT",
                                        "footprint_attr": "uv:", "footprint_scale": 1.5}),
            sn.Op("to_float", 4, [2], {"mode": "color"}),
            sn.Op("table", 5, [4], {"table": np.clip(ramp, 0, 1).tolist(), "mode": "ramp"}),
            sn.Op("mix", 6, [[0.3], 2, 5], {"data_type": "RGBA", "blend": "MULTIPLY"}),
            sn.Op("mix", 7, [[0.5], 6, colour], {"data_type": "RGBA", "blend": "MIX"}),
        ]
        colour = 7
    normal = None
    if normal_map:
        ops += [
            sn.Op("tex_image", 8, [0], {"texture": 1, "interpolation": "Linear", "extension": "REPEAT",
                                        "footprint_attr": "uv:"}),
            sn.Op("normal_map", 10, [[1.0], 8], {"tangent": "tangent:"}),
        ]
        normal = 10
    ops.append(sn.Op("bsdf_diffuse", 11, [colour, normal]))
    if np.max(specular) > 0:
        alpha = math.sqrt(2.0 / (float(exponent) + 2.0))            # n = 2 / alpha^2 - 2
        ops.append(sn.Op("bsdf_glossy", 12, [[float(c) for c in specular], [math.sqrt(alpha)], normal]))
        ops.append(sn.Op("add_shader", 13, [11, 12]))
        return sn.Program(ops, 14, 13, ["uv:", "tangent:"], [0, 1])
    return sn.Program(ops, 12, 11, ["uv:", "tangent:"], [0, 1])


def textured(scene, textures=True, normal_map=True):
    """The same scene with every material a node program (see module doc):
    UVs = the two world axes of each triangle's plane, in metres.
    textures / normal_map: see _program (both False: the materials' plain
    colours through the same BSDF nodes)."""
    v = scene.tri_vertices
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    axis = np.argmax(np.abs(n), axis=1)                       # drop the normal's axis
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]           # (T,2)
    uv = np.take_along_axis(v, np.repeat(keep[:, None, :], 3, axis=1), axis=2).astype(np.float32)
    tangent = np.zeros((v.shape[0], 3, 4), np.float32)
    tangent[np.arange(v.shape[0]), :, keep[:, 0]] = 1.0
    tangent[..., 3] = 1.0
    scene.corner_attributes = {"uv:": uv, "tangent:": tangent}
    scene.textures = list(_images())
    scene.mat_program = tuple(_program(c, s, e, textures, normal_map).to_json()
                              for c, s, e in zip(scene.mat_diffuse, scene.mat_specular, scene.mat_exponent))
    scene.programs = None
    return scene.validate()


def timed_render(scene, settings, repeat):
    renderer = Renderer(scene)
    try:
        best = None
        spent = 0.0
        original = surface_module.evaluate_surface
        for _ in range(repeat):
            clock = [0.0]

            def counted(sc, hit, _orig=original, _clock=clock, **kw):
                t0 = time.perf_counter()
                out = _orig(sc, hit, **kw)
                _clock[0] += time.perf_counter() - t0
                return out
            import lightcuts_core.render as render_module
            render_module.evaluate_surface = counted
            try:
                t0, c0 = time.perf_counter(), time.process_time()
                result = renderer.render(settings)
                elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            finally:
                render_module.evaluate_surface = original
            if best is None or elapsed < best:
                best, spent, best_cpu = elapsed, clock[0], cpu
        return best, spent, result, best_cpu
    finally:
        renderer.close()


def _pct(x):
    return f"{100 * x:+.1f}%"


class _Counting:
    """Counts the (point, node) pairs of bounds.error_bound and the (block,
    node) pairs of blockcuts.group_upper_bound_mg while entered (wrappers
    around the module functions): the context's value is [single-point
    pairs, block pairs]."""

    def __enter__(self):
        self.count = [0, 0]
        self._e, self._g = bounds.error_bound, blockcuts.group_upper_bound_mg
        count, e, g = self.count, self._e, self._g

        def error_bound(kind, points, point_idx, *rest, **kw):
            count[0] += int(np.size(point_idx))
            return e(kind, points, point_idx, *rest, **kw)

        def group_upper_bound_mg(kind, rows, *rest, **kw):
            count[1] += int(rows.shape[0])
            return g(kind, rows, *rest, **kw)
        bounds.error_bound, blockcuts.group_upper_bound_mg = error_bound, group_upper_bound_mg
        return self.count

    def __exit__(self, *exc):
        bounds.error_bound, blockcuts.group_upper_bound_mg = self._e, self._g
        return False


# The renders: name, (textures, normal_map) or None for the scene's own
# plain materials (Phong glossy lobe, no node program).
VARIANTS = {
    "plain": None,
    "plain nodes": (False, False),
    "textured": (True, True),
    "textures only": (True, False),
    "normal map only": (False, True),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--lights", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--split", action="store_true",
                    help="also render textures only and the normal map only")
    ap.add_argument("--threads", type=int, default=None,
                    help="tile threads (default: one per core)")
    ap.add_argument("--glossy-samples", type=int, default=None,
                    help="RenderSettings.glossy_samples (default: the engine's)")
    ap.add_argument("--per-pixel", action="store_true",
                    help="also plain nodes and the normal map only with a cut per pixel")
    ap.add_argument("--skip-plain", action="store_true",
                    help="not the plain scene (overheads against plain nodes only)")
    ap.add_argument("--counts", action="store_true",
                    help="count the first round's single-point and block bound pairs")
    args = ap.parse_args(argv)
    extra = {} if args.glossy_samples is None else {"glossy_samples": args.glossy_samples}
    settings = RenderSettings(visibility_grid=False, processes=False, threads=args.threads, **extra)
    per_pixel = dataclasses.replace(settings, block_cuts=False)
    names = list(VARIANTS)[:3] + (list(VARIANTS)[3:] if args.split else [])
    if args.skip_plain:
        names.remove("plain")
    runs = {name: (name, settings) for name in names}
    if args.per_pixel:
        for name in ("plain nodes", "normal map only"):
            runs[name + ", per pixel"] = (name, per_pixel)
        names += [name + ", per pixel" for name in ("plain nodes", "normal map only")]
    scenes = {}
    for name in dict.fromkeys(variant for variant, _ in runs.values()):
        scene = testscenes.room_with_point_lights(args.lights, args.width, args.height)
        scenes[name] = scene if VARIANTS[name] is None else textured(scene, *VARIANTS[name])
    # interleaved (plain, plain nodes, textured, ...): the machine's load drifts
    best, cpus = {}, {name: [] for name in names}
    counts = {}
    for round_ in range(args.repeat):
        for name in (names if round_ % 2 == 0 else names[::-1]):
            variant, run_settings = runs[name]
            if args.counts and round_ == 0:
                with _Counting() as count:
                    t, spent, result, cpu = timed_render(scenes[variant], run_settings, 1)
                counts[name] = count
            else:
                t, spent, result, cpu = timed_render(scenes[variant], run_settings, 1)
            cpus[name].append(cpu)
            if name not in best or t < best[name][0]:
                best[name] = (t, spent, result)
    t_plain = best[names[0]][0]
    for name in names:
        t, spent, result = best[name]
        print(f"{args.width}x{args.height}, {args.lights} lights, {name}: {t:.2f} s wall "
              f"({100 * (t - t_plain) / t_plain:+.1f}% against {names[0]}; surfaces {spent:.3f} s), "
              f"cut mean {result.stats.cut_mean:.1f}, shadow rays/px {result.stats.shadow_rays_per_pixel:.1f}"
              + (f", single-point bound pairs {counts[name][0]:,}, block bound pairs {counts[name][1]:,}"
                 if name in counts else ""))
    cpu = {name: min(c) for name, c in cpus.items()}
    print(f"process CPU (all threads; steadier than wall time on a shared machine), best of {args.repeat}: "
          + ", ".join(f"{name} {cpu[name]:.2f} s" for name in names))
    print(f"process CPU, median (range) of {args.repeat}: "
          + ", ".join(f"{name} {statistics.median(cpus[name]):.2f} s ({min(cpus[name]):.2f}-{max(cpus[name]):.2f})"
                      for name in names))
    base_cpu = cpus["plain nodes"]
    print(f"against plain nodes of the same round, median (range) of {args.repeat}: "
          + ", ".join(f"{name} {_pct(statistics.median(r))} ({_pct(min(r))} to {_pct(max(r))})"
                      for name in names if name != "plain nodes" and not name.endswith("per pixel")
                      for r in [[c / b - 1 for c, b in zip(cpus[name], base_cpu)]]))
    block_names = [name for name in names if not name.endswith("per pixel")]
    for base in (("plain", "plain nodes") if "plain" in names else ("plain nodes",)):
        print(f"overhead (target <= 15%) against {base}: "
              + ", ".join(f"{name} {100 * (cpu[name] - cpu[base]) / cpu[base]:+.1f}%"
                          for name in block_names if name not in ("plain", base)))
    if args.per_pixel:
        c, n = best["plain nodes, per pixel"][2].stats, best["normal map only, per pixel"][2].stats
        cb, nb = best["plain nodes"][2].stats, best["normal map only"][2].stats
        print(f"normal map only against plain nodes, shadow rays/px: per pixel "
              f"{100 * (n.shadow_rays_per_pixel / c.shadow_rays_per_pixel - 1):+.1f}% (what the image asks for), "
              f"block cuts {100 * (nb.shadow_rays_per_pixel / cb.shadow_rays_per_pixel - 1):+.1f}%; CPU per pixel "
              f"{100 * (cpu['normal map only, per pixel'] / cpu['plain nodes, per pixel'] - 1):+.1f}%")
    print("every run: " + "; ".join(f"{name} " + ", ".join(f"{c:.2f}" for c in cpus[name]) for name in names))


if __name__ == "__main__":
    main()
