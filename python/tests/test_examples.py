"""The examples in examples/python run (small budgets), and the Q-learning one reaches the exact
optimum from all 300 starts (its exit status says so, and its line)."""

import os
import pathlib
import subprocess
import sys

EXAMPLES = pathlib.Path(os.environ.get("SMARTTAXI_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2])) / "examples" / "python"


def run(name, *args):
    r = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=300)
    return r.returncode, r.stdout + r.stderr


def test_numpy_q_learning_reaches_the_exact_optimum():
    code, out = run("q_learning_numpy.py", "--episodes", "2000", "--seed", "0")
    assert code == 0, out
    assert "optimal from 300 of 300 starts" in out and "exact mean return 7.9300 (optimum 7.9300)" in out


def test_vector_batch_learner_runs():
    code, out = run("vector_batch_learner.py", "--envs", "64", "--steps", "4000")
    assert code == 0, out
    assert "256000 env steps" in out and "optimum 7.9300" in out
