"""The converters of Blender's Converter menu: Math, Vector Math, Blackbody,
Wavelength, Separate / Combine XYZ and Color, RGB to BW, Clamp, Map Range,
Shader to RGB -> lightcuts_core/node_programs/ops_math.py (and
ops_color.py).

``ConverterNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations

from lightcuts_core import node_programs


class ConverterNodes:
    """Converter nodes' converters (a ProgramBuilder mixin)."""

    def _n_ShaderNodeBlackbody(self, node, sock, name, feeds):
        # Cycles svm_node_blackbody (lightcuts_core.blackbody, Cycles' fit)
        return self.emit("blackbody", [self.input(node, "Temperature", 'float')])

    def _n_ShaderNodeMath(self, node, sock, name, feeds):
        op = node.operation
        if op not in node_programs.ops_math.MATH_OPERATIONS:
            return self._unsupported(node, feeds, f"operation {op}")
        args = [self.input(node, i, 'float') for i in range(3)]
        return self.emit("math", args, {"operation": op, "clamp": bool(node.use_clamp)})

    def _n_ShaderNodeVectorMath(self, node, sock, name, feeds):
        op = node.operation
        if op not in node_programs.ops_math.VECTOR_MATH_OPERATIONS:
            return self._unsupported(node, feeds, f"operation {op}")
        args = [self.input(node, 0, 'vector'), self.input(node, 1, 'vector'), self.input(node, 2, 'vector'),
                self.input(node, "Scale", 'float')]
        reg = self.emit("vector_math", args, {"operation": op})
        return reg if name == "Vector" else reg + 1

    def _n_ShaderNodeSeparateXYZ(self, node, sock, name, feeds):
        reg = self.emit("separate", [self.input(node, 0, 'vector')])
        return reg + {"X": 0, "Y": 1, "Z": 2}[name]

    def _n_ShaderNodeCombineXYZ(self, node, sock, name, feeds):
        return self.emit("combine", [self.input(node, i, 'float') for i in range(3)])

    def _n_ShaderNodeSeparateColor(self, node, sock, name, feeds):
        colour = self.input(node, 0, 'vector')
        if node.mode != 'RGB':       # (HSV, HSL: Cycles' rgb_to_hsv / rgb_to_hsl)
            colour = self.emit("color_mode", [colour], {"mode": node.mode, "to_rgb": False})
        reg = self.emit("separate", [colour])
        index = {s.identifier: i for i, s in enumerate(node.outputs)}[sock.identifier]
        return reg + index

    def _n_ShaderNodeCombineColor(self, node, sock, name, feeds):
        reg = self.emit("combine", [self.input(node, i, 'float') for i in range(3)])
        if node.mode != 'RGB':       # (HSV, HSL: Cycles' hsv_to_rgb / hsl_to_rgb)
            reg = self.emit("color_mode", [reg], {"mode": node.mode, "to_rgb": True})
        return reg

    def _n_ShaderNodeRGBToBW(self, node, sock, name, feeds):
        # Cycles NODE_CONVERT_CF: the colour's luminance (linear_rgb_to_gray)
        return self.emit("to_float", [self.input(node, "Color", 'vector')], {"mode": "color"})

    def _n_ShaderNodeClamp(self, node, sock, name, feeds):
        # Cycles svm_node_clamp: Min Max, or Range (min and max swapped when min > max)
        return self.emit("clamp", [self.input(node, k, 'float') for k in ("Value", "Min", "Max")],
                         {"type": node.clamp_type})

    def _n_ShaderNodeMapRange(self, node, sock, name, feeds):
        # Cycles svm_node_map_range (float) / svm_node_vector_map_range (vector),
        # every interpolation type; the float Clamp confines the result to
        # [To Min, To Max] (MapRangeNode::expand: a Clamp of type Range)
        vector = node.data_type == 'FLOAT_VECTOR'
        keys = (("Vector", "From_Min_FLOAT3", "From_Max_FLOAT3", "To_Min_FLOAT3", "To_Max_FLOAT3", "Steps_FLOAT3")
                if vector else ("Value", "From Min", "From Max", "To Min", "To Max", "Steps"))
        want = 'vector' if vector else 'float'
        index = {s.identifier: i for i, s in enumerate(node.inputs)}
        return self.emit("map_range", [self.input(node, index[k], want) for k in keys],
                         {"data_type": node.data_type, "interpolation": node.interpolation_type,
                          "clamp": bool(node.clamp)})

    def _n_ShaderNodeWavelength(self, node, sock, name, feeds):
        # Cycles svm_node_wavelength (lightcuts_core/wavelength.py)
        return self.emit("wavelength", [self.input(node, "Wavelength", 'float')])

    def _n_ShaderNodeShaderToRGB(self, node, sock, name, feeds):
        # EEVEE-only: Cycles 5.0.1 creates no node for it, so its links are
        # dropped and each input it feeds takes its own value (measured:
        # docs/MATERIALS.md, "Shader to RGB"); the same here, named
        self.problems.append(f"node '{node.name}' (ShaderNodeShaderToRGB) is EEVEE-only: Cycles ignores it and "
                             + (f"{feeds} takes" if feeds else "the input it feeds takes")
                             + " its own value, as here")
        return None
