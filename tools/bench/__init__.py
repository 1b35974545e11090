"""Benchmarks, the demo and what they share: scripts that print figures,
run from the repository root as ``python -m tools.bench.NAME`` (the Makefile's
``make bench``, ``make bench-cycles``, ...). Not part of the core's wheel or
the add-on's zip."""
