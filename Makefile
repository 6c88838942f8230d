# Razor: the two commands a new user needs are `make reproduce-figures` and `make test`; each
# installs what it needs first (Debian packages, a Python venv). See README.md.

BUILD_DIR ?= build
JOBS ?= $(shell nproc)
PRESET := $(if $(FULL),full,quick)
PYTHON := .venv/bin/python
DEBIAN_PACKAGES := cmake ninja-build pkg-config g++ python3-venv \
	libembree-dev libosd-dev libopenimageio-dev openimageio-tools libbenchmark-dev \
	libgtest-dev libtbb-dev nlohmann-json3-dev libcli11-dev libfmt-dev libtinyobjloader-dev
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: all deps debian-deps venv build test test-cpp test-python bench reproduce-figures clean

all: build

# Installs only what is missing: quick when everything is present.
deps: debian-deps venv

debian-deps:
	@missing=$$(for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "Installing Debian packages:" $$missing; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

venv: .venv/.installed
.venv/.installed: requirements.txt
	python3 -m venv .venv
	.venv/bin/pip install -q --upgrade pip
	.venv/bin/pip install -q -r requirements.txt
	touch $@

$(BUILD_DIR)/build.ninja: CMakeLists.txt
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=Release

build: debian-deps $(BUILD_DIR)/build.ninja
	cmake --build $(BUILD_DIR) -j $(JOBS)

test: deps build test-cpp test-python

test-cpp:
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

test-python: venv
	$(PYTHON) -m pytest -q tests/python

bench: build
	$(BUILD_DIR)/razor_bench --benchmark_min_time=0.2

# Every experiment's quick preset (FULL=1: paper scale; EXPERIMENT=name: one experiment).
reproduce-figures: deps build
	$(PYTHON) scripts/reproduce.py --preset $(PRESET) --bin-dir $(BUILD_DIR) $(if $(EXPERIMENT),--experiment $(EXPERIMENT))

clean:
	rm -rf $(BUILD_DIR)
