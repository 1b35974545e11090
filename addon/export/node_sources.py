"""Where a node input's value comes from, as Cycles flattens node groups
(intern/cycles/blender/shader.cpp: add_nodes, the proxy nodes at a group's
sockets): ``_source`` passes reroutes, muted nodes and node groups and
returns a ``Source``; ``_Typed`` stands for a group socket's type when a
value is converted there.
"""

from __future__ import annotations

from dataclasses import dataclass


def _group_output(tree):
    """A node group's active Group Output node (None if it has none)."""
    outs = [n for n in tree.nodes if n.bl_idname == 'NodeGroupOutput']
    return next((n for n in outs if n.is_active_output), outs[0] if outs else None)


@dataclass
class Source:
    """What feeds an input socket (``_source``): ``node`` and its output
    ``out`` inside the node groups ``path`` (the Group nodes entered,
    outermost first), or node None and ``default`` the socket whose default
    value it takes; ``entry`` the (Group node, output) through which the walk
    first entered a group (else None); ``crossed`` the types of the group
    sockets passed, the consumer's side first (each converts the value, as
    Cycles' proxy nodes)."""
    node: object
    out: object
    path: tuple
    default: object
    entry: tuple | None = None
    crossed: tuple = ()


def _source(socket, path=()) -> Source:
    """What feeds input ``socket`` of a node inside the node groups ``path``,
    as Cycles flattens groups: passing reroutes, muted nodes and node groups
    (a Group node's output continues at its tree's Group Output, a Group
    Input at the Group node's own input). Nothing feeding it: its default
    is the socket itself, or the input of the Group node (or Group Output)
    where the walk stopped."""
    default, entry, crossed = socket, None, []
    for _ in range(256):
        if socket is None or not socket.is_linked:
            break
        link = socket.links[0]
        if not link.is_valid or link.is_muted:
            break
        node, out = link.from_node, link.from_socket
        if node.bl_idname == 'NodeReroute':
            socket = node.inputs[0]
            continue
        if node.mute:
            # a muted node passes its first input of the same type through
            socket = next((i for i in node.inputs if i.type == out.type), None)
            continue
        if node.bl_idname == 'ShaderNodeGroup':
            gout = _group_output(node.node_tree) if node.node_tree is not None else None
            inner = next((i for i in gout.inputs if i.identifier == out.identifier), None) if gout else None
            if inner is None:
                break
            entry = entry or (node, out)
            crossed.append(out.type)
            path, socket, default = path + (node,), inner, inner
            continue
        if node.bl_idname == 'NodeGroupInput' and path:
            outer = next((i for i in path[-1].inputs if i.identifier == out.identifier), None)
            if outer is None:
                break
            crossed.append(out.type)
            path, socket, default = path[:-1], outer, outer
            continue
        return Source(node, out, path, default, entry, tuple(crossed))
    return Source(None, None, path, default, entry, tuple(crossed))


_VALUE_TYPES = {'VALUE', 'INT', 'BOOLEAN'}


@dataclass
class _Typed:
    """A stand-in for a socket of type ``type`` (a value converted at a
    group socket, ProgramBuilder._converted)."""
    type: str
