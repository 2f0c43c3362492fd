"""An Optuna study of an algorithm's hyperparameters, beside the grid sweep of the same box.

Three searches of the same box (alpha, gamma, epsilon between the grid's lowest and highest
values), the same budget of runs each, every run scored by the exact mean return of its final
greedy policy (smarttaxi.optuna.Objective: training through the core, as the CLI's sweep):

1. the grid (what `smart-taxi sweep` runs), one process;
2. Optuna's TPE sampler on a SQLite storage, one process (SQLite is fine for one writer);
3. the same on a JournalFileStorage (a log file that processes append to under a file lock,
   Optuna's storage for several processes or hosts without a database server), --workers
   processes at once.

Trials report their mean training return every 50 episodes and a median pruner stops the poor
ones early. Each search's best setting is printed beside the grid's, with how many runs it needed
to come within 1% of the grid's best.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/optuna_study.py [--algo sarsa]
        [--episodes 1500] [--workers 2] [--out DIR]
"""

import argparse
import itertools
import multiprocessing
import pathlib
import tempfile
import warnings

import optuna

import smarttaxi
import smarttaxi.optuna as so

GRID = {"alpha": [0.1, 0.5, 0.9], "gamma": [0.9, 0.95, 0.99], "epsilon": [0.0, 0.1]}


def objective(args):
    space = {k: ("float", min(v), max(v), False) for k, v in GRID.items()}
    return so.Objective(args.algo, episodes=args.episodes, seeds=(0,), space=space, params=list(GRID))


def label(params):
    return " ".join(f"{k}={params[k]:.3g}" for k in GRID if k in params)


def grid_search(args):
    obj = objective(args)
    points = [dict(zip(GRID, values)) for values in itertools.product(*GRID.values())]
    scores = [obj.run(p)[0] for p in points]
    best = max(range(len(points)), key=lambda i: scores[i])
    return points, scores, best


def quiet():
    """Optuna's per-trial log lines off, and its note that JournalStorage is new in 3.1."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)


def journal_storage(path):
    """A JournalStorage on the log file `path`. Optuna 3.1's JournalFileStorage (Debian 12's) reads the
    log without the writers' lock, and a read that catches a line before its newline can cache
    an offset in front of that newline and fail with a JSONDecodeError later (optuna issue #5138,
    seen in Optuna's own CI): here reads take the lock too, where that version's lock helper is
    found."""
    file = optuna.storages.JournalFileStorage(path)
    try:
        from optuna.storages._journal.file import get_lock_file  # Optuna 3.1's private helper
    except ImportError:
        return optuna.storages.JournalStorage(file)
    read = file.read_logs

    def read_locked(log_number_from):
        with get_lock_file(file._lock):
            return read(log_number_from)

    file.read_logs = read_locked
    return optuna.storages.JournalStorage(file)


def worker(study_name, journal, rank, args, trials):
    quiet()
    storage = journal_storage(journal)
    study = optuna.load_study(study_name=study_name, storage=storage,
                              sampler=optuna.samplers.TPESampler(seed=args.seed + rank, n_startup_trials=4),
                              pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=100))
    study.optimize(objective(args), callbacks=[optuna.study.MaxTrialsCallback(trials, states=None)])


def report(name, study, target, direction):
    trials = [t for t in study.trials if t.state.is_finished()]
    values = [t.value if t.state == optuna.trial.TrialState.COMPLETE else None for t in trials]
    pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in trials)
    n = so.runs_to_within(values, target, direction)
    print(f"{name}: best {label(study.best_params)}: exact return {study.best_value:.4f}; "
          f"{len(trials)} trials ({pruned} pruned), within 1% of the grid's best "
          f"{'after ' + str(n) + ' runs' if n else 'never'}")
    return study.best_value


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", default="sarsa")
    ap.add_argument("--episodes", type=int, default=1500)
    ap.add_argument("--trials", type=int, default=0, help="trials per study (default: the grid's size)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="", help="folder for study.db and journal.log (default: a temporary one)")
    args = ap.parse_args()
    out = pathlib.Path(args.out or tempfile.mkdtemp(prefix="smarttaxi-optuna-"))
    out.mkdir(parents=True, exist_ok=True)
    quiet()

    points, scores, best = grid_search(args)
    target = scores[best]
    trials = args.trials or len(points)
    n_grid = so.runs_to_within(scores, target, "maximize")
    print(f"grid ({len(points)} settings of {', '.join(GRID)}, {args.algo}, {args.episodes} episodes): best "
          f"{label(points[best])}: exact return {target:.4f}; within 1% of it after {n_grid} runs")

    # One process: a SQLite storage.
    sqlite = optuna.create_study(study_name=f"smarttaxi-{args.algo}", storage=f"sqlite:///{out / 'study.db'}",
                                 direction="maximize", load_if_exists=True,
                                 sampler=optuna.samplers.TPESampler(seed=args.seed, n_startup_trials=4),
                                 pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=100))
    sqlite.optimize(objective(args), callbacks=[optuna.study.MaxTrialsCallback(trials, states=None)])
    report(f"TPE, SQLite, 1 process", sqlite, target, "maximize")

    # Several processes: a journal file.
    journal = str(out / "journal.log")
    name = f"smarttaxi-{args.algo}"
    optuna.create_study(study_name=name, direction="maximize", load_if_exists=True,
                        storage=journal_storage(journal))
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=worker, args=(name, journal, r, args, trials)) for r in range(args.workers)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    if any(p.exitcode != 0 for p in procs):
        raise SystemExit(f"a worker failed (exit codes {[p.exitcode for p in procs]})")
    study = optuna.load_study(study_name=name,
                              storage=journal_storage(journal))
    report(f"TPE, journal file, {args.workers} processes", study, target, "maximize")
    print(f"storages in {out}/: study.db, journal.log")


if __name__ == "__main__":
    main()
