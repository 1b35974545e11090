"""The operation table: ``OPS`` (kind -> ``OpDef``: the function and its
number of outputs), filled by the ``_op`` decorator of the ops_*.py modules.

An op is called ``fn(ctx, args, params) -> tuple`` of its outputs (in
consecutive registers). The kinds are the names saved in a program's JSON:
they never change (a cached scene must load). Cycles' counterpart is its
node type table (intern/cycles/kernel/svm/node_types_template.h) and the
switch of svm_eval_nodes (kernel/svm/svm.h).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class OpDef:
    """fn(ctx, args, params) -> tuple of n_out values."""

    fn: object
    n_out: int = 1


OPS: dict[str, OpDef] = {}


def _op(name, n_out=1):
    def deco(fn):
        OPS[name] = OpDef(fn, n_out)
        return fn
    return deco
