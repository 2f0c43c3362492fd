"""VectorTaxiEnv against a reference: Gymnasium's SyncVectorEnv loop (vector/sync_vector_env.py,
1.x) written out here over smarttaxi.make envs, run sub-env by sub-env, for every autoreset
mode (against Gymnasium's own SyncVectorEnv: test_gymnasium.py, where Gymnasium is importable)."""

import pickle

import numpy as np
import pytest

import smarttaxi


class ReferenceSync:
    """SyncVectorEnv's reset/step/_add_info, transcribed (the parts Taxi's infos use)."""

    def __init__(self, n, mode, env_id="Taxi-v3", **kwargs):
        self.envs = [smarttaxi.make(env_id, **kwargs) for _ in range(n)]
        self.n, self.mode = n, mode
        self.autoreset = np.zeros(n, dtype=bool)
        self.obs = np.zeros(n, dtype=np.int64)  # SyncVectorEnv's _env_obs: each sub-env's current observation

    def _add(self, infos, info, i):
        for k, v in info.items():
            if k == "final_obs":
                arr = infos.get(k, np.full(self.n, None, dtype=object))
                arr[i] = v
            elif isinstance(v, dict):
                arr = self._add(infos.get(k, {}), v, i)
            else:
                if k not in infos:
                    arr = np.zeros((self.n, *v.shape), dtype=v.dtype) if isinstance(v, np.ndarray) else np.zeros(self.n, dtype=type(v))
                else:
                    arr = infos[k]
                arr[i] = v
            m = infos.get("_" + k, np.zeros(self.n, dtype=bool))
            m[i] = True
            infos[k], infos["_" + k] = arr, m
        return infos

    def reset(self, seed=None):
        seeds = [None] * self.n if seed is None else [seed + i for i in range(self.n)]
        obs, infos = np.zeros(self.n, dtype=np.int64), {}
        for i, e in enumerate(self.envs):
            obs[i], info = e.reset(seed=seeds[i])
            infos = self._add(infos, info, i)
        self.autoreset[:] = False
        self.obs = obs.copy()
        return obs, infos

    def reset_masked(self, mask):
        """reset(options={"reset_mask": mask}): the masked sub-envs reset, the others keep their
        observation; the infos are the reset ones'."""
        infos = {}
        for i in np.flatnonzero(mask):
            self.obs[i], info = self.envs[i].reset()
            infos = self._add(infos, info, i)
        self.autoreset[mask] = False
        return self.obs.copy(), infos

    def step(self, actions):
        obs = np.zeros(self.n, dtype=np.int64)
        rew = np.zeros(self.n)
        term = np.zeros(self.n, dtype=bool)
        trunc = np.zeros(self.n, dtype=bool)
        infos = {}
        for i, e in enumerate(self.envs):
            if self.mode == "next_step" and self.autoreset[i]:
                obs[i], info = e.reset()
            else:
                o, rew[i], term[i], trunc[i], info = e.step(int(actions[i]))
                obs[i] = o
                if self.mode == "same_step" and (term[i] or trunc[i]):
                    infos = self._add(infos, {"final_obs": o, "final_info": info}, i)
                    obs[i], info = e.reset()
            infos = self._add(infos, info, i)
        self.autoreset = term | trunc
        self.obs = obs.copy()
        return obs, rew, term, trunc, infos


