"""An unlinked colour or vector default read as a float (a node group's
Color / Vector input socket feeding a Float socket inside it): converted as
Cycles' ConvertNode folds a constant (nodes.cpp ConvertNode::constant_fold):
colour -> its luminance (linear_rgb_to_gray), vector -> the mean of its
components (average). One home: addon/export/nodes.py _default_value."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")


def test_group_defaults_convert_to_float_as_cycles(addon):
    tree = bpy.data.node_groups.new("DefaultsToFloat", 'ShaderNodeTree')
    tree.interface.new_socket("C", in_out='INPUT', socket_type='NodeSocketColor')
    tree.interface.new_socket("V", in_out='INPUT', socket_type='NodeSocketVector')
    tree.interface.new_socket("Out", in_out='OUTPUT', socket_type='NodeSocketColor')
    gin, gout = tree.nodes.new('NodeGroupInput'), tree.nodes.new('NodeGroupOutput')
    combine = tree.nodes.new('ShaderNodeCombineColor')     # (its R, G, B inputs are Float sockets)
    combine.inputs[2].default_value = 0.5
    tree.links.new(gin.outputs["C"], combine.inputs[0])
    tree.links.new(gin.outputs["V"], combine.inputs[1])
    tree.links.new(combine.outputs[0], gout.inputs["Out"])

    mat = bpy.data.materials.new("UsesDefaultsToFloat")
    nt = mat.node_tree
    for node in list(nt.nodes):
        if node.bl_idname != 'ShaderNodeOutputMaterial':
            nt.nodes.remove(node)
    out = next(n for n in nt.nodes if n.bl_idname == 'ShaderNodeOutputMaterial')
    bsdf = nt.nodes.new('ShaderNodeBsdfDiffuse')
    nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
    group = nt.nodes.new('ShaderNodeGroup')
    group.node_tree = tree
    group.inputs["C"].default_value = (0.2, 0.4, 0.9, 1.0)   # (unlinked: the group node's own values)
    group.inputs["V"].default_value = (0.3, 0.6, 1.2)
    nt.links.new(group.outputs["Out"], bsdf.inputs["Color"])

    from lightcuts_addon.export.materials import convert_material
    info, warnings = convert_material(mat)
    assert warnings == []
    y = 0.2126 * 0.2 + 0.7152 * 0.4 + 0.0722 * 0.9     # Cycles: dot(c, rgb_to_y), not the mean 0.5
    mean = (0.3 + 0.6 + 1.2) / 3                          # Cycles: average(v)
    np.testing.assert_allclose(info.diffuse, [y, mean, 0.5], atol=1e-5)
