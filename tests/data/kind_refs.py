"""The command line every per-kind reference script shares: which kinds
(or names) of a scenes module to converge through Cycles, and where the
references go (make_cycles_refs.converge_scene: two seeds, N/2 samples
each, averaged, the noise estimate in the header).

    kind_refs.main(KindRefs(...), __doc__, argv)
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
from typing import Callable, Mapping

from make_cycles_refs import converge_scene

HERE = os.path.dirname(os.path.abspath(__file__))


@dataclasses.dataclass(frozen=True)
class KindRefs:
    """A scenes module's references.

    kinds:    every kind the script knows (its default: all of them, or
              `default_kinds`)
    build:    kind -> the bpy scene, built afresh
    settings: (scene, samples, seed) -> None, the Cycles settings
    file:     the reference's file name, "{kind}" replaced (in tests/data,
              or --out where `out_option`)
    samples:  the total samples: one figure, or per kind (a Mapping, with
              `default_samples` for a kind it does not name)
    label:    the render's label (header "lightcuts:kind", temporary file
              names), "{kind}" replaced
    """

    kinds: tuple
    build: Callable
    settings: Callable
    file: str
    samples: int | Mapping = 4096
    default_samples: int | None = None
    label: str = "{kind}"
    default_kinds: tuple | None = None
    out_option: bool = True
    positional: str = "kinds"

    def samples_of(self, kind: str) -> int:
        if isinstance(self.samples, Mapping):
            return self.samples[kind] if self.default_samples is None else self.samples.get(kind, self.default_samples)
        return self.samples


def main(refs: KindRefs, doc: str, argv=None) -> None:
    """Parse argv ([KIND ...] [--samples N] [--out DIR]) and converge each
    kind asked for; an unknown kind is an error naming the known ones."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    kinds = list(refs.kinds)
    default = list(refs.default_kinds if refs.default_kinds is not None else kinds)
    ap.add_argument(refs.positional, nargs="*", default=default, help=f"any of {', '.join(kinds)} (default: "
                    f"{'all' if default == kinds else ', '.join(default)})")
    ap.add_argument("--samples", type=int, default=None, help="total samples (split over two seeds)")
    if refs.out_option:
        ap.add_argument("--out", default=HERE)
    args = ap.parse_args(argv)
    asked = getattr(args, refs.positional)
    unknown = sorted(set(asked) - set(kinds))
    if unknown:
        ap.error(f"unknown {refs.positional} {unknown}: expected any of {kinds}")
    out = args.out if refs.out_option else HERE
    with tempfile.TemporaryDirectory() as tmp:
        for kind in asked:
            converge_scene(lambda kind=kind: refs.build(kind), refs.settings, refs.label.format(kind=kind),
                           args.samples or refs.samples_of(kind), os.path.join(out, refs.file.format(kind=kind)),
                           tmp)
