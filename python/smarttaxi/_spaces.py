"""Gymnasium's spaces when Gymnasium is importable, else a small stand-in with the same use."""

from __future__ import annotations

import numpy as np

try:  # pragma: no cover - depends on the machine
    import gymnasium as _gym
    from gymnasium import spaces as _gym_spaces
except ImportError:  # Gymnasium is not packaged in Debian: the package works without it
    _gym = None
    _gym_spaces = None

HAVE_GYMNASIUM = _gym is not None


class _Discrete:
    """A stand-in for ``gymnasium.spaces.Discrete(n)`` (no Gymnasium installed).

    ``n``, ``start``, ``dtype`` (int64), ``sample(mask=None)``, ``contains(x)`` / ``x in space``
    and ``seed(seed)`` behave as Gymnasium's: ``sample`` draws from a NumPy ``Generator`` seeded
    by ``seed`` (``integers(n)``, or uniformly among the allowed actions of an int8 ``mask``).
    """

    def __init__(self, n: int, seed: int | None = None, start: int = 0):
        if int(n) <= 0:
            raise ValueError(f"n must be positive, got {n}")
        self.n = np.int64(n)
        self.start = np.int64(start)
        self.dtype = np.dtype(np.int64)
        self.shape = ()
        self._np_random = None
        if seed is not None:
            self.seed(seed)

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self.seed()
        return self._np_random

    def seed(self, seed: int | None = None) -> int | None:
        """Seeds the space's own generator (``np.random.default_rng(seed)``)."""
        self._np_random = np.random.default_rng(seed)
        return seed

    def sample(self, mask: np.ndarray | None = None) -> np.int64:
        """A uniform element, or a uniform one among ``mask == 1`` (``start`` if none is allowed)."""
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (int(self.n),) or mask.dtype != np.int8:
                raise ValueError(f"the mask must be an int8 array of shape ({int(self.n)},), got {mask.dtype} {mask.shape}")
            allowed = np.flatnonzero(mask == 1)
            if allowed.size == 0:
                return self.start
            return self.start + np.int64(self.np_random.choice(allowed))
        return self.start + np.int64(self.np_random.integers(self.n))

    def contains(self, x) -> bool:
        if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
            v = int(x)
        elif isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
            v = int(x)
        else:
            return False
        return int(self.start) <= v < int(self.start + self.n)

    def __contains__(self, x) -> bool:
        return self.contains(x)

    def __repr__(self) -> str:
        return f"Discrete({int(self.n)})" if self.start == 0 else f"Discrete({int(self.n)}, start={int(self.start)})"

    def __eq__(self, other) -> bool:
        return isinstance(other, _Discrete) and self.n == other.n and self.start == other.start


def Discrete(n: int, seed: int | None = None):  # noqa: N802 - Gymnasium's name
    """``gymnasium.spaces.Discrete(n)`` if Gymnasium is importable, else the stand-in."""
    if _gym_spaces is not None:
        return _gym_spaces.Discrete(n, seed=seed)
    return _Discrete(n, seed=seed)


def MultiDiscrete(nvec, seed: int | None = None):  # noqa: N802
    """``gymnasium.spaces.MultiDiscrete`` if importable, else a plain description."""
    if _gym_spaces is not None:
        return _gym_spaces.MultiDiscrete(nvec, seed=seed)
    return _MultiDiscrete(nvec)


class _MultiDiscrete:
    """A stand-in for ``gymnasium.spaces.MultiDiscrete`` (the vector env's batched spaces)."""

    def __init__(self, nvec):
        self.nvec = np.asarray(nvec, dtype=np.int64)
        self.shape = self.nvec.shape
        self.dtype = np.dtype(np.int64)
        self._rng = np.random.default_rng()

    def seed(self, seed: int | None = None):
        self._rng = np.random.default_rng(seed)
        return seed

    def sample(self) -> np.ndarray:
        return self._rng.integers(self.nvec).astype(np.int64)

    def contains(self, x) -> bool:
        x = np.asarray(x)
        return x.shape == self.shape and np.issubdtype(x.dtype, np.integer) and bool(np.all((0 <= x) & (x < self.nvec)))

    def __contains__(self, x) -> bool:
        return self.contains(x)

    def __repr__(self) -> str:
        return f"MultiDiscrete({self.nvec})"
