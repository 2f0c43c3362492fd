"""Training, planning and exact evaluation from Python, through the core's one training path (the
C++ TrainingSession and the algorithm registry's presets), and run folders the CLI wrote."""

from __future__ import annotations

import csv
import json
import pathlib
import tomllib
from typing import Any, Callable

import numpy as np

from . import _core


def _env_spec(env) -> dict[str, Any]:
    """The env part of a run config, from a smarttaxi env (wrapped or not) or None (Taxi-v3)."""
    if env is None:
        return {"kind": "taxi", "version": "v3", "is_rainy": False, "fickle_passenger": False}
    inner = getattr(env, "unwrapped", env)
    from .weather import WeatherTaxiEnv

    # A TimeLimit among the wrappers (make's, Gymnasium's or the stand-in) is the run's time limit
    # (the CLI's --max-steps); without one, the CLI's 200 steps.
    limit = {}
    w = env
    while w is not inner and hasattr(w, "env"):
        if w.__dict__.get("_max_episode_steps") is not None:
            limit = {"max_episode_steps": int(w.__dict__["_max_episode_steps"])}
            break
        w = w.env
    if isinstance(inner, WeatherTaxiEnv):
        return {"kind": "weather", **inner._settings, **limit}
    if not hasattr(inner, "version") or not hasattr(inner, "fickle_passenger"):
        raise TypeError(f"env must be a smarttaxi.TaxiEnv or WeatherTaxiEnv (or None for Taxi-v3), got {type(env).__name__}")
    # v4's probabilities, as the CLI's --rainy-probability and --fickle-probability take them.
    probabilities = ({"rainy_probability": float(inner.rainy_probability),
                      "fickle_probability": float(inner.fickle_probability)} if inner.version == "v4" else {})
    return {
        "kind": "taxi",
        "version": inner.version,
        "is_rainy": inner.is_rainy,
        "fickle_passenger": inner.fickle_passenger,
        **probabilities,
        "map": getattr(inner, "map", "taxi5x5"),
        **limit,
    }


