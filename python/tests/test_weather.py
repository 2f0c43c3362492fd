"""smarttaxi.WeatherTaxiEnv: step for step the CLI's `smart-taxi rollout --weather` (obs, reward,
flags, prob, mask, weather, fare, income), fares and income rewards computed by hand from the
tariff, the table and its geometry, errors, pickling, and training equal to `smart-taxi train
--weather`."""

import copy
import csv
import io
import json
import os
import pickle
import subprocess

import numpy as np
import pytest

import smarttaxi

CLI = os.environ.get("SMARTTAXI_CLI")
needs_cli = pytest.mark.skipif(CLI is None, reason="run by ctest, which names the CLI (SMARTTAXI_CLI)")

# Python arguments -> the CLI's flags for the same env.
CASES = [
    ({}, []),
    ({"weather": "snowy"}, ["--weather-fixed", "snowy"]),
    ({"weather_change": "episode", "reward": "income"}, ["--weather-change", "episode", "--reward", "income"]),
    ({"reward": "income", "flag_drop": 2.5, "per_cell": 0.6, "per_idle_step": 0.35, "surcharge_rainy": 0.75,
      "surcharge_snowy": 4.0, "tip_share": 0.15, "cost_per_move": 0.1, "illegal_fine": 7.0},
     ["--reward", "income", "--flag-drop", "2.50", "--per-cell", "0.60", "--per-idle-step", "0.35",
      "--surcharge-rainy", "0.75", "--surcharge-snowy", "4.00", "--tip-share", "0.15", "--cost-per-move", "0.10",
      "--illegal-fine", "7.00"]),
]


def drive(env, seed, steps, rng):
    """The optimal policy with 20% random actions in even episodes, random actions in odd ones
    (so trips, illegal actions and the time limit all happen), reset after an episode ends;
    returns the commands and what the env gave."""
    policy = smarttaxi.solve(env)["policy"]
    commands, got = [f"reset {seed}"], [env.reset(seed=seed)]
    episode = 0
    for _ in range(steps):
        if len(got[-1]) == 5 and (got[-1][2] or got[-1][3]):
            commands.append("reset")
            got.append(env.reset())
            episode += 1
            continue
        explore = 1.0 if episode % 2 else 0.2
        a = int(rng.integers(0, 6)) if rng.random() < explore else int(policy[got[-1][0]])
        commands.append(str(a))
        got.append(env.step(a))
    return commands, got


@needs_cli
@pytest.mark.parametrize("kwargs,flags", CASES)
def test_rollout_equals_the_cli_step_for_step(kwargs, flags):
    env = smarttaxi.make("WeatherTaxi-v0", **kwargs)
    commands, got = drive(env, 11, 3000, np.random.default_rng(3))
    p = subprocess.run([CLI, "rollout", "--weather", *flags], input="\n".join(commands) + "\n", capture_output=True,
                       text=True, check=True)
    rows = list(csv.DictReader(io.StringIO(p.stdout)))
    assert len(rows) == len(got)
    income_mode = kwargs.get("reward") == "income"
    fares = 0
    for r, g in zip(rows, got):
        if r["action"] == "-1":
            obs, info = g
            reward, terminated, truncated = 0, False, False
        else:
            obs, reward, terminated, truncated, info = g
            assert type(reward) is (float if income_mode else int)
            assert type(terminated) is bool and type(truncated) is bool
        assert type(obs) is int and type(info["prob"]) is float and type(info["fare"]) is float
        assert (obs, float(reward), terminated, truncated) == (
            int(r["obs"]), float(r["reward"]), r["terminated"] == "1", r["truncated"] == "1"), r
        assert info["prob"] == float(r["prob"]), r
        assert "".join(str(x) for x in info["action_mask"]) == r["action_mask"], r
        assert smarttaxi.WEATHERS[info["weather"]] == r["weather"], r
        assert (info["fare"], info["income"]) == (float(r["fare"]), float(r["income"])), r
        fares += info["fare"] > 0
    assert fares >= 3  # trips were paid
    assert any(r["truncated"] == "1" for r in rows)  # the 200-step TimeLimit as the CLI's


def test_fixed_sunny_is_taxi_v3_step_for_step():
    # Sunny: forward 1.0, no fickleness, no bonus: the weather env is Taxi-v3 (docs/fares-and-weather.md).
    w, t = smarttaxi.WeatherTaxiEnv(weather="sunny"), smarttaxi.TaxiEnv()
    rng = np.random.default_rng(0)
    for seed in (0, 1, 2**70):
        assert w.reset(seed=seed)[0] == t.reset(seed=seed)[0]
        for _ in range(300):
            a = int(rng.integers(0, 6))
            x, y = w.step(a), t.step(a)
            assert x[:4] == y[:4] and x[4]["prob"] == y[4]["prob"]
            assert np.array_equal(x[4]["action_mask"], y[4]["action_mask"]) and x[4]["weather"] == 0


