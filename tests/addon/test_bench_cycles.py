"""The direct-light benchmark against Cycles (addon/bench_cycles.py) at a
tiny size: the room it builds in Blender renders in Cycles as the exact
reference of the scene the engine exported (the same lights and units),
and Lightcuts' error is far below Cycles' at a few samples."""

import pytest

bpy = pytest.importorskip("bpy")


def test_bench_cycles_runs_and_cycles_agrees_with_the_exact_reference(addon):
    from tools.bench import cycles as bench_cycles
    lines = []
    result = bench_cycles.run(200, 80, 60, [4, 16], threads=2, out=lines.append)
    text = "\n".join(lines)
    assert "| Lightcuts |" in text and "Cycles at equal error" in text
    lc = result["lightcuts"]
    assert lc["lights"] == 200 and lc["workers"] == "2 processes"
    # Cycles at 16 spp: its mean luminance within its noise of the exact image's
    assert abs(result["cycles_over_exact"] - 1) < 0.02
    # Cycles' error falls with the samples, and is noise: ~ 1/sqrt(spp)
    (_, _, e4, _, m4, _, _), (_, _, e16, _, m16, _, _) = result["cycles"]
    assert 1.5 < e4 / e16 < 2.7
    assert result["rmse"] < 0.25 * e16 and result["mean_rel"] < 0.25 * m16
    n, n_eq, seconds, cpu = result["equal_error"]["relative RMSE"]
    assert n == 16 and n_eq > 16 * 16 and seconds > 0 and cpu > 0
