"""What smarttaxi.TaxiEnv and smarttaxi.WeatherTaxiEnv share: the Gymnasium attributes read
through ``self._core`` (a C++ TaxiCore or WeatherCore)."""

from __future__ import annotations

import numpy as np

from ._spaces import HAVE_GYMNASIUM

def check_flag(name: str, value) -> bool:
    """An on/off setting (``is_rainy``, ``fickle_passenger``): a bool, NumPy's bool_ or 0/1.
    Anything else is a TypeError, not its truth value: ``is_rainy="False"`` would be rainy."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)) and value in (0, 1):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")


class GymnasiumEnvStandIn:
    """What ``gymnasium.Env`` gives every env (core.py), for machines without Gymnasium (the envs'
    base there, and the TimeLimit wrapper's): ``spec`` (None; ``make`` sets it on its wrapper),
    the context manager (``with env:`` closes it), and ``get_wrapper_attr`` /
    ``has_wrapper_attr`` / ``set_wrapper_attr``."""

    spec = None

    def close(self):
        """Nothing to release."""

    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.close()
        return False

    def get_wrapper_attr(self, name: str):
        return getattr(self, name)

    def has_wrapper_attr(self, name: str) -> bool:
        return hasattr(self, name)

    def set_wrapper_attr(self, name: str, value, *, force: bool = True) -> bool:
        if not force and not hasattr(self, name):
            return False
        setattr(self, name, value)
        return True


if HAVE_GYMNASIUM:  # pragma: no cover - depends on the machine
    import gymnasium

    _EnvBase = gymnasium.Env
else:
    _EnvBase = GymnasiumEnvStandIn


class CoreEnv(_EnvBase):
    """Render, the assignable ``s`` and ``lastaction``, ``np_random`` and ``unwrapped`` over
    ``self._core``; the subclass sets ``self._core`` and ``self.render_mode``."""

    def render(self):
        """The text (``"ansi"``, Gymnasium's byte for byte) or picture (``"rgb_array"``) of the
        current state (the weather env: on the current weather's map); None without a render
        mode (Gymnasium warns there; this returns None)."""
        if self.render_mode == "ansi":
            return self._core.render_ansi()
        if self.render_mode == "rgb_array":
            return self._core.render_rgb()
        return None

    def close(self):
        """Nothing to release (no window)."""

    @property
    def s(self) -> int:
        """The current state (Gymnasium's ``env.unwrapped.s``; the weather env: 0..1499, weather
        included, in both views); assignable: the episode goes on from there (the weather env's
        fare meter starts afresh, a passenger aboard starting a trip)."""
        return self._core.s

    @s.setter
    def s(self, value: int) -> None:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"s is a state id, an int: got {type(value).__name__} {value!r}")  # 3.7 was cut to 3
        self._core.s = int(value)

    @property
    def lastaction(self) -> int | None:
        """The last action, or None after reset; assignable (it changes the render's last line)."""
        return self._core.lastaction

    @lastaction.setter
    def lastaction(self, value: int | None) -> None:
        self._core.lastaction = value

    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator, as Gymnasium's: a NumPy ``Generator`` on ``PCG64`` that is the
        env's own stream (draws from it move the env's generator, and the env's steps move it),
        so wrappers that draw from ``env.np_random`` (Gymnasium's ``StickyAction``) see fresh
        numbers. A seeded reset makes a new one, as Gymnasium's does."""
        gen = self.__dict__.get("_np_random_gen")
        if gen is None or not self._core.linked_to(gen.bit_generator):
            bg = np.random.PCG64()
            bg.state = self._core.rng_state()
            gen = np.random.Generator(bg)
            if not self._core.link_generator(bg):  # pragma: no cover - a NumPy of another layout
                return gen  # a copy in the env's state
            self.__dict__["_np_random_gen"] = gen
        return gen

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        """Makes ``value`` (a Generator on PCG64) the env's generator, as Gymnasium's setter;
        ``np_random_seed`` becomes -1."""
        if not isinstance(value, np.random.Generator) or not isinstance(value.bit_generator, np.random.PCG64):
            raise TypeError(f"np_random must be a numpy.random.Generator on PCG64 (Taxi draws with PCG64), got {value!r}")
        if not self._core.link_generator(value.bit_generator):  # pragma: no cover - a NumPy of another layout
            raise ValueError("this NumPy's PCG64 cannot be shared with the env")
        self.__dict__["_np_random_gen"] = value
        self.__dict__["_np_random_seed_value"] = -1

    @property
    def _np_random(self):  # what Gymnasium's env checker inspects
        return self.np_random

    @_np_random.setter
    def _np_random(self, value) -> None:
        self.np_random = value

    @property
    def np_random_seed(self) -> int:
        """The seed of the last seeded ``reset``, as Gymnasium's; -1 where the generator was
        assigned or the env seeded itself from OS entropy (the seed is then unknown)."""
        return self.__dict__.get("_np_random_seed_value", -1)

    def _seeded(self, seed) -> None:
        """Records a seeded reset's seed (np_random_seed)."""
        if seed is not None:
            self.__dict__["_np_random_seed_value"] = int(seed)

    @property
    def unwrapped(self):
        return self
