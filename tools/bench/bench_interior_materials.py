"""What the textured interior's per-hit materials cost (issue 13's
target, on the interior): blend_scenes/interior.blend exported once through
the engine (tools/bench/bench_glossy.export: the matched tests' settings,
Glossy Samples 0), rendered in this process (one thread, no worker
processes, visibility grid off: CPU seconds comparable between renders)
as exported and as "plain nodes": the same node programs with every Image
Texture's outputs replaced by constants (the image's mean colour and alpha,
64 x 64 lookups over its UV square) and every Normal Map and Bump node's
output by the interpolated normal (a Geometry Normal), so the textures, the
normal / bump maps and their nodes are what differs.

    .venv/bin/python tools/bench/bench_interior_materials.py [--size 160x120] [--repeat 2] [--block-cuts on,off]

Prints per render: process CPU (best of --repeat, the variants
interleaved, their order reversed every other round), cut mean, shadow rays per pixel, and the overhead against
plain nodes (block cuts; and with --block-cuts on,off also with a cut per
pixel: the cut growth that the image itself asks for), and textured
against plain nodes of the same round (median and range over the rounds).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != HERE]   # (bench_interior's note)
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]

import numpy as np  # noqa: E402

from tools.bench import bench_glossy  # noqa: E402


def texture_means(scene, n=64):
    """(mean RGB (3,), mean alpha) of each of scene.textures over its UV square."""
    from lightcuts_core import textures as tx
    g = (np.arange(n) + 0.5) / n
    uv = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2).astype(np.float32)
    out = []
    for tex in scene.textures:
        rgba = tx.lookup(tex, uv)
        out.append(([float(c) for c in rgba[:, :3].mean(axis=0)], float(rgba[:, 3].mean())))
    return out


def plain_program(text, means):
    """A program's JSON with its image lookups as constants and its normal
    and bump maps as the interpolated normal (see the module docstring);
    returns (JSON, changed)."""
    from lightcuts_core import node_programs as sn
    prog = sn.Program.from_json(text)
    ops, changed = [], False
    for op in prog.ops:
        if op.kind == "tex_image":
            tiles = op.params.get("tiles")
            rgb, alpha = means[int(tiles[0][1] if tiles else op.params["texture"])]
            ops += [sn.Op("const", op.out, [rgb]), sn.Op("const", op.out + 1, [[alpha]])]
            changed = True
        elif op.kind in ("normal_map", "bump"):
            ops.append(sn.Op("geometry", op.out, [], {"which": "normal"}))
            changed = True
        else:
            ops.append(op)
    prog.ops = ops
    return prog.check().to_json(), changed


def plain_nodes(scene):
    means = texture_means(scene)
    programs, n_changed = [], 0
    for text in scene.mat_program:
        if text:
            text, changed = plain_program(text, means)
            n_changed += changed
        programs.append(text)
    plain = dataclasses.replace(scene)
    plain.mat_program = tuple(programs)
    plain.programs = None
    return plain.validate(), n_changed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--block-cuts", default="on", help="comma-separated on/off")
    args = ap.parse_args(argv)
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    from lightcuts_core.render import Renderer
    w, h = (int(v) for v in args.size.split("x"))
    scene, engine_settings = bench_glossy.export(w, h)
    plain, n_changed = plain_nodes(scene)
    print(f"interior {w}x{h}: {len(scene.mat_program)} materials, {n_changed} with textures or normal / bump "
          f"maps made plain, {len(scene.textures)} images", flush=True)
    scenes = {"plain nodes": plain, "textured": scene}
    modes = [m.strip() == "on" for m in args.block_cuts.split(",") if m.strip()]
    renderers = {name: Renderer(sc, threads=1) for name, sc in scenes.items()}
    try:
        for mode in modes:
            settings = dataclasses.replace(engine_settings, processes=False, threads=1, glossy_samples=0,
                                           visibility_grid=False, block_cuts=mode)
            runs = list(scenes)
            cpu, stats = {n: [] for n in runs}, {}
            for round_ in range(args.repeat):
                # interleaved (the machine's load drifts), the order reversed every other round
                for name in (runs if round_ % 2 == 0 else runs[::-1]):
                    c0 = time.process_time()
                    res = renderers[name].render(settings)
                    cpu[name].append(time.process_time() - c0)
                    stats[name] = res.stats
            best = {n: min(c) for n, c in cpu.items()}
            for name in runs:
                s = stats[name]
                print(f"block cuts {'on' if mode else 'off'}, {name}: {best[name]:.2f} CPU s "
                      f"({100 * (best[name] - best['plain nodes']) / best['plain nodes']:+.1f}% against plain nodes), "
                      f"cut mean {s.cut_mean:.1f}, shadow rays/px {s.shadow_rays_per_pixel:.1f}; every run "
                      + ", ".join(f"{c:.2f}" for c in cpu[name]), flush=True)
            # the two renders of a round are the closest in time: their ratio, median and range over the rounds
            ratio = [t / p - 1 for t, p in zip(cpu["textured"], cpu["plain nodes"])]
            print(f"block cuts {'on' if mode else 'off'}, textured against plain nodes of the same round, "
                  f"median (range) of {args.repeat}: {100 * statistics.median(ratio):+.1f}% "
                  f"({100 * min(ratio):+.1f}% to {100 * max(ratio):+.1f}%)", flush=True)
    finally:
        for r in renderers.values():
            r.close()


if __name__ == "__main__":
    main()
