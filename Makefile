# Smart Taxi: the two commands of the README's Quick start are `make run` and `make test`.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
FUZZ_SECONDS ?= 60
FUZZ_JOBS ?= 1
KILL_ROUNDS ?= 50
SWEEP_KILL_ROUNDS ?= 20
# Debian's Python, the one with python3-numpy (the python3 first on PATH may be another).
PYTHON ?= /usr/bin/python3

.PHONY: all deps configure build run test bench clean test-asan test-tsan test-kill test-cluster fuzz fuzz-ci fuzz-build mutate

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
	@if [ -x $(BUILD)/bin/smart-taxi-bench-deep ]; then $(BUILD)/bin/smart-taxi-bench-deep --benchmark_counters_tabular=true; fi
	@$(BUILD)/bin/smart-taxi bench learning
	@$(BUILD)/bin/smart-taxi bench weather
	@PYTHONPATH=$(BUILD)/python $(PYTHON) bench/python/bench_envs.py
	@PYTHONPATH=$(BUILD)/python $(PYTHON) bench/python/bench_optuna.py

# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/, clang)
# and ThreadSanitizer (build-tsan/, GCC): see CMakePresets.json. Any report fails the test.
test-asan:
	@./scripts/install-deps.sh asan
	@cmake --preset asan >/dev/null
	@cmake --build --preset asan -j $(JOBS)
	@ctest --preset asan -j $(JOBS)

test-tsan: deps
	@cmake --preset tsan >/dev/null
	@cmake --build --preset tsan -j $(JOBS)
	@ctest --preset tsan -j $(JOBS)

# Kill-and-resume with random SIGKILLs (seeded): KILL_ROUNDS of training
# (tests/cli/kill_resume_test.cpp) and SWEEP_KILL_ROUNDS of a sweep writing the store
# (tests/cli/sweep_kill_test.cpp); -V shows the counts each test reached.
# make test-kill BUILD=build-kill builds and runs them outside build/.
test-kill: build
	@cd $(BUILD) && SMARTTAXI_KILL_ROUNDS=$(KILL_ROUNDS) SMARTTAXI_SWEEP_KILL_ROUNDS=$(SWEEP_KILL_ROUNDS) \
	  ctest --output-on-failure -V -R KillResume

# A real Slurm cluster on this machine (scripts/test-cluster.sh, root): munged, slurmctld and
# slurmd started in a temporary folder, a sweep submitted as a 4-task job array with its merge
# job and checked run for run against one process, a task cancelled and resubmitted; the daemons
# stopped at the end. CLUSTER_SWEEP=800 runs the 800-run sweep instead of the small one.
CLUSTER_SWEEP ?= ci
test-cluster: build
	@CLUSTER_SWEEP=$(CLUSTER_SWEEP) ./scripts/test-cluster.sh $(BUILD)/bin/smart-taxi

# libFuzzer targets (fuzz/): built with clang in build-fuzz/, each run FUZZ_SECONDS seconds from a
# random seed (exploring), FUZZ_JOBS of them at a time.
fuzz-build:
	@./scripts/install-deps.sh fuzz
	@cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++-14 >/dev/null
	@cmake --build build-fuzz -j $(JOBS)

fuzz: fuzz-build
	@FUZZ_JOBS=$(FUZZ_JOBS) ./fuzz/run.sh build-fuzz $(FUZZ_SECONDS)

# The CI gate: each target a fixed number of inputs from a fixed seed (fuzz/run.sh, "ci").
fuzz-ci: fuzz-build
	@FUZZ_JOBS=$(FUZZ_JOBS) ./fuzz/run.sh build-fuzz ci

# Mutation check: each planted bug of tests/mutants/ (a small patch; mutants.tsv says what it
# plants) applied in turn to a scratch copy outside the checkout (/tmp/smarttaxi-mutate-<uid>/,
# one incremental build), the suite run, a table printed (mutant, the first failing test or NOT
# CAUGHT, time); fails if a mutant that is not equivalent survives. Not part of .ci/run: the
# README says how long it took. MUTATE_ARGS=NAME runs a few.
mutate: deps
	@$(PYTHON) scripts/mutate.py --jobs $(JOBS) $(MUTATE_ARGS)

clean:
	@rm -rf $(BUILD)
