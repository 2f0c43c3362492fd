"""smarttaxi.WeatherTaxiEnv: the weather env (weather in the state, a fare meter, income rewards),
stepped in C++ with Gymnasium's conventions. See docs/fares-and-weather.md for the model."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._base import CoreEnv, check_flag
from ._spaces import Discrete


#: The weathers in the order of the state (state = weather * 500 + taxi state) and of info["weather"].
WEATHERS = ("sunny", "rainy", "snowy")

#: The tariff's defaults in dollars (the C++ ``Tariff``: New York City's metered yellow-cab fare
#: of December 2022, a weather surcharge of our own, operating cost and the illegal-action fine).
TARIFF_DEFAULTS = {
    "flag_drop": 3.00,
    "per_cell": 0.70,
    "per_idle_step": 0.70,
    "surcharge_rainy": 1.00,
    "surcharge_snowy": 2.50,
    "tip_share": 0.0,
    "cost_per_move": 0.05,
    "illegal_fine": 10.00,
}


def _choice(name: str, value, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        names = ", ".join(repr(a) for a in allowed[:-1]) + f" or {allowed[-1]!r}"
        raise ValueError(f"{name} must be {names}, got {value!r}")
    return value


def _amount(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number of dollars, got {type(value).__name__}")
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite, non-negative amount of dollars, got {value!r}")
    return v


class WeatherTaxiEnv(CoreEnv):
    """The weather env of Smart Taxi with Gymnasium's API: Taxi in sun, rain and snow, with a
    fare meter and an optional money reward (``docs/fares-and-weather.md``). Step for step the
    C++ ``WeatherEnv`` that ``smart-taxi rollout --weather`` and ``smart-taxi train --weather``
    run, seed for seed.

    Observation: ``Discrete(1500)``, the C++ state ``weather * 500 + taxi_state`` with the
    weather 0 sunny, 1 rainy, 2 snowy and the taxi state as Taxi's ``encode(row, col, pass,
    dest)``; ``encode(row, col, pass_loc, dest_idx, weather)`` and ``decode(s) -> (row, col,
    pass_loc, dest_idx, weather)``. With ``weather_blind=True`` the observation is the taxi
    state alone, ``Discrete(500)`` (same dynamics and draws: the weather is hidden, not gone), and
    ``encode``/``decode`` take and give four values.

    The weather follows a Markov chain (sun lasts 50 steps on average, rain and snow 25) and sets
    the roads (a move goes where intended with probability 1.0 / 0.8 / 0.6, else slips sideways
    as in Taxi-v4; snow closes the street east of cell (2, 1)), the passenger's fickleness (a
    destination change per move with probability 0 / 0.02 / 0.05), a drop-off bonus (+0 / +2 /
    +5 on Gymnasium's +20) and the fare's weather surcharge.

    Args:
        render_mode: None, ``"ansi"`` (Taxi's text on the weather's map, then a ``Weather:``
            line) or ``"rgb_array"`` (H x W x 3 uint8).
        weather: ``"changing"`` (the chain, the default) or ``"sunny"``, ``"rainy"``,
            ``"snowy"`` (always that weather; ``smart-taxi --weather-fixed``).
        weather_change: ``"step"`` (one step of the chain after every env step, default) or
            ``"episode"`` (drawn at each reset, constant within the episode).
        reward: ``"gym"`` (Gymnasium's rewards plus the weather's drop-off bonus; ints) or
            ``"income"`` (money in dollars, floats: the upfront shortest-route fare paid as the
            passenger nears the destination, flag drop and surcharge at the drop-off, minus
            ``cost_per_move`` per move and ``illegal_fine`` per illegal pickup or drop-off).
        weather_blind: observe the taxi state only (``smart-taxi train --weather-blind``).
        flag_drop, per_cell, per_idle_step, surcharge_rainy, surcharge_snowy, tip_share,
            cost_per_move, illegal_fine: the tariff in dollars (whole cents), defaults
            ``TARIFF_DEFAULTS`` (the C++ defaults; ``smart-taxi fare --help``).

    ``reset(seed=None, options=None) -> (obs, info)`` and ``step(action) -> (obs, reward,
    terminated, truncated, info)`` as Gymnasium's Taxi, with Python types (obs int, reward int
    or float as above, flags bool). ``info``: ``prob`` (float), ``action_mask`` (int8 of 6: the
    moves the current weather's map allows), ``weather`` (int 0..2 of the new state: the
    weather-blind view still tells it here), ``fare`` (dollars the meter charged on this step:
    the metered fare, non-zero only at a successful drop-off) and ``income`` (that fare minus
    this step's operating cost), as the ``fare`` and ``income`` columns of ``smart-taxi rollout``.
    Like Gymnasium's unwrapped envs it has no time limit: ``smarttaxi.make("WeatherTaxi-v0")``
    (or ``gymnasium.make("smarttaxi/WeatherTaxi-v0")``) adds the 200-step TimeLimit the CLI uses.

    Bad values raise ``ValueError`` (``TypeError`` for a wrong type) naming the argument; a step
    before reset raises ``smarttaxi.ResetNeeded``.

    Example:
        >>> import smarttaxi
        >>> env = smarttaxi.WeatherTaxiEnv(reward="income")
        >>> obs, info = env.reset(seed=7)
        >>> row, col, pass_loc, dest, weather = env.decode(obs)
        >>> obs, reward, terminated, truncated, info = env.step(4)
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        weather: str = "changing",
        weather_change: str = "step",
        reward: str = "gym",
        weather_blind: bool = False,
        flag_drop: float = TARIFF_DEFAULTS["flag_drop"],
        per_cell: float = TARIFF_DEFAULTS["per_cell"],
        per_idle_step: float = TARIFF_DEFAULTS["per_idle_step"],
        surcharge_rainy: float = TARIFF_DEFAULTS["surcharge_rainy"],
        surcharge_snowy: float = TARIFF_DEFAULTS["surcharge_snowy"],
        tip_share: float = TARIFF_DEFAULTS["tip_share"],
        cost_per_move: float = TARIFF_DEFAULTS["cost_per_move"],
        illegal_fine: float = TARIFF_DEFAULTS["illegal_fine"],
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None, 'ansi' or 'rgb_array', got {render_mode!r}")
        settings: dict[str, Any] = {
            "weather": _choice("weather", weather, ("changing",) + WEATHERS),
            "weather_change": _choice("weather_change", weather_change, ("step", "episode")),
            "reward": _choice("reward", reward, ("gym", "income")),
            "weather_blind": check_flag("weather_blind", weather_blind),
        }
        tariff = dict(flag_drop=flag_drop, per_cell=per_cell, per_idle_step=per_idle_step,
                      surcharge_rainy=surcharge_rainy, surcharge_snowy=surcharge_snowy, cost_per_move=cost_per_move,
                      illegal_fine=illegal_fine)
        for k, v in tariff.items():
            settings[k] = _amount(k, v)
        if isinstance(tip_share, bool) or not isinstance(tip_share, (int, float, np.integer, np.floating)):
            raise TypeError(f"tip_share must be a number in [0, 1], got {type(tip_share).__name__}")
        if not 0.0 <= float(tip_share) <= 1.0:
            raise ValueError(f"tip_share must be in [0, 1], got {tip_share!r}")
        settings["tip_share"] = float(tip_share)
        self._settings = settings
        self._core = _core.WeatherCore(settings, 0)
        self.render_mode = render_mode
        self.weather_mode = settings["weather"]
        self.weather_change = settings["weather_change"]
        self.reward_mode = settings["reward"]
        self.weather_blind = settings["weather_blind"]
        self.tariff = {k: settings[k] for k in TARIFF_DEFAULTS}
        self.observation_space = Discrete(500 if self.weather_blind else 1500)
        self.action_space = Discrete(6)
        self.locs = [(0, 0), (0, 4), (4, 0), (4, 3)]
        self._P = None
        self._initial = None
        if type(self).step is WeatherTaxiEnv.step:
            self.step = self._core.fast_step()

    # -- Gymnasium's API ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Starts an episode: the weather (one ``random()`` unless fixed), then the taxi state (one
        more), as the C++ env. ``(obs, {"prob": 1.0, "action_mask", "weather", "fare": 0.0,
        "income": 0.0})``. ``seed`` as ``TaxiEnv.reset``; ``options`` is accepted and ignored."""
        r = self._core.reset(seed)
        self._seeded(seed)
        return r

    def step(self, action):
        """Takes ``action`` (0 South, 1 North, 2 East, 3 West, 4 Pickup, 5 Dropoff):
        ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)

    # -- attributes -----------------------------------------------------------------------------

    @property
    def weather(self) -> str:
        """The current weather's name ("sunny", "rainy", "snowy")."""
        return WEATHERS[self._core.weather]

    @property
    def P(self) -> dict[int, dict[int, list[tuple[float, int, int | float, bool]]]]:  # noqa: N802
        """The transition table over the 1,500 weather states: ``P[s][a]`` is the list of ``(prob,
        next_state, reward, terminated)`` the env samples from (in its order). The weather-blind
        view has none over its observations (its agent cannot tell which row applies): this
        raises AttributeError there; use ``transitions()`` for the 1,500-state table."""
        if self.weather_blind:
            raise AttributeError("the weather-blind view is not a tabular MDP over its 500 observations; "
                                 "transitions() gives the 1,500-state table underneath")
        return self.transitions()

    def transitions(self) -> dict[int, dict[int, list[tuple[float, int, int | float, bool]]]]:
        """The 1,500-state table (``P`` of the weather-aware view), in both views."""
        if self._P is None:
            self._P = self._core.transitions()
        return self._P

    @property
    def initial_state_distrib(self) -> np.ndarray:
        """The start distribution over the observations (1,500, or 500 summed over the weather)."""
        if self._initial is None:
            self._initial = self._core.initial_state_distrib()
        return self._initial

    def encode(self, taxi_row: int, taxi_col: int, pass_loc: int, dest_idx: int, weather: int | str | None = None) -> int:
        """The observation of (taxi row, column, passenger location 0..4, destination 0..3,
        weather 0..2 or its name): ``weather * 500 + taxi state``. The weather-blind view takes
        the first four only."""
        return self._core.encode(int(taxi_row), int(taxi_col), int(pass_loc), int(dest_idx), weather)

    def decode(self, i: int) -> tuple[int, ...]:
        """(taxi row, column, passenger location, destination, weather) of observation i (four
        values in the weather-blind view)."""
        return self._core.decode(int(i))

    def action_mask(self, state: int) -> np.ndarray:
        """int8 array of 6, 1 where the action changes the state on that weather's map (the
        weather-blind view: where it does in some weather the env can be in)."""
        return self._core.action_mask(int(state))

    # -- pickling -------------------------------------------------------------------------------

    def _ctor_args(self) -> dict[str, Any]:
        return dict(render_mode=self.render_mode, **self._settings)  # the settings are the constructor's names

    def __getstate__(self):
        return {"args": self._ctor_args(), "core": self._core.get_state(), "np_random_seed": self.np_random_seed}

    def __setstate__(self, state):
        self.__init__(**state["args"])
        self._core.set_state(state["core"])
        self.__dict__["_np_random_seed_value"] = state.get("np_random_seed", -1)  # (older pickles: -1)

    def __repr__(self) -> str:
        view = " blind" if self.weather_blind else ""
        return f"<smarttaxi.WeatherTaxiEnv {self.weather_mode} per {self.weather_change} reward={self.reward_mode}{view}>"
