#!/usr/bin/python3
"""make mutate: plant each bug of tests/mutants/ in a scratch copy and run the suite.

The mutants are small patches (tests/mutants/NN-name.patch) listed in tests/mutants/mutants.tsv
(patch, what it plants, and for an equivalent mutant the reason it cannot change behaviour).
The working tree is never touched: its tracked files are copied to a scratch folder outside the
repository (MUTATE_DIR, default /tmp/smarttaxi-mutate-<uid>/<hash of the checkout's path>), kept
between runs so that its one build folder is incremental. For each mutant: apply the patch,
rebuild (only what the patch changed, and again after the revert), run the suite
(ctest -j2 --stop-on-failure, the fastest tests first by their times in the unmutated run) and
revert the patch. Prints a table: mutant, the first failing
test ("caught by") or NOT CAUGHT, and the time. Exit 1 if a non-equivalent mutant survives (or
does not build, or the unmutated suite fails), else 0.

  scripts/mutate.py [--jobs N] [--no-baseline] [--run-equivalent] [--first A,B] [NAME-SUBSTRING...]

Equivalent mutants are listed without a run unless --run-equivalent. The scratch build leaves
out the Python package and the benchmarks (the C++ suite is what is judged) and compiles file by
file (SMARTTAXI_UNITY_BUILD=OFF: a mutant recompiles its one file, not a unity batch of eight);
otherwise its flags are build/'s (Release, warnings as errors, ccache), so a checkout built with
-DSMARTTAXI_UNITY_BUILD=OFF shares its objects through ccache (CCACHE_BASEDIR is set to the
scratch folder, whose tree/build mirrors the checkout's build/).
"""
import argparse
import filecmp
import hashlib
import os
import re
import shutil
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MUTANTS = os.path.join(REPO, "tests", "mutants")


def run(cmd, cwd=None, log=None, check=True):
    out = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if log is not None:
        with open(log, "a") as f:
            f.write(f"$ {' '.join(cmd)}\n{out.stdout}\n")
    if check and out.returncode != 0:
        sys.exit(f"mutate: {' '.join(cmd)} failed (exit {out.returncode}):\n{out.stdout[-4000:]}")
    return out


def read_table():
    rows = []
    with open(os.path.join(MUTANTS, "mutants.tsv")) as f:
        for n, line in enumerate(f, 1):
            line = line.rstrip("\n")
            if not line or line.startswith("#"):
                continue
            parts = line.split("\t")
            if len(parts) != 3:
                sys.exit(f"mutate: tests/mutants/mutants.tsv line {n}: expected 3 tab-separated fields")
            patch, what, equivalent = parts
            if not os.path.exists(os.path.join(MUTANTS, patch)):
                sys.exit(f"mutate: tests/mutants/mutants.tsv line {n}: no file tests/mutants/{patch}")
            rows.append({"patch": patch, "name": patch[:-len(".patch")], "what": what, "equivalent": equivalent})
    listed = {r["patch"] for r in rows}
    for p in sorted(os.listdir(MUTANTS)):
        if p.endswith(".patch") and p not in listed:
            sys.exit(f"mutate: tests/mutants/{p} is not listed in mutants.tsv")
    return rows


def sync(src):
    """Copies the checkout's files (tracked and untracked, not ignored) to src; unchanged files keep
    their time stamps, so the build stays incremental. Files no longer in the checkout go."""
    files = run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO).stdout.split("\0")
    files = {f for f in files if f and os.path.isfile(os.path.join(REPO, f)) and not f.startswith("tests/mutants/")}
    for f in files:
        a, b = os.path.join(REPO, f), os.path.join(src, f)
        if os.path.exists(b) and filecmp.cmp(a, b, shallow=False):
            continue
        os.makedirs(os.path.dirname(b), exist_ok=True)
        shutil.copy2(a, b)
        os.utime(b)  # newer than its objects: make rebuilds it
    for root, dirs, names in os.walk(src):
        if root == src and "build" in dirs:
            dirs.remove("build")
        for n in names:
            rel = os.path.relpath(os.path.join(root, n), src)
            if rel not in files:
                os.remove(os.path.join(root, n))


def first_failure(out):
    m = re.search(r"The following tests FAILED:\s*\n\s*\d+\s*-\s*(\S+)", out)
    if m:
        return m.group(1)
    m = re.search(r"Test\s+#\d+:\s+(\S+)\s+\.*\s*\*+(Failed|Timeout|Exception)", out)
    return m.group(1) if m else None


def cost_file(build):
    return os.path.join(build, "Testing", "Temporary", "CTestCostData.txt")


def read_costs(build):
    """The tests' times (s) that ctest keeps from its runs (CTestCostData.txt: name runs cost)."""
    costs = {}
    try:
        with open(cost_file(build)) as f:
            for line in f:
                if line.startswith("---"):
                    break
                parts = line.split()
                if len(parts) == 3:
                    costs[parts[0]] = float(parts[2])
    except OSError:
        pass
    return costs


