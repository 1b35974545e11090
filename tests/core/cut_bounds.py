"""Shared check of Lightcuts' guarantee for the core tests: every pixel's
error against the exact reference is within the sum of its cut's error
bounds (the Error Bound pass, relative to the pixel's estimate)."""

import numpy as np

LUM = np.array([0.2126, 0.7152, 0.0722])


def assert_within_cut_bound(result, reference, label=""):
    """|L - L_exact| <= error_bound * L per pixel, up to float32 rounding
    (error_bound is inf where the estimate is 0 but the bound is not)."""
    lum, ref = result.radiance @ LUM, reference.radiance @ LUM
    with np.errstate(invalid="ignore"):
        bound = np.where(np.isinf(result.error_bound), np.inf, result.error_bound * lum)
    excess = np.abs(lum - ref) - bound
    assert np.all(excess <= 1e-4 * np.maximum(ref, lum) + 1e-7), f"{label} max excess {excess.max()}"


def exact_and_lazy_runs(monkeypatch, renderer, settings, module, bound_function):
    """Render settings twice, with lazy bounds off (LAZY_DEPTH 0) and on
    (cuts.LAZY_DEPTH), counting the (point or block, node) pairs that
    module.<bound_function> bounds exactly (its third argument holds one
    entry per pair). Returns ({"exact": result, "lazy": result},
    [pairs bounded exactly, pairs bounded lazily])."""
    from lightcuts_core import cuts
    counted = []
    bounds = getattr(module, bound_function)

    def counting(*args, **kwargs):
        counted[-1] += args[2].size
        return bounds(*args, **kwargs)

    monkeypatch.setattr(module, bound_function, counting)
    runs = {}
    for name, depth in (("exact", 0), ("lazy", cuts.LAZY_DEPTH)):
        monkeypatch.setattr(cuts, "LAZY_DEPTH", depth)
        counted.append(0)
        runs[name] = renderer.render(settings)
    return runs, counted
