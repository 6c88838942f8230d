# Razor: the two commands a new user needs are `make reproduce-figures` and `make test`; each
# installs what it needs first (Debian packages, a Python venv). See README.md.

BUILD_DIR ?= build
JOBS ?= $(shell nproc)
PRESET := $(if $(FULL),full,quick)
PYTHON := .venv/bin/python
DEBIAN_PACKAGES := cmake ninja-build pkg-config g++ python3-venv \
	libembree-dev libosd-dev libopenimageio-dev openimageio-tools libbenchmark-dev \
	libgtest-dev libtbb-dev nlohmann-json3-dev libcli11-dev libfmt-dev libtinyobjloader-dev valgrind
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# Robustness (issue 7): libFuzzer needs clang (Debian 12: clang 14, whose runtime package
# libclang-rt-14-dev carries libFuzzer); the sanitizer and fuzz builds have their own dirs.
FUZZ_PACKAGES := clang libclang-rt-14-dev
FUZZ_DIR ?= build-fuzz
FUZZ_SECONDS ?= 60
ASAN_DIR ?= build-asan
CORPUS ?= ../shared/corpus
ROBUSTNESS_RAYS ?= 4000
ROBUSTNESS_SWEEP_RAYS ?= 1000000
ROBUSTNESS_FUZZ_SECONDS ?= 20

.PHONY: all deps debian-deps fuzz-deps venv build build-tests test test-cpp test-python bench reproduce-figures clean \
	fuzz test-sanitize robustness

all: build

# Installs only what is missing: quick when everything is present.
deps: debian-deps venv

debian-deps:
	@$(MAKE) --no-print-directory install-packages PACKAGES="$(DEBIAN_PACKAGES)"

fuzz-deps:
	@$(MAKE) --no-print-directory install-packages PACKAGES="$(FUZZ_PACKAGES)"

.PHONY: install-packages
install-packages:
	@missing=$$(for p in $(PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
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

# What the tests run: the renderer, the test binary and the two Embree tracers the
# cross-validation compares with. The other variants' binaries are built by `make build` and
# `make reproduce-figures`, whose experiments run them (CI builds them too).
TEST_TARGETS := razor razor_tests razor-embree razor-embree_subdiv
build-tests: debian-deps $(BUILD_DIR)/build.ninja
	cmake --build $(BUILD_DIR) -j $(JOBS) --target $(TEST_TARGETS)

test: deps build-tests test-cpp test-python

test-cpp:
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

test-python: venv
	$(PYTHON) -m pytest -q tests/python

bench: build
	$(BUILD_DIR)/razor_bench --benchmark_min_time=0.2

# Every experiment's quick preset (FULL=1: paper scale; EXPERIMENT=name: one experiment).
reproduce-figures: deps build
	$(PYTHON) scripts/reproduce.py --preset $(PRESET) --bin-dir $(BUILD_DIR) $(if $(EXPERIMENT),--experiment $(EXPERIMENT)) \
	  $(if $(FULL),--results results/full --out paper_figures/full) $(if $(RESUME),--resume)

# Robustness (issue 7) ----------------------------------------------------------------------

# libFuzzer on the scene-file and OBJ parsers, FUZZ_SECONDS per target, from fuzz/corpus; fails
# on any crash, sanitizer report, hang or runaway allocation (reproducers in fuzz/crashes/).
fuzz: debian-deps fuzz-deps
	cmake -S . -B $(FUZZ_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ -DRAZOR_FUZZ=ON
	cmake --build $(FUZZ_DIR) -j $(JOBS) --target fuzz_targets
	python3 scripts/robustness_report.py fuzz --build-dir $(FUZZ_DIR) --seconds $(FUZZ_SECONDS) --out results/fuzz.json

# The test suite built with AddressSanitizer + UndefinedBehaviorSanitizer (halting on the first
# report), then ctest; JUnit results in $(ASAN_DIR)/sanitize.xml.
test-sanitize: debian-deps
	cmake -S . -B $(ASAN_DIR) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRAZOR_SANITIZE=ON
	cmake --build $(ASAN_DIR) -j $(JOBS) --target razor_tests razor
	cd $(ASAN_DIR) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  ctest --output-on-failure -j $(JOBS) --output-junit sanitize.xml

# `razor verify all` (every hard case; the corpus when $(CORPUS) exists), the watertightness
# sweep of every closed shape through the renderer's engine and through Embree's subdivision
# surfaces (the same verifier in the embree_subdiv binary), and a short fuzz run, into
# results/robustness.json and paper_figures/ROBUSTNESS.md; fails when a case failed, a shape
# leaked or a fuzzer crashed, after writing both.
# results/watertight_sweep_1e6.json (kept in the report when present): 1e6 rays per shape, one
# shape per run (`razor verify sweep --rays 1000000 --shape S --json S.json`, 15-90 min a shape on
# one core), merged with each run's commit: scripts/robustness_report.py merge --out
# results/watertight_sweep_1e6.json S.json@COMMIT ...
robustness: build
	@status=0; \
	corpus=$$([ -d "$(CORPUS)" ] && echo "--corpus $(CORPUS)"); \
	$(BUILD_DIR)/razor verify all $$corpus --rays $(ROBUSTNESS_RAYS) --json results/verify.json || status=1; \
	$(BUILD_DIR)/razor verify sweep $$corpus --rays $(ROBUSTNESS_SWEEP_RAYS) --json results/watertight_sweep.json || status=1; \
	$(BUILD_DIR)/razor-embree_subdiv verify sweep $$corpus --rays $(ROBUSTNESS_SWEEP_RAYS) \
	  --json results/watertight_sweep_embree_subdiv.json; \
	$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=$(ROBUSTNESS_FUZZ_SECONDS) || status=1; \
	python3 scripts/robustness_report.py report --verify results/verify.json \
	  --sweep results/watertight_sweep.json --sweep results/watertight_sweep_embree_subdiv.json \
	  $$([ -f results/watertight_sweep_1e6.json ] && echo --sweep results/watertight_sweep_1e6.json) --fuzz results/fuzz.json \
	  --sanitize $(ASAN_DIR)/sanitize.xml --json results/robustness.json --md paper_figures/ROBUSTNESS.md; \
	exit $$status

clean:
	rm -rf $(BUILD_DIR)
