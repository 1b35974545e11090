"""The clamp compensation against the exact many-light reference per bounce
limit: Cornell room 48x36, 4,096 VPLs (seed 0), reference=True (every light
and VPL, one shadow ray each), 8 compensation rays; the image's luminance
against a clamp of 0.2% of the diagonal (it removes < 0.1%), plain and
compensated, at clamps of 6, 15 and 30% of the diagonal, per limit k of
argv[1].

    .venv/bin/python -m tools.bench.clamp_compensation_exact 1,2,4
"""
import os, sys
sys.path.insert(0, os.getcwd())
import numpy as np
from lightcuts_core import testscenes
from lightcuts_core.render import Renderer, RenderSettings
from lightcuts_core.shading import LUMINANCE
cornell = testscenes.cornell_box(256, 48, 36)
r = Renderer(cornell)
tot = lambda res: float((res.radiance @ LUMINANCE).sum())
ks = [int(a) for a in sys.argv[1].split(",")]
for k in ks:
    REF = dict(indirect=True, vpl_count=4096, visibility_grid=False, reference=True, indirect_bounces=k)
    y0 = tot(r.render(RenderSettings(vpl_clamp=0.002 * cornell.diagonal(), vpl_compensation=0, **REF)))
    for f in (0.06, 0.15, 0.3):
        c = f * cornell.diagonal()
        p = tot(r.render(RenderSettings(vpl_clamp=c, vpl_compensation=0, **REF)))
        q = tot(r.render(RenderSettings(vpl_clamp=c, vpl_compensation=8, **REF)))
        print(f"k={k} clamp {f}: plain {100*(p/y0-1):+.2f}%  compensated {100*(q/y0-1):+.2f}%", flush=True)
