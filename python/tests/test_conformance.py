"""The recorded Gymnasium data (tests/data/gymnasium) replayed through the Python API, types
included: reset seeds, step-by-step trajectories in every variant (v3 and v4), P, ANSI renders."""

import pickle

import numpy as np
import pytest

import smarttaxi
from conftest import DATA, rows

VARIANTS = {"default": {}, "rainy": {"is_rainy": True}, "fickle": {"fickle_passenger": True},
            "rainy_fickle": {"is_rainy": True, "fickle_passenger": True}}


def test_reset_seeds_give_gymnasiums_observations():
    env = smarttaxi.TaxiEnv()
    table = rows(DATA / "reset_seeds.csv")
    assert len(table) == 1000  # the recorded seeds (tests/data/gymnasium/README.md): none lost
    for r in table:
        obs, info = env.reset(seed=int(r["seed"]))
        assert type(obs) is int and obs == int(r["obs"]), r
        assert info["prob"] == 1.0 and type(info["prob"]) is float
        assert info["action_mask"].dtype == np.int8 and info["action_mask"].shape == (6,)


@pytest.mark.parametrize("version,path", [("v3", DATA / "trajectories.csv"), ("v4", DATA / "taxi_v4" / "trajectories.csv")])
def test_trajectories_step_for_step(version, path):
    table = rows(path)
    assert len(table) > 1000
    env = None
    key = None
    checked = 0
    for r in table:
        k = (r["variant"], r["policy"], r["seed"])
        if k != key:
            key = k
            env = smarttaxi.make(f"Taxi-{version}", **VARIANTS[r["variant"]])
        mask = np.array([int(c) for c in r["action_mask"]], dtype=np.int8)
        if r["t"] == "0":
            obs, info = env.reset(seed=int(r["seed"])) if r["episode"] == "0" else env.reset()
            reward, terminated, truncated = 0, False, False
        else:
            obs, reward, terminated, truncated, info = env.step(int(r["action"]))
            assert type(reward) is int and type(terminated) is bool and type(truncated) is bool
        assert type(obs) is int
        got = (obs, reward, terminated, truncated, info["prob"])
        want = (int(r["obs"]), int(r["reward"]), r["terminated"] == "1", r["truncated"] == "1", float(r["prob"]))
        assert got == want, r
        assert type(info["prob"]) is float
        assert np.array_equal(info["action_mask"], mask) and info["action_mask"].dtype == np.int8, r
        checked += 1
    assert checked == len(table)


@pytest.mark.parametrize("version,name,kwargs", [
    ("v3", "P_default.csv", {}), ("v3", "P_rainy.csv", {"is_rainy": True}),
    ("v4", "taxi_v4/P_rainy.csv", {"is_rainy": True}),
])
def test_transition_table_P(version, name, kwargs):
    P = smarttaxi.TaxiEnv(version=version, **kwargs).P
    want = {}
    for r in rows(DATA / name):
        want.setdefault((int(r["s"]), int(r["a"])), []).append(
            (float(r["prob"]), int(r["next_s"]), int(r["reward"]), r["terminated"] == "1"))
    assert len(P) == 500 and all(len(P[s]) == 6 for s in P)
    assert len(want) == 3000  # every (s, a) of the recorded table
    for (s, a), entries in want.items():
        got = P[s][a]
        assert got == entries, (s, a)
        for prob, nxt, rew, term in got:
            assert type(prob) is float and type(nxt) is int and type(rew) is int and type(term) is bool


def test_ansi_renders_byte_for_byte():
    env = smarttaxi.TaxiEnv(render_mode="ansi")
    env.reset(seed=0)
    files = sorted((DATA / "ansi").glob("s*_a*.txt"))
    assert len(files) == 80
    for f in files:
        state, last = f.stem[1:].split("_a")
        env.s = int(state)
        env.lastaction = None if last == "none" else int(last)
        assert env.render() == f.read_bytes().decode("utf-8"), f.name


def test_attributes_as_gymnasium():
    env = smarttaxi.TaxiEnv()
    assert env.observation_space.n == 500 and env.action_space.n == 6
    assert env.metadata["render_fps"] == 4
    d = env.initial_state_distrib
    assert d.shape == (500,) and abs(d.sum() - 1.0) < 1e-12 and np.count_nonzero(d) == 300
    assert env.encode(3, 1, 2, 0) == 328
    dec = env.decode(328)
    assert not isinstance(dec, tuple) and list(dec) == [3, 1, 2, 0]  # v3: reversed(list), as 1.2.3
    assert smarttaxi.TaxiEnv(version="v4").decode(328) == (3, 1, 2, 0)  # v4: a tuple, as 1.3+
    optimal = {int(r["s"]): r for r in rows(DATA / "optimal_default.csv")}
    # State 0: the taxi on R (row 0, col 0) with the passenger waiting there: North and West
    # would not move it, Dropoff has no passenger aboard; South, East (R's ':') and Pickup do.
    assert env.action_mask(0).tolist() == [1, 0, 1, 0, 1, 0]
    assert len(optimal) == 500


def test_big_seeds_follow_numpys_seedsequence():
    # reset(seed) draws the start with one random(): the first random() of the seed's generator,
    # recorded in rng_call_sequence.csv, picks the first state whose running sum exceeds it.
    first = {}
    for r in rows(DATA / "rng_call_sequence.csv"):
        if r["i"] == "0":
            first[int(r["seed"])] = float(r["value"])
    env = smarttaxi.TaxiEnv()
    cum = np.cumsum(env.initial_state_distrib)
    assert any(s > 2**64 for s in first)
    for seed, u in first.items():
        obs, _ = env.reset(seed=seed)
        assert obs == int(np.argmax(cum > u)), seed


@pytest.mark.parametrize("make", [lambda: smarttaxi.TaxiEnv(is_rainy=True), lambda: smarttaxi.WeatherTaxiEnv()])
def test_np_random_is_the_env_generator(make):
    # As Gymnasium's: one stream. Gymnasium's reset draws one random() (the start; the weather
    # env: the weather, then the start), a rainy step one more.
    env = make()
    draws_per_reset = 2 if isinstance(env, smarttaxi.WeatherTaxiEnv) else 1
    env.reset(seed=42)
    ref = np.random.Generator(np.random.PCG64(np.random.SeedSequence(42)))
    ref.random(draws_per_reset)
    g = env.np_random
    assert env.np_random is g and env.np_random_seed == 42
    a, b = g.random(), env.np_random.random()
    assert a != b and [a, b] == list(ref.random(2))  # draws move the env's generator: no repeats
    env.step(0)  # rainy: one draw, after the two above
    ref.random()
    assert g.random() == ref.random()  # the step moved np_random
    # Whatever is drawn from np_random, the env's steps continue the same stream: a twin env that
    # draws nothing but steps as many times sees the same states where the draws line up.
    env.reset(seed=1)
    assert env.np_random is not g and env.np_random_seed == 1  # a seeded reset: a new generator
    # Assigned, as Gymnasium's setter: the env draws from it; the seed is unknown (-1).
    twin = make()
    twin.reset(seed=9)
    env.np_random = np.random.Generator(np.random.PCG64(np.random.SeedSequence(9)))
    assert env.np_random_seed == -1
    assert env.reset()[0] == twin.s
    with pytest.raises(TypeError, match="PCG64"):
        env.np_random = np.random.Generator(np.random.MT19937(1))
    # Pickled or copied, an env has its generator's state and a generator of its own.
    env.reset(seed=5)
    env.np_random.random()
    clone = pickle.loads(pickle.dumps(env))
    assert clone.np_random.random() == env.np_random.random()
