"""Against Gymnasium itself, where it is importable (it is not packaged in Debian: these are
skipped here; scripts/test-python-with-gymnasium.sh SRC_DIR runs them on a Gymnasium source
folder): the registered ids, Gymnasium's env checker, Gymnasium's own Taxi step for step through
gymnasium.make, SyncVectorEnv and AsyncVectorEnv, pickling of made envs."""

import pickle
import warnings

import numpy as np
import pytest

import smarttaxi

gymnasium = pytest.importorskip("gymnasium", reason="Gymnasium is not importable (not packaged in Debian)")
from gymnasium.utils.env_checker import check_env  # noqa: E402


def gymnasium_taxi_ids():
    """Gymnasium's own Taxi ids in this version: Taxi-v3 (1.2.x), Taxi-v4 (1.3+; v3 is gone in 1.4)."""
    return [v for v in ("v3", "v4") if f"Taxi-{v}" in gymnasium.registry]


def test_import_registers_the_ids():
    assert smarttaxi.HAVE_GYMNASIUM
    for env_id in ("smarttaxi/Taxi-v3", "smarttaxi/Taxi-v4", "smarttaxi/WeatherTaxi-v0"):
        spec = gymnasium.spec(env_id)
        assert spec.max_episode_steps == 200, env_id
    assert isinstance(gymnasium.make("smarttaxi/Taxi-v3").unwrapped, smarttaxi.TaxiEnv)
    env = gymnasium.make("smarttaxi/WeatherTaxi-v0", reward="income", weather="rainy")
    assert isinstance(env.unwrapped, smarttaxi.WeatherTaxiEnv) and env.unwrapped.reward_mode == "income"
    assert isinstance(smarttaxi.TaxiEnv(), gymnasium.Env) and isinstance(smarttaxi.WeatherTaxiEnv(), gymnasium.Env)
    assert isinstance(smarttaxi.TaxiEnv().observation_space, gymnasium.spaces.Discrete)
    assert isinstance(smarttaxi.VectorTaxiEnv(2), gymnasium.vector.VectorEnv)


@pytest.mark.parametrize("env_id,kwargs", [
    ("smarttaxi/Taxi-v3", {}), ("smarttaxi/Taxi-v3", {"is_rainy": True}),
    ("smarttaxi/Taxi-v4", {"is_rainy": True, "fickle_passenger": True}),
    ("smarttaxi/WeatherTaxi-v0", {}), ("smarttaxi/WeatherTaxi-v0", {"reward": "income", "weather_change": "episode"}),
    ("smarttaxi/WeatherTaxi-v0", {"weather_blind": True, "weather": "snowy"}),
])
def test_gymnasiums_env_checker_passes(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []
    for mode in ("ansi", "rgb_array"):
        check_env(gymnasium.make(env_id, render_mode=mode, **kwargs).unwrapped)


@pytest.mark.parametrize("kwargs", [{}, {"is_rainy": True}, {"fickle_passenger": True},
                                    {"is_rainy": True, "fickle_passenger": True}])
def test_gymnasium_make_equals_gymnasiums_taxi_step_for_step(kwargs):
    assert gymnasium_taxi_ids()
    for version in gymnasium_taxi_ids():
        ours, theirs = gymnasium.make(f"smarttaxi/Taxi-{version}", **kwargs), gymnasium.make(f"Taxi-{version}", **kwargs)
        rng = np.random.default_rng(7)
        for episode in range(30):
            seed = episode if episode % 3 == 0 else None
            a, b = ours.reset(seed=seed), theirs.reset(seed=seed)
            assert a[0] == b[0] and type(a[0]) is type(b[0]) and a[1]["prob"] == b[1]["prob"]
            while True:
                act = int(rng.integers(0, 6))
                x, y = ours.step(act), theirs.step(act)
                assert x[:4] == y[:4] and [type(v) for v in x[:4]] == [type(v) for v in y[:4]], (version, episode)
                assert x[4]["prob"] == y[4]["prob"] and np.array_equal(x[4]["action_mask"], y[4]["action_mask"])
                assert x[4]["action_mask"].dtype == y[4]["action_mask"].dtype
                if x[2] or x[3]:
                    break
        P, Q = ours.unwrapped.P, theirs.unwrapped.P
        assert all(P[s][a] == Q[s][a] for s in range(500) for a in range(6))
        text = gymnasium.make(f"smarttaxi/Taxi-{version}", render_mode="ansi", **kwargs)
        other = gymnasium.make(f"Taxi-{version}", render_mode="ansi", **kwargs)
        text.reset(seed=4), other.reset(seed=4)
        assert text.render() == other.render()


def assert_infos_equal(a, b):
    assert set(a) == set(b)
    for k in a:
        if isinstance(a[k], dict):
            assert_infos_equal(a[k], b[k])
        else:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert list(a[k].tolist()) == list(b[k].tolist()), k


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_vector_equals_gymnasiums_sync_vector_env(mode):
    gm = {"next_step": gymnasium.vector.AutoresetMode.NEXT_STEP, "same_step": gymnasium.vector.AutoresetMode.SAME_STEP,
          "disabled": gymnasium.vector.AutoresetMode.DISABLED}[mode]
    for version in gymnasium_taxi_ids():
        for kwargs in ({}, {"is_rainy": True, "fickle_passenger": True}):
            n = 5
            g = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(f"Taxi-{version}", max_episode_steps=40, **kwargs)] * n,
                                               autoreset_mode=gm)
            v = smarttaxi.VectorTaxiEnv(n, version=version, autoreset_mode=mode, max_episode_steps=40, **kwargs)
            x, y = g.reset(seed=3), v.reset(seed=3)
            assert x[0].dtype == y[0].dtype and np.array_equal(x[0], y[0])
            assert_infos_equal(x[1], y[1])
            rng = np.random.default_rng(0)
            done = np.zeros(n, dtype=bool)
            for _ in range(300):
                if mode == "disabled" and done.any():
                    x, y = g.reset(options={"reset_mask": done}), v.reset(options={"reset_mask": done})
                    assert np.array_equal(x[0], y[0])
                    assert_infos_equal(x[1], y[1])
                a = rng.integers(0, 6, size=n)
                x, y = g.step(a), v.step(a)
                for p, q in zip(x[:4], y[:4]):
                    assert p.dtype == q.dtype and np.array_equal(p, q)
                assert_infos_equal(x[4], y[4])
                done = x[2] | x[3]


