#!/usr/bin/python3
"""Installs the build into a temporary prefix, builds examples/consumer (find_package(smarttaxi),
smarttaxi::core only) against it, runs it and checks its output; then configures and builds a
one-file project linking smarttaxi::tool, to check the tool's exported static dependencies.

  consume_installed.py CMAKE BUILD_DIR CONSUMER_SOURCE WORK_DIR CXX_COMPILER
"""
import math
import os
import re
import shutil
import subprocess
import sys

OPTIMUM_V3 = 7.93  # value iteration's mean return of Taxi-v3 over its 300 starts (README)
RESET_OBS_SEED_42 = 386  # Gymnasium's reset(seed=42) (tests/data/gymnasium/reset_seeds.csv)

TOOL_PROJECT_CMAKE = """cmake_minimum_required(VERSION 3.25)
project(smarttaxi_tool_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(smarttaxi 0.1 REQUIRED COMPONENTS tool)
add_executable(tool_consumer main.cpp)
target_link_libraries(tool_consumer PRIVATE smarttaxi::tool)
"""
TOOL_PROJECT_MAIN = """#include <smarttaxi/tool.hpp>  // the umbrella compiles on its own, installed
#include <cstdio>
int main() {
  smarttaxi::RunConfig c;
  smarttaxi::apply_toml(c, "[train]\\nepisodes = 12\\n", "inline");
  smarttaxi::Store store(":memory:");
  std::printf("episodes %lld\\n", static_cast<long long>(c.train.episodes));
  return 0;
}
"""


def run(cmd, **kw):
    print("$", " ".join(cmd), flush=True)
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode != 0:
        print(r.stdout + r.stderr)
        sys.exit(f"failed (exit {r.returncode}): {' '.join(cmd)}")
    return r.stdout