# Taxi at R (0, 0), passenger waiting at R, destination G (0, 4); a shortest route of 8 cells:
# South, South, East, East, North, North, East, East, with the wall between columns 1 and 2 in rows 0-1.
ROUTE = [0, 0, 2, 2, 1, 1, 2, 2]


def trip(env):
    env.reset(seed=0)
    env.s = env.encode(0, 0, 0, 1, "sunny")
    steps = [env.step(4)] + [env.step(a) for a in ROUTE] + [env.step(5)]
    assert env.decode(env.s)[:2] == (0, 4) and steps[-1][2]  # delivered
    return steps


def test_fare_and_income_of_one_trip_by_hand():
    # Default tariff: fare = flag drop 3.00 + 8 cells x 0.70 = 8.60, no idle minute, no surcharge in sun.
    steps = trip(smarttaxi.WeatherTaxiEnv(weather="sunny"))
    assert [s[4]["fare"] for s in steps] == [0.0] * 9 + [8.60]
    assert [s[4]["income"] for s in steps] == [0.0] + [-0.05] * 8 + [8.60]  # 0.05 per move
    assert [s[1] for s in steps] == [-1] * 9 + [20]  # gym reward, sunny bonus 0
    # A tariff of one's own, income reward: tip 10% of (2.50 + 8 x 0.60) = 0.73.
    tariff = dict(flag_drop=2.50, per_cell=0.60, tip_share=0.1, cost_per_move=0.10)
    steps = trip(smarttaxi.WeatherTaxiEnv(weather="sunny", reward="income", **tariff))
    assert steps[-1][4]["fare"] == 8.03 and sum(s[4]["income"] for s in steps) == pytest.approx(8.03 - 0.80, abs=1e-12)
    # The income reward pays the upfront shortest-route fare (tip on flag and distance, unrounded)
    # less 0.10 per move: over the trip exactly (2.50 + 8 x 0.60) x 1.1 - 8 x 0.10.
    assert all(type(s[1]) is float for s in steps)
    assert sum(s[1] for s in steps) == pytest.approx((2.50 + 8 * 0.60) * 1.1 - 8 * 0.10, abs=1e-12)
    # An illegal pickup costs the fine.
    env = smarttaxi.WeatherTaxiEnv(weather="sunny", reward="income", illegal_fine=7.25)
    env.reset(seed=0)
    env.s = env.encode(2, 2, 0, 1, "sunny")
    assert env.step(4)[1] == -7.25


def test_a_rainy_fare_counts_cells_idle_minutes_and_the_surcharge():
    # Fixed rain: moves slip (0.8 forward) and bump walls; the meter charges every cell driven and
    # every idle minute aboard, plus the rainy surcharge, at the drop-off.
    env = smarttaxi.WeatherTaxiEnv(weather="rainy")
    rng = np.random.default_rng(1)
    checked = 0
    for seed in range(40):
        obs, _ = env.reset(seed=seed)
        cells = idle = 0
        aboard = False
        for _ in range(400):
            row, col, p, d, _ = env.decode(obs)
            aboard = p == 4
            a = int(rng.integers(0, 4)) if aboard or rng.random() < 0.8 else int(rng.integers(4, 6))
            if aboard and (row, col) == env.locs[d] and rng.random() < 0.5:
                a = 5
            elif not aboard and p < 4 and (row, col) == env.locs[p]:
                a = 4
            obs, reward, terminated, _, info = env.step(a)
            if aboard and not terminated and env.decode(obs)[2] == 4:
                if env.decode(obs)[:2] != (row, col) and a < 4:
                    cells += 1
                else:
                    idle += 1
            if terminated:
                assert info["fare"] == round(3.00 + 0.70 * cells + 0.70 * idle + 1.00, 2), (seed, cells, idle)
                assert info["income"] == info["fare"]  # a drop-off costs nothing to run
                checked += 1
                break
            assert info["fare"] == 0.0 and info["income"] == (-0.05 if a < 4 else 0.0)
    assert checked >= 5


