# The two documented entry points are `make run` and `make test`; the rest are for developers.
BUILD_DIR ?= build
JOBS      ?= $(shell nproc)
CMAKE     := cmake -G Ninja -Wno-dev
CTEST     := ctest --output-on-failure -j $(JOBS)
MODEL     ?= models/default.gshm
ADDRESS   ?= localhost:50051

.PHONY: setup build run test test-asan test-tsan fuzz image soak bench clean

setup:
	@bash scripts/setup.sh

$(BUILD_DIR)/release/build.ninja: | setup
	@$(CMAKE) -S . -B $(BUILD_DIR)/release -DCMAKE_BUILD_TYPE=Release >/dev/null

build: setup $(BUILD_DIR)/release/build.ninja
	@cmake --build $(BUILD_DIR)/release -j $(JOBS)

# Serves until Ctrl-C / SIGTERM (graceful: in-flight requests finish). More flags: gsh-server --help.
run: build
	@if [ ! -f $(MODEL) ]; then echo "make run: no model bundle at $(MODEL) (train one: bash models/train_default.sh)"; exit 2; fi
	$(BUILD_DIR)/release/server/gsh-server --model $(MODEL) --address $(ADDRESS)

test: build
	@cd $(BUILD_DIR)/release && $(CTEST)

# Whole suite under AddressSanitizer + UndefinedBehaviorSanitizer.
test-asan: setup
	@$(CMAKE) -S . -B $(BUILD_DIR)/asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGSH_SANITIZE=address >/dev/null
	@cmake --build $(BUILD_DIR)/asan -j $(JOBS)
	@cd $(BUILD_DIR)/asan && $(CTEST)

# Concurrency tests (tests/*/*concurrency_test.cpp, label "<folder>_concurrency") under
# ThreadSanitizer; only their executables are built.
# The options reach gtest_discover_tests' listing run too, not only the tests (CMake's ENVIRONMENT).
TSAN_OPTIONS := second_deadlock_stack=1:halt_on_error=1:suppressions=$(CURDIR)/tests/tsan.supp
TSAN_TESTS := $(basename $(notdir $(wildcard tests/*/*concurrency_test.cpp)))
test-tsan: setup
	@$(CMAKE) -S . -B $(BUILD_DIR)/tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGSH_SANITIZE=thread >/dev/null
	@cmake --build $(BUILD_DIR)/tsan -j $(JOBS) --target $(TSAN_TESTS)
	@cd $(BUILD_DIR)/tsan && TSAN_OPTIONS=$(TSAN_OPTIONS) $(CTEST) -L concurrency

# Every libFuzzer target (clang-19, address+undefined) for FUZZ_SECONDS each, on its seed corpus.
FUZZ_SECONDS ?= 60
fuzz:
	@bash scripts/setup.sh fuzz
	@FUZZ_SECONDS=$(FUZZ_SECONDS) BUILD_DIR=$(BUILD_DIR)/fuzz bash tests/fuzz/run.sh

# Builds docker/Dockerfile with podman and smoke-tests the image (no Docker engine needed).
image:
	@bash scripts/setup.sh image
	@bash docker/test-image.sh

# Load and soak on loopback (5 min at concurrency 32, then 30 s of overload): tests/reliability/soak.sh.
soak: build
	@bash tests/reliability/soak.sh $(BUILD_DIR)/release

bench: build
	@$(BUILD_DIR)/release/tests/bench/gsh_bench

clean:
	rm -rf $(BUILD_DIR)
