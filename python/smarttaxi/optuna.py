"""Optuna studies over any algorithm's registry parameters (Optuna itself: Debian's python3-optuna).

    import optuna, smarttaxi.optuna as so
    objective = so.Objective("sarsa", episodes=1000, seeds=(0, 1, 2))
    study = optuna.create_study(direction=objective.direction, sampler=optuna.samplers.TPESampler(seed=0),
                                pruner=optuna.pruners.MedianPruner(n_warmup_steps=200))
    study.optimize(objective, n_trials=50)

A trial trains the algorithm with ``smarttaxi.train`` (the core's one training path: the CLI's
results bit for bit for the same config and seeds) once per seed, and scores it by

- ``"exact_return"`` (maximize): the exact mean return of the final greedy policy over the 300
  starts (``evaluation["exact_return"]``), the sweep's ranking figure; or
- ``"episodes_to_optimal"`` (minimize, deterministic envs): episodes until the greedy policy was
  exactly optimal from every start; a run that never gets there counts as twice the budget;

averaged over the seeds. Pruning: every ``report_every`` episodes the trial reports the mean
training return of the last ``window`` episodes (negated when minimizing, so lower is better for
the pruner in both directions) and stops as soon as the study's pruner says so
(``optuna.TrialPruned``).

The search space comes from the registry (``smarttaxi.algorithms()[i]["params"]``): intervals
such as ``(0, 1]`` become float ranges, lists such as ``all, gym, study`` categorical choices;
``search_space`` shows it and ``space=`` overrides or extends it, e.g.
``{"alpha": ("float", 0.05, 1.0, True), "planning_steps": ("int", 0, 50)}``. An algorithm's own
parameters (``"own"`` in the registry: DQN's ``hidden``, ``lr``, ``buffer``, ...) are searched
only when named in ``params=`` or given in ``space=``: their registry ranges are what is valid
(a replay of up to 10^8 transitions), not what is worth a trial. Named, a whole-number one
(``"whole"``: ``hidden``, ``n_step``, the 0/1 switch ``dueling``) is an integer dimension.
"""

from __future__ import annotations

import collections
import math
from typing import Any, Iterable, Sequence

from .training import algorithms, train

# Parameters whose registry range is open-ended or a whole number: the range searched by default.
_DEFAULT_RANGES: dict[str, tuple] = {
    "planning_steps": ("int", 0, 50),
    "initial_q": ("float", -5.0, 5.0, False),
    "kappa": ("float", 0.0, 0.01, False),
    "priority_threshold": ("float", 1e-12, 1e-3, True),
}
# Not searched unless asked for (by params= or space=): they change what is learnt, not how well.
_NOT_BY_DEFAULT = {"explore", "exploit", "random_ties", "model", "tolerance", "initial_q", "priority_threshold"}

SCORES = ("exact_return", "episodes_to_optimal")


def _algorithm(algo: str) -> dict[str, Any]:
    for a in algorithms():
        if a["name"] == algo:
            return a
    raise ValueError(f"unknown algorithm '{algo}': expected one of {', '.join(a['name'] for a in algorithms())}")


def _from_range(p: dict[str, Any]) -> tuple | None:
    """A search dimension from a registry parameter, or None if its range gives none."""
    name, text = p["name"], p["range"].strip()
    if name in _DEFAULT_RANGES:
        return _DEFAULT_RANGES[name]
    if p.get("own") and math.isfinite(p.get("min", -math.inf)) and math.isfinite(p.get("max", math.inf)):
        # An own parameter's bounds are numbers (its range text may read "[0, 10^6]").
        if p.get("whole"):
            return ("int", int(p["min"]), int(p["max"]))
        return ("float", float(p["min"]), float(p["max"]), False)
    if text[:1] in "[(" and text[-1:] in "])" and "," in text:
        lo_text, hi_text = (x.strip() for x in text[1:-1].split(",", 1))
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            return None
        # An open end is kept out of the range by a thousandth of its width.
        eps = (hi - lo) * 1e-3
        return ("float", lo + eps if text[0] == "(" else lo, hi - eps if text[-1] == ")" else hi, False)
    if "," in text:
        choices = [c.strip() for c in text.split(",")]
        if sorted(choices) == ["false", "true"]:
            return ("categorical", [False, True])
        return ("categorical", choices)
    return None


def search_space(algo: str, params: Iterable[str] | None = None, space: dict[str, tuple] | None = None) -> dict[str, tuple]:
    """The dimensions searched for ``algo``: name -> ("float", lo, hi, log) | ("int", lo, hi) |
    ("categorical", choices). By default the registry's numeric parameters with a bounded range
    (alpha, epsilon, gamma, and e.g. lambda, kappa, planning_steps where the algorithm has them),
    not the algorithm's own (named in ``params`` they are searched over their whole range);
    ``params`` names the parameters instead, ``space`` overrides or adds dimensions."""
    info = _algorithm(algo)
    if info["kind"] != "learning agent":
        raise ValueError(f"{algo} is a {info['kind']}, not a learning algorithm: nothing to tune")
    known = {p["name"]: p for p in info["params"]}
    wanted = list(params) if params is not None else [n for n, p in known.items()
                                                      if n not in _NOT_BY_DEFAULT and not p.get("own")]
    out: dict[str, tuple] = {}
    for name in wanted:
        if name not in known and not (space and name in space):
            raise ValueError(f"{algo} has no parameter '{name}' (its parameters: {', '.join(known)})")
        dim = space.get(name) if space and name in space else _from_range(known[name])
        if dim is None:
            if params is not None:
                raise ValueError(f"{algo}'s parameter '{name}' has range '{known[name]['range']}': give its dimension in space=")
            continue
        out[name] = dim
    for name, dim in (space or {}).items():
        out.setdefault(name, dim)
    for name, dim in out.items():
        if dim[0] not in ("float", "int", "categorical"):
            raise ValueError(f"dimension of '{name}' is {dim!r}: expected ('float', lo, hi[, log]), ('int', lo, hi) or ('categorical', choices)")
    return out


