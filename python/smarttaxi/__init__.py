"""Smart Taxi: Gymnasium's Taxi in C++, exact step for step and seed for seed, with NumPy out.

* ``smarttaxi.TaxiEnv``: a drop-in for ``gymnasium.envs.toy_text.taxi.TaxiEnv`` (v3 and v4).
* ``smarttaxi.VectorTaxiEnv``: N envs in lockstep, equal to Gymnasium's ``SyncVectorEnv``.
* ``smarttaxi.make("Taxi-v3", ...)``: the env with the 200-step TimeLimit, as ``gymnasium.make``.
* With Gymnasium installed, ``import smarttaxi`` registers ``"smarttaxi/Taxi-v3"`` and
  ``"smarttaxi/Taxi-v4"`` (200-step TimeLimit), so ``gymnasium.make("smarttaxi/Taxi-v3")`` works.
  Without it the package works alone, with its own ``Discrete`` spaces.
"""

from ._spaces import HAVE_GYMNASIUM
from .env import ResetNeeded, TaxiEnv
from .vector import VectorTaxiEnv
from .wrappers import TimeLimit, make

__all__ = ["TaxiEnv", "VectorTaxiEnv", "TimeLimit", "make", "ResetNeeded", "HAVE_GYMNASIUM"]
__version__ = "0.1.0"

if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
    import gymnasium as _gymnasium

    for _version in ("v3", "v4"):
        _id = f"smarttaxi/Taxi-{_version}"
        if _id not in _gymnasium.registry:
            _gymnasium.register(
                id=_id,
                entry_point="smarttaxi.env:TaxiEnv",
                max_episode_steps=200,
                reward_threshold=8,
                kwargs={"version": _version},
            )
