"""The average of a socket over the objects of a material that cannot be
baked over UVs (issue 13, section 2: "Without UVs: the average ..., with
a warning that names the material, node and socket"): an object without a
UV map, or a material used by several objects (one image cannot hold
their UV layouts).

A bake needs UVs to place its texels; each object gets a temporary UV map
for the bake only: each polygon its own cell of a k x k grid
(k = ceil(sqrt(faces))), s x s texels per cell, its corners on a circle
inside the cell (any triangulation of a polygon by its own corners stays
inside a convex image of it). Blender's Cycles bakes the socket's value
(addon/bake.py's Emission bake) at the texel centres; a texel inside the
image of loop triangle t is a point of t, and the texels inside t's image
are uniform over t (an affine map), so

    average = sum_t A_t m_t / sum_t A_t,

with m_t the mean of the texels inside t's image (the texel nearest its
centroid when none is) and A_t t's world-space area (the object's
transform applied), summed over the material's objects (its MAX_OBJECTS
largest when it has more: one bake each). The temporary UV
map is removed after the bake (the mesh's own active UV maps restored), the
image too; the value is kept on the material (an ID property per node and
output, with the key of the node sub-graph, mesh and transform it was made
for) and read by addon/export/nodes.py in place of the socket's own value.

Not averaged (named in the bake's warning, the socket's own value used):
a sub-graph that reads UV coordinates (the temporary layout would stand in
for them; Cycles renders it with UV (0, 0, 0) on an object without a UV
map), a mesh of more than MAX_RESOLUTION^2 faces.
"""

from __future__ import annotations

import hashlib
import math

import bpy
import numpy as np

from .export.mesh import loop_triangles

PROPERTY = "lightcuts_average:"        # + node name + ":" + output identifier
LAYOUT_UV = "LC average layout"
MAX_RESOLUTION = 2048
MAX_OBJECTS = 16                       # objects baked per average (largest first: largest())
TEXELS_PER_CELL = 64                   # s for a mesh of few faces (at most 512 / k)
# nodes that read the UV map (the active render one when unnamed)
_UV_READERS = {'ShaderNodeUVMap', 'ShaderNodeNormalMap', 'ShaderNodeTangent', 'ShaderNodeAttribute'}


def _key(material, node, out) -> str:
    return f"{PROPERTY}{node.name}:{out.identifier}"


def stored_average(material, node, out):
    """[r, g, b] of (material, node, output) made by the last bake_procedurals,
    or None (nodes.py)."""
    prop = material.get(_key(material, node, out)) if material is not None else None
    if prop is None or value_damage(prop) is not None or not prop.get("valid", False):
        return None
    return [float(x) for x in prop["value"]]


def stored_damage(material, node, out) -> tuple[str, str] | None:
    """(the ID property's name, why it is damaged: value_damage) of the
    stored average of (material, node, output), None when there is none or
    it is sound."""
    name = _key(material, node, out)
    prop = material.get(name)
    if prop is None:
        return None
    damage = value_damage(prop)
    return None if damage is None else (name, damage)


def value_damage(prop) -> str | None:
    """Why a stored average (the ID property {"key", "value", "valid",
    "why"}) cannot be used, or None: no value, not 3 numbers, a NaN or an
    infinity (a file edited by a script, a property of another version)."""
    if not hasattr(prop, "get"):
        return f"a {type(prop).__name__}, not the average's record"
    try:
        value = prop.get("value")
        rgb = np.asarray(list(value) if value is not None else [], np.float64)
    except (TypeError, ValueError) as exc:
        return f"its value is not numbers ({type(exc).__name__}: {exc})"
    if rgb.shape != (3,):
        return f"its value has {rgb.size} numbers, not 3"
    if not np.all(np.isfinite(rgb)):
        return "its value is NaN or infinite"
    return None


def invalidate(material, keep=()):
    """Marks the material's averages stale, but the ID property names in keep."""
    for name in list(material.keys()):
        if name.startswith(PROPERTY) and name not in keep and hasattr(material[name], "get"):
            material[name]["valid"] = False      # (a damaged one: bake.bake_procedurals says and drops it)


