"""Errors, pickling and deep copies, the rgb picture, the stand-in spaces."""

import copy
import math
import pickle

import numpy as np
import pytest

import smarttaxi


def test_errors_are_python_exceptions():
    env = smarttaxi.TaxiEnv()
    with pytest.raises(smarttaxi.ResetNeeded):
        env.step(0)
    assert issubclass(smarttaxi.ResetNeeded, RuntimeError)
    env.reset(seed=1)
    for bad in (6, -1, 10**30):
        with pytest.raises(ValueError, match="actions are 0..5"):
            env.step(bad)
    for bad in (1.0, math.nan, "1", None, [1]):
        with pytest.raises(TypeError):
            env.step(bad)
    env.step(np.int64(2))  # NumPy integers are actions
    env.step(np.array(2))  # and 0-d integer arrays
    with pytest.raises(TypeError, match=r"action must be an int in 0..5, got ndarray array\(\[1\]\)"):
        env.step(np.array([1]))  # was NumPy's "only integer scalar arrays can be converted to a scalar index"
    with pytest.raises(ValueError, match="invalid action 18446744073709551615"):
        env.step(np.uint64(2**64 - 1))  # the message names the action
    with pytest.raises(ValueError):
        env.reset(seed=-1)
    with pytest.raises(TypeError):
        env.reset(seed=1.5)
    # NumPy arrays that are not one integer: a TypeError (it was a segfault), for every env.
    for e in (env, smarttaxi.WeatherTaxiEnv()):
        for bad in (np.array([42]), np.array([[42]]), np.array(42.0), np.array("x"), np.array([], dtype=np.int64)):
            with pytest.raises(TypeError, match="seed must be"):
                e.reset(seed=bad)
    assert env.reset(seed=np.array(42))[0] == env.reset(seed=42)[0]  # a 0-d integer array is a seed
    with pytest.raises(ValueError):
        smarttaxi.TaxiEnv(version="v5")
    # On/off settings are bools (or 0/1), not truth values: "False" was a rainy env.
    for kw in ({"is_rainy": "False"}, {"fickle_passenger": "no"}, {"is_rainy": 2}, {"is_rainy": None}):
        with pytest.raises(TypeError, match="must be True or False"):
            smarttaxi.TaxiEnv(**kw)
        with pytest.raises(TypeError, match="must be True or False"):
            smarttaxi.make("Taxi-v3", **kw)
    with pytest.raises(TypeError, match="is_rainy must be True or False"):
        smarttaxi.VectorTaxiEnv(2, is_rainy="yes")
    assert smarttaxi.TaxiEnv(is_rainy=np.bool_(True)).is_rainy is True
    assert smarttaxi.TaxiEnv(fickle_passenger=1).fickle_passenger is True
    with pytest.raises(TypeError, match="weather_blind must be True or False"):
        smarttaxi.WeatherTaxiEnv(weather_blind="False")
    with pytest.raises(ValueError):
        smarttaxi.TaxiEnv(rainy_probability=0.5)  # v4 only
    with pytest.raises(ValueError):
        env.s = 500
    with pytest.raises(ValueError):
        env.action_mask(-3)


def test_pickle_and_deepcopy_continue_the_generator():
    env = smarttaxi.make("Taxi-v4", is_rainy=True, fickle_passenger=True).unwrapped
    env.reset(seed=123)
    for a in (1, 1, 2, 4):
        env.step(a)
    for make_clone in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        clone = make_clone(env)
        assert clone.s == env.s and clone.lastaction == env.lastaction
        for a in (0, 3, 3, 1, 5, 2, 2, 0):
            assert clone.step(a)[:4] == env.step(a)[:4]
        assert clone.reset()[0] == env.reset()[0]


def test_rgb_array_is_a_picture_of_the_state():
    env = smarttaxi.TaxiEnv(render_mode="rgb_array")
    env.reset(seed=3)
    img = env.render()
    assert img.shape == (350, 550, 3) and img.dtype == np.uint8
    row, col, _, _ = env.decode(env.s)
    # the taxi's box is drawn at Gymnasium's cell position ((2 col + 1) * 50, (row + 1) * 50)
    y, x = (row + 1) * 50 + 25, (2 * col + 1) * 50 + 25
    assert tuple(img[y, x]) in {(250, 200, 0), (40, 170, 60)}
    env.s = env.encode(0, 0, 4, 1)  # passenger aboard: a green taxi on R
    img2 = env.render()
    assert tuple(img2[75, 75]) == (40, 170, 60)
    assert not np.array_equal(img, img2)


def test_spaces_sample_and_contain():
    env = smarttaxi.TaxiEnv()
    env.action_space.seed(0)
    acts = {int(env.action_space.sample()) for _ in range(200)}
    assert acts == set(range(6))
    assert 5 in env.action_space and 6 not in env.action_space and 499 in env.observation_space
    mask = np.array([0, 0, 1, 0, 0, 1], dtype=np.int8)
    assert {int(env.action_space.sample(mask=mask)) for _ in range(50)} == {2, 5}


