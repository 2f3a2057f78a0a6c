# Pyroclast: `make demo` installs what is missing, builds and renders the example scene;
# `make test` builds and runs every test; `make` builds build/pyroclast.
BUILD ?= build
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
PYTHON ?= python3
# The Python module and its tests live in a virtual environment: Debian 12's system Python
# refuses `pip install` outside one.
VENV ?= $(BUILD)/venv

.PHONY: all deps configure build python demo test bench clean

all: build

deps:
	@scripts/install-deps.sh

$(BUILD)/build.ninja: | deps
	cmake -S . -B $(BUILD) -G Ninja $(CMAKE_FLAGS)

build: deps $(BUILD)/build.ninja
	cmake --build $(BUILD)

demo: build
	@mkdir -p out
	$(BUILD)/pyroclast render scenes/demo.toml -o out/demo.png
	@echo "demo: wrote out/demo.png"

$(VENV)/bin/pytest: | deps
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q "scikit-build-core>=0.10" "nanobind>=2.0" numpy pytest "dask[distributed]"

# `pip install .` of the module into the virtual environment (incremental: its CMake build
# stays in $(BUILD)/python).
python: $(VENV)/bin/pytest
	$(VENV)/bin/pip install -q --no-build-isolation .

test: build python
	ctest --test-dir $(BUILD) --output-on-failure
	$(VENV)/bin/pytest -q python/tests

bench: build
	bench/render.sh

clean:
	rm -rf $(BUILD)
