"""Memory and scale of a real scene: the night city (issue 16, item 4).

    .venv/bin/python -m tools.bench.city [--workdir /tmp/lightcuts-city] [--scale 0.25]
        [--max-cut 1000] [--error 0.02] [--threads 2] [--modes copies,shared,held] [--full-frame-max-cut 0]

1. blend_scenes/make_city.py builds city.blend in --workdir when it is
   missing (576 towers as linked duplicates of 8 meshes, 1,200 collection
   instances of a street lamp: ~2.46M triangles in the world, ~71k lit
   window triangles, 1920 x 1080).
2. Export, in a Python of its own: the file opened through bpy, the
   evaluated depsgraph exported by the add-on (addon/export/scene.py:
   instances flattened to world-space triangles), saved as city.npz. Prints
   the export time (the depsgraph's evaluation excluded), the scene's
   triangles and lights, the arrays' bytes and the process's peak RSS.
3. Render, in a Python of its own per mode, at --scale of 1920 x 1080 (the
   same camera; 0.25: 480 x 270) with Lightcuts' defaults (block cuts, the
   adaptive visibility grid, error --error, max cut --max-cut) in --threads
   worker processes: "copies" pickles the set-up to every worker by value
   (workers.SHARE_MEMORY False, as before), "shared" puts its large arrays
   in one block of shared memory per render (shared_arrays.py) beside the
   parent's private arrays (scene_block.SCENE_BLOCK False), "held" (the
   default since session 13) holds the Renderer's scene and forest in
   blocks made with the Renderer, whose views the parent uses and the
   render's set-up references (scene_block.py): one copy on the machine. Prints the phases'
   times (load, light tree, BVH, grid preprocess, tiles) and the peak
   memory of the parent and of each worker, sampled every 0.2 s during the
   render from /proc/PID/smaps_rollup (RSS and PSS: a page shared by k
   processes counts 1/k in each one's PSS, so PSS adds up to what the
   machine holds) and VmHWM (the kernel's peak RSS). Then each worker is
   sent the set-up once more (WorkerPool.probe) and says how many of its
   set-up bytes are views of the shared block and how many are private.
4. --full-frame-max-cut M > 0: one more render at the full 1920 x 1080,
   shared, with max cut M (a bounded-time run: its image is coarse; what it
   shows is the per-pixel buffers' memory at the full size), the parent's
   peak against the scaled run.

--buffers: instead, the per-pixel buffers alone: a 1920 x 1080 render of
a small room (testscenes.room_with_point_lights, 64 lights, max cut 8, in
threads: every buffer in this process; --buffers-aovs: with every data
pass, AOVS) at each --buffers-spp, in a Python
of its own each; prints the process's peak RSS (VmHWM) over its RSS before
render() and that per pixel sample.

--bvh NPZ: Embree's memory per process for the city's triangles, each way
of handing them to Embree in a Python of its own (raytrace.SHARED_VERTICES
True: the scene's vertices read in place; False: embreex's TriangleMesh
copy): RSS and private bytes over the process's before the Tracer, after
its construction and after its first ray (Embree builds the BVH then), the
CPU seconds of each, then the Embree CPU seconds of 300,000 closest-hit and
300,000 shadow rays (random, inside the scene's box) four times; the two
ways alternated, twice each; and
whether the two ways' hits are equal.

--keys NPZ: the grid's surface keys (visgrid_keys.surface_keys) of the
city's triangles on a 64 x 64 x 16 grid over the scene's box: traced peak
and time (old and new: run it from each tree).

Linux only (/proc). The figures are in docs/PERFORMANCE.md, "Memory and
scale: the night city". Each phase's own peak and the allocations alive at
it, by site: ``python -m tools.bench.frame_memory --scene CITY.npz``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MiB = float(1 << 20)


def proc_memory(pid="self") -> dict:
    """Bytes of a process: rss and pss (/proc/PID/smaps_rollup), hwm (VmHWM,
    the peak RSS); {} when it cannot be read (the process is gone)."""
    out = {}
    try:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            for line in f:
                key, _, rest = line.partition(":")
                if key in ("Rss", "Pss"):
                    out[key.lower()] = int(rest.split()[0]) * 1024
                elif key in ("Private_Clean", "Private_Dirty"):
                    out["private"] = out.get("private", 0) + int(rest.split()[0]) * 1024
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    out["hwm"] = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return {}
    return out


class MemoryPoller:
    """Samples this process and the worker pool's processes every `period`
    seconds in a thread; peak[pid] = {"rss", "pss", "hwm"} maxima."""

    def __init__(self, period=0.2):
        self.period, self.peak, self._stop = period, {}, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def pids(self):
        from lightcuts_core import workers
        pool = workers._POOL
        return [("parent", os.getpid())] + ([(f"worker {w.index}", w.proc.pid) for w in pool.workers]
                                            if pool is not None else [])

    def sample(self):
        for name, pid in self.pids():
            m = proc_memory(pid)
            peak = self.peak.setdefault(name, {})
            for k, v in m.items():
                peak[k] = max(peak.get(k, 0), v)

    def _run(self):
        while not self._stop.wait(self.period):
            self.sample()

    def __enter__(self):
        self.sample()
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.sample()


def scene_bytes(scene) -> int:
    import numpy as np
    total = 0
    for v in vars(scene).values():
        if isinstance(v, np.ndarray):
            total += v.nbytes
        elif isinstance(v, dict):
            total += sum(a.nbytes for a in v.values() if isinstance(a, np.ndarray))
    return total


# -- the steps, each in a Python of its own ---------------------------------

def export_step(blend, npz):
    """Open `blend` through bpy, export it with the add-on, save `npz`."""
    t0 = time.perf_counter()
    import bpy
    import lightcuts_addon
    from lightcuts_addon.export.scene import export_scene
    from lightcuts_core.scene import save_scene
    if not hasattr(bpy.types.Scene, "lightcuts"):
        lightcuts_addon.register()
    bpy.ops.wm.open_mainfile(filepath=blend)
    t1 = time.perf_counter()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    depsgraph.update()
    t2 = time.perf_counter()
    rss_before = proc_memory()["rss"]
    result = export_scene(depsgraph, bpy.context.scene.lightcuts)
    t3 = time.perf_counter()
    scene = result.scene
    save_scene(npz, scene)
    t4 = time.perf_counter()
    m = proc_memory()
    print(json.dumps(dict(
        step="export", open_s=t1 - t0, depsgraph_s=t2 - t1, export_s=t3 - t2, save_s=t4 - t3,
        export_stats={k: v for k, v in result.stats.items() if isinstance(v, (int, float))},
        triangles=int(scene.n_triangles), lights=int(scene.n_lights), omni=int(scene.n_omni),
        oriented=int(scene.n_oriented), directional=int(scene.n_directional),
        scene_bytes=scene_bytes(scene), tri_bytes=int(scene.tri_vertices.nbytes + scene.tri_normals.nbytes),
        rss_before_export=rss_before, rss=m.get("rss", 0), hwm=m.get("hwm", 0),
        width=int(scene.width), height=int(scene.height), warnings=len(result.warnings))))


def render_step(npz, mode, scale, error, max_cut, threads, save=None, region=None):
    """Render `npz` at `scale` in worker processes (mode "copies", "shared"
    or "held") and print its figures as one JSON line. save: a .npz path to
    write the images to (radiance, cut size, shadow rays, error bound),
    for comparing two versions' images, or None. region: (x0, y0, x1, y1),
    only the pixels [x0, x1) x [y0, y1) of the (scaled) frame, as a render
    border (camera.region_pixels), or None: the whole frame."""
    t0 = time.perf_counter()
    import dataclasses
    from lightcuts_core import scene_block, workers
    from lightcuts_core.render import Renderer, RenderSettings
    from lightcuts_core.camera import region_pixels
    from lightcuts_core.scene import load_scene
    if mode not in ("copies", "shared", "held"):
        raise SystemExit(f"--render: mode copies, shared or held, not {mode!r}")
    workers.SHARE_MEMORY = mode != "copies"
    scene_block.SCENE_BLOCK = mode == "held"
    scene = load_scene(npz)
    if scale != 1.0:
        scene = dataclasses.replace(scene, width=max(int(round(scene.width * scale)), 1),
                                    height=max(int(round(scene.height * scale)), 1))
    t_load = time.perf_counter() - t0
    rss_loaded = proc_memory()["rss"]
    settings = RenderSettings(error=error, max_cut=max_cut, threads=threads, processes=True)
    t1 = time.perf_counter()
    renderer = Renderer(scene, threads=threads)   # (the BVH and the light forest)
    t_setup = time.perf_counter() - t1
    # (the Renderer's scene from now on, as render() leaves it: held, the
    # loaded arrays are freed here; else the Renderer's are these)
    scene = renderer.scene
    rss_renderer = proc_memory()["rss"]
    pool = workers.shared_pool(threads)           # (started before the clock: Python, numpy, embreex imports)
    idle = [proc_memory(w.proc.pid) for w in pool.workers]
    with MemoryPoller() as poller:
        t2 = time.perf_counter()
        result = renderer.render(settings, pixels=None if region is None else region_pixels(*region))
        t_render = time.perf_counter() - t2
    if save:
        import numpy as np
        tmp = save + ".tmp.npz"
        np.savez(tmp, radiance=result.radiance, cut_size=result.cut_size, shadow_rays=result.shadow_rays,
                 error_bound=result.error_bound, alpha=result.alpha)
        os.replace(tmp, save)
    setup = renderer.light_setup(settings)
    probe = workers.shared_pool(threads).probe(
        workers.WorkerSetup(setup.scene, setup.forest, None, None, renderer.offset_scale,
                            tri_corners=renderer.tri_corners))
    s = result.stats
    times = {k: v for k, v in s.as_dict().items() if k.startswith("time_")}
    print(json.dumps(dict(
        step="render", mode=mode, width=int(scene.width), height=int(scene.height),
        region=None if region is None else list(region), load_s=t_load,
        renderer_s=t_setup, render_s=t_render, times=times, workers=s.workers, warnings=result.warnings,
        cut_mean=s.cut_mean, shadow_rays_per_pixel=s.shadow_rays_per_pixel, lights=int(s.lights),
        rss_loaded=rss_loaded, rss_renderer=rss_renderer, scene_block_bytes=renderer._blocks.nbytes(),
        peak=poller.peak, idle=idle,
        probe=[dict(pid=p[0], shared=p[1], private=p[2], memory=p[3]) for p in probe],
        triangles=int(scene.n_triangles),
        setup_bytes=workers.WorkerSetup(setup.scene, setup.forest).nbytes(),
        image_bytes=int(sum(a.nbytes for a in (result.radiance, result.alpha, result.cut_size,
                                                   result.shadow_rays, result.error_bound, result.block_size,
                                                   result.emission) if a is not None)))))


def bvh_step(npz, shared):
    """Embree's memory and time for the scene's triangles, one way (see --bvh)."""
    import numpy as np
    from lightcuts_core import raytrace
    from lightcuts_core.scene import load_scene
    raytrace.SHARED_VERTICES = shared
    tv = load_scene(npz).tri_vertices
    m0, c0 = proc_memory(), time.process_time()
    tracer = raytrace.Tracer(tv, threads=1)
    m1, c1 = proc_memory(), time.process_time()
    tracer.intersect(np.zeros((1, 3), np.float32), np.float32([[0.0, 0.0, 1.0]]))
    m2, c2 = proc_memory(), time.process_time()
    rng = np.random.default_rng(0)
    v = tv.reshape(-1, 3)
    o = rng.uniform(v.min(0), v.max(0), (300_000, 3)).astype(np.float32)
    d = rng.normal(size=(300_000, 3)).astype(np.float32)
    embree = []
    for _ in range(4):
        e0 = tracer.cpu_seconds
        hits = tracer.intersect(o, d)
        blocked = tracer.occluded(o, d, np.full(len(o), 20.0, np.float32))
        embree.append(tracer.cpu_seconds - e0)
    import hashlib
    digest = hashlib.sha256(b"".join(a.tobytes() for a in (hits.tri, hits.t, hits.u, hits.v, blocked))).hexdigest()
    print(json.dumps(dict(step="bvh", shared=bool(shared), in_place=isinstance(tracer._mesh, tuple),
                          triangles=int(tv.shape[0]), rss_mesh=m1["rss"] - m0["rss"], rss_built=m2["rss"] - m0["rss"],
                          private_built=m2["private"] - m0["private"], cpu_mesh=c1 - c0, cpu_build=c2 - c1,
                          embree_cpu=embree, hit_fraction=float((hits.tri >= 0).mean()), digest=digest)))


def keys_step(npz):
    """visgrid_keys.surface_keys of the scene's triangles: traced peak, time."""
    import hashlib
    import tracemalloc
    import numpy as np
    from lightcuts_core import visgrid, visgrid_keys
    from lightcuts_core.memory import traced_peak
    from lightcuts_core.scene import load_scene
    tris = load_scene(npz).tri_vertices
    v = tris.reshape(-1, 3)
    lo, hi = v.min(0).astype(np.float64), v.max(0).astype(np.float64)
    res = np.array([64, 64, 16], np.int64)
    cell_size = (hi - lo) / res * 1.0001
    occluder = np.ones(len(tris), bool)
    ranges = visgrid._tri_cell_ranges(tris, lo, cell_size, res)
    tracemalloc.start()
    t0 = time.perf_counter()
    with traced_peak() as p:
        keys = visgrid_keys.surface_keys(tris, occluder, ranges, res)
    t = time.perf_counter() - t0
    tracemalloc.stop()
    print(f"surface_keys of {len(tris):,} triangles, grid {res.tolist()}: traced peak {p.bytes / MiB:.1f} MiB, "
          f"{t:.2f} s; keys sha256 {hashlib.sha256(keys.tobytes()).hexdigest()[:16]}")


