"""Benchmark: the same Lightcuts render in one thread, in T threads and in T
worker processes (workers.py).

    python -m tools.bench.workers [--lights 4000] [--width 640 --height 480]
                                           [--threads T] [--repeat 2] [--no-block-cuts]
                                           [--numpy-loops]

Renders the benchmark room (``testscenes.room_with_point_lights``, the
visibility grid off) with each of the three in turn, `repeat` times (one
round mixes the machine's loads), after one render that starts the worker
pool. Per render it prints the wall time, the CPU time (this process plus
what the workers report: Renderer.worker_cpu_seconds), the CPU inside
Embree (Tracer.cpu_seconds) and their ratio, and checks that every mode
gives the same image. The last lines say how much faster (wall) and how
much cheaper (CPU) the processes were than the threads, medians over the
rounds.

--numpy-loops first measures why: T threads, then T processes, each running
the same numpy loop (multiply, add, sqrt on float32 arrays of 4,096 to
262,144 elements) against one thread alone: CPU per thread and wall time.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import threading
import time

import numpy as np

from lightcuts_core import testscenes
from lightcuts_core.raytrace import default_threads
from lightcuts_core.render import Renderer, RenderSettings


LOOP_ELEMENTS = (4096, 16384, 65536, 262144)
LOOP_TOTAL = 300_000_000  # elements per loop and thread, all calls together (~0.3 s)


def _numpy_loop(size, results=None, key=None):
    """(thread CPU s, wall s) of LOOP_TOTAL elements in calls on `size` floats."""
    rng = np.random.default_rng(0)
    a, b = rng.random(size, np.float32), rng.random(size, np.float32)
    c = np.empty_like(a)
    t0, w0 = time.thread_time(), time.perf_counter()
    for _ in range(max(LOOP_TOTAL // (3 * size), 1)):
        np.multiply(a, b, out=c)
        np.add(c, a, out=c)
        np.sqrt(c, out=c)
    out = (time.thread_time() - t0, time.perf_counter() - w0)
    if results is not None:
        results[key] = out
    return out


def numpy_loops(threads, out=sys.stdout):
    """CPU and wall of the same numpy loop in 1 thread, T threads, T processes."""
    print(f"# the same numpy loop per thread / process: CPU (each) and wall, against 1 thread alone",
          file=out)
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(threads) as pool:
        for size in LOOP_ELEMENTS:
            one_cpu, one_wall = _numpy_loop(size)
            results = {}
            workers = [threading.Thread(target=_numpy_loop, args=(size, results, k)) for k in range(threads)]
            for w in workers:
                w.start()
            for w in workers:
                w.join()
            t_cpu = np.mean([v[0] for v in results.values()])
            t_wall = max(v[1] for v in results.values())
            p = pool.map(_numpy_loop, [size] * threads)
            p_cpu, p_wall = np.mean([v[0] for v in p]), max(v[1] for v in p)
            print(f"{size:7d} floats per call: {threads} threads CPU {t_cpu / one_cpu:.2f}x wall "
                  f"{t_wall / one_wall:.2f}x | {threads} processes CPU {p_cpu / one_cpu:.2f}x wall "
                  f"{p_wall / one_wall:.2f}x", file=out, flush=True)


def run(n_lights, width, height, threads, repeat, block_cuts=True, out=sys.stdout):
    scene = testscenes.room_with_point_lights(n_lights, width, height)
    modes = [("1 thread", 1, False), (f"{threads} threads", threads, False),
             (f"{threads} processes", threads, True)]
    renderers = {name: Renderer(scene, threads=t) for name, t, _ in modes}

    def settings(t, processes):
        return RenderSettings(threads=t, processes=processes, visibility_grid=False, block_cuts=block_cuts)

    print(f"# room_with_point_lights N={n_lights} at {width}x{height}, "
          f"{'block cuts' if block_cuts else 'a cut per pixel'}; the pool's start-up render:", file=out)
    r = renderers[modes[2][0]]
    t0 = time.perf_counter()
    first = r.render(settings(threads, True))
    print(f"# {time.perf_counter() - t0:.2f} s ({first.stats.workers})", file=out, flush=True)
    rows = {name: [] for name, _, _ in modes}
    for _ in range(max(repeat, 1)):
        for name, t, processes in modes:
            r = renderers[name]
            t0, c0 = time.perf_counter(), time.process_time()
            w0, e0 = r.worker_cpu_seconds, r.tracer.cpu_seconds
            res = r.render(settings(t, processes))
            wall = time.perf_counter() - t0
            cpu = time.process_time() - c0 + r.worker_cpu_seconds - w0
            embree = r.tracer.cpu_seconds - e0
            same = bool(np.array_equal(res.radiance, first.radiance))
            rows[name].append((wall, cpu, embree))
            print(f"{name:14s} wall {wall:6.2f} s | CPU {cpu:6.2f} s | Embree CPU {embree:5.2f} s | "
                  f"CPU / Embree CPU {cpu / max(embree, 1e-9):.2f}x | {res.stats.workers}"
                  f"{'' if same else ' | IMAGE DIFFERS'}", file=out, flush=True)
    med = {name: np.median(np.array(v), axis=0) for name, v in rows.items()}
    thr, proc = med[modes[1][0]], med[modes[2][0]]
    print(f"processes against threads (medians): wall {proc[0] / thr[0]:.2f}x, CPU {proc[1] / thr[1]:.2f}x; "
          f"against one thread: wall {proc[0] / med[modes[0][0]][0]:.2f}x", file=out)
    for r in renderers.values():
        r.close()
    return med


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.bench.workers",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--lights", type=int, default=4000)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--threads", type=int, default=None, help="threads and processes (default: all cores)")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--block-cuts", action=argparse.BooleanOptionalAction, default=True)
    parser.add_argument("--numpy-loops", action="store_true", help="first the numpy loops (why processes)")
    args = parser.parse_args(argv)
    threads = args.threads or default_threads()
    if threads < 2:
        parser.error("needs at least 2 threads (--threads 2 on a 1-core machine compares them anyway)")
    if args.numpy_loops:
        numpy_loops(threads)
    run(args.lights, args.width, args.height, threads, args.repeat, args.block_cuts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