def _seed_value(x, name: str) -> int:
    """A run's seed: an int (or NumPy integer) in [0, 2^63), as a run config holds it."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)):
        raise TypeError(f"{name} must be an int in [0, 2^63), got {type(x).__name__} {x!r}")
    if not 0 <= int(x) < 2**63:
        raise ValueError(f"{name} must be an int in [0, 2^63), got {int(x)}")
    return int(x)


class TrainResult:
    """What ``smarttaxi.train`` returns.

    Attributes:
        algo: the registered algorithm name.
        config: the run's complete config as TOML text (``smart-taxi train --config`` reproduces it).
        q_table: Q-values, shape (S, 6) (S = 500, or 1,500 on the weather env), argmax-safe: actions outside the exploit mask are
            ``-inf``, so ``np.argmax(q_table, axis=1)`` is exactly ``policy``.
        q_values: the same table with the raw values of masked actions.
        policy: the greedy action per state (int64, lowest-index ties).
        metrics: per-episode NumPy arrays (episode, return, steps, penalties, success, truncated,
            epsilon, alpha, fare, cost, income (fare - cost, as metrics.csv), weather (-1 off the
            weather env, else 0 sunny, 1 rainy, 2 snowy), start), in the dtypes ``load_run``
            gives a CLI run's; ``to_pandas()`` makes a DataFrame.
        evaluation: the exact evaluation of the greedy policy (optimum, exact_return, gap,
            num_starts, num_optimal, optimal; on stochastic envs also the sampled mean return of
            1,000 episodes); on the weather env also its exact expected metered net income
            (``income_per_episode``, dollars), ``trips_per_episode``, ``steps_per_episode``,
            ``net_per_100_steps`` and ``by_weather`` (return and income per trip by the starting
            weather), within the 200-step time limit.
        income: the fare meter's totals over the training episodes, as summary.json's ``income``
            (steps, trips, unpaid_trips, fare, cost, net, net_per_trip, net_per_100_steps, and
            ``by_weather`` on the weather env), in dollars.
        first_optimal_episode / steps_to_optimal: when the greedy policy first became exactly
            optimal from every start (deterministic envs; -1 if never).
    """

    def __init__(self, d: dict[str, Any]):
        self.__dict__.update(d)

    def to_pandas(self):
        """The metrics as a pandas DataFrame (pandas must be importable)."""
        import pandas as pd

        return pd.DataFrame(self.metrics)

    def __repr__(self) -> str:
        e = self.evaluation
        return (f"<TrainResult {self.algo}: {len(self.metrics['episode'])} episodes, exact return "
                f"{e['exact_return']:.4f} of {e['optimum']:.4f}, optimal from {e['num_optimal']} of {e['num_starts']} starts>")


def train(algo: str = "sarsa", env=None, episodes: int | None = None, seed: int = 0, preset: str = "tuned",
          agent_seed: int | None = None, callback: Callable[[int, float, int], bool | None] | None = None,
          **params) -> TrainResult:
    """Trains ``algo`` (a registered name: ``smarttaxi.algorithms()``) as ``smart-taxi train`` does.

    The preset (``"tuned"`` or ``"paper"``) gives every setting; ``episodes`` and keyword
    parameters (``alpha``, ``epsilon``, ``epsilon_decay``, ``epsilon_min``, ``gamma``,
    ``initial_q``, ``planning_steps``, ``lambda_``, ``kappa``, ``explore``, ``exploit``,
    ``model``, ``step_cap``, ``start_order``, or the algorithm's own) override it, as the CLI's
    flags do and in their order: a number for ``alpha`` or ``epsilon`` keeps the preset's
    schedule and sets its start (``epsilon=0.5`` on the paper preset still decays, as
    ``--epsilon 0.5``); a dict is a whole schedule with config.toml's keys, e.g.
    ``epsilon={"kind": "linear", "start": 1.0, "floor": 0.05, "episodes": 200}``. A setting the
    algorithm does not read is a ValueError, as on the CLI (``planning_steps`` for q-learning;
    ``smarttaxi.algorithms()`` lists what each reads). ``seed`` seeds the env's first reset and, unless
    ``agent_seed`` is given, the agent. The same config and seeds give the CLI's results bit for
    bit. ``callback(episode, ret, steps)`` is called after each episode; returning False stops.
    Ctrl-C stops at the episode boundary and raises KeyboardInterrupt. The GIL is released while
    training.

    ``env``: None (Taxi-v3), a ``TaxiEnv`` or a ``WeatherTaxiEnv`` (wrapped or not): its settings
    are the run's env (``smart-taxi train --weather`` / ``--weather-blind``, ``--weather-fixed``,
    ``--reward income`` and the ``[weather]`` / ``[fare]`` tables of ``--config``), with the time
    limit of its ``TimeLimit`` wrapper (``make(..., max_episode_steps=50)``: ``--max-steps 50``),
    else the CLI's 200 steps.
    """
    seed = _seed_value(seed, "seed")
    agent_seed = None if agent_seed is None else _seed_value(agent_seed, "agent_seed")
    return TrainResult(_core.train(algo, preset, _env_spec(env), episodes, seed, agent_seed, params, callback))


def solve(env=None) -> dict[str, Any]:
    """Value iteration on the env's table (undiscounted; on rainy, fickle and weather envs within
    the 200-step time limit): ``{"v": V*, "policy": optimal actions, "optimum": mean over the
    starts}``. On a weather-blind ``WeatherTaxiEnv`` this is the optimum with the weather seen
    (1,500 states), the bound a blind policy is measured against. On a fickle env ``v`` and
    ``policy`` have 1,000 entries: the 500 observations with the passenger's change of mind
    settled, then the same with it pending (Gymnasium's ``P`` has no change of mind; the optimum
    is that of the table of both, docs/agents.md); ``policy[:500]`` is a policy of the env."""
    return _core.solve(_env_spec(env))


def evaluate(q_or_policy, env=None) -> dict[str, Any]:
    """The exact evaluation of a policy (shape (S,), S = the env's observations: 500, or 1,500 on
    the weather env) or of the greedy policy of a Q-table (shape (S, 6), lowest-index argmax): the
    exact mean return against the optimum, and how many of the 300 starts it is optimal from
    (deterministic envs), or its exact expected return (stochastic). On a ``WeatherTaxiEnv`` also
    the exact expected metered income per episode and the other figures of ``TrainResult.evaluation``."""
    a = np.asarray(q_or_policy)
    if a.ndim == 2:
        if a.shape[1] != 6:
            raise ValueError(f"a Q-table has one column per action: shape (S, 6), got {a.shape}")
        if np.issubdtype(a.dtype, np.floating) and np.isnan(a).any():
            # np.argmax takes a NaN for the maximum: the "greedy" policy would be NaN's position.
            row, col = (int(i) for i in np.argwhere(np.isnan(a))[0])
            raise ValueError(f"q[{row}, {col}] is NaN: a Q-table's values are numbers (-inf marks an action never taken)")
        a = np.argmax(a, axis=1)
    if not np.issubdtype(a.dtype, np.integer):
        raise TypeError("a policy holds integer actions; pass a Q-table of shape (S, 6) or a policy of shape (S,)")
    if a.ndim == 1 and a.size and (a.min() < 0 or a.max() > 5):
        bad = int(np.flatnonzero((a < 0) | (a > 5))[0])
        raise ValueError(f"policy[{bad}] = {a[bad]}: an action is 0..5")
    return _core.evaluate(a.astype(np.int64), _env_spec(env))


def algorithms() -> list[dict[str, Any]]:
    """The registered algorithms: name, description, kind (learning agent, planner, heuristic),
    available, and params (the registry's parameters: name, help, default, range as help texts
    show it, own, and min/max and whole (a whole number) for the algorithm's own parameters). The deep agents (dqn,
    double-dqn) are a plugin: this call loads it (libtorch: about 0.4 s, once per process); where
    it cannot be loaded they are listed with ``available`` False, ``unavailable_because`` saying
    why, and no params."""
    return _core.algorithms()


class Run:
    """A run folder the CLI wrote (``smarttaxi.load_run``)."""

    def __init__(self, path: pathlib.Path):
        self.path = path
        self.config = _read_config(path / "config.toml")
        self.summary = _read_json(path / "summary.json") if (path / "summary.json").exists() else None
        self.metrics = _metrics_typed(_read_columns(path / "metrics.csv"))
        if (path / "q_table.npy").exists():  # written since 2026-12-25: the same table, bit for bit
            try:
                self.q_table = np.load(path / "q_table.npy", allow_pickle=False)
            except ValueError as e:  # NumPy's words for a damaged file name pickles
                raise ValueError(f"{path / 'q_table.npy'} is not a NumPy array file the CLI wrote (damaged?): {e}") from None
        else:
            q = _read_columns(path / "q_table.csv")
            self.q_table = np.stack([q[f"q{a}"] for a in range(6)], axis=1)
        self.policy = _read_columns(path / "policy.csv")["action"].astype(np.int64) if (path / "policy.csv").exists() else None
        # One row per state in both (a table cut short was read as a smaller one).
        states = len(self.policy) if self.policy is not None else None
        if self.q_table.ndim != 2 or self.q_table.shape[1] != 6 or (states is not None and self.q_table.shape[0] != states):
            raise ValueError(f"{path}: the Q table has shape {self.q_table.shape}, expected ({states or 'S'}, 6): damaged")
        self.trips = _read_columns(path / "trips.csv") if (path / "trips.csv").exists() else None

    def __repr__(self) -> str:
        return f"<smarttaxi.Run {self.path}>"


# The tables of a run folder's config.toml (the CLI writes every one: run_config.cpp's to_toml).
_CONFIG_TABLES = ("env", "agent", "train", "fare", "weather")


def _read_config(path: pathlib.Path) -> dict[str, Any]:
    """config.toml as a dict; a ValueError naming the file where it is not one the CLI wrote
    whole (binary, malformed, cut short: the CLI refuses each)."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{path} is not a config.toml the CLI wrote (damaged?): {e}") from None
    for table in _CONFIG_TABLES:
        if not isinstance(doc.get(table), dict):
            raise ValueError(f"{path}: no [{table}] table: a run folder's config.toml holds every table "
                             "(this one is cut short or edited)")
    return doc


