"""smarttaxi.VectorTaxiEnv: N Taxi envs in lockstep, equal to Gymnasium's SyncVectorEnv."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._base import GymnasiumEnvStandIn, check_flag
from ._spaces import HAVE_GYMNASIUM, Discrete, MultiDiscrete

if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
    import gymnasium
    from gymnasium.vector import AutoresetMode

    _VectorBase = gymnasium.vector.VectorEnv
else:
    AutoresetMode = None

    class _VectorBase(GymnasiumEnvStandIn):
        """What ``gymnasium.vector.VectorEnv`` gives (vector/vector_env.py), for machines without
        Gymnasium: the stand-in env's context manager and wrapper attributes, ``unwrapped`` and
        ``render`` (None: these envs have no render mode)."""

        @property
        def unwrapped(self):
            return self

        def render(self):
            return None

# Gymnasium's AutoresetMode values (what SyncVectorEnv takes as strings) and this package's names.
_MODES = {"NextStep": "next_step", "SameStep": "same_step", "Disabled": "disabled",
          "next_step": "next_step", "same_step": "same_step", "disabled": "disabled"}
_GYM_VALUES = {"next_step": "NextStep", "same_step": "SameStep", "disabled": "Disabled"}


def _mode_name(mode) -> str:
    if AutoresetMode is not None and isinstance(mode, AutoresetMode):
        return _MODES[mode.value]
    if isinstance(mode, str) and mode in _MODES:
        return _MODES[mode]
    raise ValueError(f"autoreset_mode must be an AutoresetMode, 'NextStep', 'SameStep' or 'Disabled' (or 'next_step', "
                     f"'same_step', 'disabled'), got {mode!r}")


class _CoreVectorEnv(_VectorBase):
    """What both vector envs share: spaces and metadata, and reset/step/pickling through
    ``self._core`` (a C++ VectorCore or VectorWeatherCore) and ``self._args``."""

    def _set_spaces(self, num_envs: int, mode: str, n_obs: int) -> None:
        self.num_envs = num_envs
        # As SyncVectorEnv's: the AutoresetMode where Gymnasium is installed (without it, the name).
        self.autoreset_mode = AutoresetMode(_GYM_VALUES[mode]) if AutoresetMode is not None else mode
        self.single_observation_space = Discrete(n_obs)
        self.single_action_space = Discrete(6)
        self.observation_space = MultiDiscrete(np.full(num_envs, n_obs))
        self.action_space = MultiDiscrete(np.full(num_envs, 6))
        self.metadata = {"autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.closed = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Resets every sub-env (or those of ``options["reset_mask"]``): ``(obs, infos)``."""
        mask = None
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
        return self._core.reset(seed, mask)

    def step(self, actions):
        """Steps every sub-env with its action: ``(obs, rewards, terminations, truncations, infos)``."""
        return self._core.step(actions)

    def close(self, **kwargs):
        self.closed = True

    def __getstate__(self):
        return {"args": self._args, "core": self._core.get_state()}

    def __setstate__(self, state):
        self.__init__(**state["args"])
        self._core.set_state(state["core"])


MAX_ENVS = 1 << 24  # 16.8M sub-envs; above, a mistake (10**12 reached pybind11's argument dump)


def _check_num_envs(num_envs) -> None:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
        raise TypeError(f"num_envs must be an int, got {type(num_envs).__name__}")
    if not 1 <= int(num_envs) <= MAX_ENVS:
        raise ValueError(f"num_envs must be in [1, 2^24], got {int(num_envs)}")