@pytest.mark.skipif(smarttaxi.HAVE_GYMNASIUM, reason="the stand-in spaces; with Gymnasium they are Gymnasium's")
def test_stand_in_spaces_draw_as_gymnasiums():
    # Recorded from Gymnasium 1.2.3's spaces (gymnasium/spaces/discrete.py, multi_discrete.py),
    # 2026-12-24: Discrete(6) and MultiDiscrete([6] * 5) seeded 0, their first draws.
    d = smarttaxi.TaxiEnv().action_space
    assert d.seed(0) == 0
    assert [int(d.sample()) for _ in range(5)] == [5, 3, 3, 1, 1]
    m = smarttaxi.VectorTaxiEnv(5).action_space
    assert m.seed(0) == 0
    assert m.sample().tolist() == [3, 1, 0, 0, 4]
    masks = tuple(np.array([0, 1, 1, 0, 0, 1], dtype=np.int8) for _ in range(5))
    assert set(m.sample(mask=masks).tolist()) <= {1, 2, 5}
    p = np.array([0, 0, 0, 1.0, 0, 0])
    assert int(d.sample(probability=p)) == 3
    assert True in d  # a bool is an int, as in Gymnasium
    for bad in (np.array([2, 0, 0, 0, 0, 0], dtype=np.int8), np.array([1, 0, 0, 0, 0, 0])):
        with pytest.raises(ValueError):
            d.sample(mask=bad)
    with pytest.raises(TypeError):
        d.seed(1.5)


@pytest.mark.skipif(smarttaxi.HAVE_GYMNASIUM, reason="make without Gymnasium; with it, gymnasium.make")
def test_make_wraps_as_gymnasium_make():
    # Gymnasium's make (envs/registration.py): max_episode_steps None = the registered 200, -1 =
    # no TimeLimit; the wrapper enforces reset before render (OrderEnforcing) and has a spec.
    env = smarttaxi.make("Taxi-v3")
    assert env.spec.id == "smarttaxi/Taxi-v3" and env.spec.max_episode_steps == 200 and env.spec.reward_threshold == 8
    with pytest.raises(smarttaxi.ResetNeeded):
        env.render()
    env.reset(seed=0)
    steps = 0
    while not any(env.step(0)[2:4]):
        steps += 1
    assert steps == 199
    assert isinstance(smarttaxi.make("Taxi-v3", max_episode_steps=-1), smarttaxi.TaxiEnv)
    assert smarttaxi.make("Taxi-v4", max_episode_steps=7).spec.max_episode_steps == 7
    for bad in (0, -2, 2.5):
        with pytest.raises(ValueError, match="max_episode_steps"):
            smarttaxi.make("Taxi-v3", max_episode_steps=bad)
    lenient = smarttaxi.make("Taxi-v3", render_mode="ansi", disable_env_checker=True, disable_render_order_enforcing=True)
    lenient.reset(seed=0)
    assert isinstance(lenient.render(), str)
    with smarttaxi.make("Taxi-v3") as e:
        assert e.get_wrapper_attr("_max_episode_steps") == 200
    with smarttaxi.TaxiEnv() as bare:
        assert bare.spec is None and bare.get_wrapper_attr("version") == "v3"
    with smarttaxi.VectorTaxiEnv(2) as v:
        assert v.unwrapped is v and v.render() is None


def test_help_explains():
    doc = smarttaxi.TaxiEnv.__doc__
    assert "rgb_array" in doc and "TimeLimit" in doc and "ResetNeeded" in doc
    assert "autoreset" in smarttaxi.VectorTaxiEnv.__doc__
    doc = smarttaxi.WeatherTaxiEnv.__doc__
    assert "Discrete(1500)" in doc and "income" in doc and "TimeLimit" in doc and "weather_blind" in doc
    assert "fare" in smarttaxi.VectorWeatherTaxiEnv.__doc__


def test_other_maps_one_passenger():
    # taxi10x10 (docs/worlds.md): 100 cells x 9 passenger places x 8 destinations.
    env = smarttaxi.TaxiEnv(map="taxi10x10")
    assert env.observation_space.n == 7200
    assert len(env.locs) == 8 and env.locs[0] == (0, 0)
    assert env.desc.shape == (12, 21)
    assert env.initial_state_distrib.sum() == pytest.approx(1.0)
    assert np.count_nonzero(env.initial_state_distrib) == 100 * 8 * 7
    obs, info = env.reset(seed=3)
    row, col, pas, dest = env.decode(obs)
    assert pas < 8 and dest < 8 and pas != dest and 0 <= row < 10 and 0 <= col < 10
    assert env.encode(row, col, pas, dest) == obs
    # Every transition of the table is what step gives from that state (deterministic map).
    for a in range(6):
        env.s = obs
        o, r, term, trunc, _ = env.step(a)
        (p, nxt, rew, done), = env.P[obs][a]
        assert (o, r, term) == (nxt, rew, done)
    text = smarttaxi.TaxiEnv(map="taxi10x10", render_mode="ansi")
    text.reset(seed=0)
    assert text.render().splitlines()[0] == "+-------------------+"
    rgb = smarttaxi.TaxiEnv(map="taxi10x10", render_mode="rgb_array")
    rgb.reset(seed=0)
    assert rgb.render().shape == (12 * 50, 21 * 50, 3)
    # The default is Gymnasium's map, and a bad map is one ValueError.
    assert smarttaxi.TaxiEnv().observation_space.n == 500
    with pytest.raises(ValueError, match="walled off"):
        smarttaxi.TaxiEnv(map="+-----+\n|A: |B|\n+-----+\n")
    with pytest.raises(ValueError, match="no such file"):
        smarttaxi.TaxiEnv(map="/nonexistent/map.txt")
    clone = pickle.loads(pickle.dumps(env))
    assert clone.observation_space.n == 7200 and clone.s == env.s