def _read_json(path: pathlib.Path) -> Any:
    """A JSON file of the run; a ValueError naming it where it is damaged."""
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not a JSON file the CLI wrote whole (damaged?): {e}") from None


def _read_columns(path: pathlib.Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path} is empty: not a file the CLI wrote whole (no header)")
    header, body = rows[0], rows[1:]
    for n, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise ValueError(f"{path}: line {n} has {len(r)} fields, the header {len(header)}: damaged")
    out = {}
    for i, name in enumerate(header):
        col = [r[i] for r in body]
        if name == "greedy_exact":  # the exact learning curve: NaN where it was not computed
            out[name] = np.array([float(x) if x else np.nan for x in col], dtype=np.float64)
            continue
        try:
            out[name] = np.array([int(x) for x in col], dtype=np.int64)
        except ValueError:
            try:
                out[name] = np.array([float(x) for x in col], dtype=np.float64)
            except ValueError:
                out[name] = np.array(col, dtype=object)
    return out


# The columns metrics.csv shares with TrainResult.metrics, in TrainResult's dtypes, so that a run
# read back compares with one trained here (np.array_equal, dtype included).
_METRIC_DTYPES = {"return": np.float64, "steps": np.int32, "penalties": np.int32, "success": np.bool_,
                  "truncated": np.bool_, "start": np.uint32}
_WEATHER_IDS = {"": -1, "sunny": 0, "rainy": 1, "snowy": 2}


def _metrics_typed(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    for name, dtype in _METRIC_DTYPES.items():
        if name in cols:
            cols[name] = cols[name].astype(dtype)
    if "weather" in cols:  # the CSV's names (empty off the weather env) as TrainResult's ids
        w = cols["weather"]
        cols["weather"] = np.array([_WEATHER_IDS[str(x)] if w.dtype == object else -1 for x in w], dtype=np.int32)
    return cols


def load_run(path) -> Run:
    """Reads a run folder ``smart-taxi train`` wrote: ``config`` (dict from config.toml),
    ``summary`` (summary.json), ``metrics`` (columns of metrics.csv as arrays), ``q_table``
    (500 x 6, -inf where masked: q_table.npy, or q_table.csv in older runs), ``policy`` and ``trips`` (the ledger)."""
    p = pathlib.Path(path)
    if not (p / "config.toml").exists():
        raise FileNotFoundError(f"{p} is not a run folder (no config.toml)")
    return Run(p)