@pytest.mark.parametrize("env_id,kwargs", [("smarttaxi/Taxi-v4", {"is_rainy": True}),
                                           ("smarttaxi/WeatherTaxi-v0", {"reward": "income"})])
def test_async_vector_env_runs_our_envs_in_other_processes(env_id, kwargs):
    fns = [lambda: gymnasium.make(env_id, **kwargs)] * 3
    a = gymnasium.vector.AsyncVectorEnv(fns)
    s = gymnasium.vector.SyncVectorEnv(fns)
    try:
        x, y = a.reset(seed=9), s.reset(seed=9)
        assert np.array_equal(x[0], y[0])
        rng = np.random.default_rng(1)
        for _ in range(250):
            act = rng.integers(0, 6, size=3)
            x, y = a.step(act), s.step(act)
            for p, q in zip(x[:4], y[:4]):
                assert np.array_equal(p, q)
            assert_infos_equal(x[4], y[4])
    finally:
        a.close()
        s.close()


@pytest.mark.parametrize("env_id,kwargs", [("smarttaxi/Taxi-v4", {"is_rainy": True, "fickle_passenger": True}),
                                           ("smarttaxi/WeatherTaxi-v0", {"reward": "income"})])
def test_made_envs_pickle_with_their_generator(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    env.reset(seed=12)
    for act in (4, 0, 1, 2, 2):
        env.step(act)
    clone = pickle.loads(pickle.dumps(env))
    rng = np.random.default_rng(2)
    for _ in range(400):
        act = int(rng.integers(0, 6))
        x, y = env.step(act), clone.step(act)
        assert x[:4] == y[:4] and x[4]["prob"] == y[4]["prob"]
        if x[2] or x[3]:
            assert env.reset()[0] == clone.reset()[0]


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_weather_vector_equals_gymnasiums_sync_vector_env(mode):
    gm = {"next_step": gymnasium.vector.AutoresetMode.NEXT_STEP, "same_step": gymnasium.vector.AutoresetMode.SAME_STEP,
          "disabled": gymnasium.vector.AutoresetMode.DISABLED}[mode]
    n, kwargs = 4, {"reward": "income"}
    g = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("smarttaxi/WeatherTaxi-v0", max_episode_steps=25, **kwargs)] * n,
                                       autoreset_mode=gm)
    v = smarttaxi.VectorWeatherTaxiEnv(n, autoreset_mode=mode, max_episode_steps=25, **kwargs)
    x, y = g.reset(seed=21), v.reset(seed=21)
    assert np.array_equal(x[0], y[0])
    assert_infos_equal(x[1], y[1])
    rng = np.random.default_rng(3)
    done = np.zeros(n, dtype=bool)
    for _ in range(300):
        if mode == "disabled" and done.any():
            x, y = g.reset(options={"reset_mask": done}), v.reset(options={"reset_mask": done})
            assert np.array_equal(x[0], y[0])
            assert_infos_equal(x[1], y[1])
        a = rng.integers(0, 6, size=n)
        x, y = g.step(a), v.step(a)
        for p, q in zip(x[:4], y[:4]):
            assert p.dtype == q.dtype and np.array_equal(p, q)
        assert_infos_equal(x[4], y[4])
        done = x[2] | x[3]
