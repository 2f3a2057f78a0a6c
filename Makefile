# Pyroclast: `make demo` installs what is missing, builds and renders the example scene;
# `make test` builds and runs every test; `make sanitize` runs them again under ASan and UBSan;
# `make` builds build/pyroclast.
BUILD ?= build
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
PYTHON ?= python3
# The Python module and its tests live in a virtual environment: Debian 12's system Python
# refuses `pip install` outside one.
VENV ?= $(BUILD)/venv
SANITIZE_BUILD ?= build-sanitize
# ctest runs this many tests at once: every test is a process of its own with files of its own.
TEST_JOBS ?= $(shell nproc)

.PHONY: all deps configure build python demo test sanitize fuzz bench clean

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

# Made again when this file changes, so that an older environment gets the packages added since.
$(VENV)/.installed: Makefile | deps
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q "scikit-build-core>=0.10" "nanobind>=2.0" numpy pytest "dask[distributed]" \
	  "starlette>=1.0" "uvicorn>=0.30" "tomlkit>=0.13" "websockets>=13" "playwright>=1.40"
	touch $@

# `pip install .` of the module into the virtual environment (incremental: its CMake build
# stays in $(BUILD)/python).
python: $(VENV)/.installed
	$(VENV)/bin/pip install -q --no-build-isolation .

test: build python
	ctest --test-dir $(BUILD) -j $(TEST_JOBS) --output-on-failure
	PYROCLAST_CLI=$(BUILD)/pyroclast $(VENV)/bin/pytest -q python/tests

# The C++ suite and the fuzz replays, built with AddressSanitizer and UndefinedBehaviorSanitizer
# in a folder of their own; any report fails its test. -O1 -g1: a quicker build whose reports
# keep their lines. The command-line test skips its ulimit -v cases there (ASan's shadow memory
# cannot start under an address-space limit).
sanitize: deps
	cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DPYROCLAST_SANITIZE=address,undefined -DPYROCLAST_BENCH=OFF
	cmake --build $(SANITIZE_BUILD)
	UBSAN_OPTIONS=print_stacktrace=1 ctest --test-dir $(SANITIZE_BUILD) -j $(TEST_JOBS) --output-on-failure

# Fuzzes every target 10^6 runs (fuzz/README.md): `make fuzz FUZZ_RUNS=N` for another count.
FUZZ_RUNS ?= 1000000
fuzz:
	fuzz/run.sh $(FUZZ_RUNS)

bench: build
	bench/render.sh

clean:
	rm -rf $(BUILD) $(SANITIZE_BUILD) build-fuzz
