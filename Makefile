# The README's two commands: `make demo` and `make test`. Each sets up everything it needs.
PYTHON ?= python3
# bpy publishes wheels for one Python at a time (3.11 for Blender 4.x-5.0).
BLENDER_PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench bench-batch bench-blender quality clean viewer-assets chromium blender-addon

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# Blender's bpy pins its own numpy, so it lives in a venv of its own that the tests call.
BLENDER_VENV := .venv-blender
$(BLENDER_VENV)/.installed:
	$(BLENDER_PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install --quiet 'bpy>=4.2'
	touch $(BLENDER_VENV)/.installed

tools/node_modules/gltf-validator: tools/package.json
	cd tools && npm install --no-audit --no-fund --silent

demo: $(STAMP)
	$(BIN)/forcerig demo -o out/demo

# The viewer's browser tests drive Debian's chromium (headless, by Playwright, never a browser
# build of Playwright's own); they skip where it cannot be installed.
chromium:
	@if [ ! -x /usr/bin/chromium ] && command -v apt-get >/dev/null 2>&1; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium \
		|| echo "chromium could not be installed: the browser tests will skip"; fi

# Two workers (pytest-xdist), one per core of a 2-core CI machine, each taking whole test files
# (module fixtures built once); tests/conftest.py compiles numba's kernels before they start.
test: $(STAMP) $(BLENDER_VENV)/.installed tools/node_modules/gltf-validator chromium
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# The Blender extension, dist/forcerig_blender-VERSION.zip: the add-on (blender/forcerig_blender/)
# with forcerig's wheel and its dependencies' for this platform, less what Blender ships (read
# from the bpy venv when there is one). Install it by dragging it into Blender.
blender-addon: $(STAMP)
	$(BIN)/python tools/build_blender_addon.py --out dist --wheel-cache build/blender-wheels \
		$(if $(wildcard $(BLENDER_VENV)/bin/python),--blender-python $(BLENDER_VENV)/bin/python)

# The add-on's first click in fresh Blender processes (a fresh install, then the next session).
bench-blender: $(STAMP) $(BLENDER_VENV)/.installed
	$(BIN)/python benchmarks/bench_blender.py

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_speed.py

bench-batch: $(STAMP)
	$(BIN)/python benchmarks/bench_batch.py --repeat 2

# three.js for the viewer page, bundled from the npm package `three` (version pinned in
# tools/viewer/package.json) into src/forcerig/viewer/vendor/three.bundle.min.js, which is committed:
# installing forcerig needs no node.
viewer-assets:
	cd tools/viewer && npm install --no-audit --no-fund --silent && npm run build

clean:
	rm -rf $(VENV) $(BLENDER_VENV) tools/node_modules tools/viewer/node_modules out dist
