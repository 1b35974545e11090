"""Where a frame's memory goes: the peak of each phase of a render (camera
rays, the VPL clamp's probe, the error floor's pre-pass, the adaptive
visibility grid's pre-pass, the tiles) and the allocations alive at each
phase's peak, by site (file:line), so that the image-sized ones show.

    .venv/bin/python -m tools.bench.frame_memory [--scene conference|PATH.npz] [--size 640x480]
        [--indirect] [--error-floor 0.03] [--threads 2] [--in-threads] [--min-mib 1] [--cache-dir DIR]
        [--max-cut M] [--camera-batch SAMPLES] [--camera-only SAMPLES,SAMPLES --repeat 2]
        [--clamp-block PAIRS]

--scene conference: the LBL conference room (tools/bench/objscene.py, 4,000
lights); a .npz path: a saved scene (e.g. /tmp/lc-city/city.npz made by
``python -m tools.bench.city``) rendered at --size (its camera kept).
RenderSettings' defaults otherwise (block cuts, the adaptive grid), tiles
in --threads worker processes (--in-threads: threads, so that the tiles'
own allocations are traced here too).

Figures, from tracemalloc in this process (numpy's arrays are traced): per
phase its own peak over the memory traced at its start
(memory.traced_peak), and the sites holding at least --min-mib MiB in a
snapshot taken by a sampling thread (every 20 ms) whenever the phase's
traced memory reached a new high (so: near its peak; a temporary that
lives shorter than 20 ms can be missed, the phase's peak cannot). Then the
process's peak RSS (getrusage ru_maxrss) and each worker process's VmHWM
(/proc), and the parent's VmRSS and VmSize before and after the
visibility grid's pilot releases its block-cut buffers
(blockcuts.release_spares). A site whose bytes grow with the pixels
between two --size runs is image-sized; one that stays is bounded by
tiles or batches.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import resource
import sys
import threading
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

MiB = float(1 << 20)
PHASES = (("camera rays", "_camera_paths"), ("clamp probe", "_clamped_energy"),
          ("error floor", "frame_error_floor"), ("grid pre-pass", "frame_visibility"))


class SiteSampler:
    """A thread that snapshots tracemalloc whenever the traced memory of the
    current phase reaches a new high; best[phase] = (bytes, snapshot)."""

    def __init__(self, period=0.02):
        self.period, self.phase, self.best = period, "other", {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.wait(self.period):
            self.sample()

    def sample(self):
        phase = self.phase
        current = tracemalloc.get_traced_memory()[0]
        if current > self.best.get(phase, (0, None))[0] * 1.02:
            self.best[phase] = (current, tracemalloc.take_snapshot())

    @contextlib.contextmanager
    def in_phase(self, name):
        outer, self.phase = self.phase, name
        try:
            yield
        finally:
            self.sample()
            self.phase = outer

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def vm_status(field="VmRSS"):
    """This process's resident memory now (bytes, /proc/self/status VmRSS;
    field "VmSize": its address space)."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith(field + ":")) * 1024


def load(args):
    w, h = (int(v) for v in args.size.split("x"))
    if args.scene == "conference":
        from tools.bench.objscene import conference_scene
        return conference_scene(n_lights=4000, width=w, height=h)
    from lightcuts_core.scene import load_scene
    return dataclasses.replace(load_scene(args.scene), width=w, height=h)


