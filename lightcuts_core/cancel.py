"""Stopping a render inside its set-up phases (VPL tracing, the visibility
preprocess), not only between tiles: the long phases call check(cancel)
between their batches of rays."""

from __future__ import annotations


class Cancelled(Exception):
    """The render's cancel callback asked to stop (Esc in Blender)."""


def check(cancel) -> None:
    """Raise Cancelled when the callback cancel() (or None: never) says so."""
    if cancel is not None and cancel():
        raise Cancelled()
