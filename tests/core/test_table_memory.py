"""The microfacet albedo tables are built in runs of pairs (their quadrature
temporaries bounded by a run, not by the table), and a closure without glass
builds no glass table (docs/PERFORMANCE.md, the night city: a camera batch's
peak was a glass table slice's 1M quadrature samples, ~100 MiB).

    .venv/bin/python -m pytest -q tests/core/test_table_memory.py
"""

import tracemalloc

import numpy as np
import pytest

from lightcuts_core import dielectric, microfacet
from lightcuts_core import node_programs as sn

MiB = float(1 << 20)


def _traced_peak(fn):
    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_glass_table_slice_in_runs_same_values_bounded_peak(monkeypatch):
    """One 16 x 16 slice of the glass albedo (256 pairs of 64 x 64 samples):
    the same values in runs as in one run of every pair, bit for bit, and
    its traced peak under 8 MiB (one run of all 256 pairs: ~100 MiB)."""
    r = microfacet._grid(16)
    rr, mm = (x.ravel() for x in np.meshgrid(r, r))
    eta = np.full(rr.size, 1.45)
    runs, peak = _traced_peak(lambda: dielectric.glass_albedo(rr, mm, eta))
    monkeypatch.setattr(dielectric, "ALBEDO_RUN_PAIRS", rr.size)
    whole, whole_peak = _traced_peak(lambda: dielectric.glass_albedo(rr, mm, eta))
    assert runs.tobytes() == whole.tobytes()
    assert peak < 8 * MiB, peak / MiB
    assert whole_peak > 4 * peak   # (the bound is the runs', not the test's)


def test_ggx_tables_in_runs_same_values_bounded_peak(monkeypatch):
    """The GGX albedo (32 x 32 pairs of 128 x 16 samples) and a remap slice:
    the same values in runs as all at once, the albedo's traced peak under
    8 MiB (all at once: ~100 MiB)."""
    r = microfacet._grid(32)
    rr, mm = (x.ravel() for x in np.meshgrid(r, r))
    runs, peak = _traced_peak(lambda: microfacet._in_runs(microfacet._albedo, rr, mm))
    s_runs = microfacet._in_runs(microfacet._remap_s, rr[:256], mm[:256], np.full(256, 1.5))
    monkeypatch.setattr(microfacet, "TABLE_RUN_PAIRS", rr.size)
    whole, whole_peak = _traced_peak(lambda: microfacet._in_runs(microfacet._albedo, rr, mm))
    assert runs.tobytes() == whole.tobytes() == microfacet._albedo(rr, mm).tobytes()
    assert s_runs.tobytes() == microfacet._remap_s(rr[:256], mm[:256], np.full(256, 1.5)).tobytes()
    assert peak < 8 * MiB, peak / MiB
    assert whole_peak > 4 * peak


def _principled(transmission, n=5):
    ops = [sn.Op("principled", 0, [[0.8, 0.6, 0.4], [0.0], [0.4], [1.45], [1.0], None, [0.5],
                                   [1.0, 1.0, 1.0], [transmission], [0.0, 0.0, 0.0], [0.0]])]
    mu = np.linspace(0.1, 1.0, n).astype(np.float32)
    nrm = np.tile(np.array([[0, 0, 1.0]], np.float32), (n, 1))
    inc = np.stack([np.sqrt(1 - mu ** 2), np.zeros(n), mu], 1).astype(np.float32)
    return sn.evaluate(sn.Program(ops, 1, 0), sn.Context(n, nrm, nrm, nrm, inc, None, lambda name: None))


@pytest.mark.parametrize("transmission", [0.0, 0.5])
def test_glass_weight_only_where_there_is_glass(monkeypatch, transmission):
    """A Principled BSDF of Transmission 0 computes no glass weight (no
    glass table built: its glass lobes are W x 0); of Transmission 0.5 it
    does, over every point (the images' equality: docs/PERFORMANCE.md).
    Fails before: the weight was computed for every point of the closure."""
    calls = []
    original = dielectric.glass_weight

    def counted(rough, *a):
        calls.append(np.asarray(rough).size)
        return original(rough, *a)
    monkeypatch.setattr(dielectric, "glass_weight", counted)
    terms = _principled(transmission)
    assert calls == ([] if transmission == 0 else [5])
    assert np.all(np.isfinite(terms.ggx))
