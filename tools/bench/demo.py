"""``python -m tools.bench.demo OUTDIR``: the conference room of Walter et
al. 2005, figure 1 (Anat Grynberg and Greg Ward, LBL, 1991), its 24 fixtures as 4,000
oriented lights, rendered with Lightcuts through the core to
OUTDIR/conference.exr (RGBA + statistics channels) and OUTDIR/conference.png."""

from __future__ import annotations

import os
import sys

from tools.bench.objscene import CREDIT, conference_scene
from lightcuts_core.output import write_exr, write_png
from lightcuts_core.render import Renderer, RenderSettings


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out_dir = argv[0] if argv else "out"
    os.makedirs(out_dir, exist_ok=True)
    scene = conference_scene(n_lights=4000, width=640, height=480)
    renderer = Renderer(scene)

    def progress(fraction, tile):
        sys.stderr.write(f"\rconference: {100 * fraction:5.1f}%")
        sys.stderr.flush()

    try:
        result = renderer.render(RenderSettings(), progress=progress)
    finally:
        renderer.close()
    sys.stderr.write("\n")
    exr = os.path.join(out_dir, "conference.exr")
    png = os.path.join(out_dir, "conference.png")
    write_exr(exr, result)
    write_png(png, result)
    print(f"conference | {result.summary()} | {exr} {png}")
    print(CREDIT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
