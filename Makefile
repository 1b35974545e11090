# Two set-up commands: `make render` and `make test`. Both bootstrap .venv.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.deps-stamp
OUT := out

.PHONY: venv test render render-core bench extension check-images clean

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
	$(PY) -m lightcuts_core.demo $(OUT)

bench: $(STAMP)
	$(PY) -m lightcuts_core.bench

# Installable extension zips, one per platform, into dist/.
extension: $(STAMP)
	$(PY) tools/build_extension.py

# Hashes of small deterministic renders (unchanged by a restructuring).
check-images: $(STAMP)
	$(PY) tools/check_images.py

clean:
	rm -rf $(OUT) build dist
