"""What ``gymnasium.make`` adds, for machines without Gymnasium: ``make`` and ``TimeLimit``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ._base import GymnasiumEnvStandIn
from ._spaces import HAVE_GYMNASIUM
from .env import ResetNeeded, TaxiEnv
from .weather import WeatherTaxiEnv


@dataclass
class EnvSpec:
    """What ``gymnasium.envs.registration.EnvSpec`` holds of an env ``make`` made (no Gymnasium
    installed): its id, entry point, reward threshold, time limit and keyword arguments."""

    id: str
    entry_point: str
    reward_threshold: float | None = None
    max_episode_steps: int | None = None
    kwargs: dict[str, Any] = field(default_factory=dict)


class TimeLimit(GymnasiumEnvStandIn):
    """Gymnasium's ``TimeLimit`` wrapper (``truncated`` once ``max_episode_steps`` steps have been
    taken since the last reset), with ``OrderEnforcing``'s check that ``reset`` comes first.
    As Gymnasium's wrappers, it passes on the spaces, ``metadata``, ``render_mode``,
    ``np_random`` and ``np_random_seed`` only; the env's own attributes (``P``, ``s``,
    ``decode``) are ``env.unwrapped``'s or ``env.get_wrapper_attr(name)``, so code written
    against it runs the same with Gymnasium installed."""

    spec: EnvSpec | None = None

    def __init__(self, env, max_episode_steps: int):
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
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
        if self._elapsed_steps is None:  # OrderEnforcing's render check
            raise ResetNeeded("Cannot call `env.render()` before calling `env.reset()`")
        return self.env.render()

    def close(self):
        return self.env.close()


    @property
    def unwrapped(self):
        return self.env.unwrapped

    @property
    def np_random(self):
        return self.env.np_random

    @np_random.setter
    def np_random(self, value) -> None:
        # As Gymnasium's Wrapper: the env's generator is set (it landed on the wrapper, and the
        # env's resets went on with their own).
        self.env.np_random = value

    _PASSED_ON = frozenset({"action_space", "observation_space", "metadata", "render_mode", "np_random_seed"})

    def __getattr__(self, name):
        if name in TimeLimit._PASSED_ON:
            return getattr(self.env, name)
        raise AttributeError(f"'TimeLimit' object has no attribute {name!r} (the env's: env.unwrapped.{name} or "
                             f"env.get_wrapper_attr({name!r}), as with Gymnasium's wrappers)")

    # Gymnasium's Wrapper methods: this wrapper's attribute, else the env's.
    def has_wrapper_attr(self, name: str) -> bool:
        return hasattr(self, name) or self.env.has_wrapper_attr(name)

    def get_wrapper_attr(self, name: str):
        if hasattr(self, name):
            return getattr(self, name)
        try:
            return self.env.get_wrapper_attr(name)
        except AttributeError as e:
            raise AttributeError(f"wrapper TimeLimit has no attribute {name!r}") from e

    def set_wrapper_attr(self, name: str, value, *, force: bool = True) -> bool:
        if hasattr(self, name):
            setattr(self, name, value)
            return True
        if self.env.set_wrapper_attr(name, value, force=False):
            return True
        if force:
            setattr(self, name, value)
        return force

    def __repr__(self) -> str:
        return f"<TimeLimit{self.env!r}>"


# The envs of make, as __init__.py registers them with Gymnasium (id smarttaxi/NAME): entry point,
# reward threshold, keyword arguments; every one with Taxi's 200-step TimeLimit.
TIME_LIMIT = 200
SPECS = {
    "Taxi-v3": ("smarttaxi.env:TaxiEnv", 8, {"version": "v3"}),
    "Taxi-v4": ("smarttaxi.env:TaxiEnv", 8, {"version": "v4"}),
    "WeatherTaxi-v0": ("smarttaxi.weather:WeatherTaxiEnv", None, {}),
}


def make(env_id: str = "Taxi-v3", max_episode_steps: int | None = None, **kwargs):
    """``gymnasium.make`` for this package's envs: ``"Taxi-v3"`` / ``"Taxi-v4"`` (keyword
    arguments as ``TaxiEnv``'s) and ``"WeatherTaxi-v0"`` (as ``WeatherTaxiEnv``'s), also spelled
    ``"smarttaxi/Taxi-v3"``, wrapped in the ``TimeLimit`` as Gymnasium's ``make`` wraps them:
    ``max_episode_steps`` None is the registered 200 steps, -1 no time limit, another value
    that limit (>= 1). With Gymnasium installed this is ``gymnasium.make("smarttaxi/...", ...)``
    (its wrappers, env checker included); without, ``TimeLimit(TaxiEnv(...))`` with a ``spec``,
    whose ``render`` before ``reset`` raises ResetNeeded as Gymnasium's OrderEnforcing does
    (Gymnasium's own keywords ``disable_env_checker`` and ``disable_render_order_enforcing``
    are taken; there is no checker to disable)."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a string such as 'Taxi-v3', got {type(env_id).__name__} {env_id!r}")
    namespace, _, name = env_id.rpartition("/")
    if name not in SPECS or namespace not in ("", "smarttaxi"):
        raise ValueError(f"unknown env id {env_id!r}: expected 'Taxi-v3', 'Taxi-v4' or 'WeatherTaxi-v0' (or "
                         "'smarttaxi/Taxi-v3' and so on; Gymnasium's own 'Taxi-v3' is gymnasium.make's)")
    if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
        import gymnasium

        return gymnasium.make(f"smarttaxi/{name}", max_episode_steps=max_episode_steps, **kwargs)
    kwargs.pop("disable_env_checker", None)
    unordered = bool(kwargs.pop("disable_render_order_enforcing", False))
    entry, threshold, fixed = SPECS[name]
    env = WeatherTaxiEnv(**kwargs) if name == "WeatherTaxi-v0" else TaxiEnv(**{**fixed, **kwargs})
    if max_episode_steps == -1:
        return env
    limit = TIME_LIMIT if max_episode_steps is None else max_episode_steps
    wrapped = TimeLimit(env, limit)
    if unordered:
        wrapped.render = env.render
    wrapped.spec = EnvSpec(f"smarttaxi/{name}", entry, threshold, limit, {**fixed, **kwargs})
    return wrapped