AOVS = ("depth", "mist", "normal", "position", "object_index", "material_index", "albedo", "denoising_normal",
        "crypto_object", "crypto_material")


def buffers_step(spp, aovs=False, width=1920, height=1080):
    """The peak memory of render() over the RSS before it, at width x height
    and spp samples per pixel, of a scene that needs almost nothing else."""
    from lightcuts_core import testscenes
    from lightcuts_core.render import Renderer, RenderSettings
    scene = testscenes.room_with_point_lights(64, width, height)
    renderer = Renderer(scene, threads=2)
    settings = RenderSettings(max_cut=8, spp=spp, threads=2, processes=False, visibility_grid=False,
                              aovs=AOVS if aovs else ())
    before = proc_memory()["rss"]
    t0 = time.perf_counter()
    result = renderer.render(settings)
    t = time.perf_counter() - t0
    hwm = proc_memory()["hwm"]
    print(json.dumps(dict(step="buffers", spp=spp, aovs=bool(aovs), width=width, height=height, rss_before=before, hwm=hwm,
                          render_s=t, samples=int(result.stats.samples),
                          shading_points=int(result.stats.shading_points))))


def _run_step(args):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "tools.bench.city"] + args, cwd=ROOT, env=env,
                          capture_output=True, text=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode or not lines:
        sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
        raise SystemExit(f"step {args[0]} failed (exit {proc.returncode})")
    return json.loads(lines[-1])


