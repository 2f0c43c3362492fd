# Smart Taxi: the two commands of the README's Quick start are `make run` and `make test`.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build run test bench clean

all: build

deps:
	@./scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

run: build
	@./scripts/run-main-job.sh $(BUILD)/bin/smart-taxi

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

bench: build
	@$(BUILD)/bin/smart-taxi-bench --benchmark_counters_tabular=true
	@$(BUILD)/bin/smart-taxi bench learning
	@$(BUILD)/bin/smart-taxi bench weather

clean:
	@rm -rf $(BUILD)
