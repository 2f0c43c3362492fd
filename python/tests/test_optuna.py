"""smarttaxi.optuna: search spaces from the registry, an objective equal to smarttaxi.train's exact
evaluation, pruning from per-episode reports, and the example (SQLite and a journal file with two
worker processes) on a small budget."""

import math
import os
import pathlib
import subprocess
import sys
import warnings

import pytest

import smarttaxi

optuna = pytest.importorskip("optuna")
import smarttaxi.optuna as so  # noqa: E402

EXAMPLES = pathlib.Path(os.environ.get("SMARTTAXI_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2])) / "examples" / "python"


def test_search_space_comes_from_the_registry():
    space = so.search_space("sarsa")
    assert set(space) == {"alpha", "epsilon", "gamma", "lambda"}
    assert so.search_space("q-learning").keys() == {"alpha", "epsilon", "gamma"}
    # lambda is [0, 1): its open end is kept out.
    assert space["lambda"][:3] == ("float", 0.0, 0.999)
    # alpha is (0, 1]: its open end is kept out.
    kind, lo, hi, log = space["alpha"]
    assert kind == "float" and 0 < lo < 0.01 and hi == 1.0 and not log
    assert space["gamma"] == ("float", 0.0, 1.0, False)
    assert "planning_steps" in so.search_space("dyna-q")
    assert so.search_space("dyna-q")["planning_steps"] == ("int", 0, 50)
    assert so.search_space("sarsa", params=["explore"]) == {"explore": ("categorical", ["all", "gym", "study"])}
    assert so.search_space("sarsa", params=["random_ties"]) == {"random_ties": ("categorical", [False, True])}
    assert so.search_space("sarsa", params=["alpha"], space={"alpha": ("float", 0.1, 0.9, True)}) == {
        "alpha": ("float", 0.1, 0.9, True)}
    with pytest.raises(ValueError, match="no parameter 'kappa'"):
        so.search_space("sarsa", params=["kappa"])
    with pytest.raises(ValueError, match="not a learning algorithm"):
        so.search_space("value-iteration")
    with pytest.raises(ValueError, match="unknown algorithm"):
        so.search_space("nope")
    with pytest.raises(ValueError, match="score must be"):
        so.Objective("sarsa", score="fast")


def test_own_parameters_are_searched_only_when_named():
    # Their registry ranges are what is valid, not what is worth a trial; named, a whole number
    # is an integer dimension (the first trial of a dqn study drew encoding = 1.8 and failed).
    assert so.search_space("factored-rmax").keys() == {"tolerance"} - so._NOT_BY_DEFAULT
    assert so.search_space("factored-rmax", params=["known", "optimism"]) == {
        "known": ("int", 1, 1000000), "optimism": ("float", 0.0, 1e6, False)}
    with pytest.raises(ValueError, match="known must be a whole number"):
        smarttaxi.train("factored-rmax", episodes=1, known=1.5)
    dqn = next(a for a in smarttaxi.algorithms() if a["name"] == "dqn")
    if not dqn["available"]:
        pytest.skip(dqn["unavailable_because"])
    assert so.search_space("dqn").keys() == {"epsilon", "gamma"}
    space = so.search_space("dqn", params=["hidden", "dueling", "lr"])
    assert space["hidden"] == ("int", 1, 4096) and space["dueling"] == ("int", 0, 1) and space["lr"][0] == "float"
    obj = so.Objective("dqn", episodes=2, params=["dueling", "n_step"], space={"n_step": ("int", 1, 3)}, prune=False)
    study = optuna.create_study(direction=obj.direction, sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(obj, n_trials=2)
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    assert all(isinstance(t.params["dueling"], int) for t in study.trials)


def test_objective_is_the_exact_evaluation_of_train():
    obj = so.Objective("q-learning", episodes=300, seeds=(0, 1), params=["alpha", "gamma"], prune=False)
    study = optuna.create_study(direction=obj.direction, sampler=optuna.samplers.RandomSampler(seed=3))
    study.optimize(obj, n_trials=2)
    for t in study.trials:
        want = [smarttaxi.train("q-learning", episodes=300, seed=s, **t.params).evaluation["exact_return"] for s in (0, 1)]
        assert t.user_attrs["scores"] == want
        assert t.value == sum(want) / 2

    steps = so.Objective("q-learning", episodes=3000, score="episodes_to_optimal", params=["alpha"], prune=False)
    assert steps.direction == "minimize"
    r = smarttaxi.train("q-learning", episodes=3000, seed=0, alpha=0.9)
    assert steps.run({"alpha": 0.9}) == [so.score_of(r, "episodes_to_optimal", 3000)]
    assert so.score_of(r, "episodes_to_optimal", 3000) == (r.first_optimal_episode + 1 if r.first_optimal_episode >= 0 else 6000)
    # On a stochastic env no run records that episode: every trial scored 2 x episodes. Refused.
    for env in (smarttaxi.TaxiEnv(is_rainy=True), smarttaxi.TaxiEnv(fickle_passenger=True), smarttaxi.WeatherTaxiEnv()):
        with pytest.raises(ValueError, match="needs a deterministic env"):
            so.Objective("q-learning", env=env, score="episodes_to_optimal")


def test_pruning_stops_a_trial_at_a_report():
    obj = so.Objective("sarsa", episodes=1000, report_every=25)
    # A threshold no mean return reaches: pruned at the first report, after 25 episodes.
    study = optuna.create_study(direction="maximize", pruner=optuna.pruners.ThresholdPruner(lower=1e9))
    study.optimize(obj, n_trials=1)
    t = study.trials[0]
    assert t.state == optuna.trial.TrialState.PRUNED
    assert list(t.intermediate_values) == [25]
    assert t.intermediate_values[25] < 0  # a mean training return of early episodes


def test_runs_to_within():
    assert so.runs_to_within([1.0, 5.0, 7.9, 7.93], 7.93, "maximize") == 3
    assert so.runs_to_within([None, 9.0, 100.0], 100.0, "maximize") == 3
    assert so.runs_to_within([3000.0, 1010.0], 1000.0, "minimize") == 2
    assert so.runs_to_within([math.nan], 1.0, "maximize") is None


def test_the_example_runs_sqlite_and_a_journal_with_two_workers(tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLES / "optuna_study.py"), "--episodes", "150", "--workers", "2",
                        "--trials", "6", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    out = r.stdout
    assert "grid (18 settings of alpha, gamma, epsilon" in out, out
    assert "TPE, SQLite, 1 process: best alpha=" in out, out
    assert "TPE, journal file, 2 processes: best alpha=" in out, out
    assert (tmp_path / "study.db").exists() and (tmp_path / "journal.log").exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = optuna.storages.JournalStorage(optuna.storages.JournalFileStorage(str(tmp_path / "journal.log")))
    study = optuna.load_study(study_name="smarttaxi-sarsa", storage=storage)
    assert len(study.trials) >= 6
