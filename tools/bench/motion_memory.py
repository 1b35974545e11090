"""Memory of a motion-blurred render with its steps given up or kept
(motion.render_motion's give_up_scene, as addon/engine.core_render_motion
passes it): the benchmark room (testscenes.room_with_point_lights, 400
lights) with a carpet of --triangles small triangles that moves over the
shutter (each step its own vertices and normals, the rest shared, as the
add-on's export_step makes them), --steps times at 64 x 48 (16 px tiles), max cut 16,
in 2 worker processes, each mode in a Python of its own.

    .venv/bin/python -m tools.bench.motion_memory [--triangles 1000000] [--steps 4]

Prints one JSON line per mode: the parent's RSS and PSS sampled every
0.05 s (tools/bench/city.py's MemoryPoller, /proc/PID/smaps_rollup), their
peak over the render and their peak while each time renders (sampled in
its progress calls), the workers' peak PSS, a hash of the image.
docs/PERFORMANCE.md, "Memory and scale: the night city", has the figures.
Linux only (/proc).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def motion_scene(n_triangles: int, steps: int):
    """MotionScene: the room plus a carpet of n_triangles (a grid of pairs
    on the floor, 2 cm above it) moved 0.1 m along x per time."""
    import numpy as np
    from lightcuts_core import testscenes
    from lightcuts_core.motion import MotionScene
    room = testscenes.room_with_point_lights(400, 64, 48)
    n = max(int(np.sqrt(n_triangles / 2)), 1)
    x, y = np.meshgrid(np.linspace(2.0, 6.0, n + 1, dtype=np.float32), np.linspace(1.5, 4.5, n + 1, dtype=np.float32),
                       indexing="ij")
    p = np.stack([x, y, np.full_like(x, 0.02)], axis=-1)
    a, b, c, d = p[:-1, :-1].reshape(-1, 3), p[1:, :-1].reshape(-1, 3), p[1:, 1:].reshape(-1, 3), p[:-1, 1:].reshape(-1, 3)
    carpet = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    up = np.broadcast_to(np.float32([0, 0, 1]), carpet.shape)
    material = np.concatenate([room.tri_material, np.zeros(len(carpet), np.int32)])
    out = []
    for k in range(steps):
        moved = carpet + np.float32([0.1 * k, 0, 0])
        out.append(dataclasses.replace(room, tri_vertices=np.concatenate([room.tri_vertices, moved]),
                                       tri_normals=np.concatenate([room.tri_normals, up]),
                                       tri_material=material).validate())
    return MotionScene(out, np.linspace(-0.25, 0.25, steps), 0)


def run(mode: str, n_triangles: int, steps: int) -> dict:
    from lightcuts_core.motion import render_motion
    from lightcuts_core.render import RenderSettings
    from tools.bench.city import MemoryPoller, proc_memory
    motion = motion_scene(n_triangles, steps)
    settings = RenderSettings(threads=2, processes=True, max_cut=16, visibility_grid=False, tile_size=16)
    per_step = [dict(rss=0, pss=0) for _ in range(steps)]

    def progress(fraction, tile=None):
        if tile is None:
            k = min(max(int(fraction * steps - 1e-9), 0), steps - 1)
            m = proc_memory()
            for key in ("rss", "pss"):
                per_step[k][key] = max(per_step[k][key], m.get(key, 0))

    with MemoryPoller(period=0.05) as poller:
        result = render_motion(motion, settings, progress=progress, give_up_scene=mode == "given_up")
    mib = lambda b: round(b / 2 ** 20, 1)   # noqa: E731
    parent = poller.peak["parent"]
    return dict(mode=mode, triangles=int(motion_scene_triangles(n_triangles)), steps=steps,
                parent_peak_rss_mib=mib(parent["rss"]), parent_peak_pss_mib=mib(parent["pss"]),
                per_step_rss_mib=[mib(s["rss"]) for s in per_step], per_step_pss_mib=[mib(s["pss"]) for s in per_step],
                workers_peak_pss_mib=[mib(v["pss"]) for k, v in sorted(poller.peak.items()) if k != "parent"],
                workers=result.stats.workers, image=hashlib.sha256(result.radiance.tobytes()).hexdigest()[:12])


def motion_scene_triangles(n_triangles: int) -> int:
    n = max(int((n_triangles / 2) ** 0.5), 1)
    return 2 * n * n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--mode", choices=("kept", "given_up"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.mode:
        print(json.dumps(run(args.mode, args.triangles, args.steps)), flush=True)
        return
    for mode in ("kept", "given_up"):
        subprocess.run([sys.executable, "-m", "tools.bench.motion_memory", "--mode", mode,
                        "--triangles", str(args.triangles), "--steps", str(args.steps)], check=True, cwd=ROOT)


if __name__ == "__main__":
    main()
