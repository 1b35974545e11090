# Two set-up commands: `make render` and `make test`. Both bootstrap .venv.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.deps-stamp
OUT := out

.PHONY: venv test render render-core bench bench-extensions bench-bounds bench-indirect bench-workers \
	bench-shafts bench-visgrid bench-lighttree bench-cycles bench-gi bench-export bench-viewport bench-preview bench-dof bench-lightsets bench-textures bench-specular bench-interior bench-cluster bench-city extension cluster check-images test-matrix clean

venv: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found (CPython 3.11 is required)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

# The conference room through Blender (bpy module) with the Lightcuts engine:
# out/conference_0001.exr (multilayer, all passes) and out/conference_0001.png.
render: $(STAMP)
	$(VENV)/bin/lightcuts-render blend_scenes/conference.blend -o $(OUT)

# The same room through the core alone (no Blender): out/conference.exr/.png.
render-core: $(STAMP)
	$(PY) -m tools.bench.demo $(OUT)

# Benchmarks (tools/bench/, scripts that print figures; each module's
# docstring says what it measures and its options, e.g.
# `$(PY) -m tools.bench.core --sizes 4000`). Run one at a time.
bench: $(STAMP)                  # Lightcuts against the exact reference, N = 1,000 .. 64,000
	$(PY) -m tools.bench.core

bench-extensions: $(STAMP)       # block cuts, visibility grid, lower bounds: time and error
	$(PY) -m tools.bench.extensions

bench-bounds: $(STAMP)           # the bound evaluation's share of the cut selection
	$(PY) -m tools.bench.bounds

bench-indirect: $(STAMP)         # indirect light (VPLs) against the exact reference
	$(PY) -m tools.bench.indirect

bench-workers: $(STAMP)          # worker processes against threads and one thread
	$(PY) -m tools.bench.workers

bench-shafts: $(STAMP)           # shaft culling: BVH build and ns per shaft
	$(PY) -m tools.bench.shafts

bench-visgrid: $(STAMP)          # the visibility grid's preprocess and false-invisible rate
	$(PY) -m tools.bench.visgrid

bench-lighttree: $(STAMP)        # light-tree build time and quality against the greedy build
	$(PY) -m tools.bench.lighttree

bench-cycles: $(STAMP)           # Lightcuts against Cycles on a many-light room (bpy)
	$(PY) -m tools.bench.cycles

bench-gi: $(STAMP)               # indirect light against Cycles on the conference room (bpy)
	$(PY) -m tools.bench.gi

bench-export: $(STAMP)           # the add-on's scene export time (bpy)
	$(PY) -m tools.bench.export

bench-viewport: $(STAMP)         # the viewport's first and full image after a light move (bpy)
	$(PY) tools/bench/bench_viewport.py

bench-preview: $(STAMP)          # material and light previews through the engine (bpy)
	$(PY) tools/bench/bench_preview.py

bench-dof: $(STAMP)              # depth of field's cost per sample
	$(PY) tools/bench/bench_dof.py

bench-lightsets: $(STAMP)        # light sets' cost (split trees, linking, groups, shadow rules)
	$(PY) tools/bench/bench_lightsets.py

bench-textures: $(STAMP)         # per-hit materials' (textures, normal maps) cost
	$(PY) tools/bench/bench_textures.py

bench-cluster: $(STAMP)          # tiles on local:1 and local:2, bytes sent, model of 8-128 workers
	$(PY) tools/bench/bench_cluster.py --repeat 1 --width 256 --height 128

# The optional cluster engine (dask.distributed) into .venv (make venv
# installs it too: it is in requirements.txt for the tests); elsewhere:
# pip install "lightcuts-blender[cluster]".
cluster: $(STAMP)
	$(PY) -m pip install --quiet "dask==2026.8.0" "distributed==2026.8.0"

bench-specular: $(STAMP)         # specular paths' cost per secondary point (core)
	$(PY) tools/bench/bench_specular.py scaling

bench-interior: $(STAMP)         # the textured interior against Cycles, 320x240 and 640x480 (bpy; long)
	$(PY) tools/bench/bench_interior.py

bench-city: $(STAMP)             # the night city (2.46M triangles, 146k lights): memory of parent and workers (bpy; long)
	$(PY) -m tools.bench.city --workdir /tmp/lc-city --scale 0.25 --max-cut 100 --full-frame-max-cut 16
	$(PY) -m tools.bench.city --buffers --buffers-spp 1,4

# The add-on's smoke test on bpy 4.2, 4.5, 5.0 and the newest 5.x, each in its
# own .venv-bpy-X/ (large installs; not part of `make test`, CI does not run it).
# One line per version; tools/test_matrix.py's docstring says what each check is.
test-matrix:
	python3 tools/test_matrix.py $(MATRIX_ARGS)

# Installable extension zips, one per platform, into dist/.
extension: $(STAMP)
	$(PY) tools/build_extension.py

# Hashes of small deterministic renders (unchanged by a restructuring).
check-images: $(STAMP)
	$(PY) tools/check_images.py

clean:
	rm -rf $(OUT) build dist
