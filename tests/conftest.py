"""Import paths of the whole suite, set once here: the repository root (the
benchmarks' and tools' modules as ``tools.bench.*``), and the helper modules
of tests/addon (matched_scenes, blender_scenes, test_passes) and tests/data
(check_units, env_scenes), which the tests import by name."""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for path in (os.path.join(ROOT, "tests", "data"), os.path.join(ROOT, "tests", "addon"), ROOT):
    if path not in sys.path:
        sys.path.insert(0, path)
