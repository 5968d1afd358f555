# The README's two commands: `make demo` and `make test`. Each sets up everything it needs.
PYTHON ?= python3
# bpy publishes wheels for one Python at a time (3.11 for Blender 4.x-5.0).
BLENDER_PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench bench-batch quality clean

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

test: $(STAMP) $(BLENDER_VENV)/.installed tools/node_modules/gltf-validator
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_speed.py

bench-batch: $(STAMP)
	$(BIN)/python benchmarks/bench_batch.py --repeat 2

clean:
	rm -rf $(VENV) $(BLENDER_VENV) tools/node_modules out
