"""The converters of Blender's Vector menu: Mapping, Vector Rotate, Vector
Transform, Normal, Normal Map, Bump ->
lightcuts_core/node_programs/ops_vector.py.

``VectorNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations

import numpy as np

from lightcuts_core import node_programs


class VectorNodes:
    """Vector nodes' converters (a ProgramBuilder mixin)."""

    def _n_ShaderNodeMapping(self, node, sock, name, feeds):
        kind = node.vector_type
        args = [self.input(node, "Vector", 'vector')]
        for key in ("Location", "Rotation", "Scale"):
            s = node.inputs.get(key)
            args.append(self.input(node, key, 'vector') if s is not None and s.enabled else None)
        return self.emit("mapping", args, {"type": kind})

    def _n_ShaderNodeVectorRotate(self, node, sock, name, feeds):
        # Cycles svm_node_vector_rotate: about Center, by an axis and angle or Euler XYZ
        args = [self.input(node, k, 'vector') for k in ("Vector", "Center", "Axis")]
        args += [self.input(node, "Angle", 'float'), self.input(node, "Rotation", 'vector')]
        return self.emit("vector_rotate", args, {"type": node.rotation_type, "invert": bool(node.invert)})

    def _n_ShaderNodeVectorTransform(self, node, sock, name, feeds):
        # Cycles svm_node_vector_transform: Point, Vector, Normal between world,
        # object (the instance's transform, the attribute OBJECT_MATRIX) and
        # camera space (Cycles' camera axes: node_programs.Context.camera_to_world)
        src, dst = node.convert_from, node.convert_to
        if 'OBJECT' in (src, dst) and src != dst:
            self.attributes.add(node_programs.attributes.OBJECT_MATRIX)
        return self.emit("vector_transform", [self.input(node, "Vector", 'vector')],
                         {"type": node.vector_type, "convert_from": src, "convert_to": dst},
                         varying=src != dst)

    def _n_ShaderNodeNormal(self, node, sock, name, feeds):
        # Cycles svm_node_normal: Normal = the node's unit direction (its Normal
        # output's value), Dot = direction . normalize(Normal input)
        direction = [float(x) for x in node.outputs["Normal"].default_value]
        if name == "Normal":
            length = float(np.linalg.norm(direction))
            return self.emit("const", [[x / length for x in direction] if length > 0 else [0.0, 0.0, 0.0]])
        return self.emit("normal_dot", [self.input(node, "Normal", 'vector')], {"direction": direction})

    def _n_ShaderNodeNormalMap(self, node, sock, name, feeds):
        if node.space != 'TANGENT':
            # object / world space (Cycles svm_node_normal_map; the Blender spaces negate y and z)
            if node.space.endswith("OBJECT"):
                self.attributes.add(node_programs.attributes.OBJECT_MATRIX)
            return self.emit("normal_map_space", [self.input(node, "Strength", 'float'),
                                                  self.input(node, "Color", 'vector')],
                             {"space": node.space}, varying=True)
        tangent = "tangent:" + node.uv_map
        self.attributes.add(tangent)
        return self.emit("normal_map", [self.input(node, "Strength", 'float'), self.input(node, "Color", 'vector')],
                         {"tangent": tangent}, varying=True)

    def _n_ShaderNodeBump(self, node, sock, name, feeds):
        height_sock = node.inputs.get("Height")
        h = self.input(node, "Height", 'float')
        height_ops = sorted(self.deps.get(h, set())) if isinstance(h, int) else []
        fw = node.inputs.get("Filter Width")
        filter_width = float(fw.default_value) if fw is not None and not fw.is_linked else 1.0
        if height_sock is not None and not isinstance(h, int):
            # constant height: no bump, the normal passes through
            return self.input(node, "Normal", 'vector') if self.linked(node.inputs["Normal"]) else \
                self.emit("geometry", [], {"which": "normal"}, varying=True)
        return self.emit("bump", [self.input(node, "Strength", 'float'), self.input(node, "Distance", 'float'),
                                  self._normal_in(node), h],
                         {"invert": bool(node.invert), "height_ops": height_ops,
                          "filter_width": filter_width}, varying=True)
