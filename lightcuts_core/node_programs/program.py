"""A node program and its interpreter: ``Op``, ``Program`` (saved as JSON in
the scene's ``.npz``), ``evaluate`` / ``evaluate_constant``.

Follows Cycles' shader virtual machine (intern/cycles/kernel/svm/svm.h,
svm_eval_nodes: the nodes in order, each reading and writing a stack of
values) and the Bump node's shifted evaluations (kernel/svm/bump.h,
svm_node_enter_bump_eval / leave: the height sub-graph run again at the
point moved along dPdx and dPdy).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from .closures import Bundle, Terms, resolve
from .context import Context
from .op_table import OPS


@dataclasses.dataclass
class Op:
    """One operation: ``kind`` (a key of OPS), ``out`` its first output
    register (outputs are consecutive), ``args`` register numbers (int) or
    constants (list of floats; None = not connected), ``params`` its
    settings (JSON-able)."""

    kind: str
    out: int
    args: list
    params: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Program:
    """ops in dependency order; n_registers; surface: the register of the
    closure bundle; attributes: the per-corner attributes it reads;
    textures: indices (into Scene.textures) it looks up."""

    ops: list
    n_registers: int
    surface: int
    attributes: list = dataclasses.field(default_factory=list)
    textures: list = dataclasses.field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps({"ops": [[o.kind, o.out, o.args, o.params] for o in self.ops],
                           "n_registers": self.n_registers, "surface": self.surface,
                           "attributes": self.attributes, "textures": self.textures})

    @staticmethod
    def from_json(text: str) -> "Program":
        d = json.loads(text)
        ops = [Op(k, int(o), list(a), dict(p)) for k, o, a, p in d["ops"]]
        prog = Program(ops, int(d["n_registers"]), int(d["surface"]), list(d["attributes"]),
                       list(d["textures"]))
        prog.check()
        return prog

    def check(self) -> "Program":
        """Raises ValueError when an op is unknown or reads a register not yet written."""
        written = set()
        for op in self.ops:
            if op.kind not in OPS:
                raise ValueError(f"shader program: unknown operation '{op.kind}'")
            for a in op.args:
                if isinstance(a, int) and a not in written:
                    raise ValueError(f"shader program: '{op.kind}' reads register {a} before it is written")
            written.update(range(op.out, op.out + OPS[op.kind].n_out))
        if self.surface not in written:
            raise ValueError("shader program: the surface register is never written")
        return self


def _run(program: Program, ctx: Context, regs: list, ops) -> None:
    for op in ops:
        if op.kind == "bump":
            _run_bump(program, ctx, regs, op)
            continue
        args = [regs[a] if isinstance(a, int) else a for a in op.args]
        outs = OPS[op.kind].fn(ctx, args, op.params)
        for k, value in enumerate(outs):
            regs[op.out + k] = value


def _run_bump(program: Program, ctx: Context, regs: list, op: Op) -> None:
    """Bump: the height sub-graph (ops params 'height_ops', a list of op
    indices into program.ops, already run once at the point) is run again
    at the point shifted by dPdx and by dPdy, two tangent offsets of the
    ray's footprint width (Cycles: the ray differentials)."""
    height_reg = op.args[3]
    sub = [program.ops[i] for i in op.params.get("height_ops", [])]
    normal = ctx.normal
    # tangent frame of the surface at the hit
    helper = np.where(np.abs(normal[:, :1]) < 0.9, np.array([[1.0, 0, 0]], np.float32),
                      np.array([[0, 1.0, 0]], np.float32))
    tx = np.cross(normal, helper)
    tx /= np.maximum(np.linalg.norm(tx, axis=1, keepdims=True), 1e-30)
    ty = np.cross(normal, tx)
    width = ctx.footprint if ctx.footprint is not None else np.full(ctx.n, 1e-3, np.float32)
    width = np.maximum(np.asarray(width, np.float32) * op.params.get("filter_width", 1.0), 1e-6)[:, None]
    heights = []
    for d in (tx * width, ty * width):
        shifted = ctx.shifted(d.astype(np.float32))
        sregs = list(regs)
        _run(program, shifted, sregs, sub)
        heights.append(sregs[height_reg] if isinstance(height_reg, int) else height_reg)
    h = regs[height_reg] if isinstance(height_reg, int) else height_reg
    ctx.bump_dp = ((tx * width).astype(np.float32), (ty * width).astype(np.float32))
    args = [regs[a] if isinstance(a, int) else a for a in op.args[:3]] + [h] + heights
    regs[op.out] = OPS["bump"].fn(ctx, args, op.params)[0]


def evaluate(program: Program, ctx: Context) -> Terms:
    """The surface terms of ``program`` at the P points of ``ctx``."""
    regs: list = [None] * program.n_registers
    _run(program, ctx, regs, program.ops)
    bundle = regs[program.surface]
    if not isinstance(bundle, Bundle):
        bundle = Bundle.zeros(ctx.n)
    return resolve(bundle, ctx.normal)


def evaluate_constant(program: Program) -> Terms:
    """The terms of a program that reads no per-point input, at one point
    (normal +Z): how the add-on gets a constant material's values."""
    one = np.ones((1, 3), np.float32) * np.array([0, 0, 1], np.float32)
    ctx = Context(1, np.zeros((1, 3), np.float32), one, one, one, None, lambda name: None)
    return evaluate(program, ctx)
