"""Every image, pass and figure of a set of small renders by the code of one
tree, saved to compare two versions bit for bit (docs/PERFORMANCE.md,
"The per-sample data made per camera batch").

    .venv/bin/python tools/bench/tree_images.py TREE OUT.npz        # once per tree
    .venv/bin/python tools/bench/tree_images.py --compare A.npz B.npz

TREE: the repository root whose lightcuts_core renders (e.g. a `git
archive` snapshot of an older commit). Eleven modes of the 60-light room at
72 x 52 with render.CAMERA_BATCH_SAMPLES = 1024, so that every frame is
spooled in many camera batches: box and Gaussian filters at 1-4 spp, worker
processes, the visibility grid, per-pixel cuts, data passes with
Cryptomatte, the error floor, a render border, depth of field, motion blur
(a moving camera), VPLs with clamp compensation.
"""

import dataclasses
import sys


def render_all(tree: str, out_path: str) -> None:
    sys.path.insert(0, tree)
    import numpy as np
    from lightcuts_core import render as R
    from lightcuts_core import testscenes
    from lightcuts_core.camera import region_pixels
    from lightcuts_core.motion import MotionScene, render_motion
    from lightcuts_core.render import Renderer, RenderSettings
    R.CAMERA_BATCH_SAMPLES = 1024   # (many batches: spooled frames)
    out = {}

    def keep(name, res):
        for f in ("radiance", "alpha", "cut_size", "shadow_rays", "error_bound", "block_size", "emission",
                  "indirect", "light_groups", "holdout"):
            v = getattr(res, f, None)
            if v is not None:
                out[f"{name}/{f}"] = np.asarray(v)
        if res.aovs is not None:
            for f in dataclasses.fields(res.aovs):
                v = getattr(res.aovs, f.name)
                if isinstance(v, np.ndarray):
                    out[f"{name}/aov_{f.name}"] = v
        s = res.stats
        out[f"{name}/stats"] = np.array([s.cut_mean, s.cut_max, s.shadow_rays, s.samples, s.pixels,
                                         s.shading_points, s.block_size_mean])

    def run(name, scene, settings, **kwargs):
        renderer = Renderer(scene, threads=2)
        try:
            keep(name, renderer.render(settings, **kwargs))
        finally:
            renderer.close()

    scene = testscenes.room_with_point_lights(60, 72, 52)
    plain = dict(threads=2, processes=False, visibility_grid=False)
    run("box1", scene, RenderSettings(**plain))
    run("gauss4", scene, RenderSettings(**plain, spp=4, filter="gaussian", filter_width=1.5))
    run("proc4", scene, RenderSettings(threads=2, processes=True, spp=3, tile_size=16))
    run("grid", scene, RenderSettings(threads=2, processes=False, spp=2))
    run("pixel", scene, RenderSettings(**plain, block_cuts=False, spp=2))
    run("aovs", scene, RenderSettings(**plain, spp=2, aovs=("depth", "normal", "albedo", "crypto_object")))
    run("floor", scene, RenderSettings(**plain, spp=2, error_floor=0.03))
    run("region", scene, RenderSettings(**plain, spp=2, tile_size=8), pixels=region_pixels(10, 7, 50, 33))
    run("dof", dataclasses.replace(scene, camera_aperture_radius=0.05, camera_focus_distance=2.0),
        RenderSettings(**plain, spp=2, lens_samples=3))
    moved = np.array(scene.camera_to_world, copy=True)
    moved[0, 3] += 0.1
    motion = MotionScene(steps=[scene, dataclasses.replace(scene, camera_to_world=moved)],
                         times=np.array([-0.5, 0.5]), primary=0)
    keep("motion", render_motion(motion, RenderSettings(**plain, spp=4)))
    run("vpl", scene, RenderSettings(**plain, spp=2, indirect=True, vpl_count=2000, vpl_compensation=2))
    tmp = out_path + ".tmp.npz"
    np.savez(tmp, **out)
    import os
    os.replace(tmp, out_path)
    print(f"{len(out)} arrays of {len({k.split('/')[0] for k in out})} renders -> {out_path}")


def compare(a_path: str, b_path: str) -> int:
    import numpy as np
    a, b = np.load(a_path), np.load(b_path)
    if set(a.files) != set(b.files):
        print("different arrays:", sorted(set(a.files) ^ set(b.files)))
        return 1
    differ = [k for k in a.files if not np.array_equal(a[k], b[k], equal_nan=True)]
    print(f"{len(a.files)} arrays compared; differ: {differ}")
    return 1 if differ else 0


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    render_all(sys.argv[1], sys.argv[2])