def test_observation_space_encode_decode_and_masks():
    env = smarttaxi.WeatherTaxiEnv()
    assert env.observation_space.n == 1500 and env.action_space.n == 6
    s = env.encode(2, 1, 0, 1, "snowy")
    assert s == 2 * 500 + smarttaxi.TaxiEnv().encode(2, 1, 0, 1) and env.encode(2, 1, 0, 1, 2) == s
    assert env.decode(s) == (2, 1, 0, 1, 2)
    # Snow closes the street east of (2, 1): East is masked there in snow only.
    assert env.action_mask(s)[2] == 0 and env.action_mask(env.encode(2, 1, 0, 1, "sunny"))[2] == 1
    P = env.P
    assert len(P) == 1500 and all(abs(sum(p for p, *_ in P[x][a]) - 1.0) < 1e-12 for x in (0, 777, 1499) for a in range(6))
    d = env.initial_state_distrib
    assert d.shape == (1500,) and abs(d.sum() - 1.0) < 1e-12
    # The stationary distribution of the default chain: 4/7 sunny, 2/7 rainy, 1/7 snowy.
    assert [d[w * 500:(w + 1) * 500].sum() for w in range(3)] == pytest.approx([4 / 7, 2 / 7, 1 / 7], abs=1e-9)
    blind = smarttaxi.WeatherTaxiEnv(weather_blind=True)
    assert blind.observation_space.n == 500 and blind.decode(328) == (3, 1, 2, 0)
    assert blind.encode(3, 1, 2, 0) == 328 and blind.initial_state_distrib.shape == (500,)
    with pytest.raises(AttributeError, match="weather-blind"):
        blind.P
    assert len(blind.transitions()) == 1500
    # Same seeds, same draws: the blind observation is the aware one mod 500.
    rng = np.random.default_rng(2)
    assert blind.reset(seed=5)[0] == env.reset(seed=5)[0] % 500
    for _ in range(500):
        a = int(rng.integers(0, 6))
        x, y = blind.step(a), env.step(a)
        assert x[0] == y[0] % 500 and x[1:4] == y[1:4] and x[4]["fare"] == y[4]["fare"]


def test_render_shows_the_weather_map():
    # The taxi on R, so the middle row has no colour codes: snow's closure is a wall there.
    for weather, row2 in (("snowy", "| : | : : |"), ("sunny", "| : : : : |")):
        env = smarttaxi.WeatherTaxiEnv(render_mode="ansi", weather=weather)
        env.reset(seed=0)
        env.s = env.encode(0, 0, 0, 1, weather)
        text = env.render()
        assert text.endswith(f"  Weather: {weather}\n") and text.splitlines()[3] == row2, text
    img = smarttaxi.WeatherTaxiEnv(render_mode="rgb_array")
    img.reset(seed=0)
    assert img.render().shape == (350, 550, 3)


def test_bad_arguments_raise_value_error_with_the_name():
    for kwargs, message in [
        ({"weather": "foggy"}, "weather must be 'changing', 'sunny', 'rainy' or 'snowy', got 'foggy'"),
        ({"weather_change": "hourly"}, "weather_change must be 'step' or 'episode'"),
        ({"reward": "steps"}, "reward must be 'gym' or 'income'"),
        ({"flag_drop": -1}, "flag_drop must be a finite, non-negative amount of dollars"),
        ({"per_cell": float("nan")}, "per_cell must be a finite"),
        ({"cost_per_move": 0.051}, "cost_per_move must be a whole number of cents"),
        ({"tip_share": 1.5}, r"tip_share must be in \[0, 1\]"),
        ({"render_mode": "human"}, "render_mode must be"),
    ]:
        with pytest.raises(ValueError, match=message):
            smarttaxi.WeatherTaxiEnv(**kwargs)
    with pytest.raises(TypeError, match="surcharge_snowy must be a number"):
        smarttaxi.WeatherTaxiEnv(surcharge_snowy="2.50")
    env = smarttaxi.WeatherTaxiEnv()
    with pytest.raises(smarttaxi.ResetNeeded):
        env.step(0)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="actions are 0..5"):
        env.step(6)
    with pytest.raises(TypeError):
        env.step(1.0)
    with pytest.raises(ValueError, match="weather .* is part of the state"):
        env.encode(0, 0, 0, 1)
    with pytest.raises(ValueError, match="unknown weather"):
        env.encode(0, 0, 0, 1, "foggy")
    with pytest.raises(ValueError, match="out of range"):
        env.decode(1500)
    with pytest.raises(ValueError):
        env.s = 1500
    with pytest.raises(ValueError, match="no weather"):
        smarttaxi.WeatherTaxiEnv(weather_blind=True).encode(0, 0, 0, 1, 0)


