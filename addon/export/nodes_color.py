"""The converters of Blender's Color menu and the table nodes: Mix (float,
vector, colour), MixRGB, Invert, Hue/Saturation/Value, Bright/Contrast,
Gamma, Color Ramp, RGB Curves, Float Curve, Vector Curves (LUT_SIZE-entry
tables) -> lightcuts_core/node_programs/ops_color.py.

``ColorNodes``: a mixin of nodes.ProgramBuilder (the converters' convention is there).
"""

from __future__ import annotations

import numpy as np

from lightcuts_core import node_programs


LUT_SIZE = 256  # Cycles' RAMP_TABLE_SIZE


class ColorNodes:
    """Color nodes' converters (a ProgramBuilder mixin)."""

    def _n_ShaderNodeMix(self, node, sock, name, feeds):
        dt = node.data_type
        if dt not in ("FLOAT", "VECTOR", "RGBA"):
            return self._unsupported(node, feeds, f"data type {dt}")
        if dt == "RGBA" and node.blend_type not in node_programs.ops_color.BLEND_MODES:
            return self._unsupported(node, feeds, f"blend mode {node.blend_type}")
        want = 'float' if dt == "FLOAT" else 'vector'
        inputs = [s for s in node.inputs if s.enabled]
        # enabled sockets: Factor, A, B of the data type
        fac = inputs[0]
        a, b = inputs[1], inputs[2]
        idx = {s.identifier: i for i, s in enumerate(node.inputs)}
        uniform = node.factor_mode == 'UNIFORM' if dt == "VECTOR" else True
        return self.emit("mix", [self.input(node, idx[fac.identifier], 'float' if uniform else 'vector'),
                                 self.input(node, idx[a.identifier], want), self.input(node, idx[b.identifier], want)],
                         {"data_type": dt, "blend": node.blend_type, "clamp_factor": bool(node.clamp_factor),
                          "clamp_result": bool(node.clamp_result), "uniform": uniform})

    def _n_ShaderNodeMixRGB(self, node, sock, name, feeds):
        if node.blend_type not in node_programs.ops_color.BLEND_MODES:
            return self._unsupported(node, feeds, f"blend mode {node.blend_type}")
        return self.emit("mix", [self.input(node, "Fac", 'float'), self.input(node, 1, 'vector'),
                                 self.input(node, 2, 'vector')],
                         {"data_type": "RGBA", "blend": node.blend_type, "clamp_factor": True,
                          "clamp_result": bool(node.use_clamp)})

    def _n_ShaderNodeValToRGB(self, node, sock, name, feeds):
        ramp = node.color_ramp
        if ramp.color_mode != 'RGB':
            self.problems.append(f"Color Ramp '{node.name}': colour mode {ramp.color_mode} is sampled as is")
        xs = np.linspace(0.0, 1.0, LUT_SIZE)
        table = [list(ramp.evaluate(float(x))) for x in xs]
        reg = self.emit("table", [self.input(node, "Fac", 'float')],
                        {"table": table, "mode": "ramp", "interpolate": ramp.interpolation != 'CONSTANT'})
        if name == "Alpha":
            return self.emit("channel", [reg], {"index": 3})
        return reg  # (P,4): read as a colour, its first three columns

    def _n_ShaderNodeRGBCurve(self, node, sock, name, feeds):
        mapping = node.mapping
        mapping.initialize()
        curves = mapping.curves
        # Cycles (blender/util.h curvemapping_color_to_array, curvemapping_minmax):
        # the table spans [min_x, max_x], the first and last points' x over the
        # R, G, B and C curves, in RAMP_TABLE_SIZE + 1 entries, and bakes C into
        # each channel: out_c = curve_c(curve_C(x)); past either end it
        # extrapolates the end segments when the mapping's Extend is
        # Extrapolated (Blender's default), else holds the end values
        lo = min(float(c.points[0].location[0]) for c in curves[:4])
        hi = max(float(c.points[-1].location[0]) for c in curves[:4])
        xs = lo + (hi - lo) * np.arange(LUT_SIZE + 1) / LUT_SIZE
        table = [[mapping.evaluate(curves[c], mapping.evaluate(curves[3], float(x))) for c in range(3)]
                 for x in xs]
        return self.emit("table", [self.input(node, "Fac", 'float'), self.input(node, "Color", 'vector')],
                         {"table": table, "mode": "curves", "interpolate": True, "range": [lo, hi],
                          "extrapolate": mapping.extend == 'EXTRAPOLATED'})

    def _curve_table(self, node, n_curves, fac_key, value_key, want):
        """Float Curve (one curve) or Vector Curves (X, Y, Z): as RGB Curves
        (Cycles: curvemapping_float_to_array / curvemapping_color_to_array
        without a combined curve over the end points' x range, svm_node_curve /
        svm_node_vector_curves: out = (1 - fac) in + fac curve(in), the end
        segments extrapolated when Extend is Extrapolated)."""
        mapping = node.mapping
        mapping.initialize()
        curves = mapping.curves
        lo = min(float(c.points[0].location[0]) for c in curves[:n_curves])
        hi = max(float(c.points[-1].location[0]) for c in curves[:n_curves])
        xs = lo + (hi - lo) * np.arange(LUT_SIZE + 1) / LUT_SIZE
        table = [[mapping.evaluate(curves[min(c, n_curves - 1)], float(x)) for c in range(3)] for x in xs]
        return self.emit("table", [self.input(node, fac_key, 'float'), self.input(node, value_key, want)],
                         {"table": table, "mode": "curves", "interpolate": True, "range": [lo, hi],
                          "extrapolate": mapping.extend == 'EXTRAPOLATED'})

    def _n_ShaderNodeFloatCurve(self, node, sock, name, feeds):
        return self.emit("channel", [self._curve_table(node, 1, "Factor", "Value", 'float')], {"index": 0})

    def _n_ShaderNodeVectorCurve(self, node, sock, name, feeds):
        return self._curve_table(node, 3, "Fac", "Vector", 'vector')

    def _n_ShaderNodeInvert(self, node, sock, name, feeds):
        return self.emit("invert", [self.input(node, "Fac", 'float'), self.input(node, "Color", 'vector')])

    def _n_ShaderNodeHueSaturation(self, node, sock, name, feeds):
        return self.emit("hue_sat", [self.input(node, k, 'float') for k in ("Hue", "Saturation", "Value", "Fac")]
                         + [self.input(node, "Color", 'vector')])

    def _n_ShaderNodeBrightContrast(self, node, sock, name, feeds):
        return self.emit("bright_contrast", [self.input(node, "Color", 'vector'), self.input(node, "Bright", 'float'),
                                             self.input(node, "Contrast", 'float')])

    def _n_ShaderNodeGamma(self, node, sock, name, feeds):
        return self.emit("gamma", [self.input(node, "Color", 'vector'), self.input(node, "Gamma", 'float')])
