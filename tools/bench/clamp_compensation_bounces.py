"""The clamp compensation against the bounce limit, engine only: conference at
scale 25, seed 0, per limit k of argv[1] (e.g. 1,4): the clamp's removed
share r (the probe), the exact compensation 1 / (1 - r) - 1, and what the
compensation adds to the Indirect pass (compensation 0 against the default).

    .venv/bin/python -m tools.bench.clamp_compensation_bounces 1
"""
import argparse, os, sys, tempfile
import numpy as np
sys.path.insert(0, os.getcwd())
from lightcuts_core.shading import LUMINANCE64 as Y
from tools.bench import gi
from lightcuts_addon import register
register()
out = tempfile.mkdtemp()
def engine(k, comp):
    scene = gi.open_scene(gi.DEFAULT_BLEND, 25, False)
    scene.render.engine = "LIGHTCUTS"
    scene.lightcuts.seed = 0
    scene.lightcuts.use_indirect = True
    scene.lightcuts.indirect_bounces = k
    scene.lightcuts.use_visibility_grid = False
    if comp is not None:
        scene.lightcuts.vpl_compensation = comp
    scene.render.filepath = os.path.join(out, f"k{k}_{comp}.exr")
    img, stats, record = gi.timed_engine_render(scene)
    ind = np.asarray(record["result"].indirect, np.float64)[..., :3] @ Y
    return ind.mean(), stats["vpl_clamped_energy"]
for k in [int(x) for x in sys.argv[1].split(",")]:
    plain, removed = engine(k, 0)
    comp, _ = engine(k, None)
    print(f"k={k}: clamp removes {100*removed:.2f}% -> exact compensation adds {100*(1/(1-removed)-1):.2f}%; "
          f"compensation adds {100*(comp/plain-1):.2f}% of the plain Indirect pass")
