"""Stopping the VPL tracing (lightcuts_core.instant_radiosity) within a
chunk of particles of a bounce, not at the end of the bounce (Esc and
SIGTERM waited 32-117 s for one bounce of a 4,194,304 VPL budget,
docs/RELIABILITY.md); and the chunks change no VPL: the check only reads
the callback, the random numbers are drawn as before."""

import numpy as np
import pytest

from lightcuts_core import instant_radiosity as ir
from lightcuts_core.cancel import Cancelled
from lightcuts_core.raytrace import Tracer

from test_instant_radiosity import CORNELL_RHO, box_tris, make_scene, omni, plane_tris


class CountingTracer:
    """A Tracer that counts the rays it traced (``rays``) and calls
    ``on_trace`` after each intersect call."""

    def __init__(self, tracer, on_trace=lambda: None):
        self.tracer, self.rays, self.on_trace = tracer, 0, on_trace

    def intersect(self, origins, directions):
        hits = self.tracer.intersect(origins, directions)
        self.rays += len(origins)
        self.on_trace()
        return hits

    def __getattr__(self, name):
        return getattr(self.tracer, name)


def cornell_with_a_sheet():
    """The test Cornell box with a sheet of alpha 0.4 across it (particles
    pass it in two transparent layers: the order in which a bounce's hits
    come back matters for the Russian roulette's draws)."""
    tris, mat = box_tris()
    sheet = plane_tris(half=0.5) + np.array([0.5, 0.5, 0.6])
    tris = np.concatenate([tris, sheet])
    mat = np.concatenate([mat, [6, 6]])
    scene = make_scene(tris, mat, np.concatenate([CORNELL_RHO, [[0.5, 0.5, 0.5]]]),
                       **omni([0.5, 0.45, 0.85], (1.0, 1.0, 1.0)))
    scene.mat_alpha = np.array([1, 1, 1, 1, 1, 1, 0.4], np.float32)
    return scene


def _vpls(scene, chunk, cancel, monkeypatch):
    monkeypatch.setattr(ir, "PARTICLE_CHUNK", chunk, raising=False)
    tracer = Tracer(scene.tri_vertices, threads=2)
    try:
        return ir.generate_vpls(scene, tracer, 20000, bounces=3, seed=5, cancel=cancel)
    finally:
        tracer.close()


def test_chunks_and_a_check_that_never_fires_change_no_vpl(monkeypatch):
    """Chunks of 200 particles with a cancel callback that never fires
    give the VPLs of one chunk per bounce without a callback (the tracing
    before the chunks), bit for bit, with transparent layers and Russian
    roulette over three bounces."""
    scene = cornell_with_a_sheet()
    whole = _vpls(scene, 10 ** 12, None, monkeypatch)
    checks = []
    chunked = _vpls(scene, 200, lambda: checks.append(1) and False, monkeypatch)
    assert whole.stats["n_particles"] > 20 * 200 and len(whole) > 10000
    assert len(checks) > whole.stats["n_particles"] / 200  # (a check per chunk: more than the 1st bounce's)
    for name in ("position", "normal", "intensity", "bounce", "source"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name), err_msg=name)
    for a, b in zip(chunked.stats["per_bounce"], whole.stats["per_bounce"]):
        assert a["rays"] == b["rays"] and a["hits"] == b["hits"] and a["vpls"] == b["vpls"]
        np.testing.assert_array_equal(a["flux_reflected"], b["flux_reflected"])


def test_a_cancel_after_the_first_chunk_stops_before_the_second(monkeypatch):
    """The callback says stop once the first chunk of the first bounce is
    traced: generate_vpls raises Cancelled having traced that chunk's rays
    only (before: the check ran before each bounce, so all of the pilot's
    first-bounce particles, 20x the chunk here, were traced first)."""
    chunk = 1000
    monkeypatch.setattr(ir, "PARTICLE_CHUNK", chunk, raising=False)
    scene = make_scene(*box_tris(), CORNELL_RHO, **omni([0.5, 0.45, 0.85]))   # opaque: one layer
    tracer = CountingTracer(Tracer(scene.tri_vertices, threads=2))
    try:
        with pytest.raises(Cancelled):
            ir.generate_vpls(scene, tracer, 160000, bounces=3, seed=5, cancel=lambda: tracer.rays > 0)
    finally:
        tracer.tracer.close()
    n_pilot = int(0.125 * 160000)
    assert n_pilot >= 20 * chunk
    assert tracer.rays == chunk, f"{tracer.rays} rays traced after the first chunk of {chunk}"


def test_a_cancel_during_the_emission_stops_within_a_chunk(monkeypatch):
    """The emission of a batch (millions of particles for a 4,194,304 VPL
    budget: 100 s without a check under load, docs/RELIABILITY.md) checks
    the callback before each chunk of particles: a cancel once the first
    chunk's particles are made stops before the second, with no ray
    traced (before: the whole emission, then the check before the first
    bounce)."""
    chunk = 1000
    monkeypatch.setattr(ir, "PARTICLE_CHUNK", chunk, raising=False)
    made = []
    rows_of = getattr(ir, "_emit_rows", None)
    if rows_of is not None:
        def counting(scene, light, *args):
            made.append(len(light))
            return rows_of(scene, light, *args)
        monkeypatch.setattr(ir, "_emit_rows", counting)
    scene = make_scene(*box_tris(), CORNELL_RHO, **omni([0.5, 0.45, 0.85]))
    tracer = CountingTracer(Tracer(scene.tri_vertices, threads=2))
    try:
        with pytest.raises(Cancelled):
            ir.generate_vpls(scene, tracer, 160000, bounces=3, seed=5, cancel=lambda: len(made) > 0)
    finally:
        tracer.tracer.close()
    assert made == [chunk] and tracer.rays == 0, (made, tracer.rays)
