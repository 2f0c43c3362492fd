"""pip install --no-build-isolation .  — the Python package smarttaxi, built with CMake.

The extension smarttaxi._core is the CMake target smarttaxi_python (python/CMakeLists.txt),
linking the core library only. It is built in build/pip (or in an existing build tree named by
SMARTTAXI_BUILD_DIR) for the interpreter running pip. Nothing is downloaded: the build uses
Debian's pybind11-dev and python3-numpy (scripts/install-deps.sh installs them).
"""

import os
import pathlib
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

SRC = pathlib.Path(__file__).resolve().parent


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = pathlib.Path(os.environ.get("SMARTTAXI_BUILD_DIR", SRC / "build" / "pip"))
        if not (build / "CMakeCache.txt").exists():
            subprocess.check_call([
                "cmake", "-S", str(SRC), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                f"-DSMARTTAXI_PYTHON={sys.executable}", "-DSMARTTAXI_BUILD_TESTS=OFF",
                "-DSMARTTAXI_BUILD_BENCH=OFF", "-DSMARTTAXI_BUILD_CLI=OFF", "-DSMARTTAXI_BUILD_PYTHON=ON",
            ])
        subprocess.check_call(["cmake", "--build", str(build), "--target", "smarttaxi_python", "-j", str(os.cpu_count() or 2)])
        built = sorted((build / "python" / "smarttaxi").glob("_core*.so"))
        if not built:
            raise RuntimeError(f"the CMake build in {build} made no smarttaxi/_core module")
        out = pathlib.Path(self.get_ext_fullpath(ext.name))
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[0], out)


setup(
    name="smarttaxi",
    version="0.1.0",
    description="Gymnasium's Taxi in C++, exact step for step and seed for seed, with NumPy out",
    packages=["smarttaxi"],
    package_dir={"smarttaxi": "python/smarttaxi"},
    package_data={"smarttaxi": ["*.pyi", "py.typed"]},
    ext_modules=[CMakeExtension("smarttaxi._core")],
    cmdclass={"build_ext": CMakeBuild},
    python_requires=">=3.9",
    install_requires=["numpy"],
    zip_safe=False,
)
