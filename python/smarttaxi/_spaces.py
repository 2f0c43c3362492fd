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


def _seeded(seed):
    """Gymnasium's ``seeding.np_random``: (Generator, the seed used) for a non-negative int or None."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise TypeError(f"Seed must be a python integer, actual type: {type(seed)}")
    if seed is not None and seed < 0:
        raise ValueError(f"Seed must be greater or equal to zero, actual value: {seed}")
    seq = np.random.SeedSequence(seed)
    return np.random.Generator(np.random.PCG64(seq)), seq.entropy


def _check_mask(mask, n: int) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != (n,) or mask.dtype != np.int8:
        raise ValueError(f"the mask must be an int8 array of shape ({n},), got {mask.dtype} {mask.shape}")
    if not np.all((mask == 0) | (mask == 1)):
        raise ValueError(f"All values of the sample mask should be 0 or 1, actual values: {mask}")
    return mask


def _check_probability(p, n: int) -> np.ndarray:
    p = np.asarray(p)
    if p.shape != (n,) or p.dtype != np.float64:
        raise ValueError(f"the probability must be a float64 array of shape ({n},), got {p.dtype} {p.shape}")
    if not np.all((p >= 0) & (p <= 1)) or not np.isclose(np.sum(p), 1):
        raise ValueError(f"the probability's values must be in [0, 1] and sum to 1, got {p}")
    return p


class _SeededSpace:
    """What Gymnasium's Space gives the stand-ins (spaces/space.py): its own generator, made on
    first use, and ``seed`` returning the seed used (a random one for None)."""

    _np_random = None

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self.seed()
        return self._np_random

    def seed(self, seed: int | None = None) -> int:
        """Seeds the space's own generator; returns the seed used (a random one for None)."""
        self._np_random, used = _seeded(seed)
        return used


class _Discrete(_SeededSpace):
    """A stand-in for ``gymnasium.spaces.Discrete(n)`` (no Gymnasium installed).

    ``n``, ``start``, ``dtype`` (int64), ``sample(mask=None, probability=None)``,
    ``contains(x)`` / ``x in space`` and ``seed(seed)`` behave as Gymnasium 1.2's
    (spaces/discrete.py): the same draws from the same seed (``integers(n)``, a uniform choice
    among the allowed actions of an int8 ``mask``, or a choice by a float64 ``probability``), and
    ``seed`` returns the seed used. Bad masks are a ValueError (Gymnasium: an AssertionError).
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

    def sample(self, mask: np.ndarray | None = None, probability: np.ndarray | None = None) -> np.int64:
        """A uniform element, a uniform one among ``mask == 1`` (``start`` if none is allowed), or
        one drawn by ``probability``."""
        if mask is not None and probability is not None:
            raise ValueError("Only one of `mask` or `probability` can be provided")
        n = int(self.n)
        if mask is not None:
            allowed = np.flatnonzero(_check_mask(mask, n) == 1)
            if allowed.size == 0:
                return self.start
            return self.start + np.int64(self.np_random.choice(allowed))
        if probability is not None:
            return self.start + self.np_random.choice(np.arange(n, dtype=np.int64), p=_check_probability(probability, n))
        return self.start + np.int64(self.np_random.integers(self.n))

    def contains(self, x) -> bool:
        if isinstance(x, (int, np.integer)):  # bool is an int, as in Gymnasium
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
    """``gymnasium.spaces.MultiDiscrete`` if importable, else the stand-in."""
    if _gym_spaces is not None:
        return _gym_spaces.MultiDiscrete(nvec, seed=seed)
    return _MultiDiscrete(nvec, seed=seed)


class _MultiDiscrete(_SeededSpace):
    """A stand-in for ``gymnasium.spaces.MultiDiscrete`` of a one-dimensional ``nvec`` (the vector
    env's batched spaces): ``nvec``, ``start`` (zeros), ``dtype`` (int64), ``seed``, ``np_random``,
    ``contains`` and ``sample(mask=None)`` as Gymnasium 1.2's (spaces/multi_discrete.py): the
    same draws from the same seed (``random(shape) * nvec``), a mask being a tuple of one int8
    array per element."""

    def __init__(self, nvec, seed: int | None = None):
        self.nvec = np.asarray(nvec, dtype=np.int64)
        if self.nvec.ndim != 1:
            raise ValueError("the stand-in MultiDiscrete holds a one-dimensional nvec")
        self.shape = self.nvec.shape
        self.dtype = np.dtype(np.int64)
        self.start = np.zeros(self.shape, dtype=np.int64)
        self._np_random = None
        if seed is not None:
            self.seed(seed)

    def sample(self, mask: tuple | None = None) -> np.ndarray:
        if mask is None:
            return (self.np_random.random(self.nvec.shape) * self.nvec).astype(self.dtype) + self.start
        if not isinstance(mask, tuple) or len(mask) != len(self.nvec):
            raise ValueError(f"the mask must be a tuple of {len(self.nvec)} int8 arrays, one per element")
        out = []
        for m, n, s in zip(mask, self.nvec, self.start):
            allowed = np.flatnonzero(_check_mask(m, int(n)) == 1)
            out.append(self.np_random.choice(allowed) + s if allowed.size else s)
        return np.array(out, dtype=self.dtype)

    def contains(self, x) -> bool:
        x = np.asarray(x)
        return x.shape == self.shape and np.issubdtype(x.dtype, np.integer) and bool(np.all((0 <= x) & (x < self.nvec)))

    def __contains__(self, x) -> bool:
        return self.contains(x)

    def __repr__(self) -> str:
        return f"MultiDiscrete({self.nvec})"
