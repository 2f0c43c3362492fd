"""smarttaxi.TaxiEnv: Gymnasium's Taxi (v3 of Gymnasium 1.2.3, v4 of 1.3+), exact, stepped in C++."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._base import CoreEnv, check_flag
from ._spaces import Discrete


ResetNeeded = _core.ResetNeeded


class TaxiEnv(CoreEnv):
    """Gymnasium's ``TaxiEnv`` (``gymnasium.envs.toy_text.taxi``), step for step and seed for seed.

    The same constructor, attributes and return values as Gymnasium's unwrapped env: like it,
    this class has no time limit (``truncated`` is always False); ``gymnasium.make
    ("smarttaxi/Taxi-v3")`` adds Gymnasium's 200-step ``TimeLimit`` when Gymnasium is installed.

    Args:
        render_mode: None, ``"ansi"`` (Gymnasium's text, byte for byte) or ``"rgb_array"`` (an
            H x W x 3 uint8 picture, 350 x 550 on the default map, drawn without pygame).
        is_rainy: moves may slip sideways (v3: 0.8 forward, 0.1 each side; v4: see below).
        fickle_passenger: the passenger may change destination once after the first move.
        version: ``"v3"`` (Gymnasium 1.2.3) or ``"v4"`` (Gymnasium 1.3 and later).
        rainy_probability: v4 only, the chance a move goes forward (Gymnasium's default 0.8).
        fickle_probability: v4 only, the chance the passenger is fickle (default 0.3).
        map: the world's map, one passenger (docs/worlds.md): ``"taxi5x5"`` (Gymnasium's, the
            default), ``"taxi10x10"``, ``"city:ROWSxCOLS:STANDS:SEED"``, a file in Gymnasium's
            text grammar, or such a text itself. Other maps than taxi5x5 are not Gymnasium's:
            the same rules on a bigger grid (observations ``Discrete(rows*cols*(N+1)*N)``).

    ``reset(seed=...)`` and ``step(action)`` return what Gymnasium's return: ``obs`` and
    ``reward`` as Python ints, the flags as bools, and ``info = {"prob": float, "action_mask":
    int8 array of 6}``. Bad input raises: ``TypeError`` for an action that is not an int (a float,
    NaN), ``ValueError`` for one outside 0..5 or a negative seed, ``smarttaxi.ResetNeeded`` (a
    RuntimeError) for a step before the first reset.

    Example:
        >>> import smarttaxi
        >>> env = smarttaxi.TaxiEnv()
        >>> obs, info = env.reset(seed=42)
        >>> obs, reward, terminated, truncated, info = env.step(1)
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        is_rainy: bool = False,
        fickle_passenger: bool = False,
        version: str = "v3",
        rainy_probability: float = 0.8,
        fickle_probability: float = 0.3,
        map: str = "taxi5x5",
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None, 'ansi' or 'rgb_array', got {render_mode!r}")
        if version not in ("v3", "v4"):
            raise ValueError(f"version must be 'v3' or 'v4', got {version!r}")
        is_rainy = check_flag("is_rainy", is_rainy)
        fickle_passenger = check_flag("fickle_passenger", fickle_passenger)
        self._args = dict(
            render_mode=render_mode,
            is_rainy=is_rainy,
            fickle_passenger=fickle_passenger,
            version=version,
            rainy_probability=float(rainy_probability),
            fickle_probability=float(fickle_probability),
            map=str(map),
        )
        self._core = _core.TaxiCore(
            version, is_rainy, fickle_passenger, float(rainy_probability), float(fickle_probability), 0, str(map)
        )
        self.map = str(map)
        self.version = version
        self.render_mode = render_mode
        self.is_rainy = is_rainy
        self.fickle_passenger = fickle_passenger
        self.rainy_probability = float(rainy_probability)
        self.fickle_probability = float(fickle_probability)
        self.observation_space = Discrete(self._core.num_states)
        self.action_space = Discrete(6)
        self.locs = self._core.locs()
        self.desc = np.asarray(self._core.map_lines(), dtype="c")
        self.locs_colors = [(255, 0, 0), (0, 255, 0), (255, 255, 0), (0, 0, 255)]
        self._P = None
        self._initial = None
        if type(self).step is TaxiEnv.step:
            # The C++ step without a Python frame or pybind11's dispatch in between (a subclass
            # that overrides step keeps its own).
            self.step = self._core.fast_step()

    # -- Gymnasium's API ------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Starts an episode: ``(obs, {"prob": 1.0, "action_mask": ...})``.

        With ``seed`` (an int of any size) a new generator ``Generator(PCG64(SeedSequence(seed)))``
        is made, as Gymnasium does; without, the generator continues (seeded from OS entropy the
        first time, as Gymnasium). ``options`` is accepted and ignored, as Gymnasium's Taxi does.
        """
        r = self._core.reset(seed)
        self._seeded(seed)
        return r

    def step(self, action):
        """Takes ``action`` (0 South, 1 North, 2 East, 3 West, 4 Pickup, 5 Dropoff):
        ``(obs, reward, terminated, truncated, info)``."""
        return self._core.step(action)

    # -- Gymnasium's attributes -----------------------------------------------------------------

    @property
    def P(self) -> dict[int, dict[int, list[tuple[float, int, int, bool]]]]:  # noqa: N802
        """Gymnasium's transition table: ``P[s][a]`` is the list of ``(prob, next_state, reward,
        terminated)`` in Gymnasium's order (rainy entries are not merged)."""
        if self._P is None:
            self._P = self._core.transitions()
        return self._P

    @property
    def initial_state_distrib(self) -> np.ndarray:
        """The start distribution (500 floats: 1/300 on the 300 start states)."""
        if self._initial is None:
            self._initial = self._core.initial_state_distrib()
        return self._initial

    def encode(self, taxi_row: int, taxi_col: int, pass_loc: int, dest_idx: int) -> int:
        """The state id of (taxi row, taxi column, passenger location 0..4, destination 0..3)."""
        return self._core.encode(int(taxi_row), int(taxi_col), int(pass_loc), int(dest_idx))

    def decode(self, i: int):
        """(taxi row, taxi column, passenger location, destination) of state i: an iterator over
        them for v3 (Gymnasium 1.2.3 returns ``reversed(list)``), a tuple for v4 (1.3+)."""
        t = self._core.decode(int(i))
        return reversed(list(reversed(t))) if self.version == "v3" else t

    def action_mask(self, state: int) -> np.ndarray:
        """Gymnasium's ``action_mask(state)``: int8 array of 6, 1 where the action changes the state."""
        return self._core.action_mask(int(state))

    # -- pickling (Gymnasium's AsyncVectorEnv sends envs to other processes) --------------------

    def __getstate__(self):
        # The core's state before the first reset too: a generator assigned then is the env's.
        return {"args": self._args, "core": self._core.get_state(), "np_random_seed": self.np_random_seed}

    def __setstate__(self, state):
        self.__init__(**state["args"])
        if state["core"] is not None:
            self._core.set_state(state["core"])
        self.__dict__["_np_random_seed_value"] = state.get("np_random_seed", -1)  # (older pickles: -1)

    def __repr__(self) -> str:
        where = "" if self.map == "taxi5x5" else f" on {self.map if chr(10) not in self.map else 'a map'}"
        return f"<smarttaxi.TaxiEnv {self.version}{where}{' rainy' if self.is_rainy else ''}{' fickle' if self.fickle_passenger else ''}>"
