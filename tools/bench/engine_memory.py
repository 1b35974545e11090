"""Peak memory of a render through the add-on: the night city
(blend_scenes/make_city.py, 2.46M triangles, 146k lights) rendered by
bpy.ops.render.render with the Lightcuts engine (the export from the
depsgraph and addon/engine.core_render, as a user's render), at
--percent of its 1920 x 1080 and max cut --max-cut, in 2 worker
processes, the visibility grid's cache empty.

    .venv/bin/python -m tools.bench.engine_memory [--workdir /tmp/lightcuts-city] [--percent 10] [--max-cut 16]

Prints one JSON line: the tree rendering (run it from each tree to
compare), the render's seconds (export included), a hash of the image,
and the memory sampled every 0.1 s during the render
(tools/bench/city.py's MemoryPoller, /proc/PID/smaps_rollup): the
parent's peak RSS and PSS, its VmHWM (the kernel's peak RSS since the
process started, the export included), each worker's peak PSS and the
sum of the peak PSS (what the machine holds). city.blend is made in
--workdir when missing. Linux only (/proc). The figures are in
docs/PERFORMANCE.md, "Memory and scale: the night city".
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workdir", default="/tmp/lightcuts-city")
    ap.add_argument("--percent", type=int, default=10)
    ap.add_argument("--max-cut", type=int, default=16)
    args = ap.parse_args(argv)
    os.makedirs(args.workdir, exist_ok=True)
    blend = os.path.join(args.workdir, "city.blend")
    if not os.path.exists(blend):
        subprocess.run([sys.executable, os.path.join(ROOT, "blend_scenes", "make_city.py"), "--out", blend],
                       check=True)
    os.environ["LIGHTCUTS_CACHE_DIR"] = tempfile.mkdtemp(prefix="lightcuts-engine-memory-")
    import bpy
    import numpy as np
    import lightcuts_addon
    import lightcuts_core
    from lightcuts_core import workers
    from tools.bench.city import MemoryPoller, proc_memory
    if not hasattr(bpy.types.Scene, "lightcuts"):
        lightcuts_addon.register()
    from lightcuts_addon import engine
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.render.engine = "LIGHTCUTS"
    scene.render.resolution_percentage = args.percent
    props = scene.lightcuts
    props.max_cut, props.threads, props.use_processes = args.max_cut, 2, True
    workers.shared_pool(2)       # (started before: Python, numpy, embreex imports)
    before = proc_memory()
    with MemoryPoller(period=0.1) as poller:
        t0 = time.perf_counter()
        bpy.ops.render.render()
        seconds = time.perf_counter() - t0
    result = engine.LAST_RENDER.get("result")
    image = (hashlib.sha256(np.ascontiguousarray(result.radiance).tobytes()).hexdigest()[:12]
             if result is not None else None)
    peak = poller.peak

    def mib(b):
        return round(b / 2 ** 20, 1)

    print(json.dumps(dict(
        tree=os.path.dirname(os.path.dirname(lightcuts_core.__file__)),
        size=[scene.render.resolution_x * args.percent // 100, scene.render.resolution_y * args.percent // 100],
        max_cut=args.max_cut, error=engine.LAST_RENDER.get("error"), seconds=round(seconds, 1), radiance=image,
        parent_rss_before=mib(before["rss"]), parent_peak_rss=mib(peak["parent"]["rss"]),
        parent_peak_pss=mib(peak["parent"]["pss"]), parent_hwm=mib(peak["parent"]["hwm"]),
        workers_peak_pss=[mib(v["pss"]) for k, v in peak.items() if k != "parent"],
        pss_sum=mib(sum(v["pss"] for v in peak.values())))), flush=True)


if __name__ == "__main__":
    main()
