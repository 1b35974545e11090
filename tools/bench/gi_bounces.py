"""Indirect light per diffuse bounce limit: Cycles against the engine on the conference.

    .venv/bin/python -m tools.bench.gi_bounces [--bounces 1,2,4] [--scale 25] [--samples 512]
        [--seeds 0,1] [--diffuse] [--vpl-clamp M] [--compensation K] [--transparent file|N]
        [--out DIR]

For each limit k of --bounces: Cycles with k diffuse bounces (max bounces
k, glossy and transmission 0, Reflective / Refractive Caustics off as the
engine renders, tools/bench/cycles_reference.cycles_settings; Transparent
bounces the file's unless --transparent N; the engine always reads the
file's), one seed of --samples, and
Cycles at 0 bounces (its direct light); the engine with Indirect Light at
k bounces (defaults unless --vpl-clamp / --compensation), each of --seeds,
its Indirect pass (RenderResult.indirect) averaged over the seeds. Printed:
the image-mean luminance ratios engine / Cycles of the image, of the direct
light (the engine's image minus its Indirect pass, against Cycles at 0) and
of the indirect light (against Cycles at k minus Cycles at 0); with 1 and 2
among the limits, the second bounce alone (2 minus 1: it does not carry
Cycles' direct-light noise); and the indirect light's difference in
20x20-pixel blocks, relative to the image mean. Cycles' images are kept in
--out (default: a directory in the system's temp dir) and reused when
there. Bounce limits count alike (Cycles' kernel limit is the setting plus
one, scene/integrator.cpp; path_state.h ends a path after the scatter that
reaches it, so NEE happens at camera-side vertices 1..k; a VPL deposited at
a particle's k-th hit lights a camera point through k bounces).
"""

from __future__ import annotations

import argparse
import os
import tempfile

import numpy as np

from lightcuts_core.shading import LUMINANCE64 as Y

from tools.bench import gi
from tools.bench.cycles_reference import read_rgb, write_rgb


def blocks(y, b=20):
    """(H//b, W//b) means of the (H,W) image y over b x b pixels."""
    h, w = y.shape
    return y[:h // b * b, :w // b * b].reshape(h // b, b, w // b, b).mean((1, 3))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--blend", default=gi.DEFAULT_BLEND)
    p.add_argument("--bounces", default="1,2,4")
    p.add_argument("--scale", type=int, default=25)
    p.add_argument("--samples", type=int, default=512, help="Cycles' samples (one seed)")
    p.add_argument("--seeds", default="0,1", help="the engine's seeds")
    p.add_argument("--diffuse", action="store_true", help="every material Lambertian (gi.make_diffuse)")
    p.add_argument("--vpl-clamp", type=float, default=None)
    p.add_argument("--compensation", type=int, default=None)
    p.add_argument("--transparent", default="file")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "lightcuts_bench_gi_bounces"))
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    from lightcuts_addon import register
    register()
    ns = argparse.Namespace(blend=a.blend, scale=a.scale, diffuse=a.diffuse, threads=a.threads, caustics="off",
                            transparent=a.transparent, vpl_budget=0, vpl_clamp=a.vpl_clamp,
                            compensation=a.compensation, visibility_grid=False, bounces=0)
    print(f"gi_bounces: {os.path.basename(a.blend)} at --scale {a.scale}, materials "
          f"{'Lambertian' if a.diffuse else 'as in the file'}, Cycles {a.samples} spp caustics off transparent "
          f"{a.transparent}; engine clamp {a.vpl_clamp or 'auto'}, compensation "
          f"{a.compensation if a.compensation is not None else 'default'}, seeds {a.seeds}", flush=True)

    def cycles(k):
        name = f"cycles_b{k}_{a.samples}_s{a.scale}{'_diffuse' if a.diffuse else ''}_t{a.transparent}.exr"
        path = os.path.join(a.out, name)
        if os.path.exists(path):
            return read_rgb(path) @ Y
        ns.bounces = k
        img, seconds, _ = gi.render_cycles(ns, a.samples, 7, a.out)
        write_rgb(path, img, {"lightcuts:samples": a.samples})
        print(f"  cycles {k} bounces: {seconds:.0f} s", flush=True)
        return img @ Y

    def engine(k, seed):
        ns.bounces = k
        scene = gi.open_scene(a.blend, a.scale, a.diffuse)
        scene.render.engine = "LIGHTCUTS"
        scene.lightcuts.seed = int(seed)
        scene.lightcuts.use_indirect = True
        scene.lightcuts.indirect_bounces = int(k)
        scene.lightcuts.use_visibility_grid = False
        if a.vpl_clamp is not None:
            scene.lightcuts.vpl_clamp = a.vpl_clamp
        if a.compensation is not None:
            scene.lightcuts.vpl_compensation = a.compensation
        scene.render.filepath = os.path.join(a.out, f"lightcuts_b{k}_seed{seed}.exr")
        img, stats, record = gi.timed_engine_render(scene)
        result = record["result"]
        radiance = np.asarray(result.radiance, np.float64)[..., :3]
        indirect = np.asarray(result.indirect, np.float64)[..., :3]
        if np.abs(radiance[::-1] - img).mean() < np.abs(radiance - img).mean():   # (row 0 at the top)
            indirect = indirect[::-1]
        print(f"  engine {k} bounces seed {seed}: cut {stats['cut_mean']:.1f}, {stats['vpls']:,} VPLs, "
              f"clamp removes {100 * stats['vpl_clamped_energy']:.2f}%, {stats['time_cpu']:.1f} CPU s", flush=True)
        return img @ Y, indirect @ Y

    c0 = cycles(0)
    seen = {}
    for k in [int(x) for x in a.bounces.split(",")]:
        ck = cycles(k)
        runs = [engine(k, int(s)) for s in a.seeds.split(",")]
        image, indirect = (np.mean([r[i] for r in runs], 0) for i in (0, 1))
        seen[k] = (ck, indirect)
        print(f"{k} bounces: engine / Cycles luminance: image {image.mean() / ck.mean():.4f}, direct "
              f"{(image - indirect).mean() / c0.mean():.4f}, indirect {indirect.mean() / (ck - c0).mean():.4f} "
              f"(Cycles' indirect share {(ck - c0).mean() / ck.mean():.3f}); indirect difference in blocks, "
              f"% of the image mean:", flush=True)
        for row in (blocks(indirect) - blocks(ck - c0)) / ck.mean():
            print("   " + " ".join(f"{100 * v:+5.1f}" for v in row))
    if 1 in seen and 2 in seen:
        (c1, l1), (c2, l2) = seen[1], seen[2]
        print(f"second bounce alone (2 minus 1): engine / Cycles {(l2 - l1).mean() / (c2 - c1).mean():.4f} "
              f"(Cycles' second bounce {(c2 - c1).mean() / c2.mean():.3f} of its image)")


if __name__ == "__main__":
    main()
