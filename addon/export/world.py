"""Blender world -> background colour + a uniform sky of directional lights.

``export_world(depsgraph, budget, seed) -> (world_color (3,) float32, arrays,
warnings)``; ``arrays`` holds ``directional_direction`` (N,3) and
``directional_irradiance`` (N,3) float32 (N = 0 for a black world).

Rules, checked against Cycles 5.0.1 (camera looking at a white Lambert floor
under the world only):
- The world's radiance is the Background (or Emission) shader linked to the
  active World Output node's Surface: Color x Strength. A uniform sky of
  radiance L gives an unoccluded plane L (rho = 1): measured ratio 1.0000.
- In 5.0 every new world has a node tree (Background 0.05 grey, strength 1)
  and ``use_nodes`` is deprecated: Cycles renders the node tree even with
  ``use_nodes`` off (measured: 0.05, not world.color). So ``world.color`` is
  used only for a world without a node tree; a node tree without an active
  World Output renders black in Cycles (measured 0.0) and so does it here.
- Anything else -- an Environment or Sky Texture, a linked Strength, a Mix
  Shader -- becomes a warning naming the node, and the sky is the mean colour
  (the image's mean for an Environment Texture with a loaded image, else the
  socket's default colour) x strength.
- Light: ``lightcuts_core.conversions.uniform_sky_to_directional`` over the
  whole sphere (``budget`` directions, each L * 4 pi / budget W/m^2), so a
  plane gets pi L from its upper hemisphere. Strength 0 or a black colour:
  no lights.
"""

from __future__ import annotations

import numpy as np

from lightcuts_core import conversions


def _empty():
    return {"directional_direction": np.zeros((0, 3), np.float32),
            "directional_irradiance": np.zeros((0, 3), np.float32)}


def _active_output(tree):
    outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
    for node in outputs:
        if getattr(node, "is_active_output", False) and getattr(node, "target", "ALL") in ("ALL", "CYCLES"):
            return node
    for node in outputs:
        if getattr(node, "target", "ALL") in ("ALL", "CYCLES"):
            return node
    return outputs[0] if outputs else None


def _follow(socket):
    """The node feeding an input socket (through reroutes), or None."""
    seen = 0
    while socket.is_linked and seen < 64:
        link = socket.links[0]
        if not link.is_valid or getattr(link, "is_muted", False):
            return None, None
        node = link.from_node
        if node.bl_idname == "NodeReroute":
            socket = node.inputs[0]
            seen += 1
            continue
        return node, link.from_socket
    return None, None


def _image_mean(image):
    """Mean RGB of an image's pixels, or None when it has none loaded."""
    try:
        w, h = image.size[:]
        if w * h == 0:
            return None
        channels = image.channels
        buf = np.empty(w * h * channels, np.float32)
        image.pixels.foreach_get(buf)
        px = buf.reshape(-1, channels)
        return px[:, :3].mean(0).astype(np.float64) if channels >= 3 else np.repeat(px[:, :1].mean(), 3)
    except Exception:  # noqa: BLE001 -- unreadable image: the caller warns
        return None


def _colour_input(socket, label, warnings):
    """Value of a Color input: its default, or an approximation with a
    warning when it is linked."""
    node, _ = _follow(socket)
    if node is None:
        return np.array(socket.default_value[:3], np.float64)
    mean = None
    if node.bl_idname == "ShaderNodeTexEnvironment" and node.image is not None:
        mean = _image_mean(node.image)
        if mean is not None:
            warnings.append(f"World: {label} comes from Environment Texture '{node.name}' "
                            f"('{node.image.name}'), not supported: using its mean colour "
                            f"({mean[0]:.4g}, {mean[1]:.4g}, {mean[2]:.4g}) as a uniform sky")
            return mean
    mean = np.array(socket.default_value[:3], np.float64)
    warnings.append(f"World: {label} comes from node '{node.name}' ({node.bl_idname}), not supported: "
                    f"using the socket's colour ({mean[0]:.4g}, {mean[1]:.4g}, {mean[2]:.4g})")
    return mean


def _float_input(socket, label, warnings):
    node, _ = _follow(socket)
    value = float(socket.default_value)
    if node is not None:
        warnings.append(f"World: {label} comes from node '{node.name}' ({node.bl_idname}), not supported: "
                        f"using {value:.4g}")
    return value


def world_radiance(world):
    """(radiance RGB (3,) float64, warnings) of a world as a uniform sky."""
    warnings: list[str] = []
    if world is None:
        return np.zeros(3), warnings
    tree = world.node_tree
    if tree is None:
        return np.array(world.color[:3], np.float64), warnings
    out = _active_output(tree)
    if out is None:
        warnings.append(f"World '{world.name}': no World Output node, the world is black")
        return np.zeros(3), warnings
    node, _ = _follow(out.inputs["Surface"])
    if node is None:
        return np.zeros(3), warnings
    if node.bl_idname in ("ShaderNodeBackground", "ShaderNodeEmission"):
        colour = _colour_input(node.inputs["Color"], f"'{node.name}' Color", warnings)
        strength = _float_input(node.inputs["Strength"], f"'{node.name}' Strength", warnings)
        return np.maximum(colour * strength, 0.0), warnings
    # unsupported shader: look for a Background node to take its colour from
    bg = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
    if bg is not None:
        colour = np.array(bg.inputs["Color"].default_value[:3], np.float64)
        strength = float(bg.inputs["Strength"].default_value)
        warnings.append(f"World: surface shader '{node.name}' ({node.bl_idname}) is not supported: using "
                        f"Background '{bg.name}' colour ({colour[0]:.4g}, {colour[1]:.4g}, {colour[2]:.4g}) "
                        f"x strength {strength:.4g} as a uniform sky")
    else:
        colour = np.array(world.color[:3], np.float64)
        strength = 1.0
        warnings.append(f"World: surface shader '{node.name}' ({node.bl_idname}) is not supported: using "
                        f"the world colour ({colour[0]:.4g}, {colour[1]:.4g}, {colour[2]:.4g}) x strength 1")
    return np.maximum(colour * strength, 0.0), warnings


def export_world(depsgraph, budget: int, seed: int):
    """(world_color (3,) float32, {directional_direction, directional_irradiance}, warnings)."""
    world = depsgraph.scene.world
    radiance, warnings = world_radiance(world)
    world_color = np.ascontiguousarray(radiance, np.float32)
    if not (radiance.max() > 0):
        return world_color, _empty(), warnings
    n = int(budget)
    if n <= 0:
        warnings.append("World: the light budget for the world is 0, the world lights nothing "
                        "(it stays visible as the background)")
        return world_color, _empty(), warnings
    direction, irradiance = conversions.uniform_sky_to_directional(radiance, n, seed)
    return world_color, {"directional_direction": np.ascontiguousarray(direction, np.float32),
                         "directional_irradiance": np.ascontiguousarray(irradiance, np.float32)}, warnings
