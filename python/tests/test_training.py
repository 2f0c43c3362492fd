"""smarttaxi.train / solve / evaluate / load_run: the core's training path from Python, equal to
the CLI's for the same config and seeds; Ctrl-C and callbacks; the pandas example."""

import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest

import smarttaxi

CLI = os.environ.get("SMARTTAXI_CLI")
EXAMPLES = pathlib.Path(os.environ.get("SMARTTAXI_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2])) / "examples" / "python"


@pytest.mark.skipif(CLI is None, reason="run by ctest, which names the CLI (SMARTTAXI_CLI)")
@pytest.mark.parametrize("algo,episodes,extra", [("dyna-q", 300, []), ("sarsa", 400, []),
                                                 ("q-learning", 300, ["--version", "v4", "--rainy"])])
def test_train_equals_the_cli(tmp_path, algo, episodes, extra):
    out = tmp_path / "run"
    subprocess.run([CLI, "train", "--algo", algo, "--episodes", str(episodes), "--seed", "7", *extra,
                    "--no-db", "--no-plots", "--quiet", "--out", str(out)], check=True, capture_output=True)
    env = smarttaxi.TaxiEnv(version="v4", is_rainy=True) if extra else None
    r = smarttaxi.train(algo, env=env, episodes=episodes, seed=7)
    run = smarttaxi.load_run(out)
    assert np.array_equal(run.q_table, r.q_table)  # -inf where masked, same bits elsewhere
    assert np.array_equal(run.policy, r.policy)
    # Every column both have, in the same dtype (load_run's were int64 and text where train's were
    # float, bool and weather ids), and train's income is metrics.csv's.
    shared = [k for k in r.metrics if k in run.metrics]
    assert {"return", "steps", "success", "fare", "income", "weather", "start"} <= set(shared)
    for k in shared:
        assert np.array_equal(run.metrics[k], r.metrics[k]) and run.metrics[k].dtype == r.metrics[k].dtype, k
    assert run.summary["exact_evaluation"]["greedy_mean_return"] == pytest.approx(r.evaluation["exact_return"], abs=1e-12)
    assert np.array_equal(np.argmax(r.q_table, axis=1), r.policy)
    npy = np.load(out / "q_table.npy")  # the same table bit for bit, as NumPy reads it
    assert npy.dtype == np.float64 and npy.shape == run.q_table.shape
    assert np.array_equal(npy.view(np.uint64), run.q_table.view(np.uint64))
    assert np.array_equal(np.argmax(npy, axis=1), run.policy)


@pytest.mark.skipif(CLI is None, reason="run by ctest, which names the CLI (SMARTTAXI_CLI)")
def test_schedule_keywords_act_as_the_clis_flags(tmp_path):
    # A number for epsilon keeps the preset's decay and sets its start (--epsilon), whatever
    # order the keywords come in; epsilon_decay and epsilon_min are --epsilon-decay/--epsilon-min.
    out = tmp_path / "run"
    subprocess.run([CLI, "train", "--algo", "sarsa", "--preset", "paper", "--epsilon", "0.5", "--epsilon-decay", "0.9",
                    "--epsilon-min", "0.3", "--alpha", "0.2", "--episodes", "40", "--seed", "3", "--no-db", "--no-plots",
                    "--quiet", "--out", str(out)], check=True, capture_output=True)
    run = smarttaxi.load_run(out)
    r = smarttaxi.train("sarsa", preset="paper", episodes=40, seed=3, epsilon_min=0.3, alpha=0.2, epsilon=0.5,
                        epsilon_decay=0.9)
    assert np.array_equal(run.metrics["epsilon"], r.metrics["epsilon"])
    assert r.metrics["epsilon"][1] == 0.45 and r.metrics["epsilon"][-1] == 0.3
    assert np.array_equal(run.q_table, r.q_table)
    paper = smarttaxi.train("sarsa", preset="paper", episodes=3, epsilon=0.5)
    assert list(paper.metrics["epsilon"]) == [0.5, 0.5 * 0.99, 0.5 * 0.99 * 0.99]  # the paper's decay kept
    linear = smarttaxi.train("sarsa", episodes=3, epsilon={"kind": "linear", "start": 1.0, "floor": 0.0, "episodes": 2})
    assert list(linear.metrics["epsilon"]) == [1.0, 0.5, 0.0]
    with pytest.raises(ValueError, match="epsilon_min is the floor of a decaying epsilon.*epsilon_decay"):
        smarttaxi.train("sarsa", episodes=2, epsilon_min=0.1)  # the tuned SARSA's epsilon is constant
    with pytest.raises(ValueError, match="unknown schedule key 'foo'"):
        smarttaxi.train("sarsa", episodes=2, epsilon={"foo": 1})
    # A kind other than the preset's takes none of its settings: an exponential over the tuned
    # SARSA's constant kept its decay 1 (never decayed) and its floor (its value).
    with pytest.raises(ValueError, match="epsilon is exponential here and the preset's is not: give its decay"):
        smarttaxi.train("sarsa", episodes=2, epsilon={"kind": "exponential", "start": 0.5})
    with pytest.raises(ValueError, match=r"the step cap 300 \(--step-cap, step_cap\) is not below the time limit"):
        smarttaxi.train("sarsa", episodes=2, step_cap=300)
    exp = smarttaxi.train("sarsa", episodes=3, epsilon={"kind": "exponential", "start": 0.5, "decay": 0.5})
    assert list(exp.metrics["epsilon"]) == [0.5, 0.25, 0.125]  # floor 0, not the constant's value
    with pytest.raises(ValueError, match=r"epsilon_decay must be in \(0, 1\]"):
        smarttaxi.train("sarsa", episodes=2, epsilon_decay=1.5)


def test_solve_and_evaluate_are_exact():
    s = smarttaxi.solve()
    assert s["v"].shape == (500,) and s["optimum"] == 7.93  # 2379 / 300: the plain mean, one rounding
    e = smarttaxi.evaluate(s["policy"])
    assert e["optimal"] and e["num_optimal"] == 300
    worse = s["policy"].copy()
    worse[:] = 0  # always South: never delivers
    e2 = smarttaxi.evaluate(worse)
    assert e2["num_optimal"] == 0 and e2["exact_return"] == -200.0
    with pytest.raises(ValueError):
        smarttaxi.evaluate(np.zeros(10, dtype=np.int64))
    with pytest.raises(TypeError):
        smarttaxi.evaluate(np.zeros(500))
    # A NaN in a Q-table: np.argmax takes it for the maximum, so its "greedy" policy was evaluated.
    q = np.zeros((500, 6))
    q[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"q\[7, 2\] is NaN"):
        smarttaxi.evaluate(q)
    q[7, 2] = -np.inf  # an action never taken is a number
    assert smarttaxi.evaluate(q)["num_starts"] == 300


def test_settings_take_numpy_numbers():
    # np.float32 was refused as "alpha must be a number, got float32".
    a = smarttaxi.train("sarsa", episodes=3, seed=1, alpha=np.float32(0.5), gamma=np.float64(0.9), epsilon=np.float16(0.25))
    b = smarttaxi.train("sarsa", episodes=3, seed=1, alpha=0.5, gamma=0.9, epsilon=0.25)
    assert np.array_equal(a.q_table, b.q_table)
    with pytest.raises(TypeError, match="alpha must be a number, got ndarray"):
        smarttaxi.train("sarsa", episodes=3, alpha=np.array([0.5]))
    c = smarttaxi.train("sarsa", episodes=np.array(3), seed=1, alpha=np.array(0.5), gamma=0.9, epsilon=0.25)  # 0-d arrays
    assert np.array_equal(c.q_table, b.q_table)
    with pytest.raises(TypeError, match="alpha must be a number, got bool_"):
        smarttaxi.train("sarsa", episodes=3, alpha=np.bool_(True))


@pytest.mark.skipif(CLI is None, reason="run by ctest, which names the CLI (SMARTTAXI_CLI)")
def test_v4_probabilities_are_the_clis():
    # train/solve/evaluate refused a v4 env with another rainy_probability, which the CLI takes.
    env = smarttaxi.TaxiEnv(version="v4", is_rainy=True, rainy_probability=0.9)
    out = subprocess.run([CLI, "solve", "--version", "v4", "--rainy", "--rainy-probability", "0.9", "--json"],
                         check=True, capture_output=True, text=True).stdout
    # The CLI's is without a time limit, Python's within the 200 steps: equal to ~1e-14 here.
    cli = json.loads(out)["mean"]
    assert smarttaxi.solve(env)["optimum"] == pytest.approx(cli, rel=1e-9)
    assert smarttaxi.solve(smarttaxi.TaxiEnv(version="v4", is_rainy=True))["optimum"] < cli - 1  # 3.95 at 0.8
    r = smarttaxi.train("q-learning", env=env, episodes=5, seed=3)
    assert "rainy_probability = 0.9" in r.config


def test_a_map_file_is_read_as_the_env_read_it(tmp_path):
    # TaxiEnv(map=path) built its env from the file, but train/solve/evaluate took the path for a
    # map's text ("map has 1 line(s)").
    path = tmp_path / "m3.txt"
    path.write_text("+-----+\n|A: :B|\n| : : |\n|C: : |\n+-----+\n")
    env = smarttaxi.TaxiEnv(map=str(path))
    s = smarttaxi.solve(env)
    assert s["v"].shape == (108,) and s["optimum"] == smarttaxi.solve(smarttaxi.TaxiEnv(map=path.read_text()))["optimum"]
    assert smarttaxi.evaluate(s["policy"], env)["optimal"]
    r = smarttaxi.train("q-learning", env=env, episodes=5, seed=1)
    assert "|A: :B|" in r.config  # config.toml keeps the map's text, as the CLI's


def test_train_solve_and_evaluate_take_the_envs_map():
    env = smarttaxi.TaxiEnv(map="taxi10x10")  # 7,200 states, 5,600 starts, optimum -1.636071 (docs/worlds.md)
    s = smarttaxi.solve(env)
    assert s["v"].shape == (7200,) and round(s["optimum"], 6) == -1.636071
    e = smarttaxi.evaluate(s["policy"], env)
    assert e["optimal"] and e["num_starts"] == 5600
    r = smarttaxi.train("q-learning", env=env, episodes=20, seed=3)
    assert r.q_table.shape == (7200, 6) and 'map = "taxi10x10"' in r.config
    assert r.evaluation["num_starts"] == 5600
    with pytest.raises(ValueError, match=r"shape \(7200,\)"):
        smarttaxi.evaluate(np.zeros(500, dtype=np.int64), env)


def test_parameters_are_the_config_fields_with_their_bounds():
    # step_cap cuts training episodes (the CLI's --step-cap); max_steps is the CLI's time limit, not this.
    r = smarttaxi.train("sarsa", episodes=5, seed=1, step_cap=3)
    assert int(np.max(r.metrics["steps"])) <= 3
    with pytest.raises(ValueError, match="step_cap"):
        smarttaxi.train("sarsa", episodes=5, max_steps=3)
    with pytest.raises(ValueError, match=r"\[0, 10\^5\]"):
        smarttaxi.train("dyna-q", episodes=5, planning_steps=1.5)
    with pytest.raises(ValueError, match=r"\[-10\^6, 10\^6\]"):
        smarttaxi.train("sarsa", episodes=5, initial_q=1e308)
    with pytest.raises(ValueError, match=r"\[1, 10\^9\]"):
        smarttaxi.train("sarsa", episodes=1e30)


def test_bad_parameters_and_algorithms():
    with pytest.raises(ValueError, match="unknown algorithm"):
        smarttaxi.train("sarza")
    with pytest.raises(ValueError, match="unknown parameter"):
        smarttaxi.train("sarsa", episodes=10, alhpa=0.1)
    with pytest.raises(ValueError):
        smarttaxi.train("sarsa", episodes=10, alpha=1.5)
    with pytest.raises(TypeError):
        smarttaxi.train("sarsa", episodes=10, alpha="fast")
    with pytest.raises(ValueError, match="not a learning agent"):
        smarttaxi.train("value-iteration")
    # A setting the algorithm does not read is refused, as the CLI's --planning-steps for
    # q-learning is (it was dropped without a word); one it reads is taken.
    with pytest.raises(ValueError, match="planning_steps: q-learning does not read planning_steps"):
        smarttaxi.train("q-learning", episodes=3, planning_steps=5)
    assert len(smarttaxi.train("dyna-q", episodes=3, planning_steps=5).metrics["episode"]) == 3
    # ... and the [agent] settings without a sweep axis (lambda_, kappa, model), by their own name.
    with pytest.raises(ValueError, match="lambda_: q-learning does not read lambda"):
        smarttaxi.train("q-learning", episodes=3, lambda_=0.5)
    with pytest.raises(ValueError, match="kappa: sarsa does not read kappa"):
        smarttaxi.train("sarsa", episodes=3, kappa=1.0)
    assert len(smarttaxi.train("sarsa", episodes=3, lambda_=0.5).metrics["episode"]) == 3
    # Seeds are ints in [0, 2^63), NumPy integers too; one clear line otherwise.
    assert len(smarttaxi.train("sarsa", episodes=np.int64(3), seed=np.uint32(2)).metrics["episode"]) == 3
    for bad, err in ((-1, ValueError), (2**64 - 1, ValueError), (1.5, TypeError), ("3", TypeError), (True, TypeError)):
        for key in ("seed", "agent_seed"):
            with pytest.raises(err, match=rf"{key} must be an int in \[0, 2\^63\)"):
                smarttaxi.train("sarsa", episodes=3, **{key: bad})
    with pytest.raises(TypeError, match="episodes must be a number"):
        smarttaxi.train("sarsa", episodes=np.bool_(True))
    listed = {a["name"]: a for a in smarttaxi.algorithms()}
    assert "dyna-q" in listed and listed["dyna-q"]["available"]
    # The deep agents are listed whether or not their plugin is here (loaded by the call).
    assert listed["dqn"]["available"] == PLUGIN.exists()
    assert any(p["name"] == "hidden" for p in listed["dqn"]["params"]) == PLUGIN.exists()


def test_callback_stops_and_ctrl_c_raises():
    seen = []
    r = smarttaxi.train("q-learning", episodes=500, seed=1, callback=lambda ep, ret, steps: seen.append(ep) or ep < 19)
    assert r.stopped and len(r.metrics["episode"]) == 20 and seen == list(range(20))

    # A callback's exception (here the KeyboardInterrupt Python raises in the callback) comes out
    # of train as it was raised.
    def interrupt(ep, ret, steps):
        if ep == 5:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        smarttaxi.train("q-learning", episodes=100000, seed=1, callback=interrupt)

    # Ctrl-C without a callback: the training loop itself sees the signal (PyErr_CheckSignals)
    # and stops with its own message.
    import threading

    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt, match=r"training stopped after \d+ episodes \(Ctrl-C\)"):
            smarttaxi.train("q-learning", episodes=2_000_000, seed=1)
    finally:
        timer.cancel()


def test_to_pandas_and_the_plot_example(tmp_path):
    pd = pytest.importorskip("pandas")
    r = smarttaxi.train("dyna-q", episodes=50, seed=2)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 50 and list(df["episode"]) == list(range(50))
    pytest.importorskip("matplotlib")
    png = tmp_path / "curve.png"
    p = subprocess.run([sys.executable, str(EXAMPLES / "train_pandas_plot.py"), "--episodes", "300", "--out", str(png)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000


PLUGIN = pathlib.Path(smarttaxi.__file__).parent / "smarttaxi-deep.so"


@pytest.mark.skipif(CLI is None or not PLUGIN.exists(), reason="needs the CLI and the deep agents' plugin (libtorch)")
def test_dqn_through_the_plugin_equals_the_cli(tmp_path):
    # The plugin is loaded by the first train(algo="dqn"): same config and seeds, the CLI's bits.
    out = tmp_path / "run"
    subprocess.run([CLI, "train", "--algo", "dqn", "--episodes", "15", "--seed", "3", "--param", "learning_starts=100",
                    "--no-db", "--no-plots", "--quiet", "--out", str(out)], check=True, capture_output=True)
    r = smarttaxi.train("dqn", episodes=15, seed=3, learning_starts=100)
    run = smarttaxi.load_run(out)
    assert np.array_equal(run.metrics["return"], r.metrics["return"])
    assert np.array_equal(run.q_table, r.q_table)


def test_a_missing_deep_plugin_is_a_clear_error():
    # In a fresh interpreter (the loader runs once per process), told to look where there is none.
    code = "import smarttaxi\ntry:\n    smarttaxi.train('dqn', episodes=2)\nexcept ValueError as e:\n    print(e)\n"
    env = dict(os.environ, SMARTTAXI_DEEP_PLUGIN="/nonexistent/smarttaxi-deep.so")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "need the deep agents plugin, which is not at /nonexistent/smarttaxi-deep.so" in r.stdout
    # algorithms() still lists them, as unavailable, with the reason.
    code = ("import smarttaxi\nd = {a['name']: a for a in smarttaxi.algorithms()}\n"
            "print(d['dqn']['available'], d['double-dqn']['available'], d['dqn']['unavailable_because'])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("False False ") and "/nonexistent/smarttaxi-deep.so" in r.stdout


def test_bad_tables_callbacks_and_the_wrappers_time_limit():
    # A Q-table has six columns; a policy's actions are 0..5 (a 5-column table was evaluated).
    with pytest.raises(ValueError, match=r"shape \(S, 6\)"):
        smarttaxi.evaluate(np.zeros((500, 5)))
    with pytest.raises(ValueError, match=r"policy\[0\] = 7"):
        smarttaxi.evaluate(np.full(500, 7, dtype=np.int64))
    # The callback returns None, True or False: 0 stopped and "" failed in a C++ cast before.
    assert len(smarttaxi.train("sarsa", episodes=4, callback=lambda e, r, s: np.bool_(e < 1)).metrics["return"]) == 2
    with pytest.raises(TypeError, match="returns None, True or False.*got int"):
        smarttaxi.train("sarsa", episodes=4, callback=lambda e, r, s: 0)
    # make's TimeLimit is the run's time limit (--max-steps), not silently 200.
    r = smarttaxi.train("q-learning", env=smarttaxi.make("Taxi-v3", max_episode_steps=50), episodes=30, seed=2)
    assert r.metrics["steps"].max() == 50 and "max_episode_steps = 50" in r.config
    assert "max_episode_steps = 200" in smarttaxi.train("q-learning", env=smarttaxi.make("Taxi-v3"), episodes=1).config


@pytest.mark.skipif(CLI is None, reason="run by ctest, which names the CLI (SMARTTAXI_CLI)")
def test_load_run_of_a_damaged_folder_is_one_clear_error(tmp_path):
    import shutil
    good = tmp_path / "good"
    subprocess.run([CLI, "train", "--algo", "q-learning", "--episodes", "5", "--no-db", "--no-plots", "--quiet", "--out",
                    str(good)], check=True, capture_output=True)
    def damaged(name, change):
        d = tmp_path / name
        shutil.copytree(good, d)
        change(d)
        with pytest.raises(ValueError) as e:
            smarttaxi.load_run(d)
        return str(e.value)
    # A Q table cut short was read as a smaller table; an empty metrics.csv was an IndexError; a
    # damaged .npy was NumPy's words about pickles.
    def cut_table(d):
        (d / "q_table.npy").unlink()
        (d / "q_table.csv").write_text("".join((d / "q_table.csv").read_text().splitlines(True)[:5]))
    assert "shape (4, 6), expected (500, 6)" in damaged("cut", cut_table)
    assert "metrics.csv is empty" in damaged("empty", lambda d: (d / "metrics.csv").write_text(""))
    assert "line 3 has 2 fields" in damaged("short", lambda d: (d / "metrics.csv").write_text(
        (d / "metrics.csv").read_text().splitlines()[0] + "\n" + (d / "metrics.csv").read_text().splitlines()[1] + "\n1,2\n"))
    assert "q_table.npy is not a NumPy array file" in damaged("npy", lambda d: (d / "q_table.npy").write_bytes(b"garbage"))
    # A binary or malformed config.toml or summary.json was the parser's bare exception, naming no
    # file; an empty or cut-short config.toml was read as a partial dict (the CLI refuses both).
    assert "config.toml is not a config.toml the CLI wrote" in damaged(
        "binary", lambda d: (d / "config.toml").write_bytes(b"\xa8\x01\x02garbage"))
    assert "no [env] table" in damaged("empty-config", lambda d: (d / "config.toml").write_text(""))
    def cut_config(d):
        text = (d / "config.toml").read_text()
        (d / "config.toml").write_text(text[: text.index("[train]")])
    assert "no [train] table" in damaged("cut-config", cut_config)
    assert "summary.json is not a JSON file the CLI wrote whole" in damaged(
        "json", lambda d: (d / "summary.json").write_text((d / "summary.json").read_text()[:40]))
