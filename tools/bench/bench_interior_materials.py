"""What the textured interior's per-hit materials cost (issue 13's
target: "texture lookups, normal maps and the node evaluation together
cost at most 15% of the render time of the same scene with plain
colours"): blend_scenes/interior.blend exported once through the engine
(tools/bench/bench_glossy.export: the matched tests' settings, Glossy
Samples 0; the export is not timed), rendered in this process (one
thread, no worker processes, visibility grid off: CPU seconds comparable
between renders) as exported ("textured") and with plain colours ("plain
colours"): every material whose closures read a per-point input (an image
or procedural texture, a colour attribute, a Normal Map or Bump) keeps its
closures only, each input that a node computed replaced by its average
over the points the textured render evaluated it at (camera and
specular-chain hits, shadow-ray blockers; mean_closure_inputs), a normal
input by none (the interpolated normal). The lights (the TV's emission
lights included), the cuts settings, the camera and the geometry are the
same objects. "plain colours B" is a second copy of the plain scene with
its own Renderer: the plain-vs-plain ratio of the same rounds is the
measurement's noise floor.

    .venv/bin/python tools/bench/bench_interior_materials.py [--size 320x240] [--repeat 7] [--block-cuts on,off]

Prints per render: process CPU (best of --repeat rounds, the variants
interleaved, their order reversed every other round: timers.interleaved_times),
cut mean and shadow rays per pixel; then textured against plain colours
and plain colours B against plain colours of the same round (median and
range over the rounds: the two renders of a round are the closest in time).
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

from lightcuts_core.shading import LUMINANCE  # noqa: E402
from tools.bench import bench_glossy, timers  # noqa: E402

# the closure operations (surface.BATCH_OPS) and the index of each one's Normal input
NORMAL_ARG = {"principled": 5, "bsdf_diffuse": 1, "bsdf_glossy": 2, "dielectric": 2}


@dataclasses.dataclass
class InputMean:
    """Running mean of one closure input over the points it was evaluated at."""

    total: np.ndarray   # (C,) float64: sum over points of the value
    count: int          # points


def _per_point_mean(value, n):
    """((C,) float64 mean over the n points, weight) of a register's value
    ((P,), (P, C), or a constant broadcast to them)."""
    v = np.asarray(value, np.float64)
    if v.ndim == 2:
        return v.mean(axis=0), n
    if v.ndim == 1 and v.shape[0] == n and n != 3:
        return np.array([v.mean()]), n
    return np.atleast_1d(v).reshape(-1), n


def _closure_inputs(program):
    """[(op index, arg index, register)]: the closures' inputs that a
    non-closure op computes (normal inputs included)."""
    from lightcuts_core.surface import BATCH_OPS
    producer = {}
    for op in program.ops:
        producer.update(dict.fromkeys(range(op.out, op.out + 8), op.kind))
    return [(j, k, a) for j, op in enumerate(program.ops) if op.kind in BATCH_OPS
            for k, a in enumerate(op.args) if isinstance(a, int) and producer.get(a) not in BATCH_OPS]


def mean_closure_inputs(scene, settings):
    """{material: {(op index, arg index): InputMean}}: each closure input
    computed by nodes, averaged over every point a render of ``scene`` at
    ``settings`` evaluates the material's program at (node_programs.evaluate
    recorded, one render in this process)."""
    from lightcuts_core import node_programs as sn
    from lightcuts_core import surface
    from lightcuts_core.node_programs.program import _run as run
    from lightcuts_core.render import Renderer
    # the render may parse the programs again: known by their JSON (materials of one program share means)
    by_json: dict = {}
    for m, p in enumerate(surface._programs(scene)):
        if p is not None:
            by_json.setdefault(p.to_json(), []).append(m)
    seen: dict = {}
    means: dict = {}
    evaluate = sn.evaluate

    def recording(program, ctx):
        regs: list = [None] * program.n_registers
        run(program, ctx, regs, program.ops)
        if id(program) not in seen:
            seen[id(program)] = (program, by_json.get(program.to_json(), []), _closure_inputs(program))
        _, materials, inputs = seen[id(program)]
        for j, k, a in inputs:
            mu, w = _per_point_mean(regs[a], ctx.n)
            for m in materials:
                acc = means.setdefault(m, {}).setdefault((j, k), InputMean(np.zeros_like(mu), 0))
                if acc.total.shape == mu.shape:
                    acc.total += mu * w
                    acc.count += w
        bundle = regs[program.surface]
        if not isinstance(bundle, sn.Bundle):
            bundle = sn.Bundle.zeros(ctx.n)
        return sn.resolve(bundle, ctx.normal)

    renderer = Renderer(scene, threads=1)
    sn.evaluate = recording
    try:
        renderer.render(settings)
    finally:
        sn.evaluate = evaluate
        renderer.close()
    return means


def _reads_per_point(program):
    from lightcuts_core.surface import BATCH_OPS
    return bool(program.attributes or program.textures) or any(
        op.kind not in BATCH_OPS and op.kind != "const" for op in program.ops)


def plain_program(program, inputs):
    """A Program with ``program``'s closures only, each input a node
    computed replaced by its mean (``inputs``: mean_closure_inputs' entry of
    the material) and each normal input by None (the interpolated normal)."""
    from lightcuts_core import node_programs as sn
    from lightcuts_core.surface import BATCH_OPS
    ops = []
    for j, op in enumerate(program.ops):
        if op.kind not in BATCH_OPS:
            continue
        args = list(op.args)
        for j2, k, a in _closure_inputs(program):
            if j2 != j:
                continue
            if NORMAL_ARG.get(op.kind) == k:
                args[k] = None
            else:
                acc = inputs[(j, k)]
                args[k] = [float(x) for x in acc.total / max(acc.count, 1)]
        ops.append(sn.Op(op.kind, op.out, args, dict(op.params)))
    return sn.Program(ops, program.n_registers, program.surface).check()


def plain_colours(scene, settings):
    """(the scene with plain colours, materials made plain, materials with
    per-point inputs that no render point reached: kept as they are)."""
    from lightcuts_core import surface
    means = mean_closure_inputs(scene, settings)
    programs, n_changed, unseen = [], 0, []
    for m, (text, program) in enumerate(zip(scene.mat_program, surface._programs(scene) or
                                            [None] * len(scene.mat_program))):
        if program is not None and _reads_per_point(program):
            if m in means:
                text = plain_program(program, means[m]).to_json()
                n_changed += 1
            else:
                unseen.append(m)
        programs.append(text)
    plain = dataclasses.replace(scene)
    plain.mat_program = tuple(programs)
    plain.programs = None
    return plain.validate(), n_changed, unseen


def without_maps(scene):
    """The textured scene with its closures' Normal inputs unlinked (the
    interpolated normal: the Normal Map and Bump nodes' output unused, the
    textures kept): what the normal and bump maps alone add, by difference."""
    from lightcuts_core import node_programs as sn
    from lightcuts_core import surface
    programs = []
    for text, program in zip(scene.mat_program, surface._programs(scene) or [None] * len(scene.mat_program)):
        if program is not None:
            ops = []
            for op in program.ops:
                args = list(op.args)
                if op.kind in NORMAL_ARG and isinstance(args[NORMAL_ARG[op.kind]], int):
                    args[NORMAL_ARG[op.kind]] = None
                ops.append(sn.Op(op.kind, op.out, args, dict(op.params)))
            text = sn.Program(ops, program.n_registers, program.surface, list(program.attributes),
                              list(program.textures)).check().to_json()
        programs.append(text)
    other = dataclasses.replace(scene)
    other.mat_program = tuple(programs)
    other.programs = None
    return other.validate()


def _copy(scene):
    """A second Scene object of the same arrays (its own parsed programs and batches)."""
    other = dataclasses.replace(scene)
    other.programs = None
    return other.validate()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--block-cuts", default="on,off", help="comma-separated on/off")
    args = ap.parse_args(argv)
    import lightcuts_addon
    try:
        lightcuts_addon.register()
    except ValueError:
        pass
    from lightcuts_core.render import Renderer
    w, h = (int(v) for v in args.size.split("x"))
    scene, engine_settings = bench_glossy.export(w, h)
    base = dataclasses.replace(engine_settings, processes=False, threads=1, glossy_samples=0,
                               visibility_grid=False)
    plain, n_changed, unseen = plain_colours(scene, base)
    print(f"interior {w}x{h}: {len(scene.mat_program)} materials, {n_changed} with per-point inputs made plain"
          f"{f' ({len(unseen)} never reached, kept: {unseen})' if unseen else ''}, {len(scene.textures)} images; "
          f"one thread, visibility grid off, Glossy Samples 0", flush=True)
    for m in range(len(plain.mat_program)):
        if plain.mat_program[m] != scene.mat_program[m]:
            ops = [(op.kind, op.args) for op in plain.programs[m].ops]
            print(f"  material {m} plain: {ops}"[:400], flush=True)
    scenes = {"plain colours": plain, "textured": scene, "plain colours B": _copy(plain)}
    names = list(scenes)
    renderers = {name: Renderer(sc, threads=1) for name, sc in scenes.items()}
    try:
        for mode in [m.strip() == "on" for m in args.block_cuts.split(",") if m.strip()]:
            settings = dataclasses.replace(base, block_cuts=mode)
            label = "block cuts" if mode else "a cut per pixel"
            stats, mean_y = {}, {}

            def render(name):
                res = renderers[name].render(settings)
                stats[name] = res.stats
                mean_y[name] = float(np.mean(res.radiance[..., :3].astype(np.float64) @ LUMINANCE))
            t0 = time.time()
            cpu = dict(zip(names, timers.interleaved_times([lambda n=n: render(n) for n in names], args.repeat,
                                                           clock=time.process_time, alternate=True)))
            best = {n: min(c) for n, c in cpu.items()}
            for name in names:
                s = stats[name]
                print(f"{label}, {name}: {best[name]:.2f} CPU s best of {args.repeat} "
                      f"({100 * (best[name] / best['plain colours'] - 1):+.1f}% against plain colours), "
                      f"cut mean {s.cut_mean:.1f}, shadow rays/px {s.shadow_rays_per_pixel:.1f}, mean luminance "
                      f"{mean_y[name]:.4f}; every round "
                      + ", ".join(f"{c:.2f}" for c in cpu[name]), flush=True)
            for name in ("textured", "plain colours B"):
                # the renders of a round are the closest in time: their ratio's median and range over the rounds
                ratio = [t / p - 1 for t, p in zip(cpu[name], cpu["plain colours"])]
                print(f"{label}, {name} against plain colours of the same round, median (range) of "
                      f"{args.repeat}: {100 * statistics.median(ratio):+.1f}% ({100 * min(ratio):+.1f}% to "
                      f"{100 * max(ratio):+.1f}%)", flush=True)
            print(f"{label}: {time.time() - t0:.0f} s wall, load {os.getloadavg()[0]:.1f}", flush=True)
    finally:
        for r in renderers.values():
            r.close()


if __name__ == "__main__":
    main()