def main():
    if len(sys.argv) != 6:
        sys.exit(__doc__)
    cmake, build, source, work, cxx = sys.argv[1:]
    shutil.rmtree(work, ignore_errors=True)
    prefix = os.path.join(work, "prefix")
    run([cmake, "--install", build, "--prefix", prefix])
    errors = []
    for f in ["include/smarttaxi/smarttaxi.hpp", "include/smarttaxi/tool.hpp"]:
        if not os.path.isfile(os.path.join(prefix, f)):
            errors.append(f"not installed: {f}")
    libdirs = [d for d in ("lib", "lib64", "lib/x86_64-linux-gnu") if os.path.isdir(os.path.join(prefix, d))]
    installed = {n for d in libdirs for n in os.listdir(os.path.join(prefix, d))}
    for lib in ("libsmarttaxi_core.a", "libsmarttaxi_tool.a"):
        if lib not in installed:
            errors.append(f"not installed: {lib} (lib dirs: {libdirs})")
    # The CLI, and the deep agents' plugin where the installed CLI looks for it (if it was built).
    cli = os.path.join(prefix, "bin", "smart-taxi")
    if not os.access(cli, os.X_OK):
        errors.append("not installed: bin/smart-taxi")
    elif subprocess.run([cli, "--version"], capture_output=True).returncode != 0:
        errors.append("the installed bin/smart-taxi --version failed")
    if os.path.isfile(os.path.join(build, "lib", "smarttaxi", "smarttaxi-deep.so")):
        if not os.path.isfile(os.path.join(prefix, "lib", "smarttaxi", "smarttaxi-deep.so")):
            errors.append("not installed: lib/smarttaxi/smarttaxi-deep.so (the deep agents' plugin)")
        elif os.access(cli, os.X_OK):
            # The installed CLI loads it: one episode of DQN (a missing plugin is one error line).
            runs = os.path.join(work, "cli-run")
            os.makedirs(runs)
            r = subprocess.run([cli, "train", "--algo", "dqn", "--episodes", "1", "--no-plots"], cwd=runs,
                               capture_output=True, text=True)
            if r.returncode != 0:
                errors.append(f"the installed CLI did not run dqn: {r.stderr.strip()[:300]}")
    package = [os.path.join(dp, n) for dp, _, ns in os.walk(prefix) for n in ns if n.startswith("smarttaxi")
               and n.endswith(".cmake")]
    for n in ("smarttaxiConfig.cmake", "smarttaxiConfigVersion.cmake", "smarttaxiCoreTargets.cmake",
              "smarttaxiToolTargets.cmake"):
        if not any(p.endswith("/" + n) for p in package):
            errors.append(f"not installed: the package file {n}")

    # The consumer: the core alone.
    cbuild = os.path.join(work, "consumer")
    run([cmake, "-S", source, "-B", cbuild, f"-DCMAKE_PREFIX_PATH={prefix}", f"-DCMAKE_CXX_COMPILER={cxx}",
         "-DCMAKE_BUILD_TYPE=Release"])
    run([cmake, "--build", cbuild])
    with open(os.path.join(cbuild, "CMakeFiles", "consumer.dir", "link.txt")) as f:
        link = f.read()
    for lib in ("smarttaxi_tool", "sqlite", "libz", "-lz ", "json"):
        if lib in link:
            errors.append(f"the consumer's link line names {lib!r}: {link.strip()}")
    if "smarttaxi_core" not in link:
        errors.append(f"the consumer's link line has no smarttaxi_core: {link.strip()}")
    out = run([os.path.join(cbuild, "consumer")])
    print(out)
    m = re.search(r"^reset\(seed=42\): obs (\d+)$", out, re.M)
    if not m or int(m.group(1)) != RESET_OBS_SEED_42:
        errors.append(f"reset(seed=42) should give obs {RESET_OBS_SEED_42} (Gymnasium's)")
    m = re.search(r"^trained (\d+) episodes of q-learning on taxi-v3$", out, re.M)
    if not m or int(m.group(1)) != 3000:
        errors.append("expected 'trained 3000 episodes of q-learning on taxi-v3'")
    m = re.search(r"^exact return (\S+) \(optimum (\S+)\), optimal from (\d+) of (\d+) starts$", out, re.M)
    if not m:
        errors.append("no 'exact return' line")
    else:
        ret, opt, n_opt, n = float(m.group(1)), float(m.group(2)), int(m.group(3)), int(m.group(4))
        if not math.isfinite(ret) or ret > OPTIMUM_V3 + 1e-9:
            errors.append(f"exact return {ret} is not a finite number <= {OPTIMUM_V3}")
        if abs(opt - OPTIMUM_V3) > 1e-9:
            errors.append(f"optimum {opt} != {OPTIMUM_V3}")
        if n != 300 or n_opt > n:
            errors.append(f"optimal from {n_opt} of {n} starts: expected of 300")

    # A project linking the tool (SQLite and the rest found through the package).
    tsrc = os.path.join(work, "tool_project")
    os.makedirs(tsrc)
    with open(os.path.join(tsrc, "CMakeLists.txt"), "w") as f:
        f.write(TOOL_PROJECT_CMAKE)
    with open(os.path.join(tsrc, "main.cpp"), "w") as f:
        f.write(TOOL_PROJECT_MAIN)
    tbuild = os.path.join(work, "tool_build")
    run([cmake, "-S", tsrc, "-B", tbuild, f"-DCMAKE_PREFIX_PATH={prefix}", f"-DCMAKE_CXX_COMPILER={cxx}",
         "-DCMAKE_BUILD_TYPE=Release"])
    run([cmake, "--build", tbuild])
    out = run([os.path.join(tbuild, "tool_consumer")])
    if out.strip() != "episodes 12":
        errors.append(f"tool_consumer printed {out!r}, expected 'episodes 12'")

    for e in errors:
        print("error:", e)
    if errors:
        sys.exit(1)
    shutil.rmtree(work, ignore_errors=True)
    print("ok: installed, found, built and ran the consumer (core only) and a tool project")


if __name__ == "__main__":
    main()