def test_make_passes_on_what_gymnasiums_wrappers_pass_on():
    # The same with Gymnasium (its wrappers) and without (the stand-in TimeLimit): the env's own
    # attributes are the unwrapped env's, or get/set_wrapper_attr's. (The stand-in passed every
    # attribute on, so code that ran without Gymnasium broke with it.)
    m = smarttaxi.make("Taxi-v3")
    m.reset(seed=0)
    assert m.action_space.n == 6 and m.observation_space.n == 500 and m.np_random_seed == 0
    with pytest.raises(AttributeError):
        m.P
    with pytest.raises(AttributeError):
        m.decode(5)
    assert tuple(m.unwrapped.decode(5)) == (0, 0, 1, 1)
    assert m.has_wrapper_attr("P") and not m.has_wrapper_attr("nope")
    assert m.get_wrapper_attr("s") == m.unwrapped.s
    assert m.set_wrapper_attr("s", 5) and m.unwrapped.s == 5  # set on the env that has it
    with pytest.raises(AttributeError):
        m.get_wrapper_attr("nope")


def test_small_mistakes_are_one_clear_error():
    env = smarttaxi.TaxiEnv()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="state id"):
        env.s = 3.7  # was cut to 3
    env.s = np.int64(7)
    assert env.s == 7
    with pytest.raises(TypeError, match="env_id must be a string"):
        smarttaxi.make(5)
    with pytest.raises(ValueError, match=r"num_envs must be in \[1, 2\^24\]"):
        smarttaxi.VectorTaxiEnv(10**12)


def test_np_random_before_the_first_reset_is_gymnasiums():
    # A fresh env's np_random was a fixed stream (the same numbers in every process), and a
    # generator assigned before the first reset was replaced by one from OS entropy there.
    draws = {int(smarttaxi.TaxiEnv().np_random.integers(2**62)) for _ in range(3)}
    assert len(draws) == 3, "seeded from OS entropy, as Gymnasium's"
    for make_env in (smarttaxi.TaxiEnv, smarttaxi.WeatherTaxiEnv, lambda: smarttaxi.make("Taxi-v3")):
        a, b = make_env(), make_env()
        a.np_random = np.random.default_rng(5)
        b.np_random = np.random.default_rng(5)
        assert a.unwrapped.np_random is a.np_random  # through make's TimeLimit too
        assert [a.reset()[0] for _ in range(3)] == [b.reset()[0] for _ in range(3)]
    # Gymnasium 1.2.3: the three resets of an env given default_rng(5) before any reset.
    e = smarttaxi.make("Taxi-v3")
    e.np_random = np.random.default_rng(5)
    assert [e.reset()[0] for _ in range(3)] == [402, 403, 253]


def test_shared_action_mask_cannot_be_made_writeable():
    # The mask arrays are shared by every env (no copy per step): a user's setflags(write=True)
    # and a write changed every env's masks.
    m = smarttaxi.TaxiEnv().reset(seed=0)[1]["action_mask"]
    with pytest.raises(ValueError):
        m.setflags(write=True)
    assert isinstance(m.base, bytes)  # not an array: its owner cannot be made writeable either
    assert smarttaxi.TaxiEnv().reset(seed=0)[1]["action_mask"].tolist() == [1, 1, 0, 0, 0, 0]


def test_a_copy_before_the_first_reset_keeps_the_generator_given():
    a = smarttaxi.TaxiEnv()
    a.np_random = np.random.default_rng(5)
    b, c = copy.deepcopy(a), pickle.loads(pickle.dumps(a))
    assert a.reset()[0] == b.reset()[0] == c.reset()[0] == 402


def test_pickle_keeps_np_random_seed_and_make_checks_the_namespace():
    for env in (smarttaxi.TaxiEnv(), smarttaxi.WeatherTaxiEnv()):
        env.reset(seed=11)
        assert pickle.loads(pickle.dumps(env)).np_random_seed == 11
        assert copy.deepcopy(env).np_random_seed == 11
    with pytest.raises(ValueError, match="unknown env id 'gymnasium/Taxi-v3'"):
        smarttaxi.make("gymnasium/Taxi-v3")
    assert smarttaxi.make("smarttaxi/Taxi-v3").spec.max_episode_steps == 200
