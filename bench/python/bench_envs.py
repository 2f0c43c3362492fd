"""Python benchmarks of the package (run by `make bench`): TaxiEnv.step steps/s from Python,
VectorTaxiEnv.step env steps/s at 1, 64 and 4096 envs, and the C++ env's steps/s in the same run;
WeatherTaxiEnv.step (with its fare meter) and VectorWeatherTaxiEnv at 4096 envs;
Gymnasium's own TaxiEnv.step too when Gymnasium is importable. Random actions drawn beforehand,
one process, best of 3 timings (the machine is shared: the best is the least disturbed).

    PYTHONPATH=build/python /usr/bin/python3 bench/python/bench_envs.py [--quick]
"""

import argparse
import platform
import sys
import time

import numpy as np

import smarttaxi
from smarttaxi import _core


def best_of(fn, repeats=3):
    return max(fn() for _ in range(repeats))


def single_env_rate(env, steps):
    actions = np.random.default_rng(0).integers(0, 6, size=steps).tolist()

    def run():
        env.reset(seed=0)
        step, reset = env.step, env.reset
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = step(a)
            if terminated or truncated:
                reset()
        return steps / (time.perf_counter() - t0)

    return best_of(run)


def vector_rate(n, total_steps, make=smarttaxi.VectorTaxiEnv):
    vec = make(n)
    vec.reset(seed=0)
    calls = max(1, total_steps // n)
    acts = [np.random.default_rng(i).integers(0, 6, size=n) for i in range(min(calls, 64))]

    def run():
        step = vec.step
        t0 = time.perf_counter()
        for i in range(calls):
            step(acts[i % len(acts)])
        return calls * n / (time.perf_counter() - t0)

    return best_of(run)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run, figures not meaningful)")
    args = ap.parse_args()
    steps = 20_000 if args.quick else 400_000
    rows = []
    cpp = best_of(lambda: _core.cpp_env_steps_per_second(steps * 50))
    rows.append(("C++ TaxiEnv step (no Python)", cpp))
    single = single_env_rate(smarttaxi.TaxiEnv(), steps)
    rows.append(("smarttaxi.TaxiEnv.step from Python", single))
    if smarttaxi.HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
        from gymnasium.envs.toy_text.taxi import TaxiEnv as GymTaxi

        rows.append(("gymnasium TaxiEnv.step (unwrapped)", single_env_rate(GymTaxi(), steps // 10)))
    for n in (1, 64, 4096):
        rows.append((f"smarttaxi.VectorTaxiEnv.step, {n} envs (env steps/s)", vector_rate(n, steps * (1 if n == 1 else 20))))
    vec4096 = rows[-1][1]
    rows.append(("smarttaxi.WeatherTaxiEnv.step from Python", single_env_rate(smarttaxi.WeatherTaxiEnv(), steps)))
    rows.append(("smarttaxi.VectorWeatherTaxiEnv.step, 4096 envs (env steps/s)",
                 vector_rate(4096, steps * 20, smarttaxi.VectorWeatherTaxiEnv)))
    print(f"Python benchmarks: {platform.python_implementation()} {platform.python_version()} ({sys.executable}), "
          f"NumPy {np.__version__}, {platform.machine()}")
    width = max(len(r[0]) for r in rows)
    for name, rate in rows:
        print(f"  {name:<{width}}  {rate / 1e6:10.3f} M steps/s")
    print(f"  single-env step from Python: {single / 185e3:.1f}x Gymnasium's 185 thousand steps/s (the issue's figure "
          f"for this machine{'; measured above' if smarttaxi.HAVE_GYMNASIUM else ', Gymnasium is not importable here'})")
    print(f"  VectorTaxiEnv at 4096 envs: {vec4096 / cpp:.2f}x the C++ env's steps/s")


if __name__ == "__main__":
    main()