def test_pickle_and_deepcopy_mid_trip_keep_the_meter():
    env = smarttaxi.WeatherTaxiEnv(weather="rainy", reward="income")
    env.reset(seed=0)
    env.s = env.encode(0, 0, 0, 1, "rainy")
    for a in [4, 0, 0, 2]:
        env.step(a)
    policy = smarttaxi.solve(smarttaxi.WeatherTaxiEnv(weather="rainy"))["policy"]
    for make_clone in (lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy):
        clone = make_clone(env)
        assert clone.s == env.s and clone.lastaction == env.lastaction
        rng = np.random.default_rng(4)
        paid = 0
        for _ in range(300):
            a = int(rng.integers(0, 6)) if rng.random() < 0.2 else int(policy[env.s])
            x, y = clone.step(a), env.step(a)
            assert x[:4] == y[:4] and x[4]["fare"] == y[4]["fare"] and x[4]["income"] == y[4]["income"]
            paid += x[4]["fare"] > 0
            if x[2]:
                clone.reset(), env.reset()
        assert paid > 0
    fresh = pickle.loads(pickle.dumps(smarttaxi.WeatherTaxiEnv(weather_blind=True)))  # before any reset
    assert fresh.weather_blind and fresh.reset(seed=3)[0] == smarttaxi.WeatherTaxiEnv().reset(seed=3)[0] % 500


@needs_cli
@pytest.mark.parametrize("algo,flags,kwargs", [
    ("q-learning", ["--weather", "--reward", "income"], {"reward": "income"}),
    ("dyna-q", ["--weather-blind"], {"weather_blind": True}),
    ("sarsa", ["--weather-fixed", "snowy", "--reward", "income", "--config", "FARE"],
     {"weather": "snowy", "reward": "income", "flag_drop": 2.5, "per_cell": 0.8, "surcharge_snowy": 4.0}),
])
def test_train_on_the_weather_env_equals_the_cli(tmp_path, algo, flags, kwargs):
    fare = tmp_path / "fare.toml"
    fare.write_text("[fare]\nflag_drop = 2.50\nper_cell = 0.80\nweather_surcharge = { snowy = 4.00 }\n")
    flags = [str(fare) if f == "FARE" else f for f in flags]
    out = tmp_path / "run"
    subprocess.run([CLI, "train", "--algo", algo, "--episodes", "300", "--seed", "5", *flags, "--no-db", "--no-plots",
                    "--quiet", "--out", str(out)], check=True, capture_output=True)
    r = smarttaxi.train(algo, env=smarttaxi.WeatherTaxiEnv(**kwargs), episodes=300, seed=5)
    run = smarttaxi.load_run(out)
    S = 500 if kwargs.get("weather_blind") else 1500
    assert r.q_table.shape == (S, 6)
    assert np.array_equal(run.q_table, r.q_table) and np.array_equal(run.policy, r.policy)
    assert np.array_equal(run.metrics["return"], r.metrics["return"])
    assert run.metrics["income"] == pytest.approx(r.metrics["fare"] - r.metrics["cost"], abs=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    for k in ("steps", "trips", "unpaid_trips", "fare", "cost", "net", "net_per_100_steps"):
        assert r.income[k] == pytest.approx(summary["income"][k], abs=1e-9), k
    for w in smarttaxi.WEATHERS:
        assert r.income["by_weather"][w]["net"] == pytest.approx(summary["income"]["by_weather"][w]["net"], abs=1e-9)
    ex = summary["exact_evaluation"]
    assert r.evaluation["exact_return"] == pytest.approx(ex["greedy_mean_return"], abs=1e-12)
    assert r.evaluation["optimum"] == pytest.approx(ex["optimal_mean_return"], abs=1e-12)
    assert r.evaluation["sampled_mean_return"] == pytest.approx(ex["sampled_mean_return"], abs=1e-12)
    assert np.isfinite(r.evaluation["income_per_episode"]) and r.evaluation["steps_per_episode"] > 0


def test_solve_and_evaluate_the_weather_env():
    env = smarttaxi.WeatherTaxiEnv()
    s = smarttaxi.solve(env)
    assert s["v"].shape == (1500,) and not s["deterministic"]
    e = smarttaxi.evaluate(s["policy"], env)
    assert e["optimal"] and e["gap"] == pytest.approx(0.0, abs=1e-9)
    assert e["income_per_episode"] > 0 and e["trips_per_episode"] > 0 and set(e["by_weather"]) == set(smarttaxi.WEATHERS)
    # A weather-blind policy is one action per taxi state.
    blind = smarttaxi.WeatherTaxiEnv(weather_blind=True)
    b = smarttaxi.evaluate(s["policy"][:500], blind)
    assert b["exact_return"] < smarttaxi.solve(blind)["optimum"]
    with pytest.raises(ValueError, match=r"shape \(1500,\)"):
        smarttaxi.evaluate(s["policy"][:500], env)
    with pytest.raises(TypeError, match="WeatherTaxiEnv"):
        smarttaxi.solve(env="weather")
