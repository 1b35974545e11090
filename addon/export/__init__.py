"""Export of Blender's evaluated depsgraph to a ``lightcuts_core.scene.Scene``:
one module per data kind, assembled by ``scene.export_scene``."""


class ExportError(Exception):
    """The scene cannot be rendered; the message is shown to the user."""
