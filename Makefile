# The two documented entry points are `make run` and `make test`; the rest are for developers.
BUILD_DIR ?= build
JOBS      ?= $(shell nproc)
CMAKE     := cmake -G Ninja -Wno-dev
CTEST     := ctest --output-on-failure -j $(JOBS)
MODEL     ?= models/default.gshm
ADDRESS   ?= localhost:50051

.PHONY: setup build run test test-asan test-tsan bench clean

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

# Concurrency tests (label "concurrency") under ThreadSanitizer.
test-tsan: setup
	@$(CMAKE) -S . -B $(BUILD_DIR)/tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGSH_SANITIZE=thread >/dev/null
	@cmake --build $(BUILD_DIR)/tsan -j $(JOBS)
	@cd $(BUILD_DIR)/tsan && $(CTEST) -L concurrency

bench: build
	@$(BUILD_DIR)/release/bench/gsh_bench

clean:
	rm -rf $(BUILD_DIR)
