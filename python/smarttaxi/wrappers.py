"""What ``gymnasium.make`` adds, for machines without Gymnasium: ``make`` and ``TimeLimit``."""

from __future__ import annotations

from ._spaces import HAVE_GYMNASIUM
from .env import ResetNeeded, TaxiEnv
from .weather import WeatherTaxiEnv


class TimeLimit:
    """Gymnasium's ``TimeLimit`` wrapper (``truncated`` once ``max_episode_steps`` steps have been
    taken since the last reset), with ``OrderEnforcing``'s check that ``reset`` comes first.
    Attributes not found here are looked up on the wrapped env; ``unwrapped`` is the env."""

    def __init__(self, env, max_episode_steps: int):
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.env = env
        self._max_episode_steps = int(max_episode_steps)
        self._elapsed_steps = None

    def reset(self, *, seed=None, options=None):
        self._elapsed_steps = 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        if self._elapsed_steps is None:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._elapsed_steps += 1
        if self._elapsed_steps >= self._max_episode_steps:
            truncated = True
        return obs, reward, terminated, truncated, info

    def render(self):
        return self.env.render()

    def close(self):
        return self.env.close()

    @property
    def unwrapped(self):
        return self.env.unwrapped

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def __repr__(self) -> str:
        return f"<TimeLimit{self.env!r}>"


def make(env_id: str = "Taxi-v3", max_episode_steps: int | None = 200, **kwargs):
    """``gymnasium.make`` for this package's envs: ``"Taxi-v3"`` / ``"Taxi-v4"`` (keyword
    arguments as ``TaxiEnv``'s) and ``"WeatherTaxi-v0"`` (as ``WeatherTaxiEnv``'s), also spelled
    ``"smarttaxi/Taxi-v3"``, wrapped in the 200-step ``TimeLimit``. With Gymnasium installed this
    is ``gymnasium.make("smarttaxi/...", ...)`` (its wrappers, env checker included); without,
    ``TimeLimit(TaxiEnv(...))``."""
    name = env_id.split("/")[-1]
    if name not in ("Taxi-v3", "Taxi-v4", "WeatherTaxi-v0"):
        raise ValueError(f"unknown env id {env_id!r}: expected 'Taxi-v3', 'Taxi-v4' or 'WeatherTaxi-v0'")
    if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
        import gymnasium

        return gymnasium.make(f"smarttaxi/{name}", max_episode_steps=max_episode_steps, **kwargs)
    env = WeatherTaxiEnv(**kwargs) if name == "WeatherTaxi-v0" else TaxiEnv(version=name[-2:], **kwargs)
    return TimeLimit(env, max_episode_steps) if max_episode_steps else env
