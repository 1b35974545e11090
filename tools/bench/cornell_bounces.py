"""Indirect light per diffuse bounce limit on the Cornell room, over VPL seeds.

    .venv/bin/python -m tools.bench.cornell_bounces [--bounces 1,2,3,4] [--samples 512]
        [--seeds 0,1,2,3] [--out DIR]

The room of tests/addon/matched_scenes.build_cornell (96 x 72, all
Lambertian, Light Paths > Transparent 8 as the scene sets it) rendered by
Cycles with k diffuse bounces for each k of --bounces and with 0 (its direct
light; matched_scenes.cycles_settings_bounces, one seed of --samples, kept
in --out and reused), and by the engine with Indirect Light at k bounces
(every other setting at its default, as tests/addon/test_indirect_cycles.py
renders it) for each of --seeds. Bounce limits count alike (gi_bounces.py's
docstring). Printed per k: the image-mean luminance ratios engine / Cycles
of the image, the direct light (image minus the Indirect pass, against
Cycles at 0) and the indirect light (against Cycles at k minus Cycles at 0)
as the mean over the seeds with the standard error of that mean, the
per-seed indirect ratios, and the increment from the previous k (the k-th
bounce alone). Last, per seed, the test's figures (mean |rel err| and bias,
check_units.compare) of the k = 4 render against tests/data/cycles_cornell.exr
when 4 is among the limits.

The seeds move the image-mean of the indirect light by about 1%: one seed's
bias (the test's, seed 0) is one draw of the VPLs, not the engine's bias.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def _mean_se(values):
    """(mean, standard error of the mean) of a list of floats."""
    v = np.asarray(values, np.float64)
    return float(v.mean()), (float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan"))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bounces", default="1,2,3,4")
    p.add_argument("--samples", type=int, default=512, help="Cycles' samples (one seed)")
    p.add_argument("--seeds", default="0,1,2,3", help="the engine's seeds")
    p.add_argument("--out", default=os.path.join(tempfile.gettempdir(), "lightcuts_bench_cornell_bounces"))
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    # not tools/bench itself first (its cycles.py would shadow Blender's Cycles add-on)
    sys.path[:] = [q for q in sys.path if os.path.abspath(q or ".") != HERE]
    sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon"), os.path.join(ROOT, "tests", "data")]
    import bpy
    import check_units
    import matched_scenes
    import lightcuts_addon
    from lightcuts_core.shading import LUMINANCE64 as Y
    from tools.bench.cycles_reference import read_rgb, write_rgb
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    from lightcuts_addon import engine as engine_module
    seeds = [int(s) for s in a.seeds.split(",")]
    limits = [int(k) for k in a.bounces.split(",")]
    print(f"cornell_bounces: Cycles {a.samples} spp (seed 3), engine defaults, seeds {a.seeds}", flush=True)

    def cycles(k):
        path = os.path.join(a.out, f"cycles_b{k}_{a.samples}.exr")
        if not os.path.exists(path):
            scene = matched_scenes.build_cornell()
            matched_scenes.cycles_settings_bounces(scene, a.samples, 3, diffuse_bounces=k)
            scene.render.filepath = os.path.join(a.out, f"render_b{k}.exr")
            bpy.ops.render.render(write_still=True)
            write_rgb(path, read_rgb(scene.render.filepath), {"lightcuts:samples": a.samples})
        return read_rgb(path)

    def engine(k, seed, like):
        """(radiance (H,W,3), indirect (H,W,3)) float64, rows as in the Cycles
        image ``like`` (H,W,3) (the result's row 0 may be the bottom)."""
        scene = matched_scenes.build_cornell()
        scene.render.engine = "LIGHTCUTS"
        scene.lightcuts.use_indirect = True
        scene.lightcuts.indirect_bounces = k
        scene.lightcuts.seed = seed
        bpy.ops.render.render()
        record = engine_module.LAST_RENDER
        if record.get("error") is not None:
            raise RuntimeError(record["reports"])
        result = record["result"]
        radiance = np.asarray(result.radiance, np.float64)[..., :3]
        indirect = np.asarray(result.indirect, np.float64)[..., :3]
        if np.abs(radiance[::-1] - like).mean() < np.abs(radiance - like).mean():
            radiance, indirect = radiance[::-1], indirect[::-1]
        return radiance, indirect

    c0 = cycles(0) @ Y
    previous = None
    last = {}
    for k in limits:
        rgb = cycles(k)
        ck = rgb @ Y
        ci = ck - c0
        runs = [engine(k, s, rgb) for s in seeds]
        image = [(r @ Y).mean() / ck.mean() for r, _ in runs]
        direct = [((r - i) @ Y).mean() / c0.mean() for r, i in runs]
        indirect = [(i @ Y).mean() / ci.mean() for _, i in runs]
        line = f"{k} bounces: engine / Cycles image {_mean_se(image)[0]:.4f} +- {_mean_se(image)[1]:.4f}, " \
               f"direct {_mean_se(direct)[0]:.4f}, indirect {_mean_se(indirect)[0]:.4f} +- " \
               f"{_mean_se(indirect)[1]:.4f} (per seed " + " ".join(f"{v:.4f}" for v in indirect) + \
               f"; Cycles' indirect share {ci.mean() / ck.mean():.3f})"
        if previous is not None:
            pk, pci, pind = previous
            inc = [((i @ Y) - pi).mean() / (ci - pci).mean() for (_, i), pi in zip(runs, pind)] \
                if len(pind) == len(runs) else []
            m, se = _mean_se(inc) if inc else (float("nan"),) * 2
            label = f"bounce {k}" if k == pk + 1 else f"bounces {pk + 1}-{k}"
            line += f"; {label} alone {m:.4f} +- {se:.4f} ({(ci - pci).mean() / ck.mean():.3f} of the image)"
        print(line, flush=True)
        previous = (k, ci, [i @ Y for _, i in runs])
        if k == 4:
            last = {s: r for s, (r, _) in zip(seeds, runs)}
    if last:
        ref = read_rgb(os.path.join(ROOT, "tests", "data", "cycles_cornell.exr"))
        bias = []
        for s, r in last.items():
            c = check_units.compare(r, ref)
            bias.append(c["bias"])
            print(f"  4 bounces seed {s} vs tests/data/cycles_cornell.exr: mean |rel err| "
                  f"{100 * c['mean_rel_err']:.2f}%, bias {100 * c['bias']:+.2f}%", flush=True)
        m, se = _mean_se(bias)
        print(f"  bias over the seeds {100 * m:+.2f}% +- {100 * se:.2f}% (standard error)")


if __name__ == "__main__":
    main()