def reads_uvs(node) -> bool:
    """Whether ``node`` or a node upstream of it (through node groups) reads
    UV coordinates: a UV Map, Normal Map, Tangent, Attribute node, a Texture
    Coordinate's UV output in use, an Image Texture whose Vector is unlinked
    (its default: the UV map)."""
    seen, stack = set(), [node]
    while stack:
        n = stack.pop()
        if n.as_pointer() in seen:
            continue
        seen.add(n.as_pointer())
        kind = n.bl_idname
        if kind in _UV_READERS:
            return True
        if kind == 'ShaderNodeTexCoord' and n.outputs["UV"].is_linked:
            return True
        if kind == 'ShaderNodeTexImage' and not n.inputs["Vector"].is_linked:
            return True
        tree = getattr(n, "node_tree", None) if kind == 'ShaderNodeGroup' else None
        if tree is not None:
            stack.extend(tree.nodes)
        for sock in n.inputs:
            for link in sock.links:
                if link.is_valid and not link.is_muted:
                    stack.append(link.from_node)
    return False


def layout(n_faces: int):
    """(k, s, resolution) of the cell layout, or None beyond MAX_RESOLUTION."""
    k = max(1, math.ceil(math.sqrt(n_faces)))
    s = max(1, min(TEXELS_PER_CELL, 512 // k))
    if k * s > MAX_RESOLUTION:
        return None
    return k, s, k * s


def layout_uvs(loop_start, loop_total, k, s):
    """(L,2) texel coordinates of every corner: polygon f's corners on a
    circle of radius s/2 - 0.3 texels around its cell's centre, corner c of n
    at the angle 2 pi c / n + pi / 4 (a quad an axis-aligned square)."""
    n_poly = loop_total.shape[0]
    poly = np.repeat(np.arange(n_poly), loop_total)
    corner = np.arange(poly.shape[0]) - loop_start[poly]
    angle = 2 * np.pi * corner / loop_total[poly] + np.pi / 4     # 2 pi c / n + pi / 4
    radius = s / 2 - 0.3
    cx = (poly % k) * s + s / 2
    cy = (poly // k) * s + s / 2
    return np.stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)], axis=1)


