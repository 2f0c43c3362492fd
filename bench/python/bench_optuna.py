"""Optuna's TPE against the grid sweep on the same budget (run by `make bench`): how many runs each
needs to find a setting within 1% of the grid's best exact return.

The box is the grid's: alpha x gamma x epsilon of `smart-taxi sweep`'s example (5 x 4 x 4 = 80
settings), one seed per setting, SARSA with --episodes episodes, every run scored by the exact mean
return of its final greedy policy (smarttaxi.optuna.Objective, training through the core). The grid
runs in its own order (the sweep's); TPE gets the same 80 runs, with and without median pruning, for
several sampler seeds (its result depends on them). A pruned trial counts as a run (it costs part of
one). One process, in memory.

    PYTHONPATH=build/python /usr/bin/python3 bench/python/bench_optuna.py [--episodes 2000] [--tpe-seeds 5]
"""

import argparse
import itertools
import statistics
import time

import optuna

import smarttaxi.optuna as so

GRID = {"alpha": [0.1, 0.3, 0.5, 0.7, 0.9], "gamma": [0.9, 0.95, 0.99, 1.0], "epsilon": [0.0, 0.01, 0.05, 0.1]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", default="sarsa")
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--tpe-seeds", type=int, default=5)
    args = ap.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = {k: ("float", min(v), max(v), False) for k, v in GRID.items()}

    t0 = time.perf_counter()
    grid_obj = so.Objective(args.algo, episodes=args.episodes, params=list(GRID), space=space, prune=False)
    points = [dict(zip(GRID, v)) for v in itertools.product(*GRID.values())]
    scores = [grid_obj.run(p)[0] for p in points]
    best = max(range(len(points)), key=scores.__getitem__)
    target = scores[best]
    budget = len(points)
    n_grid = so.runs_to_within(scores, target, "maximize")
    print(f"grid: {budget} runs of {args.algo}, {args.episodes} episodes, in {time.perf_counter() - t0:.1f} s, best {points[best]} exact return {target:.4f}; "
          f"within 1% after {n_grid} runs")

    for prune in (False, True):
        found, bests, secs = [], [], []
        for seed in range(args.tpe_seeds):
            obj = so.Objective(args.algo, episodes=args.episodes, params=list(GRID), space=space, prune=prune)
            study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed),
                                        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=200)
                                        if prune else optuna.pruners.NopPruner())
            t0 = time.perf_counter()
            study.optimize(obj, n_trials=budget)
            secs.append(time.perf_counter() - t0)
            values = [t.value if t.state == optuna.trial.TrialState.COMPLETE else None for t in study.trials]
            found.append(so.runs_to_within(values, target, "maximize"))
            bests.append(study.best_value)
        shown = ", ".join(str(n) if n else "never" for n in found)
        hit = [n for n in found if n]
        print(f"TPE{' + median pruning' if prune else ''}, {budget} trials: runs to within 1% of the grid's best: {shown} "
              f"(sampler seeds 0-{args.tpe_seeds - 1}; {len(hit)} of {len(found)} got there), best exact return "
              f"{max(bests):.4f} (median {statistics.median(bests):.4f}), {statistics.median(secs):.1f} s per study")


if __name__ == "__main__":
    main()
