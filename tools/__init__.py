"""Development tools (not shipped): benchmarks, the extension build, the image check."""
