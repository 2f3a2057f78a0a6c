# Pyroclast: `make demo` installs what is missing, builds and renders the example scene;
# `make test` builds and runs every test; `make` builds build/pyroclast.
BUILD ?= build
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release

.PHONY: all deps configure build demo test bench clean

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

test: build
	ctest --test-dir $(BUILD) --output-on-failure

bench: build
	bench/render.sh

clean:
	rm -rf $(BUILD)