def triangle_means(pixels, tri_uv, tri_poly, k, s):
    """(T,C) mean of the texels whose centres fall inside each triangle's
    image tri_uv (T,3,2) (texel units) in polygon tri_poly's cell; the texel
    under the centroid where none does. pixels (R,R,C), row 0 at v = 0."""
    res = pixels.shape[0]
    j, i = np.mgrid[0:s, 0:s]
    grid = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.float64)    # (s^2, 2) texel of the cell
    origin = np.stack([(tri_poly % k) * s, (tri_poly // k) * s], axis=1).astype(np.float64)
    texel = origin[:, None, :] + grid[None]                              # (T, s^2, 2)
    centre = texel + 0.5
    a, b, c = tri_uv[:, 0, None, :], tri_uv[:, 1, None, :], tri_uv[:, 2, None, :]

    def edge(p, q, x):   # (q - p) x (x - p): > 0 left of p -> q
        return (q[..., 0] - p[..., 0]) * (x[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (x[..., 0] - p[..., 0])

    e0, e1, e2 = edge(a, b, centre), edge(b, c, centre), edge(c, a, centre)
    eps = 1e-9
    inside = ((e0 >= -eps) & (e1 >= -eps) & (e2 >= -eps)) | ((e0 <= eps) & (e1 <= eps) & (e2 <= eps))
    tx = np.clip(texel[..., 0].astype(np.int64), 0, res - 1)
    ty = np.clip(texel[..., 1].astype(np.int64), 0, res - 1)
    values = pixels[ty, tx]                                              # (T, s^2, C)
    count = inside.sum(axis=1)
    mean = np.einsum("tn,tnc->tc", inside.astype(np.float64), values) / np.maximum(count, 1)[:, None]
    centroid = tri_uv.mean(axis=1)
    cx = np.clip(centroid[:, 0].astype(np.int64), 0, res - 1)
    cy = np.clip(centroid[:, 1].astype(np.int64), 0, res - 1)
    return np.where(count[:, None] > 0, mean, pixels[cy, cx])


def world_areas(positions, tri_vert, matrix):
    """(T,) areas of the triangles after the 4x4 transform: |(b - a) x (c - a)| / 2."""
    p = positions @ matrix[:3, :3].T + matrix[:3, 3]
    a, b, c = p[tri_vert[:, 0]], p[tri_vert[:, 1]], p[tri_vert[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def average_key(node, out, objects) -> str:
    from .bake import bake_key
    h = hashlib.sha1()
    for ob in objects:
        h.update(bake_key(node, out, ob.data, 0).encode())
        h.update(np.array(ob.matrix_world, np.float64).tobytes())
    return h.hexdigest()[:16]


def average_socket(scene, objects, material, node, out, bake_one, why=""):
    """([r, g, b] or None, reason if None, baked now) of the socket over
    ``objects`` (the mesh objects that use the material), area-weighted over
    all their faces; ``why`` (the reason it is not baked over UVs) is kept
    for nodes.py's warning. bake_one: addon/bake.py's _bake_one."""
    if reads_uvs(node):
        return None, "it reads UV coordinates", False
    objects = largest(objects)
    fits = [layout(len(ob.data.polygons)) for ob in objects]
    if any(fit is None for fit in fits):
        return None, f"more than {MAX_RESOLUTION ** 2} faces", False
    name = _key(material, node, out)
    key = average_key(node, out, objects)
    prop = material.get(name)
    if prop is not None and prop.get("key") == key and value_damage(prop) is None:
        material[name]["valid"] = True
        return [float(x) for x in prop["value"]], None, False
    total, weight = np.zeros(3), 0.0
    for ob, fit in zip(objects, fits):
        part = _object_sums(scene, ob, fit, material, node, out, bake_one)
        if isinstance(part, str):
            return None, part, False
        total += part[0]
        weight += part[1]
    if not weight > 0:
        return None, "its faces have no area", False
    value = [float(x) for x in total / weight]                  # sum_t A_t m_t / sum_t A_t
    material[name] = {"key": key, "value": value, "valid": True, "why": why}
    return value, None, True


def largest(objects, limit=None):
    """The ``limit`` (MAX_OBJECTS) objects of largest world-space area
    (object-space face areas times |det M|^(2/3)), all when fewer: one bake
    per object, so a material on hundreds of objects is averaged over a
    sample of them."""
    limit = MAX_OBJECTS if limit is None else limit
    if len(objects) <= limit:
        return list(objects)

    def area(ob):
        a = np.empty(len(ob.data.polygons), np.float64)
        ob.data.polygons.foreach_get("area", a)
        return float(a.sum()) * abs(np.linalg.det(np.array(ob.matrix_world)[:3, :3])) ** (2 / 3)

    return sorted(objects, key=area, reverse=True)[:limit]


def stored_reason(material, node, out) -> str:
    prop = material.get(_key(material, node, out)) if material is not None else None
    return str(prop.get("why", "")) if prop is not None and hasattr(prop, "get") else ""


def _object_sums(scene, ob, fit, material, node, out, bake_one):
    """(sum_t A_t m_t (3,), sum_t A_t) over ob's triangles, or the reason
    it failed (a str). The mesh's UV maps (active, active render) are
    restored after the bake."""
    mesh = ob.data
    k, s, res = fit
    n_poly, n_loop = len(mesh.polygons), len(mesh.loops)
    loop_start = np.empty(n_poly, np.int64)
    loop_total = np.empty(n_poly, np.int64)
    mesh.polygons.foreach_get("loop_start", loop_start)
    mesh.polygons.foreach_get("loop_total", loop_total)
    uv = layout_uvs(loop_start, loop_total, k, s)
    active = mesh.uv_layers.active.name if mesh.uv_layers.active is not None else None
    render = next((u.name for u in mesh.uv_layers if u.active_render), None)
    layer = mesh.uv_layers.new(name=LAYOUT_UV)
    if layer is None:
        return "a UV map could not be added"
    try:
        layer.uv.foreach_set("vector", (uv / res).astype(np.float32).ravel())
        mesh.uv_layers.active = layer
        layer.active_render = True
        image = bake_one(scene, ob, material, node, out, "LC average " + ob.name, res)
        if image is None:
            return "the bake failed"
        try:
            pixels = np.empty(res * res * 4, np.float32)
            image.pixels.foreach_get(pixels)
        finally:
            bpy.data.images.remove(image)
    finally:
        mesh.uv_layers.remove(mesh.uv_layers[LAYOUT_UV])
        if active is not None:
            mesh.uv_layers.active = mesh.uv_layers[active]
        if render is not None:
            mesh.uv_layers[render].active_render = True
    pixels = pixels.reshape(res, res, 4)[..., :3].astype(np.float64)
    mesh.calc_loop_triangles()
    tri_loops, tri_poly = (a.astype(np.int64) for a in loop_triangles(mesh))
    corner_vert = np.empty(n_loop, np.int64)
    mesh.loops.foreach_get("vertex_index", corner_vert)
    positions = np.empty(len(mesh.vertices) * 3, np.float64)
    mesh.vertices.foreach_get("co", positions)
    means = triangle_means(pixels, uv[tri_loops], tri_poly, k, s)
    area = world_areas(positions.reshape(-1, 3), corner_vert[tri_loops], np.array(ob.matrix_world, np.float64))
    return area @ means, float(area.sum())