def assert_infos_equal(a, b):
    assert set(a) == set(b)
    for k in a:
        if isinstance(a[k], dict):
            assert_infos_equal(a[k], b[k])
        else:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
            assert list(a[k].tolist()) == list(b[k].tolist()), k


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("kwargs", [{}, {"is_rainy": True, "fickle_passenger": True}])
def test_vector_equals_the_reference_step_for_step(mode, kwargs):
    n = 7
    vec = smarttaxi.VectorTaxiEnv(n, autoreset_mode=mode, max_episode_steps=30, **kwargs)
    ref = ReferenceSync(n, mode, max_episode_steps=30, **kwargs)
    rng = np.random.default_rng(5)
    o1, i1 = vec.reset(seed=100)
    o2, i2 = ref.reset(seed=100)
    assert o1.dtype == np.int64 and np.array_equal(o1, o2)
    assert_infos_equal(i1, i2)
    ended = 0
    for _ in range(400):
        actions = rng.integers(0, 6, size=n)
        if mode == "disabled":
            done = ref.autoreset.copy()
            if done.any():
                ended += int(done.sum())
                o1, i1 = vec.reset(options={"reset_mask": done})
                o2, i2 = ref.reset_masked(done)
                assert np.array_equal(o1, o2)  # the sub-envs not reset keep their observation
                assert_infos_equal(i1, i2)
        r1 = vec.step(actions)
        r2 = ref.step(actions)
        for x, y in zip(r1[:4], r2[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert_infos_equal(r1[4], r2[4])
        ended += int((r2[2] | r2[3]).sum()) if mode != "disabled" else 0
    assert ended > 10  # episodes did end (time limit 30) and were reset


def test_vector_errors_and_pickle():
    vec = smarttaxi.VectorTaxiEnv(3)
    with pytest.raises(smarttaxi.ResetNeeded):
        vec.step(np.zeros(3, dtype=np.int64))
    vec.reset(seed=1)
    with pytest.raises(ValueError):
        vec.step(np.zeros(4, dtype=np.int64))
    with pytest.raises(TypeError):
        vec.step(np.zeros(3, dtype=np.float64))
    with pytest.raises(ValueError):
        vec.step(np.array([0, 6, 1]))
    with pytest.raises(ValueError):
        smarttaxi.VectorTaxiEnv(2, autoreset_mode="sometimes")
    # Gymnasium's names of the modes (SyncVectorEnv's strings) are taken too, and the same mode.
    for gym_name, name in (("NextStep", "next_step"), ("SameStep", "same_step"), ("Disabled", "disabled")):
        assert smarttaxi.VectorTaxiEnv(2, autoreset_mode=gym_name)._args["autoreset_mode"] == name
    # It has no render: asking for one is an error, not dropped.
    with pytest.raises(ValueError, match="does not render"):
        smarttaxi.VectorWeatherTaxiEnv(2, render_mode="ansi")
    vec.step(np.array([1, 2, 3]))
    clone = pickle.loads(pickle.dumps(vec))
    for _ in range(50):
        a = np.array([0, 4, 5])
        x, y = vec.step(a), clone.step(a)
        assert all(np.array_equal(p, q) for p, q in zip(x[:4], y[:4]))


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
@pytest.mark.parametrize("kwargs", [{}, {"reward": "income", "weather_blind": True, "weather_change": "episode"}])
def test_weather_vector_equals_the_reference_step_for_step(mode, kwargs):
    n = 6
    vec = smarttaxi.VectorWeatherTaxiEnv(n, autoreset_mode=mode, max_episode_steps=30, **kwargs)
    ref = ReferenceSync(n, mode, "WeatherTaxi-v0", max_episode_steps=30, **kwargs)
    rng = np.random.default_rng(8)
    o1, i1 = vec.reset(seed=50)
    o2, i2 = ref.reset(seed=50)
    assert np.array_equal(o1, o2) and set(i1) >= {"weather", "fare", "income", "_weather"}
    assert_infos_equal(i1, i2)
    aware = {k: v for k, v in kwargs.items() if k != "weather_blind"}
    policy = smarttaxi.solve(smarttaxi.WeatherTaxiEnv(**aware))["policy"]  # mostly optimal actions: trips get paid
    paid = 0
    for t in range(500):
        actions = np.array([policy[e.unwrapped.s] for e in ref.envs])
        explore = rng.random(n) < 0.2
        actions[explore] = rng.integers(0, 6, size=int(explore.sum()))
        if mode == "disabled":
            done = ref.autoreset.copy()
            if done.any():
                o1, i1 = vec.reset(options={"reset_mask": done})
                o2, i2 = ref.reset_masked(done)
                assert np.array_equal(o1, o2)
                assert_infos_equal(i1, i2)
        if t == 250:
            vec = pickle.loads(pickle.dumps(vec))  # mid-episode: generators and open trips go along
        r1 = vec.step(actions)
        r2 = ref.step(actions)
        for x, y in zip(r1[:4], r2[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert_infos_equal(r1[4], r2[4])
        paid += int((r1[4]["fare"] > 0).sum())
        if "final_info" in r1[4]:  # same_step: the drop-off's info is the final info
            paid += int((r1[4]["final_info"]["fare"] > 0).sum())
    assert paid > 0
    assert vec.single_observation_space.n == (500 if kwargs else 1500)


def test_a_masked_reset_keeps_the_others_observation():
    # Gymnasium's SyncVectorEnv (vector/sync_vector_env.py: _env_obs) returns each sub-env not
    # reset at the observation its last step gave.
    for vec in (smarttaxi.VectorTaxiEnv(2, autoreset_mode="disabled"),
                smarttaxi.VectorWeatherTaxiEnv(2, autoreset_mode="disabled")):
        first, _ = vec.reset(seed=0)
        stepped = vec.step(np.array([0, 1]))[0]
        assert stepped[1] != first[1]  # the step moved sub-env 1, so a stale answer shows
        obs, infos = vec.reset(options={"reset_mask": np.array([True, False])})
        assert obs[1] == stepped[1]
        assert infos["_prob"].tolist() == [True, False]


def test_threads_stepping_one_vector_env_take_turns():
    # The step runs without the GIL; two threads on one env must not race on its sub-envs.
    import threading

    vec = smarttaxi.VectorTaxiEnv(2000, autoreset_mode="same_step", max_episode_steps=3)
    vec.reset(seed=0)
    errors = []

    def work():
        try:
            for _ in range(200):
                vec.step(np.full(2000, 4))
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    # 600 steps of 3-step episodes: every sub-env is where 600 steps from the seed put it.
    ref = smarttaxi.VectorTaxiEnv(2000, autoreset_mode="same_step", max_episode_steps=3)
    ref.reset(seed=0)
    for _ in range(600):
        ref.step(np.full(2000, 4))
    assert np.array_equal(vec.step(np.full(2000, 4))[0], ref.step(np.full(2000, 4))[0])


def test_seeds_as_an_array_and_bad_seeds_say_what_they_are():
    v = smarttaxi.VectorTaxiEnv(2)
    assert np.array_equal(v.reset(seed=np.array([1, 2]))[0], v.reset(seed=[1, 2])[0])  # any sequence, as Gymnasium
    with pytest.raises(TypeError, match="got ndarray"):  # was "seed '<NULL>' is not a ... integer"
        v.reset(seed=[np.array([1, 2]), 3])
    with pytest.raises(TypeError, match="got float"):
        v.reset(seed=1.5)
