"""Versioned upgrade of saved settings (the pattern of Cycles' version_update.py).

Every scene's ``scene.lightcuts.data_version`` is stamped with
SETTINGS_VERSION when a file is saved. When a file is loaded, each scene
whose data_version is older goes through the UPGRADES it predates: a
setting whose default changed since gets the new default written where the
user never touched it (``not is_property_set``); a value the user chose is
kept. The value is then stored in the file, so a later change of the
default does not change it silently again (that change gets its own
upgrade step here).

UPGRADES: (version, property, default since that version).
- 1: the visibility grid on by default (it was off);
- 2: coherent block cuts on by default (they were off).
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

UPGRADES = (
    (1, "use_visibility_grid", True),
    (2, "use_block_cuts", True),
)
SETTINGS_VERSION = max(version for version, _, _ in UPGRADES)


def upgrade_scene(scene) -> list[str]:
    """Upgrade one scene's settings to SETTINGS_VERSION; returns the
    properties that got a new default."""
    props = getattr(scene, "lightcuts", None)
    if props is None or props.data_version >= SETTINGS_VERSION:
        return []
    changed = []
    for version, name, default in UPGRADES:
        if props.data_version < version and not props.is_property_set(name):
            setattr(props, name, default)
            changed.append(name)
    props.data_version = SETTINGS_VERSION
    return changed


@persistent
def do_versions(_dummy=None):
    """load_post: upgrade every scene of the file just loaded."""
    for scene in bpy.data.scenes:
        upgrade_scene(scene)


@persistent
def stamp_version(_dummy=None):
    """save_pre: the file records the settings' version it was saved with."""
    for scene in bpy.data.scenes:
        props = getattr(scene, "lightcuts", None)
        if props is not None and props.data_version < SETTINGS_VERSION:
            upgrade_scene(scene)


def register():
    if do_versions not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(do_versions)
    if stamp_version not in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.append(stamp_version)


def unregister():
    if do_versions in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(do_versions)
    if stamp_version in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(stamp_version)