def fastest_first(build, costs):
    """ctest starts the tests of highest cost first: inverted costs start the fastest first, so a
    mutant stops at the quickest test that catches it (and no earlier failure is put first)."""
    if not costs:
        return
    with open(cost_file(build), "w") as f:
        for name, c in costs.items():
            f.write(f"{name} 1 {1000.0 / (c + 0.01):.6f}\n")
        f.write("---\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the suite")
    ap.add_argument("--run-equivalent", action="store_true", help="run the equivalent mutants too")
    ap.add_argument("--timeout", type=int, default=300, help="ctest's per-test timeout (s) under a mutant")
    ap.add_argument("--first", default="", help="comma-separated name parts: run these mutants first")
    ap.add_argument("only", nargs="*", help="run only the mutants whose name contains one of these")
    a = ap.parse_args()
    rows = read_table()
    if a.only:
        rows = [r for r in rows if any(s in r["name"] for s in a.only)]
    if a.first:
        firsts = [x for x in a.first.split(",") if x]
        rank = lambda r: next((i for i, x in enumerate(firsts) if x in r["name"]), len(firsts))
        rows.sort(key=rank)  # stable: the table's order otherwise
    work = os.environ.get("MUTATE_DIR") or os.path.join(
        "/tmp", f"smarttaxi-mutate-{os.getuid()}", hashlib.sha1(REPO.encode()).hexdigest()[:10])
    # The copy's build folder is tree/build, as build/ is in a checkout: the same relative paths,
    # so ccache (CCACHE_BASEDIR = the scratch folder) can reuse the objects of the checkout's build.
    src = os.path.join(work, "tree")
    build = os.path.join(src, "build")
    log = os.path.join(work, "mutate.log")
    os.makedirs(src, exist_ok=True)
    open(log, "w").close()
    t_all = time.time()
    env_note = f"mutate: scratch copy {src}, build {build}, log {log}"
    print(env_note, flush=True)
    sync(src)
    os.environ["CCACHE_BASEDIR"] = work
    if not os.path.exists(os.path.join(build, "CMakeCache.txt")):
        run(["cmake", "-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DSMARTTAXI_WERROR=ON",
             "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache", "-DSMARTTAXI_BUILD_PYTHON=OFF", "-DSMARTTAXI_BUILD_BENCH=OFF",
             "-DSMARTTAXI_UNITY_BUILD=OFF"], log=log)
    build_cmd = ["cmake", "--build", build, "-j", str(a.jobs)]
    ctest = ["ctest", "--test-dir", build, "-j", str(a.jobs), "--timeout", str(a.timeout)]
    t0 = time.time()
    run(build_cmd, log=log)
    print(f"mutate: unmutated build {time.time() - t0:.0f} s", flush=True)
    if not a.no_baseline:
        t0 = time.time()
        out = run(ctest, log=log, check=False)
        if out.returncode != 0:
            sys.exit(f"mutate: the unmutated suite fails ({first_failure(out.stdout)}): fix that first")
        print(f"mutate: unmutated suite passes ({time.time() - t0:.0f} s)", flush=True)
        with open(os.path.join(work, "baseline-costs.txt"), "w") as f:
            for name, c in read_costs(build).items():
                f.write(f"{name} {c}\n")
    costs = {}
    try:
        with open(os.path.join(work, "baseline-costs.txt")) as f:
            for line in f:
                name, c = line.split()
                costs[name] = float(c)
    except OSError:
        pass
    results = []
    for r in rows:
        if r["equivalent"] and not a.run_equivalent:
            results.append((r, "equivalent (not run)", 0.0, True))
            print(f"  {r['name']}: equivalent, not run", flush=True)
            continue
        t0 = time.time()
        patch = os.path.join(MUTANTS, r["patch"])
        run(["patch", "-p1", "--forward", "--quiet", "-d", src, "-i", patch], log=log)
        try:
            b = run(build_cmd, log=log, check=False)
            if b.returncode != 0:
                verdict, ok = "BUILD FAILED", False
            else:
                fastest_first(build, costs)
                out = run(ctest + ["--stop-on-failure"], log=log, check=False)
                caught = first_failure(out.stdout) if out.returncode != 0 else None
                if caught:
                    verdict, ok = caught, True
                elif out.returncode != 0:
                    verdict, ok = "ctest failed (no test named)", True
                else:
                    verdict, ok = "equivalent: NOT CAUGHT" if r["equivalent"] else "NOT CAUGHT", bool(r["equivalent"])
        finally:
            run(["patch", "-p1", "-R", "--quiet", "-d", src, "-i", patch], log=log)
        dt = time.time() - t0
        results.append((r, verdict, dt, ok))
        print(f"  {r['name']}: {verdict} ({dt:.0f} s)", flush=True)
    run(build_cmd, log=log)  # the scratch build back to the unmutated code
    w = max(len(r["name"]) for r, *_ in results) if results else 10
    v = max([len(x[1]) for x in results] + [9])
    print(f"\n{'mutant':<{w}}  {'caught by':<{v}}  {'time':>6}")
    for r, verdict, dt, ok in results:
        print(f"{r['name']:<{w}}  {verdict:<{v}}  {dt:5.0f}s")
    survivors = [r["name"] for r, _, _, ok in results if not ok]
    n_eq = sum(1 for r, *_ in results if r["equivalent"])
    total = time.time() - t_all
    print(f"\n{len(results)} mutants ({n_eq} equivalent), {len(results) - n_eq - len(survivors)} caught, "
          f"{len(survivors)} not caught or not built; {total / 60:.1f} min")
    if survivors:
        print("mutate: surviving mutants: " + " ".join(survivors), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