def camera_only(renderer, scene, settings, batches, repeat):
    """The camera rays alone at each batch size (CAMERA_BATCH_SAMPLES),
    alternated: process CPU seconds (Embree's threads included) and own
    peak (traced_peak) per run."""
    from lightcuts_core import memory, render as render_module
    resolved, _ = settings.resolve()
    tracemalloc.start()
    print(f"# {scene.width}x{scene.height}: camera rays (Renderer._camera_paths) per batch size")
    for r in range(repeat):
        for b in batches:
            render_module.CAMERA_BATCH_SAMPLES = b
            c0 = time.process_time()
            with memory.traced_peak() as p:
                out = renderer._camera_paths(scene, resolved, None)
            cpu = time.process_time() - c0
            print(f"run {r + 1}: batches of {b:>9,} samples: CPU {cpu:6.2f} s, own peak {p.bytes / MiB:8.1f} MiB, "
                  f"{len(out[2].points):,} shading points")
            del out
    tracemalloc.stop()
    renderer.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="conference")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--indirect", action="store_true")
    ap.add_argument("--error-floor", type=float, default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--in-threads", action="store_true")
    ap.add_argument("--max-cut", type=int, default=None)
    ap.add_argument("--min-mib", type=float, default=1.0)
    ap.add_argument("--cache-dir", default=None, help="the grid's cache folder (default: a new empty one)")
    ap.add_argument("--camera-batch", type=int, default=None, help="render.CAMERA_BATCH_SAMPLES (default: as is)")
    ap.add_argument("--camera-only", default=None, metavar="SAMPLES,SAMPLES",
                    help="only the camera rays (Renderer._camera_paths) at each batch size, alternated "
                         "--repeat times: CPU seconds and own peak")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--private-scene", action="store_true",
                    help="the Renderer's scene in private arrays, copied per render for the workers "
                         "(scene_block.SCENE_BLOCK False, as before session 13)")
    ap.add_argument("--clamp-block", type=int, default=None,
                    help="render.CLAMP_PROBE_BLOCK_PAIRS, the clamp probe's pairs at once (default: as is)")
    args = ap.parse_args(argv)

    from lightcuts_core import memory, render as render_module, workers
    if args.camera_batch:
        render_module.CAMERA_BATCH_SAMPLES = args.camera_batch
    if args.clamp_block:
        render_module.CLAMP_PROBE_BLOCK_PAIRS = args.clamp_block
    from lightcuts_core.render import Renderer, RenderSettings
    scene = load(args)
    extra = {} if args.max_cut is None else dict(max_cut=args.max_cut)
    if args.error_floor is not None:
        extra["error_floor"] = args.error_floor
    import tempfile
    cache_dir = args.cache_dir or tempfile.mkdtemp(prefix="lc-frame-memory-")   # (a first render: the pilot runs)
    settings = RenderSettings(threads=args.threads, processes=not args.in_threads, indirect=args.indirect,
                              visibility_cache_dir=cache_dir, **extra)
    t0 = time.perf_counter()
    from lightcuts_core import scene_block
    scene_block.SCENE_BLOCK = not args.private_scene
    renderer = Renderer(scene, threads=args.threads)
    scene = renderer.scene   # (held: the loaded arrays freed, as render() leaves them; scene_block.py)
    if args.camera_only:
        return camera_only(renderer, scene, settings, [int(v) for v in args.camera_only.split(",")], args.repeat)
    if args.indirect:
        renderer.light_setup(settings)   # (the VPLs traced before the clock, as the set-up)
    t_setup = time.perf_counter() - t0
    if not args.in_threads:
        workers.shared_pool(args.threads)
    sampler = SiteSampler()
    peaks = {}

    def traced(phase, method):
        original = getattr(Renderer, method)

        def wrapper(self, *a, **k):
            with sampler.in_phase(phase), memory.traced_peak() as p:
                out = original(self, *a, **k)
            peaks[phase] = max(peaks.get(phase, 0), p.bytes)
            return out
        setattr(Renderer, method, wrapper)

    for phase, method in PHASES:
        traced(phase, method)
    from lightcuts_core import blockcuts
    released = []   # (allocated bytes, VmRSS before, after) of each release of the pilot's block-cut spares

    def release_measured(original=blockcuts.release_spares):
        held, before, size = blockcuts.spare_bytes(), vm_status(), vm_status("VmSize")
        original()
        released.append((held, before, vm_status(), size, vm_status("VmSize")))
    blockcuts.release_spares = release_measured
    tracemalloc.start(1)
    base = tracemalloc.get_traced_memory()[0]
    with sampler, sampler.in_phase("render (rest: frame, tiles)"), memory.traced_peak() as whole:
        t1 = time.perf_counter()
        result = renderer.render(settings)
        t_render = time.perf_counter() - t1
    tracemalloc.stop()
    s = result.stats
    print(f"# {args.scene} {scene.width}x{scene.height}: {s.samples:,} samples, {s.shading_points:,} shading "
          f"points ({s.secondary_points:,} secondary), {s.lights:,} lights, cut mean {s.cut_mean:.1f}, "
          f"{s.workers}; set-up {t_setup:.1f} s, render {t_render:.1f} s; traced before render() "
          f"{base / MiB:.1f} MiB")
    t = s.times
    print(f"camera batches of {render_module.CAMERA_BATCH_SAMPLES:,} samples; phases: camera rays "
          f"{t.camera_rays:.1f} s, grid pre-pass {t.preprocess:.1f} s, error floor "
          f"{t.error_floor:.1f} s, time_total {s.time_total:.1f} s")
    print(f"render() peak over its start {whole.bytes / MiB:,.1f} MiB "
          f"({whole.bytes / max(s.pixels, 1):.0f} B per pixel)")
    for phase, _ in PHASES:
        if phase in peaks:
            print(f"  {phase:14s} own peak {peaks[phase] / MiB:9.1f} MiB "
                  f"({peaks[phase] / max(s.shading_points, 1):6.1f} B per shading point)")
    for phase, (held, snap) in sampler.best.items():
        print(f"\n## {phase}: {held / MiB:,.1f} MiB traced at its highest sample; sites >= {args.min_mib} MiB")
        for st in snap.statistics("lineno"):
            if st.size < args.min_mib * MiB:
                break
            frame = st.traceback[0]
            where = os.path.relpath(frame.filename, ROOT) if frame.filename.startswith(ROOT) else \
                os.path.basename(frame.filename)
            print(f"  {st.size / MiB:9.1f} MiB in {st.count:5d} blocks  {where}:{frame.lineno}")
    for held, before, after, size, size_after in released:
        print(f"\nthe pilot's block-cut spares released: {held / MiB:,.1f} MiB allocated, parent VmRSS "
              f"{before / MiB:,.1f} -> {after / MiB:,.1f} MiB, VmSize {size / MiB:,.1f} -> {size_after / MiB:,.1f} MiB")
    print(f"\nparent ru_maxrss {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:,.0f} MiB")
    pool = workers._POOL
    for w in (pool.workers if pool is not None else []):
        try:
            with open(f"/proc/{w.proc.pid}/status") as f:
                hwm = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
            print(f"worker {w.index} VmHWM {hwm / 1024:,.0f} MiB")
        except (OSError, StopIteration):
            pass
    renderer.close()


if __name__ == "__main__":
    main()
