"""The VPLs' power by bounce on the conference room, per seed: how much of
the lights' flux the particles deposit (instant_radiosity.generate_vpls).

    .venv/bin/python -m tools.bench.gi_vpl_power [--vpls 200000] [--seeds 0,1,2,3] [--scale 25]

Exports blend_scenes/conference.blend (the add-on's export, indirect light
on) and traces --vpls VPLs with 4 bounces for each seed; prints, per seed,
the VPLs' count and the luminance of their power pi J summed (W), in total
and for each bounce, then the mean over the seeds with its standard error.
Run on two versions of the core (e.g. a `git archive` of main with
PYTHONPATH pointing at it) to compare what their particles deposit.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from tools.bench.gi import DEFAULT_BLEND, open_scene


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blend", default=DEFAULT_BLEND)
    parser.add_argument("--scale", type=int, default=25)
    parser.add_argument("--vpls", type=int, default=200000)
    parser.add_argument("--bounces", type=int, default=4)
    parser.add_argument("--seeds", default="0,1,2,3")
    args = parser.parse_args(argv)
    import bpy
    from lightcuts_addon import register
    register()
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core import instant_radiosity
    from lightcuts_core.raytrace import Tracer
    from lightcuts_core.shading import LUMINANCE64
    scene = open_scene(args.blend, args.scale)
    scene.lightcuts.use_indirect = True
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), scene.lightcuts).scene
    tracer = Tracer(exported.tri_vertices)
    totals = []
    print(f"gi_vpl_power: {instant_radiosity.__file__}, {args.vpls} VPLs, {args.bounces} bounces")
    print("| seed | VPLs | power (lum., W) | " + " | ".join(f"bounce {b}" for b in range(1, args.bounces + 1)) + " |")
    print("|---:|---:|---:|" + "---:|" * args.bounces)
    try:
        for seed in (int(s) for s in args.seeds.split(",")):
            vpls = instant_radiosity.generate_vpls(exported, tracer, args.vpls, bounces=args.bounces, seed=seed)
            y = vpls.power.astype(np.float64) @ LUMINANCE64                  # pi J per VPL, luminance
            totals.append(float(y.sum()))
            per = " | ".join(f"{y[vpls.bounce == b].sum():.3f}" for b in range(1, args.bounces + 1))
            print(f"| {seed} | {len(vpls):,} | {y.sum():.3f} | {per} |", flush=True)
    finally:
        tracer.close()
    t = np.asarray(totals)
    se = t.std(ddof=1) / math.sqrt(t.size) if t.size > 1 else 0.0
    print(f"mean power {t.mean():.3f} W, standard error {se:.3f}")


if __name__ == "__main__":
    main()
