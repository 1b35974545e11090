"""Per-pair cost of the block bounds (``blockcuts.group_upper_bound_mg``,
issue 13): the (block, node) pairs of real block cuts, recorded from one
render of ``bench_textures``' room (plain nodes, normal map only), then
replayed alone in this process, in ns per pair:

- ``group_upper_bound_mg`` whole, per pair of the recorded calls;
- its GGX part, per GGX pair: ``blockcuts._ggx_group_bound`` on the calls'
  GGX blocks' pairs (their cone of -wo, D bound, Fresnel bound), against
  the same lines of the formulation before (the rows-of-3 Fresnel bound).

    .venv/bin/python tools/bench/bench_block_bounds.py [--repeat 15] [--calls 200] [--size 160x120]

The recorded calls are the first --calls with at least 256 pairs (one
thread). Times are thread CPU, the best of --repeat passes over the calls,
"now" (this tree's) and "before" (the formulation before the column-wise
GGX part, kept as the reference in tests/core/test_ggx_block_bound_fast.py)
alternating pass by pass in this process (the machine's load drifts;
compare the two columns of one run).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_textures  # noqa: E402  (the benchmark's scene and materials)
from timers import best_interleaved  # noqa: E402

from lightcuts_core import blockcuts, testscenes  # noqa: E402
from lightcuts_core.render import Renderer, RenderSettings  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "core"))
from test_ggx_block_bound_fast import old_group_upper_bound_mg  # noqa: E402  (the formulation before)


def record(variant, width, height, n_calls):
    """[(args, terms)] of the first n_calls blockcuts.group_upper_bound_mg
    calls (>= 256 pairs) of one render of the variant ("c" plain nodes, "n"
    normal map only); args the positional arguments of the formulation
    before, terms the points' (has B, has C, has E)."""
    textures, normal_map = {"c": (False, False), "n": (False, True)}[variant]
    scene = bench_textures.textured(testscenes.room_with_point_lights(1000, width, height), textures, normal_map)
    calls = []
    original = blockcuts.group_upper_bound_mg

    def recording(kind, rows, bbox_min, bbox_max, node_cone=None, min_d2=None, widen=0.0, terms=None):
        if len(calls) < n_calls and rows.shape[0] >= 256:
            calls.append(((kind, rows.copy(), bbox_min.copy(), bbox_max.copy(), node_cone, min_d2, widen), terms))
        return original(kind, rows, bbox_min, bbox_max, node_cone, min_d2, widen, terms)

    renderer = Renderer(scene)
    blockcuts.group_upper_bound_mg = recording
    try:
        renderer.render(RenderSettings(visibility_grid=False, processes=False, threads=1))
    finally:
        blockcuts.group_upper_bound_mg = original
        renderer.close()
    return calls


def old_ggx_part(gq, c, h, margin, cos_lobe, widen):
    """The GGX lines of the formulation before (old_group_upper_bound_mg), the same inputs as _ggx_group_bound."""
    a_lo = gq[:, blockcuts._G_AMIN]
    a_hi = gq[:, blockcuts._G_AMAX] + (np.float32(0.5 * widen) if widen > 0 else np.float32(0))
    cos_back = blockcuts.emitter_cos_ub_framed(-c, h, margin, gq[:, blockcuts._G_BFRAME].reshape(-1, 3, 3),
                                               gq[:, blockcuts._G_BCOS], gq[:, blockcuts._G_BSIN])
    d = blockcuts.distribution_d_bound(gq[:, blockcuts._G_DIST], cos_lobe, cos_back, a_lo, a_hi)
    c_lo, s5, g6 = blockcuts.fresnel_interval(cos_back)
    fd = blockcuts.fresnel_dielectric_ub(c_lo, gq[:, blockcuts._G_ETA])
    f = gq[:, blockcuts._G_FA] + gq[:, blockcuts._G_FB] * s5[:, None]
    f += gq[:, blockcuts._G_FC] * fd[:, None]
    f += gq[:, blockcuts._G_FE] * g6[:, None]
    np.maximum(f, 0, out=f)
    return f * d[:, None]


def ggx_inputs(call):
    """(gq, c, h, margin, cos_lobe, widen) of the GGX pairs of one recorded call, or None."""
    (kind, rows, bmin, bmax, _, _, widen), _ = call
    g = np.flatnonzero(rows[:, blockcuts._G_GGX] > 0)
    if not g.size:
        return None
    gq = np.take(rows, g, axis=0)
    if kind == "directional":
        lo, hi = bmin[g], bmax[g]
    else:
        lo, hi = bmin[g] - gq[:, blockcuts._G_PMAX], bmax[g] - gq[:, blockcuts._G_PMIN]
    c = (lo + hi) * np.float32(0.5)
    h = (hi - lo) * np.float32(0.5)
    margin = blockcuts._row_sum(np.abs(c) + h) * blockcuts.BOX_MARGIN
    cos_lobe = blockcuts.emitter_cos_ub_framed(-c, h, margin, gq[:, blockcuts._G_MFRAME].reshape(-1, 3, 3),
                                               gq[:, blockcuts._G_MCOS], gq[:, blockcuts._G_MSIN])
    cos_lobe = np.minimum(cos_lobe * blockcuts.LOBE_INFLATE, 1)
    return gq, c, h, margin, cos_lobe, widen


def measure(calls, repeat):
    """ns per pair of group_upper_bound_mg and ns per GGX pair of its GGX
    part, each (now, before); pairs, GGX pairs. Checks now == before bit
    for bit on every call first."""
    for args, terms in calls:
        now, before = blockcuts.group_upper_bound_mg(*args, terms), old_group_upper_bound_mg(*args)
        assert np.array_equal(now.view(np.uint32), before.view(np.uint32)), "not bit for bit"
    pairs = sum(a[1].shape[0] for a, _ in calls)
    t_whole = best_interleaved([lambda: [blockcuts.group_upper_bound_mg(*a, t) for a, t in calls],
                                lambda: [old_group_upper_bound_mg(*a) for a, _ in calls]], repeat)
    ggx = [(g, t) for g, (_, t) in ((ggx_inputs(c), c) for c in calls) if g is not None]
    ggx_pairs = sum(g[0].shape[0] for g, _ in ggx)
    if ggx_pairs:
        t_ggx = best_interleaved([lambda: [blockcuts._ggx_group_bound(*g, t) for g, t in ggx],
                                  lambda: [old_ggx_part(*g) for g, _ in ggx]], repeat)
    else:
        t_ggx = [np.nan] * 2
    return ([t / pairs * 1e9 for t in t_whole], [t / max(ggx_pairs, 1) * 1e9 for t in t_ggx], pairs, ggx_pairs)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--size", default="160x120")
    args = ap.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    for variant, name in (("c", "plain nodes"), ("n", "normal map only")):
        calls = record(variant, width, height, args.calls)
        whole, ggx, pairs, ggx_pairs = measure(calls, args.repeat)
        print(f"{name}: {len(calls)} calls, {pairs:,} pairs ({ggx_pairs:,} GGX), thread CPU best of {args.repeat}: "
              f"group_upper_bound_mg {whole[0]:.1f} ns/pair (before {whole[1]:.1f}); "
              f"its GGX part {ggx[0]:.1f} ns per GGX pair (before {ggx[1]:.1f})")


if __name__ == "__main__":
    main()
