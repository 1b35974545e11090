"""Geometry of the evaluated depsgraph -> world-space triangle arrays.

Every visible instance of ``depsgraph.object_instances`` whose object has
surface geometry is exported: meshes (modifiers applied by the evaluated
depsgraph), and curves, surfaces, text and metaballs through
``to_mesh()``/``to_mesh_clear()``. Each unique mesh is read once with the
memcpy-fast attribute buffers (``position``, ``.corner_vert``,
``material_index``, ``corner_normals``) and triangulated in numpy (triangles
and quads split exactly as Blender's own tessellation does; meshes with
n-gons use ``loop_triangles``); its instances are then transformed together
with numpy: positions by the matrix, shading normals by its inverse
transpose (so negative scale keeps correct normals; the winding flips but the
core faces normals towards the viewer anyway).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from lightcuts_core.node_programs.attributes import OBJECT_INFO, OBJECT_MATRIX, PARTICLE_INFO, PARTICLE_INFO_CHANNELS
from lightcuts_core.scene import MAX_COORDINATE

from .particle_info import DUMMY as _DUMMY_PARTICLE_ROW, ParticleInfoReader

_DUMMY_PARTICLE = _DUMMY_PARTICLE_ROW.tolist()

GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}
# Objects with nothing to draw: no warning.
SILENT_TYPES = {'EMPTY', 'LIGHT', 'CAMERA', 'ARMATURE', 'LATTICE', 'SPEAKER', 'LIGHT_PROBE'}

_CHUNK_ROWS = 1 << 22  # corners transformed per numpy call (memory bound)


@dataclasses.dataclass
class LocalMesh:
    """One unique mesh in its object space. T triangles."""

    vertices: np.ndarray  # (T,3,3) float32
    normals: np.ndarray  # (T,3,3) float32 corner (shading) normals
    slot: np.ndarray  # (T,) int32 material slot index
    degenerate: int = 0  # zero-area triangles dropped from this mesh
    attributes: dict = dataclasses.field(default_factory=dict)  # name -> (T,3,C) float32, object space

    @property
    def n_triangles(self) -> int:
        return int(self.vertices.shape[0])


@dataclasses.dataclass
class MeshExport:
    tri_vertices: np.ndarray  # (T,3,3) float32 world space
    tri_normals: np.ndarray  # (T,3,3) float32 unit
    tri_material: np.ndarray  # (T,) int32 into the MaterialTable
    warnings: list
    stats: dict
    # The object of each triangle (the Object Index and Cryptomatte passes):
    # (T,) int32 into object_names / object_pass_index (O,) int32.
    tri_object: np.ndarray | None = None
    object_names: tuple = ()
    object_pass_index: np.ndarray | None = None
    attributes: dict = dataclasses.field(default_factory=dict)  # name -> (T,3,C) float32 (tangents in world space)


def _tessellate(loop_start: np.ndarray, loop_total: np.ndarray, positions: np.ndarray,
                corner_vert: np.ndarray):
    """Corner (loop) indices (T,3) and polygon of each triangle (T,) for a
    mesh of triangles and quads, identical to Blender's tessellation: a quad
    (0,1,2,3) is split into (0,1,2),(0,2,3), or into (0,1,3),(1,2,3) when the
    first split is folded (``is_quad_flip_v3_first_third_fast``)."""
    n_tris = loop_total - 2
    first = np.cumsum(n_tris) - n_tris  # first triangle of each polygon
    total = int(n_tris.sum())
    loops = np.empty((total, 3), np.int32)
    tri_poly = np.repeat(np.arange(loop_start.shape[0], dtype=np.int32), n_tris)

    tri = np.flatnonzero(loop_total == 3)
    if tri.size:
        loops[first[tri]] = loop_start[tri, None] + np.arange(3, dtype=np.int32)
    quad = np.flatnonzero(loop_total == 4)
    if quad.size:
        lq = loop_start[quad, None] + np.arange(4, dtype=np.int32)
        v = np.take(positions, np.take(corner_vert, lq), axis=0)  # (Q,4,3)
        d13 = v[:, 2] - v[:, 0]
        cross_a = _cross(v[:, 1] - v[:, 0], d13)
        cross_b = _cross(v[:, 3] - v[:, 0], d13)
        flip = np.einsum("ij,ij->i", cross_a, cross_b) > 0
        a = np.where(flip[:, None], lq[:, [0, 1, 3]], lq[:, [0, 1, 2]])
        b = np.where(flip[:, None], lq[:, [1, 2, 3]], lq[:, [0, 2, 3]])
        loops[first[quad]] = a
        loops[first[quad] + 1] = b
    return loops, tri_poly


@dataclasses.dataclass
class RawMesh:
    """The buffers of one Blender mesh, as read (object space)."""

    positions: np.ndarray  # (V,3) float32
    corner_vert: np.ndarray  # (L,) int32
    corner_normals: np.ndarray  # (L,3) float32
    loop_start: np.ndarray  # (P,) int32
    loop_total: np.ndarray  # (P,) int32
    face_slot: np.ndarray  # (P,) int32 material slot of each face
    ngon_loops: np.ndarray | None  # (T,3) Blender's tessellation when there are n-gons
    ngon_poly: np.ndarray | None  # (T,)
    attributes: dict = dataclasses.field(default_factory=dict)  # name -> (L,C) float32 per corner
    missing: list = dataclasses.field(default_factory=list)  # requested attributes the mesh lacks


# The UV pass's attribute (lightcuts_core.aovs): (u, v, 1) of the active
# render UV map per corner, (0, 0, 0) on meshes without one (as Cycles).
UV_PASS = "uv_pass"


def attribute_channels(name: str) -> int:
    """Channels of a per-corner attribute by its name (nodes.py's names)."""
    if name.startswith("uv:"):
        return 2
    if name.startswith(("color:", "tangent:", "attr:")):
        return 4
    if name == OBJECT_MATRIX:
        return 12
    if name == OBJECT_INFO:
        return 6
    if name == PARTICLE_INFO:
        return PARTICLE_INFO_CHANNELS
    return 3


def _corner_values(attr, corner_vert, loop_start, loop_total, n_loop) -> np.ndarray | None:
    """(L,4) float32 of a generic attribute (float, vector, 2D, colour) on
    the point, corner or face domain, expanded to corners."""
    kinds = {'FLOAT': ("value", 1), 'FLOAT_VECTOR': ("vector", 3), 'FLOAT2': ("vector", 2),
             'FLOAT_COLOR': ("color", 4), 'BYTE_COLOR': ("color", 4), 'INT': ("value", 1),
             'BOOLEAN': ("value", 1)}
    kind = kinds.get(attr.data_type)
    if kind is None or attr.domain not in ('POINT', 'CORNER', 'FACE'):
        return None
    prop, c = kind
    n = len(attr.data)
    buf = np.empty(n * c, np.float32) if attr.data_type not in ('INT', 'BOOLEAN') else np.empty(n * c, np.int32)
    attr.data.foreach_get(prop, buf)
    values = np.zeros((n, 4), np.float32)
    values[:, 3] = 1.0
    values[:, :c] = buf.reshape(n, c)
    if c == 1:
        values[:, 1:3] = values[:, :1]
    if attr.domain == 'POINT':
        return values[corner_vert]
    if attr.domain == 'FACE':
        return np.repeat(values, loop_total, axis=0)[:n_loop]
    return values


def _read_attributes(mesh, names, corner_vert, loop_start, loop_total, positions, corner_normals=None):
    """{name: (L,C) float32} of the requested per-corner attributes
    (nodes.py's names) and the names the mesh lacks."""
    out, missing = {}, []
    n_loop = corner_vert.shape[0]
    attrs = mesh.attributes
    for name in sorted(names):
        value = None
        if name == UV_PASS:
            layer = next((u for u in mesh.uv_layers if u.active_render), None)
            if layer is not None:
                buf = np.ones((n_loop, 3), np.float32)
                uv = np.empty(n_loop * 2, np.float32)
                attrs[layer.name].data.foreach_get("vector", uv)
                buf[:, :2] = uv.reshape(-1, 2)
                value = buf
            else:
                value = np.zeros((n_loop, 3), np.float32)   # Cycles: (0, 0, 0) without a UV map
        elif name.startswith("uv:") or name.startswith("tangent:"):
            uv_name = name.split(":", 1)[1]
            layer = None
            if uv_name:
                layer = mesh.uv_layers.get(uv_name)
            else:
                layer = next((u for u in mesh.uv_layers if u.active_render), None)
            if layer is not None and name.startswith("uv:"):
                buf = np.empty(n_loop * 2, np.float32)
                attrs[layer.name].data.foreach_get("vector", buf)
                value = buf.reshape(-1, 2)
            elif layer is not None:
                try:
                    mesh.calc_tangents(uvmap=layer.name)  # Blender's own MikkTSpace tangents
                except RuntimeError:
                    value = None
                else:
                    t = np.empty(n_loop * 3, np.float32)
                    mesh.loops.foreach_get("tangent", t)
                    sign = np.empty(n_loop, np.float32)
                    mesh.loops.foreach_get("bitangent_sign", sign)
                    value = np.concatenate([t.reshape(-1, 3), sign[:, None]], axis=1)
        elif name.startswith("color:"):
            cname = name.split(":", 1)[1]
            cols = mesh.color_attributes
            if not cname:
                idx = cols.render_color_index
                attr = cols[idx] if 0 <= idx < len(cols) else (cols[0] if len(cols) else None)
            else:
                attr = cols.get(cname)
            if attr is not None:
                value = _corner_values(attr, corner_vert, loop_start, loop_total, n_loop)
        elif name.startswith("attr:"):
            aname = name.split(":", 1)[1]
            attr = attrs.get(aname)
            if attr is not None:
                value = _corner_values(attr, corner_vert, loop_start, loop_total, n_loop)
        elif name == "object":
            value = positions[corner_vert]
        elif name in (OBJECT_MATRIX, OBJECT_INFO, PARTICLE_INFO):
            # (filled per instance by assemble / export_meshes: the object's transform, its info, its particle)
            value = np.zeros((n_loop, attribute_channels(name)), np.float32)
        elif name == "object_normal" and corner_normals is not None:
            value = corner_normals            # (object space: Texture Coordinate > Normal)
        elif name == "generated":
            # Cycles: generated = (co - texspace_location) / (2 texspace_size) + 0.5
            loc = np.array(mesh.texspace_location, np.float32)
            size = np.array(mesh.texspace_size, np.float32)
            size = np.where(np.abs(size) < 1e-7, 1e-7, size)
            value = (positions[corner_vert] - loc) / (2 * size) + 0.5
        if value is None:
            missing.append(name)
        else:
            out[name] = np.ascontiguousarray(value, np.float32)
    return out, missing


def loop_triangles(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Blender's own tessellation of mesh (mesh.loop_triangles): the
    corners (loops) of each triangle (T,3) int32 and its face (T,) int32."""
    n_tri = len(mesh.loop_triangles)
    loops = np.empty(n_tri * 3, np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    poly = np.empty(n_tri, np.int32)
    mesh.loop_triangle_polygons.foreach_get("value", poly)
    return loops.reshape(-1, 3), poly


def read_raw(mesh, attribute_names=()) -> RawMesh | None:
    """The attribute buffers of a mesh (memcpy-fast foreach_get) and the
    per-corner attributes ``attribute_names`` (nodes.py's names); None
    without faces."""
    n_poly = len(mesh.polygons)
    n_vert = len(mesh.vertices)
    n_loop = len(mesh.loops)
    if n_poly == 0 or n_vert == 0:
        return None
    attrs = mesh.attributes
    positions = np.empty(n_vert * 3, np.float32)
    attrs["position"].data.foreach_get("vector", positions)
    corner_vert = np.empty(n_loop, np.int32)
    attrs[".corner_vert"].data.foreach_get("value", corner_vert)
    loop_total = np.empty(n_poly, np.int32)
    mesh.polygons.foreach_get("loop_total", loop_total)
    loop_start = np.empty(n_poly, np.int32)
    mesh.polygons.foreach_get("loop_start", loop_start)
    ngon_loops = ngon_poly = None
    if loop_total.max() > 4 or loop_total.min() < 3:
        # n-gons: Blender's own (ear-clipping) tessellation through RNA
        ngon_loops, ngon_poly = loop_triangles(mesh)
    corner_normals = np.empty(n_loop * 3, np.float32)
    mesh.corner_normals.foreach_get("vector", corner_normals)
    mat_attr = attrs.get("material_index")
    if mat_attr is not None and mat_attr.domain == 'FACE':
        face_slot = np.empty(n_poly, np.int32)
        mat_attr.data.foreach_get("value", face_slot)
    else:
        face_slot = np.zeros(n_poly, np.int32)
    positions = positions.reshape(-1, 3)
    extra, missing = ({}, [])
    if attribute_names:
        extra, missing = _read_attributes(mesh, attribute_names, corner_vert, loop_start, loop_total, positions,
                                          corner_normals.reshape(-1, 3))
    return RawMesh(positions, corner_vert, corner_normals.reshape(-1, 3),
                   loop_start, loop_total, face_slot, ngon_loops, ngon_poly, extra, missing)


def assemble(raws: list, matrices: np.ndarray | None = None):
    """Triangles of several raw meshes in one batch of numpy operations.

    ``matrices`` (N,4,4): mesh i is transformed by matrices[i] (positions by
    the matrix, corner normals by its inverse transpose); None keeps object
    space. Tessellation always uses the object-space positions (as Blender).
    Zero-area triangles are dropped with the core's criterion
    (Scene.drop_degenerate_triangles: relative to the batch's diagonal).

    Returns vertices (T,3,3), unit normals (T,3,3), slot (T,) int32, mesh
    index (T,) int32, number of degenerate triangles dropped, and the
    per-corner attributes {name: (T,3,C)} (zeros where a mesh lacks one;
    tangents transformed like positions' directions and normalised).
    """
    n_v = np.array([r.positions.shape[0] for r in raws])
    n_l = np.array([r.corner_vert.shape[0] for r in raws])
    n_p = np.array([r.loop_total.shape[0] for r in raws])
    v_off = np.concatenate([[0], np.cumsum(n_v)[:-1]]).astype(np.int32)
    l_off = np.concatenate([[0], np.cumsum(n_l)[:-1]]).astype(np.int32)
    p_off = np.concatenate([[0], np.cumsum(n_p)[:-1]]).astype(np.int32)
    cat = np.concatenate
    local_pos = cat([r.positions for r in raws]) if len(raws) > 1 else raws[0].positions
    corner_vert = cat([r.corner_vert + o for r, o in zip(raws, v_off)])
    corner_normals = cat([r.corner_normals for r in raws]) if len(raws) > 1 else raws[0].corner_normals
    face_slot = cat([r.face_slot for r in raws])
    poly_mesh = np.repeat(np.arange(len(raws), dtype=np.int32), n_p)

    quad = [i for i, r in enumerate(raws) if r.ngon_loops is None]
    parts_loops, parts_poly = [], []
    if quad:
        ls = cat([raws[i].loop_start + l_off[i] for i in quad])
        lt = cat([raws[i].loop_total for i in quad])
        poly_ids = cat([np.arange(n_p[i], dtype=np.int32) + p_off[i] for i in quad])
        loops, tri_poly = _tessellate(ls, lt, local_pos, corner_vert)
        parts_loops.append(loops)
        parts_poly.append(poly_ids[tri_poly])
    for i, r in enumerate(raws):
        if r.ngon_loops is not None:
            parts_loops.append(r.ngon_loops + l_off[i])
            parts_poly.append(r.ngon_poly + p_off[i])
    tri_loops = cat(parts_loops) if len(parts_loops) > 1 else parts_loops[0]
    tri_poly = cat(parts_poly) if len(parts_poly) > 1 else parts_poly[0]

    if matrices is None:
        world_pos, world_cn = local_pos, corner_normals
    else:
        m = np.asarray(matrices, np.float32)
        inv = _inv3(m[:, :3, :3].astype(np.float64)).astype(np.float32)
        world_pos = np.empty_like(local_pos)
        world_cn = np.empty_like(corner_normals)
        for i, r in enumerate(raws):  # one matmul per mesh (per object, not per vertex)
            a, b = v_off[i], v_off[i] + n_v[i]
            np.matmul(r.positions, m[i, :3, :3].T, out=world_pos[a:b])
            world_pos[a:b] += m[i, :3, 3]
            a, b = l_off[i], l_off[i] + n_l[i]
            np.matmul(r.corner_normals, inv[i], out=world_cn[a:b])

    # np.take gathers rows ~4x faster than fancy indexing
    vertices = np.take(world_pos, np.take(corner_vert, tri_loops), axis=0)
    normals = np.take(world_cn, tri_loops, axis=0)
    slot = face_slot[tri_poly]
    mesh_index = poly_mesh[tri_poly]

    names = sorted({k for r in raws for k in r.attributes})
    tri_attrs = {}
    for name in names:
        c = attribute_channels(name)
        parts = []
        for i, r in enumerate(raws):
            a = r.attributes.get(name)
            if a is None:
                a = np.zeros((n_l[i], c), np.float32)
            elif name.startswith("tangent:") and matrices is not None:
                a = a.copy()
                a[:, :3] = a[:, :3] @ np.asarray(matrices[i], np.float32)[:3, :3].T
            elif name == OBJECT_MATRIX:
                # the rows of the object's 3 x 4 transform (identity in object space)
                m = np.eye(4) if matrices is None else np.asarray(matrices[i])
                a = np.broadcast_to(np.asarray(m[:3, :4], np.float32).ravel(), (n_l[i], 12))
            parts.append(a[:, :c] if a.shape[1] >= c else np.pad(a, ((0, 0), (0, c - a.shape[1]))))
        flat = np.concatenate(parts) if len(parts) > 1 else parts[0]
        tri_attrs[name] = np.take(flat, tri_loops, axis=0)  # (T,3,C)
        if name.startswith("tangent:"):
            _normalise_rows(tri_attrs[name][..., :3])

    # A position that is NaN, infinite or beyond MAX_COORDINATE (a driver,
    # a modifier; Blender stores inf as FLT_MAX: export_meshes warns naming
    # the object) drops its triangles; the batch's diagonal is over the
    # usable positions only (before: one NaN made it NaN, so that every
    # triangle of the batch failed the area test and was dropped).
    finite_pos = usable_positions(world_pos)  # (V,)
    bounded = world_pos if finite_pos.all() else world_pos[finite_pos]
    with np.errstate(over="ignore", invalid="ignore"):
        if bounded.shape[0]:
            lo = bounded.min(axis=0).astype(np.float64)
            hi = bounded.max(axis=0).astype(np.float64)
            diag2 = max(float(np.sum((hi - lo) ** 2)), 1e-24)
        else:
            diag2 = 1e-24
        cross = _cross(vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0])
        area2 = np.einsum("ij,ij->i", cross, cross)  # (2 area)^2
    finite_tri = usable_positions(vertices.reshape(-1, 3)).reshape(-1, 3).all(axis=1)  # (T,)
    keep = finite_tri & (area2 > (1e-12 * diag2) ** 2)
    degenerate = int(np.count_nonzero(finite_tri) - np.count_nonzero(keep))  # (zero-area ones only)
    if not keep.all():
        vertices, normals = vertices[keep], normals[keep]
        slot, mesh_index = slot[keep], mesh_index[keep]
        tri_attrs = {k: v[keep] for k, v in tri_attrs.items()}
    vertices = np.ascontiguousarray(vertices)
    normals = np.ascontiguousarray(normals)
    _normalise_normals(vertices, normals)
    return vertices, normals, slot.astype(np.int32), mesh_index, degenerate, tri_attrs


def usable_positions(positions: np.ndarray) -> np.ndarray:
    """(N,3) positions -> (N,) bool: every coordinate finite and within
    +-MAX_COORDINATE (the core's Scene.validate bound; NaN compares false)."""
    return (np.abs(positions) <= MAX_COORDINATE).all(axis=1)


def _normalise_rows(v: np.ndarray) -> None:
    """Unit vectors in place along the last axis (zero rows stay zero)."""
    length = np.sqrt(np.einsum("...i,...i->...", v, v))
    v /= np.maximum(length, 1e-30)[..., None]


def read_mesh(mesh, attribute_names=()) -> LocalMesh | None:
    """A Blender mesh -> LocalMesh in object space (None without faces)."""
    raw = read_raw(mesh, attribute_names)
    return local_mesh(raw) if raw is not None else None


def local_mesh(raw: RawMesh) -> LocalMesh | None:
    vertices, normals, slot, _, degenerate, attrs = assemble([raw])
    if vertices.shape[0] == 0:
        return None
    return LocalMesh(vertices, normals, slot, degenerate, attrs)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N,3) arrays (np.cross is slow on small ones)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _inv3(m: np.ndarray) -> np.ndarray:
    """Inverses of (K,3,3) matrices by cofactors (np.linalg.inv costs more
    per call than the whole transform of a small mesh)."""
    r0, r1, r2 = m[:, 0], m[:, 1], m[:, 2]
    c0 = _cross(r1, r2)
    c1 = _cross(r2, r0)
    c2 = _cross(r0, r1)
    det = np.einsum("ij,ij->i", r0, c0)
    return np.stack([c0, c1, c2], axis=2) / det[:, None, None]


def _transform_group(local: LocalMesh, matrices: np.ndarray, out_v: np.ndarray,
                     out_n: np.ndarray) -> None:
    """Write K instances of ``local`` (matrices (K,4,4)) into out_v/out_n of
    shape (K*T,3,3)."""
    t = local.n_triangles
    k_total = matrices.shape[0]
    rows = 3 * t
    per_chunk = max(1, _CHUNK_ROWS // max(rows, 1))
    lv = local.vertices.reshape(1, rows, 3)
    ln = local.normals.reshape(1, rows, 3)
    for k0 in range(0, k_total, per_chunk):
        k1 = min(k_total, k0 + per_chunk)
        m = matrices[k0:k1].astype(np.float32)
        rot = m[:, :3, :3]
        wv = np.matmul(lv, rot.transpose(0, 2, 1))
        wv += m[:, None, :3, 3]
        # n' = R^-T n, i.e. row vectors n @ R^-1.
        inv = _inv3(rot.astype(np.float64)).astype(np.float32)
        wn = np.matmul(ln, inv)
        out_v[k0 * t:k1 * t] = wv.reshape(-1, 3, 3)
        out_n[k0 * t:k1 * t] = wn.reshape(-1, 3, 3)
        _normalise_normals(out_v[k0 * t:k1 * t], out_n[k0 * t:k1 * t])


def _normalise_normals(tri_vertices: np.ndarray, tri_normals: np.ndarray) -> None:
    """Unit shading normals in place; zero-length ones become the face normal."""
    flat = tri_normals.reshape(-1, 3)
    sq = np.einsum("ij,ij->i", flat, flat)
    good = sq > 1e-30
    with np.errstate(divide="ignore"):
        scale = 1.0 / np.sqrt(sq)
    if good.all():
        flat *= scale[:, None]
        return
    scale[~good] = 0.0
    flat *= scale[:, None]
    bad_rows = np.flatnonzero(~good)
    bad_tri = np.unique(bad_rows // 3)
    v = tri_vertices[bad_tri]
    fn = _cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    fl = np.linalg.norm(fn, axis=1, keepdims=True)
    fn = np.where(fl > 1e-30, fn / np.maximum(fl, 1e-30), np.array([0, 0, 1], np.float32))
    flat[bad_rows] = fn[np.searchsorted(bad_tri, bad_rows // 3)]


def export_meshes(depsgraph, material_table, extra_attributes=()) -> MeshExport:
    """All visible surface geometry of ``depsgraph`` in world space, with
    the per-corner attributes its materials read plus ``extra_attributes``
    (e.g. UV_PASS for the UV pass)."""
    warnings: list[str] = []
    warned: set = set()
    cache: dict = {}  # geometry key -> LocalMesh or None
    non_finite: dict = {}  # geometry key -> number of NaN / infinite positions
    groups: dict = {}  # geometry key -> [matrices], [slot maps]
    slot_maps: dict = {}
    objects: dict = {}  # object name -> (index, pass index)
    stats = {"instances": 0, "skipped_non_finite": 0, "skipped_singular": 0,
             "types": {}}
    particles = ParticleInfoReader(depsgraph)     # (its instances' Particle Info)

    for inst in depsgraph.object_instances:
        ob = inst.object
        ob_type = ob.type
        stats["types"][ob_type] = stats["types"].get(ob_type, 0) + 1
        if ob_type not in GEOMETRY_TYPES:
            if ob_type not in SILENT_TYPES and ob.name not in warned:
                warned.add(ob.name)
                warnings.append(f"Object '{ob.name}': type {ob_type} is not supported; skipped")
            continue
        if not inst.show_self:
            continue
        mw = inst.matrix_world.copy()  # copied inside the loop
        name = ob.name
        det = mw.to_3x3().determinant()
        if not (math.isfinite(det) and math.isfinite(sum(mw.translation))):
            stats["skipped_non_finite"] += 1
            if ("nan", name) not in warned:
                warned.add(("nan", name))
                warnings.append(f"Object '{name}': its transform contains NaN or infinite values; skipped")
            continue
        if abs(det) < 1e-30:
            stats["skipped_singular"] += 1
            continue
        matrix = np.array(mw, np.float32)

        mats = [material_table.index(slot.material) for slot in ob.material_slots]
        needed = set(extra_attributes)
        for idx in mats:
            program = material_table.infos[idx].program
            if program is not None:
                needed.update(program.attributes)
        if ob_type == 'MESH':
            data = ob.data
            key = ("mesh", data.as_pointer())
            if key not in cache:
                cache[key] = read_raw(data, needed)
        else:
            key = ("to_mesh", ob.as_pointer(), ob.data.as_pointer() if ob.data else 0)
            if key not in cache:
                try:
                    mesh = ob.to_mesh()
                except RuntimeError:
                    mesh = None
                try:
                    cache[key] = read_raw(mesh, needed) if mesh is not None else None
                finally:
                    ob.to_mesh_clear()
        if cache[key] is None:
            continue
        bad = non_finite.get(key)
        if bad is None:
            bad = non_finite[key] = int(np.count_nonzero(~usable_positions(cache[key].positions)))
        if bad and ("nan_vertex", name) not in warned:
            warned.add(("nan_vertex", name))
            warnings.append(f"Object '{name}': {bad} vertex position{'s are' if bad > 1 else ' is'} NaN, "
                            f"infinite or beyond {MAX_COORDINATE:.0e} m (a driver or modifier?); the faces "
                            "using them are skipped")
        for miss in cache[key].missing:
            if ("attr", name, miss) not in warned:
                warned.add(("attr", name, miss))
                what = miss.split(":", 1)
                label = {"uv": "UV map", "tangent": "UV map (for tangents)", "color": "colour attribute",
                         "attr": "attribute"}.get(what[0], what[0])
                warnings.append(f"Object '{name}': its materials read the {label} "
                                f"'{what[1] if len(what) > 1 and what[1] else '(active render)'}', which it does "
                                "not have (or it has n-gons, for tangents); zeros are used")

        map_key = (ob.as_pointer(), key)
        slot_map = slot_maps.get(map_key)
        if slot_map is None:
            slot_map = np.array(mats or [0], np.int32)
            slot_maps[map_key] = slot_map
        group = groups.setdefault(key, ([], [], [], [], []))
        group[0].append(matrix)
        group[1].append(slot_map)
        group[2].append(_object_id(objects, inst, ob))
        # (an instance whose materials do not read Object Info: zeros, never read)
        group[3].append(_object_info(objects, inst, ob) if OBJECT_INFO in needed else _NO_INFO)
        # (likewise its particle's Particle Info: particle_info.py)
        group[4].append(particles.row(inst) if PARTICLE_INFO in needed else _DUMMY_PARTICLE)
        stats["instances"] += 1

    # Meshes drawn once: one batch, transformed per vertex before
    # tessellation. Meshes drawn several times: triangulated once in object
    # space, then each instance transformed (grouped numpy).
    single = [key for key, g in groups.items() if len(g[0]) == 1]
    multi = [key for key, g in groups.items() if len(g[0]) > 1]
    parts_v, parts_n, parts_m, parts_o = [], [], [], []
    parts_a: list = []  # per part: {name: (T_part,3,C)}
    degenerate = 0
    if single:
        raws = [cache[key] for key in single]
        mats = np.stack([groups[key][0][0] for key in single])
        v, n, slot, mesh_index, dropped, single_attrs = assemble(raws, mats)
        maps = [groups[key][1][0] for key in single]
        n_slots = np.array([m.shape[0] for m in maps])
        map_off = np.concatenate([[0], np.cumsum(n_slots)[:-1]])
        flat_maps = np.concatenate(maps)
        # Blender clamps out-of-range material indices to the last slot.
        slot = np.clip(slot, 0, n_slots[mesh_index] - 1)
        parts_v.append(v)
        parts_n.append(n)
        parts_m.append(flat_maps[map_off[mesh_index] + slot].astype(np.int32))
        parts_o.append(np.array([groups[key][2][0] for key in single], np.int32)[mesh_index])
        if OBJECT_INFO in single_attrs:      # (each mesh's one instance's Object Info)
            infos = np.array([groups[key][3][0] for key in single], np.float32)
            single_attrs[OBJECT_INFO][:] = infos[mesh_index][:, None, :]
        if PARTICLE_INFO in single_attrs:    # (and its Particle Info)
            rows = np.array([groups[key][4][0] for key in single], np.float32)
            single_attrs[PARTICLE_INFO][:] = rows[mesh_index][:, None, :]
        parts_a.append(single_attrs)
        degenerate += dropped
    locals_ = {key: local_mesh(cache[key]) for key in multi}
    multi = [key for key in multi if locals_[key] is not None]
    total_multi = sum(locals_[key].n_triangles * len(groups[key][0]) for key in multi)
    if multi:
        mv = np.empty((total_multi, 3, 3), np.float32)
        mn = np.empty((total_multi, 3, 3), np.float32)
        mm = np.empty(total_multi, np.int32)
        names = sorted({k for key in multi for k in locals_[key].attributes})
        ma = {name: np.zeros((total_multi, 3, attribute_channels(name)), np.float32) for name in names}
        offset = 0
        for key in multi:
            matrices, maps, _objects, _infos, _particles = groups[key]
            local = locals_[key]
            t = local.n_triangles
            k = len(matrices)
            _transform_group(local, np.stack(matrices), mv[offset:offset + k * t],
                             mn[offset:offset + k * t])
            out_m = mm[offset:offset + k * t].reshape(k, t)
            if all(m is maps[0] for m in maps):
                out_m[:] = maps[0][np.clip(local.slot, 0, maps[0].shape[0] - 1)]
            else:
                for i, slot_map in enumerate(maps):
                    out_m[i] = slot_map[np.clip(local.slot, 0, slot_map.shape[0] - 1)]
            mats_k = np.stack(matrices).astype(np.float32)
            for name, a in local.attributes.items():
                out_a = ma[name][offset:offset + k * t].reshape(k, t, 3, -1)
                out_a[:] = a[None]
                if name.startswith("tangent:"):  # directions: by each instance's matrix
                    out_a[..., :3] = np.einsum("kij,ktcj->ktci", mats_k[:, :3, :3], out_a[..., :3])
                    _normalise_rows(out_a[..., :3])
                elif name == OBJECT_MATRIX:      # each instance's own transform
                    out_a[:] = mats_k[:, None, None, :3, :4].reshape(k, 1, 1, 12)
                elif name == OBJECT_INFO:        # each instance's Object Info
                    out_a[:] = np.array(groups[key][3], np.float32)[:, None, None, :]
                elif name == PARTICLE_INFO:      # each instance's particle
                    out_a[:] = np.array(groups[key][4], np.float32)[:, None, None, :]
            offset += k * t
            degenerate += local.degenerate * k
            parts_o.append(np.repeat(np.array(groups[key][2], np.int32), t))
        parts_v.append(mv)
        parts_n.append(mn)
        parts_m.append(mm)
        parts_a.append(ma)
    if parts_v:
        tri_vertices = np.concatenate(parts_v) if len(parts_v) > 1 else parts_v[0]
        tri_normals = np.concatenate(parts_n) if len(parts_n) > 1 else parts_n[0]
        tri_material = np.concatenate(parts_m) if len(parts_m) > 1 else parts_m[0]
        tri_object = np.concatenate(parts_o).astype(np.int32)
    else:
        tri_vertices = np.zeros((0, 3, 3), np.float32)
        tri_normals = np.zeros((0, 3, 3), np.float32)
        tri_material = np.zeros(0, np.int32)
        tri_object = np.zeros(0, np.int32)
    attributes = {}
    for name in sorted({k for part in parts_a for k in part}):
        c = attribute_channels(name)
        pieces = [part.get(name) if part.get(name) is not None else np.zeros((pv.shape[0], 3, c), np.float32)
                  for part, pv in zip(parts_a, parts_v)]
        attributes[name] = np.ascontiguousarray(np.concatenate(pieces) if len(pieces) > 1 else pieces[0])
    stats["triangles"] = int(tri_vertices.shape[0])
    stats["degenerate"] = degenerate
    stats["unique_meshes"] = sum(1 for v in cache.values() if v is not None)
    names = tuple(sorted(objects, key=lambda n: objects[n][0]))
    return MeshExport(tri_vertices, tri_normals, tri_material, warnings, stats, tri_object, names,
                      np.array([objects[n][1] for n in names], np.int32), attributes)


_NO_INFO = [0.0] * 6


def _object_info(objects: dict, inst, ob) -> list:
    """The Object Info values of an instance as Cycles syncs them: colour
    (r, g, b), alpha (the object's color), its pass index (_object_id's),
    random = random_id / (2^32 - 1) (Cycles' object random_number), the
    random_id an instance's own (DepsgraphObjectInstance.random_id), an
    object's hash_uint2(hash_string(name), 0) (blender/object.cpp)."""
    colour = [float(x) for x in getattr(ob, "color", (1.0, 1.0, 1.0, 1.0))]
    pass_index = objects[ob.name][1] if ob.name in objects else int(getattr(ob, "pass_index", 0))
    random_id = (int(inst.random_id) & 0xFFFFFFFF) if getattr(inst, "is_instance", False) else \
        _hash_uint2(_hash_string(ob.name), 0)
    return colour[:4] + [float(pass_index), random_id / float(0xFFFFFFFF)]


def _hash_string(text: str) -> int:
    """Cycles' hash_string (util/hash.h): i = 37 i + c over the bytes, 32 bits."""
    i = 0
    for c in text.encode():
        i = (i * 37 + c) & 0xFFFFFFFF
    return i


def _hash_uint2(kx: int, ky: int) -> int:
    """Cycles' hash_uint2: Jenkins' lookup3 final mix of (kx, ky) (Jenkins
    2006), 32 bits."""
    m = 0xFFFFFFFF

    def rot(x, k):
        return ((x << k) | (x >> (32 - k))) & m

    a = b = c = (0xdeadbeef + (2 << 2) + 13) & m
    b = (b + ky) & m
    a = (a + kx) & m
    c ^= b; c = (c - rot(b, 14)) & m   # noqa: E702  (lookup3's final(a, b, c))
    a ^= c; a = (a - rot(c, 11)) & m   # noqa: E702
    b ^= a; b = (b - rot(a, 25)) & m   # noqa: E702
    c ^= b; c = (c - rot(b, 16)) & m   # noqa: E702
    a ^= c; a = (a - rot(c, 4)) & m    # noqa: E702
    b ^= a; b = (b - rot(a, 14)) & m   # noqa: E702
    c ^= b; c = (c - rot(b, 24)) & m   # noqa: E702
    return c


def _object_id(objects: dict, inst, ob) -> int:
    """Index of the instance's object in ``objects`` (name -> (index, pass
    index)), added on first sight. An instance is named by its object, as
    Cycles' Cryptomatte names it; its pass index is the object's, or the
    instancer's when the object's is 0."""
    name = ob.name
    if name not in objects:
        pass_index = int(getattr(ob, "pass_index", 0))
        parent = getattr(inst, "parent", None) if getattr(inst, "is_instance", False) else None
        if pass_index == 0 and parent is not None:
            pass_index = int(getattr(parent, "pass_index", 0))
        objects[name] = (len(objects), pass_index)
    return objects[name][0]
