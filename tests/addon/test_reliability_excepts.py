"""The `except Exception` audit of docs/RELIABILITY.md: the sites that
dropped an exception now say what failed (each test fails before its
fix): lightcuts-render's shut-down, the viewport session's render
thread, the Dask cluster's clean-ups."""

import time

from blender_scenes import basic_scene


def test_a_failed_shut_down_is_said_not_dropped(addon, monkeypatch, capsys):
    """After the frames, lightcuts-render stops the worker pool and
    unregisters the add-on; a failure in either is one warning line on
    stderr naming it (before: `except Exception: pass`)."""
    import lightcuts_addon
    from lightcuts_addon import cli
    from lightcuts_core import workers

    def pool_fails():
        raise OSError(5, "Input/output error")

    def unregister_fails():
        raise RuntimeError("unregister_class(...): missing bl_rna")

    monkeypatch.setattr(workers, "close_shared_pool", pool_fails)
    monkeypatch.setattr(lightcuts_addon, "unregister", unregister_fails)   # (and the add-on stays registered)
    cli._shut_down()
    err = capsys.readouterr().err
    assert ("lightcuts-render: warning: at exit, stopping the worker processes failed: OSError: "
            "[Errno 5] Input/output error") in err, err
    assert ("lightcuts-render: warning: at exit, unregistering the add-on failed: RuntimeError: "
            "unregister_class(...): missing bl_rna") in err, err


def test_a_failed_viewport_render_names_the_exception_and_logs_its_traceback(empty_scene, capfd):
    """The viewport session's thread fails with an unexpected exception
    (here in building its Renderer): the status bar names the exception's
    type and message, the traceback is on the console (before: the status
    showed str(exc) alone, '' for many, and no traceback anywhere)."""
    from lightcuts_addon.viewport import RegionView, ViewportState
    from lightcuts_core.progressive import ProgressiveSession
    import bpy
    import numpy as np
    basic_scene(empty_scene)
    empty_scene.lightcuts.use_processes = False

    def factory(*args, **kwargs):
        raise KeyError("made_up")

    state = ViewportState(session_factory=lambda *a, **k: ProgressiveSession(*a, renderer_factory=factory, **k))
    dg = bpy.context.evaluated_depsgraph_get()
    state.update(dg)
    cam = empty_scene.camera
    window = np.array(cam.calc_matrix_camera(dg, x=48, y=36))
    try:
        state.set_view(RegionView(48, 36, np.array(cam.matrix_world.inverted()), window, (0, 0, 48, 36)))
        deadline = time.monotonic() + 60
        while state.session.error is None and time.monotonic() < deadline:
            time.sleep(0.05)
        status = state.status()
    finally:
        state.free()
    assert "render failed: KeyError: 'made_up'" in status, status
    err = capfd.readouterr().err
    assert "Lightcuts viewport: the render failed: KeyError: 'made_up'" in err, err
    assert "Traceback (most recent call last)" in err and "factory" in err, err


def test_a_failed_cluster_clean_up_is_said(capsys):
    """Cancelling a render's tiles on a Dask cluster that is gone fails:
    one warning line naming the step and the error (before: `except
    Exception: pass`), and the cancel's figures stay zero."""
    from lightcuts_core import cluster

    class GoneClient:
        def cancel(self, *args, **kwargs):
            raise OSError("Timed out trying to connect to tcp://10.0.0.9:8786")

    stats = cluster.cancel_futures(GoneClient(), ["f1"], "lightcuts-tile-x-")
    assert stats.workers_restarted == 0
    err = capsys.readouterr().err
    assert ("lightcuts: warning: cancelling the render's tiles on the cluster failed: OSError: "
            "Timed out trying to connect to tcp://10.0.0.9:8786") in err, err
