"""Viewport benchmark: the conference room in a 960x540 Rendered viewport.

    .venv/bin/python tools/bench/bench_viewport.py [--runs 3] [--strides 16,4,1]
        [--scene blend_scenes/conference.blend] [--size 960x540] [--first-only]
        [--no-f12] [--stop N] [--before]

The viewport looks through the scene's camera (a camera view filling the
region: Blender's own projection for a 960x540 region, calc_matrix_camera).
It goes the add-on's viewport path below view_draw (addon/viewport.py: the
cached export, depsgraph.updates from a depsgraph_update_post handler as in
view_update, the progressive session's thread). Prints, for the first view
and after each move of every light (``--runs``):

- update: main-thread time of the change (Blender's depsgraph evaluation and
  the add-on's re-export of the lights),
- first: from the change to the first (coarsest) pass,
- full: from the change to the full-resolution pass,

and the F12 time of the same scene at the same size with the render
settings (worker processes, visibility grid; a cold cache and a warm one).
Goal (issue 17): first image within 0.3 s of a change, full image within the
F12 time. The first pass's stride follows the view size
(progressive.pass_strides: the strides printed are those rendered).

``--first-only``: after each move wait for the first pass only and move the
lights again while the finer passes render (dragging a light): the first
image then also waits for the running pass to stop. ``--stop N``: N times, a
new viewport session, its first pass, 0.3 s into the next pass a stop
request: prints how long ``stop()`` took (issue 17: within 0.5 s).
``--before``: the first pass as before it had its own settings (the
session's strides as given, the viewport's error and max cut, a light forest
built at every move) for a ratio from one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# (this folder holds a cycles.py that Blender would take for its add-on)
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != HERE]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(os.path.dirname(here))
    parser.add_argument("--scene", default=os.path.join(root, "blend_scenes", "conference.blend"))
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--strides", default=None, help="coarse to fine, ending with 1 "
                        "(default: progressive.DEFAULT_STRIDES)")
    parser.add_argument("--stop", type=int, default=0, metavar="N", help="time N stop requests")
    parser.add_argument("--before", action="store_true",
                        help="the first pass without its own settings and without the refitted forest")
    parser.add_argument("--no-f12", action="store_true", help="skip the F12 renders")
    parser.add_argument("--first-only", action="store_true",
                        help="after each light move wait for the first pass only, then move the "
                             "lights again while the finer passes render (as when dragging a light)")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))
    from lightcuts_core import progressive
    strides = (progressive.DEFAULT_STRIDES if args.strides is None
               else tuple(int(s) for s in args.strides.split(",")))
    os.environ.setdefault("LIGHTCUTS_CACHE_DIR", tempfile.mkdtemp(prefix="lightcuts-bench-cache-"))

    import bpy
    import lightcuts_addon
    from lightcuts_addon import viewport
    from lightcuts_core.progressive import ProgressiveSession
    lightcuts_addon.register()
    bpy.ops.wm.open_mainfile(filepath=args.scene)
    scene = bpy.context.scene
    scene.render.engine = 'LIGHTCUTS'

    passes = []  # (time, generation, stride)

    if args.before:
        from lightcuts_core.lightforest import LightForest
        LightForest.refit = lambda self, scene: None
        kw_before = dict(first_pass_pixels=None, first_pass_error=0.0, first_pass_max_cut=1 << 30)
    else:
        kw_before = {}

    def factory(*a, **kw):
        session = ProgressiveSession(*a, strides=strides, **kw_before, **kw)
        inner = session.on_pass

        def on_pass(p):
            passes.append((time.perf_counter(), p.generation, p.stride, p.seconds))
            if inner is not None:
                inner(p)
        session.on_pass = on_pass
        return session

    state = viewport.ViewportState(session_factory=factory)
    t0 = time.perf_counter()
    dg = bpy.context.evaluated_depsgraph_get()
    state.update(dg)
    cam = scene.camera
    window = np.array(cam.calc_matrix_camera(dg, x=width, y=height))
    view = viewport.RegionView(width, height, np.array(cam.matrix_world.inverted()), window,
                               (0, 0, width, height))
    state.set_view(view)
    t_update = time.perf_counter() - t0
    handler = lambda sc, depsgraph: state.update(depsgraph)  # noqa: E731
    bpy.app.handlers.depsgraph_update_post.append(handler)

    def wait_final(generation, timeout=3600, first=False):
        p = state.session.wait(lambda p: (first or p.final) and p.generation == generation, timeout)
        if p is None:
            raise SystemExit(f"no final pass: {state.error or state.session.error}")

    def report(label, t_change, update_s, generation):
        mine = [(t, s, sec) for t, g, s, sec in passes if g == generation]
        first = mine[0][0] - t_change
        full = mine[-1][0] - t_change if mine[-1][1] == 1 else float("nan")
        steps = " ".join(f"{s}:{t - t_change:.2f}" for t, s, _ in mine)
        print(f"{label:<18} update {update_s * 1000:7.1f} ms | first {first:6.3f} s (its render "
              f"{mine[0][2]:.3f} s) | full {full:6.2f} s | passes (stride:s) {steps}", flush=True)
        return first, full

    lights = [ob for ob in scene.objects if ob.type == 'LIGHT']
    ex = state.export
    lc = ex.scene(view.camera())
    print(f"{os.path.basename(args.scene)} {width}x{height}: {lc.n_triangles} triangles, {lc.n_lights} "
          f"lights ({len(lights)} light objects), strides "
          f"{progressive.pass_strides(strides, width, height, state.session.first_pass_pixels)}, settings error "
          f"{state.settings.error}, {state.settings.threads or 'all'} threads, tiles {state.settings.tile_size}",
          flush=True)
    wait_final(state.session.generation, first=args.first_only)
    report("first view", t0, t_update, 0)
    results = []
    rng = np.random.default_rng(1)
    for run in range(args.runs):
        generation = state.session.generation
        t_change = time.perf_counter()
        for ob in lights:
            ob.location.x += float(rng.uniform(-0.05, 0.05))
            ob.location.y += float(rng.uniform(-0.05, 0.05))
        bpy.context.evaluated_depsgraph_get().update()
        update_s = time.perf_counter() - t_change
        if state.session.generation == generation:
            raise SystemExit("the light move did not restart the session")
        wait_final(state.session.generation, first=args.first_only)
        results.append(report(f"lights moved #{run + 1}", t_change, update_s, state.session.generation))
    stats = state.session.stats
    print(f"session: {stats.bvh_builds} BVH build(s), {stats.forest_builds} light forest builds, "
          f"{stats.passes} passes; export: {ex.counts}")
    bpy.app.handlers.depsgraph_update_post.remove(handler)
    state.free()

    stops = []
    for trial in range(args.stop):
        trial_state = viewport.ViewportState(session_factory=factory)
        trial_state.update(bpy.context.evaluated_depsgraph_get())
        trial_state.set_view(view)
        if trial_state.session.wait(lambda p: True, 600) is None:
            raise SystemExit(f"no first pass: {trial_state.session.error}")
        time.sleep(0.3)
        inside = trial_state.session.latest.final is False
        t = time.perf_counter()
        ended = trial_state.session.stop(timeout=30)
        stops.append(time.perf_counter() - t)
        print(f"stop #{trial + 1}: {stops[-1]:.3f} s ({'ended' if ended else 'NOT ended'}; "
              f"{'inside a pass' if inside else 'after the final pass'})", flush=True)
        trial_state.session = None

    if not args.no_f12:
        from lightcuts_addon import engine
        r = scene.render
        r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
        for label in ("F12 (cold cache)", "F12 (warm cache)"):
            t = time.perf_counter()
            bpy.ops.render.render()
            rec = engine.LAST_RENDER
            if rec.get("error"):
                raise SystemExit(rec["error"])
            print(f"{label:<18} {time.perf_counter() - t:6.2f} s (engine total "
                  f"{rec['times'].blender_total:.2f} s, {rec['stats'].workers})", flush=True)
    if stops:
        print(f"stop: median {np.median(stops):.3f} s (max {max(stops):.3f})")
    if results:
        first = np.array([f for f, _ in results])
        full = np.array([f for _, f in results])
        print(f"after a light move: first image median {np.median(first):.3f} s (max {first.max():.3f}), "
              f"full image median {np.median(full):.2f} s" if not args.first_only else
              f"after a light move: first image median {np.median(first):.3f} s (max {first.max():.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
