"""`pip install --no-build-isolation .` into a fresh `python3 -m venv --system-site-packages`
works offline, and `import smarttaxi` runs from another folder. The extension is built in the
existing build tree (SMARTTAXI_BUILD_DIR), so this test does not rebuild the library."""

import os
import pathlib
import shutil
import subprocess
import sys
import tarfile

import pytest

SRC = pathlib.Path(os.environ.get("SMARTTAXI_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
BUILD = os.environ.get("SMARTTAXI_BUILD_DIR")


@pytest.mark.skipif(BUILD is None, reason="run by ctest, which names the build tree (SMARTTAXI_BUILD_DIR)")
def test_pip_install_into_a_venv(tmp_path):
    try:
        import ensurepip  # noqa: F401  (python3-venv)
    except ImportError:
        pytest.fail("python3 -m venv needs Debian's python3-venv (scripts/install-deps.sh installs it)")
    # A copy of the sources, so pip's egg-info and build files stay out of the checkout.
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns(".git", "build", "build-*", "runs", "*.egg-info", "__pycache__")
    shutil.copytree(SRC, src, ignore=ignore)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    env = dict(os.environ, SMARTTAXI_BUILD_DIR=BUILD, PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1")
    env.pop("PYTHONPATH", None)
    r = subprocess.run([str(py), "-m", "pip", "install", "--no-build-isolation", "--no-deps", str(src)],
                       env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = subprocess.run([str(py), "-c", "import smarttaxi; e = smarttaxi.TaxiEnv(); print(smarttaxi.__file__); print(e.reset(seed=42)[0])"],
                       cwd=elsewhere, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    where, obs = r.stdout.split()
    assert str(venv) in where  # the installed copy, not build/python
    assert obs == "386"  # reset_seeds.csv: seed 42 -> 386
