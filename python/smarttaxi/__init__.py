"""Smart Taxi: Gymnasium's Taxi in C++, exact step for step and seed for seed, with NumPy out.

* ``smarttaxi.TaxiEnv``: a drop-in for ``gymnasium.envs.toy_text.taxi.TaxiEnv`` (v3 and v4).
* ``smarttaxi.WeatherTaxiEnv``: the weather env (1,500 states: weather x taxi), fare meter and
  income reward, with the same conventions; ``smarttaxi.VectorWeatherTaxiEnv`` steps N of them.
* ``smarttaxi.VectorTaxiEnv``: N envs in lockstep, equal to Gymnasium's ``SyncVectorEnv``.
* ``smarttaxi.make("Taxi-v3", ...)``: the env with the 200-step TimeLimit, as ``gymnasium.make``.
* ``smarttaxi.train(algo=..., env=..., episodes=..., seed=...)``, ``solve(env)``, ``evaluate(q, env)``,
  ``load_run("runs/NAME")``: the core's training path and exact evaluation, NumPy arrays out.
* With Gymnasium installed, ``import smarttaxi`` registers ``"smarttaxi/Taxi-v3"`` and
  ``"smarttaxi/Taxi-v4"`` and ``"smarttaxi/WeatherTaxi-v0"`` (200-step TimeLimit), so ``gymnasium.make("smarttaxi/Taxi-v3")`` works.
  Without it the package works alone, with its own ``Discrete`` spaces.
"""

from ._spaces import HAVE_GYMNASIUM
from .env import ResetNeeded, TaxiEnv
from .vector import VectorTaxiEnv, VectorWeatherTaxiEnv
from .weather import TARIFF_DEFAULTS, WEATHERS, WeatherTaxiEnv
from .wrappers import TimeLimit, make
from .training import TrainResult, algorithms, evaluate, load_run, solve, train

__all__ = ["TaxiEnv", "WeatherTaxiEnv", "WEATHERS", "TARIFF_DEFAULTS", "VectorTaxiEnv", "VectorWeatherTaxiEnv", "TimeLimit", "make", "ResetNeeded", "HAVE_GYMNASIUM", "train", "solve",
           "evaluate", "load_run", "algorithms", "TrainResult"]
__version__ = "0.1.0"

if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
    import gymnasium as _gymnasium

    from .wrappers import SPECS as _SPECS, TIME_LIMIT as _TIME_LIMIT

    for _name, (_entry, _threshold, _kwargs) in _SPECS.items():
        if f"smarttaxi/{_name}" not in _gymnasium.registry:
            _gymnasium.register(id=f"smarttaxi/{_name}", entry_point=_entry, max_episode_steps=_TIME_LIMIT,
                                reward_threshold=_threshold, kwargs=dict(_kwargs))