def suggest(trial, space: dict[str, tuple]) -> dict[str, Any]:
    """The trial's values for ``space`` (``trial.suggest_*`` per dimension)."""
    values = {}
    for name, dim in space.items():
        if dim[0] == "float":
            values[name] = trial.suggest_float(name, dim[1], dim[2], log=bool(dim[3]) if len(dim) > 3 else False)
        elif dim[0] == "int":
            values[name] = trial.suggest_int(name, int(dim[1]), int(dim[2]))
        else:
            values[name] = trial.suggest_categorical(name, list(dim[1]))
    return values


def score_of(result, score: str, episodes: int) -> float:
    """A training result's score: its exact return, or its episodes to the exact optimum (twice
    ``episodes`` if it never got there)."""
    if score == "exact_return":
        return float(result.evaluation["exact_return"])
    first = int(result.first_optimal_episode)
    return float(first + 1) if first >= 0 else float(2 * episodes)


class Objective:
    """An Optuna objective: ``study.optimize(Objective("q-learning", episodes=500), n_trials=...)``.

    Args:
        algo: a learning algorithm of the registry.
        env: a ``smarttaxi.TaxiEnv`` (None: Taxi-v3).
        episodes: training episodes per run.
        seeds: the seeds of each trial (one run each; the score is their mean).
        score: ``"exact_return"`` (maximize) or ``"episodes_to_optimal"`` (minimize).
        params, space: the search space (see ``search_space``).
        fixed: further ``smarttaxi.train`` keyword parameters, the same in every trial.
        preset: the preset the parameters start from (``"tuned"`` or ``"paper"``).
        prune: report per-episode values and stop pruned trials.
        report_every, window: report every this many episodes the mean return of the last
            ``window`` episodes.
    """

    def __init__(self, algo: str = "sarsa", *, env=None, episodes: int = 1000, seeds: Sequence[int] = (0,),
                 score: str = "exact_return", params: Iterable[str] | None = None, space: dict[str, tuple] | None = None,
                 fixed: dict[str, Any] | None = None, preset: str = "tuned", prune: bool = True, report_every: int = 50,
                 window: int = 100):
        if score not in SCORES:
            raise ValueError(f"score must be one of {', '.join(SCORES)}, got {score!r}")
        if episodes < 1 or report_every < 1 or window < 1 or not seeds:
            raise ValueError("episodes, report_every and window must be >= 1, and seeds not empty")
        if score == "episodes_to_optimal":
            from .training import _env_spec

            spec = _env_spec(env)  # stochastic as RunConfig::stochastic: a weather env, rain or a fickle passenger
            if spec["kind"] != "taxi" or spec["is_rainy"] or spec["fickle_passenger"]:
                raise ValueError("score 'episodes_to_optimal' needs a deterministic env (on a stochastic one no run "
                                 "records the episode it became optimal, so every trial would score 2 x episodes): "
                                 "use score='exact_return'")
        self.algo, self.env, self.episodes, self.seeds = algo, env, int(episodes), tuple(int(s) for s in seeds)
        self.score, self.preset, self.prune = score, preset, prune
        self.report_every, self.window = int(report_every), int(window)
        self.fixed = dict(fixed or {})
        self.space = search_space(algo, params, space)
        clash = set(self.space) & set(self.fixed)
        if clash:
            raise ValueError(f"{', '.join(sorted(clash))} both searched and fixed")

    @property
    def direction(self) -> str:
        """The study's direction for this score."""
        return "maximize" if self.score == "exact_return" else "minimize"

    def run(self, values: dict[str, Any], trial=None) -> list[float]:
        """Trains once per seed with ``values`` (on top of ``fixed``) and returns the scores;
        with a trial, reports and prunes (raises ``optuna.TrialPruned``)."""
        scores = []
        sign = 1.0 if self.direction == "maximize" else -1.0
        for k, seed in enumerate(self.seeds):
            recent: collections.deque = collections.deque(maxlen=self.window)
            pruned = []

            def callback(episode, ret, steps, k=k, recent=recent, pruned=pruned):
                recent.append(ret)
                if (episode + 1) % self.report_every == 0:
                    trial.report(sign * sum(recent) / len(recent), k * self.episodes + episode + 1)
                    if trial.should_prune():
                        pruned.append(episode + 1)
                        return False
                return None

            r = train(self.algo, self.env, self.episodes, seed=seed, preset=self.preset,
                      callback=callback if (trial is not None and self.prune) else None, **self.fixed, **values)
            if pruned:
                import optuna

                raise optuna.TrialPruned(f"pruned after {pruned[0]} episodes of seed {seed}")
            scores.append(score_of(r, self.score, self.episodes))
        return scores

    def __call__(self, trial) -> float:
        values = suggest(trial, self.space)
        scores = self.run(values, trial)
        trial.set_user_attr("scores", scores)
        return sum(scores) / len(scores)


def runs_to_within(values: Sequence[float], target: float, direction: str, tolerance: float = 0.01) -> int | None:
    """How many runs (1-based) a search needed to find a value within ``tolerance`` (relative, of
    ``target``'s magnitude) of ``target``, or None if it never did."""
    margin = abs(target) * tolerance
    for i, v in enumerate(values):
        if v is None or not math.isfinite(v):
            continue
        if (direction == "maximize" and v >= target - margin) or (direction == "minimize" and v <= target + margin):
            return i + 1
    return None
