"""Cost of motion blur per sample, and how much cut work the samples of a
pixel share (the case for multidimensional lightcuts, Walter et al. 2006).

    .venv/bin/python tools/bench/bench_motion.py [--scene point_room|area_room] [--samples 16]
        [--width 96] [--height 72] [--threads N] [--error 0.02]

The scene's camera moves 0.25 m sideways and turns 3 deg over the shutter
(every pixel blurs) and its furniture (the triangles above the floor and
inside the walls) slides 0.3 m; the lights stand still (Cycles renders
lights at the shutter's centre). Rendered with S samples per pixel:

- still: spp = S jittered pixel samples, one scene;
- motion: spp = S over S shutter times (motion.py: a scene, a BVH and a
  light tree per time; each time one of the pixel's S stratified samples),
  each sample its own lightcut: as many samples as the still.

Prints seconds, microseconds per sample (wall and CPU: this process and
the worker processes; the CPU figure is the steadier on a loaded machine),
the cut and shadow rays per sample, and the set-up (BVH + light tree) per shutter time, for block cuts
on (the default) and off. Then the sharing measurement: the per-point
cuts (Lightcuts at --error, no block cuts) of the S samples of each pixel
(the S times at its centre; for comparison the S jittered samples of the
still), as the sum of the per-sample cut sizes against the size of the
union of their cut nodes (one light tree: the lights stand still): the
union is what a cut shared by the pixel's samples would need at the
least, so sum / union bounds what one cut over samples x lights could save
on the light side.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from lightcuts_core import testscenes
from lightcuts_core.camera import shutter_times
from lightcuts_core.lightcuts import PointCuts
from lightcuts_core.motion import MotionScene, nearest_step, render_motion
from lightcuts_core.render import Renderer, RenderSettings

SCENES = {"point_room": testscenes.room_with_point_lights, "area_room": testscenes.room_with_area_lights}


def _rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def moving_scene(scene, steps: int) -> MotionScene:
    """``scene`` at ``steps`` shutter times (a centred shutter of 1 frame):
    the camera 0.25 m to its right and 3 deg about z per frame, the
    furniture 0.3 m along x per frame."""
    times = shutter_times(steps, 1.0, "CENTER")
    lo, hi = scene.bounds()
    centroid = scene.tri_vertices.mean(axis=1)
    inner = ((centroid[:, 2] > lo[2] + 0.02) & (centroid[:, 2] < hi[2] - 0.02)
             & np.all(centroid[:, :2] > lo[:2] + 0.02, axis=1) & np.all(centroid[:, :2] < hi[:2] - 0.02, axis=1))
    out = []
    for t in times:
        cam = scene.camera_to_world.copy()
        cam[:3, 3] += cam[:3, 0] * 0.25 * t                     # to the camera's right
        turn = _rot_z(np.radians(3.0) * t)
        cam[:3, :3] = turn[:3, :3] @ cam[:3, :3]
        tris = scene.tri_vertices.copy()
        tris[inner, :, 0] += np.float32(0.3 * t)
        out.append(dataclasses.replace(scene, camera_to_world=cam, tri_vertices=tris).validate())
    return MotionScene(out, times, nearest_step(times))


class _RecordingCuts(PointCuts):
    """PointCuts that keeps its final cut as (point, node) pairs."""

    def finish(self):
        pts, nodes = [], []
        for pt, node, _mgv, err in self.parked._chunks:
            live = err != -np.inf
            pts.append(pt[live])
            nodes.append(node[live])
        self.pairs = (np.concatenate(pts) if pts else np.zeros(0, np.int32),
                      np.concatenate(nodes) if nodes else np.zeros(0, np.int32))
        return super().finish()


def _cut_pairs(scene, settings, pixel_of_sample):
    """(pixel (E,), node (E,)) of the final cuts of every camera hit of
    ``scene`` (its samples: pixel_of_sample maps them to pixels)."""
    renderer = Renderer(scene, threads=settings.threads)
    try:
        order, _w, paths = renderer._camera_paths(scene, settings, None)
        xs, ys = order.xy(slice(0, order.size))
        prim = np.flatnonzero(paths.primary)
        points = paths.points.take(prim)
        cuts = _RecordingCuts(points, renderer.forest, scene, renderer.tracer, settings.error, settings.max_cut,
                              renderer.offset_scale)
        cuts.run()
        pt, node = cuts.pairs
        sample = paths.sample[prim][pt]
        pixel = (ys * scene.width + xs)[pixel_of_sample(sample)]
        return pixel.astype(np.int64), node.astype(np.int64)
    finally:
        renderer.close()


def sharing(pairs) -> tuple[int, int, int]:
    """(sum of the per-sample cut sizes, size of the per-pixel unions of
    their nodes, pixels) of the (pixel, node) pairs of every sample."""
    pixel = np.concatenate([p for p, _ in pairs])
    node = np.concatenate([n for _, n in pairs])
    key = pixel * (int(node.max()) + 1 if node.size else 1) + node
    return int(pixel.size), int(np.unique(key).size), int(np.unique(pixel).size)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", choices=sorted(SCENES), default="point_room")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--width", type=int, default=96)
    ap.add_argument("--height", type=int, default=72)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--error", type=float, default=0.02)
    ap.add_argument("--skip-timing", action="store_true")
    ap.add_argument("--bvh-triangles", type=int, default=1_000_000,
                    help="also time one BVH build of this many triangles (0: skip)")
    args = ap.parse_args(argv)
    scene = SCENES[args.scene](width=args.width, height=args.height)
    motion = moving_scene(scene, args.samples)
    print(f"{args.scene} {args.width}x{args.height}, {scene.n_lights} lights, {scene.n_triangles} triangles, "
          f"{args.samples} samples/px", flush=True)
    if not args.skip_timing:
        for block_cuts in (True, False):
            base = RenderSettings(block_cuts=block_cuts, threads=args.threads, error=args.error)
            # warm: the worker pool, caches
            Renderer(scene, threads=args.threads).render(dataclasses.replace(base, spp=1))
            t0, c0 = time.perf_counter(), time.process_time()
            renderer = Renderer(scene, threads=args.threads)
            still = renderer.render(dataclasses.replace(base, spp=args.samples))
            renderer.close()
            seconds_still, cpu_still = time.perf_counter() - t0, time.process_time() - c0
            t0, c0 = time.perf_counter(), time.process_time()
            blurred = render_motion(motion, dataclasses.replace(base, spp=args.samples))
            seconds_motion, cpu_motion = time.perf_counter() - t0, time.process_time() - c0
            for label, seconds, cpu, res in (("still", seconds_still, cpu_still, still),
                                             ("motion", seconds_motion, cpu_motion, blurred)):
                s = res.stats
                cpu += s.worker_cpu_seconds      # (this process's threads + the worker processes)
                setup = s.times.bvh_build + s.times.tree_build
                steps = max(s.motion_steps, 1)
                print(f"block cuts {'on ' if block_cuts else 'off'} {label:6s}: {seconds:7.2f} s, "
                      f"{1e6 * seconds / s.samples:6.1f} us/sample ({1e6 * cpu / s.samples:6.1f} CPU us/sample), "
                      f"cut {s.cut_mean:6.1f}, "
                      f"{s.shadow_rays / s.samples:6.1f} shadow rays/sample, BVH + light tree "
                      f"{1e3 * setup / steps:6.1f} ms per scene ({steps} scene{'s' if steps > 1 else ''}, "
                      f"{100 * setup / seconds:4.1f}% of the time); phases: cut selection "
                      f"{s.times.cut_selection:5.1f} s, shadow rays {s.times.shadow_rays:5.1f} s, shading "
                      f"{s.times.shading:5.1f} s", flush=True)
    if args.bvh_triangles:
        # what a BVH per shutter time costs on a bigger scene: one Embree build
        from lightcuts_core.raytrace import Tracer
        rng = np.random.default_rng(0)
        centres = rng.random((args.bvh_triangles, 1, 3)).astype(np.float32) * 10
        tris = np.ascontiguousarray(centres + rng.normal(0, 0.01, (args.bvh_triangles, 3, 3)).astype(np.float32))
        t0 = time.perf_counter()
        tracer = Tracer(tris, threads=args.threads)
        seconds = time.perf_counter() - t0
        tracer.close()
        print(f"BVH build of {args.bvh_triangles} triangles: {seconds:.2f} s per shutter time", flush=True)
    # how much cut work the samples of a pixel share
    settings = RenderSettings(block_cuts=False, threads=args.threads, error=args.error, spp=1)
    n = args.width * args.height
    times = [_cut_pairs(step, settings, lambda s: s) for step in motion.steps]
    total, union, pixels = sharing(times)
    print(f"shared cuts, {args.samples} shutter times at the pixel centre: sum of cuts {total / pixels:7.1f} "
          f"nodes/px, union {union / pixels:7.1f} nodes/px (x{total / max(union, 1):.2f}) over {pixels} of "
          f"{n} px", flush=True)
    jittered = dataclasses.replace(settings, spp=args.samples)
    spp = args.samples
    total, union, pixels = sharing([_cut_pairs(scene, jittered, lambda s: s // spp)])
    print(f"shared cuts, {args.samples} jittered pixel samples (still):  sum of cuts {total / pixels:7.1f} "
          f"nodes/px, union {union / pixels:7.1f} nodes/px (x{total / max(union, 1):.2f}) over {pixels} of "
          f"{n} px", flush=True)


if __name__ == "__main__":
    main()