class VectorTaxiEnv(_CoreVectorEnv):
    """``num_envs`` Taxi envs stepped together in C++ (the GIL released), equal step for step to
    ``gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("Taxi-v3", ...)] * num_envs,
    autoreset_mode=...)``.

    ``reset(seed=s)`` seeds sub-env i with ``s + i`` (or takes a list of seeds); observations
    are an int64 array, rewards float64, terminations and truncations bool, and ``infos`` is
    Gymnasium's vector info dict: ``prob`` (float64), ``action_mask`` (int8, shape (N, 6)) and
    their ``_prob`` / ``_action_mask`` masks; with ``same_step`` also ``final_obs`` and
    ``final_info`` for the sub-envs that ended. ``max_episode_steps`` is the TimeLimit that
    ``gymnasium.make`` adds (0 = none).

    Autoreset modes (Gymnasium 1.x): ``next_step`` (default) resets a finished sub-env on the
    following ``step`` (its action ignored, reward 0); ``same_step`` resets it in the step that
    ended it and returns the reset observation; ``disabled`` leaves it to you:
    ``reset(options={"reset_mask": mask})``. ``autoreset_mode`` takes Gymnasium's
    ``AutoresetMode`` or its values (``"NextStep"``, ...) as well; the attribute is the
    ``AutoresetMode`` where Gymnasium is installed, else the name.
    """

    def __init__(
        self,
        num_envs: int,
        version: str = "v3",
        is_rainy: bool = False,
        fickle_passenger: bool = False,
        autoreset_mode="next_step",
        max_episode_steps: int = 200,
        rainy_probability: float = 0.8,
        fickle_probability: float = 0.3,
    ):
        _check_num_envs(num_envs)
        mode = _mode_name(autoreset_mode)
        is_rainy = check_flag("is_rainy", is_rainy)
        fickle_passenger = check_flag("fickle_passenger", fickle_passenger)
        self._args = dict(
            num_envs=int(num_envs),
            version=version,
            is_rainy=is_rainy,
            fickle_passenger=fickle_passenger,
            autoreset_mode=mode,
            max_episode_steps=int(max_episode_steps),
            rainy_probability=float(rainy_probability),
            fickle_probability=float(fickle_probability),
        )
        self._core = _core.VectorCore(
            int(num_envs), version, is_rainy, fickle_passenger, float(rainy_probability),
            float(fickle_probability), mode, int(max_episode_steps),
        )
        self._set_spaces(int(num_envs), mode, 500)


    def __repr__(self) -> str:
        return f"<smarttaxi.VectorTaxiEnv num_envs={self.num_envs} {self._args['version']} {self._args['autoreset_mode']}>"


class VectorWeatherTaxiEnv(_CoreVectorEnv):
    """``num_envs`` weather envs (``smarttaxi.WeatherTaxiEnv``) stepped together in C++ (the GIL
    released), equal step for step to ``gymnasium.vector.SyncVectorEnv([lambda:
    gymnasium.make("smarttaxi/WeatherTaxi-v0", **kwargs)] * num_envs, autoreset_mode=...)``.

    The keyword arguments are ``WeatherTaxiEnv``'s (weather, weather_change, reward,
    weather_blind, the tariff); ``autoreset_mode``, ``max_episode_steps`` and seeding as
    ``VectorTaxiEnv``. Observations int64 (0..1499, or 0..499 weather-blind), rewards float64,
    and ``infos`` holds ``prob``, ``action_mask``, ``weather`` (int64), ``fare`` and ``income``
    (float64, dollars) with their ``_`` masks; with ``same_step`` also ``final_obs`` and
    ``final_info``. Pickling keeps every sub-env's generator and open trip.
    """

    def __init__(self, num_envs: int, autoreset_mode="next_step", max_episode_steps: int = 200, **kwargs):
        _check_num_envs(num_envs)
        from .weather import WeatherTaxiEnv

        if kwargs.pop("render_mode", None) is not None:  # (None: as gymnasium.make_vec passes it)
            raise ValueError("VectorWeatherTaxiEnv does not render: render_mode must be None (render a WeatherTaxiEnv)")
        settings = WeatherTaxiEnv(**kwargs)._settings  # the same checks and messages
        mode = _mode_name(autoreset_mode)
        self._args = dict(num_envs=int(num_envs), autoreset_mode=mode, max_episode_steps=int(max_episode_steps), **settings)
        self._core = _core.VectorWeatherCore(int(num_envs), settings, mode, int(max_episode_steps))
        self._set_spaces(int(num_envs), mode, 500 if settings["weather_blind"] else 1500)


    def __repr__(self) -> str:
        return f"<smarttaxi.VectorWeatherTaxiEnv num_envs={self.num_envs} {self._args['weather']} {self._args['autoreset_mode']}>"