def _mib(n):
    return f"{n / MiB:,.0f} MiB"


def print_render(r, out=sys.stdout):
    t = r["times"]
    region = f" (region {r['region']})" if r.get("region") else ""
    print(f"\n## {r['mode']}: {r['width']}x{r['height']}{region}, {r['workers']}, {r['lights']:,} lights, "
          f"cut mean {r['cut_mean']:.1f}, {r['shadow_rays_per_pixel']:.1f} shadow rays/px", file=out)
    if r["warnings"]:
        print(f"warnings: {r['warnings']}", file=out)
    print(f"load {r['load_s']:.1f} s | Renderer (BVH + light forest) {r['renderer_s']:.1f} s "
          f"(bvh {t.get('time_bvh_build', 0):.1f}, tree {t.get('time_tree_build', 0):.1f}) | "
          f"render() {r['render_s']:.1f} s: camera rays {t.get('time_camera_rays', 0):.1f}, "
          f"grid preprocess {t.get('time_preprocess', 0):.1f}, total in stats {t.get('time_total', 0):.1f}",
          file=out)
    print(f"parent RSS after load {_mib(r['rss_loaded'])}, after Renderer() {_mib(r.get('rss_renderer', 0))}; "
          f"set-up arrays {_mib(r['setup_bytes'])}; the Renderer's blocks {_mib(r.get('scene_block_bytes', 0))}; "
          f"images {_mib(r['image_bytes'])}", file=out)
    total_pss = 0
    for name, m in sorted(r["peak"].items()):
        total_pss += m.get("pss", 0)
        print(f"  {name:9s} peak RSS {_mib(m.get('rss', 0)):>10s}  peak PSS {_mib(m.get('pss', 0)):>10s}  "
              f"VmHWM {_mib(m.get('hwm', 0)):>10s}", file=out)
    print(f"  sum of the peak PSS {_mib(total_pss)}", file=out)
    for p, idle in zip(r["probe"], r.get("idle", [{}] * len(r["probe"]))):
        m = p.get("memory", {})
        bvh = m.get("private", 0) - idle.get("private", 0)
        print(f"  worker pid {p['pid']}: set-up arrays shared {_mib(p['shared'])}, private {_mib(p['private'])}; "
              f"holding it with its BVH built (no tile): RSS {_mib(m.get('rss', 0))}, PSS "
              f"{_mib(m.get('pss', 0))}, private {_mib(m.get('private', 0))}, {_mib(bvh)} over the idle worker's "
              f"({bvh / max(r.get('triangles', 1), 1):.0f} B per triangle)", file=out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workdir", default="/tmp/lightcuts-city")
    parser.add_argument("--scale", type=float, default=0.25)
    parser.add_argument("--error", type=float, default=0.02)
    parser.add_argument("--max-cut", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--modes", default="copies,shared,held")
    parser.add_argument("--full-frame-max-cut", type=int, default=0)
    parser.add_argument("--buffers", action="store_true")
    parser.add_argument("--buffers-spp", default="1,4")
    parser.add_argument("--buffers-aovs", action="store_true", help="with every data pass (AOVS) on")
    parser.add_argument("--buffers-step", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--export", nargs=2, metavar=("BLEND", "NPZ"), help=argparse.SUPPRESS)
    parser.add_argument("--render", nargs=2, metavar=("NPZ", "MODE"), help=argparse.SUPPRESS)
    parser.add_argument("--save", default=None, help="with --render: write the images to this .npz")
    parser.add_argument("--region", default=None, metavar="X0,Y0,X1,Y1",
                        help="with --render: only these pixels of the (scaled) frame, a render border")
    parser.add_argument("--bvh", metavar="NPZ", help="Embree's memory per process, shared vertices and copy")
    parser.add_argument("--bvh-step", nargs=2, metavar=("NPZ", "SHARED"), help=argparse.SUPPRESS)
    parser.add_argument("--keys", metavar="NPZ", help="the grid's surface keys: traced peak and time")
    args = parser.parse_args(argv)
    if args.keys:
        return keys_step(args.keys)
    if args.bvh_step:
        return bvh_step(args.bvh_step[0], args.bvh_step[1] == "1")
    if args.bvh:
        rows = [_run_step(["--bvh-step", args.bvh, flag]) for flag in ("1", "0", "1", "0")]
        for b in rows:
            n = b["triangles"]
            print(f"{'in place' if b['in_place'] else 'embreex copy':12s} {n:,} triangles: RSS +{_mib(b['rss_mesh'])} "
                  f"after the mesh ({b['cpu_mesh']:.2f} CPU s), +{_mib(b['rss_built'])} after the first ray "
                  f"({b['cpu_build']:.2f} CPU s), {b['rss_built'] / n:.0f} B per triangle, private "
                  f"+{_mib(b['private_built'])}; 600k rays: Embree CPU "
                  + ", ".join(f"{e:.3f}" for e in b["embree_cpu"]) + f" s; hits {b['hit_fraction']:.3f}")
        print("hits and shadow rays equal:", len({b["digest"] for b in rows}) == 1)
        return
    if args.export:
        return export_step(*args.export)
    if args.buffers_step:
        return buffers_step(args.buffers_step, args.buffers_aovs)
    if args.buffers:
        print("# per-pixel buffers of a 1920x1080 render (a 64-light room, max cut 8, 2 threads"
              + (", every data pass)" if args.buffers_aovs else ")"))
        for spp in (int(x) for x in args.buffers_spp.split(",")):
            b = _run_step(["--buffers-step", str(spp)] + (["--buffers-aovs"] if args.buffers_aovs else []))
            extra = b["hwm"] - b["rss_before"]
            print(f"spp {spp}: {b['samples']:,} samples, {b['shading_points']:,} shading points: peak RSS "
                  f"{_mib(b['hwm'])}, {_mib(extra)} over the RSS before render() "
                  f"({extra / b['samples']:.0f} B per sample); render {b['render_s']:.1f} s")
        return
    if args.render:
        region = None if args.region is None else tuple(int(v) for v in args.region.split(","))
        if region is not None and len(region) != 4:
            raise SystemExit("--region X0,Y0,X1,Y1")
        return render_step(args.render[0], args.render[1], args.scale, args.error, args.max_cut, args.threads,
                           args.save, region)

    os.makedirs(args.workdir, exist_ok=True)
    blend = os.path.join(args.workdir, "city.blend")
    npz = os.path.join(args.workdir, "city.npz")
    if not os.path.exists(blend):
        subprocess.run([sys.executable, os.path.join(ROOT, "blend_scenes", "make_city.py"), "--out", blend],
                       check=True, capture_output=True)
    e = _run_step(["--export", blend, npz])
    st = e["export_stats"]
    print(f"# export ({blend}): open {e['open_s']:.1f} s, depsgraph {e['depsgraph_s']:.1f} s, "
          f"export {e['export_s']:.1f} s (meshes {st.get('time_meshes', 0):.1f}, emission "
          f"{st.get('time_emission', 0):.1f}), save .npz {e['save_s']:.1f} s")
    print(f"{e['triangles']:,} triangles ({st.get('instances', 0):,} instances of {st.get('unique_meshes', 0)} "
          f"meshes), {e['lights']:,} lights ({e['omni']:,} omni, {e['oriented']:,} oriented), "
          f"{e['width']}x{e['height']}; scene arrays {_mib(e['scene_bytes'])} (triangles and normals "
          f"{_mib(e['tri_bytes'])}); export process RSS {_mib(e['rss_before_export'])} before the export, "
          f"peak {_mib(e['hwm'])}")
    common = ["--error", str(args.error), "--max-cut", str(args.max_cut), "--threads", str(args.threads)]
    for mode in args.modes.split(","):
        print_render(_run_step(["--render", npz, mode, "--scale", str(args.scale)] + common))
        sys.stdout.flush()
    if args.full_frame_max_cut > 0:
        full = ["--error", str(args.error), "--max-cut", str(args.full_frame_max_cut),
                "--threads", str(args.threads)]
        print_render(_run_step(["--render", npz, "held", "--scale", "1"] + full))


if __name__ == "__main__":
    main()
